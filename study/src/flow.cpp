#include "jamix/study/flow.hpp"

#include <algorithm>
#include <cmath>

namespace jamix::study {

FlowRate flow_rate(const std::vector<double>& times, double t0, double t1, int blocks) {
  FlowRate r;
  if (!(t1 > t0) || blocks < 2) return r;
  std::vector<double> per_block(blocks, 0.0);
  const double width = (t1 - t0) / blocks;
  for (double t : times) {
    if (t < t0 || t >= t1) continue;
    ++r.count;
    per_block[std::min(blocks - 1, static_cast<int>((t - t0) / width))] += 1.0;
  }
  r.rate = static_cast<double>(r.count) / (t1 - t0);
  double ss = 0.0;
  for (double b : per_block) ss += (b / width - r.rate) * (b / width - r.rate);
  r.error = std::sqrt(ss / (blocks - 1) / blocks);
  return r;
}

nlohmann::json flow_summary(const std::vector<std::vector<double>>& exit_times, double t_end) {
  const double t0 = flow_window_start(t_end);
  nlohmann::json rates = nlohmann::json::array(), errors = nlohmann::json::array(), counts = nlohmann::json::array();
  double total = 0.0, total_var = 0.0;
  std::vector<double> all;
  for (const auto& times : exit_times) {
    const FlowRate r = flow_rate(times, t0, t_end);
    rates.push_back(r.rate);
    errors.push_back(r.error);
    counts.push_back(times.size());
    all.insert(all.end(), times.begin(), times.end());
  }
  const FlowRate tot = flow_rate(all, t0, t_end);
  total = tot.rate;
  total_var = tot.error;
  return {{"flow_rate", rates},       {"flow_rate_err", errors},   {"flow_rate_total", total},
          {"flow_rate_total_err", total_var}, {"flow_window", {t0, t_end}}, {"exits", counts}};
}

}  // namespace jamix::study
