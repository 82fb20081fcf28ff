// `jamix map learn RUN_DIR`: the per-cycle horizontal-displacement map of a
// multipass run, learned from its pass records; its transfer-operator
// spectrum and Lyapunov exponent; the mixing it predicts against the DEM's
// own (study/analysis/map_compare.hpp does the work; this file writes and prints it).
#include <fmt/format.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <ostream>

#include "jamix/study/analysis/json_numbers.hpp"
#include "jamix/study/analysis/map_compare.hpp"
#include "jamix/study/cli/commands.hpp"
#include "jamix/study/plot/plot.hpp"

namespace jamix::study {

namespace fs = std::filesystem;

int map_learn_command(const MapComparisonDef& def, std::ostream& out) {
  const std::string& run_dir = def.run_dir;
  const int cycles = def.cycles, bootstrap = def.bootstrap;
  const MapComparison r = compare_map_with_dem(def);
  const fs::path dir(run_dir);

  const MapError ek = map_error(r.M_kernel, r.M_dem, r.M_dem_err, r.start_cycle + 1);
  const MapError es = map_error(r.M_smooth, r.M_dem, r.M_dem_err, r.start_cycle + 1);
  const MapError est_state = map_error(r.M_state, r.M_dem, r.M_dem_err, r.start_cycle + 1);
  const auto& est = r.lyapunov.estimate;
  const nlohmann::json lyap = {{"lambda", est.valid ? number_or_null(est.lambda) : nlohmann::json(nullptr)},
                               {"stderr", est.valid ? number_or_null(est.standard_error) : nlohmann::json(nullptr)},
                               {"samples", est.samples},
                               {"warnings", r.lyapunov.warnings}};
  const nlohmann::json pairs = {
      {"cycles", r.pairs.mean_log_growth.size()},
      {"mean_log_growth", numbers_or_null(r.pairs.mean_log_growth)},
      {"stderr", numbers_or_null(r.pairs.standard_error)},
      {"pairs", r.pairs.pairs},
      {"mean_initial_separation", number_or_null(r.pairs.mean_initial_separation)},
      {"noise_floor", number_or_null(r.pairs.noise_floor)},
      {"saturation", number_or_null(r.pairs.saturation)},
      {"notes", "mean_log_growth[k-1] = <ln(delta_k/delta_0)> for grain pairs re-entering within 1 d and 2 tau; "
                "noise_floor = mean delta_1 of the closest fifth [d]; saturation = mean distance of unrelated exits [d]"}};
  nlohmann::json j = {
      {"run", run_dir},
      {"samples", r.samples},
      {"learned_from", r.learned_from},
      {"cells", r.kernel.cells},
      {"width", r.width},
      {"lambda2", r.spectrum.lambda2_modulus},
      {"mixing_rate", r.spectrum.mixing_rate},
      {"lambda2_refinement",
       {{"cells", r.refinement.cells}, {"lambda2", r.refinement.lambda2}, {"spread", r.refinement.spread}}},
      {"lyapunov", lyap},
      {"pair_separation", pairs},
      {"M_dem", r.M_dem},
      {"M_dem_err", r.M_dem_err},
      {"dem_grains_per_cycle", r.dem_grains},
      {"start_cycle", r.start_cycle},
      {"M_kernel", numbers_or_null(r.M_kernel)},
      {"M_smooth", numbers_or_null(r.M_smooth)},
      {"error_kernel", {{"max_abs", ek.max_abs}, {"max_z", number_or_null(ek.max_z)}, {"cycles", ek.cycles}}},
      {"error_smooth", {{"max_abs", es.max_abs}, {"max_z", number_or_null(es.max_z)}, {"cycles", es.cycles}}},
      {"cost",
       {{"dem_wall_s", r.dem_wall_s},
        {"dem_cycles", r.dem_cycles},
        {"dem_s_per_cycle", r.dem_cycles > 0 ? r.dem_wall_s / r.dem_cycles : 0.0},
        {"map_learn_s", r.map_learn_s},
        {"map_iterate_s", r.map_iterate_s},
        {"map_s_per_cycle", (r.map_iterate_s) / std::max(1, cycles)}}},
      {"states",
       {{"states", r.states},
        {"samples", r.state_samples},
        {"jams_in_states", r.jams_in_states},
        {"window", def.state_window},
        {"replaced_columns", r.state_replaced_columns},
        {"notes", "state: bit k-1 set when orifice k was closed by a valve or jammed (events.jsonl) during the pass "
                  "(or its last `window` tau); M_state moves each grain's n-th cycle with its own DEM pass's state "
                  "kernel; replaced_columns: state-kernel columns with too few samples, taken from the pooled kernel"}}},
      {"mechanisms",
       {{"passes", r.mechanisms.passes},
        {"buried", r.mechanisms.buried},
        {"rms", {{"insert", r.mechanisms.rms_insert}, {"surface", r.mechanisms.rms_surface},
                 {"below", r.mechanisms.rms_below}, {"total", r.mechanisms.rms_total}}},
        {"share", {{"insert", r.mechanisms.share_insert}, {"surface", r.mechanisms.share_surface},
                   {"below", r.mechanisms.share_below}}},
        {"band_change", {{"insert", r.mechanisms.band_change_insert}, {"surface", r.mechanisms.band_change_surface},
                         {"below", r.mechanisms.band_change_below}, {"total", r.mechanisms.band_change_total}}},
        {"band_change_err",
         {{"insert", r.mechanisms.band_change_insert_err}, {"surface", r.mechanisms.band_change_surface_err},
          {"below", r.mechanisms.band_change_below_err}, {"total", r.mechanisms.band_change_total_err}}},
        {"notes", "a cycle's shift (previous exit to this exit) = insert (exit x to the settling spot) + surface "
                  "(to x_buried, where the grain went 3 d under the free surface: avalanching) + below (to the exit: "
                  "the flow, whose band changes are the cross flow at the orifices); rms [d], share = "
                  "<total*part>/<total^2>, band_change = fraction of buried passes whose colour band changed in that "
                  "part"}}},
      {"M_state", numbers_or_null(r.M_state)},
      {"M_drop",
       {{"M", numbers_or_null(r.M_drop)},
        {"M_err", numbers_or_null(r.M_drop_err)},
        {"drop_per_cycle", r.drop_per_cycle},
        {"notes", "M after n cycles of discharge, a cycle a mean drop of the column height (the paper's flow cycle); "
                  "each grain where its last exit before then put it, the grains that never left included"}}},
      {"warnings", r.warnings},
      {"notes", "cycles are passes: M after each grain's n-th pass; the map predicts from the DEM's positions after pass start_cycle; errors compare the cycles after it"},
  };
  if (!r.M_state.empty())
    j["error_state"] = {{"max_abs", est_state.max_abs}, {"max_z", number_or_null(est_state.max_z)},
                        {"cycles", est_state.cycles}};
  if (bootstrap > 0) {
    // Against this error the map is judged with its own sampling error as well as the DEM's (docs/mapping.md).
    const MapError eb = map_error(r.M_kernel, r.M_dem, r.M_kernel_dem_err, r.start_cycle + 1);
    j["bootstrap"] = bootstrap;
    j["M_kernel_dem_err"] = numbers_or_null(r.M_kernel_dem_err);
    j["error_kernel_bootstrap"] = {{"max_abs", eb.max_abs}, {"max_z", number_or_null(eb.max_z)},
                                   {"rms_z", number_or_null(eb.rms_z)}, {"cycles", eb.cycles}};
    if (!r.M_state.empty()) {
      const MapError ebs = map_error(r.M_state, r.M_dem, r.M_state_dem_err, r.start_cycle + 1);
      j["M_state_dem_err"] = numbers_or_null(r.M_state_dem_err);
      j["error_state_bootstrap"] = {{"max_abs", ebs.max_abs}, {"max_z", number_or_null(ebs.max_z)},
                                    {"rms_z", number_or_null(ebs.rms_z)}, {"cycles", ebs.cycles}};
    }
  }
  std::vector<std::vector<double>> P(r.kernel.cells, std::vector<double>(r.kernel.cells));
  for (int a = 0; a < r.kernel.cells; ++a)
    for (int b = 0; b < r.kernel.cells; ++b) P[a][b] = r.kernel.P(a, b);
  j["P"] = P;
  fs::create_directories(dir / "map");
  std::ofstream(dir / "map" / "map.json") << j.dump(1) << "\n";

  LinePlot plot;
  plot.title = "Multipass mixing per cycle: DEM and the learned map";
  plot.x_axis.label = "cycle (pass) n";
  plot.y_axis.label = std::string(1, 'M');  // (a one-letter literal trips GCC 12's false -Wrestrict)
  auto index = [](std::size_t n) {
    std::vector<double> v(n);
    for (std::size_t k = 0; k < n; ++k) v[k] = static_cast<double>(k);
    return v;
  };
  Series s1{"DEM", index(r.M_dem.size()), r.M_dem, {214, 39, 40}};
  s1.marker = Marker::Circle;
  // Predictions exist from the start cycle K on.
  auto from_start = [&](const std::vector<double>& M) {
    std::vector<double> n, m;
    for (std::size_t k = static_cast<std::size_t>(r.start_cycle); k < M.size(); ++k)
      if (std::isfinite(M[k])) n.push_back(static_cast<double>(k)), m.push_back(M[k]);
    return std::make_pair(n, m);
  };
  const auto [nk, mk] = from_start(r.M_kernel);
  Series s2{"map: kernel", nk, mk, {31, 119, 180}};
  s2.dashed = true;
  plot.add(s1).add(s2);
  if (!r.M_smooth.empty()) {
    const auto [ns, ms] = from_start(r.M_smooth);
    Series s3{"map: smooth F + spread", ns, ms, {44, 160, 44}};
    s3.dashed = true;
    plot.add(s3);
  }
  if (!r.M_state.empty()) {
    const auto [nz, mz] = from_start(r.M_state);
    Series s4{"map: by orifice state", nz, mz, {148, 103, 189}};
    s4.dashed = true;
    plot.add(s4);
  }
  plot.write_png((dir / "map" / "M_per_cycle.png").string());
  {
    // Orbit order (grain by grain), so `jamix lyapunov --samples` finds the chained links and the state transitions.
    std::ofstream f(dir / "map" / "samples.csv");
    f << "x,x_next,state\n";
    for (const auto& smp : r.learned_samples) f << fmt::format("{:.10g},{:.10g},{}\n", smp.x, smp.x_next, smp.state);
  }

  nlohmann::json brief = j;
  brief.erase("P");
  brief["written"] = (dir / "map").string();
  out << brief.dump(2) << "\n";
  return 0;
}

}  // namespace jamix::study
