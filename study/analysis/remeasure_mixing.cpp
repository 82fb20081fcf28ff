#include "jamix/study/analysis/remeasure_mixing.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <filesystem>
#include <fstream>
#include <ostream>
#include <span>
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
  const std::string layout = scene.at("silo").value("band_layout", "contiguous");
  if (layout != "contiguous" && layout != "centered")
    throw InputError(fmt::format("{}: the scene's silo.band_layout = \"{}\" is neither \"contiguous\" nor \"centered\"",
                                 source, layout));
  g.silo.band_layout = layout == "centered" ? dem::BandLayout::Centered : dem::BandLayout::Contiguous;
  g.mixing.heights = scene_value<std::vector<double>>(scene, "mixing", "heights", source);
  g.mixing.box_height = scene_value<double>(scene, "mixing", "box_height", source);
  g.mixing.box_width = scene_value<double>(scene, "mixing", "box_width", source);
  return g;
}

std::vector<int> colours_in_layout(const dem::Snapshot& snap, const dem::SiloGeometry& as_run,
                                   dem::BandLayout layout) {
  if (!snap.has_color)
    throw InputError("remeasure-mixing: the dump has no `color` column; the mixing meter needs each grain's band");
  if (layout == as_run.band_layout) return snap.color;
  if (layout == dem::BandLayout::Centered)
    throw InputError(
        "remeasure-mixing: --band-layout centered for a run made with contiguous bands: which grains were in the "
        "wall strips at the start is not in a dump; a contiguous run reads only as itself");
  // Centred read as contiguous. With no uncoloured strip (one narrower than
  // kMinUncoloredStrip went to the outer band) the dump has no -1 and nothing changes.
  const double middle = as_run.orifice_center(1) + 0.5 * (as_run.orifice_center(as_run.orifices) -
                                                           as_run.orifice_center(1));
  std::vector<int> colour = snap.color;
  for (std::size_t j = 0; j < snap.size(); ++j)
    if (colour[j] < 0 && !snap.is_frozen(j)) colour[j] = snap.position[j].x() < middle ? 0 : as_run.orifices - 1;
  return colour;
}

double drop_at_time(const MixingCurve& curve, double t) {
  constexpr double kSameTime = 1e-6;  // [tau] mixing.csv writes t to 8 significant digits
  const auto& ts = curve.t;
  if (ts.empty() || t < ts.front() - kSameTime || t > ts.back() + kSameTime)
    throw InputError(fmt::format("t = {:g} tau lies outside the mixing rows' times ({})", t,
                                 ts.empty() ? std::string("none")
                                            : fmt::format("{:g} to {:g} tau", ts.front(), ts.back())));
  const auto after = std::lower_bound(ts.begin(), ts.end(), t - kSameTime);
  const std::size_t j = static_cast<std::size_t>(after - ts.begin());
  if (std::abs(ts[j] - t) <= kSameTime || j == 0) return curve.drop[j];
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

  dem::Snapshot snap = dem::read_lammps_dump_file(initial_path.string());
  std::vector<std::uint8_t> mobile(snap.size());
  const auto mobile_of = [&](const dem::Snapshot& s) {
    mobile.assign(s.size(), 0);
    for (std::size_t j = 0; j < s.size(); ++j) mobile[j] = s.is_frozen(j) ? 0 : 1;
    return std::span<const std::uint8_t>(mobile);
  };
  const MixingMeter meter(meter_def, g.silo, snap.position, colours_in_layout(snap, g.silo, def.layout),
                          mobile_of(snap));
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
    std::string line;
    double t = std::nan("");
    while (std::getline(in, line))
      if (line.rfind("ITEM: TIME", 0) == 0 && line.rfind("ITEM: TIMESTEP", 0) != 0) {
        in >> t;
        break;
      } else if (line.rfind("ITEM: ATOMS", 0) == 0) {
        break;
      }
    if (std::isnan(t))
      throw InputError(fmt::format("remeasure-mixing: {} has no ITEM: TIME (not a jamix dump)", p.string()));
    by_time.emplace_back(t, p);
  }
  std::sort(by_time.begin(), by_time.end());

  RemeasuredMixing r;
  r.heights = meter_def.heights;
  for (std::size_t k = 0; k < by_time.size(); ++k) {
    const auto& [t, p] = by_time[k];
    if (!r.t.empty() && std::abs(t - r.t.back()) < 1e-6) continue;  // silo_final.dump at a snapshot's time
    double drop = 0.0;
    try {
      drop = drop_at_time(rows, t);
    } catch (const InputError& e) {
      r.left_out.push_back(fmt::format("{}: {}", p.filename().string(), e.what()));
      continue;
    }
    snap = dem::read_lammps_dump_file(p.string());
    r.t.push_back(t);
    r.drop.push_back(drop);
    r.M.push_back(meter.measure(snap.position, colours_in_layout(snap, g.silo, def.layout), mobile_of(snap)));
    r.fed_share.push_back(fed_shares(snap));
    if (progress)
      *progress << fmt::format(
          "remeasure-mixing: {}/{} {} t {:.2f} tau, drop {:.2f} d, M(z = {:g} d) {:.4f}, fed share there {:.3f}\n",
          k + 1, by_time.size(), p.filename().string(), t, drop, r.heights.front(), r.M.back().front(),
          r.fed_share.back().front());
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
