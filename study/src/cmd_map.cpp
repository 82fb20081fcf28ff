// `jamix map learn RUN_DIR`: the per-cycle horizontal-displacement map of a
// multipass run, learned from its pass records; its transfer-operator
// spectrum and Lyapunov exponent; the mixing it predicts against the DEM's own.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <ostream>

#include "jamix/dem/errors.hpp"
#include "jamix/mapping/iteration.hpp"
#include "jamix/mapping/kernel.hpp"
#include "jamix/mapping/lyapunov.hpp"
#include "jamix/mapping/passes_io.hpp"
#include "jamix/study/commands.hpp"
#include "jamix/study/plot.hpp"

namespace jamix::study {

namespace fs = std::filesystem;

namespace {

// M after each grain's n-th pass, from the DEM's own pass records and measured
// as the map measures it (mapping::MixingSetup boxes in x): x_0 is where the
// grain started (its first pass's entry), x_n its exit after pass n.
std::vector<double> dem_mixing_per_pass(const mapping::PassFile& f, const mapping::MixingSetup& setup, int max_n,
                                        std::vector<std::size_t>& grains_per_n) {
  std::map<std::int64_t, std::vector<std::size_t>> by_grain;
  for (std::size_t k = 0; k < f.passes.size(); ++k) by_grain[f.passes[k].id].push_back(k);
  const auto& g = setup.geometry;
  const int no = g.orifices;
  std::vector<double> M;
  grains_per_n.clear();
  std::vector<double> n0(no, 0.0);
  for (int n = 0; n <= max_n; ++n) {
    std::vector<double> count(no, 0.0);
    std::size_t grains = 0;
    for (auto& [id, ks] : by_grain) {
      std::sort(ks.begin(), ks.end(), [&](std::size_t a, std::size_t b) { return f.passes[a].t_entry < f.passes[b].t_entry; });
      if (!f.first[ks.front()]) continue;  // needs its starting position
      if (static_cast<int>(ks.size()) < std::max(n, 1)) continue;
      const double x = n == 0 ? f.passes[ks.front()].x_entry : f.passes[ks[n - 1]].x_exit;
      const int c = f.passes[ks.front()].color;
      ++grains;
      if (c < 0 || c >= no) continue;
      const double lo = g.orifice_center(c + 1) - 0.5 * setup.box_width, hi = g.orifice_center(c + 1) + 0.5 * setup.box_width;
      if (x >= lo && x < hi) count[c] += 1.0;
    }
    if (n == 0) n0 = count;
    if (grains < 50) break;  // too few grains have made this many passes
    std::vector<double> phi(no);
    for (int i = 0; i < no; ++i) phi[i] = n0[i] > 0 ? count[i] / n0[i] : 0.0;
    M.push_back(mapping::mixing_index(phi));
    grains_per_n.push_back(grains);
  }
  return M;
}

}  // namespace

int map_learn_command(const std::string& run_dir, int cells, int cycles, int learn_passes, std::ostream& out) {
  const fs::path dir(run_dir);
  std::ifstream sin(dir / "summary.json");
  if (!sin) throw InputError(fmt::format("map learn: no summary.json in '{}' (is it a finished run?)", run_dir));
  const auto summary = nlohmann::json::parse(sin);
  const auto& silo = summary.at("scene").at("silo");
  if (silo.at("feed") != "multipass")
    throw InputError(fmt::format("map learn: '{}' is a {} run; the map is learned from multipass pass records",
                                 run_dir, silo.at("feed").get<std::string>()));
  dem::SiloGeometry geometry;
  geometry.orifices = silo.at("orifices");
  geometry.orifice_width = silo.at("orifice_width");
  geometry.spacing = silo.at("spacing");
  geometry.edge = silo.at("edge");
  geometry.thickness = silo.at("thickness");
  const double L = geometry.width();
  const double box_width = summary.at("scene").at("mixing").at("box_width");

  const mapping::PassFile passes = mapping::read_passes_csv_file((dir / "passes.csv").string());
  // One sample per complete pass that began at the free surface (a first
  // pass began inside the fill and is not a cycle of the map); with
  // learn_passes = K only each grain's passes 2..K+1 (the first cycles).
  std::map<std::int64_t, std::vector<std::size_t>> by_grain;
  for (std::size_t k = 0; k < passes.passes.size(); ++k) by_grain[passes.passes[k].id].push_back(k);
  std::vector<mapping::MapSample> samples;
  for (auto& [id, ks] : by_grain) {
    std::sort(ks.begin(), ks.end(),
              [&](std::size_t a, std::size_t b) { return passes.passes[a].t_entry < passes.passes[b].t_entry; });
    for (std::size_t o = 0; o < ks.size(); ++o) {
      const std::size_t k = ks[o];
      if (passes.first[k]) continue;
      if (learn_passes > 0 && static_cast<int>(o) > learn_passes) break;
      samples.push_back({std::clamp(passes.passes[k].x_entry, 0.0, L), std::clamp(passes.passes[k].x_exit, 0.0, L),
                         passes.passes[k].state});
    }
  }
  if (samples.size() < 100)
    throw InputError(fmt::format("map learn: only {} complete passes in '{}'; run longer (at least a few hundred)",
                                 samples.size(), run_dir));

  const mapping::TransferKernel kernel = mapping::learn_kernel(samples, {cells, L});
  const mapping::TransferSpectrum spectrum = mapping::transfer_spectrum(kernel);
  const mapping::RefinementCheck refinement = mapping::refinement_check(samples, {std::max(10, cells / 4), L});
  mapping::SampleLyapunovOptions lopt;
  lopt.by_state = false;
  const mapping::SampleLyapunovResult lyap = mapping::lyapunov_from_samples(samples, lopt);

  mapping::MixingSetup setup{geometry, mapping::bands_between_orifices(geometry), box_width};
  std::vector<std::size_t> grains_per_n;
  const std::vector<double> dem_M = dem_mixing_per_pass(passes, setup, cycles, grains_per_n);
  mapping::TracerOptions topt;
  topt.cycles = cycles;
  topt.tracers = 200000;
  const mapping::MixingHistory predicted = mapping::iterate_tracers(mapping::KernelStepper(kernel), setup, topt);

  nlohmann::json j = {
      {"run", run_dir},
      {"samples", samples.size()},
      {"learned_from", learn_passes > 0 ? fmt::format("passes 2..{} of each grain", learn_passes + 1) : "all passes but the first"},
      {"cells", cells},
      {"width", L},
      {"lambda2", spectrum.lambda2_modulus},
      {"mixing_rate", spectrum.mixing_rate},
      {"lambda2_refinement", {{"cells", refinement.cells}, {"lambda2", refinement.lambda2}, {"spread", refinement.spread}}},
      {"lyapunov",
       {{"lambda", lyap.estimate.valid ? nlohmann::json(lyap.estimate.lambda) : nlohmann::json(nullptr)},
        {"stderr", lyap.estimate.valid ? nlohmann::json(lyap.estimate.standard_error) : nlohmann::json(nullptr)},
        {"samples", lyap.estimate.samples},
        {"warnings", lyap.warnings}}},
      {"M_map", predicted.M},
      {"M_dem", dem_M},
      {"dem_grains_per_cycle", grains_per_n},
      {"notes", "cycles are passes: M after each grain's n-th pass; the map is learned from all passes but first ones"},
  };
  std::vector<std::vector<double>> P(kernel.cells, std::vector<double>(kernel.cells));
  for (int a = 0; a < kernel.cells; ++a)
    for (int b = 0; b < kernel.cells; ++b) P[a][b] = kernel.P(a, b);
  j["P"] = P;
  fs::create_directories(dir / "map");
  std::ofstream(dir / "map" / "map.json") << j.dump(1) << "\n";

  LinePlot plot;
  plot.title = "Multipass mixing per cycle: DEM and the learned map";
  plot.x_axis.label = "cycle (pass) n";
  plot.y_axis.label = std::string(1, 'M');  // (a one-letter literal trips GCC 12's false -Wrestrict)
  std::vector<double> n_map(predicted.M.size()), n_dem(dem_M.size());
  for (std::size_t n = 0; n < n_map.size(); ++n) n_map[n] = static_cast<double>(n);
  for (std::size_t n = 0; n < n_dem.size(); ++n) n_dem[n] = static_cast<double>(n);
  Series s1{"DEM", n_dem, dem_M, {214, 39, 40}};
  s1.marker = Marker::Circle;
  Series s2{"map (kernel, 2e5 tracers)", n_map, predicted.M, {31, 119, 180}};
  s2.dashed = true;
  plot.add(s1).add(s2);
  plot.write_png((dir / "map" / "M_per_cycle.png").string());

  out << nlohmann::json{{"samples", samples.size()},
                        {"lambda2", spectrum.lambda2_modulus},
                        {"lyapunov", j["lyapunov"]},
                        {"M_map", predicted.M},
                        {"M_dem", dem_M},
                        {"written", (dir / "map").string()}}
             .dump(2)
      << "\n";
  return 0;
}

}  // namespace jamix::study
