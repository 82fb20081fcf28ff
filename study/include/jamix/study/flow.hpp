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

/// summary.json's flow keys for per-orifice exit times over [0, t_end].
nlohmann::json flow_summary(const std::vector<std::vector<double>>& exit_times, double t_end);

}  // namespace jamix::study
