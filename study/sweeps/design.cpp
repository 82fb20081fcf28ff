#include "jamix/study/sweeps/design.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <ostream>
#include <tuple>

#include "jamix/dem/errors.hpp"
#include "jamix/study/analysis/json_numbers.hpp"
#include "jamix/study/analysis/map_compare.hpp"
#include "jamix/study/analysis/schedule_model.hpp"
#include "jamix/study/models/fidelity.hpp"
#include "jamix/study/plot/plot.hpp"
#include "jamix/study/run/scene.hpp"

namespace jamix::study {

namespace fs = std::filesystem;

std::uint32_t parse_closed_state(const std::string& text, int orifices) {
  if (text == "open" || text == "none") return 0;
  std::uint32_t state = 0;
  std::size_t start = 0;
  while (start <= text.size()) {
    const std::size_t plus = std::min(text.find('+', start), text.size());
    const std::string part = text.substr(start, plus - start);
    int k = 0;
    std::size_t used = 0;
    try {
      k = std::stoi(part, &used);
    } catch (const std::exception&) {
      used = 0;
    }
    if (part.empty() || used != part.size() || k < 1 || k > orifices)
      throw InputError(fmt::format("design: closed state '{}': '{}' is no orifice; give \"open\" or orifices 1..{} "
                                   "joined by '+' (e.g. 2 or 1+3)",
                                   text, part, orifices));
    state |= 1u << (k - 1);
    start = plus + 1;
  }
  if (state == (orifices >= 32 ? 0xffffffffu : (1u << orifices) - 1u))
    throw InputError(fmt::format("design: closed state '{}' closes every orifice; nothing would flow", text));
  return state;
}

std::string schedule_protocol_toml(const std::vector<std::uint32_t>& states, const mapping::ValveSchedule& schedule,
                                   double drop) {
  mapping::check_schedule(schedule, states.size());
  std::vector<std::string> entries;
  auto act = [&](double at, int k, bool open) {
    entries.push_back(fmt::format("{{drop = {:.6g}, orifice = {}, action = \"{}\"}}", at, k, open ? "open" : "close"));
  };
  std::uint32_t now = 0;
  double at = 0.0;
  for (std::size_t p = 0; at <= drop; p = (p + 1) % schedule.phases.size()) {
    const std::uint32_t next = states[schedule.phases[p].state];
    for (int k = 1; k <= 32; ++k)
      if ((now & (1u << (k - 1))) && !(next & (1u << (k - 1)))) act(at, k, true);
    for (int k = 1; k <= 32; ++k)
      if (!(now & (1u << (k - 1))) && (next & (1u << (k - 1)))) act(at, k, false);
    now = next;
    at += schedule.phases[p].drop;
    if (entries.size() > 100000)
      throw InputError(fmt::format("design: the schedule needs over 100000 valve actions to reach a drop of {} d; "
                                   "use longer phases",
                                   drop));
  }
  return "[" + fmt::format("{}", fmt::join(entries, ", ")) + "]";
}

void DesignDef::validate() const {
  if (scene.empty()) throw InputError("design: no scene; give a multipass scene file");
  if (out.empty()) throw InputError("design: no --out folder");
  if (closed.empty()) throw InputError("design: --closed names no state; give e.g. --closed open,2,1+3");
  if (phase_drops.empty()) throw InputError("design: no --phase-drop; give the phase lengths in d of drop, e.g. 2,4,8");
  for (double d : phase_drops)
    if (!(d > 0.0) || !std::isfinite(d))
      throw InputError(fmt::format("design: --phase-drop {}: need finite drops > 0 [d]", d));
  objective.validate();
  if (!(train_cycles >= 1.0) || !std::isfinite(train_cycles))
    throw InputError(fmt::format("design: --train-cycles {}: need at least 1", train_cycles));
  if (!(warmup_cycles >= 0.0) || !std::isfinite(warmup_cycles))
    throw InputError(fmt::format("design: --warmup-cycles {}: need a finite value >= 0", warmup_cycles));
  if (bootstrap != 0 && (bootstrap < 2 || bootstrap > 10000))
    throw InputError(fmt::format("design: --bootstrap {}: need 0 or 2..10000", bootstrap));
  if (top < 1 || top > 100) throw InputError(fmt::format("design: --top {}: need 1..100", top));
  if (verify_top < 1 || verify_top > top)
    throw InputError(fmt::format("design: --verify-top {}: need 1..--top ({})", verify_top, top));
  if (!(controlled_T >= 0.0) || !std::isfinite(controlled_T))
    throw InputError(fmt::format("design: --controlled-T {}: need a finite period >= 0 [d]", controlled_T));
  if (!switch_orifices.empty() && (switch_orifices.size() != 2 || switch_orifices[0] == switch_orifices[1]))
    throw InputError("design: --switch needs two different orifices, e.g. 1,3");
  for (int s : verify_seeds)
    if (s < 0) throw InputError(fmt::format("design: verify seed {}: need seeds >= 0", s));
  if (!random_scene.empty() && verify_seeds.empty())
    throw InputError("design: --random-scene is measured with the verify runs; give --verify-seeds too");
}

namespace {

// Mean and sample standard deviation of the finite values (NaN where there are none, or fewer than two).
std::pair<double, double> mean_and_sd(const std::vector<double>& v) {
  double s = 0.0, s2 = 0.0;
  int c = 0;
  for (double x : v)
    if (std::isfinite(x)) s += x, s2 += x * x, ++c;
  if (c == 0) return {NAN, NAN};
  return {s / c, c >= 2 ? std::sqrt(std::max(0.0, (s2 - s * s / c) / (c - 1))) : NAN};
}

// The same per index over rows (rows may be shorter: an index uses the rows that have it).
std::pair<std::vector<double>, std::vector<double>> mean_and_sd(const std::vector<std::vector<double>>& rows) {
  std::size_t n = 0;
  for (const auto& r : rows) n = std::max(n, r.size());
  std::vector<double> mean(n), sd(n);
  for (std::size_t k = 0; k < n; ++k) {
    std::vector<double> column;
    for (const auto& r : rows)
      if (k < r.size()) column.push_back(r[k]);
    std::tie(mean[k], sd[k]) = mean_and_sd(column);
  }
  return {mean, sd};
}

struct Candidate {
  std::string name;   // "best", "open", "controlled", "rank2", ...
  std::string what;   // in words
  mapping::ValveSchedule schedule;
  mapping::ScheduleScore score;
  std::vector<double> M_err;  // bootstrap standard deviation of M(n)
  double score_err = NAN;
  double best_share = NAN;    // fraction of resamples in which it is the best of the top
};

// [s] The fill and discharge wall time a finished run's summary.json records (what the run cost when it ran,
// whether or not this call ran it).
double run_wall_s(const fs::path& dir) {
  std::ifstream in(dir / "summary.json");
  if (!in) return 0.0;
  const nlohmann::json j = nlohmann::json::parse(in);
  double s = j.value("wall_s", 0.0);
  if (j.contains("fill") && j["fill"].is_object()) s += j["fill"].value("wall_s", 0.0);
  return s;
}

struct Measured {
  std::vector<double> M, M_err;  // mean over seeds, standard error
  int seeds = 0;
};

}  // namespace

int design(const DesignDef& def, std::ostream& log) {
  def.validate();
  const auto t0 = std::chrono::steady_clock::now();
  const Scene base = read_scene_file(def.scene, def.set);
  if (base.run.feed != dem::FeedMode::Multipass)
    throw InputError(fmt::format("design: {} has silo.feed = \"{}\"; the valve-schedule design needs a multipass "
                                 "scene (grains put back where they left)",
                                 def.scene, dem::feed_mode_name(base.run.feed)));
  const int n_o = base.silo.geometry.orifices;
  const double H = base.silo.fill_height;

  // The states: the family's, then all open and the controlled baseline's two.
  std::vector<std::uint32_t> states;
  auto add_state = [&](std::uint32_t s) {
    const auto it = std::find(states.begin(), states.end(), s);
    if (it != states.end()) return static_cast<int>(it - states.begin());
    states.push_back(s);
    return static_cast<int>(states.size() - 1);
  };
  std::vector<int> family_states;
  for (const auto& c : def.closed) {
    const int i = add_state(parse_closed_state(c, n_o));
    if (std::find(family_states.begin(), family_states.end(), i) == family_states.end()) family_states.push_back(i);
  }
  std::vector<int> sw = def.switch_orifices;
  if (sw.empty()) {
    sw = base.protocol.switch_orifices;
    if (sw.size() != 2 || sw[0] < 1 || sw[0] > n_o || sw[1] < 1 || sw[1] > n_o || sw[0] == sw[1]) sw = {1, n_o};
  }
  for (int k : sw)
    if (k < 1 || k > n_o)
      throw InputError(fmt::format("design: --switch orifice {}: the silo has orifices 1..{}", k, n_o));
  const double T = def.controlled_T > 0 ? def.controlled_T : base.protocol.T > 0 ? base.protocol.T : 0.24 * H;
  const int open_i = add_state(0);
  const int ctrl_a = add_state(1u << (sw[0] - 1)), ctrl_b = add_state(1u << (sw[1] - 1));

  // 1. Training runs, one per state.
  const fs::path out(def.out);
  fs::create_directories(out / "train");
  const double train_drop = (def.warmup_cycles + def.train_cycles + 1.0) * H;
  auto scene_with = [&](const std::string& file, std::vector<std::string> extra) {
    std::vector<std::string> set = def.set;
    set.insert(set.end(), extra.begin(), extra.end());
    return read_scene_file(file, set);
  };
  auto run_folder = [&](const Scene& scene, const fs::path& dir) {
    if (fs::exists(dir / "summary.json")) {
      log << fmt::format("jamix design: {} is finished; reused\n", dir.string());
      return 0;
    }
    RunConfig c = def.run;
    c.out = dir.string();
    if (c.fill_cache.empty()) c.fill_cache = (out / "fills").string();
    c.resume = fs::exists(dir / "checkpoint.jck");
    c.overwrite = !c.resume;
    log << fmt::format("jamix design: running {}{}\n", dir.string(), c.resume ? " (resuming)" : "");
    return run_resolved(resolve_fidelity(scene, log), c, log);
  };
  auto held_in = [&](std::uint32_t s) {
    std::vector<std::string> set{fmt::format("integration.drop={}", train_drop)};
    if (s == 0) {
      set.push_back("protocol.kind=\"open\"");
    } else {
      mapping::ValveSchedule hold{{{0, 1.0}}};
      set.push_back("protocol.kind=\"schedule\"");
      set.push_back("protocol.schedule=" + schedule_protocol_toml({s}, hold, 0.0));
    }
    return set;
  };
  std::vector<Scene> training;
  for (std::uint32_t s : states) training.push_back(scene_with(def.scene, held_in(s)));  // all checked first
  log << fmt::format("jamix design: {} training runs (states {}), each a mean drop of {:.4g} d\n", states.size(),
                     fmt::join([&] {
                       std::vector<std::string> v;
                       for (auto s : states) v.push_back(mapping::state_name(s));
                       return v;
                     }(), ", "),
                     train_drop);
  ScheduleModelDef mdef;
  double train_dem_s = 0.0, verify_dem_s = 0.0;  // [s] as the runs' summaries record them
  mdef.cells = def.cells;
  mdef.warmup_cycles = def.warmup_cycles;
  for (std::size_t a = 0; a < states.size(); ++a) {
    const fs::path dir = out / "train" / ("closed=" + mapping::state_name(states[a]));
    if (const int rc = run_folder(training[a], dir); rc != 0) return rc;
    mdef.runs.push_back({states[a], dir.string()});
    train_dem_s += run_wall_s(dir);
  }
  const double train_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  // 2. The model and its resamples.
  const auto t1 = std::chrono::steady_clock::now();
  const LearnedScheduleModel learned = learn_schedule_model(mdef);
  const mapping::ScheduleModel& model = learned.model;
  const std::vector<mapping::ScheduleModel> resampled = resampled_schedule_models(mdef, def.bootstrap);

  // 3. The search.
  mapping::ScheduleFamily family;
  family.states = family_states;
  family.phase_drops = def.phase_drops;
  family.max_phases = def.max_phases;
  family.max_schedules = def.max_schedules;
  const mapping::ScheduleSearch search = mapping::family_schedules(family, states.size());
  const auto ranked = mapping::rank_schedules(model, search.schedules, learned.setup, def.objective);
  const double search_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count();
  log << fmt::format("jamix design: {} schedules {} ({} in the family), ranked by {} in {:.2f} s\n",
                     search.schedules.size(), search.exhaustive ? "searched exhaustively" : "drawn at random",
                     search.family_size, def.objective.describe(), search_s);

  std::vector<Candidate> cands;
  for (int k = 0; k < def.top && k < static_cast<int>(ranked.size()); ++k)
    cands.push_back({k == 0 ? "best" : fmt::format("rank{}", k + 1), "", ranked[k].schedule, {}, {}, NAN, NAN});
  cands.push_back({"open", "", mapping::ValveSchedule{{{open_i, 1.0}}}, {}, {}, NAN, NAN});
  cands.push_back({"controlled", "", mapping::ValveSchedule{{{ctrl_a, T}, {ctrl_b, T}}}, {}, {}, NAN, NAN});
  const std::size_t n_top = std::min<std::size_t>(def.top, ranked.size());
  std::vector<int> best_count(n_top, 0);
  for (auto& c : cands) {
    c.score = mapping::score_schedule(model, c.schedule, learned.setup, def.objective);
    c.what = mapping::describe_schedule(model, c.schedule);
  }
  if (!resampled.empty()) {
    std::vector<std::vector<std::vector<double>>> M_rows(cands.size());
    std::vector<std::vector<double>> score_rows(cands.size());
    for (const auto& m : resampled) {
      int best = -1;
      double best_score = -INFINITY;
      for (std::size_t c = 0; c < cands.size(); ++c) {
        const auto s = mapping::score_schedule(m, cands[c].schedule, learned.setup, def.objective);
        M_rows[c].push_back(s.M);
        score_rows[c].push_back(s.score);
        if (c < n_top && s.score > best_score) best_score = s.score, best = static_cast<int>(c);
      }
      if (best >= 0) ++best_count[best];
    }
    for (std::size_t c = 0; c < cands.size(); ++c) {
      cands[c].M_err = mean_and_sd(M_rows[c]).second;
      cands[c].score_err = mean_and_sd(score_rows[c]).second;
      if (c < n_top) cands[c].best_share = static_cast<double>(best_count[c]) / resampled.size();
    }
  }

  // 4. Verification in the DEM.
  const int N = def.objective.cycles;
  std::map<std::string, Measured> measured;
  double verify_s = 0.0;
  if (!def.verify_seeds.empty()) {
    const auto t2 = std::chrono::steady_clock::now();
    fs::create_directories(out / "verify");
    const double drop = (N + 0.5) * model.cycle_drop;  // M after window N needs a drop of N H_c
    struct Check {
      std::string name;
      std::string scene;
      std::vector<std::string> set;
    };
    std::vector<Check> checks;
    for (std::size_t ci = 0; ci < cands.size(); ++ci) {
      const Candidate& c = cands[ci];
      const bool ranked_check = ci < n_top && static_cast<int>(ci) < def.verify_top;
      if (!ranked_check && c.name != "open" && c.name != "controlled") continue;
      std::vector<std::string> set{fmt::format("integration.drop={}", drop)};
      if (c.name == "controlled") {
        set.push_back("protocol.kind=\"controlled\"");
        set.push_back(fmt::format("protocol.T={}", T));
        set.push_back(fmt::format("protocol.switch_orifices=[{}, {}]", sw[0], sw[1]));
        set.push_back(fmt::format("protocol.switches={}", static_cast<int>(std::ceil(drop / T)) + 2));
      } else if (c.name == "open") {
        set.push_back("protocol.kind=\"open\"");
      } else {
        set.push_back("protocol.kind=\"schedule\"");
        set.push_back("protocol.schedule=" + schedule_protocol_toml(states, c.schedule, drop));
      }
      checks.push_back({c.name, def.scene, set});
    }
    if (!def.random_scene.empty())
      checks.push_back({"random", def.random_scene, {fmt::format("integration.drop={}", drop)}});
    std::vector<std::pair<Scene, fs::path>> runs;
    for (const auto& ch : checks)
      for (int seed : def.verify_seeds) {
        auto set = ch.set;
        set.push_back(fmt::format("seed={}", seed));
        runs.emplace_back(scene_with(ch.scene, set), out / "verify" / fmt::format("{}__seed={}", ch.name, seed));
      }
    for (const auto& [scene, dir] : runs) {
      if (const int rc = run_folder(scene, dir); rc != 0) return rc;
      verify_dem_s += run_wall_s(dir);
    }
    for (const auto& ch : checks) {
      std::vector<std::vector<double>> rows;
      for (int seed : def.verify_seeds)
        rows.push_back(
            mixing_per_drop((out / "verify" / fmt::format("{}__seed={}", ch.name, seed)).string(), model.cycle_drop, N).M);
      // Only the cycles every seed reached.
      std::size_t common = rows.front().size();
      for (const auto& r : rows) common = std::min(common, r.size());
      for (auto& r : rows) r.resize(common);
      auto [mean, sd] = mean_and_sd(rows);
      Measured m;
      m.seeds = static_cast<int>(rows.size());
      m.M = mean;
      for (double s : sd) m.M_err.push_back(rows.size() >= 2 ? s / std::sqrt(static_cast<double>(rows.size())) : NAN);
      measured[ch.name] = m;
    }
    verify_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t2).count();
  }

  // Outputs.
  {
    std::ofstream csv(out / "design.csv");
    csv << "rank,schedule,score,value,M_final,throughput,cycles_to_target\n";
    for (std::size_t k = 0; k < ranked.size(); ++k)
      csv << fmt::format("{},\"{}\",{:.6g},{:.6g},{:.6g},{:.6g},{}\n", k + 1,
                         mapping::describe_schedule(model, ranked[k].schedule), ranked[k].score, ranked[k].value,
                         ranked[k].M.back(), ranked[k].throughput, ranked[k].cycles_to_target);
  }
  nlohmann::json j;
  j["scene"] = def.scene;
  j["set"] = def.set;
  j["objective"] = {{"describe", def.objective.describe()},
                    {"cycles", N},
                    {"target", def.objective.target},
                    {"throughput_penalty", def.objective.throughput_penalty}};
  j["family"] = {{"closed", def.closed},
                 {"phase_drops", def.phase_drops},
                 {"max_phases", def.max_phases},
                 {"schedules", search.schedules.size()},
                 {"family_size", search.family_size},
                 {"exhaustive", search.exhaustive}};
  nlohmann::json st = nlohmann::json::array();
  for (std::size_t a = 0; a < states.size(); ++a)
    st.push_back({{"state", mapping::state_name(states[a])},
                  {"run", mdef.runs[a].run_dir},
                  {"surface_passes", learned.samples[a]},
                  {"first_passes", learned.first_samples[a]},
                  {"mean_pass_drop", number_or_null(learned.mean_pass_drop[a])},
                  {"drop_rate", model.states[a].drop_rate},
                  {"throughput", mapping::schedule_throughput(model, {{{static_cast<int>(a), 1.0}}})}});
  j["model"] = {{"cycle_drop", model.cycle_drop},
                {"cells", def.cells},
                {"warmup_cycles", def.warmup_cycles},
                {"train_drop", train_drop},
                {"bootstrap", def.bootstrap},
                {"states", st},
                {"notes", "a pass is moved by the kernel of the state it ends in; in window k = drop [k H_c, "
                          "(k+1) H_c) a grain leaves with probability min(1, sum_s f_s H_c / D_s), by the states' "
                          "kernels weighted by f_s / D_s, the fill's grains by the first-pass kernels and drops "
                          "(mapping/schedule.hpp); M_err: standard deviation over bootstrap resamples of the "
                          "training grains"}};
  nlohmann::json cj = nlohmann::json::array();
  for (const auto& c : cands) {
    nlohmann::json e = {{"name", c.name},
                        {"schedule", c.what},
                        {"score", c.score.score},
                        {"score_err", number_or_null(c.score_err)},
                        {"value", c.score.value},
                        {"M", c.score.M},
                        {"M_err", numbers_or_null(c.M_err)},
                        {"throughput", c.score.throughput},
                        {"mixing_rate", number_or_null(c.score.mixing_rate)},
                        {"cycles_to_target", c.score.cycles_to_target},
                        {"best_share", number_or_null(c.best_share)},
                        {"protocol_schedule",
                         schedule_protocol_toml(states, c.schedule, std::min(60.0 * c.schedule.period(), 4.0 * H))}};
    if (const auto it = measured.find(c.name); it != measured.end())
      e["dem"] = {{"M", numbers_or_null(it->second.M)}, {"M_err", numbers_or_null(it->second.M_err)},
                  {"seeds", it->second.seeds}};
    cj.push_back(e);
  }
  j["candidates"] = cj;
  if (const auto it = measured.find("random"); it != measured.end())
    j["random_dem"] = {{"scene", def.random_scene},
                       {"M", numbers_or_null(it->second.M)},
                       {"M_err", numbers_or_null(it->second.M_err)},
                       {"seeds", it->second.seeds}};
  j["verify_seeds"] = def.verify_seeds;
  j["cost"] = {{"train_s", train_s}, {"search_s", search_s}, {"verify_s", verify_s},
               {"train_dem_s", train_dem_s}, {"verify_dem_s", verify_dem_s},
               {"notes", "wall seconds of this call: training (0 when reused), learning + resampling + search, DEM checks; "
                          "*_dem_s: the fill and discharge wall time the training and check runs' summaries record"}};
  std::ofstream(out / "design.json") << j.dump(1) << "\n";

  // The picture: predicted M per cycle of the top schedules and baselines, and the DEM's where measured.
  const Rgb colors[] = {{214, 39, 40}, {31, 119, 180}, {44, 160, 44}, {148, 103, 189}, {140, 86, 75}, {23, 190, 207}};
  auto cycles_axis = [](std::size_t n) {
    std::vector<double> v(n);
    for (std::size_t k = 0; k < n; ++k) v[k] = static_cast<double>(k);
    return v;
  };
  LinePlot plot;
  plot.title = fmt::format("Valve schedules on learned maps: predicted M per cycle ({})", def.objective.describe());
  plot.x_axis.label = "cycle n";
  plot.y_axis.label = std::string(1, 'M');
  plot.legend_corner = LegendCorner::TopLeft;
  int color = 0;
  for (const auto& c : cands) {
    if (c.name != "best" && c.name != "open" && c.name != "controlled" && c.name != "rank2" && !measured.count(c.name))
      continue;
    Series s{fmt::format("{}: {}", c.name, c.what), cycles_axis(c.score.M.size()), c.score.M, colors[color++ % 6]};
    s.dashed = true;
    const Rgb col = s.color;
    plot.add(s);
    if (const auto it = measured.find(c.name); it != measured.end() && !it->second.M.empty()) {
      Series d{fmt::format("{}: DEM, {} seeds", c.name, it->second.seeds), cycles_axis(it->second.M.size()),
               it->second.M, col};
      d.marker = Marker::Circle;
      d.line = false;
      for (double e : it->second.M_err) d.y_err.push_back(std::isfinite(e) ? e : 0.0);
      plot.add(d);
    }
  }
  if (const auto it = measured.find("random"); it != measured.end() && !it->second.M.empty()) {
    Series d{fmt::format("random (own scene): DEM, {} seeds", it->second.seeds), cycles_axis(it->second.M.size()),
             it->second.M, {0, 0, 0}};
    d.marker = Marker::Square;
    plot.add(d);
  }
  plot.write_png((out / "design_M.png").string());

  {
    std::ofstream md(out / "design.md");
    md << fmt::format("# Valve-schedule design: {}\n\nObjective: {} (throughput penalty {}). {} schedules {}; "
                      "H_c = {:.4g} d of drop per cycle.\n\n",
                      def.scene, def.objective.describe(), def.objective.throughput_penalty, search.schedules.size(),
                      search.exhaustive ? "(the whole family)" : "(a random sample of the family)", model.cycle_drop);
    md << "| candidate | schedule | predicted M(" << N << ") | boot. sd | throughput | best in resamples | DEM M("
       << N << ") |\n|---|---|---|---|---|---|---|\n";
    for (const auto& c : cands) {
      std::string dem = "";
      if (const auto it = measured.find(c.name); it != measured.end())
        dem = static_cast<int>(it->second.M.size()) > N
                  ? fmt::format("{:.3f} +- {:.3f}", it->second.M[N], it->second.M_err[N])
                  : fmt::format("(reached cycle {})", static_cast<int>(it->second.M.size()) - 1);
      md << fmt::format("| {} | {} | {:.3f} | {} | {:.3f} | {} | {} |\n", c.name, c.what, c.score.M.back(),
                        c.M_err.empty() ? "" : fmt::format("{:.3f}", c.M_err.back()), c.score.throughput,
                        std::isfinite(c.best_share) ? fmt::format("{:.2f}", c.best_share) : "", dem);
    }
    if (const auto it = measured.find("random"); it != measured.end() && static_cast<int>(it->second.M.size()) > N)
      md << fmt::format("\nRandom mechanism on {} (DEM, {} seeds): M({}) = {:.3f} +- {:.3f}\n", def.random_scene,
                        it->second.seeds, N, it->second.M[N], it->second.M_err[N]);
  }
  log << fmt::format("jamix design: best: {}; predicted {} = {:.3f}{} (all open {:.3f}, controlled T = {:.3g} d "
                     "{:.3f}); wrote {}\n",
                     cands.front().what, def.objective.describe(), cands.front().score.value,
                     cands.front().M_err.empty() ? "" : fmt::format(" +- {:.3f}", cands.front().score_err),
                     cands[n_top].score.value, T, cands[n_top + 1].score.value, (out / "design.json").string());
  return 0;
}

}  // namespace jamix::study
