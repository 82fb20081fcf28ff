#include "jamix/mapping/smooth_map.hpp"

#include <fmt/format.h>

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numeric>

#include "jamix/dem/errors.hpp"

namespace jamix::mapping {

namespace {
constexpr std::size_t kNone = static_cast<std::size_t>(-1);
constexpr double kInf = std::numeric_limits<double>::infinity();
constexpr double kNaN = std::numeric_limits<double>::quiet_NaN();

double tricube(double t) {
  const double a = std::abs(t);
  if (a >= 1.0) return 0.0;
  const double u = 1.0 - a * a * a;
  return u * u * u;
}

double median_of(std::vector<double>& v) {
  if (v.empty()) return kNaN;
  const auto mid = v.begin() + static_cast<std::ptrdiff_t>(v.size() / 2);
  std::nth_element(v.begin(), mid, v.end());
  return *mid;
}
}  // namespace

void LocalRegressionOptions::validate() const {
  if (degree < 1 || degree > 2)
    throw InputError(fmt::format("regression.degree = {}: need 1 or 2 (the slope is a fitted coefficient)", degree));
  if (!(bandwidth >= 0.0) || !std::isfinite(bandwidth))
    throw InputError(fmt::format("regression.bandwidth = {} d: need 0 (choose by cross-validation) or > 0", bandwidth));
  if (bandwidth_candidates < 1 || bandwidth_candidates > 200)
    throw InputError(fmt::format("regression.bandwidth_candidates = {}: need 1..200", bandwidth_candidates));
  if (min_neighbors < degree + 1 || min_neighbors > 100000)
    throw InputError(fmt::format("regression.min_neighbors = {}: need degree + 1 = {} .. 100000", min_neighbors,
                                 degree + 1));
  if (cv_points < 10) throw InputError(fmt::format("regression.cv_points = {}: need at least 10", cv_points));
  if (max_window_points < 16)
    throw InputError(fmt::format("regression.max_window_points = {}: need at least 16", max_window_points));
  if (!(jump_factor == 0.0 || jump_factor >= 2.0) || !std::isfinite(jump_factor))
    throw InputError(fmt::format("regression.jump_factor = {}: need 0 (off) or >= 2", jump_factor));
  if (jump_window < 4) throw InputError(fmt::format("regression.jump_window = {}: need at least 4", jump_window));
}

int SmoothMap::segment_of(double x) const {
  // jumps_ sorted by x; segment s lies between jump s-1 and jump s.
  const auto it =
      std::lower_bound(jumps_.begin(), jumps_.end(), x, [](const MapJump& j, double v) { return j.x < v; });
  return static_cast<int>(it - jumps_.begin());
}

std::pair<std::size_t, std::size_t> SmoothMap::window(double x0, int segment, std::size_t exclude,
                                                      double* h_used) const {
  const std::size_t b = seg_begin_[segment], e = seg_begin_[segment + 1];
  const auto first = xs_.begin() + static_cast<std::ptrdiff_t>(b);
  const auto last = xs_.begin() + static_cast<std::ptrdiff_t>(e);
  auto bounds = [&](double h) {
    const std::size_t lo = static_cast<std::size_t>(std::lower_bound(first, last, x0 - h) - xs_.begin());
    const std::size_t hi = static_cast<std::size_t>(std::upper_bound(first, last, x0 + h) - xs_.begin());
    return std::pair{lo, hi};
  };
  double h = bandwidth_;
  auto [lo, hi] = bounds(h);
  const auto inside = [&](std::size_t i, std::size_t from, std::size_t to) { return i >= from && i < to; };
  const std::size_t count = hi - lo - (inside(exclude, lo, hi) ? 1 : 0);
  const std::size_t available = e - b - (inside(exclude, b, e) ? 1 : 0);
  const std::size_t need = std::min<std::size_t>(static_cast<std::size_t>(opt_.min_neighbors), available);
  if (count < need) {
    // Distance to the need-th nearest neighbour, walking out from x0.
    const std::size_t pos = static_cast<std::size_t>(std::lower_bound(first, last, x0) - xs_.begin());
    std::ptrdiff_t l = static_cast<std::ptrdiff_t>(pos) - 1;
    std::size_t r = pos;
    const auto sb = static_cast<std::ptrdiff_t>(b);
    double dk = 0.0;
    for (std::size_t got = 0; got < need; ++got) {
      if (l >= sb && static_cast<std::size_t>(l) == exclude) --l;
      if (r < e && r == exclude) ++r;
      const double dl = l >= sb ? x0 - xs_[static_cast<std::size_t>(l)] : kInf;
      const double dr = r < e ? xs_[r] - x0 : kInf;
      if (dl <= dr) {
        dk = dl;
        --l;
      } else {
        dk = dr;
        ++r;
      }
    }
    // 1.2: the k-th neighbour keeps a tricube weight of 0.075 instead of 0.
    h = std::max(h, 1.2 * dk);
    std::tie(lo, hi) = bounds(h);
  }
  *h_used = h;
  return {lo, hi};
}

LocalFit SmoothMap::solve(double x0, std::size_t exclude, SecondPass* second) const {
  LocalFit f;
  const int segment = segment_of(x0);
  double h = 0.0;
  const auto [lo, hi] = window(x0, segment, exclude, &h);
  f.bandwidth = h;
  if (!(h > 0.0)) return f;
  const std::size_t n = hi - lo;
  const std::size_t stride = std::max<std::size_t>(1, (n + opt_.max_window_points - 1) / opt_.max_window_points);

  // Moments in the scaled variable t = (x - x0)/h keep the normal matrix O(1).
  double S[5] = {0, 0, 0, 0, 0}, T[3] = {0, 0, 0};
  int points = 0;
  for (std::size_t i = lo; i < hi; i += stride) {
    if (i == exclude) continue;
    const double t = (xs_[i] - x0) / h;
    const double w = tricube(t);
    if (w <= 0.0) continue;
    const double t2 = t * t;
    S[0] += w;
    S[1] += w * t;
    S[2] += w * t2;
    S[3] += w * t2 * t;
    S[4] += w * t2 * t2;
    T[0] += w * ys_[i];
    T[1] += w * t * ys_[i];
    T[2] += w * t2 * ys_[i];
    ++points;
  }
  f.points = points;
  if (points == 0) return f;

  // Rows of A^{-1}: `a` gives the value weights, `c` the slope weights.
  double a[3] = {0, 0, 0}, c[3] = {0, 0, 0};
  int degree = std::min(opt_.degree, points - 1);
  for (; degree >= 1; --degree) {
    constexpr double kMinRcond = 1e-12;  // below this the local design cannot separate slope from curvature
    if (degree == 2) {
      Eigen::Matrix3d A;
      A << S[0], S[1], S[2], S[1], S[2], S[3], S[2], S[3], S[4];
      Eigen::LDLT<Eigen::Matrix3d> ldlt(A);
      if (ldlt.info() != Eigen::Success || !ldlt.isPositive() || !(ldlt.rcond() > kMinRcond)) continue;
      const Eigen::Vector3d ra = ldlt.solve(Eigen::Vector3d::UnitX()), rc = ldlt.solve(Eigen::Vector3d::UnitY());
      for (int k = 0; k < 3; ++k) a[k] = ra[k], c[k] = rc[k];
    } else {
      Eigen::Matrix2d A;
      A << S[0], S[1], S[1], S[2];
      Eigen::LDLT<Eigen::Matrix2d> ldlt(A);
      if (ldlt.info() != Eigen::Success || !ldlt.isPositive() || !(ldlt.rcond() > kMinRcond)) continue;
      const Eigen::Vector2d ra = ldlt.solve(Eigen::Vector2d::UnitX()), rc = ldlt.solve(Eigen::Vector2d::UnitY());
      for (int k = 0; k < 2; ++k) a[k] = ra[k], c[k] = rc[k];
    }
    break;
  }
  f.degree = degree;
  if (degree == 0) {
    // Local mean only: a value, but no slope can be identified here.
    a[0] = 1.0 / S[0];
    f.value = T[0] / S[0];
  } else {
    f.value = a[0] * T[0] + a[1] * T[1] + a[2] * T[2];
    f.slope = (c[0] * T[0] + c[1] * T[1] + c[2] * T[2]) / h;
  }
  if (second == nullptr) return f;

  double sum_lv2 = 0.0, sum_ls2 = 0.0, wq = 0.0, wsum = 0.0;
  const bool have_q = !q_.empty();
  for (std::size_t i = lo; i < hi; i += stride) {
    if (i == exclude) continue;
    const double t = (xs_[i] - x0) / h;
    const double w = tricube(t);
    if (w <= 0.0) continue;
    const double lv = w * (a[0] + t * (a[1] + t * a[2]));
    sum_lv2 += lv * lv;
    if (degree >= 1) {
      const double ls = w * (c[0] + t * (c[1] + t * c[2])) / h;
      sum_ls2 += ls * ls;
      if (second->slope_weights) second->slope_weights->emplace_back(i, ls);
    }
    if (have_q) {
      wq += w * q_[i];
      wsum += w;
    }
  }
  second->value_weight_sq = sum_lv2;
  if (have_q && degree >= 1 && wsum > 0.0) f.slope_stderr = std::sqrt(std::max(0.0, wq / wsum) * sum_ls2);
  return f;
}

double SmoothMap::local_mean(const std::vector<double>& q, double x0) const {
  double h = 0.0;
  const auto [lo, hi] = window(x0, segment_of(x0), kNone, &h);
  const std::size_t stride =
      std::max<std::size_t>(1, (hi - lo + opt_.max_window_points - 1) / opt_.max_window_points);
  double wq = 0.0, wsum = 0.0;
  for (std::size_t i = lo; i < hi; i += stride) {
    const double w = tricube((xs_[i] - x0) / h);
    wq += w * q[i];
    wsum += w;
  }
  return wsum > 0.0 ? wq / wsum : 0.0;
}

LocalFit SmoothMap::evaluate(double x) const {
  SecondPass second;
  return solve(x, kNone, &second);
}

LocalFit SmoothMap::evaluate(double x, std::vector<std::pair<std::size_t, double>>& slope_weights) const {
  slope_weights.clear();
  SecondPass second;
  second.slope_weights = &slope_weights;
  return solve(x, kNone, &second);
}

double SmoothMap::spread(double x) const { return std::sqrt(std::max(0.0, local_mean(q_, x))); }

void SmoothMap::detect_jumps() {
  jumps_.clear();
  const std::size_t n = xs_.size();
  seg_begin_ = {0, n};
  if (opt_.jump_factor == 0.0 || n < 4) return;
  const std::size_t gaps = n - 1;
  std::vector<double> step(gaps), slope(gaps);
  for (std::size_t g = 0; g < gaps; ++g) {
    const double dx = xs_[g + 1] - xs_[g];
    step[g] = std::abs(ys_[g + 1] - ys_[g]);
    slope[g] = dx > 0.0 ? step[g] / dx : kInf;
  }
  double ymin = *std::min_element(ys_.begin(), ys_.end()), ymax = *std::max_element(ys_.begin(), ys_.end());
  const double step_floor = 1e-12 * std::max(ymax - ymin, 1e-300);  // round-off steps are never jumps
  const std::size_t W = static_cast<std::size_t>(opt_.jump_window);
  std::vector<char> flagged(gaps, 0);
  std::vector<double> scratch_step, scratch_slope;
  for (std::size_t g = 0; g < gaps; ++g) {
    if (!(xs_[g + 1] > xs_[g]) || !(step[g] > step_floor)) continue;
    scratch_step.clear();
    scratch_slope.clear();
    const std::size_t from = g >= W ? g - W : 0, to = std::min(gaps, g + W + 1);
    for (std::size_t k = from; k < to; ++k) {
      if (k == g) continue;
      scratch_step.push_back(step[k]);
      if (std::isfinite(slope[k])) scratch_slope.push_back(slope[k]);
    }
    if (scratch_step.size() < 4 || scratch_slope.size() < 4) continue;
    const double med_step = median_of(scratch_step), med_slope = median_of(scratch_slope);
    if (step[g] > opt_.jump_factor * med_step && slope[g] > opt_.jump_factor * med_slope) flagged[g] = 1;
  }
  auto d = [&](std::size_t g) { return ys_[g + 1] - ys_[g]; };
  // A step answered by an opposite step of at least half its size next door
  // is one sample off the curve (an outlier), not a cut.
  auto outlier = [&](std::size_t g) {
    const bool next = g + 1 < gaps && d(g + 1) * d(g) < 0.0 && std::abs(d(g + 1)) > 0.5 * std::abs(d(g));
    const bool prev = g >= 1 && d(g - 1) * d(g) < 0.0 && std::abs(d(g - 1)) > 0.5 * std::abs(d(g));
    return next || prev;
  };
  std::vector<MapJump> found;
  std::vector<std::size_t> starts;
  for (std::size_t g = 0; g < gaps; ++g) {
    if (!flagged[g] || outlier(g)) continue;
    found.push_back({0.5 * (xs_[g] + xs_[g + 1]), d(g)});
    starts.push_back(g + 1);
  }
  // Many cuts mean the samples are no single map (e.g. several states
  // pooled): segmenting would leave windows of a few samples, so fit it
  // whole and let the caller warn.
  jump_candidates_ = found.size();
  if (found.size() > std::max<std::size_t>(8, n / 100)) return;
  jumps_ = std::move(found);
  for (std::size_t st : starts) seg_begin_.insert(seg_begin_.end() - 1, st);
}

SmoothMap SmoothMap::fit(std::span<const MapSample> samples, const LocalRegressionOptions& options) {
  options.validate();
  const std::size_t need = static_cast<std::size_t>(std::max(options.min_neighbors, options.degree + 2));
  if (samples.size() < need)
    throw InputError(fmt::format("smooth map: {} samples; need at least {} (regression.min_neighbors, degree + 2)",
                                 samples.size(), need));
  SmoothMap m;
  m.opt_ = options;
  std::vector<std::size_t> order(samples.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  for (std::size_t k = 0; k < samples.size(); ++k)
    if (!std::isfinite(samples[k].x) || !std::isfinite(samples[k].x_next))
      throw InputError(fmt::format("smooth map: sample {} = ({}, {}) is not finite", k, samples[k].x,
                                   samples[k].x_next));
  std::stable_sort(order.begin(), order.end(), [&](auto a, auto b) { return samples[a].x < samples[b].x; });
  m.xs_.reserve(order.size());
  m.ys_.reserve(order.size());
  for (auto k : order) {
    m.xs_.push_back(samples[k].x);
    m.ys_.push_back(samples[k].x_next);
  }
  const std::size_t n = m.xs_.size();
  const double range = m.xs_.back() - m.xs_.front();
  if (!(range > 0.0))
    throw InputError(fmt::format(
        "smooth map: all {} samples have x = {}; a slope needs samples spread in x (a collapsed orbit?)", n,
        m.xs_.front()));
  m.detect_jumps();

  if (options.bandwidth > 0.0) {
    m.bandwidth_ = options.bandwidth;
  } else {
    m.from_cv_ = true;
    const double h_max = 0.25 * range;
    const double h_min = std::min(h_max, options.min_neighbors * range / static_cast<double>(n));
    const int K = options.bandwidth_candidates;
    std::vector<std::size_t> cv_idx;
    const std::size_t cv_n = std::min<std::size_t>(n, static_cast<std::size_t>(options.cv_points));
    for (std::size_t k = 0; k < cv_n; ++k) cv_idx.push_back(static_cast<std::size_t>((k + 0.5) * n / cv_n));
    double ymean = 0.0, yvar = 0.0;
    for (double y : m.ys_) ymean += y / static_cast<double>(n);
    for (double y : m.ys_) yvar += (y - ymean) * (y - ymean) / static_cast<double>(n);
    std::vector<double> h(K), score(K);
    for (int c = 0; c < K; ++c) {
      h[c] = K == 1 ? h_max : h_min * std::pow(h_max / h_min, static_cast<double>(c) / (K - 1));
      m.bandwidth_ = h[c];
      double sum = 0.0;
      std::size_t used = 0;
      for (std::size_t i : cv_idx) {
        const LocalFit f = m.solve(m.xs_[i], i, nullptr);
        if (!std::isfinite(f.value)) continue;
        sum += (m.ys_[i] - f.value) * (m.ys_[i] - f.value);
        ++used;
      }
      score[c] = used > 0 ? sum / static_cast<double>(used) : kInf;
    }
    const double best = *std::min_element(score.begin(), score.end());
    if (!std::isfinite(best)) throw InputError("smooth map: no bandwidth gives a finite cross-validation score");
    // Ties within round-off (exact data: every h predicts perfectly) go to the smoothest fit.
    const double accept = best * (1.0 + 1e-6) + 1e-20 * yvar;
    int chosen = 0;
    for (int c = 0; c < K; ++c)
      if (score[c] <= accept) chosen = c;
    m.bandwidth_ = h[chosen];
    m.cv_score_ = score[chosen];
    m.at_floor_ = K > 1 && chosen == 0;
  }

  // Corrected squared LOO residuals, then sigma^2 at each sample.
  m.q_.assign(n, 0.0);
  for (std::size_t i = 0; i < n; ++i) {
    SecondPass second;
    const LocalFit f = m.solve(m.xs_[i], i, &second);
    if (!std::isfinite(f.value)) continue;
    const double e = m.ys_[i] - f.value;
    m.q_[i] = e * e / (1.0 + second.value_weight_sq);
  }
  m.sigma2_.resize(n);
  for (std::size_t i = 0; i < n; ++i) m.sigma2_[i] = m.local_mean(m.q_, m.xs_[i]);
  return m;
}

TabulatedMap TabulatedMap::from(const SmoothMap& map, double lo, double hi, int nodes) {
  if (nodes < 2) throw InputError(fmt::format("tabulated map: nodes = {}; need at least 2", nodes));
  if (!(hi > lo)) throw InputError(fmt::format("tabulated map: [{}, {}] is empty; need hi > lo", lo, hi));
  TabulatedMap t;
  t.lo = lo;
  t.hi = hi;
  t.value.resize(nodes);
  t.slope.resize(nodes);
  t.spread.resize(nodes);
  for (int k = 0; k < nodes; ++k) {
    const double x = lo + (hi - lo) * k / (nodes - 1);
    const LocalFit f = map.evaluate(x);
    t.value[k] = f.value;
    t.slope[k] = f.slope;
    t.spread[k] = map.spread(x);
  }
  return t;
}

double TabulatedMap::interpolate(const std::vector<double>& f, double x) const {
  const int last = static_cast<int>(f.size()) - 1;
  const double u = std::clamp((x - lo) / (hi - lo), 0.0, 1.0) * last;
  const int k = std::min(static_cast<int>(u), last - 1);
  const double r = u - k;
  return f[k] * (1.0 - r) + f[k + 1] * r;
}

}  // namespace jamix::mapping
