#pragma once
// Flow rate through an orifice from its exit times, with an honest error bar.

#include <cstddef>
#include <vector>

#include <nlohmann/json.hpp>

namespace jamix::study {

struct FlowRate {
  double rate = 0.0;    ///< [grains/tau]
  double error = 0.0;   ///< [grains/tau] standard error from block means
  std::size_t count = 0;
};

/// Exits per unit time in [t0, t1). Silo discharge is not a Poisson process
/// (it is usually more regular, and intermittent when orifices jam), so the
/// standard error comes from the scatter of the rate over `blocks` equal
/// sub-windows: sd(block rates) / sqrt(blocks).
FlowRate flow_rate(const std::vector<double>& exit_times, double t0, double t1, int blocks = 10);

/// The window the summaries use: the run's first 10 % is left out as start-up.
inline double flow_window_start(double t_end) { return 0.1 * t_end; }

/// The Beverloo law W = C (D - k)^{3/2} fitted to flow rates W at orifice
/// widths D (both in the units given: grains/tau and d here).
struct BeverlooFit {
  double C = 0.0, C_err = 0.0;  ///< [grains tau^-1 d^-3/2]
  double k = 0.0, k_err = 0.0;  ///< [d] the empty annulus, in grain diameters
  double chi2 = 0.0;            ///< of the linearised fit, with the given errors
  int dof = 0;                  ///< points - 2
  double error_scale = 1.0;     ///< sqrt(chi2/dof) when above 1: the errors above include it
};

/// Weighted least squares of W^{2/3} = a D + b (a = C^{2/3}, b = -a k) with
/// sigma(W^{2/3}) = (2/3) W^{-1/3} sigma(W); C and k and their errors by
/// propagation through the fit's covariance. Errors are scaled up by
/// sqrt(chi2/dof) when the points scatter more than their error bars say.
/// Needs at least three points with W > 0 and W_err > 0 (throws InputError).
BeverlooFit fit_beverloo(const std::vector<double>& D, const std::vector<double>& W, const std::vector<double>& W_err);

/// summary.json's flow keys for per-orifice exit times over [0, t_end].
nlohmann::json flow_summary(const std::vector<std::vector<double>>& exit_times, double t_end);

}  // namespace jamix::study
