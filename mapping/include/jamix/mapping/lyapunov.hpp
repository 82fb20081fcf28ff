#pragma once
// Lyapunov exponents: of a 1D map along an orbit, of random switching between
// maps, of products of matrices (2D maps, random matrices), and from samples.
//
// 1D: lambda = lim (1/n) sum_k ln|F'(x_k)| (after a transient). The standard
// error comes from batch means (the terms are correlated along an orbit);
// the two halves of the run are compared as a convergence check.
//
// Floating-point orbits: a finite-state map is eventually periodic, and some
// orbits reach an exact cycle early (the doubling map and the slope-2 tent
// shift one bit per step and hit the fixed point 0 after about 53 steps). A
// Brent cycle detector watches the orbit; on an exact cycle of period p the
// cycle exponent (1/p) sum_cycle ln|F'| decides: <= 0 means an attracting (or
// neutral) cycle, which the exact orbit would also approach, so lambda is that
// cycle exponent; > 0 means a repelling cycle that only rounding can land on,
// so the result is flagged invalid with a diagnostic instead of a wrong number.
// `kick` > 0 adds a tiny uniform perturbation per step (reflected into the
// domain), a standard way to keep rounding from locking the orbit onto a cycle;
// it shifts lambda by O(kick) at most for smooth maps.
// F'(x_k) = 0 exactly (ln 0) is counted and left out of the average; if it lies
// on a detected cycle the exponent is -infinity (superstable).
#include <Eigen/Dense>
#include <cstdint>
#include <functional>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include "jamix/mapping/samples.hpp"
#include "jamix/mapping/smooth_map.hpp"

namespace jamix::mapping {

/// A map of [lo, hi] into itself with its derivative.
struct Map1D {
  std::function<double(double)> value;       ///< [d] F(x)
  std::function<double(double)> derivative;  ///< [-] F'(x)
  double lo = 0.0;                           ///< [d] domain start
  double hi = 1.0;                           ///< [d] domain end
};

struct OrbitOptions {
  std::size_t transient = 1000;  ///< [steps] iterated before averaging
  std::size_t steps = 1000000;   ///< [steps] averaged
  int batches = 32;              ///< [-] batch count for batch means (even, >= 4)
  double kick = 0.0;             ///< [d] per-step uniform perturbation in [-kick, kick]; 0 = exact orbit
  std::uint64_t seed = 1;        ///< [-] std::mt19937_64 seed for the kicks

  /// Throws InputError naming the field: steps >= batches, batches even in [4, 1e6], kick >= 0.
  void validate() const;
};

/// Mean of correlated terms in time order, with its batch-means error.
struct BatchMeans {
  double mean = std::numeric_limits<double>::quiet_NaN();
  double standard_error = std::numeric_limits<double>::quiet_NaN();  ///< sd(batch means)/sqrt(batches)
  double first_half = std::numeric_limits<double>::quiet_NaN();      ///< mean of the first half's batches
  double second_half = std::numeric_limits<double>::quiet_NaN();
  /// |first - second| <= 4 sqrt(se1^2 + se2^2) (+1e-12 round-off): the run has converged.
  bool halves_agree = false;
  std::size_t count = 0;  ///< [-] terms
};

/// Batch means of `values` split into `batches` consecutive equal batches
/// (count >= batches >= 4, even). Throws InputError otherwise.
BatchMeans batch_means(std::span<const double> values, int batches);

struct LyapunovResult {
  double lambda = std::numeric_limits<double>::quiet_NaN();  ///< [1/cycle]
  /// [1/cycle] total standard error sqrt(sampling^2 + fit^2).
  double standard_error = std::numeric_limits<double>::quiet_NaN();
  double standard_error_sampling = std::numeric_limits<double>::quiet_NaN();  ///< [1/cycle] batch means
  double standard_error_fit = 0.0;  ///< [1/cycle] propagated noise of a learned F' (samples only)
  std::size_t samples = 0;          ///< [-] terms averaged
  bool valid = false;               ///< false: lambda is NaN and diagnostics say why
  double first_half = std::numeric_limits<double>::quiet_NaN();   ///< [1/cycle]
  double second_half = std::numeric_limits<double>::quiet_NaN();  ///< [1/cycle]
  bool halves_agree = false;
  std::size_t zero_derivative_hits = 0;  ///< [-] steps with F'(x_k) = 0 exactly (left out)
  std::size_t cycle_period = 0;          ///< [-] exact floating-point cycle found (0: none)
  double cycle_exponent = std::numeric_limits<double>::quiet_NaN();  ///< [1/cycle] on that cycle
  std::vector<std::string> diagnostics;
};

/// lambda along the orbit of x0 (1D map).
LyapunovResult lyapunov_orbit(const Map1D& map, double x0, const OrbitOptions& options);

/// lambda of x_{k+1} = F_{s_k}(x_k) with s_k = sequence[k] indexing `maps`
/// (all on one domain); sequence must hold transient + steps entries. A
/// switched orbit stuck at an exact common fixed point for 64 steps is
/// flagged invalid when the stuck terms average > 0 (repelling: rounding).
LyapunovResult lyapunov_switched(std::span<const Map1D> maps, std::span<const int> sequence, double x0,
                                 const OrbitOptions& options);

/// Lyapunov spectrum of a product of d x d matrices J_k (Benettin et al. 1980):
/// Q_0 = I; J_k Q_{k-1} = Q_k R_k (modified Gram-Schmidt); lambda_a =
/// <ln R_k(a, a)>. `jacobian(k, J)` fills J for step k.
struct LyapunovSpectrum {
  std::vector<double> exponents;        ///< [1/step] decreasing
  std::vector<double> standard_errors;  ///< [1/step] batch means, per exponent
  std::size_t steps = 0;                ///< [-] averaged
  bool valid = false;
  std::vector<std::string> diagnostics;
  double leading() const { return exponents.empty() ? std::numeric_limits<double>::quiet_NaN() : exponents[0]; }
};
LyapunovSpectrum lyapunov_matrix_product(int dimension,
                                         const std::function<void(std::size_t, Eigen::MatrixXd&)>& jacobian,
                                         const OrbitOptions& options);

/// Spectrum of a 2D map (Arnold cat, Henon, ...) along the orbit of x0.
LyapunovSpectrum lyapunov_map_2d(const std::function<Eigen::Vector2d(const Eigen::Vector2d&)>& map,
                                 const std::function<Eigen::Matrix2d(const Eigen::Vector2d&)>& jacobian,
                                 const Eigen::Vector2d& x0, const OrbitOptions& options);

struct SampleLyapunovOptions {
  LocalRegressionOptions regression;      ///< how each F is learned
  int batches = 32;                       ///< [-] batch means over the sample order
  bool by_state = true;                   ///< one map per distinct state (else one map for all samples)
  std::size_t min_samples_per_state = 200;  ///< [-] fewer gives a warning

  void validate() const;
};

/// What was learned for one state.
struct StateFitSummary {
  std::uint32_t state = 0;
  std::size_t samples = 0;          ///< [-] samples with this state
  double bandwidth = 0.0;           ///< [d] h of its map
  bool bandwidth_at_grid_floor = false;  ///< CV chose the smallest h tried
  std::vector<MapJump> jumps;       ///< cuts found in its map
  bool multivalued = false;         ///< too many cuts: the samples look like several maps pooled
  double mean_log_slope = std::numeric_limits<double>::quiet_NaN();  ///< [1/cycle] <ln|F'_s|> over its samples
  std::size_t unresolved = 0;       ///< [-] samples where |F'| < 2 slope_stderr
};

struct SampleLyapunovResult {
  LyapunovResult estimate;            ///< lambda = <ln|F'_{s_k}(x_k)|> over the samples, in sample order
  std::vector<StateFitSummary> states;
  std::size_t skipped = 0;            ///< [-] samples with no identifiable or a zero slope (left out)
  std::size_t orbit_links = 0;        ///< [-] consecutive chained sample pairs
  std::vector<std::string> warnings;  ///< when the fit or the estimate is unreliable
};

/// Learns F (per state) from the samples and averages ln|F'_s(x_k)| over
/// them. Samples drawn along an orbit (or from the invariant measure) sample
/// the invariant measure, so the average estimates lambda.
///
/// Errors: standard_error_sampling from batch means over the sample order;
/// standard_error_fit propagates the noise in the learned slopes to first
/// order (F'(x_k) = sum_i l_ki y_i, so lambda moves by sum_i g_i eps_i with
/// g_i = (1/N) sum_k l_ki / F'(x_k)), Var = sum_i sigma^2(x_i) g_i^2, with
/// 1/|F'| capped at 1/(2 slope_stderr) where the slope is not resolved
/// (there ln|F'| is dominated by noise and the linearisation breaks down).
/// Neither includes smoothing bias at kinks (~2 h times the invariant density
/// there); the bandwidth is reported so a caller can bound it.
SampleLyapunovResult lyapunov_from_samples(std::span<const MapSample> samples,
                                           const SampleLyapunovOptions& options = {});

}  // namespace jamix::mapping
