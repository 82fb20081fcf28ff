#include "jamix/study/sweeps/single_pass_study.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <ostream>
#include <sstream>

#include "jamix/arches/jamstats.hpp"
#include "jamix/dem/errors.hpp"
#include "jamix/study/analysis/mixing_curve.hpp"
#include "jamix/study/analysis/steady_state.hpp"
#include "jamix/study/models/fidelity.hpp"
#include "jamix/study/plot/plot.hpp"
#include "jamix/study/run/stop_request.hpp"

namespace jamix::study {

namespace fs = std::filesystem;

void SinglePassStudyDef::validate() const {
  if (base_scene.empty()) throw InputError("study: --scene is required (the controlled-geometry scene)");
  if (out.empty()) throw InputError("study: --out DIR is required");
  if (T.empty()) throw InputError("study: --T needs at least one value");
  for (double t : T)
    if (!(t >= 0.0)) throw InputError(fmt::format("study: --T contains {}: periods must be >= 0 d", t));
  if (shard_count < 1 || shard_index < 0 || shard_index >= shard_count)
    throw InputError(fmt::format("study: --shard {}/{}: need 0 <= i < n", shard_index, shard_count));
  // mixing.csv or mixing_<reading>.csv: the reading's name then tells the report's files apart.
  const fs::path m(mixing_file);
  const std::string stem = m.stem().string();
  if (m.has_parent_path() || m.extension() != ".csv" ||
      !(stem == "mixing" || (stem.rfind("mixing_", 0) == 0 && stem.size() > 7)))
    throw InputError(fmt::format("study: --mixing-file '{}': give mixing.csv or mixing_<reading>.csv, a file in each "
                                 "variant's folder (jamix remeasure-mixing writes mixing_contiguous.csv)",
                                 mixing_file));
}

std::string reading_suffix(const std::string& mixing_file) {
  const std::string stem = fs::path(mixing_file).stem().string();
  return stem.rfind("mixing_", 0) == 0 ? stem.substr(6) : "";  // "_contiguous": keeps the underscore
}

namespace {

/// A variant's exit times [tau, since its first mixing row] from RUN/efflux.csv, sorted, up to t_last (its last
/// mixing row: a running variant's efflux may be flushed further). A last line cut by a crash or by a run still
/// writing is dropped, as read_mixing_csv drops one.
std::vector<double> exit_times(const fs::path& file, double t_first, double t_last) {
  std::ifstream in(file);
  if (!in) throw InputError(fmt::format("cannot open '{}'", file.string()));
  std::stringstream text;
  text << in.rdbuf();
  std::string whole = text.str();
  whole.erase(whole.rfind('\n') == std::string::npos ? 0 : whole.rfind('\n') + 1);
  std::istringstream lines(whole);
  std::vector<double> t;
  for (const arches::EffluxRecord& e : arches::read_efflux_csv(lines, file.string()))
    if (e.t <= t_last) t.push_back(e.t - t_first);
  std::sort(t.begin(), t.end());
  return t;
}

struct Variant {
  std::string name;   // folder name
  double T;           // [d]; < 0 for the random mechanism
  Scene scene;
};

std::string t_name(double T) { return fmt::format("T{:g}", T); }

std::vector<Variant> variants(const SinglePassStudyDef& def) {
  const Scene base = read_scene_file(def.base_scene, def.set);
  const double t_max = *std::max_element(def.T.begin(), def.T.end());
  const double drop = def.drop > 0.0  ? def.drop
                      : base.drop     ? *base.drop
                      : t_max > 0.0   ? t_max * base.protocol.switches
                                      : 0.0;
  if (!(drop > 0.0))
    throw InputError("study: give --drop (or integration.drop in the scene): every variant runs to the same mean drop");
  std::vector<Variant> v;
  for (double T : def.T) {
    Scene s = base;
    s.duration.reset();
    s.drop = drop;
    if (T > 0.0) {
      s.protocol.kind = ProtocolKind::Controlled;
      s.protocol.T = T;
      // Keep alternating to the common drop (the paper runs T = 38.4 beyond its 14 periods too).
      s.protocol.switches = std::max(s.protocol.switches, static_cast<int>(std::ceil(drop / T)) + 1);
    } else {
      s.protocol = ProtocolDef{};
    }
    s.name = base.name + "_" + t_name(T);
    s.validate();
    v.push_back({t_name(T), T, s});
  }
  if (!def.random_scene.empty()) {
    Scene s = read_scene_file(def.random_scene, def.set);
    s.duration.reset();
    s.drop = drop;
    s.protocol = ProtocolDef{};
    s.protocol.kind = ProtocolKind::Random;
    s.validate();
    v.push_back({"random", -1.0, s});
  }
  return v;
}

void report(const SinglePassStudyDef& def, const std::vector<Variant>& vs, std::ostream& log) {
  struct Done {
    const Variant* v;
    MixingCurve curve;
    std::vector<SteadyStateResult> steady;  // per height
    std::string ended_early;                // why the run stopped short of the study's drop (empty: it did not)
    std::string unfinished;                 // no summary yet (running, or stopped): how far it is (empty: finished)
    std::vector<double> exits;              // [tau since the discharge began] sorted exit times (efflux.csv)
    std::string no_efflux;                  // why exits is not known (empty: it is)
  };
  std::vector<Done> done;
  const std::string& reading = def.mixing_file;
  const std::string suffix = reading_suffix(reading);
  // The report's file `stem` + `ext` for this reading (table.md, table_contiguous.md, ...).
  const auto named = [&](const char* stem, const char* ext) { return std::string(stem) + suffix + ext; };
  for (const Variant& v : vs) {
    const fs::path dir = fs::path(def.out) / v.name;
    if (!fs::exists(dir / reading)) {
      if (reading != "mixing.csv" && fs::exists(dir / "mixing.csv"))
        log << fmt::format("jamix study: {} has no {}; left out (jamix remeasure-mixing {} --band-layout L writes "
                           "mixing_L.csv)\n",
                           v.name, reading, dir.string());
      continue;
    }
    bool finished = fs::exists(dir / "summary.json");
    Done d{&v, {}, {}, {}, {}, {}, {}};
    try {
      d.curve = read_mixing_csv((dir / reading).string());
    } catch (const InputError& e) {
      if (finished) throw;
      // A variant that has just begun has not flushed its header yet.
      log << fmt::format("jamix study: {} is unfinished and its {} has no rows yet ({}); left out\n", v.name,
                         reading, e.what());
      continue;
    }
    nlohmann::json summary;
    double summary_drop = 0.0;
    if (finished) {
      std::ifstream in(dir / "summary.json");
      summary = nlohmann::json::parse(in);
      summary_drop = summary.value("drop", 0.0);
      // mixing.csv writes 8 digits: a row at the summary's end agrees with it to this.
      const double tol = 1e-5 * std::max(1.0, summary_drop);
      // A finished run extended by --resume (a longer integration.drop) keeps its old summary until it ends again:
      // the run's own rows past the summary's drop say it has gone on, and it is reported as unfinished.
      double run_last = d.curve.drop.empty() ? 0.0 : d.curve.drop.back();
      if (reading != "mixing.csv") {
        try {
          const MixingCurve own = read_mixing_csv((dir / "mixing.csv").string());
          if (!own.drop.empty()) run_last = own.drop.back();
        } catch (const InputError&) {  // no readable mixing.csv of its own: the reading's rows say what they can
        }
      }
      if (run_last > summary_drop + tol) {
        finished = false;
        log << fmt::format("jamix study: {} has rows to {:.1f} d of drop past its summary.json's end at {:.1f} d (an "
                           "extended run): reported as unfinished\n",
                           v.name, run_last, summary_drop);
      } else if (!d.curve.drop.empty() && d.curve.drop.back() < summary_drop - tol) {
        // Another reading made before the run ended (remeasure-mixing reads the dumps there were): not final.
        finished = false;
        d.unfinished = fmt::format("a stale reading: its {} ends at {:.1f} d of drop, the run at {:.1f} d (rerun "
                                   "jamix remeasure-mixing on it)",
                                   reading, d.curve.drop.back(), summary_drop);
        log << fmt::format("jamix study: {}: {}; reported as unfinished\n", v.name, d.unfinished);
      }
    }
    if (!finished) {
      // Running, or stopped (with a checkpoint: it resumes; without one, it failed): reported from its rows so far,
      // marked so, never as final.
      if (d.curve.drop.size() < 3) continue;
      if (d.unfinished.empty())
        d.unfinished = fmt::format("unfinished ({}): at {:.1f} d of drop of {:g}, as {} was last written",
                                   fs::exists(dir / "checkpoint.jck") ? "running, or stopped with a checkpoint"
                                                                      : "no checkpoint: it failed or was killed early",
                                   d.curve.drop.back(), v.scene.drop.value_or(0.0), reading);
    } else {
      const double drop = summary_drop, target = v.scene.drop.value_or(0.0);
      // A run that stopped well short of the common drop (every orifice
      // jammed) has no steady state to compare, whatever its fit says.
      if (target > 0.0 && drop < 0.9 * target)
        d.ended_early = fmt::format("ended at drop {:.3g} d of {:g}: {}", drop, target,
                                    summary.value("ended_because", std::string("?")));
    }
    if (d.curve.t.empty()) {
      d.no_efflux = reading + " has no rows";
    } else {
      try {
        d.exits = exit_times(dir / "efflux.csv", d.curve.t.front(), d.curve.t.back());
      } catch (const InputError& e) {
        d.no_efflux = e.what();
      }
    }
    // An unfinished variant short of a tenth of the common drop has no fit worth showing, even marked.
    const double target = v.scene.drop.value_or(0.0);
    const bool too_early = !d.unfinished.empty() && target > 0.0 && d.curve.drop.back() < 0.1 * target;
    for (const auto& M : d.curve.M) {
      if (too_early) {
        d.steady.push_back(SteadyStateResult{});  // "(no steady state yet)" in the table
        continue;
      }
      if (!d.ended_early.empty()) {
        SteadyStateResult none;
        none.reason = d.ended_early;
        d.steady.push_back(none);
        continue;
      }
      SteadyStateDef sd;
      sd.spread = Spread::Absolute;  // M near 0 high up: a relative spread is meaningless there
      try {
        d.steady.push_back(steady_state(d.curve.drop, M, sd));
      } catch (const InputError&) {
        d.steady.push_back(SteadyStateResult{});
      }
    }
    done.push_back(std::move(d));
  }
  if (done.empty()) {
    log << fmt::format("jamix study: no variant has a summary or 3 rows of {} yet; nothing to report\n", reading);
    return;
  }
  std::string written = named("steady", ".csv") + ", " + named("table", ".md");
  const auto legend = [](const Done& d) { return d.unfinished.empty() ? d.v->name : d.v->name + " (unfinished)"; };
  const auto write_figure = [&](const LinePlot& p, const char* stem) {
    const std::string name = named(stem, ".png");
    p.write_png((fs::path(def.out) / name).string());
    written += ", " + name;
  };
  // steady.csv and table.md
  {
    std::ofstream csv(fs::path(def.out) / named("steady", ".csv"));
    csv << "variant,T,height,M_s,M_s_error,window_from,window_to,points,final\n";
    std::ofstream md(fs::path(def.out) / named("table", ".md"));
    md << "M read from each variant's " << reading << ".\n\n";
    md << "| variant | T [d] |";
    for (double h : done.front().curve.heights) md << fmt::format(" M_s z{:g} |", h);
    md << "\n|---|---|";
    for (std::size_t k = 0; k < done.front().curve.heights.size(); ++k) md << "---|";
    md << "\n";
    for (const Done& d : done) {
      md << "| " << d.v->name << " | " << (d.v->T >= 0 ? fmt::format("{:g}", d.v->T) : "random") << " |";
      for (std::size_t k = 0; k < d.steady.size(); ++k) {
        const auto& r = d.steady[k];
        csv << fmt::format("{},{},{},{},{},{},{},{},{}\n", d.v->name, d.v->T >= 0 ? fmt::format("{:g}", d.v->T) : "random",
                           fmt::format("{:g}", d.curve.heights[k]), r.M_s ? fmt::format("{:.5f}", *r.M_s) : "",
                           r.M_s_error ? fmt::format("{:.5f}", *r.M_s_error) : "",
                           r.window_from ? fmt::format("{:.1f}", *r.window_from) : "",
                           r.window_to ? fmt::format("{:.1f}", *r.window_to) : "", r.points, d.unfinished.empty() ? 1 : 0);
        const char* so_far = d.unfinished.empty() ? "" : " *";
        md << (!d.ended_early.empty() ? std::string(" (ended early) |")
               : !r.M_s         ? fmt::format(" (no steady state{}) |", d.unfinished.empty() ? "" : " yet")
               : r.M_s_error ? fmt::format(" {:.3f} ± {:.3f}{} |", *r.M_s, *r.M_s_error, so_far)
                             : fmt::format(" {:.3f}{} |", *r.M_s, so_far));
      }
      md << "\n";
    }
    for (const Done& d : done)
      if (!d.ended_early.empty()) md << "\n" << d.v->name << ": " << d.ended_early << "\n";
    for (const Done& d : done)
      if (!d.unfinished.empty())
        md << "\n* " << d.v->name << " is " << d.unfinished << ": its M_s is from the rows so far, not final.\n";
  }
  // The efflux of each variant (the paper, Sec. 3.1, beside its Fig. 4: over the run time "the total number of
  // particle efflux is the least for the random mechanism while it is the most for T = 0"). Every variant runs to
  // the same mean drop, not the same time, so both are given: the efflux to the common drop, and the efflux by the
  // earliest end time of the variants (a common time, where the paper's ordering is a statement about flow rate).
  {
    // The common time: the earliest end of the finished variants (an unfinished one would pull it back to wherever
    // it is now), or of all of them while none has finished.
    double common_t = 1e300;
    std::string set_by;
    for (int pass = 0; pass < 2 && set_by.empty(); ++pass)
      for (const Done& d : done) {
        const bool counts = d.no_efflux.empty() && (pass == 1 || d.unfinished.empty());
        if (counts && d.curve.t.back() - d.curve.t.front() < common_t)
          common_t = d.curve.t.back() - d.curve.t.front(), set_by = d.v->name;
      }
    const bool any = !set_by.empty();
    std::ofstream csv(fs::path(def.out) / named("efflux_totals", ".csv"));
    csv << "variant,T,t_end,drop_end,efflux,common_t,efflux_by_common_t,final\n";
    std::ofstream md(fs::path(def.out) / named("table", ".md"), std::ios::app);
    md << "\nEfflux (grains out of the silo; t counted from the start of the discharge"
       << (any ? fmt::format("; the common time is {}'s end", set_by) : std::string()) << "):\n\n";
    md << fmt::format("| variant | T [d] | t at the end [tau] | mean drop at the end [d] | efflux | efflux by t = {} tau |\n",
                      any ? fmt::format("{:.1f}", common_t) : std::string("-"));
    md << "|---|---|---|---|---|---|\n";
    for (const Done& d : done) {
      const std::string T = d.v->T >= 0 ? fmt::format("{:g}", d.v->T) : "random";
      const char* final_flag = d.unfinished.empty() ? "1" : "0";
      if (d.curve.t.empty()) {  // a finished variant with a header-only mixing.csv
        csv << fmt::format("{},{},,,,,,{}\n", d.v->name, T, final_flag);
        md << fmt::format("| {} | {} | | | ({}) | |\n", d.v->name, T, d.no_efflux);
        continue;
      }
      const double t_end = d.curve.t.back() - d.curve.t.front();
      const std::string so_far = d.unfinished.empty() ? "" : " *";
      if (!d.no_efflux.empty()) {
        csv << fmt::format("{},{},{:.10g},{:.10g},,,,{}\n", d.v->name, T, t_end, d.curve.drop.back(), final_flag);
        md << fmt::format("| {} | {} | {:.1f}{} | {:.1f} | (efflux.csv not read: {}) | |\n", d.v->name, T, t_end,
                          so_far, d.curve.drop.back(), d.no_efflux);
        continue;
      }
      const auto by_common = std::upper_bound(d.exits.begin(), d.exits.end(), common_t) - d.exits.begin();
      csv << fmt::format("{},{},{:.10g},{:.10g},{},{:.10g},{},{}\n", d.v->name, T, t_end, d.curve.drop.back(),
                         d.exits.size(), common_t, by_common, final_flag);
      md << fmt::format("| {} | {} | {:.1f}{} | {:.1f}{} | {}{} | {} |\n", d.v->name, T, t_end, so_far,
                        d.curve.drop.back(), so_far, d.exits.size(), so_far, by_common);
    }
    for (const Done& d : done)
      if (!d.unfinished.empty() && d.no_efflux.empty())
        md << "\n* " << d.v->name << ": counted to its last mixing row; efflux.csv is flushed on its own, so the "
           << "count so far may lag that row a little.\n";
    if (any) {
      LinePlot p;
      p.title = "Total efflux against time (the paper: least for random, most for T = 0)";
      p.x_axis.label = "t since the discharge began [tau]";
      p.y_axis.label = "grains out";
      int c = 0;
      for (const Done& d : done) {
        const Rgb col = kSeriesPalette[c++ % kSeriesPalette.size()];
        if (d.exits.empty()) continue;
        // At most ~2000 points per curve: the count is a staircase too fine to see grain by grain.
        const std::size_t stride = std::max<std::size_t>(1, d.exits.size() / 2000);
        Series s{legend(d), {0.0}, {0.0}, col};
        for (std::size_t i = stride - 1; i < d.exits.size(); i += stride)
          s.x.push_back(d.exits[i]), s.y.push_back(static_cast<double>(i + 1));
        if (s.y.back() < static_cast<double>(d.exits.size()))  // end on the last exit, whatever the stride left out
          s.x.push_back(d.exits.back()), s.y.push_back(static_cast<double>(d.exits.size()));
        p.add(s);
      }
      if (!p.series().empty()) write_figure(p, "fig4_efflux_vs_t");  // none before the first grain leaves
    }
    written += ", " + named("efflux_totals", ".csv");
  }
  // Fig. 2c / 4: M at the lowest height against the mean drop, with the fits dashed.
  {
    LinePlot p;
    p.title = "Degree of mixing at the lowest box (Figs. 2c, 4)";
    p.x_axis.label = "mean drop <v_z> t / d";
    p.y_axis.label = "M";
    int c = 0;
    for (const Done& d : done) {
      const Rgb col = kSeriesPalette[c++ % kSeriesPalette.size()];
      p.add({legend(d), d.curve.drop, d.curve.M[0], col});
      if (d.steady[0].points > 0 && d.curve.drop.size() > 2) {
        std::vector<double> fy;
        for (double x : d.curve.drop) fy.push_back(d.steady[0].fit(x));
        Series fit{"", d.curve.drop, fy, {0, 0, 0}};
        fit.dashed = true;
        fit.line_width = 1.5;
        p.add(fit);
      }
    }
    write_figure(p, "fig2c_M_vs_drop");
  }
  // Fig. 3a: M against the number of switchings n = drop / T.
  {
    LinePlot p;
    p.title = "M against the number of switchings (Fig. 3a)";
    p.x_axis.label = "n = mean drop / T";
    p.y_axis.label = "M";
    int c = 0, n = 0;
    for (const Done& d : done) {
      if (!(d.v->T > 0.0)) continue;
      std::vector<double> x;
      for (double dr : d.curve.drop) x.push_back(dr / d.v->T);
      p.add({legend(d), x, d.curve.M[0],
             kSeriesPalette[c++ % kSeriesPalette.size()]});
      ++n;
    }
    if (n > 0) write_figure(p, "fig3a_M_vs_n");
  }
  // Fig. 3b: M_s against T, one series per height.
  {
    LinePlot p;
    p.title = "Steady-state mixing against T (Fig. 3b)";
    p.x_axis.label = "T";
    p.y_axis.label = "M_s";
    const Marker markers[] = {Marker::Circle, Marker::Diamond, Marker::TriangleUp, Marker::TriangleLeft, Marker::TriangleDown};
    for (std::size_t k = 0; k < done.front().curve.heights.size(); ++k) {
      Series s{fmt::format("z = {:g} d", done.front().curve.heights[k]), {}, {}, kSeriesPalette[k % kSeriesPalette.size()]};
      s.marker = markers[k % 5];
      s.marker_size = 5.0;
      for (const Done& d : done)
        if (d.v->T >= 0.0 && d.unfinished.empty() && k < d.steady.size() && d.steady[k].M_s)  // final values only
          s.x.push_back(d.v->T), s.y.push_back(*d.steady[k].M_s);
      if (!s.x.empty()) p.add(s);
    }
    if (!p.series().empty()) write_figure(p, "fig3b_Ms_vs_T");  // only once some variant has a final M_s
  }
  const auto unfinished =
      std::count_if(done.begin(), done.end(), [](const Done& d) { return !d.unfinished.empty(); });
  log << fmt::format("jamix study: report of {} finished and {} unfinished variants in {}: {}\n",
                     done.size() - unfinished, unfinished, def.out, written);
}

}  // namespace

int single_pass_study(const SinglePassStudyDef& def, std::ostream& log) {
  def.validate();
  fs::create_directories(def.out);
  const std::vector<Variant> vs = variants(def);
  if (!def.report_only) {
    for (std::size_t i = 0; i < vs.size(); ++i) {
      if (static_cast<int>(i % def.shard_count) != def.shard_index) continue;
      if (stop_requested()) return 4;  // a signal after the last variant's discharge loop: start no other
      const fs::path dir = fs::path(def.out) / vs[i].name;
      if (fs::exists(dir / "summary.json")) {
        log << fmt::format("jamix study: variant {}/{} {} is finished; skipped\n", i + 1, vs.size(), vs[i].name);
        continue;
      }
      RunConfig c = def.run;
      c.out = dir.string();
      if (c.fill_cache.empty()) c.fill_cache = (fs::path(def.out) / "fills").string();  // variants share the fill
      c.resume = fs::exists(dir / "checkpoint.jck");
      c.overwrite = !c.resume;  // unfinished and no checkpoint: nothing there to keep
      log << fmt::format("jamix study: variant {}/{} {} ({}){}\n", i + 1, vs.size(), vs[i].name,
                         vs[i].T > 0 ? fmt::format("controlled, T = {:g} d", vs[i].T)
                         : vs[i].T == 0 ? "all orifices open"
                                        : "random mechanism",
                         c.resume ? ", resuming" : "");
      // A scene may name its fidelity level. A variant stopped by a signal (4, checkpointed) or failed ends the
      // study here, with that status: the next variant must not start, and the report waits for the next call.
      const int status = run_resolved(resolve_fidelity(vs[i].scene, log), c, log);
      if (status != 0) return status;
    }
  }
  report(def, vs, log);
  return 0;
}

}  // namespace jamix::study
