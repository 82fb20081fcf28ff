#include "jamix/mapping/command.hpp"

#include <nlohmann/json.hpp>
#include <ostream>

#include "jamix/mapping/lyapunov.hpp"
#include "jamix/mapping/state_maps.hpp"

namespace jamix::mapping {

int lyapunov_command(const std::string& samples_csv, std::ostream& out) {
  const auto samples = read_samples_csv_file(samples_csv);
  const SampleLyapunovOptions options;
  const SampleLyapunovResult r = lyapunov_from_samples(samples, options);
  const StateStatistics stats = state_statistics(samples);
  const LyapunovResult& e = r.estimate;

  nlohmann::json j;
  j["lambda"] = e.lambda;  // NaN prints as null
  j["stderr"] = e.standard_error;
  j["stderr_sampling"] = e.standard_error_sampling;
  j["stderr_fit"] = e.standard_error_fit;
  j["samples"] = e.samples;
  j["samples_read"] = samples.size();
  j["skipped"] = r.skipped;
  j["method"] =
      "mean of ln|F'_s(x_k)| over the samples; F_s per state by local quadratic regression (tricube kernel, "
      "bandwidth by leave-one-out cross-validation, windows not crossing detected jumps); stderr = batch means "
      "over the sample order combined with the propagated fit noise";
  nlohmann::json states = nlohmann::json::array(), bandwidths = nlohmann::json::array();
  for (const auto& s : r.states) {
    nlohmann::json js;
    js["state"] = s.state;
    js["samples"] = s.samples;
    js["frequency"] = static_cast<double>(s.samples) / static_cast<double>(samples.size());
    js["bandwidth"] = s.bandwidth;
    js["mean_log_slope"] = s.mean_log_slope;
    nlohmann::json jumps = nlohmann::json::array();
    for (const auto& jump : s.jumps) jumps.push_back({{"x", jump.x}, {"step", jump.step}});
    js["jumps"] = jumps;
    states.push_back(js);
    bandwidths.push_back(s.bandwidth);
  }
  j["bandwidth"] = bandwidths.size() == 1 ? bandwidths[0] : bandwidths;
  j["states"] = states;
  j["orbit_links"] = r.orbit_links;
  if (stats.links > 0) {
    nlohmann::json t = nlohmann::json::array();
    for (Eigen::Index a = 0; a < stats.transitions.rows(); ++a) {
      nlohmann::json row = nlohmann::json::array();
      for (Eigen::Index b = 0; b < stats.transitions.cols(); ++b) row.push_back(stats.transitions(a, b));
      t.push_back(row);
    }
    j["transitions"] = t;
  }
  j["halves"] = {e.first_half, e.second_half};
  j["valid"] = e.valid;
  j["warnings"] = r.warnings;
  out << j.dump(2) << '\n';
  return e.valid ? 0 : 1;
}

}  // namespace jamix::mapping
