#include "jamix/study/models/lammps_ingest.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <memory>
#include <set>
#include <nlohmann/json.hpp>
#include <sstream>
#include <unordered_map>
#include <unordered_set>

#include "jamix/arches/arch_detection.hpp"
#include "jamix/dem/errors.hpp"
#include "jamix/dem/silo.hpp"
#include "jamix/study/analysis/flow.hpp"
#include "jamix/study/analysis/mixing.hpp"
#include "jamix/study/run/recorder.hpp"
#include "jamix/study/run/run_state.hpp"

namespace jamix::study {

namespace fs = std::filesystem;

namespace {

// The orifice a grain at x leaves by: the nearest one (dem::Silo::orifice_at's rule).
int orifice_at(const dem::SiloGeometry& g, double x) {
  const double k = std::round((x - g.edge) / g.spacing) + 1.0;
  return static_cast<int>(std::clamp(k, 1.0, static_cast<double>(g.orifices)));
}

std::string read_text(const std::string& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw InputError(fmt::format("cannot open '{}'", path));
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

}  // namespace

std::vector<dem::Snapshot> read_lammps_frames(const std::string& path, bool need_color) {
  const std::string text = read_text(path);
  std::vector<dem::Snapshot> frames;
  std::size_t at = text.find("ITEM: TIMESTEP");
  while (at != std::string::npos) {
    const std::size_t next = text.find("ITEM: TIMESTEP", at + 1);
    std::string frame = text.substr(at, next == std::string::npos ? std::string::npos : next - at);
    // The ATOMS header names the columns; the deck's colour is the custom property i_color.
    const std::size_t header = frame.find("ITEM: ATOMS");
    if (header == std::string::npos)
      throw InputError(fmt::format("{}: frame {} has no 'ITEM: ATOMS' section", path, frames.size() + 1));
    const std::size_t eol = frame.find('\n', header);
    std::string columns = frame.substr(header, eol == std::string::npos ? std::string::npos : eol - header);
    std::istringstream names(columns.substr(11));
    std::vector<std::string> list;
    for (std::string w; names >> w;) list.push_back(w);
    const bool has_color = std::find(list.begin(), list.end(), "color") != list.end();
    const auto i_color = std::find(list.begin(), list.end(), "i_color");
    if (!has_color && i_color != list.end()) {
      *i_color = "color";
      std::string fixed = "ITEM: ATOMS";
      for (const auto& w : list) fixed += " " + w;
      frame.replace(header, columns.size(), fixed);
    } else if (!has_color && need_color) {
      throw InputError(fmt::format("{}: frame {} (ITEM: ATOMS {}) has no column 'i_color' (or 'color'): ingest needs "
                                   "each grain's colour for efflux.csv and mixing.csv; dump it as the deck of jamix "
                                   "export-lammps does (fix property/atom i_color)",
                                   path, frames.size() + 1, columns.substr(std::min<std::size_t>(12, columns.size()))));
    }
    std::istringstream in(frame);
    frames.push_back(dem::read_lammps_dump(in, fmt::format("{} (frame {})", path, frames.size() + 1)));
    at = next;
  }
  return frames;
}

namespace {

struct ValveRow {
  long long step;
  int orifice;
  bool open;
  int grains;
};

struct ProtocolRow {
  long long step;
  double drop;
  long long grains;
  int period;
  long long owed;  // grains the deck's pours could not place yet
};

std::vector<ProtocolRow> read_protocol_csv(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(fmt::format("cannot open '{}': not the folder of a finished run of a jamix deck", path));
  std::string line;
  std::getline(in, line);
  if (line.rfind("step,drop,grains,period,owed", 0) != 0)
    throw InputError(fmt::format("{}: header '{}': expected 'step,drop,grains,period,owed'", path, line));
  std::vector<ProtocolRow> rows;
  long lineno = 1;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty()) continue;
    ProtocolRow r{};
    double step = 0, grains = 0, period = 0, owed = 0;
    if (std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf,%lf", &step, &r.drop, &grains, &period, &owed) != 5)
      throw InputError(fmt::format("{}:{}: '{}': expected step,drop,grains,period,owed", path, lineno, line));
    r.owed = std::llround(owed);
    r.step = std::llround(step);
    r.grains = std::llround(grains);
    r.period = static_cast<int>(std::lround(period));
    rows.push_back(r);
  }
  if (rows.empty()) throw InputError(fmt::format("{}: no rows: the LAMMPS run did not start", path));
  return rows;
}

std::vector<ValveRow> read_valves_csv(const std::string& path, int orifices) {
  std::vector<ValveRow> rows;
  std::ifstream in(path);
  if (!in) return rows;
  std::string line;
  std::getline(in, line);
  long lineno = 1;
  while (std::getline(in, line)) {
    ++lineno;
    if (line.empty()) continue;
    double step = 0, grains = 0;
    int k = 0;
    char action[16] = {};
    if (std::sscanf(line.c_str(), "%lf,%d,%15[a-z],%lf", &step, &k, action, &grains) != 4 || k < 1 || k > orifices ||
        (std::string(action) != "open" && std::string(action) != "close"))
      throw InputError(fmt::format("{}:{}: '{}': expected step,orifice (1 to {}),open|close,grains", path, lineno,
                                   line, orifices));
    rows.push_back({std::llround(step), k, std::string(action) == "open", static_cast<int>(std::lround(grains))});
  }
  return rows;
}

// Frames in DIR/frames, by step (the file name silo.<step>.dump).
std::map<long long, std::string> frame_files(const fs::path& dir) {
  std::map<long long, std::string> files;
  if (!fs::is_directory(dir)) throw InputError(fmt::format("{}: no frames folder: not the folder of a run of a jamix deck", dir.string()));
  for (const auto& e : fs::directory_iterator(dir)) {
    const std::string name = e.path().filename().string();
    long long step = 0;
    char tail[8] = {};
    if (std::sscanf(name.c_str(), "silo.%lld.%7s", &step, tail) == 2 && std::string(tail) == "dump")
      files[step] = e.path().string();
  }
  return files;
}

}  // namespace

LammpsIngestReport ingest_lammps(const Scene& scene, const std::string& deck_dir, const std::string& out_dir,
                                 std::ostream& log) {
  const fs::path deck(deck_dir);
  nlohmann::json plan;
  {
    const std::string file = (deck / "jamix_deck.json").string();
    std::ifstream in(file);
    if (!in)
      throw InputError(fmt::format("cannot open '{}': DIR must be a deck written by jamix export-lammps", file));
    plan = nlohmann::json::parse(in, nullptr, false);
    if (plan.is_discarded() || !plan.contains("dt") || !plan.contains("scene"))
      throw InputError(fmt::format("{}: not the jamix_deck.json of jamix export-lammps", file));
  }
  // The scene gives what to measure; the silo must be the one the deck ran.
  const nlohmann::json silo_here = scene.to_json().at("silo"), silo_deck = plan.at("scene").at("silo");
  for (const auto& [key, value] : silo_deck.items())
    if (!silo_here.contains(key) || silo_here.at(key) != value)
      throw InputError(fmt::format("--scene {}: silo.{} = {} but the deck in {} was exported with {}: give the scene "
                                   "that was exported",
                                   scene.source, key, silo_here.contains(key) ? silo_here.at(key).dump() : "(none)",
                                   deck_dir, value.dump()));
  const double dt = plan.at("dt").get<double>();
  const double period_z = plan.value("period_z", 0.0);
  const auto& g = scene.silo.geometry;
  const int n = g.orifices;
  const bool multipass = scene.run.feed == dem::FeedMode::Multipass;
  const bool fall = multipass && period_z > 0.0;
  const bool surface = multipass && !fall;
  // surface_reinsert = rest: each leaver is moved back (multipass: same id), or replaced
  // (single pass: a new id), by the check that found it, at the same step in inserts.dump.
  // Decks from before the option poured at the next check, and single-pass decks from before
  // reinsert.py was written for them poured whatever the option said.
  const bool at_rest = plan.value("surface_reinsert", "pour") == "rest" &&
                       (surface || (!multipass && fs::exists(deck / "reinsert.py")));
  const bool passes = multipass && scene.observe.passes;

  const auto protocol = read_protocol_csv((deck / "protocol.csv").string());
  const auto valves = read_valves_csv((deck / "valves.csv").string(), n);
  const auto exits = read_lammps_frames((deck / "exits.dump").string(), true);
  const auto inserts = read_lammps_frames((deck / "inserts.dump").string(), true);
  // One frame per valve close, in valves.csv's order: the grains below the floor there.
  const auto valve_below = fs::exists(deck / "valve_below.dump")
                               ? read_lammps_frames((deck / "valve_below.dump").string(), false)
                               : std::vector<dem::Snapshot>{};
  std::size_t next_below = 0;
  const auto frames = frame_files(deck / "frames");
  if (frames.empty() || frames.begin()->first != 0)
    throw InputError(fmt::format("{}/frames: no frame at step 0 (silo.0.dump): the run's start is needed for the "
                                 "mixing reference and the first passes",
                                 deck_dir));
  const long long last_step = protocol.back().step;
  std::map<long long, double> drop_at;
  for (const auto& r : protocol) drop_at[r.step] = r.drop;

  fs::create_directories(out_dir);
  const auto path = [&](const char* name) { return (fs::path(out_dir) / name).string(); };
  Recorder recorder(n, passes, {scene.jamming.jam_time, scene.jamming.settled_kinetic_energy});
  recorder.efflux.create(path("efflux.csv"), "t,id,orifice,color,x_exit\n");
  recorder.events.create(path("events.jsonl"), "");
  // No World to look at the surface: burials stay NaN, and no surface.csv.
  if (passes) recorder.passes.create(path("passes.csv"), Recorder::kPassesHeader);

  // The start: the mixing reference and every grain's first pass.
  // One frame per file; the deck's frames carry i_color (read_lammps_frames refuses them without).
  auto read_frame = [](const std::string& file) {
    auto list = read_lammps_frames(file, true);
    if (list.size() != 1) throw InputError(fmt::format("{}: {} frames: a frame file of the deck holds one", file, list.size()));
    return std::move(list.front());
  };
  const dem::Snapshot first = read_frame(frames.begin()->second);
  arches::require_dump_of_silo(first, scene.silo, arches::ArchDetectionDef{}, frames.begin()->second, scene.source);
  std::unique_ptr<MixingMeter> mixer;
  RecordFile mixing_file, mixing_boxes_file;
  if (scene.observe.mixing) {
    mixer = std::make_unique<MixingMeter>(
        MixingMeterDef{scene.mixing.heights, scene.mixing.box_height, scene.mixing.box_width}, g, first);
    mixing_file.create(path("mixing.csv"), mixing_csv_header(scene));
    mixing_boxes_file.create(path("mixing_boxes.csv"), mixing_boxes_csv_header(scene));
  }
  if (passes)
    for (std::size_t i = 0; i < first.size(); ++i)
      if (!first.is_frozen(i)) recorder.entries[first.id[i]] = {first.position[i][0], 0.0, true};

  // Every step at which something happened, in the deck's order within a check:
  // poured grains coloured, valves, exits, the frame.
  std::map<long long, std::vector<const dem::Snapshot*>> inserts_at, exits_at;
  for (const auto& s : inserts) inserts_at[s.timestep].push_back(&s);
  for (const auto& s : exits) exits_at[s.timestep].push_back(&s);
  std::map<long long, std::vector<ValveRow>> valves_at;
  for (const auto& v : valves) valves_at[v.step].push_back(v);
  std::set<long long> steps;
  for (const auto& m : {&inserts_at, &exits_at})
    for (const auto& [s, _] : *m) steps.insert(s);
  for (const auto& [s, _] : valves_at) steps.insert(s);
  for (const auto& [s, _] : frames) steps.insert(s);

  LammpsIngestReport report;
  // Multipass, surface: a poured grain is its leaver's next pass. Leavers wait
  // by colour; a pour of colour c takes the waiting leaver of colour c nearest
  // in x (the cells of other orifices are a spacing away).
  std::unordered_map<std::int64_t, std::int64_t> grain_of;  // LAMMPS id -> jamix grain id
  std::vector<std::vector<std::pair<std::int64_t, double>>> waiting(n);  // (grain, x_exit)
  auto grain = [&](std::int64_t id) {
    const auto it = grain_of.find(id);
    return it == grain_of.end() ? id : it->second;
  };
  long long placed = 0, left = 0;
  long next_mixing_k = 0, next_jam_k = 1;
  long jam_checks = 0, arch_detections = 0;
  double t_last_row = -1.0;
  const arches::ArchDetectionDef arch_def;
  std::vector<long long> grains_series;

  // A grain put back takes the waiting leaver of its colour with its own id (surface_reinsert =
  // rest: the leaver itself), else the one nearest in x (a pour: a new grain).
  auto record_inserts = [&](long long step, double t) {
    for (const dem::Snapshot* s : inserts_at[step])
      for (std::size_t i = 0; i < s->size(); ++i) {
        ++report.inserts;
        ++placed;
        const int c = s->color[i];
        std::int64_t id = s->id[i];
        if (surface && c >= 0 && c < n && !waiting[c].empty()) {
          auto& w = waiting[c];
          const double x = s->position[i][0];
          auto best = at_rest ? std::find_if(w.begin(), w.end(), [&](const auto& a) { return a.first == grain(id); })
                              : w.end();
          if (best == w.end())
            best = std::min_element(w.begin(), w.end(), [&](const auto& a, const auto& b) {
              return std::fabs(a.second - x) < std::fabs(b.second - x);
            });
          report.reinsert_dx_max = std::max(report.reinsert_dx_max, std::fabs(best->second - x));
          report.reinsert_dx_mean += std::fabs(best->second - x);
          ++report.reinserts;
          id = best->first;
          w.erase(best);
        }
        grain_of[s->id[i]] = id;
        recorder.on_insert(dem::InsertEvent{t, id, c, s->position[i], multipass});
      }
  };

  for (const long long step : steps) {
    if (step > last_step) break;  // frames of an older run left in the folder
    const double t = step * dt;
    if (!at_rest) record_inserts(step, t);
    for (const ValveRow& v : valves_at[step]) {
      std::vector<std::int64_t> below;
      if (!v.open && next_below < valve_below.size()) {
        const dem::Snapshot& b = valve_below[next_below++];
        if (b.timestep != step)
          throw InputError(fmt::format("{}/valve_below.dump: frame {} is at step {} but valves.csv's close of orifice "
                                       "{} is at step {}: the two files are of different runs",
                                       deck_dir, next_below, b.timestep, v.orifice, step));
        for (const std::int64_t id : b.id) below.push_back(grain(id));
      }
      recorder.on_valve(dem::ValveEvent{t, v.orifice, v.open, v.grains, std::move(below)});
    }
    for (const dem::Snapshot* s : exits_at[step])
      for (std::size_t i = 0; i < s->size(); ++i) {
        ++report.exits;
        ++left;
        const Vec3& x = s->position[i];
        const std::int64_t id = grain(s->id[i]);
        const dem::EffluxEvent e{t, id, orifice_at(g, x[0]), s->color[i], x[0]};
        recorder.on_efflux(e);
        if (surface && e.color >= 0 && e.color < n) waiting[e.color].push_back({id, x[0]});
        if (fall) {
          // Its next pass starts where it reappears: one period up (dem::Silo::stage_exits_periodic).
          recorder.on_insert(dem::InsertEvent{t, id, e.color, Vec3(x[0], x[1], x[2] + period_z), true});
          ++placed;
        }
      }
    if (at_rest) record_inserts(step, t);
    if (const auto f = frames.find(step); f != frames.end()) {
      const dem::Snapshot snap = step == 0 ? first : read_frame(f->second);
      ++report.frames;
      if (scene.observe.events && t + 1e-9 >= next_jam_k * scene.jamming.check_every) {
        // As run.cpp's check_jams: arch graphs only for orifices quiet for jam_time.
        ++jam_checks;
        if (!recorder.monitor.jam_candidates(t).empty()) {
          recorder.monitor.advance(t, [&](int k) {
            ++arch_detections;
            return arches::BlockCheck{arches::detect_arch(snap, g, arch_def, k),
                                      arches::window_kinetic_energy(snap, g, arch_def, k)};
          });
          recorder.write_events();
        }
        while (t + 1e-9 >= next_jam_k * scene.jamming.check_every) ++next_jam_k;
      }
      const bool last = step == last_step || std::next(frames.find(step)) == frames.end();
      if (mixer && (t + 1e-9 >= next_mixing_k * scene.mixing.every || last) && t != t_last_row) {
        const MixingMeasurement m = mixer->measure_detail(snap);
        const auto d = drop_at.lower_bound(step);
        const double drop = d == drop_at.end() ? protocol.back().drop : d->second;
        mixing_file.write(mixing_csv_row(t, drop, m.M));
        mixing_boxes_file.write(mixing_boxes_csv_row(t, drop, m.phi));
        t_last_row = t;
        while (t + 1e-9 >= next_mixing_k * scene.mixing.every) ++next_mixing_k;
      }
    }
  }
  for (const auto& w : waiting) report.feed_missing += static_cast<long>(w.size());
  if (scene.run.feed == dem::FeedMode::SinglePass) report.feed_missing = left - placed;
  // The last check's leavers are in flight (poured at the next check, which never came).
  if (const auto e = exits_at.find(last_step);
      e != exits_at.end() && !fall && !at_rest && scene.run.feed != dem::FeedMode::None)
    for (const dem::Snapshot* s : e->second) report.feed_missing -= static_cast<long>(s->size());
  report.owed_at_end = static_cast<long>(protocol.back().owed);
  if (report.reinserts > 0) report.reinsert_dx_mean /= static_cast<double>(report.reinserts);
  if (report.feed_missing != report.owed_at_end)
    log << fmt::format("jamix: warning: {} leavers were not replaced by the end, but the deck says it owed {}: some "
                       "poured grains were not matched to their leavers\n",
                       report.feed_missing, report.owed_at_end);
  report.steps = last_step;
  report.time = last_step * dt;
  report.drop = protocol.back().drop;

  const double t_end = report.time;
  nlohmann::json summary = flow_summary(recorder.exit_times, t_end);
  summary.update({{"source", "lammps"},
                  {"deck", deck_dir},
                  {"scene", scene.to_json()},
                  {"grains", protocol.back().grains},
                  {"steps", last_step},
                  {"dt", dt},
                  {"time", t_end},
                  {"t_start", 0.0},
                  {"t_end", t_end},
                  {"drop", report.drop},
                  {"mean_vz", t_end > 0 ? report.drop / t_end : 0.0},
                  {"periods", scene.protocol.kind == ProtocolKind::Controlled ? protocol.back().period + 1 : 0},
                  {"orifices", n},
                  {"jams", recorder.jams},
                  {"jam_checks", jam_checks},
                  {"arch_detections", arch_detections},
                  {"frames", report.frames},
                  {"exits_recorded", report.exits},
                  {"inserts", report.inserts},
                  {"feed_missing", report.feed_missing},
                  {"ended_because", "planned end (the deck's)"},
                  {"notes",
                   {{"source", "a LAMMPS run of a jamix export-lammps deck, read by jamix ingest-lammps"},
                    {"mean_vz", "drop / time: the deck's mean drop (<-v_z> over grains above the floor at each check)"},
                    {"flow_rate", "grains per tau per orifice over flow_window (first 10 % left out); error from "
                                  "10 block means"},
                    {"events", "jams and unjams found in the frames (every frame_checks checks) by jamix's arch "
                               "detector; valve events from valves.csv and valve_below.dump"}}}});
  if (surface) {
    summary["reinserts"] = report.reinserts;
    summary["reinsert_dx_max"] = report.reinsert_dx_max;
    summary["reinsert_dx_mean"] = report.reinsert_dx_mean;
  }
  recorder.efflux.flush();
  recorder.events.flush();
  if (recorder.passes.is_open()) recorder.passes.flush();
  if (mixing_file.is_open()) mixing_file.flush();
  if (mixing_boxes_file.is_open()) mixing_boxes_file.flush();
  std::ofstream(path("summary.json")) << summary.dump(2) << "\n";
  std::string flows;
  for (std::size_t k = 0; k < summary["flow_rate"].size(); ++k)
    flows += fmt::format(" {}: {:.3f} +- {:.3f}", k + 1, summary["flow_rate"][k].get<double>(),
                         summary["flow_rate_err"][k].get<double>());
  log << fmt::format("jamix: ingested {}: {} frames up to t = {:.2f} tau (mean drop {:.2f} d), {} exits, {} jams; "
                     "flow rate per orifice [grains/tau]{}\n",
                     deck_dir, report.frames, t_end, report.drop, report.exits, recorder.jams, flows);
  if (report.feed_missing != 0)
    log << fmt::format("jamix: {} leavers were still waiting for a pour at the end (the deck's pours found no room "
                       "yet; see README.txt)\n",
                       report.feed_missing);
  log << fmt::format("jamix: wrote {}/summary.json, efflux.csv, events.jsonl{}{}\n", out_dir,
                     mixer ? ", mixing.csv, mixing_boxes.csv" : "", passes ? ", passes.csv" : "");
  return report;
}

void import_lammps_efflux(const Scene& scene, const std::string& dump_path, const std::string& colors_csv,
                          const std::string& out_dir, std::ostream& log) {
  std::unordered_map<long long, int> color;
  if (!colors_csv.empty()) {
    std::ifstream in(colors_csv);
    if (!in) throw InputError(fmt::format("cannot open '{}'", colors_csv));
    std::string line;
    std::getline(in, line);
    long long id;
    int c;
    while (std::getline(in, line))
      if (std::sscanf(line.c_str(), "%lld,%d", &id, &c) == 2) color[id] = c;
  }
  std::ifstream in(dump_path);
  if (!in) throw InputError(fmt::format("cannot open LAMMPS efflux dump '{}'", dump_path));
  const double dt = scene.time_step();
  const auto& g = scene.silo.geometry;
  fs::create_directories(out_dir);
  std::ofstream efflux(fs::path(out_dir) / "efflux.csv");
  efflux << "t,id,orifice,color,x_exit\n";
  std::vector<std::vector<double>> exit_times(g.orifices);
  std::unordered_set<long long> previous, current;
  std::string line;
  long long step = 0;
  double t_end = 0.0;
  long frames = 0;
  while (std::getline(in, line)) {
    if (line.rfind("ITEM: TIMESTEP", 0) == 0) {
      std::getline(in, line);
      step = std::stoll(line);
    } else if (line.rfind("ITEM: NUMBER OF ATOMS", 0) == 0) {
      std::getline(in, line);
      const long n = std::stol(line);
      for (int b = 0; b < 4; ++b) std::getline(in, line);  // BOX BOUNDS and its 3 lines
      std::getline(in, line);                              // ITEM: ATOMS id x y z
      if (line.rfind("ITEM: ATOMS id x y z", 0) != 0)
        throw InputError(fmt::format("{}: expected 'ITEM: ATOMS id x y z', found '{}'", dump_path, line));
      current.clear();
      const double t = step * dt;
      t_end = t;
      for (long r = 0; r < n; ++r) {
        std::getline(in, line);
        long long id;
        double x, y, z;
        if (std::sscanf(line.c_str(), "%lld %lf %lf %lf", &id, &x, &y, &z) != 4)
          throw InputError(fmt::format("{}: bad atom row '{}'", dump_path, line));
        current.insert(id);
        if (frames > 0 && !previous.count(id)) {
          const int k = orifice_at(g, x);
          const auto it = color.find(id);
          efflux << fmt::format("{:.10g},{},{},{},{:.10g}\n", t, id, k, it == color.end() ? -1 : it->second, x);
          exit_times[k - 1].push_back(t);
        }
      }
      std::swap(previous, current);
      ++frames;
    }
  }
  if (frames < 2) throw InputError(fmt::format("{}: fewer than two frames: nothing to measure", dump_path));
  nlohmann::json summary = flow_summary(exit_times, t_end);
  summary["source"] = "lammps";
  summary["dump"] = dump_path;
  summary["time"] = t_end;
  summary["frames"] = frames;
  std::ofstream(fs::path(out_dir) / "summary.json") << summary.dump(2) << "\n";
  log << fmt::format("jamix: {} frames up to t = {:.1f} tau; wrote {}/efflux.csv and summary.json\n", frames, t_end,
                     out_dir);
}

}  // namespace jamix::study
