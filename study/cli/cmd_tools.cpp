// Small subcommands: export to and import from LAMMPS, flow comparison, arch
// detection and the flow field on dumps.
#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <filesystem>
#include <optional>
#include <fstream>
#include <nlohmann/json.hpp>
#include <ostream>

#include "jamix/arches/arch_detection.hpp"
#include "jamix/dem/errors.hpp"
#include "jamix/study/analysis/flow.hpp"
#include "jamix/study/analysis/flow_field.hpp"
#include "jamix/study/analysis/mixing.hpp"
#include "jamix/study/analysis/mixing_curve.hpp"
#include "jamix/study/analysis/remeasure_mixing.hpp"
#include "jamix/study/analysis/steady_state.hpp"
#include "jamix/study/cli/commands.hpp"
#include "jamix/study/models/lammps_export.hpp"
#include "jamix/study/models/lammps_ingest.hpp"
#include "jamix/study/plot/plot.hpp"
#include "jamix/study/run/folders.hpp"
#include "jamix/study/run/run.hpp"
#include "jamix/study/run/run_state.hpp"
#include "jamix/study/run/scene.hpp"

namespace jamix::study {

namespace {
Scene scene_or_default(const std::string& path) { return path.empty() ? quickstart_scene() : read_scene_file(path); }

nlohmann::json read_json(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(fmt::format("cannot open '{}'", path));
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::exception& e) {
    throw InputError(fmt::format("'{}' is not valid JSON: {}", path, e.what()));
  }
}
// A run's summary.json, given the run folder or the file itself.
nlohmann::json read_run_summary(const std::string& p) {
  return read_json(std::filesystem::is_directory(p) ? (std::filesystem::path(p) / "summary.json").string() : p);
}
}  // namespace

int export_lammps_command(const std::string& scene_path, const std::string& dir, const std::string& fill_cache,
                          const std::vector<std::string>& overrides, std::ostream& log, double check_every,
                          double frame_every, const std::string& surface_reinsert) {
  if (scene_path.empty() && !overrides.empty()) throw InputError("export-lammps: --set needs a scene file");
  const Scene scene = scene_path.empty() ? quickstart_scene() : read_scene_file(scene_path, overrides);
  RunConfig config;
  config.out = dir;
  config.fill_cache = fill_cache;
  LammpsExportDef def;
  def.check_every = check_every;
  def.frame_every = frame_every;
  if (surface_reinsert != "rest" && surface_reinsert != "pour")
    throw InputError(fmt::format("export-lammps --surface-reinsert = {}: must be rest or pour", surface_reinsert));
  def.surface_reinsert = surface_reinsert == "pour" ? LammpsSurfaceReinsert::Pour : LammpsSurfaceReinsert::Rest;
  def.validate();  // before the fill, which may take hours
  lammps_deck_plan(scene, def);
  require_writable_folder(dir, "export-lammps DIR");
  const LammpsDeckPlan plan = export_lammps(scene, filled_silo(scene, config, log), dir, def);
  log << fmt::format("jamix: wrote {0}/silo.data, {0}/in.silo and its includes, {0}/README.txt (checks every {1} "
                     "steps, a frame every {2} checks); run: cd {0} && lmp -in in.silo; back: jamix ingest-lammps {0} "
                     "--scene SCENE --out RUN_DIR\n",
                     dir, plan.check_steps, plan.frame_checks);
  return 0;
}

int ingest_lammps_command(const std::string& deck_dir, const std::string& scene_path, const std::string& out,
                          std::ostream& log, const std::vector<std::string>& overrides) {
  if (out.empty()) throw InputError("ingest-lammps: --out RUN_DIR is required");
  require_writable_folder(out, "ingest-lammps --out");
  ingest_lammps(read_scene_file(scene_path, overrides), deck_dir, out, log);
  return 0;
}

int lammps_efflux_command(const std::string& dump, const std::string& scene_path, const std::string& colors,
                          const std::string& out, std::ostream& log) {
  // A deck folder (jamix_deck.json in it) is ingested whole: the same command for old and new decks.
  if (std::filesystem::is_directory(dump) && std::filesystem::exists(std::filesystem::path(dump) / "jamix_deck.json"))
    return ingest_lammps_command(dump, scene_path, out, log);
  import_lammps_efflux(scene_or_default(scene_path), dump, colors, out, log);
  return 0;
}

namespace {
// The flow rates of a run summary: a summary without them (an unfinished or
// another tool's run) is named with what is missing, not a raw JSON message.
void require_flow_rates(const nlohmann::json& s, const std::string& run) {
  for (const char* key : {"flow_rate", "flow_rate_err"}) {
    if (!s.is_object() || !s.contains(key))
      throw InputError(fmt::format("{}: the summary has no {}: not the summary.json of a finished jamix run", run, key));
    if (!s.at(key).is_array() || !std::all_of(s.at(key).begin(), s.at(key).end(), [](const auto& v) { return v.is_number(); }))
      throw InputError(fmt::format("{}: {} is {}: expected an array of numbers, one per orifice", run, key,
                                   s.at(key).dump()));
  }
  if (s.at("flow_rate").size() != s.at("flow_rate_err").size())
    throw InputError(fmt::format("{}: flow_rate has {} values but flow_rate_err {}: one of each per orifice", run,
                                 s.at("flow_rate").size(), s.at("flow_rate_err").size()));
}
}  // namespace

int compare_flow_command(const std::string& a, const std::string& b, double max_relative, std::ostream& out) {
  const nlohmann::json A = read_run_summary(a), B = read_run_summary(b);
  require_flow_rates(A, a);
  require_flow_rates(B, b);
  const auto& ra = A.at("flow_rate");
  const auto& rb = B.at("flow_rate");
  if (ra.size() != rb.size())
    throw InputError(fmt::format("the runs have {} and {} orifices: nothing to compare", ra.size(), rb.size()));
  nlohmann::json rows = nlohmann::json::array();
  bool all_ok = true;
  auto compare = [&](double x, double ex, double y, double ey, nlohmann::json row) {
    const double diff = x - y, sigma = std::sqrt(ex * ex + ey * ey);
    const double rel = std::fabs(diff) / (0.5 * (x + y));
    const bool ok = std::fabs(diff) <= 2.0 * sigma && rel <= max_relative;
    row.update({{"a", x}, {"a_err", ex}, {"b", y}, {"b_err", ey}, {"difference", diff}, {"combined_err", sigma},
                {"sigmas", sigma > 0 ? std::fabs(diff) / sigma : INFINITY}, {"relative", rel}, {"agree", ok}});
    all_ok = all_ok && ok;
    return row;
  };
  for (std::size_t k = 0; k < ra.size(); ++k)
    rows.push_back(compare(ra[k], A.at("flow_rate_err")[k], rb[k], B.at("flow_rate_err")[k], {{"orifice", k + 1}}));
  nlohmann::json total = nullptr;
  auto has_total = [](const nlohmann::json& s) {
    return s.contains("flow_rate_total") && s.at("flow_rate_total").is_number() && s.contains("flow_rate_total_err") &&
           s.at("flow_rate_total_err").is_number();
  };
  if (has_total(A) && has_total(B)) {
    const bool keep = all_ok;
    total = compare(A.at("flow_rate_total"), A.at("flow_rate_total_err"), B.at("flow_rate_total"),
                    B.at("flow_rate_total_err"), {{"orifice", "all"}});
    all_ok = keep && total["agree"].get<bool>();
  }
  out << nlohmann::json{{"a", a}, {"b", b}, {"rule", fmt::format("|a - b| <= 2 combined standard errors and <= {:g} "
                                                                 "relative", max_relative)},
                        {"orifices", rows}, {"total", total}, {"agree", all_ok}}
             .dump(2)
      << "\n";
  return all_ok ? 0 : 1;
}

int beverloo_command(const std::vector<std::string>& runs, const std::string& png, std::ostream& out) {
  std::vector<double> D, W, W_err;
  nlohmann::json points = nlohmann::json::array();
  for (const std::string& p : runs) {
    const nlohmann::json s = read_run_summary(p);
    if (!s.contains("flow_rate_total") || !s.contains("flow_rate_total_err") || !s.contains("scene"))
      throw InputError(fmt::format("{}: no flow_rate_total, flow_rate_total_err and scene: not a jamix run summary", p));
    const auto& silo = s.at("scene").at("silo");
    const double width = silo.at("orifice_width").get<double>();
    const double orifices = silo.at("orifices").get<double>();
    // The law is per orifice: the mean over the orifices (they are far enough
    // apart, w >> D, to flow independently).
    D.push_back(width);
    W.push_back(s.at("flow_rate_total").get<double>() / orifices);
    W_err.push_back(s.at("flow_rate_total_err").get<double>() / orifices);
    points.push_back({{"run", p}, {"D", width}, {"W", W.back()}, {"W_err", W_err.back()}});
  }
  const BeverlooFit fit = fit_beverloo(D, W, W_err);
  for (std::size_t i = 0; i < D.size(); ++i)
    points[i]["W_fit"] = fit.C * std::pow(std::max(0.0, D[i] - fit.k), 1.5);
  out << nlohmann::json{{"law", "W = C (D - k)^(3/2), W per orifice [grains/tau], D and k in d"},
                        {"C", fit.C}, {"C_err", fit.C_err}, {"k", fit.k}, {"k_err", fit.k_err},
                        {"chi2", fit.chi2}, {"dof", fit.dof}, {"error_scale", fit.error_scale},
                        {"points", points}}
             .dump(2)
      << "\n";
  if (!png.empty()) {
    LinePlot plot;
    plot.title = fmt::format("Beverloo: C = {:.3f} +- {:.3f}, k = {:.2f} +- {:.2f} d", fit.C, fit.C_err, fit.k, fit.k_err);
    plot.x_axis.label = "orifice width D [d]";
    plot.y_axis.label = "flow rate per orifice W [grains/tau]";
    plot.x_axis.min = 0.0;
    plot.y_axis.min = 0.0;
    plot.legend_corner = LegendCorner::TopLeft;
    Series curve;
    curve.label = "fit";
    curve.color = {20, 45, 150};
    const double d_max = *std::max_element(D.begin(), D.end()) * 1.05;
    for (int i = 0; i <= 100; ++i) {
      const double d = fit.k + (d_max - fit.k) * i / 100.0;
      curve.x.push_back(d);
      curve.y.push_back(fit.C * std::pow(d - fit.k, 1.5));
    }
    plot.add(curve);
    Series measured;
    measured.label = "jamix runs";
    measured.x = D;
    measured.y = W;
    measured.color = {150, 20, 30};
    measured.line = false;
    measured.marker = Marker::Circle;
    measured.marker_size = 5.0;
    plot.add(measured);
    plot.write_png(png);
  }
  return 0;
}

namespace {
nlohmann::json scene_of_run(const std::string& command, const std::string& run_dir, std::string& source);
}  // namespace

int compare_mixing_command(const CompareMixingDef& def, std::ostream& out) {
  namespace fs = std::filesystem;
  const auto& [runs, heights, from, to, labels, png, profile_png, boxes, fit, spread, column_png, column_heights] = def;
  if (runs.empty()) throw InputError("compare-mixing: give at least one run folder");
  if (!labels.empty() && labels.size() != runs.size())
    throw InputError(fmt::format("compare-mixing: {} labels for {} runs: give one per run, or none", labels.size(),
                                 runs.size()));
  if (!column_heights.empty() && column_heights.size() != runs.size())
    throw InputError(fmt::format("compare-mixing: {} --column-height values for {} runs: give one per run, or none "
                                 "(then each run's silo.fill_height)",
                                 column_heights.size(), runs.size()));
  if (!column_heights.empty() && column_png.empty())
    throw InputError("compare-mixing: --column-height is for the --column-png figure: give --column-png too");
  if (!(to > from)) throw InputError(fmt::format("compare-mixing: --from {} d must be below --to {} d", from, to));
  std::vector<MixingCurve> curves;
  for (const std::string& r : runs) {
    const fs::path p = fs::is_directory(r) ? fs::path(r) / "mixing.csv" : fs::path(r);
    if (!fs::exists(p)) throw InputError(fmt::format("compare-mixing: no mixing.csv in '{}'", r));
    curves.push_back(read_mixing_csv(p.string()));
  }
  // The heights asked for, else those of the first run; every run must have each.
  const std::vector<double> hs = heights.empty() ? curves.front().heights : heights;
  auto index_of = [&](const MixingCurve& c, double h, const std::string& run) {
    for (std::size_t k = 0; k < c.heights.size(); ++k)
      if (std::fabs(c.heights[k] - h) < 1e-9) return k;
    std::string have;
    for (double x : c.heights) have += fmt::format("{}{:g}", have.empty() ? "" : ", ", x);
    throw InputError(fmt::format("compare-mixing: '{}' has no boxes at z = {:g} d (it has {})", run, h, have));
  };
  // A run's folder, and its name: the folder's own name, with as many parent folders as it takes to tell it from
  // every other run given ("sp_a/H80_s1" beside "sp_b/H80_s1").
  auto folder = [&](std::size_t i) {
    fs::path p = fs::path(runs[i]).lexically_normal();
    if (p.filename().empty()) p = p.parent_path();            // "runs/a/"
    if (!fs::is_directory(runs[i])) p = p.parent_path();       // "runs/a/mixing.csv"
    return p;
  };
  auto tail = [](fs::path p, int parts) {
    std::string name = p.filename().string();
    for (int k = 1; k < parts && p.has_parent_path() && !p.parent_path().filename().empty(); ++k) {
      p = p.parent_path();
      name = p.filename().string() + "/" + name;
    }
    return name;
  };
  auto label = [&](std::size_t i) {
    if (!labels.empty()) return labels[i];
    for (int parts = 1;; ++parts) {
      const std::string mine = tail(folder(i), parts);
      bool unique = true;
      for (std::size_t j = 0; j < runs.size() && unique; ++j)
        unique = j == i || folder(j) == folder(i) || tail(folder(j), parts) != mine;
      if (unique || parts > 16) return mine;
    }
  };
  // Each run's column height: given, else the scene of the run folder (a run given as its mixing file: the folder
  // holding it), from its summary.json or checkpoint.jck.
  std::vector<double> column(runs.size(), 0.0);
  if (!column_png.empty()) {
    for (std::size_t i = 0; i < runs.size(); ++i) {
      if (!column_heights.empty()) {
        column[i] = column_heights[i];
        if (!(column[i] > 0.0))
          throw InputError(fmt::format("compare-mixing: --column-height {} for '{}': a fill height is > 0 d",
                                       column[i], runs[i]));
        continue;
      }
      const fs::path dir = folder(i);
      std::string source;
      nlohmann::json scene;
      try {
        scene = scene_of_run("compare-mixing", dir.empty() ? "." : dir.string(), source);
      } catch (const InputError& e) {
        throw InputError(fmt::format("{}; so the column height of '{}' is not known: give --column-height H, one "
                                     "per run",
                                     e.what(), runs[i]));
      }
      if (!scene.contains("silo") || !scene.at("silo").contains("fill_height") ||
          !scene.at("silo").at("fill_height").is_number())
        throw InputError(fmt::format("compare-mixing: {} has no number silo.fill_height: give --column-height H, one "
                                     "per run",
                                     source));
      column[i] = scene.at("silo").at("fill_height").get<double>();
    }
  }
  const std::string end = to >= 1e29 ? "end" : fmt::format("{:g}", to);
  out << fmt::format("M over mean drop [{:g} d, {}]: the mean of 4 equal blocks of rows, +- their standard error\n\n",
                     from, to >= 1e29 ? "each run's end" : end + " d");
  out << "| run | drop reached [d] |";
  for (double h : hs) out << fmt::format(" M(z = {:g} d) |", h);
  out << "\n|---|---|";
  for (std::size_t k = 0; k < hs.size(); ++k) out << "---|";
  out << "\n";
  std::vector<double> first_mean(runs.size());
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const MixingCurve& c = curves[i];
    out << fmt::format("| {} | {:.1f} |", label(i), c.drop.empty() ? 0.0 : c.drop.back());
    for (std::size_t k = 0; k < hs.size(); ++k) {
      const MixingWindow w = mixing_window(c, index_of(c, hs[k], runs[i]), from, to);
      out << fmt::format(" {:.3f} +- {:.3f} |", w.mean, w.error);
      if (k == 0) first_mean[i] = w.mean;
    }
    out << "\n";
  }
  // The rows of one run are correlated along the drop (M drifts over several d), so 4 blocks of a short window are
  // not independent: say how far, and the error that follows from it.
  out << "\nCorrelation along the drop: tau, the integrated autocorrelation time of the window's rows (Sokal's "
         "window, c = 5), in d of drop, and the error of the mean from it, sd sqrt(2 tau / N). Where the window spans "
         "fewer than about 10 tau the block error above is too small: quote this one. '>=' marks a window too short "
         "to find tau (both are then lower bounds).\n\n| run |";
  for (double h : hs) out << fmt::format(" z = {:g} d: tau, error |", h);
  out << "\n|---|";
  for (std::size_t k = 0; k < hs.size(); ++k) out << "---|";
  out << "\n";
  for (std::size_t i = 0; i < runs.size(); ++i) {
    const MixingCurve& c = curves[i];
    out << fmt::format("| {} |", label(i));
    for (std::size_t k = 0; k < hs.size(); ++k) {
      const MixingCorrelation w = window_correlation(c, index_of(c, hs[k], runs[i]), from, to);
      const char* bound = w.converged ? "" : ">= ";
      out << fmt::format(" {}{:.3g} d, {}+- {:.3f} |", bound, w.correlation, bound, w.error);
    }
    out << "\n";
  }
  if (boxes) {
    // Where M comes from: each box's phi = N_k(t) / N_k(0) over the same window (mixing_boxes.csv).
    std::vector<std::optional<MixingBoxes>> per_run(runs.size());
    int n_boxes = 0;
    for (std::size_t i = 0; i < runs.size(); ++i) {
      const fs::path dir = folder(i);
      if (!fs::exists(dir / "mixing_boxes.csv")) continue;
      per_run[i] = read_mixing_boxes_csv((dir / "mixing_boxes.csv").string());
      n_boxes = std::max(n_boxes, per_run[i]->orifices);
    }
    for (double h : hs) {
      out << fmt::format("\nphi = N_k(t) / N_k(0) of the box over each orifice k at z = {:g} d, same window\n\n| run |", h);
      for (int k = 1; k <= n_boxes; ++k) out << fmt::format(" box {} |", k);
      out << "\n|---|";
      for (int k = 1; k <= n_boxes; ++k) out << "---|";
      out << "\n";
      for (std::size_t i = 0; i < runs.size(); ++i) {
        if (!per_run[i]) {
          out << fmt::format("| {} | no mixing_boxes.csv (runs before it was written have none) |\n", label(i));
          continue;
        }
        out << fmt::format("| {} |", label(i));
        for (int k = 1; k <= per_run[i]->orifices; ++k) {
          const MixingCurve c = box_curve(*per_run[i], k);
          const MixingWindow w = mixing_window(c, index_of(c, h, runs[i]), from, to);
          out << fmt::format(" {:.3f} +- {:.3f} |", w.mean, w.error);
        }
        out << "\n";
      }
    }
  }
  // The paper's M_s (the whole curve, not the window): per run, per height; the first height's fit is drawn, and
  // the column figure shows them all.
  std::vector<std::vector<SteadyStateResult>> fits(runs.size());  // [run][table height], with `fit`
  SteadyStateDef rule;
  rule.spread = spread;
  if (fit) {
    out << fmt::format("\nM_s by the paper's rule over each whole curve (jamix steady: a degree-{} fit, the longest "
                       "stretch whose {} spread stays below {}; +- the block error of the data in it)\n\n| run |",
                       rule.degree, spread_name(rule.spread), rule.tolerance);
    for (double h : hs) out << fmt::format(" M_s(z = {:g} d) | window [d] |", h);
    out << "\n|---|";
    for (std::size_t k = 0; k < hs.size(); ++k) out << "---|---|";
    out << "\n";
    for (std::size_t i = 0; i < runs.size(); ++i) {
      const MixingCurve& c = curves[i];
      out << fmt::format("| {} |", label(i));
      for (std::size_t k = 0; k < hs.size(); ++k) {
        SteadyStateResult r;
        try {
          r = steady_state(c.drop, c.M[index_of(c, hs[k], runs[i])], rule);
        } catch (const InputError& e) {  // too few rows for the fit: say so in its cell, go on with the others
          out << " none | " << e.what() << " |";
          fits[i].push_back(r);
          continue;
        }
        fits[i].push_back(r);
        if (r.steady)
          out << fmt::format(" {:.3f}{} | {:.0f} - {:.0f} |", *r.M_s,
                             r.M_s_error ? fmt::format(" +- {:.3f}", *r.M_s_error) : std::string(), *r.window_from,
                             *r.window_to);
        else
          out << fmt::format(" none | longest: {:.0f} % of the curve |", 100.0 * r.longest_fraction);
      }
      out << "\n";
    }
  }
  if (!png.empty()) {
    LinePlot plot;
    plot.title = fit ? fmt::format("M at z = {:g} d against the mean drop (dashed: the degree-{} fit)", hs.front(),
                                   SteadyStateDef{}.degree)
                     : fmt::format("M at z = {:g} d against the mean drop (dashed: mean over {:g} d - {})", hs.front(),
                                   from, to >= 1e29 ? "end" : end + " d");
    plot.x_axis.label = "mean drop [d]";
    plot.y_axis.label = fmt::format("M at z = {:g} d", hs.front());
    plot.legend_corner = LegendCorner::BottomRight;
    for (std::size_t i = 0; i < runs.size(); ++i) {
      const MixingCurve& c = curves[i];
      const Rgb color = kSeriesPalette[i % kSeriesPalette.size()];
      Series s{label(i), c.drop, c.M[index_of(c, hs.front(), runs[i])], color};
      s.line_width = 1.0;
      plot.add(s);
      if (fit && fits[i].front().points > 0) {  // a curve too short to fit has no fit to draw
        const ChebyshevFit& f = fits[i].front().fit;
        Series curve{"", {}, {}, color};
        constexpr int kPoints = 400;
        for (int j = 0; j <= kPoints; ++j) {
          const double x = f.domain_from + (f.domain_to - f.domain_from) * j / kPoints;
          curve.x.push_back(x);
          curve.y.push_back(f(x));
        }
        curve.dashed = true;
        curve.line_width = 2.5;
        plot.add(curve);
        continue;
      }
      Series mean{"", {from, std::min(to, c.drop.back())}, {first_mean[i], first_mean[i]}, color};
      mean.dashed = true;
      plot.add(mean);
    }
    plot.write_png(png);
    out << fmt::format("\nwrote {}\n", png);
  }
  if (!profile_png.empty()) {
    // The height profile (the paper's M_s falling with z): every height each run has, not only the table's.
    LinePlot plot;
    plot.title = fmt::format("M against the box height, mean over {:g} d - {} of drop (bars: block error)", from,
                             to >= 1e29 ? "end" : end + " d");
    plot.x_axis.label = "box height z [d]";
    plot.y_axis.label = "M";
    plot.legend_corner = LegendCorner::TopRight;
    for (std::size_t i = 0; i < runs.size(); ++i) {
      const MixingCurve& c = curves[i];
      Series s{label(i), {}, {}, kSeriesPalette[i % kSeriesPalette.size()]};
      s.marker = Marker::Circle;
      s.marker_size = 4.0;
      for (std::size_t k = 0; k < c.heights.size(); ++k) {
        const MixingWindow w = mixing_window(c, k, from, to);
        s.x.push_back(c.heights[k]), s.y.push_back(w.mean), s.y_err.push_back(w.error);
      }
      plot.add(s);
    }
    plot.write_png(profile_png);
    out << fmt::format("\nwrote {}\n", profile_png);
  }
  if (!column_png.empty()) {
    // The convergence in the column height: one line per box height, a point per run (runs sorted by H). With
    // `fit` a run without a steady state at a height has no point there, and the output says so.
    std::vector<std::size_t> order(runs.size());
    for (std::size_t i = 0; i < order.size(); ++i) order[i] = i;
    std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) { return column[a] < column[b]; });
    LinePlot plot;
    plot.title = fit ? fmt::format("M_s by the paper's rule ({} spread < {:g}) against the column height (bars: "
                                   "block error)",
                                   spread_name(rule.spread), rule.tolerance)
                     : fmt::format("M over {:g} d - {} of drop against the column height (bars: block error)", from,
                                   to >= 1e29 ? "end" : end + " d");
    plot.x_axis.label = "column height H [d]";
    plot.y_axis.label = fit ? "M_s" : "M";
    plot.x_axis.min = 0.0;
    plot.y_axis.min = 0.0;
    plot.legend_corner = LegendCorner::TopLeft;
    std::string missing;
    for (std::size_t k = 0; k < hs.size(); ++k) {
      Series s{fmt::format("z = {:g} d", hs[k]), {}, {}, kSeriesPalette[k % kSeriesPalette.size()]};
      s.marker = Marker::Circle;
      s.marker_size = 4.0;
      for (std::size_t i : order) {
        const MixingCurve& c = curves[i];
        if (fit) {
          const SteadyStateResult& r = fits[i][k];
          if (!r.steady) {
            missing += fmt::format("{}{} at z = {:g} d", missing.empty() ? "" : ", ", label(i), hs[k]);
            continue;
          }
          s.x.push_back(column[i]), s.y.push_back(*r.M_s), s.y_err.push_back(r.M_s_error.value_or(0.0));
        } else {
          const MixingWindow w = mixing_window(c, index_of(c, hs[k], runs[i]), from, to);
          s.x.push_back(column[i]), s.y.push_back(w.mean), s.y_err.push_back(w.error);
        }
      }
      if (!s.x.empty()) plot.add(s);
      out << fmt::format("\ncolumn figure, z = {:g} d: H [d], {}:", hs[k], fit ? "M_s" : "M");
      for (std::size_t j = 0; j < s.x.size(); ++j) out << fmt::format(" ({:g}, {:.3f})", s.x[j], s.y[j]);
    }
    out << "\n";
    if (plot.series().empty()) {
      out << fmt::format("\nno {}: no run has a steady state at any height ({})\n", column_png, missing);
    } else {
      plot.write_png(column_png);
      out << fmt::format("\nwrote {}{}\n", column_png,
                         missing.empty() ? "" : " (no steady state, so no point: " + missing + ")");
    }
  }
  return 0;
}

int flow_field_command(const std::string& dump_a, const std::string& dump_b, const FlowFieldDef& def,
                       const std::string& csv, const std::string& png, std::ostream& out) {
  const dem::Snapshot a = dem::read_lammps_dump_file(dump_a), b = dem::read_lammps_dump_file(dump_b);
  const FlowField f = flow_field(a, b, def);
  const StagnantSummary s = stagnant_summary(f, def);
  const auto ratio = [&](const FlowCell& c) { return c.v_z / f.mean_v_z; };  // both < 0 where grains go down
  const auto stagnant = [&](const FlowCell& c) { return std::hypot(c.v_x, c.v_z) < s.speed_threshold; };
  if (!csv.empty()) {
    std::ofstream o(csv);
    if (!o) throw InputError(fmt::format("flow-field: cannot write --csv '{}'", csv));
    o << "x,z,grains,v_x,v_z,v_z_err,v_z_over_mean,stagnant\n";
    for (const FlowCell& c : f.cells)
      if (c.grains >= def.min_grains)
        o << fmt::format("{:g},{:g},{},{:.6g},{:.6g},{:.3g},{:.4g},{}\n", c.x_lo + 0.5 * f.cell, c.z_lo + 0.5 * f.cell,
                         c.grains, c.v_x, c.v_z, c.v_z_err, ratio(c), stagnant(c) ? 1 : 0);
  }
  if (!png.empty()) {
    FieldMap m;
    m.title = fmt::format("v_z / <v_z>, t = {:.0f} - {:.0f} tau (<v_z> = {:.3g} d/tau)", f.t_from, f.t_to, f.mean_v_z);
    m.value_label = "v_z / <v_z>";
    m.x_lo = f.x_lo, m.z_lo = f.z_lo, m.cell = f.cell, m.nx = f.nx, m.nz = f.nz;
    m.value_lo = 0.0, m.value_hi = 2.0;
    for (const FlowCell& c : f.cells)
      m.value.push_back(c.grains >= def.min_grains ? ratio(c) : std::numeric_limits<double>::quiet_NaN());
    write_field_png(png, m);
  }
  const nlohmann::json j = {
      {"from", dump_a},
      {"to", dump_b},
      {"t_from", f.t_from},
      {"t_to", f.t_to},
      {"cell", f.cell},
      {"followed", f.followed},
      {"not_followed", f.not_followed},
      {"mean_v_z", f.mean_v_z},
      {"cells", s.cells},
      {"stagnant_cells", s.stagnant},
      {"stagnant_share", s.cells > 0 ? static_cast<double>(s.stagnant) / static_cast<double>(s.cells) : 0.0},
      {"speed_threshold", s.speed_threshold},
      {"wall_stagnant_height", {s.wall_stagnant_height[0], s.wall_stagnant_height[1]}},
      {"wall_columns", {{s.wall_column_x[0][0], s.wall_column_x[0][1]}, {s.wall_column_x[1][0], s.wall_column_x[1][1]}}},
      {"notes",
       {{"stagnant", fmt::format("a cell of at least {} followed grains whose mean speed is below {} x |mean_v_z|",
                                 def.min_grains, def.stagnant_fraction)},
        {"wall_stagnant_height", "[d] top of the stagnant cells rising from the lowest counted cell in the column of "
                                 "cells next to the low-x and the high-x wall (wall_columns: their x ranges), up to the "
                                 "first cell that flows or holds too few grains"},
        {"followed", "mobile grains in both dumps that did not rise by more than max_rise (re-inserted)"}}}};
  out << j.dump(2) << "\n";
  return 0;
}

namespace {

// A band layout named on the command line: the values of silo.band_layout.
dem::BandLayout band_layout_option(const std::string& command, const std::string& layout) {
  const auto b = dem::band_layout_from_name(layout);
  if (!b)
    throw InputError(fmt::format("{}: --band-layout {}: give {} (the values of silo.band_layout)", command, layout,
                                 dem::band_layout_names()));
  return *b;
}

// The scene a run ran with: the finished run's summary, else the checkpoint of the run under way. `source` is set
// to the file it came from.
nlohmann::json scene_of_run(const std::string& command, const std::string& run_dir, std::string& source) {
  namespace fs = std::filesystem;
  if (!fs::is_directory(run_dir)) throw InputError(fmt::format("{}: no run folder '{}'", command, run_dir));
  const auto scene_of = [&](const nlohmann::json& j) {
    if (!j.is_object() || !j.contains("scene") || !j.at("scene").is_object())
      throw InputError(fmt::format("{}: {} holds no scene (not a jamix run's)", command, source));
    return j.at("scene");
  };
  if (fs::exists(fs::path(run_dir) / "summary.json")) {
    source = (fs::path(run_dir) / "summary.json").string();
    return scene_of(read_json(source));
  }
  if (fs::exists(fs::path(run_dir) / "checkpoint.jck")) {
    source = (fs::path(run_dir) / "checkpoint.jck").string();
    return scene_of(parse_checkpoint_meta(dem::Checkpoint::read(source), source));
  }
  throw InputError(
      fmt::format("{}: '{}' has neither summary.json nor checkpoint.jck: not a run folder", command, run_dir));
}

}  // namespace

int remeasure_mixing_command(const std::string& run_dir, const std::string& layout,
                             const std::vector<double>& heights, const std::string& csv, std::ostream& out,
                             std::ostream& log) {
  namespace fs = std::filesystem;
  const dem::BandLayout read_as = band_layout_option("remeasure-mixing", layout);
  std::string scene_source;
  const nlohmann::json scene = scene_of_run("remeasure-mixing", run_dir, scene_source);
  RemeasureMixingDef def;
  def.layout = read_as;
  def.heights = heights;
  const std::string path =
      csv.empty() ? (fs::path(run_dir) / fmt::format("mixing_{}.csv", layout)).string() : csv;
  std::error_code ec;
  if (fs::exists(path) && fs::equivalent(path, fs::path(run_dir) / "mixing.csv", ec))
    throw InputError(fmt::format("remeasure-mixing: --out {} is the run's own mixing.csv; give another file", path));
  const RemeasuredMixing r = remeasure_mixing(run_dir, scene, def, &log);
  write_remeasured_mixing_csv(path, r);
  nlohmann::json fed = nlohmann::json::array();
  for (std::size_t k = 0; k < r.t.size(); ++k) fed.push_back({{"t", r.t[k]}, {"drop", r.drop[k]}, {"share", r.fed_share[k]}});
  const nlohmann::json j = {{"run", run_dir},
                            {"scene_from", scene_source},
                            {"heights", r.heights},
                            {"fed_share", fed},
                            {"notes",
                             {{"fed_share", "per row and height: the share of the mobile grains in the boxes whose id "
                                            "is not in the initial dump (the single-pass feed's replacements)"}}},
                            {"band_layout", layout},
                            {"run_band_layout", scene.at("silo").value("band_layout", "contiguous")},
                            {"rows", r.t.size()},
                            {"csv", path},
                            {"left_out", r.left_out}};
  out << j.dump(2) << "\n";
  return 0;
}

int picture_command(const PictureDef& def, std::ostream& out) {
  namespace fs = std::filesystem;
  if (def.out.empty()) throw InputError("picture: give --out FILE.png");
  if (!def.view.empty() && def.view.size() != 4)
    throw InputError(fmt::format("picture: --view takes 4 numbers, x_min x_max z_min z_max [d]; got {}", def.view.size()));
  if (def.run_dir.empty() && (!def.layout.empty() || def.boxes))
    throw InputError(fmt::format("picture: {} needs --run RUN, the run the dump is from (its scene gives the band "
                                 "layout it ran with and its boxes)",
                                 def.boxes ? "--boxes" : "--band-layout"));
  const dem::Snapshot snap = dem::read_lammps_dump_file(def.dump);
  std::vector<int> colour(snap.color.begin(), snap.color.end());
  if (!snap.has_color) colour.assign(snap.size(), -1);  // every mobile grain drawn uncoloured
  SiloRenderDef render;
  render.width_px = def.width_px;
  if (!def.view.empty()) render.view = std::array<double, 4>{def.view[0], def.view[1], def.view[2], def.view[3]};
  std::string scene_source;
  if (!def.run_dir.empty()) {
    const SceneGeometry g = scene_geometry_from_json(scene_of_run("picture", def.run_dir, scene_source), scene_source);
    if (!def.layout.empty()) colour = colours_in_layout(snap, g.silo, band_layout_option("picture", def.layout), "picture");
    if (def.boxes) {
      const fs::path initial = fs::path(def.run_dir) / "snapshots" / "silo_initial.dump";
      if (!fs::exists(initial))
        throw InputError(fmt::format("picture: --boxes: {} is missing (the boxes are the run's mixing meter's)",
                                     initial.string()));
      render.overlays = overlays_for(MixingMeter(g.mixing, g.silo, dem::read_lammps_dump_file(initial.string())).boxes());
    }
  }
  std::vector<std::uint8_t> frozen(snap.size());
  for (std::size_t j = 0; j < snap.size(); ++j) frozen[j] = snap.is_frozen(j) ? 1 : 0;
  if (fs::path(def.out).has_parent_path()) fs::create_directories(fs::path(def.out).parent_path());
  render_silo_png(def.out, snap.position, snap.radius, colour, frozen, render);
  const nlohmann::json j = {{"dump", def.dump},
                            {"time", snap.time},
                            {"png", def.out},
                            {"band_layout", def.layout.empty() ? std::string("the dump's colours") : def.layout},
                            {"scene_from", scene_source.empty() ? nlohmann::json() : nlohmann::json(scene_source)},
                            {"boxes", def.boxes}};
  out << j.dump(2) << "\n";
  return 0;
}

int arches_command(const std::string& dump, const std::string& scene_path, std::ostream& out) {
  // Only the silo is read: an analysis of a dump needs no length of run.
  const Scene scene = scene_path.empty() ? quickstart_scene() : read_scene_file(scene_path, {}, SceneUse::Silo);
  const dem::Snapshot snap = dem::read_lammps_dump_file(dump);
  const arches::ArchDetectionDef def;
  arches::require_dump_of_silo(snap, scene.silo, def, dump, scene.source);
  out << arches::detect_arches_json(snap, scene.silo.geometry, def).dump(2) << "\n";
  return 0;
}

}  // namespace jamix::study
