#pragma once
// Estimators for jamming statistics: exponential-tail fits by maximum
// likelihood (continuous with right-censoring, and discrete/geometric), the
// Kaplan-Meier survival function, a mean with its Student-t confidence
// interval and Poisson rates with exact (Garwood) intervals. Pure functions;
// bad input throws InputError.
#include <cstddef>
#include <optional>
#include <vector>

namespace jamix::arches {

/// P(X > x | X >= x_min) = exp(-rate (x - x_min)).
struct ExponentialFit {
  double x_min = 0.0;        ///< [unit of x] start of the fitted tail
  double rate = 0.0;         ///< [1/unit of x] MLE
  double rate_stderr = 0.0;  ///< [1/unit of x] from the Fisher information: rate / sqrt(events)
  std::size_t samples = 0;   ///< samples with x >= x_min (censored ones included)
  std::size_t events = 0;    ///< uncensored samples among them
  double ks_distance = 0.0;  ///< sup |F_empirical - F_fit| over the uncensored tail (parameter fitted:
                             ///< compare with Lilliefors, not Kolmogorov, critical values)
};

/// Continuous exponential tail with right-censoring.
/// Log-likelihood sum_events ln(rate) - rate sum_all (x_i - x_min) gives
/// rate = events / sum (x_i - x_min), and d2/drate2 = -events / rate^2 gives
/// the standard error rate / sqrt(events). Samples below x_min are dropped.
/// `censored` empty means none censored; otherwise same size as x.
/// Throws InputError for NaN/negative-infinite data, a size mismatch, no
/// uncensored sample in the tail, or a zero sum (every sample at x_min).
ExponentialFit fit_exponential_tail(const std::vector<double>& x, double x_min,
                                    const std::vector<bool>& censored = {});

/// P(S = s) = (1 - q) q^(s - s_min), s = s_min, s_min + 1, ...; rate = -ln q per unit of s,
/// the discrete form of exp(-rate s) that avalanche sizes follow.
struct GeometricFit {
  long s_min = 0;
  double q = 0.0;            ///< MLE m / (1 + m), m = mean(s - s_min)
  double rate = 0.0;         ///< -ln q
  double rate_stderr = 0.0;  ///< Fisher: var(q) = q (1 - q)^2 / n, so se(rate) = (1 - q) / sqrt(q n)
  double mean_excess = 0.0;  ///< m
  std::size_t samples = 0;
};

/// Throws InputError when no sample reaches s_min or all equal s_min (q = 0).
GeometricFit fit_geometric_tail(const std::vector<long>& s, long s_min);

struct MeanEstimate {
  std::size_t n = 0;
  double mean = 0.0;
  double stddev = 0.0;  ///< sample standard deviation (n - 1)
  double stderr_mean = 0.0;
  double level = 0.95;
  std::optional<double> ci_lo, ci_hi;  ///< mean -/+ t_{n-1} stderr; absent when n < 2
};
/// Throws InputError for an empty sample, NaN, or a level outside (0, 1).
MeanEstimate mean_with_ci(const std::vector<double>& x, double level = 0.95);

struct SurvivalPoint {
  double t = 0.0;          ///< a time with at least one uncensored end
  double survival = 1.0;   ///< S(t) just after t
  double stderr = 0.0;     ///< Greenwood
  std::size_t at_risk = 0; ///< samples with duration >= t
  std::size_t events = 0;  ///< uncensored ends at t
};
/// Kaplan-Meier product-limit estimate, S(t) = prod_{t_i <= t} (1 - d_i / n_i);
/// a censored sample at t_i counts as at risk at t_i (convention: censoring after events).
std::vector<SurvivalPoint> kaplan_meier(const std::vector<double>& durations, const std::vector<bool>& censored);

struct RateEstimate {
  long events = 0;
  double exposure = 0.0;               ///< [time]
  std::optional<double> rate;          ///< events / exposure; absent for zero exposure
  std::optional<double> stderr_rate;   ///< sqrt(events) / exposure
  std::optional<double> ci_lo, ci_hi;  ///< exact Poisson (Garwood) interval at `level`
};
/// Poisson process rate: lower = chi2_{a/2}(2N) / 2T, upper = chi2_{1-a/2}(2N+2) / 2T.
RateEstimate poisson_rate(long events, double exposure, double level = 0.95);

}  // namespace jamix::arches
