#pragma once
// A smooth mean map F(x), its slope F'(x) and the residual spread sigma(x),
// learned from samples (x, x_next) by local polynomial regression.
//
// At a point x0 the fit minimises sum_i w_i (y_i - b0 - b1 (x_i - x0) - b2 (x_i - x0)^2)^2
// with tricube weights w_i = (1 - |t_i|^3)^3, t_i = (x_i - x0)/h, |t_i| < 1.
// F(x0) = b0 and F'(x0) = b1 come from the same fit: the slope is a fitted
// coefficient, not a finite difference of raw data. Degree 2 is the default
// because for the first derivative an odd p - nu = 1 keeps the slope bias
// O(h^2) with no extra boundary bias (Fan & Gijbels 1996, sec. 3.3).
//
// Bandwidth: leave-one-out cross-validation over a geometric grid from
// h_min = min_neighbors * range / N to range / 4; the chosen h minimises the
// CV score, ties within round-off (1e-6 relative, 1e-20 var(y) absolute: exact
// data that every h fits) going to the largest h.
//
// Jumps: a map learned from orifice switching can be cut (cut-and-shuffle).
// Sorted by x, a gap between neighbours is a jump when its step |dy| and its
// slope |dy/dx| both exceed jump_factor times their local medians (a noise
// outlier, a step answered next door by an opposite step of at least half its
// size, is not a jump). More than max(8, N/100) cuts means no single map
// (e.g. pooled states): then no cuts are used and looks_multivalued() is set.
// Windows never straddle a jump, so the fitted slope is the slope of each
// piece; the cuts themselves are listed in jumps().
//
// Spread: with the leave-one-out residual e_i = y_i - F_{-i}(x_i),
// E[e_i^2] = sigma^2 (1 + v_i) + bias^2, v_i = sum_j l_j^2 (the prediction's
// variance factor), so q_i = e_i^2 / (1 + v_i) is locally unbiased for sigma^2;
// sigma^2(x) is the tricube-weighted local mean of q at the same h.
#include <cstddef>
#include <limits>
#include <span>
#include <utility>
#include <vector>

#include "jamix/mapping/samples.hpp"

namespace jamix::mapping {

struct LocalRegressionOptions {
  int degree = 2;                 ///< [-] local polynomial degree, 1 or 2
  double bandwidth = 0.0;         ///< [d] tricube half-width h; 0 = choose by leave-one-out CV
  int bandwidth_candidates = 16;  ///< [-] CV grid size
  int min_neighbors = 8;          ///< [-] a window is widened (to 1.2 x the k-th neighbour distance) to hold this many
  int cv_points = 2000;           ///< [-] at most this many samples, evenly spread in x, score each candidate
  int max_window_points = 4096;   ///< [-] a fuller window is thinned to every s-th sample (bounds the cost)
  double jump_factor = 20.0;      ///< [-] jump test factor over the local medians; 0 disables jump detection
  int jump_window = 64;           ///< [-] gaps on each side used for the local medians

  /// Throws InputError naming the field and its allowed range.
  void validate() const;
};

/// The local fit at one point.
struct LocalFit {
  double value = std::numeric_limits<double>::quiet_NaN();         ///< [d] F(x)
  double slope = std::numeric_limits<double>::quiet_NaN();         ///< [-] F'(x); NaN when not identifiable
  double slope_stderr = std::numeric_limits<double>::quiet_NaN();  ///< [-] sigma(x) sqrt(sum l_i^2): noise part only
  double bandwidth = 0.0;  ///< [d] h used at this point (after the neighbour floor)
  int points = 0;          ///< [-] samples with non-zero weight
  int degree = 0;          ///< [-] degree solved (lower than asked when the window is degenerate)
  bool has_slope() const { return slope == slope; }
};

/// A cut in the learned map between two neighbouring samples.
struct MapJump {
  double x = 0.0;     ///< [d] midpoint of the gap
  double step = 0.0;  ///< [d] y right of the gap minus y left of it
};

class SmoothMap {
 public:
  /// Fits samples (x, x_next); the state field is ignored. Throws InputError
  /// for fewer than max(min_neighbors, degree + 2) samples or all x equal.
  static SmoothMap fit(std::span<const MapSample> samples, const LocalRegressionOptions& options = {});

  LocalFit evaluate(double x) const;
  /// Same, and fills `slope_weights` with (sorted sample index, l_i) such that
  /// F'(x) = sum_i l_i y_i: the linear-smoother weights used for error propagation.
  LocalFit evaluate(double x, std::vector<std::pair<std::size_t, double>>& slope_weights) const;
  double value(double x) const { return evaluate(x).value; }
  double derivative(double x) const { return evaluate(x).slope; }
  /// [d] residual standard deviation sigma(x) >= 0.
  double spread(double x) const;

  double bandwidth() const { return bandwidth_; }  ///< [d] global h (chosen by CV or given)
  double cv_score() const { return cv_score_; }    ///< [d^2] mean squared LOO error at that h (NaN when h was given)
  bool bandwidth_from_cv() const { return from_cv_; }
  /// CV chose the smallest candidate h: the map may have features (kinks,
  /// cuts) narrower than the samples resolve.
  bool bandwidth_at_grid_floor() const { return at_floor_; }
  const std::vector<MapJump>& jumps() const { return jumps_; }
  /// Gaps that passed the jump test. More than max(8, N/100) means the
  /// samples are no single piecewise-smooth map (jumps() is then empty and
  /// the fit ignores cuts).
  std::size_t jump_candidates() const { return jump_candidates_; }
  bool looks_multivalued() const { return jump_candidates_ > jumps_.size(); }
  std::size_t size() const { return xs_.size(); }
  double x_min() const { return xs_.front(); }
  double x_max() const { return xs_.back(); }
  /// sigma^2 at the i-th sample in x order (for error propagation).
  double sample_variance(std::size_t sorted_index) const { return sigma2_[sorted_index]; }

 private:
  struct SecondPass {
    std::vector<std::pair<std::size_t, double>>* slope_weights = nullptr;  // filled when non-null
    double value_weight_sq = 0.0;  // sum of squared value weights (prediction variance factor)
  };
  // Local fit at x0 leaving out sorted index `exclude` (size() = none). With
  // `second`, a second pass over the window gives the weights, slope_stderr
  // and the spread.
  LocalFit solve(double x0, std::size_t exclude, SecondPass* second) const;
  double local_mean(const std::vector<double>& q, double x0) const;
  int segment_of(double x) const;
  // [lo, hi) sorted indices of the window at x0 in `segment`; *h_used is h
  // after the neighbour floor.
  std::pair<std::size_t, std::size_t> window(double x0, int segment, std::size_t exclude, double* h_used) const;
  void detect_jumps();

  LocalRegressionOptions opt_;
  std::vector<double> xs_, ys_;           // sorted by x
  std::vector<std::size_t> seg_begin_;    // sorted index where each segment starts; one more entry = size
  std::vector<MapJump> jumps_;
  std::vector<double> q_;                 // corrected squared LOO residuals
  std::vector<double> sigma2_;            // sigma^2 at each sample
  double bandwidth_ = 0.0;
  double cv_score_ = std::numeric_limits<double>::quiet_NaN();
  bool from_cv_ = false;
  bool at_floor_ = false;
  std::size_t jump_candidates_ = 0;
};

/// F, F' and sigma on a uniform grid of nodes over [lo, hi], linearly
/// interpolated (clamped outside): fast evaluation for iterating tracers.
/// A jump is smeared over one node spacing (hi - lo)/(nodes - 1).
struct TabulatedMap {
  double lo = 0.0, hi = 1.0;                    ///< [d] grid ends
  std::vector<double> value, slope, spread;     ///< [d], [-], [d] at the nodes

  static TabulatedMap from(const SmoothMap& map, double lo, double hi, int nodes = 4097);
  double value_at(double x) const { return interpolate(value, x); }
  double slope_at(double x) const { return interpolate(slope, x); }
  double spread_at(double x) const { return interpolate(spread, x); }

 private:
  double interpolate(const std::vector<double>& f, double x) const;
};

}  // namespace jamix::mapping
