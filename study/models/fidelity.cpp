#include "jamix/study/models/fidelity.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <numeric>
#include <ostream>
#include <set>
#include <sstream>
#include <unordered_map>

#include "jamix/arches/jamstats.hpp"
#include "jamix/dem/errors.hpp"
#include "jamix/dem/snapshot.hpp"
#include "jamix/mapping/passes_io.hpp"
#include "jamix/study/analysis/map_compare.hpp"
#include "jamix/study/analysis/steady_state.hpp"
#include "jamix/study/models/kinematic.hpp"
#include "jamix/study/plot/plot.hpp"
#include "jamix/study/run/size_estimate.hpp"

namespace jamix::study {

namespace fs = std::filesystem;

namespace {

nlohmann::json read_summary(const std::string& dir) {
  std::ifstream in(fs::path(dir) / "summary.json");
  if (!in) throw InputError(fmt::format("{}: no summary.json (the run has not finished)", dir));
  nlohmann::json j;
  in >> j;
  return j;
}

bool relative_error(const std::string& observable) { return observable == "flow_rate" || observable == "avalanche"; }

int level_index(const std::string& level) {
  const auto& ls = fidelity_levels();
  for (std::size_t i = 0; i < ls.size(); ++i)
    if (ls[i].name == level) return static_cast<int>(i);
  return -1;
}

/// A level that runs the DEM (every level above the kinematic model); `level` is a known name.
bool dem_level(const std::string& level) { return fidelity_levels()[static_cast<std::size_t>(level_index(level))].dem; }

std::string level_list() {
  std::string s;
  for (const auto& l : fidelity_levels()) s += (s.empty() ? "" : ", ") + l.name;
  return s;
}

/// The requested observables of a scene.
std::vector<std::string> requested(const Scene& scene) {
  std::vector<std::string> r;
  if (scene.observe.flow) r.push_back("flow_rate");
  if (scene.observe.mixing) r.insert(r.end(), {"M_mean", "M_end", "M_s"});
  if (scene.observe.events) r.insert(r.end(), {"jam_rate", "avalanche"});
  if (scene.observe.passes && scene.run.feed == dem::FeedMode::Multipass) r.push_back("M_cycle");
  return r;
}

}  // namespace

// The map predicts from a DEM run's own passes, so it has no scene run of its own.
constexpr const char* kMapRunsInsideFidelity =
    "the map is learned from a DEM run's first passes and predicts the cycles after them; it cannot run a scene "
    "alone (jamix fidelity measures it; jamix map learn RUN_DIR uses it)";

std::string level_not_applicable(const Scene& scene, const std::string& level, const LadderDef& ladder) {
  const int i = level_index(level);
  if (i < 0) return fmt::format("'{}' is not a fidelity level (levels: {})", level, level_list());
  if (level == "map" && scene.run.feed != dem::FeedMode::Multipass)
    return "the map level predicts multipass mixing only (silo.feed is not \"multipass\")";
  if (fidelity_levels()[static_cast<std::size_t>(i)].short_column && scene.observe.mixing) {
    const double top = std::min(scene.silo.fill_height, ladder.short_column);
    for (double h : scene.mixing.heights)
      if (h + 0.5 * scene.mixing.box_height > top)
        return fmt::format("the mixing box at {} d does not fit in the short column ({} d)", h, top);
  }
  return "";
}

Scene scene_at_level(const Scene& scene, const std::string& level, const LadderDef& ladder) {
  if (const std::string why = level_not_applicable(scene, level, ladder); !why.empty())
    throw InputError(fmt::format("fidelity = \"{}\": {}", level, why));
  if (level == "map")
    throw InputError(fmt::format("fidelity = \"map\": {}", kMapRunsInsideFidelity));
  Scene s = scene;
  s.fidelity = level;
  if (level == "kinematic") return s;
  const FidelityLevel& l = fidelity_levels()[static_cast<std::size_t>(level_index(level))];
  s.contact.kn = l.kn;
  s.contact.gamma_n = 50.0 * std::sqrt(l.kn / 2e6);  // e = exp(-gamma_n t_c / 2) stays that of the paper
  s.dt.reset();                                       // the automatic step t_c / steps_per_collision
  s.steps_per_collision = l.steps_per_collision;
  if (l.short_column) s.silo.fill_height = std::min(s.silo.fill_height, ladder.short_column);
  if (l.disks) s.silo.geometry.thickness = 0.0;
  s.validate();
  return s;
}

// ------------------------------------------------------------ measuring one run

namespace {

/// Rows of a CSV file below its header line (blank lines not counted).
double data_rows(const fs::path& file) {
  std::ifstream in(file);
  std::string line;
  std::getline(in, line);
  double rows = 0.0;
  while (std::getline(in, line)) rows += line.empty() ? 0 : 1;
  return rows;
}

}  // namespace

nlohmann::json measure_run(const std::string& dir, double window, int cycles) {
  const fs::path d(dir);
  const nlohmann::json s = read_summary(dir);
  nlohmann::json m = nlohmann::json::object();
  const double L = s["scene"]["silo"]["width"].get<double>();
  const bool kinematic = s.value("model", "dem") == "kinematic";
  double per_area = 0.0;  // grains per d^2 of the x-z plane
  if (kinematic) {
    per_area = s["kinematic"]["grains_per_area"].get<double>();
  } else {
    const double h = s["fill"]["surface_height"].get<double>();
    per_area = s["grains"].get<double>() / (L * h);
  }
  double total = 0.0;
  for (const auto& w : s["flow_rate"]) total += w.get<double>();
  m["flow_rate"] = total / per_area;
  m["grains_per_area"] = per_area;
  const double t_end = s["t_end"].get<double>();
  const int orifices = s["orifices"].get<int>();
  const double jams = s.value("jams", 0.0);
  if (t_end > 0) m["jam_rate"] = jams / (orifices * t_end);
  if (jams > 0) m["avalanche"] = data_rows(d / "efflux.csv") / jams;
  // Seconds of CPU per d of mean drop (the discharge only) and the fill's.
  const double drop = s["drop"].get<double>();
  const double cpu = s["wall_s"].get<double>() * s.value("threads", 1);
  if (drop > 0) m["cost_per_drop"] = cpu / drop;
  m["fill_s"] = s.contains("fill") ? s["fill"].value("wall_s", 0.0) : 0.0;
  m["drop"] = drop;

  // Multipass: CPU seconds per cycle (passes per grain) and M after each grain's `cycles`-th pass.
  if (s["scene"]["silo"].value("feed", "") == "multipass" && fs::exists(d / "passes.csv")) {
    const double per_grain = data_rows(d / "passes.csv") / std::max(1.0, s["grains"].get<double>());
    if (per_grain > 0) m["cost_per_cycle"] = cpu / per_grain;
    m["cycles"] = per_grain;
    if (cycles > 0) {
      const CycleMixing cm = mixing_per_cycle(dir, cycles);
      if (static_cast<int>(cm.M.size()) > cycles) m["M_cycle"] = cm.M[cycles];
    }
  }

  std::ifstream mix(d / "mixing.csv");
  if (mix && window > 0.0) {
    std::string line;
    std::getline(mix, line);
    std::vector<double> dr, M;
    while (std::getline(mix, line)) {
      double t, x, y;
      if (std::sscanf(line.c_str(), "%lf,%lf,%lf", &t, &x, &y) == 3) dr.push_back(x), M.push_back(y);
    }
    if (!dr.empty() && dr.back() >= 0.98 * window) {
      // Piecewise-linear M(drop), averaged over [a, b] on a fine grid.
      auto at = [&](double x) {
        const auto it = std::lower_bound(dr.begin(), dr.end(), x);
        if (it == dr.begin()) return M.front();
        if (it == dr.end()) return M.back();
        const std::size_t j = static_cast<std::size_t>(it - dr.begin());
        const double f = (x - dr[j - 1]) / std::max(dr[j] - dr[j - 1], 1e-12);
        return M[j - 1] + f * (M[j] - M[j - 1]);
      };
      auto mean = [&](double a, double b) {
        const int n = 400;
        double sum = 0.0;
        for (int k = 0; k < n; ++k) sum += at(a + (k + 0.5) * (b - a) / n);
        return sum / n;
      };
      m["M_mean"] = mean(0.0, window);
      m["M_end"] = mean(0.8 * window, window);
      // M_s by the paper's rule (steady_state.hpp) over the run's whole curve; absent when the rule finds no
      // steady state (a curve still rising, or too noisy for a 1 % window of a quarter of the run).
      try {
        const SteadyStateResult ss = steady_state(dr, M);
        if (ss.steady && ss.M_s) m["M_s"] = *ss.M_s;
      } catch (const InputError&) {
        // Too few points for the degree-10 fit: no M_s.
      }
    }
  }
  return m;
}

// ------------------------------------------------------------ the study

void FidelityDef::validate() const {
  if (scene.empty()) throw InputError("fidelity: give the scene: jamix fidelity SCENE.toml --out DIR");
  if (out.empty()) throw InputError("fidelity: --out DIR is required");
  if (seeds.empty()) throw InputError("fidelity: --seeds needs at least one seed");
  for (const auto& l : levels)
    if (level_index(l) < 0) throw InputError(fmt::format("fidelity: --levels names '{}'; levels: {}", l, level_list()));
  if (!(budget_s > 0.0)) throw InputError(fmt::format("fidelity: --budget {}: must be positive seconds", budget_s));
  if (!(speed > 0.0)) throw InputError(fmt::format("fidelity: --speed {}: must be positive grain-steps/s", speed));
  if (!(ladder.short_column >= 4.0))
    throw InputError(fmt::format("fidelity: --short-column {}: must be >= 4 d", ladder.short_column));
  if (kinematic_transport != "literature" && kinematic_transport != "fitted")
    throw InputError(fmt::format("fidelity: --kinematic-transport {}: must be literature or fitted", kinematic_transport));
  if (shard_count < 1 || shard_index < 0 || shard_index >= shard_count)
    throw InputError(fmt::format("fidelity: --shard {}/{}: need 0 <= i < n", shard_index, shard_count));
}

namespace {

struct Stat {
  double mean = 0.0, se = 0.0;
  int n = 0;
  bool has_se() const { return n >= 2; }
};

Stat stat_of(const std::vector<double>& v) {
  Stat s;
  s.n = static_cast<int>(v.size());
  if (v.empty()) return s;
  s.mean = std::accumulate(v.begin(), v.end(), 0.0) / s.n;
  if (s.n >= 2) {
    double ss = 0.0;
    for (double x : v) ss += (x - s.mean) * (x - s.mean);
    s.se = std::sqrt(ss / (s.n - 1) / s.n);
  }
  return s;
}

std::string seed_dir(const FidelityDef& def, const std::string& level, std::uint64_t seed) {
  return (fs::path(def.out) / level / fmt::format("seed{}", seed)).string();
}

bool finished(const std::string& dir) { return fs::exists(fs::path(dir) / "summary.json"); }

/// A run's grain moves for the kinematic fit. Single pass: every mobile
/// grain of the first snapshot, to where it was in the last (if it came
/// down at least 1 d) or to the floor when it left (efflux.csv): taking the
/// survivors alone would keep only the slow grains. Multipass: every pass after a grain's
/// first, with no orifice closed or jammed during it, from the free surface
/// (the fill's surface height) to the floor.
std::vector<TransportSample> transport_samples(const std::string& dir) {
  const nlohmann::json sm = read_summary(dir);
  std::vector<TransportSample> out;
  if (sm.at("scene").at("silo").value("feed", "") == "multipass") {
    const fs::path f = fs::path(dir) / "passes.csv";
    if (!fs::exists(f)) return out;
    const double top = sm.at("fill").at("surface_height").get<double>();
    const mapping::PassFile passes = mapping::read_passes_csv_file(f.string());
    for (std::size_t k = 0; k < passes.passes.size(); ++k) {
      const auto& p = passes.passes[k];
      if (passes.first[k] || p.state != 0 || !(p.t_exit > p.t_entry)) continue;
      out.push_back({p.x_entry, top, p.x_exit, 0.0, p.t_exit - p.t_entry});
    }
    return out;
  }
  const fs::path a = fs::path(dir) / "snapshots" / "silo_initial.dump", b = fs::path(dir) / "snapshots" / "silo_final.dump";
  if (!fs::exists(a) || !fs::exists(b)) return out;
  const dem::Snapshot s0 = dem::read_lammps_dump_file(a.string()), s1 = dem::read_lammps_dump_file(b.string());
  std::unordered_map<std::int64_t, std::size_t> at_end;
  for (std::size_t i = 0; i < s1.size(); ++i)
    if (!s1.is_frozen(i)) at_end[s1.id[i]] = i;
  const double dt = s1.time - s0.time;
  if (!(dt > 0.0)) return out;
  // Grains that left: their exit (efflux.csv: t, id, orifice, color, x_exit).
  std::unordered_map<std::int64_t, std::pair<double, double>> exits;
  std::ifstream ef(fs::path(dir) / "efflux.csv");
  for (const arches::EffluxRecord& e : arches::read_efflux_csv(ef, (fs::path(dir) / "efflux.csv").string()))
    exits[e.id] = {e.t, e.x_exit};
  for (std::size_t i = 0; i < s0.size(); ++i) {
    if (s0.is_frozen(i)) continue;
    const Vec3 p0 = s0.position[i];
    if (p0.z() < 1.0) continue;  // already in the orifice's throat
    if (const auto it = at_end.find(s0.id[i]); it != at_end.end()) {
      const Vec3 p1 = s1.position[it->second];
      if (p1.z() > 0.5 && p0.z() - p1.z() >= 1.0) out.push_back({p0.x(), p0.z(), p1.x(), p1.z(), dt});
    } else if (const auto e = exits.find(s0.id[i]); e != exits.end() && e->second.first > s0.time) {
      out.push_back({p0.x(), p0.z(), e->second.second, 0.0, e->second.first - s0.time});
    }
  }
  return out;
}

/// Fits the kinematic model to the reference runs: density, flow rate per
/// orifice, (when they jammed) the Markov rates, and (when the flow was
/// steady) B and b_p to the grains' moves.
Scene fit_kinematic(const Scene& base, const FidelityDef& def, const std::string& reference,
                    const std::vector<std::string>& ref_dirs, nlohmann::json& fit, std::ostream& log) {
  Scene s = scene_at_level(base, "kinematic", def.ladder);
  const int n_o = base.silo.geometry.orifices;
  std::vector<double> per_area, flow(n_o, 0.0);
  long jams = 0;
  for (const auto& dir : ref_dirs) {
    const nlohmann::json sm = read_summary(dir);
    const double L = sm["scene"]["silo"]["width"].get<double>();
    const double n = sm["grains"].get<double>() / (L * sm["fill"]["surface_height"].get<double>());
    per_area.push_back(n);
    // Flow while flowing (open and not jammed), per area, at the kinematic column's density:
    // the run's flow rate over its flow window (the start-up left out) divided by the fraction
    // of that window the orifice was flowing (its avalanches, from events.jsonl). The mean rate
    // alone would count the time a valve held an orifice shut and halve a controlled outer one.
    const double w0 = sm.at("flow_window").at(0).get<double>(), w1 = sm.at("flow_window").at(1).get<double>();
    const arches::JamStatistics av = arches::analyze_runs({arches::read_run_dir(dir)});
    std::vector<double> flowing(n_o, 0.0);
    for (const arches::Avalanche& a : av.avalanches)
      if (a.orifice >= 1 && a.orifice <= n_o)
        flowing[a.orifice - 1] += std::max(0.0, std::min(a.t_end, w1) - std::max(a.t_begin, w0));
    for (int k = 0; k < n_o; ++k) {
      const double fraction = w1 > w0 ? flowing[k] / (w1 - w0) : 1.0;
      flow[k] += sm["flow_rate"][k].get<double>() / std::max(fraction, 1e-3) / n;
    }
    jams += sm.value("jams", 0L);
  }
  const double n = stat_of(per_area).mean;
  // The kinematic column has the geometry of the scene (thickness included); a
  // 2D reference is not used for the fit (fidelity_study picks the best level).
  s.kinematic.grains_per_area = n;
  s.kinematic.flow_rate.clear();
  for (int k = 0; k < n_o; ++k) s.kinematic.flow_rate.push_back(flow[k] / ref_dirs.size() * n);
  // B and b_p from the reference grains' own moves, where the flow was steady
  // (every orifice open all the time: no valves, no jams), else the literature's.
  nlohmann::json transport = {{"source", "literature (Nedderman & Tuzun: B = 2-3 d)"}};
  if (base.protocol.kind == ProtocolKind::Open && jams == 0) {
    std::vector<TransportSample> moves;
    for (const auto& dir : ref_dirs) {
      const auto more = transport_samples(dir);
      moves.insert(moves.end(), more.begin(), more.end());
    }
    std::vector<double> q;
    for (double w : s.kinematic.flow_rate) q.push_back(w / n);
    if (moves.size() >= 20) {
      const TransportFit tf = fit_transport(base.silo.geometry, base.silo.fill_height + 1.0, q, moves);
      const bool apply = def.kinematic_transport == "fitted";
      if (apply) {
        s.kinematic.diffusion_length = tf.diffusion_length;
        s.kinematic.grain_diffusion = tf.grain_diffusion;
      }
      transport = {{"source", apply ? "fitted (--kinematic-transport fitted)"
                                    : "literature (Nedderman & Tuzun: B = 2-3 d); the fit below is not used"},
                   {"fitted_to", fmt::format("{} grain moves of the reference runs ({})", tf.samples,
                                             base.run.feed == dem::FeedMode::Multipass
                                                 ? "passes from the free surface to the floor"
                                                 : "first snapshot to the last, or to the exit")},
                   {"fitted_diffusion_length", tf.diffusion_length},
                   {"fitted_grain_diffusion", tf.grain_diffusion},
                   {"rms_log_time", tf.rms_log_time},
                   {"rms_log_time_at_B_2", tf.rms_log_time_at_default},
                   {"scan", tf.scan}};
      log << fmt::format("jamix fidelity: kinematic transport fitted to {} grain moves: B = {:.3g} d, b_p = {:.3g} d "
                         "(rms ln time ratio {:.3f}; {:.3f} at B = 2 d); {}\n",
                         tf.samples, tf.diffusion_length, tf.grain_diffusion, tf.rms_log_time,
                         tf.rms_log_time_at_default, apply ? "used" : "not used (--kinematic-transport literature)");
    }
  }
  fit = {{"from", reference}, {"runs", ref_dirs.size()}, {"grains_per_area", n},
         {"flow_rate", s.kinematic.flow_rate}, {"diffusion_length", s.kinematic.diffusion_length},
         {"grain_diffusion", s.kinematic.grain_diffusion}, {"transport", transport},
         {"geometry", base.to_json()["silo"]}};
  if (jams > 0) {
    std::vector<arches::RunRecord> records;
    for (const auto& dir : ref_dirs) records.push_back(arches::read_run_dir(dir));
    const arches::JamStatistics stats = arches::analyze_runs(records);
    const std::string kdir = (fs::path(def.out) / "kinematic").string();
    fs::create_directories(kdir);
    const std::string file = (fs::path(kdir) / "markov_rates.json").string();
    std::ofstream(file) << stats.markov.dump(2) << "\n";
    s.kinematic.markov_rates = file;
    fit["markov_rates"] = file;
  }
  log << fmt::format("jamix fidelity: kinematic model fitted to {} ({} runs): {:.3f} grains/d^2, W = {} grains/tau{}\n",
                     reference, ref_dirs.size(), n, fmt::join(s.kinematic.flow_rate, ", "),
                     jams > 0 ? ", Markov rates from their jams" : ", no jams seen (the orifices never jam)");
  return s;
}

std::string fmt_value(const nlohmann::json& j) {
  if (j.is_null()) return "-";
  const double v = j.get<double>();
  if (v == 0.0) return "0";
  const double a = std::fabs(v);
  return a >= 100 ? fmt::format("{:.0f}", v) : a >= 1 ? fmt::format("{:.3g}", v) : fmt::format("{:.3g}", v);
}

void write_table(const FidelityDef& def, const nlohmann::json& table) {
  std::ofstream(fs::path(def.out) / "fidelity.json") << table.dump(2) << "\n";
  std::ostringstream md;
  md << fmt::format("# Fidelity ladder: {}\n\nReference: **{}** (the most faithful level that ran). Errors are level "
                    "minus reference (relative for flow_rate and avalanche), +- their standard uncertainty from "
                    "the spread over seeds. Cost: CPU seconds per d of mean drop (discharge), +- its standard error.\n\n",
                    table["scene"].get<std::string>(), table["reference"].get<std::string>());
  const auto& obs = fidelity_observables();
  const bool per_cycle = table.value("window_cycles", 0) > 0;
  if (per_cycle)
    md << fmt::format("Multipass: M_cycle is M after each grain's pass {}; cost per cycle is CPU seconds per pass "
                      "of a grain. The map's 'fill' is its learning time; it learns from passes 2..{} of the "
                      "reference run of the same seed and predicts from that run's state after them.\n\n",
                      table["window_cycles"].get<int>(), kMapLearnPasses + 1);
  md << "| level | runs | cost [s/d] |" << (per_cycle ? " cost [s/cycle] |" : "") << " fill [s] |";
  for (const auto& o : obs) md << " " << o << " |";
  md << "\n|---|---|---|---|" << (per_cycle ? "---|" : "");
  for (std::size_t k = 0; k < obs.size(); ++k) md << "---|";
  md << "\n";
  for (const auto& l : table["levels"]) {
    if (l["status"] != "ran") {
      md << fmt::format("| {} | skipped: {} |\n", l["name"].get<std::string>(), l["why"].get<std::string>());
      continue;
    }
    md << fmt::format("| {} | {} | {} +- {} |", l["name"].get<std::string>(), l["runs"].get<int>(),
                      fmt_value(l["cost_per_drop"]["value"]), fmt_value(l["cost_per_drop"]["err"]));
    if (per_cycle)
      md << (l.contains("cost_per_cycle") ? fmt::format(" {} +- {} |", fmt_value(l["cost_per_cycle"]["value"]),
                                                        fmt_value(l["cost_per_cycle"]["err"]))
                                          : std::string(" - |"));
    md << fmt::format(" {} |", fmt_value(l["fill_s"]));
    for (const auto& o : obs) {
      const auto& e = l["observables"];
      if (!e.contains(o) || e[o]["value"].is_null()) {
        md << " - |";
        continue;
      }
      const auto& v = e[o];
      std::string cell = fmt_value(v["value"]);
      if (!v["error"].is_null())
        cell += fmt::format(" ({}{}{})", v["error"].get<double>() >= 0 ? "+" : "", fmt_value(v["error"]),
                            v["error_err"].is_null() ? "" : " +- " + fmt_value(v["error_err"]));
      md << " " << cell << " |";
    }
    md << "\n";
  }
  md << "\nValues are the level's own means over its seeds; in brackets the error against the reference.\n";
  std::ofstream(fs::path(def.out) / "fidelity.md") << md.str();

  // Error against cost, one series per observable.
  LinePlot plot;
  plot.title = "fidelity ladder: |error| against cost (bars: 1 standard uncertainty)";
  plot.y_axis = {"|error| (relative for flow_rate and avalanche)", std::nullopt, std::nullopt, true};
  plot.legend_corner = LegendCorner::BottomLeft;
  // Room on the right for the level names.
  double max_cost = 0.0, min_cost = 1e300;
  for (const auto& l : table["levels"])
    if (l["status"] == "ran" && l["cost_per_drop"]["value"].get<double>() > 0)
      max_cost = std::max(max_cost, l["cost_per_drop"]["value"].get<double>()),
      min_cost = std::min(min_cost, l["cost_per_drop"]["value"].get<double>());
  plot.x_axis = {"CPU seconds per d of mean drop (the observables of one level are spread a little in x)",
                 max_cost > 0 ? std::optional<double>(0.5 * min_cost) : std::nullopt,
                 max_cost > 0 ? std::optional<double>(4.0 * max_cost) : std::nullopt, true};
  // One colour per observable (fidelity_observables() has seven).
  const Rgb colors[] = {{31, 119, 180}, {214, 39, 40}, {44, 160, 44}, {23, 190, 207},
                        {255, 127, 14}, {140, 86, 75}, {148, 103, 189}};
  constexpr int kColors = sizeof(colors) / sizeof(colors[0]);
  int c = 0, added = 0;
  std::set<std::string> labelled;
  for (const auto& o : obs) {
    Series s;
    s.label = o;
    s.color = colors[c % kColors];
    s.marker = Marker::Circle;
    s.line = false;
    const double spread = std::pow(1.07, c - 0.5 * (static_cast<double>(obs.size()) - 1.0));
    ++c;
    for (const auto& l : table["levels"]) {
      if (l["status"] != "ran" || l["name"] == table["reference"]) continue;
      const auto& e = l["observables"];
      if (!e.contains(o) || e[o]["error"].is_null()) continue;
      const double err = std::fabs(e[o]["error"].get<double>());
      const double cost = l["cost_per_drop"]["value"].get<double>();
      if (!(err > 0 && cost > 0)) continue;
      s.x.push_back(cost * spread), s.y.push_back(err);
      s.y_err.push_back(e[o]["error_err"].is_null() ? 0.0 : e[o]["error_err"].get<double>());
      const std::string name = l["name"];
      s.point_labels.push_back(labelled.insert(name).second ? name : "");
    }
    if (!s.x.empty()) plot.add(s), ++added;
  }
  if (added) plot.write_png((fs::path(def.out) / "fidelity.png").string());
}

}  // namespace

int fidelity_study(const FidelityDef& def, std::ostream& log) {
  def.validate();
  const Scene base = read_scene_file(def.scene);
  fs::create_directories(def.out);
  std::vector<std::string> levels = def.levels;
  if (levels.empty())
    for (const auto& l : fidelity_levels()) levels.push_back(l.name);
  std::sort(levels.begin(), levels.end(), [](const auto& a, const auto& b) { return level_index(a) < level_index(b); });

  struct LevelPlan {
    std::string name, why_skipped;
    Scene scene;
    double estimate_s = 0.0;
  };
  std::vector<LevelPlan> plans;
  for (const auto& name : levels) {
    LevelPlan p{name, level_not_applicable(base, name, def.ladder), base, 0.0};
    if (p.why_skipped.empty()) {
      if (name != "map") p.scene = scene_at_level(base, name, def.ladder);
      if (name == "short_column" && base.silo.fill_height <= def.ladder.short_column)
        p.why_skipped = fmt::format("the scene's column ({} d) is no taller than the short column ({} d)",
                                    base.silo.fill_height, def.ladder.short_column);
    }
    if (p.why_skipped.empty() && dem_level(name)) {
      // Estimate from this level's finished runs when there are any.
      double speed = def.speed;
      for (std::uint64_t seed : def.seeds) {
        const std::string dir = seed_dir(def, name, seed);
        if (!finished(dir)) continue;
        const nlohmann::json sm = read_summary(dir);
        if (sm.value("grain_steps_per_s", 0.0) > 0) speed = sm["grain_steps_per_s"].get<double>();
      }
      p.estimate_s = estimated_cpu_seconds(p.scene, speed);
      if (p.estimate_s > def.budget_s)
        p.why_skipped = fmt::format("estimated {:.0f} s per run > --budget {:.0f} s", p.estimate_s, def.budget_s);
    }
    plans.push_back(std::move(p));
  }

  // DEM runs of this shard.
  if (!def.report_only) {
    long index = 0;
    for (const LevelPlan& p : plans) {
      if (!p.why_skipped.empty() || !dem_level(p.name)) continue;
      for (std::uint64_t seed : def.seeds) {
        if (index++ % def.shard_count != def.shard_index) continue;
        const std::string dir = seed_dir(def, p.name, seed);
        if (finished(dir)) continue;
        Scene s = p.scene;
        s.seed = seed;
        RunConfig rc = def.run;
        rc.out = dir;
        rc.resume = fs::exists(fs::path(dir) / "checkpoint.jck");
        rc.overwrite = !rc.resume;  // unfinished and no checkpoint: nothing there to keep
        log << fmt::format("jamix fidelity: {} seed {} (estimated {:.0f} s) -> {}{}\n", p.name, seed, p.estimate_s,
                           dir, rc.resume ? " (resuming)" : "")
            << std::flush;  // a line per run as it starts, also when the log is a file
        fs::create_directories(dir);
        std::ofstream run_log((fs::path(dir).parent_path() / fmt::format("seed{}.log", seed)).string(), std::ios::app);
        int status = 0;
        try {
          status = run_scene(s, rc, run_log);
        } catch (const CheckpointIncompatible& e) {
          // A checkpoint this build cannot continue (an older format, a changed scene): the run starts
          // again. Any other error stops the study and keeps the checkpoint.
          log << fmt::format("jamix fidelity: cannot resume {} ({}); running it again from the start\n", dir, e.what())
              << std::flush;
          fs::rename(fs::path(dir) / "checkpoint.jck", fs::path(dir) / "checkpoint.jck.unusable");
          rc.resume = false;
          rc.overwrite = true;
          status = run_scene(s, rc, run_log);
        }
        // Stopped (a signal: checkpointed) or failed: the study stops here, as a sweep does, instead of
        // starting the next runs only to stop each at once; the report waits for the next call.
        if (status != 0) return status;
      }
    }
  }

  // The reference: the most faithful DEM level with every seed finished (else with most).
  std::string reference;
  std::vector<std::string> ref_dirs;
  for (const LevelPlan& p : plans) {
    if (!p.why_skipped.empty() || !dem_level(p.name)) continue;
    std::vector<std::string> dirs;
    for (std::uint64_t seed : def.seeds)
      if (finished(seed_dir(def, p.name, seed))) dirs.push_back(seed_dir(def, p.name, seed));
    if (dirs.empty()) continue;
    reference = p.name, ref_dirs = dirs;
    break;
  }

  // The kinematic level: fitted to the reference (never to a 2D one: its density is per area of disks).
  nlohmann::json kinematic_fit;
  for (LevelPlan& p : plans) {
    if (p.name != "kinematic" || !p.why_skipped.empty()) continue;
    if (reference.empty() || reference == "disks_2d") {
      p.why_skipped = "no quasi-3D DEM level has finished to fit it to";
      continue;
    }
    p.scene = fit_kinematic(base, def, reference, ref_dirs, kinematic_fit, log);
    if (def.shard_index != 0 && !def.report_only) continue;
    for (std::uint64_t seed : def.seeds) {
      const std::string dir = seed_dir(def, "kinematic", seed);
      Scene s = p.scene;
      s.seed = seed;
      RunConfig rc = def.run;
      rc.out = dir;
      rc.quiet = true;
      rc.overwrite = true;  // the kinematic level is always rerun with the latest fit
      std::ofstream run_log((fs::path(def.out) / "kinematic" / fmt::format("seed{}.log", seed)).string());
      if (const int status = run_kinematic(s, rc, run_log); status != 0) return status;  // cheap: always rerun, so a new fit is used
    }
  }

  // M is compared over the scene's drop, or (a scene run for a duration) over
  // 95 % of the least drop a reference run reached.
  double window = base.drop ? *base.drop : 0.0;
  if (!base.drop && !ref_dirs.empty()) {
    window = 1e300;
    for (const auto& dir : ref_dirs) {
      const nlohmann::json sm = read_summary(dir);
      window = std::min(window, 0.95 * sm["drop"].get<double>());
    }
  }
  // Multipass: M_cycle is compared after the last cycle every reference run resolves.
  const bool multipass = base.run.feed == dem::FeedMode::Multipass;
  int window_cycles = 0;
  if (multipass && base.observe.passes && !ref_dirs.empty()) {
    window_cycles = 50;
    for (const auto& dir : ref_dirs)
      window_cycles = std::min(window_cycles, static_cast<int>(mixing_per_cycle(dir, 50).M.size()) - 1);
  }

  // Every finished run measured once (the map level below needs its reference's drop per cycle).
  std::map<std::string, nlohmann::json> measured;
  auto measure = [&](const std::string& dir) -> const nlohmann::json& {
    auto it = measured.find(dir);
    if (it == measured.end()) it = measured.emplace(dir, measure_run(dir, window, window_cycles)).first;
    return it->second;
  };

  // The map level: learned from each reference run's first passes, iterated
  // from that run's state after them (cheap: always redone).
  for (LevelPlan& p : plans) {
    if (p.name != "map" || !p.why_skipped.empty()) continue;
    if (reference.empty()) {
      p.why_skipped = "no DEM level has finished to learn it from";
      continue;
    }
    if (!base.observe.passes) {
      p.why_skipped = "the scene does not record passes (observe.passes = false): nothing to learn the map from";
      continue;
    }
    if (window_cycles <= kMapLearnPasses + 1) {
      p.why_skipped = fmt::format("the reference runs resolve {} cycles; the map learns from passes 2..{} and needs "
                                  "a cycle after them",
                                  window_cycles, kMapLearnPasses + 1);
      continue;
    }
    if (def.shard_index != 0 && !def.report_only) continue;
    for (std::uint64_t seed : def.seeds) {
      const std::string ref = seed_dir(def, reference, seed);
      if (!finished(ref)) continue;
      MapComparisonDef md;
      md.run_dir = ref;
      md.cycles = window_cycles;
      md.learn_passes = kMapLearnPasses;
      md.start_cycle = kMapLearnPasses + 1;  // after the last learned pass: every predicted cycle is out of sample
      md.seed = seed;
      md.kernel_only = true;
      const MapComparison r = compare_map_with_dem(md);
      const nlohmann::json& rm = measure(ref);
      const double per_cycle = r.map_iterate_s / (window_cycles - r.start_cycle);
      // A cycle is the reference's mean drop per pass of a grain.
      const double drop_per_cycle = rm.at("drop").get<double>() / rm.at("cycles").get<double>();
      const nlohmann::json j = {{"model", "map"},
                                {"learned_from", fmt::format("{}: {}", ref, r.learned_from)},
                                {"samples", r.samples},
                                {"cells", md.cells},
                                {"tracers", md.tracers},
                                {"start_cycle", r.start_cycle},
                                {"M_cycle", r.M_kernel[window_cycles]},
                                {"M_per_cycle", r.M_kernel},
                                {"M_reference_run", r.M_dem},
                                {"cost_per_cycle", per_cycle},
                                {"cost_per_drop", per_cycle / drop_per_cycle},
                                {"fill_s", r.map_learn_s}};
      const fs::path dir = seed_dir(def, "map", seed);
      fs::create_directories(dir);
      std::ofstream(dir / "map_level.json") << j.dump(2) << "\n";
    }
  }

  // The errors against the reference.
  std::map<std::string, std::map<std::string, std::vector<double>>> values;  // level -> observable -> per seed
  std::map<std::string, int> runs;
  for (const LevelPlan& p : plans) {
    if (!p.why_skipped.empty()) continue;
    for (std::uint64_t seed : def.seeds) {
      const std::string dir = seed_dir(def, p.name, seed);
      nlohmann::json m;
      if (p.name == "map") {
        std::ifstream in(fs::path(dir) / "map_level.json");
        if (!in) continue;
        in >> m;
      } else {
        if (!finished(dir)) continue;
        m = measure(dir);
      }
      ++runs[p.name];
      for (const auto& [k, v] : m.items())
        if (v.is_number()) values[p.name][k].push_back(v.get<double>());
    }
  }
  nlohmann::json table = {{"model", "jamix.fidelity"},
                          {"version", 1},
                          {"scene", def.scene},
                          {"scene_name", base.name},
                          {"reference", reference},
                          {"seeds", def.seeds},
                          {"short_column", def.ladder.short_column},
                          {"window_drop", window},
                          {"window_cycles", window_cycles},
                          {"kinematic_fit", kinematic_fit},
                          {"levels", nlohmann::json::array()}};
  for (const LevelPlan& p : plans) {
    nlohmann::json l = {{"name", p.name}, {"description", fidelity_levels()[level_index(p.name)].description}};
    if (!p.why_skipped.empty() || runs[p.name] == 0) {
      l["status"] = "skipped";
      l["why"] = !p.why_skipped.empty() ? p.why_skipped : "no run has finished yet";
      table["levels"].push_back(l);
      continue;
    }
    l["status"] = "ran";
    l["runs"] = runs[p.name];
    l["estimated_cpu_s"] = p.estimate_s;
    const Stat cost = stat_of(values[p.name]["cost_per_drop"]);
    l["cost_per_drop"] = {{"value", cost.mean}, {"err", cost.has_se() ? nlohmann::json(cost.se) : nlohmann::json()}};
    l["fill_s"] = stat_of(values[p.name]["fill_s"]).mean;
    if (!values[p.name]["cost_per_cycle"].empty()) {
      const Stat cc = stat_of(values[p.name]["cost_per_cycle"]);
      l["cost_per_cycle"] = {{"value", cc.mean}, {"err", cc.has_se() ? nlohmann::json(cc.se) : nlohmann::json()}};
    }
    nlohmann::json obs = nlohmann::json::object();
    for (const std::string& o : fidelity_observables()) {
      const auto& v = values[p.name][o];
      if (v.empty()) continue;
      const Stat s = stat_of(v);
      nlohmann::json e = {{"value", s.mean},
                          {"err", s.has_se() ? nlohmann::json(s.se) : nlohmann::json()},
                          {"runs", s.n},
                          {"error", nullptr},
                          {"error_err", nullptr}};
      const auto& rv = values[reference][o];
      if (!rv.empty()) {
        const Stat r = stat_of(rv);
        const bool rel = relative_error(o);
        if (!rel || r.mean != 0.0) {
          const double scale = rel ? std::fabs(r.mean) : 1.0;
          e["error"] = (s.mean - r.mean) / scale;
          if (s.has_se() && r.has_se()) e["error_err"] = std::hypot(s.se, r.se) / scale;
          if (p.name == reference) e["error_err"] = 0.0;
        }
      }
      obs[o] = e;
    }
    l["observables"] = obs;
    table["levels"].push_back(l);
  }
  write_table(def, table);
  log << fmt::format("jamix fidelity: reference {}; wrote {}/fidelity.json, fidelity.md, fidelity.png\n",
                     reference.empty() ? "(none yet)" : reference, def.out);
  return 0;
}

// ------------------------------------------------------------ choosing

FidelityChoice choose_fidelity(const Scene& scene, const nlohmann::json& table, const LadderDef& ladder) {
  if (!table.contains("levels") || table["levels"].empty() || table.value("reference", "").empty())
    throw InputError("fidelity table: no measured levels (run jamix fidelity first)");
  const std::string reference = table["reference"];
  std::vector<std::pair<std::string, double>> tolerances;
  const auto wanted = requested(scene);
  for (const auto& [name, tol] : scene.observe.tolerance)
    if (std::find(wanted.begin(), wanted.end(), name) != wanted.end()) tolerances.emplace_back(name, tol);
  if (tolerances.empty())
    return {reference, fmt::format("no tolerance is given for an observed quantity ([observe.tolerance]): the "
                                   "reference level of the table, {}",
                                   reference)};
  struct Candidate {
    std::string name;
    double cost;
    const nlohmann::json* level;
  };
  std::vector<Candidate> c;
  for (const auto& l : table["levels"])
    if (l["status"] == "ran") c.push_back({l["name"], l["cost_per_drop"]["value"].get<double>(), &l});
  std::sort(c.begin(), c.end(), [](const auto& a, const auto& b) { return a.cost < b.cost; });
  std::string rejected;
  for (const Candidate& k : c) {
    if (k.name == reference)
      return {reference, fmt::format("every cheaper level misses a tolerance ({}); {} is the reference", rejected,
                                     reference)};
    if (k.name == "map") {
      rejected += fmt::format("{}map: measured, but it cannot run a scene alone (it predicts from a DEM run's "
                              "first passes; jamix map learn)",
                              rejected.empty() ? "" : "; ");
      continue;
    }
    if (const std::string why = level_not_applicable(scene, k.name, ladder); !why.empty()) {
      rejected += fmt::format("{}{}: {}", rejected.empty() ? "" : "; ", k.name, why);
      continue;
    }
    std::string fails, passes;
    for (const auto& [name, tol] : tolerances) {
      const auto& o = (*k.level)["observables"];
      if (!o.contains(name) || o[name]["error"].is_null()) {
        fails += fmt::format("{}{} not measured", fails.empty() ? "" : ", ", name);
        continue;
      }
      const double e = std::fabs(o[name]["error"].get<double>());
      if (o[name]["error_err"].is_null()) {
        fails += fmt::format("{}{} error {:.3g} has no uncertainty (one seed)", fails.empty() ? "" : ", ", name, e);
        continue;
      }
      const double bound = e + 2.0 * o[name]["error_err"].get<double>();
      if (bound <= tol)
        passes += fmt::format("{}{}: |{:.3g}| + 2 x {:.3g} <= {}", passes.empty() ? "" : ", ", name, e,
                              o[name]["error_err"].get<double>(), tol);
      else
        fails += fmt::format("{}{}: |{:.3g}| + 2 x {:.3g} > {}", fails.empty() ? "" : ", ", name, e,
                             o[name]["error_err"].get<double>(), tol);
    }
    if (fails.empty())
      return {k.name, fmt::format("the cheapest level within tolerance ({:.3g} CPU s per d of drop): {}{}", k.cost,
                                  passes, rejected.empty() ? "" : "; cheaper ones rejected: " + rejected)};
    rejected += fmt::format("{}{}: {}", rejected.empty() ? "" : "; ", k.name, fails);
  }
  return {reference, "the reference level (" + rejected + ")"};
}

Scene resolve_fidelity(const Scene& scene, std::ostream& log) {
  if (scene.fidelity == "scene") return scene;
  std::string level = scene.fidelity;
  nlohmann::json table;
  if (!scene.fidelity_table.empty()) {
    std::ifstream in(scene.fidelity_table);
    if (!in) throw InputError(fmt::format("fidelity_table = \"{}\": cannot open it (write one with jamix fidelity)",
                                          scene.fidelity_table));
    try {
      in >> table;
    } catch (const std::exception& e) {
      throw InputError(fmt::format("fidelity_table = \"{}\": not JSON ({})", scene.fidelity_table, e.what()));
    }
    if (table.value("model", "") != "jamix.fidelity")
      throw InputError(fmt::format("fidelity_table = \"{}\": not a fidelity.json of jamix fidelity", scene.fidelity_table));
  }
  LadderDef ladder;
  if (table.contains("short_column")) ladder.short_column = table["short_column"].get<double>();
  if (level == "auto") {
    if (table.is_null())
      throw InputError("fidelity = \"auto\" needs fidelity_table: the fidelity.json a `jamix fidelity` run wrote");
    const FidelityChoice choice = choose_fidelity(scene, table, ladder);
    log << fmt::format("jamix: fidelity \"auto\" chose {}: {} (table {})\n", choice.level, choice.why,
                       scene.fidelity_table);
    level = choice.level;
  }
  Scene s = scene_at_level(scene, level, ladder);
  // The kinematic level takes the table's fit when the geometry is the one it was fitted on.
  if (level == "kinematic" && table.contains("kinematic_fit") && !table["kinematic_fit"].is_null() &&
      table["kinematic_fit"].contains("geometry") && table["kinematic_fit"]["geometry"] == scene.to_json()["silo"]) {
    const auto& f = table["kinematic_fit"];
    s.kinematic.grains_per_area = f["grains_per_area"];
    s.kinematic.flow_rate = f["flow_rate"].get<std::vector<double>>();
    if (f.contains("markov_rates")) s.kinematic.markov_rates = f["markov_rates"];
    log << "jamix: kinematic model parameters from the table's fit\n";
  }
  return s;
}

int plan_command(const Scene& scene, std::ostream& out) {
  std::ostringstream why;
  const Scene s = resolve_fidelity(scene, why);
  const bool multipass = s.run.feed == dem::FeedMode::Multipass;
  out << fmt::format("scene {}: fidelity \"{}\" -> {}\n", scene.source, scene.fidelity,
                     s.fidelity == "scene" ? "the scene as written" : "level " + s.fidelity);
  if (!why.str().empty()) out << why.str();
  if (s.fidelity != "scene" && s.fidelity != "auto") {
    const int i = level_index(s.fidelity);
    out << "  level: " << fidelity_levels()[i].description << "\n";
  }
  out << fmt::format("  model: {}\n", s.fidelity == "kinematic"
                                          ? "kinematic (no contacts)"
                                          : fmt::format("DEM, k_n = {:g}, gamma_n = {:.4g}, dt = {:.3g} tau, column {} d, {}",
                                                        s.contact.kn, s.contact.gamma_n, s.time_step(),
                                                        s.silo.fill_height,
                                                        s.silo.geometry.is_2d() ? "2D disks" : fmt::format("thickness {} d", s.silo.geometry.thickness)));
  out << fmt::format("  computes: flow per orifice (efflux.csv); jam/unjam events: {}; mixing boxes: {}; pass "
                     "records: {}; snapshots and pictures: {}\n",
                     s.observe.events ? (s.fidelity == "kinematic" ? "yes (Markov chain)" : "yes (arch graphs over quiet orifices)") : "no (no arch graphs)",
                     s.observe.mixing ? fmt::format("yes, at {} d", fmt::join(s.mixing.heights, ", ")) : "no",
                     multipass && s.observe.passes ? "yes" : multipass ? "no (observe.passes = false)" : "no (not multipass)",
                     s.observe.snapshots && s.fidelity != "kinematic" ? "yes" : "no");
  if (s.fidelity != "kinematic") {
    std::string gaps;
    for (int k = 1; k <= s.silo.geometry.orifices; ++k)
      gaps += fmt::format("{}{:.3f}", k > 1 ? ", " : "", s.silo.orifice_gap(k).clear_width());
    out << fmt::format("  orifices as built: {} floor, D = {} d, clear gaps [d] {}\n", dem::floor_kind_name(s.silo.floor),
                       s.silo.geometry.orifice_width, gaps);
    out << fmt::format("  estimated cost: {:.0f} CPU s at {:g} grain-steps/s (the discharge; the fill comes on top)\n",
                       estimated_cpu_seconds(s), kPlanningSpeed);
    // The same lines as jamix run prints before its fill.
    const SizeEstimate size = estimate_size(s);
    const MachineMemory memory = machine_memory();
    out << fmt::format("  size: {}{}\n", describe_size(size, memory),
                       fits_in_memory(size, memory) ? "" : "; it cannot fit: jamix run refuses it");
    out << fmt::format("  {}{}\n", describe_planned_discharge(s),
                       estimated_cpu_seconds(s) > kLongestPlannedCpuSeconds
                           ? "; more than a year: jamix run refuses it without --allow-long"
                           : "");
  }
  return 0;
}

int run_resolved(const Scene& scene, const RunConfig& config, std::ostream& log) {
  if (scene.fidelity == "kinematic") return run_kinematic(scene, config, log);
  return run_scene(scene, config, log);
}

}  // namespace jamix::study
