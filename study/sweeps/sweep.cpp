#include "jamix/study/sweeps/sweep.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <nlohmann/json.hpp>
#include <ostream>
#include <sstream>
#include <string_view>

#include "jamix/arches/jamstats.hpp"
#include "jamix/arches/statistics.hpp"
#include "jamix/dem/errors.hpp"
#include "jamix/study/analysis/regime.hpp"
#include "jamix/study/models/fidelity.hpp"
#include "jamix/study/plot/plot.hpp"
#include "jamix/study/run/scene.hpp"

namespace jamix::study {

namespace fs = std::filesystem;

namespace {

// Splits at commas that are not inside [...], {...} or quotes.
std::vector<std::string> split_top_level(const std::string& s) {
  std::vector<std::string> parts;
  std::string cur;
  int depth = 0;
  bool quoted = false;
  for (char c : s) {
    if (c == '"') quoted = !quoted;
    if (!quoted && (c == '[' || c == '{')) ++depth;
    if (!quoted && (c == ']' || c == '}')) --depth;
    if (c == ',' && depth == 0 && !quoted) {
      parts.push_back(cur);
      cur.clear();
    } else {
      cur += c;
    }
  }
  parts.push_back(cur);
  return parts;
}

std::string trim(const std::string& s) {
  const auto a = s.find_first_not_of(" \t"), b = s.find_last_not_of(" \t");
  return a == std::string::npos ? "" : s.substr(a, b - a + 1);
}

std::optional<double> to_number(const std::string& s) {
  try {
    std::size_t used = 0;
    const double v = std::stod(s, &used);
    if (used == s.size() && std::isfinite(v)) return v;
  } catch (const std::exception&) {
  }
  return std::nullopt;
}

int decimals(const std::string& s) {
  const auto dot = s.find('.');
  return dot == std::string::npos ? 0 : static_cast<int>(s.size() - dot - 1);
}

}  // namespace

SweepGrid parse_sweep_grid(const std::string& arg) {
  const auto eq = arg.find('=');
  if (eq == std::string::npos || eq == 0 || eq + 1 == arg.size())
    throw InputError(fmt::format("--grid {}: expected KEY=V1,V2,... or KEY=FROM:TO:STEP, e.g. "
                                 "--grid silo.orifice_width=2.0:3.0:0.2",
                                 arg));
  SweepGrid g{trim(arg.substr(0, eq)), {}};
  const std::string rhs = trim(arg.substr(eq + 1));
  const bool range = rhs.find(':') != std::string::npos && rhs.find_first_of("\"[{,") == std::string::npos;
  if (range) {
    std::vector<std::string> p;
    std::stringstream ss(rhs);
    for (std::string x; std::getline(ss, x, ':');) p.push_back(trim(x));
    const auto from = p.size() == 3 ? to_number(p[0]) : std::nullopt, to = p.size() == 3 ? to_number(p[1]) : std::nullopt,
               step = p.size() == 3 ? to_number(p[2]) : std::nullopt;
    if (!from || !to || !step || !(*step > 0.0) || !(*to >= *from))
      throw InputError(fmt::format("--grid {}: a range is FROM:TO:STEP with numbers FROM <= TO and STEP > 0", arg));
    const int places = std::max({decimals(p[0]), decimals(p[1]), decimals(p[2])});
    const long n = std::lround(std::floor((*to - *from) / *step + 1e-9));
    if (n > 10000) throw InputError(fmt::format("--grid {}: {} values; at most 10001", arg, n + 1));
    for (long i = 0; i <= n; ++i) g.values.push_back(fmt::format("{:.{}f}", *from + i * *step, places));
  } else {
    for (const std::string& v : split_top_level(rhs)) {
      if (trim(v).empty()) throw InputError(fmt::format("--grid {}: an empty value", arg));
      g.values.push_back(trim(v));
    }
  }
  return g;
}

std::vector<int> parse_sweep_seeds(const std::string& arg) {
  std::vector<int> seeds;
  auto seed = [&](const std::string& s) {
    const auto v = to_number(trim(s));
    if (!v || *v < 0 || *v != std::floor(*v) || *v > 2e9)
      throw InputError(fmt::format("--seeds {}: '{}' is not a whole number >= 0 (give 1,2,5 or 1:4)", arg, s));
    return static_cast<int>(*v);
  };
  if (const auto colon = arg.find(':'); colon != std::string::npos) {
    const int a = seed(arg.substr(0, colon)), b = seed(arg.substr(colon + 1));
    if (b < a || b - a > 10000) throw InputError(fmt::format("--seeds {}: need FROM <= TO, at most 10001 seeds", arg));
    for (int s = a; s <= b; ++s) seeds.push_back(s);
  } else {
    for (const std::string& s : split_top_level(arg)) seeds.push_back(seed(s));
  }
  return seeds;
}

void SweepDef::validate() const {
  if (scene.empty()) throw InputError("sweep: a scene file is required (jamix sweep SCENE.toml --grid ...)");
  if (out.empty()) throw InputError("sweep: --out DIR is required");
  if (grids.empty()) throw InputError("sweep: give at least one --grid KEY=V1,V2,...");
  for (std::size_t i = 0; i < grids.size(); ++i)
    for (std::size_t j = 0; j < i; ++j)
      if (grids[i].key == grids[j].key) throw InputError(fmt::format("sweep: --grid {} is given twice", grids[i].key));
  for (const SweepGrid& g : grids)
    if (g.key == "seed") throw InputError("sweep: sweep seeds with --seeds, not --grid seed=...");
  if (seeds.empty()) throw InputError("sweep: --seeds needs at least one seed");
  if (!std::isfinite(warmup)) throw InputError(fmt::format("sweep: --warmup {}: must be a finite number of tau", warmup));
  if (shard_count < 1 || shard_index < 0 || shard_index >= shard_count)
    throw InputError(fmt::format("sweep: --shard {}/{}: need 0 <= i < n", shard_index, shard_count));
  if (!reference.empty()) read_sweep_references(reference);  // a bad file fails now, not after the runs
}

std::string sweep_variant_name(const std::vector<std::pair<std::string, std::string>>& point, int seed) {
  std::string name;
  for (const auto& [key, value] : point) {
    std::string v;
    for (char c : value)
      if (c != '"' && c != '\'' && c != ' ') v += (c == '/' ? '_' : c);
    name += key + "=" + v + "__";
  }
  return name + "seed=" + std::to_string(seed);
}

namespace {

using Point = std::vector<std::pair<std::string, std::string>>;

struct Variant {
  std::size_t point;  // index into the grid points
  int seed;
  std::string name;
  Scene scene;
};

std::vector<Point> grid_points(const std::vector<SweepGrid>& grids) {
  std::vector<Point> points{{}};
  for (const SweepGrid& g : grids) {
    std::vector<Point> next;
    for (const Point& p : points)
      for (const std::string& v : g.values) {
        Point q = p;
        q.emplace_back(g.key, v);
        next.push_back(q);
      }
    points = std::move(next);
  }
  return points;
}

std::vector<Variant> variants(const SweepDef& def, const std::vector<Point>& points) {
  std::vector<Variant> vs;
  for (std::size_t i = 0; i < points.size(); ++i)
    for (int seed : def.seeds) {
      std::vector<std::string> set = def.set;
      for (const auto& [key, value] : points[i]) set.push_back(key + "=" + value);
      set.push_back("seed=" + std::to_string(seed));
      const std::string name = sweep_variant_name(points[i], seed);
      try {
        vs.push_back({i, seed, name, read_scene_file(def.scene, set)});
      } catch (const InputError& e) {
        throw InputError(fmt::format("sweep: variant {}: {}", name, e.what()));
      }
    }
  return vs;
}

std::optional<double> last_mixing(const fs::path& csv) {
  std::ifstream in(csv);
  std::string line, last;
  if (!std::getline(in, line)) return std::nullopt;  // header
  while (std::getline(in, line))
    if (!line.empty()) last = line;
  if (last.empty()) return std::nullopt;
  std::stringstream row(last);
  std::string t, drop, M;
  std::getline(row, t, ',');
  std::getline(row, drop, ',');
  std::getline(row, M, ',');
  return to_number(M);
}

nlohmann::json rate_json(const arches::RateEstimate& r) {
  return {{"events", r.events}, {"exposure", r.exposure}, {"rate", r.rate ? nlohmann::json(*r.rate) : nlohmann::json()},
          {"stderr", r.stderr_rate ? nlohmann::json(*r.stderr_rate) : nlohmann::json()},
          {"ci", r.ci_lo ? nlohmann::json::array({*r.ci_lo, *r.ci_hi}) : nlohmann::json()}};
}

// The pooled observables of one grid point's finished seeds (see sweep.hpp).
nlohmann::json point_observables(const std::vector<fs::path>& dirs, double warmup) {
  std::vector<arches::RunRecord> records;
  std::vector<double> flow, M_end, t_all_jammed;
  nlohmann::json seeds = nlohmann::json::array();
  for (const fs::path& d : dirs) {
    records.push_back(arches::read_run_dir(d.string()));
    records.back().name = d.filename().string();
    std::ifstream in(d / "summary.json");
    const auto s = nlohmann::json::parse(in);
    const std::string why = s.value("ended_because", std::string());
    const bool jammed_out = why.find("every orifice jammed") != std::string::npos;
    if (jammed_out) t_all_jammed.push_back(s.value("t_end", 0.0));
    if (s.contains("flow_rate_total") && s["flow_rate_total"].is_number()) flow.push_back(s["flow_rate_total"]);
    const auto M = last_mixing(d / "mixing.csv");
    if (M) M_end.push_back(*M);
    seeds.push_back({{"run", d.filename().string()}, {"seed", s["scene"].value("seed", -1)},
                     {"t_end", s.value("t_end", 0.0)}, {"ended_because", why}, {"jams", s.value("jams", 0)},
                     {"clear_gap", s.contains("orifices_as_built") ? s["orifices_as_built"][0]["clear_gap"]
                                                                   : nlohmann::json()}});
  }
  arches::JamStatsDef jd;
  jd.warmup = warmup;
  const arches::JamStatistics st = arches::analyze_runs(records, jd);
  const nlohmann::json& sum = st.summary;
  // Per seed: the regime's criteria, and the exits' time with >= 2 orifices flowing, pooled below.
  double with_exits = 0.0, sampled = 0.0;
  int regime_met = 0;
  RegimeCriteria criteria;
  criteria.warmup = warmup;
  for (std::size_t r = 0; r < records.size(); ++r) {
    const RegimeCheck c = check_regime(records[r], criteria);
    with_exits += c.exits_ge2_time, sampled += c.exits_sampled_time;
    regime_met += c.met();
    seeds[r]["regime"] = {{"met", c.met()},
                          {"jams", c.jams},
                          {"unjams", c.unjams},
                          {"p_flowing_ge2", c.p_flowing_ge2},
                          {"p_exits_ge2", c.p_exits_ge2},
                          {"all_jammed_time", c.all_jammed_time},
                          {"no_exit_time", c.no_exit_time}};
  }
  const double total = sum["total_time"];
  double flowing = 0.0, jammed = 0.0;
  for (const auto& f : sum["flow_fraction"]) {
    flowing += f["flowing"].get<double>() * total;
    jammed += f["jammed"].get<double>() * total;
  }
  long jams = 0, unjams = 0;
  for (const auto& r : sum["runs"]) jams += r["jams"].get<long>(), unjams += r["unjams"].get<long>();
  const auto& frac = sum["flowing_count"]["time_fraction"];
  double ge2 = 0.0;
  for (std::size_t m = 2; m < frac.size(); ++m) ge2 += frac[m].get<double>();
  nlohmann::json o;
  o["runs"] = dirs.size();
  o["time"] = total;
  o["jams"] = jams;
  o["unjams"] = unjams;
  o["jam_rate"] = rate_json(arches::poisson_rate(jams, flowing));
  o["unjam_rate"] = rate_json(arches::poisson_rate(unjams, jammed));
  o["flowing_time_fraction"] = frac;
  o["p_flowing_ge2"] = ge2;
  o["p_exits_ge2"] = sampled > 0 ? nlohmann::json(with_exits / sampled) : nlohmann::json();
  o["mean_flowing"] = sum["flowing_count"]["mean"];
  o["avalanche"] = {{"complete", sum["avalanche"]["complete"]},
                    {"mean", sum["avalanche"].value("mean", nlohmann::json())},
                    {"ci", sum["avalanche"].value("mean_ci", nlohmann::json())}};
  double t_mean = 0.0;
  for (double t : t_all_jammed) t_mean += t / t_all_jammed.size();
  o["all_jammed"] = {{"runs", t_all_jammed.size()},
                     {"mean_time", t_all_jammed.empty() ? nlohmann::json() : nlohmann::json(t_mean)}};
  auto mean_err = [](const std::vector<double>& v) -> nlohmann::json {
    if (v.empty()) return nullptr;
    const arches::MeanEstimate m = arches::mean_with_ci(v);
    return {{"mean", m.mean}, {"stderr", v.size() > 1 ? nlohmann::json(m.stddev / std::sqrt(v.size())) : nlohmann::json()}};
  };
  o["flow_rate"] = mean_err(flow);
  o["M_end"] = mean_err(M_end);
  o["regime_runs"] = regime_met;
  // The paper's mechanism: a jammed orifice is unjammed by its flowing neighbours.
  o["by_neighbours_flowing"] = {{"all", st.markov["pooled"]},
                                {"one_adjacent", st.markov["pooled_by_adjacent_orifices"]["one"]},
                                {"two_adjacent", st.markov["pooled_by_adjacent_orifices"]["two"]}};
  nlohmann::json survival = nlohmann::json::array({nlohmann::json::array({0.0, 1.0})});
  for (const arches::SurvivalPoint& sp : st.jam_survival) survival.push_back({sp.t, sp.survival});
  double longest = 0.0;  // the curve is known up to the longest jam, censored or not
  for (const arches::JamSpell& j : st.jams) longest = std::max(longest, j.duration);
  if (longest > survival.back()[0].get<double>()) survival.push_back({longest, survival.back()[1]});
  o["jam_survival"] = survival;  // Kaplan-Meier of jam durations (censored jams included), [duration, S]
  o["seeds"] = seeds;
  return o;
}

std::string num(const nlohmann::json& j, const char* fmt_spec = "{:.4g}") {
  return j.is_number() ? fmt::format(fmt::runtime(fmt_spec), j.get<double>()) : "";
}

// The observables plotted against the first grid key (sweep_<name>.png), the
// names a --reference file may use.
constexpr std::array<std::string_view, 6> kPlottedObservables = {"jam_rate",     "unjam_rate", "p_flowing_ge2",
                                                                 "mean_flowing", "avalanche",  "all_jammed_time"};

void report(const SweepDef& def, const std::vector<Point>& points, const std::vector<Variant>& vs, std::ostream& log) {
  nlohmann::json rows = nlohmann::json::array();
  std::vector<std::size_t> reported;  // point indices with a row
  for (std::size_t p = 0; p < points.size(); ++p) {
    std::vector<fs::path> dirs;
    for (const Variant& v : vs)
      if (v.point == p && fs::exists(fs::path(def.out) / v.name / "summary.json")) dirs.push_back(fs::path(def.out) / v.name);
    if (dirs.empty()) continue;
    nlohmann::json row;
    for (const auto& [key, value] : points[p]) row["point"][key] = value;
    row["observables"] = point_observables(dirs, def.warmup);
    rows.push_back(row);
    reported.push_back(p);
  }
  if (rows.empty()) {
    log << "jamix sweep: no finished variant yet; nothing to report\n";
    return;
  }
  {
    std::ofstream(fs::path(def.out) / "sweep.json")
        << nlohmann::json({{"scene", def.scene}, {"set", def.set}, {"seeds", def.seeds}, {"points", rows}}).dump(2)
        << "\n";
  }
  const std::vector<std::string> columns = {
      "runs", "time", "jams", "unjams", "jam_rate", "jam_rate_lo", "jam_rate_hi", "unjam_rate", "unjam_rate_lo",
      "unjam_rate_hi", "p_flowing_ge2", "p_exits_ge2", "mean_flowing", "avalanche_mean", "all_jammed_runs", "all_jammed_mean_time",
      "flow_rate", "flow_rate_err", "M_end", "regime_runs"};
  auto values = [](const nlohmann::json& o) {
    auto ci = [](const nlohmann::json& r, int i) { return r["ci"].is_array() ? r["ci"][i] : nlohmann::json(); };
    return std::vector<nlohmann::json>{
        o["runs"], o["time"], o["jams"], o["unjams"], o["jam_rate"]["rate"], ci(o["jam_rate"], 0),
        ci(o["jam_rate"], 1), o["unjam_rate"]["rate"], ci(o["unjam_rate"], 0), ci(o["unjam_rate"], 1),
        o["p_flowing_ge2"], o["p_exits_ge2"], o["mean_flowing"], o["avalanche"]["mean"], o["all_jammed"]["runs"],
        o["all_jammed"]["mean_time"], o["flow_rate"].is_object() ? o["flow_rate"]["mean"] : nlohmann::json(),
        o["flow_rate"].is_object() ? o["flow_rate"]["stderr"] : nlohmann::json(),
        o["M_end"].is_object() ? o["M_end"]["mean"] : nlohmann::json(), o["regime_runs"]};
  };
  {
    std::ofstream csv(fs::path(def.out) / "sweep.csv");
    std::ofstream md(fs::path(def.out) / "sweep.md");
    for (const SweepGrid& g : def.grids) csv << g.key << ",";
    for (std::size_t c = 0; c < columns.size(); ++c) csv << columns[c] << (c + 1 < columns.size() ? "," : "\n");
    md << "|";
    for (const SweepGrid& g : def.grids) md << " " << g.key << " |";
    md << " seeds | time [tau] | jams | unjams | jam rate [1/tau] | unjam rate [1/tau] | p(>= 2 flowing) | p(>= 2 "
          "exits in 5 tau) | mean flowing | avalanche [grains] | all jammed | flow rate [1/tau] | regime |\n|";
    for (std::size_t k = 0; k < def.grids.size() + 13; ++k) md << "---|";
    md << "\n";
    for (const auto& row : rows) {
      const auto& o = row["observables"];
      for (const SweepGrid& g : def.grids) csv << row["point"][g.key].get<std::string>() << ",";
      const auto v = values(o);
      for (std::size_t c = 0; c < v.size(); ++c)
        csv << (v[c].is_number() ? fmt::format("{:.6g}", v[c].get<double>()) : "") << (c + 1 < v.size() ? "," : "\n");
      md << "|";
      for (const SweepGrid& g : def.grids) md << " " << row["point"][g.key].get<std::string>() << " |";
      auto rate = [&](const nlohmann::json& r) {
        return r["rate"].is_number() && r["ci"].is_array()
                   ? fmt::format("{:.3g} [{:.3g}, {:.3g}]", r["rate"].get<double>(), r["ci"][0].get<double>(),
                                 r["ci"][1].get<double>())
                   : std::string("-");
      };
      md << fmt::format(" {} | {:.0f} | {} | {} | {} | {} | {:.2f} | {} | {:.2f} | {} | {} of {}{} | {} | {} of {} |\n",
                        o["runs"].get<int>(), o["time"].get<double>(), o["jams"].get<long>(), o["unjams"].get<long>(),
                        rate(o["jam_rate"]), rate(o["unjam_rate"]), o["p_flowing_ge2"].get<double>(),
                        num(o["p_exits_ge2"], "{:.2f}"),
                        o["mean_flowing"].get<double>(), num(o["avalanche"]["mean"], "{:.1f}"),
                        o["all_jammed"]["runs"].get<int>(), o["runs"].get<int>(),
                        o["all_jammed"]["mean_time"].is_number()
                            ? fmt::format(" (mean {:.0f} tau)", o["all_jammed"]["mean_time"].get<double>())
                            : "",
                        o["flow_rate"].is_object() ? num(o["flow_rate"]["mean"], "{:.3f}") : "",
                        o["regime_runs"].get<int>(), o["runs"].get<int>());
    }
    // Rates by the number of adjacent orifices flowing (the Markov model's condition).
    md << "\n|";
    for (const SweepGrid& g : def.grids) md << " " << g.key << " |";
    md << " orifices | rate | 0 neighbours flowing | 1 | 2 |\n|";
    for (std::size_t k = 0; k < def.grids.size() + 5; ++k) md << "---|";
    md << "\n";
    for (const auto& row : rows) {
      const auto& by = row["observables"]["by_neighbours_flowing"];
      for (const auto& [cls, label] : {std::pair{"all", "all"}, std::pair{"one_adjacent", "beside a wall"},
                                        std::pair{"two_adjacent", "inner"}})
        for (const char* kind : {"jam", "unjam"}) {
          md << "|";
          for (const SweepGrid& g : def.grids) md << " " << row["point"][g.key].get<std::string>() << " |";
          md << fmt::format(" {} | {} |", label, kind);
          for (std::size_t m = 0; m < 3; ++m) {
            const nlohmann::json r = m < by[cls][kind].size() ? by[cls][kind][m] : nlohmann::json();
            md << (r.is_object() && r["rate"].is_number()
                       ? fmt::format(" {:.3g} ({} in {:.0f} tau) |", r["rate"].get<double>(), r["events"].get<long>(),
                                     r["exposure"].get<double>())
                       : std::string(" - |"));
          }
          md << "\n";
        }
    }
    md << "\nRates: Poisson MLE with exact (Garwood) 95 % intervals, after the warm-up (" +
              (def.warmup >= 0 ? fmt::format("{:g} tau", def.warmup) : std::string("each run's jamming.warmup")) + "); "
          "jam rate per tau of an orifice flowing, unjam rate per tau of an orifice jammed. Regime: the seeds that meet "
          "every criterion of `jamix regime` (the paper's random mechanism).\n";
  }
  // Plots against the first grid key (numeric values only), one series per value of the other keys.
  std::vector<double> xs;
  bool numeric = true;
  for (std::size_t r = 0; r < rows.size(); ++r) {
    const auto x = to_number(points[reported[r]].front().second);
    numeric = numeric && x.has_value();
    xs.push_back(x.value_or(0.0));
  }
  if (!numeric) {
    log << fmt::format("jamix sweep: {} has values that are not numbers; no plots\n", def.grids.front().key);
  } else {
    auto others = [&](std::size_t r) {
      std::string label;
      for (std::size_t k = 1; k < points[reported[r]].size(); ++k)
        label += (label.empty() ? "" : ", ") + points[reported[r]][k].first + " = " + points[reported[r]][k].second;
      return label;
    };
    struct Observable {
      const char* name;  // one of kPlottedObservables; the plot is sweep_<name>.png
      const char* title;
      const char* y_label;
      std::function<std::optional<std::pair<double, double>>(const nlohmann::json&)> get;  // value, error bar
    };
    auto rate_of = [](const char* key) {
      return [key](const nlohmann::json& o) -> std::optional<std::pair<double, double>> {
        const auto& r = o[key];
        if (!r["rate"].is_number()) return std::nullopt;
        return std::pair{r["rate"].get<double>(), r["stderr"].is_number() ? r["stderr"].get<double>() : 0.0};
      };
    };
    const std::vector<Observable> observables = {
        {"jam_rate", "Jams per tau of an orifice flowing", "jam rate [1/tau]", rate_of("jam_rate")},
        {"unjam_rate", "Unjams per tau of an orifice jammed", "unjam rate [1/tau]", rate_of("unjam_rate")},
        {"p_flowing_ge2", "Fraction of the time with >= 2 orifices flowing", "p(>= 2 flowing)",
         [](const nlohmann::json& o) { return std::optional<std::pair<double, double>>({o["p_flowing_ge2"], 0.0}); }},
        {"mean_flowing", "Orifices flowing, time-averaged", "mean flowing",
         [](const nlohmann::json& o) { return std::optional<std::pair<double, double>>({o["mean_flowing"], 0.0}); }},
        {"avalanche", "Mean avalanche size", "grains per avalanche",
         [](const nlohmann::json& o) -> std::optional<std::pair<double, double>> {
           if (!o["avalanche"]["mean"].is_number()) return std::nullopt;
           return std::pair{o["avalanche"]["mean"].get<double>(), 0.0};
         }},
        {"all_jammed_time", "Time to every orifice jammed (mean over the seeds that jammed out)",
         "time [tau]", [](const nlohmann::json& o) -> std::optional<std::pair<double, double>> {
           if (!o["all_jammed"]["mean_time"].is_number()) return std::nullopt;
           return std::pair{o["all_jammed"]["mean_time"].get<double>(), 0.0};
         }}};
    const std::vector<SweepReference> references = def.reference.empty() ? std::vector<SweepReference>{}
                                                                          : read_sweep_references(def.reference);
    for (const Observable& ob : observables) {
      LinePlot plot;
      plot.title = ob.title;
      plot.x_axis.label = def.grids.front().key;
      plot.y_axis.label = ob.y_label;
      std::map<std::string, Series> by_label;
      for (std::size_t r = 0; r < rows.size(); ++r) {
        const auto v = ob.get(rows[r]["observables"]);
        if (!v) continue;
        Series& s = by_label[others(r)];
        s.label = others(r);
        s.x.push_back(xs[r]);
        s.y.push_back(v->first);
        s.y_err.push_back(v->second);
      }
      int c = 0;
      for (auto& [label, s] : by_label) {
        s.color = kSeriesPalette[c++ % kSeriesPalette.size()];
        s.marker = Marker::Circle;
        s.marker_size = 4.0;
        plot.add(s);
      }
      Series ref;  // reference values (a paper's statements), drawn as labelled open markers without a line
      for (const SweepReference& r : references)
        if (r.observable == ob.name) {
          ref.x.push_back(r.x);
          ref.y.push_back(r.y);
          ref.point_labels.push_back(r.label);
        }
      if (!plot.series().empty() && !ref.x.empty()) {
        ref.label = "reference";
        ref.color = Rgb{0, 0, 0};
        ref.marker = Marker::Diamond;
        ref.marker_size = 6.0;
        ref.line = false;
        plot.add(ref);
      }
      if (!plot.series().empty())
        plot.write_png((fs::path(def.out) / (std::string("sweep_") + ob.name + ".png")).string());
    }
  }
  // Jam durations as survival curves, one per grid point: a constant unjam
  // rate u would be a straight line exp(-u t) on this log axis.
  {
    LinePlot plot;
    plot.title = "Survival of jams (Kaplan-Meier, censored jams included)";
    plot.x_axis.label = "jam duration [tau]";
    plot.y_axis.label = "P(jam lasts longer)";
    plot.y_axis.log = true;
    for (std::size_t r = 0; r < rows.size(); ++r) {
      Series s;
      for (const auto& [key, value] : points[reported[r]]) s.label += (s.label.empty() ? "" : ", ") + key + " = " + value;
      double previous = 1.0;
      for (const auto& pt : rows[r]["observables"]["jam_survival"]) {
        const double t = pt[0], S = pt[1];
        if (!(S > 0.0)) break;  // the log axis cannot show 0
        s.x.push_back(t), s.y.push_back(previous);  // a staircase: S drops at each end
        s.x.push_back(t), s.y.push_back(S);
        previous = S;
      }
      if (s.x.size() < 4) continue;  // no jam ended: nothing to draw
      s.color = kSeriesPalette[r % kSeriesPalette.size()];
      plot.add(s);
    }
    if (!plot.series().empty()) plot.write_png((fs::path(def.out) / "sweep_jam_survival.png").string());
  }
  log << fmt::format("jamix sweep: report of {} grid points in {}: sweep.csv, sweep.json, sweep.md, sweep_*.png\n",
                     rows.size(), def.out);
}

}  // namespace

std::vector<SweepReference> read_sweep_references(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(fmt::format("--reference {}: cannot read the file", path));
  std::vector<SweepReference> refs;
  std::string line;
  int line_no = 0;
  while (std::getline(in, line)) {
    ++line_no;
    if (line.empty() || line[0] == '#') continue;
    std::stringstream row(line);
    std::string observable, x, y, label;
    std::getline(row, observable, ',');
    std::getline(row, x, ',');
    std::getline(row, y, ',');
    std::getline(row, label);
    if (line_no == 1 && observable == "observable") continue;  // header
    const auto xv = to_number(trim(x)), yv = to_number(trim(y));
    if (!xv || !yv)
      throw InputError(fmt::format("--reference {}:{}: '{}': expected observable,x,y,label with numbers x and y",
                                   path, line_no, line));
    if (std::find(kPlottedObservables.begin(), kPlottedObservables.end(), trim(observable)) ==
        kPlottedObservables.end())
      throw InputError(fmt::format("--reference {}:{}: observable '{}': allowed are {}", path, line_no, observable,
                                   fmt::join(kPlottedObservables, ", ")));
    refs.push_back({trim(observable), *xv, *yv, trim(label)});
  }
  return refs;
}

int sweep(const SweepDef& def, std::ostream& log) {
  def.validate();
  const std::vector<Point> points = grid_points(def.grids);
  const std::vector<Variant> vs = variants(def, points);  // every scene checked before the first step
  fs::create_directories(def.out);
  if (!def.report_only) {
    std::size_t mine = 0, done = 0;
    for (std::size_t i = 0; i < vs.size(); ++i)
      if (static_cast<int>(i % def.shard_count) == def.shard_index) ++mine;
    for (std::size_t i = 0; i < vs.size(); ++i) {
      if (static_cast<int>(i % def.shard_count) != def.shard_index) continue;
      ++done;
      const fs::path dir = fs::path(def.out) / vs[i].name;
      if (fs::exists(dir / "summary.json")) {
        log << fmt::format("jamix sweep: variant {}/{} (this shard: {} of {}) {} is finished; skipped\n", i + 1,
                           vs.size(), done, mine, vs[i].name);
        continue;
      }
      RunConfig c = def.run;
      c.out = dir.string();
      if (c.fill_cache.empty()) c.fill_cache = (fs::path(def.out) / "fills").string();
      c.resume = fs::exists(dir / "checkpoint.jck");
      c.overwrite = !c.resume;  // unfinished and no checkpoint: nothing there to keep
      log << fmt::format("jamix sweep: variant {}/{} (this shard: {} of {}) {}{}\n", i + 1, vs.size(), done, mine,
                         vs[i].name, c.resume ? ", resuming" : "");
      const int status = run_resolved(resolve_fidelity(vs[i].scene, log), c, log);
      if (status != 0) return status;  // stopped (stop_after_samples) or failed: the report waits
    }
  }
  report(def, points, vs, log);
  return 0;
}

}  // namespace jamix::study
