#include "jamix/mapping/lyapunov.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "jamix/dem/errors.hpp"
#include "jamix/mapping/state_maps.hpp"

namespace jamix::mapping {

namespace {
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

// Terms indexed 0..span-1 go to batch index * batches / span; batches may
// hold different counts when terms are left out.
class IndexedBatches {
 public:
  IndexedBatches(std::size_t span, int batches) : span_(span), sum_(batches, 0.0), count_(batches, 0) {}
  void add(std::size_t index, double value) {
    const std::size_t b = std::min(sum_.size() - 1, index * sum_.size() / span_);
    sum_[b] += value;
    ++count_[b];
  }
  BatchMeans finish() const {
    BatchMeans r;
    const std::size_t B = sum_.size();
    double total = 0.0;
    for (std::size_t b = 0; b < B; ++b) {
      total += sum_[b];
      r.count += count_[b];
    }
    if (r.count == 0) return r;
    r.mean = total / static_cast<double>(r.count);
    auto stats = [&](std::size_t from, std::size_t to, double* mean, double* se) {
      std::vector<double> m;
      for (std::size_t b = from; b < to; ++b)
        if (count_[b] > 0) m.push_back(sum_[b] / static_cast<double>(count_[b]));
      *mean = kNaN;
      *se = kNaN;
      if (m.empty()) return;
      double mu = 0.0;
      for (double v : m) mu += v / static_cast<double>(m.size());
      *mean = mu;
      if (m.size() < 2) return;
      double ss = 0.0;
      for (double v : m) ss += (v - mu) * (v - mu);
      *se = std::sqrt(ss / static_cast<double>(m.size() - 1) / static_cast<double>(m.size()));
    };
    double all_mean = 0.0, se1 = 0.0, se2 = 0.0;
    stats(0, B, &all_mean, &r.standard_error);
    stats(0, B / 2, &r.first_half, &se1);
    stats(B / 2, B, &r.second_half, &se2);
    const double tol = 4.0 * std::sqrt(se1 * se1 + se2 * se2) + 1e-12 * (1.0 + std::abs(r.mean));
    r.halves_agree = std::abs(r.first_half - r.second_half) <= tol;
    return r;
  }

 private:
  std::size_t span_;
  std::vector<double> sum_;
  std::vector<std::size_t> count_;
};

void fill_from(const BatchMeans& b, LyapunovResult& r) {
  r.lambda = b.mean;
  r.standard_error_sampling = b.standard_error;
  r.standard_error = b.standard_error;
  r.samples = b.count;
  r.first_half = b.first_half;
  r.second_half = b.second_half;
  r.halves_agree = b.halves_agree;
  r.valid = b.count > 0 && std::isfinite(b.mean);
  if (b.count == 0) r.diagnostics.push_back("no terms to average");
  if (b.count > 0 && !b.halves_agree)
    r.diagnostics.push_back(fmt::format(
        "not converged: the two halves give {} and {}, more than 4 combined standard errors apart", b.first_half,
        b.second_half));
}

void check_map(const Map1D& map, const char* what) {
  if (!map.value || !map.derivative) throw InputError(fmt::format("{}: the map needs both value and derivative", what));
  if (!(map.hi > map.lo) || !std::isfinite(map.lo) || !std::isfinite(map.hi))
    throw InputError(fmt::format("{}: domain [{}, {}] is empty; need lo < hi, finite", what, map.lo, map.hi));
}

double reflect_into(double x, double lo, double hi) {
  if (x < lo) x = 2.0 * lo - x;
  if (x > hi) x = 2.0 * hi - x;
  return std::clamp(x, lo, hi);
}

// A map value counts as inside when it misses the domain by no more than round-off.
bool inside(double x, double lo, double hi) {
  const double tol = 1e-12 * std::max({std::abs(lo), std::abs(hi), hi - lo});
  return std::isfinite(x) && x >= lo - tol && x <= hi + tol;
}

void invalidate(LyapunovResult& r, std::string why) {
  r.valid = false;
  r.lambda = kNaN;
  r.standard_error = r.standard_error_sampling = kNaN;
  r.diagnostics.push_back(std::move(why));
}
}  // namespace

void OrbitOptions::validate() const {
  if (batches < 4 || batches > 1000000 || batches % 2 != 0)
    throw InputError(fmt::format("orbit.batches = {}: need an even number in [4, 1e6]", batches));
  if (steps < static_cast<std::size_t>(batches))
    throw InputError(fmt::format("orbit.steps = {}: need at least orbit.batches = {}", steps, batches));
  if (!(kick >= 0.0) || !std::isfinite(kick)) throw InputError(fmt::format("orbit.kick = {}: need >= 0", kick));
}

BatchMeans batch_means(std::span<const double> values, int batches) {
  if (batches < 4 || batches % 2 != 0)
    throw InputError(fmt::format("batch means: batches = {}; need an even number >= 4", batches));
  if (values.size() < static_cast<std::size_t>(batches))
    throw InputError(fmt::format("batch means: {} values for {} batches; need at least one per batch", values.size(),
                                 batches));
  IndexedBatches acc(values.size(), batches);
  for (std::size_t k = 0; k < values.size(); ++k) acc.add(k, values[k]);
  return acc.finish();
}

LyapunovResult lyapunov_orbit(const Map1D& map, double x0, const OrbitOptions& options) {
  options.validate();
  check_map(map, "lyapunov_orbit");
  if (!(x0 >= map.lo && x0 <= map.hi))
    throw InputError(fmt::format("lyapunov_orbit: x0 = {} lies outside the domain [{}, {}]", x0, map.lo, map.hi));
  LyapunovResult r;
  IndexedBatches acc(options.steps, options.batches);
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> kick(-options.kick, options.kick);
  double x = x0;
  // Brent's cycle detector on the exact orbit (O(1) memory).
  double tortoise = x;
  std::size_t power = 1, lam = 0;
  const std::size_t total = options.transient + options.steps;
  for (std::size_t k = 0; k < total; ++k) {
    const double d = map.derivative(x);
    if (k >= options.transient) {
      if (d == 0.0) {
        ++r.zero_derivative_hits;
      } else if (!std::isfinite(d)) {
        invalidate(r, fmt::format("F'(x) = {} is not finite at step {} (x = {})", d, k, x));
        return r;
      } else {
        acc.add(k - options.transient, std::log(std::abs(d)));
      }
    }
    double next = map.value(x);
    if (options.kick > 0.0) next = reflect_into(next + kick(rng), map.lo, map.hi);
    if (!inside(next, map.lo, map.hi)) {
      invalidate(r, fmt::format("the orbit left the domain [{}, {}] at step {}: F({}) = {}", map.lo, map.hi, k, x,
                                next));
      return r;
    }
    x = next;
    if (options.kick > 0.0) continue;
    ++lam;
    if (x == tortoise) {
      r.cycle_period = lam;
      double sum = 0.0, y = x;
      bool superstable = false;
      for (std::size_t p = 0; p < lam; ++p) {
        const double dy = map.derivative(y);
        if (dy == 0.0) superstable = true;
        else sum += std::log(std::abs(dy));
        y = map.value(y);
      }
      r.cycle_exponent = superstable ? -std::numeric_limits<double>::infinity() : sum / static_cast<double>(lam);
      if (r.cycle_exponent > 0.0) {
        invalidate(r, fmt::format(
                          "orbit collapsed: at step {} it sits on an exact floating-point cycle of period {} (x = {}) "
                          "whose exponent {} is > 0, a repelling cycle that only rounding lands on; the time "
                          "average would not sample the invariant measure. Use OrbitOptions::kick > 0 or another x0",
                          k, lam, x, r.cycle_exponent));
        return r;
      }
      // Attracting or neutral: the exact orbit tends to this cycle too, so its exponent is the answer.
      r.lambda = r.cycle_exponent;
      r.standard_error = r.standard_error_sampling = 0.0;
      r.first_half = r.second_half = r.lambda;
      r.halves_agree = true;
      r.samples = k + 1 > options.transient ? k + 1 - options.transient : 0;
      r.valid = true;
      r.diagnostics.push_back(fmt::format("orbit reached an exact {} cycle of period {} at step {}; lambda is the "
                                          "cycle exponent (1/p) sum ln|F'|",
                                          superstable ? "superstable" : (sum == 0.0 ? "neutral" : "attracting"), lam,
                                          k));
      return r;
    }
    if (lam == power) {
      tortoise = x;
      power *= 2;
      lam = 0;
    }
  }
  fill_from(acc.finish(), r);
  if (r.zero_derivative_hits > 0)
    r.diagnostics.push_back(fmt::format("{} steps had F'(x) = 0 exactly (ln 0) and were left out",
                                        r.zero_derivative_hits));
  return r;
}

LyapunovResult lyapunov_switched(std::span<const Map1D> maps, std::span<const int> sequence, double x0,
                                 const OrbitOptions& options) {
  options.validate();
  if (maps.empty()) throw InputError("lyapunov_switched: no maps");
  for (const auto& m : maps) check_map(m, "lyapunov_switched");
  const double lo = maps[0].lo, hi = maps[0].hi;
  for (const auto& m : maps)
    if (m.lo != lo || m.hi != hi) throw InputError("lyapunov_switched: all maps must share one domain");
  const std::size_t total = options.transient + options.steps;
  if (sequence.size() < total)
    throw InputError(fmt::format("lyapunov_switched: the state sequence has {} entries; need transient + steps = {}",
                                 sequence.size(), total));
  for (std::size_t k = 0; k < total; ++k)
    if (sequence[k] < 0 || sequence[k] >= static_cast<int>(maps.size()))
      throw InputError(fmt::format("lyapunov_switched: sequence[{}] = {}; need a map index 0..{}", k, sequence[k],
                                   maps.size() - 1));
  if (!(x0 >= lo && x0 <= hi))
    throw InputError(fmt::format("lyapunov_switched: x0 = {} lies outside [{}, {}]", x0, lo, hi));
  LyapunovResult r;
  IndexedBatches acc(options.steps, options.batches);
  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> kick(-options.kick, options.kick);
  constexpr std::size_t kStuck = 64;  // steps at one exact point that count as a collapse
  std::size_t stuck = 0;
  double stuck_sum = 0.0;
  bool stuck_reported = false;
  double x = x0;
  for (std::size_t k = 0; k < total; ++k) {
    const Map1D& map = maps[sequence[k]];
    const double d = map.derivative(x);
    const double term = d == 0.0 ? -std::numeric_limits<double>::infinity() : std::log(std::abs(d));
    if (k >= options.transient) {
      if (d == 0.0) {
        ++r.zero_derivative_hits;
      } else if (!std::isfinite(d)) {
        invalidate(r, fmt::format("F'_{}(x) = {} is not finite at step {} (x = {})", sequence[k], d, k, x));
        return r;
      } else {
        acc.add(k - options.transient, term);
      }
    }
    double next = map.value(x);
    if (options.kick > 0.0) next = reflect_into(next + kick(rng), lo, hi);
    if (!inside(next, lo, hi)) {
      invalidate(r, fmt::format("the switched orbit left [{}, {}] at step {}: F_{}({}) = {}", lo, hi, k, sequence[k],
                                x, next));
      return r;
    }
    if (next == x) {
      ++stuck;
      stuck_sum += term;
    } else {
      stuck = 0;
      stuck_sum = 0.0;
    }
    if (stuck >= kStuck && !stuck_reported) {
      const double stuck_exponent = stuck_sum / static_cast<double>(stuck);
      if (stuck_exponent > 0.0) {
        invalidate(r, fmt::format("switched orbit collapsed onto the common fixed point x = {} at step {}; there "
                                  "<ln|F'|> = {} > 0 (repelling), so only rounding holds it. Use kick > 0",
                                  x, k, stuck_exponent));
        return r;
      }
      r.diagnostics.push_back(fmt::format("switched orbit settled on x = {} (attracting, <ln|F'|> = {})", x,
                                          stuck_exponent));
      stuck_reported = true;
    }
    x = next;
  }
  fill_from(acc.finish(), r);
  if (r.zero_derivative_hits > 0)
    r.diagnostics.push_back(fmt::format("{} steps had F'(x) = 0 exactly (ln 0) and were left out",
                                        r.zero_derivative_hits));
  return r;
}

LyapunovSpectrum lyapunov_matrix_product(int dimension,
                                         const std::function<void(std::size_t, Eigen::MatrixXd&)>& jacobian,
                                         const OrbitOptions& options) {
  options.validate();
  if (dimension < 1 || dimension > 64)
    throw InputError(fmt::format("lyapunov_matrix_product: dimension = {}; need 1..64", dimension));
  if (!jacobian) throw InputError("lyapunov_matrix_product: no Jacobian function");
  LyapunovSpectrum s;
  const int d = dimension;
  Eigen::MatrixXd Q = Eigen::MatrixXd::Identity(d, d), J(d, d), Z(d, d);
  std::vector<IndexedBatches> acc(d, IndexedBatches(options.steps, options.batches));
  const std::size_t total = options.transient + options.steps;
  for (std::size_t k = 0; k < total; ++k) {
    J.setZero();
    jacobian(k, J);
    if (J.rows() != d || J.cols() != d || !J.allFinite()) {
      s.diagnostics.push_back(fmt::format("the Jacobian at step {} is not a finite {} x {} matrix", k, d, d));
      return s;
    }
    Z.noalias() = J * Q;
    // Modified Gram-Schmidt: Z = Q R, R(a, a) = growth of the a-th direction.
    for (int a = 0; a < d; ++a) {
      for (int b = 0; b < a; ++b) Z.col(a) -= Q.col(b).dot(Z.col(a)) * Q.col(b);
      const double norm = Z.col(a).norm();
      if (!(norm > 0.0) || !std::isfinite(norm)) {
        s.diagnostics.push_back(fmt::format(
            "tangent direction {} collapsed at step {} (R = {}): the Jacobian product is singular", a, k, norm));
        return s;
      }
      Q.col(a) = Z.col(a) / norm;
      if (k >= options.transient) acc[a].add(k - options.transient, std::log(norm));
    }
  }
  s.valid = true;
  for (int a = 0; a < d; ++a) {
    const BatchMeans b = acc[a].finish();
    s.exponents.push_back(b.mean);
    s.standard_errors.push_back(b.standard_error);
    if (!b.halves_agree)
      s.diagnostics.push_back(fmt::format("exponent {} not converged: halves {} and {}", a, b.first_half,
                                          b.second_half));
  }
  s.steps = options.steps;
  return s;
}

LyapunovSpectrum lyapunov_map_2d(const std::function<Eigen::Vector2d(const Eigen::Vector2d&)>& map,
                                 const std::function<Eigen::Matrix2d(const Eigen::Vector2d&)>& jacobian,
                                 const Eigen::Vector2d& x0, const OrbitOptions& options) {
  if (!map || !jacobian) throw InputError("lyapunov_map_2d: needs both the map and its Jacobian");
  if (!x0.allFinite()) throw InputError("lyapunov_map_2d: x0 is not finite");
  Eigen::Vector2d x = x0;
  std::size_t diverged_at = 0;
  bool diverged = false;
  auto step = [&](std::size_t k, Eigen::MatrixXd& J) {
    J = jacobian(x);
    x = map(x);
    if (!x.allFinite() && !diverged) {
      diverged = true;
      diverged_at = k;
      J.setConstant(kNaN);
    }
  };
  LyapunovSpectrum s = lyapunov_matrix_product(2, step, options);
  if (diverged) {
    s.valid = false;
    s.diagnostics.push_back(fmt::format("the orbit diverged at step {}", diverged_at));
  }
  return s;
}

void SampleLyapunovOptions::validate() const {
  regression.validate();
  if (batches < 4 || batches % 2 != 0)
    throw InputError(fmt::format("lyapunov.batches = {}: need an even number >= 4", batches));
}

SampleLyapunovResult lyapunov_from_samples(std::span<const MapSample> samples, const SampleLyapunovOptions& options) {
  options.validate();
  if (samples.empty()) throw InputError("lyapunov: no samples");
  const std::size_t N = samples.size();
  if (N < static_cast<std::size_t>(options.batches))
    throw InputError(fmt::format("lyapunov: {} samples; need at least {} (one per batch)", N, options.batches));
  SampleLyapunovResult out;
  const StateStatistics stats = state_statistics(samples);
  out.orbit_links = stats.links;
  std::vector<std::uint32_t> states = options.by_state ? stats.states : std::vector<std::uint32_t>{0};
  std::vector<int> group(N, 0);
  if (options.by_state)
    for (std::size_t k = 0; k < N; ++k) group[k] = stats.index_of(samples[k].state);
  const int G = static_cast<int>(states.size());
  std::vector<SmoothMap> maps;
  for (int a = 0; a < G; ++a) {
    std::vector<MapSample> mine;
    for (std::size_t k = 0; k < N; ++k)
      if (group[k] == a) mine.push_back(samples[k]);
    try {
      maps.push_back(SmoothMap::fit(mine, options.regression));
    } catch (const InputError& e) {
      throw InputError(options.by_state ? fmt::format("lyapunov: state {} ({} samples): {}", states[a], mine.size(),
                                                      e.what())
                                        : fmt::format("lyapunov: {}", e.what()));
    }
    StateFitSummary sum;
    sum.state = states[a];
    sum.samples = mine.size();
    sum.bandwidth = maps.back().bandwidth();
    sum.bandwidth_at_grid_floor = maps.back().bandwidth_at_grid_floor();
    sum.jumps = maps.back().jumps();
    sum.multivalued = maps.back().looks_multivalued();
    out.states.push_back(sum);
  }

  IndexedBatches acc(N, options.batches);
  std::vector<std::vector<double>> g(G);
  for (int a = 0; a < G; ++a) g[a].assign(maps[a].size(), 0.0);
  std::vector<double> state_sum(G, 0.0);
  std::vector<std::size_t> state_n(G, 0);
  std::vector<std::pair<std::size_t, double>> weights;
  for (std::size_t k = 0; k < N; ++k) {
    const int a = group[k];
    const LocalFit f = maps[a].evaluate(samples[k].x, weights);
    if (!f.has_slope() || f.slope == 0.0) {
      ++out.skipped;
      continue;
    }
    const double term = std::log(std::abs(f.slope));
    acc.add(k, term);
    state_sum[a] += term;
    ++state_n[a];
    const double se = std::isfinite(f.slope_stderr) ? f.slope_stderr : 0.0;
    if (std::abs(f.slope) < 2.0 * se) ++out.states[a].unresolved;
    // d ln|F'| / dF' = 1/F', capped where the slope is not resolved.
    const double inv = (f.slope > 0.0 ? 1.0 : -1.0) / std::max(std::abs(f.slope), 2.0 * se);
    for (const auto& [i, l] : weights) g[a][i] += l * inv;
  }
  const BatchMeans b = acc.finish();
  LyapunovResult& r = out.estimate;
  fill_from(b, r);
  double var_fit = 0.0;
  if (b.count > 0) {
    const double n_used = static_cast<double>(b.count);
    for (int a = 0; a < G; ++a)
      for (std::size_t i = 0; i < g[a].size(); ++i) {
        const double gi = g[a][i] / n_used;
        var_fit += maps[a].sample_variance(i) * gi * gi;
      }
  }
  r.standard_error_fit = std::sqrt(var_fit);
  r.standard_error = std::sqrt(r.standard_error_sampling * r.standard_error_sampling + var_fit);
  for (int a = 0; a < G; ++a)
    out.states[a].mean_log_slope = state_n[a] > 0 ? state_sum[a] / static_cast<double>(state_n[a]) : kNaN;

  // Warnings: say when the number should not be trusted as is.
  auto& w = out.warnings;
  for (const auto& d : r.diagnostics) w.push_back(d);
  if (N < 1000) w.push_back(fmt::format("only {} samples: the batch-means error itself is uncertain", N));
  if (out.skipped > 0)
    w.push_back(fmt::format("{} samples had no identifiable or an exactly zero slope and were left out", out.skipped));
  for (const auto& s : out.states) {
    const std::string who = options.by_state ? fmt::format("state {}", s.state) : std::string("the map");
    if (s.samples < options.min_samples_per_state)
      w.push_back(fmt::format("{} has only {} samples (< {}): its map is poorly learned", who, s.samples,
                              options.min_samples_per_state));
    if (s.unresolved > s.samples / 100)
      w.push_back(fmt::format("{}: {} of {} samples have |F'| < 2 standard errors (slope not resolved)", who,
                              s.unresolved, s.samples));
    if (s.bandwidth_at_grid_floor)
      w.push_back(fmt::format("{}: cross-validation chose the smallest bandwidth tried (h = {} d): the samples look "
                              "noise-free, or the map has features (kinks, cuts) as narrow as the sample spacing; a "
                              "kink biases lambda by up to about -2 h times the invariant density there",
                              who, s.bandwidth));
    if (s.multivalued)
      w.push_back(fmt::format("{}: the samples do not look like one map (too many cuts); several states pooled? "
                              "lambda is not meaningful for a multivalued fit",
                              who));
    if (!s.jumps.empty()) {
      std::string at;
      for (std::size_t j = 0; j < s.jumps.size() && j < 8; ++j) at += fmt::format("{}{:.6g}", j ? ", " : "", s.jumps[j].x);
      if (s.jumps.size() > 8) at += ", ...";
      w.push_back(fmt::format("{}: {} jumps (cuts) at x = {}; <ln|F'|> is blind to cutting and shuffling, see the "
                              "kernel spectrum for the mixing rate",
                              who, s.jumps.size(), at));
    }
  }
  return out;
}

}  // namespace jamix::mapping
