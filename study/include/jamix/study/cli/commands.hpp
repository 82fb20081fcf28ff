#pragma once
// The `jamix` subcommands as plain functions, so tests call them without a
// shell. Each returns the process exit status; InputError propagates to main,
// which prints it and exits with status 2.
#include <iosfwd>
#include <string>

#include <vector>

#include "jamix/study/analysis/flow_field.hpp"
#include "jamix/study/analysis/map_compare.hpp"
#include "jamix/study/analysis/steady_state.hpp"

namespace jamix::study {

struct RunOptions {
  std::string scene;      ///< scene file; empty = the built-in default scene
  std::string out;        ///< output directory (created)
  int threads = 1;        ///< worker threads for the engine
  bool resume = false;    ///< continue from the last checkpoint in `out`
  bool overwrite = false; ///< replace a run already in `out` (refused otherwise)
  bool allow_long = false; ///< run a discharge estimated at more than kLongestPlannedCpuSeconds (refused otherwise)
  std::string fill_cache; ///< folder of saved fills to reuse
  bool quiet = false;     ///< no progress lines
  std::vector<std::string> set;  ///< scene overrides, "section.key=value"
};

int run_command(const RunOptions& options, std::ostream& log);

/// `jamix export-lammps SCENE DIR`: fill (or reuse a saved fill) and write the LAMMPS deck.
/// `overrides` as `jamix run --set`; check_every and frame_every [tau] as LammpsExportDef (0 = the scene's).
int export_lammps_command(const std::string& scene, const std::string& dir, const std::string& fill_cache,
                          const std::vector<std::string>& overrides, std::ostream& log, double check_every = 0.0,
                          double frame_every = 0.0, const std::string& surface_reinsert = "rest");
/// `jamix ingest-lammps DECK_DIR --scene S --out RUN_DIR`: the LAMMPS run of an
/// exported deck as a jamix run folder (models/lammps_ingest.hpp).
int ingest_lammps_command(const std::string& deck_dir, const std::string& scene, const std::string& out,
                          std::ostream& log, const std::vector<std::string>& overrides = {});
/// `jamix lammps-efflux DUMP --scene S --out DIR [--colors colors.csv]`: an
/// older deck's efflux dump; given a deck folder instead, the same as ingest-lammps.
int lammps_efflux_command(const std::string& dump, const std::string& scene, const std::string& colors,
                          const std::string& out, std::ostream& log);
/// `jamix compare-flow A B`: flow rates per orifice of two runs (summary.json),
/// their difference against the combined error, as JSON. Returns 0 when every
/// orifice agrees within 2 combined standard errors and `max_relative`, else 1.
int compare_flow_command(const std::string& a, const std::string& b, double max_relative, std::ostream& out);
/// What `jamix compare-mixing` compares and draws.
struct CompareMixingDef {
  std::vector<std::string> runs;    ///< run folders, or their mixing.csv
  std::vector<double> heights;      ///< [d] box heights for the table; empty = every height of the first run
  double from = 10.0;               ///< [d of mean drop] window start
  double to = 1e30;                 ///< [d of mean drop] window end; >= 1e29 = each run's end
  std::vector<std::string> labels;  ///< one name per run; empty = the folder names (with parents where they collide)
  std::string png;                  ///< empty, or M at the first height against the drop, window means dashed
  std::string profile_png;          ///< empty, or each run's window mean against the box height, at all its heights
  bool boxes = false;               ///< also each box's phi over the window (RUN/mixing_boxes.csv)
  /// Also the paper's steady state of each run at each height (`jamix steady`'s rule on the whole
  /// curve: degree-10 fit, a window whose `spread` stays below 1 %; analysis/steady_state.hpp), and in the
  /// PNG each run's fit dashed in place of its window mean (the paper's Fig. 2c).
  bool fit = false;
  Spread spread = Spread::Relative;  ///< the rule's spread for `fit` (jamix steady --spread)
  /// The column-height convergence (issue 19): M at each table height (M_s by the rule with `fit`) against each
  /// run's fill height H, one line per box height. Empty: no figure.
  std::string column_png;
  /// [d] one fill height per run for column_png, all or none; empty = each run's silo.fill_height (summary.json
  /// or checkpoint.jck of its folder, or of the folder holding the mixing file given).
  std::vector<double> column_heights;
};
/// `jamix compare-mixing RUN... [--height H]... [--from D] [--to D] [--png F] [--profile-png F] [--boxes] [--fit]
/// [--spread S] [--column-png F [--column-height H]...]`:
/// each run's M at each height, its mean over a window of mean drop with the
/// error of 4 block means (analysis/mixing_curve.hpp), as a Markdown table,
/// and the figures `def` asks for. With `boxes`, each box's phi over the
/// same window too (a run without mixing_boxes.csv is listed as such); with
/// `fit`, each run's M_s by the paper's rule (spread `spread`), or why it has none;
/// with `column_png`, the table's values against each run's column height.
int compare_mixing_command(const CompareMixingDef& def, std::ostream& out);
/// `jamix beverloo RUN...`: the Beverloo fit W = C (D - k)^{3/2} of the mean
/// flow rate per orifice against D over runs that differ in orifice width, as
/// JSON; a PNG of the points and the curve when `png` is not empty.
int beverloo_command(const std::vector<std::string>& runs, const std::string& png, std::ostream& out);
/// `jamix flow-field A B [--cell C] [--csv F] [--png F]`: the mean velocity
/// field between two dumps of one run (analysis/flow_field.hpp) and its
/// stagnant cells, as JSON on `out`; the cells as CSV (x, z of the centre,
/// grains, v_x, v_z, v_z_err, v_z over the mean v_z, stagnant 0/1) and a PNG
/// of v_z over the mean v_z when asked for.
int flow_field_command(const std::string& dump_a, const std::string& dump_b, const FlowFieldDef& def,
                       const std::string& csv, const std::string& png, std::ostream& out);
/// `jamix remeasure-mixing RUN [--band-layout L] [--height H]... [--out F]`: M
/// from the run's dumps in band layout `layout` ("contiguous" or "centered";
/// analysis/remeasure_mixing.hpp), written as a mixing.csv to `csv` (empty:
/// RUN/mixing_<layout>.csv). The scene comes from RUN/summary.json, or from
/// RUN/checkpoint.jck while the run is unfinished. Progress on `log`, a JSON
/// summary (rows, file, dumps left out, the fed share of the boxes per row) on `out`.
int remeasure_mixing_command(const std::string& run_dir, const std::string& layout,
                             const std::vector<double>& heights, const std::string& csv, std::ostream& out,
                             std::ostream& log);
/// `jamix picture DUMP --out F.png`: the front view of a dump (plot.hpp's
/// render_silo_png). With `run_dir` (the run the dump is from: its scene, from
/// summary.json or checkpoint.jck) the colours may be read in another band
/// layout (`layout`, remeasure-mixing's rule; empty: the dump's own) and the
/// run's mixing boxes outlined. `view`: x_min, x_max, z_min, z_max [d], or
/// empty for the grains' bounding box.
struct PictureDef {
  std::string dump;              ///< LAMMPS dump with a colour column
  std::string run_dir;           ///< optional: the run folder, for layout and boxes
  std::string layout;            ///< "", "contiguous" or "centered"
  std::string out;               ///< PNG to write
  int width_px = 900;            ///< [px]
  std::vector<double> view;      ///< [d] empty or 4 numbers
  bool boxes = false;            ///< outline the run's mixing boxes
};
int picture_command(const PictureDef& def, std::ostream& out);
/// `jamix arches --dump FILE --scene SCENE`: blocked or not per orifice, with the arch's ids, as JSON.
int arches_command(const std::string& dump, const std::string& scene, std::ostream& out);
/// PNG plots of what `jamix jamstats` wrote in `dir` (avalanche sizes, jam
/// survival, orifices flowing over time).
/// `first_run` (a run folder, may be empty) gives the end time of its flowing-count curve.
int jamstats_plots(const std::string& dir, const std::string& first_run, std::ostream& log);
/// `jamix map learn RUN_DIR`: kernel, spectrum, Lyapunov estimate and M per
/// cycle (map against DEM, pooled and conditioned on the orifice states) from
/// a multipass run's passes.csv and events.jsonl; writes RUN_DIR/map/ (map.json,
/// M_per_cycle.png, samples.csv: x,x_next,state for `jamix lyapunov`).
/// def.learn_passes = K > 0 learns only from each grain's passes 2..K+1 (to predict the later ones).
/// def.bootstrap = B > 0 adds M_kernel_dem_err (and M_state_dem_err), the standard error of
/// M_kernel - M_dem from B resamples of the grains, and the errors against it; 0 = off.
int map_learn_command(const MapComparisonDef& def, std::ostream& out);

}  // namespace jamix::study
