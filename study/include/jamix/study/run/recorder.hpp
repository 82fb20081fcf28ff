#pragma once
// The run's recorder: what a silo publishes, written to efflux.csv,
// passes.csv and events.jsonl, and in multipass the free surface
// (surface.csv, observe_surface). Shared by the DEM run (run/run.cpp) and the
// kinematic reduced model (models/kinematic.cpp), so both write the same
// files with the same meaning; the kinematic model has no surface, so it
// writes no surface.csv and NaN burials.

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "jamix/arches/events.hpp"
#include "jamix/arches/jam_monitor.hpp"
#include "jamix/dem/errors.hpp"
#include "jamix/dem/silo.hpp"
#include "jamix/study/run/fill.hpp"
#include "jamix/study/run/record_file.hpp"

namespace jamix::study {

/// Records what the silo publishes: efflux rows, multipass passes, and the
/// event log, which the jam monitor writes (valve events pass through it, so
/// it knows when an orifice is closed rather than jammed).
class Recorder : public dem::SiloObserver {
 public:
  /// passes.csv's columns. x_buried, t_buried: where and when the grain was
  /// first found more than kSurfaceLayer below the free surface above it
  /// (observe_surface), NaN when it never was (it left first, or the model
  /// has no surface): what it moved on the surface before that is the
  /// surface avalanching of its pass, what it moved after, the flow below.
  static constexpr const char* kPassesHeader =
      "id,color,t_entry,t_exit,x_entry,x_exit,state,first,x_buried,t_buried\n";
  /// [d] Depth below the free surface at which a re-inserted grain counts as
  /// buried, out of the surface's avalanches: a few grain layers. Avalanches
  /// on a pile's slope move the top layers (a surface flow a few grains deep
  /// on piles a few d high), and one re-inserted grain lands on top of the
  /// last at each exit, so the grain is buried as the surface grows over it.
  static constexpr double kSurfaceLayer = 3.0;
  /// [d] Width of the x-bins of the surface profile (surface.csv, burial).
  static constexpr double kSurfaceBin = 2.0;

  Recorder(int orifices, bool multipass, const arches::JamDetectorDef& jam)
      : exit_times(orifices), open_since(orifices, -1.0), monitor(orifices, jam, 0.0), multipass_(multipass) {}

  /// Writes what the monitor has found since the last call; a valve event
  /// gets `grains` (how many the valve froze or released) and, on closing,
  /// `below` (the ids still under the frozen region, free to leave).
  void write_events(const dem::ValveEvent* valve = nullptr) {
    for (arches::Event& ev : monitor.take_events()) {
      if (valve && (ev.kind == arches::EventKind::ValveOpen || ev.kind == arches::EventKind::ValveClose)) {
        ev.extra["grains"] = valve->grains;
        if (!valve->open) ev.extra["below"] = valve->below;
      }
      if (ev.kind == arches::EventKind::Jam) ++jams;
      std::ostringstream line;
      arches::write_event_line(line, ev);
      events.write(line.str());
    }
  }

  void on_efflux(const dem::EffluxEvent& e) override {
    efflux.write(fmt::format("{:.10g},{},{},{},{:.10g}\n", e.t, e.id, e.orifice, e.color, e.x_exit));
    exit_times[e.orifice - 1].push_back(e.t);
    monitor.on_efflux(e.t, e.orifice);
    write_events();
    if (!multipass_) return;
    auto it = entries.find(e.id);
    if (it == entries.end()) return;
    const Entry& en = it->second;
    const std::string row = fmt::format("{},{},{:.10g},{:.10g},{:.10g},{:.10g},{},{}", e.id, e.color, en.t, e.t, en.x,
                                        e.x_exit, state_during(en.t, e.t), en.first ? 1 : 0);
    passes.write(passes_with_burial_ ? fmt::format("{},{:.10g},{:.10g}\n", row, en.x_buried, en.t_buried) : row + "\n");
    entries.erase(it);
  }
  void on_insert(const dem::InsertEvent& e) override {
    if (multipass_) entries[e.id] = {e.position[0], e.t, false};
  }

  /// The free surface now (free_surface_profile, kSurfaceBin wide bins); a
  /// re-inserted grain not yet buried that lies more than kSurfaceLayer
  /// below its bin's top is buried here, now. Writes a row of surface.csv
  /// (when open): t, the mean, lowest and highest bin top, and the rms slope
  /// between neighbouring bins.
  void observe_surface(const dem::World& world, double t, double width) {
    const std::vector<double> top = free_surface_profile(world, width, kSurfaceBin);
    const int bins = static_cast<int>(top.size());
    const auto& s = world.state();
    const auto& info = world.info();
    if (multipass_)
      for (std::size_t i = 0; i < s.size(); ++i) {
        if (info.wall[i]) continue;
        const auto it = entries.find(info.id[i]);
        if (it == entries.end() || it->second.first || !std::isnan(it->second.x_buried)) continue;
        // Below the floor (z < 0) a grain is leaving, not buried.
        const double z_top = top[free_surface_bin(s.position[i][0], width, bins)];
        if (s.position[i][2] > 0.0 && std::isfinite(z_top) && z_top - s.position[i][2] > kSurfaceLayer)
          it->second.x_buried = s.position[i][0], it->second.t_buried = t;
      }
    if (!surface.is_open()) return;
    double sum = 0.0, lo = INFINITY, hi = -INFINITY, slope2 = 0.0;
    int used = 0, pairs = 0;
    for (int b = 0; b < bins; ++b) {
      if (!std::isfinite(top[b])) continue;
      sum += top[b], lo = std::min(lo, top[b]), hi = std::max(hi, top[b]), ++used;
      if (b + 1 < bins && std::isfinite(top[b + 1])) {
        const double g = (top[b + 1] - top[b]) / (width / bins);
        slope2 += g * g, ++pairs;
      }
    }
    if (used == 0) return;
    surface.write(fmt::format("{:.10g},{:.6g},{:.6g},{:.6g},{:.6g}\n", t, sum / used, lo, hi,
                              pairs ? std::sqrt(slope2 / pairs) : 0.0));
  }
  void on_valve(const dem::ValveEvent& e) override {
    monitor.on_valve(e.t, e.orifice, e.open);
    write_events(&e);
    if (!e.open) {
      open_since[e.orifice - 1] = e.t;
    } else if (open_since[e.orifice - 1] >= 0.0) {
      closures.push_back({e.orifice, open_since[e.orifice - 1], e.t});
      open_since[e.orifice - 1] = -1.0;
    }
  }

  /// Bit k-1 set when orifice k was closed at some time during [t0, t1].
  std::uint32_t state_during(double t0, double t1) const {
    std::uint32_t s = 0;
    for (const Closure& c : closures)
      if (c.from < t1 && c.to > t0) s |= 1u << (c.orifice - 1);
    for (std::size_t k = 0; k < open_since.size(); ++k)
      if (open_since[k] >= 0.0 && open_since[k] < t1) s |= 1u << k;
    return s;
  }

  /// What a checkpoint needs to carry on: open passes, closures, the
  /// monitor, the jam count and how far each file is written (flushed now).
  nlohmann::json save() {
    nlohmann::json e = nlohmann::json::array(), c = nlohmann::json::array();
    for (const auto& [id, en] : entries) e.push_back({id, en.x, en.t, en.first, en.x_buried, en.t_buried});
    for (const auto& cl : closures) c.push_back({cl.orifice, cl.from, cl.to});
    nlohmann::json saved = {{"entries", e},
                            {"closures", c},
                            {"open_since", open_since},
                            {"monitor", monitor.save()},
                            {"jams", jams},
                            {"files",
                             {{"efflux", efflux.flush()},
                              {"events", events.flush()},
                              {"passes", passes.is_open() ? passes.flush() : 0}}}};
    // Only where it is written (the DEM's multipass runs), so a restore can insist that it is there.
    if (surface.is_open()) saved["files"]["surface"] = surface.flush();
    return saved;
  }
  /// Back to a saved state: the files reopened and cut to where the
  /// checkpoint left them, the exit times read back from efflux.csv.
  /// `dir` holds the run's files; `j` is what save() returned.
  void restore(const nlohmann::json& j, const std::string& dir) {
    for (const auto& e : j.at("entries")) {
      Entry en{e[1], e[2], e[3]};
      if (e.size() >= 6 && e[4].is_number()) en.x_buried = e[4], en.t_buried = e[5];  // NaN is saved as null
      entries[e[0].get<std::int64_t>()] = en;
    }
    for (const auto& cl : j.at("closures")) closures.push_back({cl[0], cl[1], cl[2]});
    open_since = j.at("open_since").get<std::vector<double>>();
    // Indexed by orifice from here on: a wrong count or orifice would read past the end.
    const std::size_t orifices = exit_times.size();
    if (open_since.size() != orifices)
      throw InputError(fmt::format("checkpoint damaged: section 'meta': the recorder's valve times have {} entries "
                                   "for {} orifices; it cannot be resumed",
                                   open_since.size(), orifices));
    for (const Closure& c : closures)
      if (c.orifice < 1 || c.orifice > static_cast<int>(orifices))
        throw InputError(fmt::format("checkpoint damaged: section 'meta': the recorder names orifice {} of {}; it "
                                     "cannot be resumed",
                                     c.orifice, orifices));
    monitor.restore(j.at("monitor"));
    jams = j.at("jams");
    // The files last: they are cut back to the checkpoint only once the rest has been read back.
    const auto& files = j.at("files");
    efflux.reopen(dir + "/efflux.csv", files.at("efflux"));
    events.reopen(dir + "/events.jsonl", files.at("events"));
    if (multipass_) {
      passes.reopen(dir + "/passes.csv", files.at("passes"));
      // A run begun before the burial columns goes on writing the 8 its header names.
      std::ifstream header(dir + "/passes.csv");
      std::string first_line;
      std::getline(header, first_line);
      passes_with_burial_ = first_line.find(",x_buried,t_buried") != std::string::npos;
      // Checkpoints from before the surface record have no "surface" entry, and their runs no surface.csv.
      if (files.contains("surface")) surface.reopen(dir + "/surface.csv", files.at("surface"));
    }
    std::ifstream in(dir + "/efflux.csv");
    std::string line;
    std::getline(in, line);
    const int n = static_cast<int>(exit_times.size());
    while (std::getline(in, line)) {
      double t;
      long long id;
      int orifice;
      if (std::sscanf(line.c_str(), "%lf,%lld,%d", &t, &id, &orifice) == 3 && orifice >= 1 && orifice <= n)
        exit_times[orifice - 1].push_back(t);
    }
  }

  struct Entry {
    double x, t;  ///< [d], [tau] where and when the pass began
    bool first;   ///< the grain's first pass, from inside the fill
    double x_buried = std::numeric_limits<double>::quiet_NaN();  ///< [d] observe_surface
    double t_buried = std::numeric_limits<double>::quiet_NaN();  ///< [tau]
  };
  struct Closure {
    int orifice;
    double from, to;
  };

  RecordFile efflux, events, passes, surface;
  std::vector<std::vector<double>> exit_times;
  std::map<std::int64_t, Entry> entries;
  std::vector<Closure> closures;
  std::vector<double> open_since;
  arches::JamMonitor monitor;
  long jams = 0;

 private:
  bool multipass_;
  bool passes_with_burial_ = true;  // passes.csv has x_buried, t_buried (false: resumed from an older run)
};

}  // namespace jamix::study
