#pragma once
// The run's recorder: what a silo publishes, written to efflux.csv,
// passes.csv and events.jsonl. Shared by the DEM run (run/run.cpp) and the
// kinematic reduced model (models/kinematic.cpp), so both write the same
// files with the same meaning.

#include <fmt/format.h>

#include <cstdint>
#include <cstdio>
#include <fstream>
#include <map>
#include <sstream>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "jamix/arches/events.hpp"
#include "jamix/arches/jam_monitor.hpp"
#include "jamix/dem/errors.hpp"
#include "jamix/dem/silo.hpp"
#include "jamix/study/run/record_file.hpp"

namespace jamix::study {

/// Records what the silo publishes: efflux rows, multipass passes, and the
/// event log, which the jam monitor writes (valve events pass through it, so
/// it knows when an orifice is closed rather than jammed).
class Recorder : public dem::SiloObserver {
 public:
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
    passes.write(fmt::format("{},{},{:.10g},{:.10g},{:.10g},{:.10g},{},{}\n", e.id, e.color, it->second.t, e.t,
                             it->second.x, e.x_exit, state_during(it->second.t, e.t), it->second.first ? 1 : 0));
    entries.erase(it);
  }
  void on_insert(const dem::InsertEvent& e) override {
    if (multipass_) entries[e.id] = {e.position[0], e.t, false};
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
    for (const auto& [id, en] : entries) e.push_back({id, en.x, en.t, en.first});
    for (const auto& cl : closures) c.push_back({cl.orifice, cl.from, cl.to});
    return {{"entries", e},
            {"closures", c},
            {"open_since", open_since},
            {"monitor", monitor.save()},
            {"jams", jams},
            {"files",
             {{"efflux", efflux.flush()},
              {"events", events.flush()},
              {"passes", passes.is_open() ? passes.flush() : 0}}}};
  }
  /// Back to a saved state: the files reopened and cut to where the
  /// checkpoint left them, the exit times read back from efflux.csv.
  /// `dir` holds the run's files; `j` is what save() returned.
  void restore(const nlohmann::json& j, const std::string& dir) {
    for (const auto& e : j.at("entries")) entries[e[0].get<std::int64_t>()] = {e[1], e[2], e[3]};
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
    if (multipass_) passes.reopen(dir + "/passes.csv", files.at("passes"));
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
    double x, t;
    bool first;
  };
  struct Closure {
    int orifice;
    double from, to;
  };

  RecordFile efflux, events, passes;
  std::vector<std::vector<double>> exit_times;
  std::map<std::int64_t, Entry> entries;
  std::vector<Closure> closures;
  std::vector<double> open_since;
  arches::JamMonitor monitor;
  long jams = 0;

 private:
  bool multipass_;
};

}  // namespace jamix::study
