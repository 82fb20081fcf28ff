#include "jamix/study/analysis/steady_state.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <Eigen/Dense>
#include <Eigen/SVD>
#include <algorithm>
#include <charconv>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "jamix/dem/errors.hpp"
#include "jamix/mapping/lyapunov.hpp"  // batch_means: the block means of M_s's error

namespace jamix::study {

namespace {

void check_curve(std::span<const double> drops, std::span<const double> values) {
  if (drops.size() != values.size())
    throw InputError(fmt::format("steady state: {} drop values but {} M values; they must pair up", drops.size(),
                                 values.size()));
  for (std::size_t j = 0; j < drops.size(); ++j) {
    if (!std::isfinite(drops[j]))
      throw InputError(fmt::format("steady state: drop[{}] = {}: must be a finite number", j, drops[j]));
    if (!std::isfinite(values[j]))
      throw InputError(fmt::format("steady state: M[{}] = {} (at drop {}): must be a finite number", j, values[j],
                                   drops[j]));
  }
}

std::size_t distinct_count(std::span<const double> x) {
  std::vector<double> sorted(x.begin(), x.end());
  std::sort(sorted.begin(), sorted.end());
  return static_cast<std::size_t>(std::unique(sorted.begin(), sorted.end()) - sorted.begin());
}

// t in [-1, 1] for x in [a, b].
double to_unit(double x, double a, double b) { return (2.0 * x - (a + b)) / (b - a); }

// Row k = T_k(t): T_0 = 1, T_1 = t, T_{k+1} = 2 t T_k - T_{k-1}.
Eigen::MatrixXd chebyshev_design(std::span<const double> x, int degree, double a, double b) {
  const auto n = static_cast<Eigen::Index>(x.size());
  Eigen::MatrixXd A(n, degree + 1);
  for (Eigen::Index j = 0; j < n; ++j) {
    const double t = to_unit(x[static_cast<std::size_t>(j)], a, b);
    A(j, 0) = 1.0;
    if (degree >= 1) A(j, 1) = t;
    for (int k = 2; k <= degree; ++k) A(j, k) = 2.0 * t * A(j, k - 1) - A(j, k - 2);
  }
  return A;
}

double condition_of(const Eigen::MatrixXd& A) {
  Eigen::JacobiSVD<Eigen::MatrixXd> svd(A);
  const auto& s = svd.singularValues();
  if (s.size() == 0) return std::numeric_limits<double>::infinity();
  const double smin = s(s.size() - 1);
  return smin > 0.0 ? s(0) / smin : std::numeric_limits<double>::infinity();
}

}  // namespace

std::string spread_name(Spread s) { return s == Spread::Relative ? "relative" : "absolute"; }

void SteadyStateDef::validate() const {
  if (degree < 0 || degree > 30)
    throw InputError(fmt::format("steady.degree = {}: must be in 0..30 (the paper uses 10)", degree));
  if (!(tolerance > 0.0) || !std::isfinite(tolerance))
    throw InputError(fmt::format("steady.tolerance = {}: must be a finite number > 0 (paper: 0.01)", tolerance));
  if (grid_points < 10)
    throw InputError(fmt::format("steady.grid_points = {}: need at least 10 evaluation points", grid_points));
  if (!(end_exclusion >= 0.0 && end_exclusion < 0.5))
    throw InputError(fmt::format("steady.end_exclusion = {}: must be in [0, 0.5)", end_exclusion));
  if (!(min_window_fraction > 0.0 && min_window_fraction <= 1.0 - 2.0 * end_exclusion))
    throw InputError(fmt::format(
        "steady.min_window_fraction = {}: must be in (0, 1 - 2 end_exclusion] = (0, {}]", min_window_fraction,
        1.0 - 2.0 * end_exclusion));
}

double ChebyshevFit::operator()(double x) const {
  // Clenshaw: b_k = c_k + 2 t b_{k+1} - b_{k+2}; f = c_0 + t b_1 - b_2.
  const double t = to_unit(x, domain_from, domain_to);
  double b1 = 0.0, b2 = 0.0;
  for (std::size_t k = coefficients.size(); k-- > 1;) {
    const double b0 = coefficients[k] + 2.0 * t * b1 - b2;
    b2 = b1;
    b1 = b0;
  }
  const double c0 = coefficients.empty() ? 0.0 : coefficients[0];
  return c0 + t * b1 - b2;
}

ChebyshevFit fit_chebyshev(std::span<const double> drops, std::span<const double> values, int degree) {
  if (degree < 0) throw InputError(fmt::format("steady.degree = {}: must be >= 0", degree));
  check_curve(drops, values);
  const std::size_t distinct = distinct_count(drops);
  if (distinct < static_cast<std::size_t>(degree) + 1)
    throw InputError(fmt::format(
        "steady state: {} points ({} distinct drop values) cannot determine a degree-{} polynomial; need at least "
        "{} distinct drops",
        drops.size(), distinct, degree, degree + 1));
  const auto [lo, hi] = std::minmax_element(drops.begin(), drops.end());
  ChebyshevFit fit;
  fit.domain_from = *lo;
  fit.domain_to = *hi;
  const Eigen::MatrixXd A = chebyshev_design(drops, degree, fit.domain_from, fit.domain_to);
  const Eigen::Map<const Eigen::VectorXd> y(values.data(), static_cast<Eigen::Index>(values.size()));
  const Eigen::VectorXd c = A.colPivHouseholderQr().solve(y);
  fit.coefficients.assign(c.data(), c.data() + c.size());
  return fit;
}

std::vector<double> fit_leverage(std::span<const double> drops, int degree, std::span<const double> at) {
  if (degree < 0) throw InputError(fmt::format("steady.degree = {}: must be >= 0", degree));
  if (distinct_count(drops) < static_cast<std::size_t>(degree) + 1)
    throw InputError(fmt::format("steady state: {} drops cannot determine a degree-{} fit", drops.size(), degree));
  const auto [lo, hi] = std::minmax_element(drops.begin(), drops.end());
  const Eigen::MatrixXd A = chebyshev_design(drops, degree, *lo, *hi);
  // A = Q R, so A^T A = R^T R and h(x) = |R^-T b(x)|^2.
  const Eigen::HouseholderQR<Eigen::MatrixXd> qr(A);
  const Eigen::MatrixXd R = qr.matrixQR().topRows(degree + 1).triangularView<Eigen::Upper>();
  const Eigen::MatrixXd B = chebyshev_design(at, degree, *lo, *hi);  // one row b(x)^T per point
  const Eigen::MatrixXd Z = R.transpose().triangularView<Eigen::Lower>().solve(B.transpose());
  std::vector<double> h(at.size());
  for (std::size_t i = 0; i < at.size(); ++i) h[i] = Z.col(static_cast<Eigen::Index>(i)).squaredNorm();
  return h;
}

double design_condition_number(std::span<const double> drops, int degree, bool monomial) {
  if (degree < 0) throw InputError(fmt::format("steady.degree = {}: must be >= 0", degree));
  if (drops.empty()) throw InputError("steady state: no drop values to build a design matrix from");
  const auto n = static_cast<Eigen::Index>(drops.size());
  if (monomial) {
    Eigen::MatrixXd V(n, degree + 1);
    for (Eigen::Index j = 0; j < n; ++j) {
      double p = 1.0;
      for (int k = 0; k <= degree; ++k) {
        V(j, k) = p;
        p *= drops[static_cast<std::size_t>(j)];
      }
    }
    return condition_of(V);
  }
  const auto [lo, hi] = std::minmax_element(drops.begin(), drops.end());
  if (!(*hi > *lo)) return std::numeric_limits<double>::infinity();
  return condition_of(chebyshev_design(drops, degree, *lo, *hi));
}

double monomial_condition_lower_bound(std::span<const double> drops, int degree) {
  if (degree < 0) throw InputError(fmt::format("steady.degree = {}: must be >= 0", degree));
  if (drops.empty()) throw InputError("steady state: no drop values to build a design matrix from");
  // Column norms in log space: ||x^k|| = exp(k log max|x|) * ||(x/max|x|)^k||, no overflow.
  double scale = 0.0;
  for (double x : drops) scale = std::max(scale, std::abs(x));
  if (scale == 0.0) return std::numeric_limits<double>::infinity();
  double log_max = -std::numeric_limits<double>::infinity(), log_min = std::numeric_limits<double>::infinity();
  for (int k = 0; k <= degree; ++k) {
    double sum = 0.0;
    for (double x : drops) sum += std::pow(std::abs(x) / scale, 2.0 * k);
    const double log_norm = 0.5 * std::log(sum) + k * std::log(scale);
    log_max = std::max(log_max, log_norm);
    log_min = std::min(log_min, log_norm);
  }
  return std::exp(log_max - log_min);
}

GridWindow longest_window_below(std::span<const double> f, double tolerance, Spread spread) {
  const int n = static_cast<int>(f.size());
  // Prefix sums of f - shift (shift = mean of f) keep sum f^2 - (sum f)^2 / m free of cancellation.
  double shift = 0.0;
  for (double v : f) shift += v;
  shift = n > 0 ? shift / n : 0.0;
  std::vector<double> s1(f.size() + 1, 0.0), s2(f.size() + 1, 0.0);
  for (std::size_t i = 0; i < f.size(); ++i) {
    const double d = f[i] - shift;
    s1[i + 1] = s1[i] + d;
    s2[i + 1] = s2[i] + d * d;
  }
  auto stats = [&](int i, int j) {  // mean and spread of f[i..j]
    const auto ui = static_cast<std::size_t>(i), uj = static_cast<std::size_t>(j) + 1;
    const double m = j - i + 1;
    const double mean_d = (s1[uj] - s1[ui]) / m;
    const double sd = std::sqrt(std::max(0.0, (s2[uj] - s2[ui]) / m - mean_d * mean_d));
    const double mean = mean_d + shift;
    const double sp = spread == Spread::Absolute ? sd
                      : mean != 0.0              ? sd / std::abs(mean)
                                                 : std::numeric_limits<double>::infinity();
    return std::pair{mean, sp};
  };
  GridWindow best;
  for (int i = 0; i < n; ++i) {
    for (int j = n - 1; j > i; --j) {
      if (best.found() && j - i < best.to - best.from) break;  // cannot reach the best length any more
      const auto [mean, sp] = stats(i, j);
      if (sp < tolerance) {
        // >= : a later window of the same length replaces an earlier one.
        if (!best.found() || j - i >= best.to - best.from) best = GridWindow{i, j, mean, sp};
        break;  // the longest window starting at i
      }
    }
  }
  return best;
}

namespace {
// Finite values near the end of the double range (1e300) overflow in the fit's arithmetic (the squares of the
// residuals and spreads): such a curve is refused with a reason, never reported steady with null errors.
class OverflowGuard {
 public:
  OverflowGuard(std::span<const double> drops, std::span<const double> values) {
    for (double v : values) largest_value_ = std::max(largest_value_, std::abs(v));
    for (double d : drops) largest_drop_ = std::max(largest_drop_, std::abs(d));
  }
  void require_finite(double v, const char* what) const {
    if (std::isfinite(v)) return;
    throw InputError(fmt::format("steady state: the {} is {} (not finite): the curve's values reach {:.3g} and its "
                                 "drops {:.3g}, too large for the fit's arithmetic in doubles (their squares "
                                 "overflow); rescale M or drop, e.g. divide by a power of ten",
                                 what, v, largest_value_, largest_drop_));
  }

 private:
  double largest_value_ = 0.0, largest_drop_ = 0.0;
};
}  // namespace

SteadyStateResult steady_state(std::span<const double> drops, std::span<const double> values,
                               const SteadyStateDef& def) {
  def.validate();
  SteadyStateResult r;
  r.fit = fit_chebyshev(drops, values, def.degree);
  const OverflowGuard guard(drops, values);
  guard.require_finite(r.fit.domain_to - r.fit.domain_from, "width of the drop domain");
  for (double c : r.fit.coefficients) guard.require_finite(c, "fit's coefficient");
  r.points = static_cast<int>(drops.size());
  r.degree = def.degree;

  double sum_sq = 0.0;
  for (std::size_t j = 0; j < drops.size(); ++j) {
    const double e = values[j] - r.fit(drops[j]);
    sum_sq += e * e;
  }
  r.residual_rms = std::sqrt(sum_sq / static_cast<double>(drops.size()));
  guard.require_finite(r.residual_rms, "fit's rms residual");
  r.condition_number = design_condition_number(drops, def.degree, false);
  r.monomial_condition_number = design_condition_number(drops, def.degree, true);
  r.monomial_condition_bound = monomial_condition_lower_bound(drops, def.degree);

  // Rule 1: the searched grid.
  const double a = r.fit.domain_from, b = r.fit.domain_to, span = b - a;
  const double g0 = a + def.end_exclusion * span, g1 = b - def.end_exclusion * span;
  const int n = def.grid_points;
  std::vector<double> gx(static_cast<std::size_t>(n)), gf(static_cast<std::size_t>(n));
  for (int i = 0; i < n; ++i) {
    gx[static_cast<std::size_t>(i)] = g0 + (g1 - g0) * i / (n - 1);
    gf[static_cast<std::size_t>(i)] = r.fit(gx[static_cast<std::size_t>(i)]);
    guard.require_finite(gf[static_cast<std::size_t>(i)], "fitted value");
  }
  // The window search sums squared deviations of these values from their mean, each at most (2 max |f|)^2.
  double grid_sum_sq = 0.0;
  for (double v : gf) grid_sum_sq += 4.0 * v * v;
  guard.require_finite(grid_sum_sq, "bound on the window search's sums of squares");
  const GridWindow w = longest_window_below(gf, def.tolerance, def.spread);
  if (!w.found()) {
    r.reason = fmt::format("no stretch of the fit has a {} spread below {}", spread_name(def.spread), def.tolerance);
    return r;
  }
  const auto best_i = static_cast<std::size_t>(w.from), best_j = static_cast<std::size_t>(w.to);
  guard.require_finite(w.mean, "mean of the fit over the window");
  guard.require_finite(w.spread, "spread of the fit over the window");
  r.window_spread = w.spread;
  r.longest_fraction = (gx[best_j] - gx[best_i]) / span;
  if (r.longest_fraction < def.min_window_fraction) {
    r.reason = fmt::format(
        "the longest stretch of the fit with {} spread below {} is [{:.6g}, {:.6g}], {:.3g} of the domain, shorter "
        "than min_window_fraction = {}: M does not reach a steady state in this run",
        spread_name(def.spread), def.tolerance, gx[best_i],
        gx[best_j], r.longest_fraction, def.min_window_fraction);
    return r;
  }
  r.steady = true;
  r.M_s = w.mean;
  r.window_from = gx[best_i];
  r.window_to = gx[best_j];
  {
    std::vector<double> in_window;
    for (std::size_t k = 0; k < drops.size(); ++k)
      if (drops[k] >= gx[best_i] && drops[k] <= gx[best_j]) in_window.push_back(values[k]);
    constexpr int kBlocks = 4;
    if (in_window.size() >= 2 * kBlocks) {  // at least two points a block
      r.M_s_error = mapping::batch_means(in_window, kBlocks).standard_error;
      guard.require_finite(*r.M_s_error, "error of M_s");
    }
  }
  return r;
}

CurveData read_curve_csv(const std::string& csv_path, const std::string& value_column) {
  // A folder opens as an empty stream: say what it is, not that the file is empty.
  if (std::filesystem::is_directory(csv_path))
    throw InputError(fmt::format("--csv {}: is a folder: expected a CSV file with columns drop,{} (e.g. a run's "
                                 "mixing.csv)",
                                 csv_path, value_column));
  std::ifstream in(csv_path);
  if (!in) throw InputError(fmt::format("--csv {}: cannot open the file", csv_path));
  auto split = [](const std::string& line) {
    std::vector<std::string> fields;
    std::string field;
    std::istringstream ss(line);
    while (std::getline(ss, field, ',')) {
      const auto b = field.find_first_not_of(" \t\r");
      const auto e = field.find_last_not_of(" \t\r");
      fields.push_back(b == std::string::npos ? std::string() : field.substr(b, e - b + 1));
    }
    if (!line.empty() && line.back() == ',') fields.emplace_back();
    return fields;
  };
  auto skip = [](const std::string& line) {
    const auto b = line.find_first_not_of(" \t\r");
    return b == std::string::npos || line[b] == '#';
  };

  std::string line;
  int line_no = 0;
  std::vector<std::string> header;
  while (std::getline(in, line)) {
    ++line_no;
    if (skip(line)) continue;
    header = split(line);
    break;
  }
  if (header.empty()) throw InputError(fmt::format("{}: empty file, expected a header with columns drop,{}",
                                                   csv_path, value_column));
  auto column = [&](const std::string& name) {
    const auto it = std::find(header.begin(), header.end(), name);
    if (it == header.end())
      throw InputError(fmt::format("{}: line {}: no column '{}' in the header ({}); need columns drop and {}",
                                   csv_path, line_no, name, fmt::join(header, ","), value_column));
    return static_cast<std::size_t>(it - header.begin());
  };
  const std::size_t c_drop = column("drop"), c_value = column(value_column);
  const std::size_t need = std::max(c_drop, c_value) + 1;

  CurveData data;
  while (std::getline(in, line)) {
    ++line_no;
    if (skip(line)) continue;
    const auto fields = split(line);
    if (fields.size() < need)
      throw InputError(fmt::format("{}: line {}: {} fields, but the header puts drop and {} in columns {} and {}",
                                   csv_path, line_no, fields.size(), value_column, c_drop + 1, c_value + 1));
    auto number = [&](std::size_t c, const std::string& name) {
      const std::string& s = fields[c];
      double v = 0.0;
      const auto [p, ec] = std::from_chars(s.data(), s.data() + s.size(), v);
      if (ec != std::errc() || p != s.data() + s.size() || s.empty())
        throw InputError(fmt::format("{}: line {}: {} = '{}' is not a number", csv_path, line_no, name, s));
      if (!std::isfinite(v))
        throw InputError(fmt::format("{}: line {}: {} = {}: must be finite (no NaN or inf)", csv_path, line_no,
                                     name, s));
      return v;
    };
    data.drop.push_back(number(c_drop, "drop"));
    data.value.push_back(number(c_value, value_column));
  }
  if (data.drop.empty()) throw InputError(fmt::format("{}: header but no data rows", csv_path));
  return data;
}

std::string steady_state_json(const SteadyStateResult& r, const SteadyStateDef& def, const std::string& column) {
  nlohmann::ordered_json j;
  j["steady"] = r.steady;
  j["M_s"] = r.M_s ? nlohmann::ordered_json(*r.M_s) : nlohmann::ordered_json(nullptr);
  j["M_s_error"] = r.M_s_error ? nlohmann::ordered_json(*r.M_s_error) : nlohmann::ordered_json(nullptr);
  j["window"] = r.steady ? nlohmann::ordered_json::array({*r.window_from, *r.window_to})
                         : nlohmann::ordered_json(nullptr);
  j["points"] = r.points;
  j["degree"] = r.degree;
  j["residual_rms"] = r.residual_rms;
  j["tolerance"] = def.tolerance;
  j["spread"] = spread_name(def.spread);
  j["window_spread"] = r.window_spread;
  j["domain"] = {r.fit.domain_from, r.fit.domain_to};
  j["basis"] = "chebyshev T_k(t), t = (2 drop - (a + b)) / (b - a) on domain [a, b]";
  j["coefficients"] = r.fit.coefficients;
  // JSON has no infinity: an unresolvable condition number is written as null.
  auto finite_or_null = [](double v) {
    return std::isfinite(v) ? nlohmann::ordered_json(v) : nlohmann::ordered_json(nullptr);
  };
  j["condition_number"] = finite_or_null(r.condition_number);
  j["monomial_condition_number"] = finite_or_null(r.monomial_condition_number);
  j["monomial_condition_bound"] = finite_or_null(r.monomial_condition_bound);
  if (!r.steady) j["reason"] = r.reason;
  j["column"] = column;
  return j.dump();
}

int steady_command(const std::string& csv_path, std::ostream& out, const SteadyStateDef& def,
                   const std::string& value_column) {
  def.validate();
  const CurveData data = read_curve_csv(csv_path, value_column);
  const SteadyStateResult r = steady_state(data.drop, data.value, def);
  out << steady_state_json(r, def, value_column) << '\n';
  return r.steady ? 0 : 1;
}

int steady_command(const std::string& csv_path, std::ostream& out) {
  return steady_command(csv_path, out, SteadyStateDef{}, "M");
}

}  // namespace jamix::study
