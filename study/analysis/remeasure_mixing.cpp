#include "jamix/study/analysis/remeasure_mixing.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <ostream>
#include <utility>

#include "jamix/dem/errors.hpp"

namespace jamix::study {

namespace fs = std::filesystem;

namespace {

template <class T>
T scene_value(const nlohmann::json& scene, const char* section, const char* key, const std::string& source) {
  if (!scene.contains(section) || !scene.at(section).contains(key))
    throw InputError(fmt::format("{}: the scene has no {}.{}", source, section, key));
  try {
    return scene.at(section).at(key).get<T>();
  } catch (const nlohmann::json::exception&) {
    throw InputError(fmt::format("{}: the scene's {}.{} = {} is not of the expected type", source, section, key,
                                 scene.at(section).at(key).dump()));
  }
}

}  // namespace

SceneGeometry scene_geometry_from_json(const nlohmann::json& scene, const std::string& source) {
  SceneGeometry g;
  g.silo.orifices = scene_value<int>(scene, "silo", "orifices", source);
  g.silo.orifice_width = scene_value<double>(scene, "silo", "orifice_width", source);
  g.silo.spacing = scene_value<double>(scene, "silo", "spacing", source);
  g.silo.edge = scene_value<double>(scene, "silo", "edge", source);
  g.silo.thickness = scene_value<double>(scene, "silo", "thickness", source);
  // Written only when not the default (Scene::to_json).
  const nlohmann::json& silo = scene.at("silo");
  if (silo.contains("band_layout") && !silo.at("band_layout").is_string())
    throw InputError(fmt::format("{}: the scene's silo.band_layout = {} is not a string", source,
                                 silo.at("band_layout").dump()));
  const std::string layout = silo.value("band_layout", dem::band_layout_name(dem::BandLayout::Contiguous));
  const auto b = dem::band_layout_from_name(layout);
  if (!b)
    throw InputError(fmt::format("{}: the scene's silo.band_layout = \"{}\": the values are {}", source, layout,
                                 dem::band_layout_names()));
  g.silo.band_layout = *b;
  g.mixing.heights = scene_value<std::vector<double>>(scene, "mixing", "heights", source);
  g.mixing.box_height = scene_value<double>(scene, "mixing", "box_height", source);
  g.mixing.box_width = scene_value<double>(scene, "mixing", "box_width", source);
  return g;
}

std::vector<int> colours_in_layout(const dem::Snapshot& snap, const dem::SiloGeometry& as_run,
                                   dem::BandLayout layout, const std::string& command) {
  if (!snap.has_color)
    throw InputError(fmt::format("{}: the dump has no `color` column: each grain's band is needed", command));
  if (layout == as_run.band_layout) return snap.color;
  if (layout == dem::BandLayout::Centered)
    throw InputError(fmt::format(
        "{}: --band-layout centered for a run made with contiguous bands: which grains were in the wall strips at "
        "the start is not in a dump; a contiguous run reads only as itself",
        command));
  // Centred read as contiguous. With no uncoloured strip (one narrower than
  // kMinUncoloredStrip went to the outer band) the dump has no -1 and nothing changes.
  const double middle = as_run.orifice_center(1) + 0.5 * (as_run.orifice_center(as_run.orifices) -
                                                           as_run.orifice_center(1));
  std::vector<int> colour = snap.color;
  for (std::size_t j = 0; j < snap.size(); ++j)
    if (colour[j] < 0 && !snap.is_frozen(j)) colour[j] = snap.position[j].x() < middle ? 0 : as_run.orifices - 1;
  return colour;
}

double same_time_tolerance(double t) { return std::max(1e-6, 1e-7 * std::abs(t)); }

double drop_at_time(const MixingCurve& curve, double t) {
  // mixing.csv writes t to 8 significant digits, a dump to 17: at 1,000 tau a row's t is up to 5e-5 tau off.
  const double same = same_time_tolerance(t);
  const auto& ts = curve.t;
  if (ts.empty() || t < ts.front() - same || t > ts.back() + same)
    throw InputError(fmt::format("t = {:.8g} tau lies outside the mixing rows' times ({})", t,
                                 ts.empty() ? std::string("none")
                                            : fmt::format("{:.8g} to {:.8g} tau", ts.front(), ts.back())));
  const auto after = std::lower_bound(ts.begin(), ts.end(), t - same);
  const std::size_t j = std::min(static_cast<std::size_t>(after - ts.begin()), ts.size() - 1);
  if (std::abs(ts[j] - t) <= same || j == 0 || ts[j] < t) return curve.drop[j];
  const double w = (t - ts[j - 1]) / (ts[j] - ts[j - 1]);
  return curve.drop[j - 1] + w * (curve.drop[j] - curve.drop[j - 1]);
}

RemeasuredMixing remeasure_mixing(const std::string& run_dir, const nlohmann::json& scene,
                                  const RemeasureMixingDef& def, std::ostream* progress) {
  const fs::path dir(run_dir), snapshots = fs::path(run_dir) / "snapshots";
  const SceneGeometry g = scene_geometry_from_json(scene, run_dir);
  MixingMeterDef meter_def = g.mixing;
  if (!def.heights.empty()) meter_def.heights = def.heights;
  if (!fs::is_directory(snapshots))
    throw InputError(fmt::format("remeasure-mixing: '{}' has no snapshots folder (observe.snapshots was false?)",
                                 run_dir));
  const fs::path initial_path = snapshots / "silo_initial.dump";
  if (!fs::exists(initial_path))
    throw InputError(fmt::format("remeasure-mixing: no {}: the reference counts N_i(0) come from it",
                                 initial_path.string()));
  if (!fs::exists(dir / "mixing.csv"))
    throw InputError(fmt::format("remeasure-mixing: no mixing.csv in '{}': the rows' drops come from it", run_dir));
  const MixingCurve rows = read_mixing_csv((dir / "mixing.csv").string());

  // Each dump is read with its colours put into the layout asked for; the meter's snapshot overloads then count
  // it as the run's meter counts a run's grains (frozen ones never).
  const auto read_in_layout = [&](const fs::path& p) {
    dem::Snapshot s = dem::read_lammps_dump_file(p.string());
    s.color = colours_in_layout(s, g.silo, def.layout);
    return s;
  };
  dem::Snapshot snap = read_in_layout(initial_path);
  const MixingMeter meter(meter_def, g.silo, snap);
  std::vector<std::int64_t> initial_ids = snap.id;
  std::sort(initial_ids.begin(), initial_ids.end());
  const auto fed_shares = [&](const dem::Snapshot& s) {
    const std::size_t n_o = static_cast<std::size_t>(g.silo.orifices);
    std::vector<double> share;
    for (std::size_t h = 0; h < meter_def.heights.size(); ++h) {
      std::size_t in_boxes = 0, fed = 0;
      for (std::size_t j = 0; j < s.size(); ++j) {
        if (s.is_frozen(j)) continue;
        bool inside = false;
        for (std::size_t k = 0; k < n_o && !inside; ++k) inside = meter.boxes()[h * n_o + k].contains(s.position[j]);
        if (!inside) continue;
        ++in_boxes;
        fed += std::binary_search(initial_ids.begin(), initial_ids.end(), s.id[j]) ? 0 : 1;
      }
      share.push_back(in_boxes > 0 ? static_cast<double>(fed) / static_cast<double>(in_boxes) : 0.0);
    }
    return share;
  };

  RemeasuredMixing r;
  // The later dumps by time (the file names carry it, the contents say it exactly).
  std::vector<fs::path> later;
  for (const auto& e : fs::directory_iterator(snapshots)) {
    const std::string name = e.path().filename().string();
    if ((name.rfind("silo_t", 0) == 0 || name == "silo_final.dump") && e.path().extension() == ".dump")
      later.push_back(e.path());
  }
  std::vector<std::pair<double, fs::path>> by_time;
  for (const fs::path& p : later) {
    // Only the header's time is needed for the order; the whole dump is read once below.
    std::ifstream in(p);
    if (!in) throw InputError(fmt::format("remeasure-mixing: cannot open {}", p.string()));
    std::string line;
    double t = std::nan("");
    while (std::getline(in, line))
      if (line.rfind("ITEM: TIME", 0) == 0 && line.rfind("ITEM: TIMESTEP", 0) != 0) {
        if (!(in >> t)) t = std::nan("");
        break;
      } else if (line.rfind("ITEM: ATOMS", 0) == 0) {
        break;
      }
    if (std::isnan(t)) {
      r.left_out.push_back(fmt::format("{}: no readable ITEM: TIME (jamix dumps write the simulated time; a plain "
                                       "LAMMPS dump has only the step)",
                                       p.filename().string()));
      continue;
    }
    by_time.emplace_back(t, p);
  }
  std::sort(by_time.begin(), by_time.end());

  // The first row is the reference itself (M = 0, as the run's mixing.csv starts), so that a fit of this file
  // covers the drop range a fit of the run's does.
  r.heights = meter_def.heights;
  r.t.push_back(snap.time);
  r.drop.push_back(drop_at_time(rows, snap.time));
  r.M.push_back(meter.measure(snap));
  r.fed_share.push_back(fed_shares(snap));
  for (std::size_t k = 0; k < by_time.size(); ++k) {
    const auto& [t, p] = by_time[k];
    if (std::abs(t - r.t.back()) <= 1e-9 * std::max(1.0, std::abs(t)))
      continue;  // silo_final.dump at a snapshot's time: the same frame (both written at one sample)
    double drop = 0.0;
    try {
      drop = drop_at_time(rows, t);
      snap = read_in_layout(p);
    } catch (const InputError& e) {
      // Outside the rows, or a dump cut short while its run is writing it.
      r.left_out.push_back(fmt::format("{}: {}", p.filename().string(), e.what()));
      continue;
    }
    r.t.push_back(t);
    r.drop.push_back(drop);
    r.M.push_back(meter.measure(snap));
    r.fed_share.push_back(fed_shares(snap));
    if (progress)
      *progress << fmt::format(
          "remeasure-mixing: {}/{} {} t {:.2f} tau, drop {:.2f} d, M(z = {:g} d) {:.4f}, fed share there {:.3f}\n",
          k + 1, by_time.size(), p.filename().string(), t, drop, r.heights.front(), r.M.back().front(),
          r.fed_share.back().front());
  }
  if (r.t.size() < 2) {
    std::string why;
    for (const std::string& w : r.left_out) why += "\n  " + w;
    throw InputError(fmt::format("remeasure-mixing: '{}' has no dump after silo_initial.dump that can be measured{}",
                                 run_dir, why.empty() ? std::string(" (no silo_t*.dump or silo_final.dump)") : why));
  }
  return r;
}

void write_remeasured_mixing_csv(const std::string& path, const RemeasuredMixing& r) {
  const fs::path parent = fs::path(path).parent_path();
  std::error_code ec;
  if (!parent.empty()) fs::create_directories(parent, ec);  // a failure shows as the open's below
  std::ofstream out(path);
  if (!out) throw InputError(fmt::format("remeasure-mixing: cannot write '{}'", path));
  out << mixing_csv_header(r.heights);
  for (std::size_t j = 0; j < r.t.size(); ++j) out << mixing_csv_row(r.t[j], r.drop[j], r.M[j]);
  if (!out) throw InputError(fmt::format("remeasure-mixing: writing '{}' failed", path));
}

}  // namespace jamix::study
