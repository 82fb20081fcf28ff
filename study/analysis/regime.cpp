#include "jamix/study/analysis/regime.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <nlohmann/json.hpp>
#include <ostream>

namespace jamix::study {

std::vector<double> time_by_recent_exits(const arches::RunRecord& run, double t_from, double t_end, double window) {
  int n = run.orifices;
  for (const auto& e : run.efflux) n = std::max(n, e.orifice);
  std::vector<std::vector<double>> exits(static_cast<std::size_t>(n));
  for (const auto& e : run.efflux) exits[e.orifice - 1].push_back(e.t);
  for (auto& v : exits) std::sort(v.begin(), v.end());
  const double step = 0.05;
  std::vector<double> time(static_cast<std::size_t>(n) + 1, 0.0);
  for (double t = t_from + 0.5 * step; t < t_end; t += step) {
    int recent = 0;
    for (const auto& v : exits) {
      const auto it = std::upper_bound(v.begin(), v.end(), t);  // first exit after t
      recent += it != v.begin() && *(it - 1) > t - window;
    }
    time[recent] += step;
  }
  return time;
}

RegimeCheck check_regime(const arches::RunRecord& run, const RegimeCriteria& criteria) {
  arches::JamStatsDef jd;
  jd.warmup = criteria.warmup;
  const arches::JamStatistics st = arches::analyze_runs({run}, jd);
  const nlohmann::json& sum = st.summary;
  const nlohmann::json& r = sum["runs"][0];

  RegimeCheck c;
  c.run = run.name;
  c.t_from = r["t_from"];
  c.t_end = r["t_end"];
  c.jams = r["jams"];
  c.unjams = r["unjams"];
  const double total = sum["total_time"];
  const auto& frac = sum["flowing_count"]["time_fraction"];
  for (std::size_t m = 2; m < frac.size(); ++m) c.p_flowing_ge2 += frac[m].get<double>();
  c.all_jammed_time = frac.empty() ? 0.0 : frac[0].get<double>() * total;

  // The exits need `window` of history: the run's first moments have none.
  const double exits_from = std::max(c.t_from, r["t_start"].get<double>() + criteria.window);
  const std::vector<double> by_count = time_by_recent_exits(run, exits_from, c.t_end, criteria.window);
  for (std::size_t m = 0; m < by_count.size(); ++m) {
    c.exits_sampled_time += by_count[m];
    if (m >= 2) c.exits_ge2_time += by_count[m];
  }
  c.p_exits_ge2 = c.exits_sampled_time > 0 ? c.exits_ge2_time / c.exits_sampled_time : 0.0;
  c.no_exit_time = by_count[0];

  // A run planned for exactly min_time after its warm-up may end a rounding short (steps summed).
  c.long_enough = c.t_end - c.t_from >= criteria.min_time - 1e-9 * std::max(1.0, c.t_end);
  c.never_all_jammed = c.all_jammed_time == 0.0 && c.no_exit_time == 0.0;
  c.two_flowing = c.p_flowing_ge2 >= criteria.min_p_ge2 && c.p_exits_ge2 >= criteria.min_p_ge2;
  c.enough_jams = c.jams >= criteria.min_jams && c.unjams >= criteria.min_unjams;
  return c;
}

int regime_command(const std::vector<std::string>& dirs, const RegimeCriteria& criteria, std::ostream& out) {
  auto mark = [](bool ok) { return ok ? "yes" : "**no**"; };
  out << fmt::format(
      "The paper's random-mechanism regime (docs/jamming.md): after the warm-up, >= {:g} tau; never every orifice "
      "jammed; >= 2 flowing for >= {:g} % of the time (events.jsonl, and efflux.csv with an exit in the last {:g} "
      "tau); >= {} jams and >= {} unjams.\n\n",
      criteria.min_time, 100.0 * criteria.min_p_ge2, criteria.window, criteria.min_jams, criteria.min_unjams);
  out << "| run | from [tau] | to [tau] | jams | unjams | p(>= 2 flowing) events | p(>= 2 flowing) efflux | "
         "all jammed [tau] events | no exit [tau] efflux | long enough | never all jammed | >= 2 flowing | "
         "enough jams | regime |\n";
  out << "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n";
  int met = 0;
  for (const std::string& d : dirs) {
    arches::RunRecord run = arches::read_run_dir(d);
    run.name = d;
    const RegimeCheck c = check_regime(run, criteria);
    met += c.met();
    out << fmt::format("| {} | {:.1f} | {:.1f} | {} | {} | {:.3f} | {:.3f} | {:.1f} | {:.1f} | {} | {} | {} | {} | {} |\n",
                       c.run, c.t_from, c.t_end, c.jams, c.unjams, c.p_flowing_ge2, c.p_exits_ge2, c.all_jammed_time,
                       c.no_exit_time, mark(c.long_enough), mark(c.never_all_jammed), mark(c.two_flowing),
                       mark(c.enough_jams), c.met() ? "**met**" : "not met");
  }
  out << fmt::format("\n{} of {} runs show the regime.\n", met, dirs.size());
  return 0;
}

}  // namespace jamix::study
