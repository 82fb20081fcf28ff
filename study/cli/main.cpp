// The jamix command. Subcommands are thin: parse options, call the function
// in jamix/study/cli/commands.hpp (or the module's command function), turn
// InputError into a message and status 2.
#include <CLI/CLI.hpp>
#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <iostream>
#include <string>
#include <vector>

#include "jamix/arches/jamstats.hpp"
#include "jamix/dem/errors.hpp"
#include "jamix/mapping/command.hpp"
#include "jamix/study/analysis/overlaps.hpp"
#include "jamix/study/analysis/regime.hpp"
#include "jamix/study/analysis/steady_state.hpp"
#include "jamix/study/cli/commands.hpp"
#include "jamix/study/models/fidelity.hpp"
#include "jamix/study/run/scene.hpp"
#include "jamix/study/run/size_estimate.hpp"
#include "jamix/study/run/stop_request.hpp"
#include "jamix/study/sweeps/design.hpp"
#include "jamix/study/sweeps/single_pass_study.hpp"
#include "jamix/study/sweeps/sweep.hpp"

namespace {

// CLI11 answers an unknown first word only with "A subcommand is required",
// and with --help after it prints the main help with exit 0. Each word that
// must name a command (the first, and the one after `study` or `map`) is
// checked here first: an unknown one is named, with the commands there are.
// Returns the exit status for an unknown command, 0 when every one is known.
int refuse_unknown_command(const CLI::App& app, int argc, char** argv, std::ostream& err) {
  const CLI::App* at = &app;
  std::string where = "jamix";
  for (int i = 1; i < argc; ++i) {
    const std::string word = argv[i];
    const auto commands = at->get_subcommands([](const CLI::App*) { return true; });
    if (commands.empty() || word.empty() || word.front() == '-') return 0;  // options are CLI11's to check
    const auto known = std::find_if(commands.begin(), commands.end(),
                                    [&](const CLI::App* c) { return c->get_name() == word; });
    if (known != commands.end()) {
      at = *known;
      where += " " + word;
      continue;
    }
    std::vector<std::string> names;
    std::string nearest;
    int nearest_distance = 3;  // suggest only a near miss (a typo), at most 2 edits away
    for (const CLI::App* c : commands) {
      names.push_back(c->get_name());
      if (const int d = jamix::study::edit_distance(word, c->get_name()); d < nearest_distance) {
        nearest_distance = d;
        nearest = c->get_name();
      }
    }
    err << fmt::format("jamix: error: unknown command '{}'{}; the commands of {} are: {} ({} --help says what each "
                       "does)\n",
                       word, nearest.empty() ? "" : fmt::format(" (did you mean '{}'?)", nearest), where,
                       fmt::join(names, ", "), where);
    return 2;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"jamix: jamming and mixing of granular matter in silos with several exit orifices"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "jamix 0.1.0");

  jamix::study::RunOptions run;
  CLI::App* run_cmd = app.add_subcommand("run", "Run a scene (default: the built-in quickstart scene)");
  run_cmd->add_option("scene", run.scene, "Scene file (TOML); see scenes/ and docs/scenes.md");
  run_cmd->add_option("--out", run.out, "Output directory")->required();
  run_cmd->add_option("--threads", run.threads, "Worker threads")->check(CLI::Range(1, 256));
  run_cmd->add_flag("--resume", run.resume, "Continue from the last checkpoint in --out (for a DEM run, a longer integration.drop or duration extends it, a finished one too)");
  run_cmd->add_flag("--overwrite", run.overwrite, "Replace the run already in --out (refused otherwise)");
  run_cmd->add_flag("--allow-long", run.allow_long,
                    "Run a discharge estimated at more than a year of CPU (refused otherwise)");
  run_cmd->add_option("--fill-cache", run.fill_cache, "Folder of saved fills: reuse a matching one, save new ones");
  run_cmd->add_flag("--quiet", run.quiet, "No progress lines");
  run_cmd->add_option("--set", run.set, "Override a scene key: --set silo.orifice_width=4 (repeatable)");

  std::string scene, dir, fill_cache, dump, colors, out, csv, a, b;
  double max_relative = 0.05;
  std::vector<std::string> run_dirs;

  CLI::App* export_cmd = app.add_subcommand("export-lammps", "Write a LAMMPS data file and input deck for a scene");
  export_cmd->add_option("scene", scene, "Scene file (TOML)")->required();
  export_cmd->add_option("dir", dir, "Output folder")->required();
  export_cmd->add_option("--fill-cache", fill_cache, "Folder of saved fills");
  std::vector<std::string> export_set;
  export_cmd->add_option("--set", export_set, "Override a scene key, as for run (repeatable)");
  double export_check_every = 0.0, export_frame_every = 0.0;
  export_cmd->add_option("--check-every", export_check_every,
                         "Interval of the deck's protocol, exit and feed checks [tau] (default: output.sample_every)")
      ->check(CLI::NonNegativeNumber);
  export_cmd->add_option("--frame-every", export_frame_every,
                         "Interval of the deck's frames [tau] (default: the scene's mixing.every or "
                         "jamming.check_every)")
      ->check(CLI::NonNegativeNumber);
  std::string export_surface_reinsert = "rest";
  export_cmd
      ->add_option("--surface-reinsert", export_surface_reinsert,
                   "The surface feed (single pass; multipass with reinsert = \"surface\"): rest (at rest on the "
                   "pile as jamix: the leaver itself, or in single pass a new grain of its size; needs LAMMPS's "
                   "PYTHON package) or pour (a grain poured from a slab above the surface)")
      ->check(CLI::IsMember({"rest", "pour"}));

  CLI::App* ingest_cmd = app.add_subcommand(
      "ingest-lammps", "Turn the LAMMPS run of an exported deck into a jamix run folder (summary, efflux, events, "
                       "mixing, passes)");
  std::string deck;
  ingest_cmd->add_option("dir", deck, "The deck folder export-lammps wrote, after lmp ran in it")->required();
  ingest_cmd->add_option("--scene", scene, "The scene that was exported")->required();
  ingest_cmd->add_option("--out", out, "Run folder to write")->required();
  std::vector<std::string> ingest_set;
  ingest_cmd->add_option("--set", ingest_set, "Override a scene key, as given to export-lammps (repeatable)");

  CLI::App* import_cmd = app.add_subcommand(
      "lammps-efflux", "An older deck's efflux dump into efflux.csv and flow rates (a deck folder: as ingest-lammps)");
  import_cmd->add_option("dump", dump, "efflux.dump written by an older deck, or a deck folder")->required();
  import_cmd->add_option("--scene", scene, "The scene that was exported")->required();
  import_cmd->add_option("--colors", colors, "colors.csv written by export-lammps");
  import_cmd->add_option("--out", out, "Output folder")->required();

  CLI::App* compare_cmd = app.add_subcommand("compare-flow", "Compare the flow rates of two runs (summary.json or run folders)");
  compare_cmd->add_option("a", a, "First run")->required();
  compare_cmd->add_option("b", b, "Second run")->required();
  compare_cmd->add_option("--max-relative", max_relative, "Largest relative difference accepted (default 0.05)");

  std::string png;
  CLI::App* beverloo_cmd = app.add_subcommand("beverloo", "Fit W = C (D - k)^(3/2) to runs at several orifice widths");
  beverloo_cmd->add_option("runs", run_dirs, "Run folders or summary.json files, one per orifice width")->required();
  beverloo_cmd->add_option("--png", png, "Also draw the points and the fitted curve");

  CLI::App* compare_mixing_cmd =
      app.add_subcommand("compare-mixing", "M of several runs over a window of mean drop, with errors and a plot");
  jamix::study::CompareMixingDef compare_mixing;
  compare_mixing_cmd->add_option("runs", compare_mixing.runs, "Run folders (or their mixing.csv)")->required();
  compare_mixing_cmd->add_option("--height", compare_mixing.heights,
                                 "Box height z [d] (repeatable; default: every height of the first run)");
  compare_mixing_cmd->add_option("--from", compare_mixing.from, "Window start [d of mean drop] (default 10)");
  compare_mixing_cmd->add_option("--to", compare_mixing.to, "Window end [d of mean drop] (default: each run's end)");
  compare_mixing_cmd->add_option("--label", compare_mixing.labels,
                                 "A name per run for the table and the legend (repeatable)");
  compare_mixing_cmd->add_option("--png", compare_mixing.png, "Also draw M at the first height against the drop");
  compare_mixing_cmd->add_option("--profile-png", compare_mixing.profile_png,
                                 "Also draw each run's window mean against the box height, at every height it has");
  compare_mixing_cmd->add_flag("--fit", compare_mixing.fit,
                               "Also each run's M_s by the paper's rule over its whole curve (as jamix steady), and "
                               "its degree-10 fit dashed in the --png");
  std::string compare_mixing_spread = "relative";
  CLI::Option* compare_mixing_spread_opt = compare_mixing_cmd->add_option("--spread", compare_mixing_spread,
                                 "The rule's spread for --fit: relative (the paper's 1 %) or absolute (sd in units of "
                                 "M, as jamix study's report uses)")
      ->check(CLI::IsMember({"relative", "absolute"}));
  compare_mixing_cmd->add_option("--column-png", compare_mixing.column_png,
                                 "Also draw the table's M (M_s with --fit) at each height against each run's column "
                                 "height H");
  compare_mixing_cmd->add_option("--column-height", compare_mixing.column_heights,
                                 "The column height H [d] of each run, in order (repeatable; default: each run "
                                 "folder's silo.fill_height)");
  compare_mixing_cmd->add_flag("--boxes", compare_mixing.boxes,
                               "Also give each box's phi = N_k(t) / N_k(0) over the window (RUN/mixing_boxes.csv)");

  CLI::App* arches_cmd = app.add_subcommand("arches", "Detect blocking arches over each orifice in a dump");
  arches_cmd->add_option("--dump", dump, "LAMMPS-style text dump (ITEM: ATOMS id type x y z radius ...)")->required();
  arches_cmd->add_option("--scene", scene, "Scene giving the orifice geometry")->required();

  CLI::App* steady_cmd = app.add_subcommand("steady", "Steady-state M_s of a mixing curve (tenth-degree Chebyshev fit)");
  steady_cmd->add_option("--csv", csv, "CSV with columns drop and the value column (a run's mixing.csv)")->required();
  std::string steady_column = "M", steady_spread = "relative";
  jamix::study::SteadyStateDef steady_def;
  steady_cmd->add_option("--column", steady_column,
                         "The value column, e.g. M_z6 (default M: the first box height's M)");
  steady_cmd->add_option("--spread", steady_spread,
                         "How a window's spread is measured: relative (sd / |mean|, the paper's 1 %) or absolute "
                         "(sd in units of M, for a plateau near 0)")
      ->check(CLI::IsMember({"relative", "absolute"}));
  steady_cmd->add_option("--tolerance", steady_def.tolerance, "Spread a window must stay below (default 0.01)")
      ->check(CLI::PositiveNumber);

  std::string remeasure_run, remeasure_layout = "contiguous", remeasure_out;
  std::vector<double> remeasure_heights;
  CLI::App* remeasure_cmd = app.add_subcommand(
      "remeasure-mixing", "M from a run's dumps in another band layout (a centred run read as contiguous), as mixing.csv");
  remeasure_cmd->add_option("run", remeasure_run, "Run folder (snapshots/, mixing.csv; finished or under way)")
      ->required();
  remeasure_cmd->add_option("--band-layout", remeasure_layout,
                            "Read the colours as this silo.band_layout: contiguous (default) or centered (the run's "
                            "own, for a centred run)");
  remeasure_cmd->add_option("--height", remeasure_heights, "Box height [d] (repeatable; default the run's heights)");
  remeasure_cmd->add_option("--out", remeasure_out, "CSV to write (default RUN/mixing_<layout>.csv)");

  jamix::study::PictureDef picture;
  CLI::App* picture_cmd = app.add_subcommand(
      "picture", "A dump as a front-view PNG, its colours read in either band layout, the mixing boxes outlined");
  picture_cmd->add_option("dump", picture.dump, "LAMMPS dump (a run's snapshots/silo_*.dump)")->required();
  picture_cmd->add_option("--out", picture.out, "PNG to write")->required();
  picture_cmd->add_option("--run", picture.run_dir,
                          "The run folder the dump is from (its scene: for --band-layout and --boxes)");
  picture_cmd->add_option("--band-layout", picture.layout,
                          "Read the colours as this silo.band_layout (contiguous or centered; default the dump's own)");
  picture_cmd->add_option("--width", picture.width_px, "Image width [px] (default 900)")->check(CLI::Range(16, 20000));
  picture_cmd->add_option("--view", picture.view, "x_min x_max z_min z_max [d] (default: all grains)")->expected(4);
  picture_cmd->add_flag("--boxes", picture.boxes, "Outline the run's mixing boxes");

  CLI::App* jamstats_cmd = app.add_subcommand("jamstats", "Jamming statistics over one or more run folders");
  jamstats_cmd->add_option("dirs", run_dirs, "Run folders (events.jsonl, efflux.csv)")->required();
  jamstats_cmd->add_option("--out", out, "Output folder (default: the first run folder)");
  jamix::arches::JamStatsDef jamstats_def;
  jamstats_cmd->add_option("--warmup", jamstats_def.warmup,
                           "Statistics begin this many tau after each run's start (default: its jamming.warmup)");

  jamix::study::RegimeCriteria regime;
  std::vector<std::string> regime_dirs;
  CLI::App* regime_cmd =
      app.add_subcommand("regime", "Does a run show the paper's random-mechanism regime? (docs/jamming.md)");
  regime_cmd->add_option("dirs", regime_dirs, "Run folders (events.jsonl, efflux.csv, summary.json)")->required();
  regime_cmd->add_option("--warmup", regime.warmup,
                         "The check begins this many tau after each run's start (default: its jamming.warmup)");
  regime_cmd->add_option("--min-time", regime.min_time, "Least run time after the warm-up [tau] (default 300)")
      ->check(CLI::NonNegativeNumber);
  regime_cmd->add_option("--window", regime.window,
                         "efflux.csv: an orifice flows if it had an exit this recently [tau] (default 5)")
      ->check(CLI::PositiveNumber);

  jamix::study::SinglePassStudyDef study;
  std::string shard = "0/1";
  CLI::App* study_cmd = app.add_subcommand("study", "Studies: sweeps of runs and their report");
  CLI::App* single_cmd = study_cmd->add_subcommand("single-pass", "M_s against T and height (the paper's Figs. 2-4)");
  study_cmd->require_subcommand(1);
  single_cmd->add_option("--scene", study.base_scene, "Controlled-geometry scene")->required();
  single_cmd->add_option("--random", study.random_scene, "Random-mechanism scene (optional)");
  single_cmd->add_option("--T", study.T, "Switching periods T [d], e.g. --T 0 10 20 38.4")->expected(1, -1);
  single_cmd->add_option("--drop", study.drop, "Mean drop of every run [d]");
  single_cmd->add_option("--out", study.out, "Study folder")->required();
  single_cmd->add_option("--shard", shard, "i/n: run the variants with index % n == i (default 0/1)");
  single_cmd->add_option("--set", study.set,
                         "Override a key of both scenes before the variants are made: --set silo.fill_height=80 "
                         "(repeatable)");
  single_cmd->add_flag("--report-only", study.report_only,
                       "Only write the report (finished variants, and unfinished ones marked)");
  single_cmd->add_option("--mixing-file", study.mixing_file,
                         "The file in each variant's folder M is read from (default mixing.csv; mixing_contiguous.csv "
                         "from jamix remeasure-mixing: the report's files then end in _contiguous)");
  single_cmd->add_option("--threads", study.run.threads, "Engine threads per run")->check(CLI::Range(1, 256));
  single_cmd->add_option("--fill-cache", study.run.fill_cache, "Folder of saved fills (variants share one fill)");
  single_cmd->add_flag("--quiet", study.run.quiet, "No progress lines");

  jamix::study::SweepDef sweep;
  std::vector<std::string> sweep_grids;
  std::string sweep_seeds = "1", sweep_shard = "0/1";
  CLI::App* sweep_cmd = app.add_subcommand("sweep", "Any scene keys over a grid, several seeds each, one table");
  sweep_cmd->add_option("scene", sweep.scene, "Base scene file (TOML)")->required();
  sweep_cmd->add_option("--grid", sweep_grids,
                        "KEY=V1,V2,... or KEY=FROM:TO:STEP (repeatable: the product is swept)")->required();
  sweep_cmd->add_option("--seeds", sweep_seeds, "Seeds per grid point: 1,2,5 or 1:4 (default 1)");
  sweep_cmd->add_option("--out", sweep.out, "Sweep folder (one run folder per variant)")->required();
  sweep_cmd->add_option("--set", sweep.set, "Override a scene key in every variant (repeatable)");
  sweep_cmd->add_option("--shard", sweep_shard, "i/n: run the variants with index % n == i (default 0/1)");
  sweep_cmd->add_flag("--report-only", sweep.report_only, "Only write the report from finished variants");
  sweep_cmd->add_option("--warmup", sweep.warmup,
                        "Statistics begin this many tau after each run's start (default: its jamming.warmup)");
  sweep_cmd->add_option("--threads", sweep.run.threads, "Engine threads per run")->check(CLI::Range(1, 256));
  sweep_cmd->add_option("--fill-cache", sweep.run.fill_cache, "Folder of saved fills (default: DIR/fills)");
  sweep_cmd->add_flag("--quiet", sweep.run.quiet, "No progress lines from the runs");
  sweep_cmd->add_option("--reference", sweep.reference,
                        "CSV observable,x,y,label: reference points drawn on the plots (e.g. a paper's statements)");

  jamix::study::DesignDef design;
  std::string design_objective = "M", design_verify_seeds;
  double design_target = 0.5;
  CLI::App* design_cmd = app.add_subcommand(
      "design", "The valve schedule that mixes a multipass silo best: searched on learned maps, checked in the DEM");
  design_cmd->add_option("scene", design.scene, "Multipass scene file (TOML)")->required();
  design_cmd->add_option("--out", design.out, "Design folder (train/, verify/, design.json, .csv, .md, .png)")->required();
  design_cmd->add_option("--set", design.set, "Override a scene key in every run (repeatable)");
  design_cmd->add_option("--closed", design.closed,
                         "The family's valve states: open, or closed orifices joined by + (e.g. open,2,1+3)")
      ->delimiter(',')->required();
  design_cmd->add_option("--phase-drop", design.phase_drops, "How long a phase may last [d of mean drop], e.g. 2,4,8")
      ->delimiter(',')->required();
  design_cmd->add_option("--phases", design.max_phases, "Phases per period, 1..8 (default 2)")->check(CLI::Range(1, 8));
  design_cmd->add_option("--max-schedules", design.max_schedules,
                         "Search the whole family up to this many schedules, a random sample of it beyond (default 100000)");
  design_cmd->add_option("--cycles", design.objective.cycles, "Cycles predicted (default 10)")->check(CLI::Range(1, 100000));
  design_cmd->add_option("--objective", design_objective,
                         "M (M after the cycles; default), rate (-ln of the slowest mode per cycle: the cycling grains' "
                         "|lambda_2| or the fill grains held back), cycles-to (first cycle with "
                         "M >= --target)")
      ->check(CLI::IsMember({"M", "rate", "cycles-to"}));
  design_cmd->add_option("--target", design_target, "cycles-to: the M to reach (default 0.5)");
  design_cmd->add_option("--throughput-penalty", design.objective.throughput_penalty,
                         "Score = objective - penalty x (1 - throughput), throughput relative to the fastest state "
                         "(default 0)");
  design_cmd->add_option("--train-cycles", design.train_cycles,
                         "Each state's training run: this many column heights of drop after its warm-up (default 10)");
  design_cmd->add_option("--cells", design.cells, "Kernel cells over the width (default 40)")->check(CLI::Range(4, 2000));
  design_cmd->add_option("--bootstrap", design.bootstrap, "Resamples of the model for the errors (default 30; 0 = none)");
  design_cmd->add_option("--top", design.top, "Schedules reported (default 5)")->check(CLI::Range(1, 100));
  design_cmd->add_option("--controlled-T", design.controlled_T,
                         "The controlled baseline's period [d] (default: the scene's protocol.T, else 0.24 x the fill "
                         "height, the paper's 38.4 d at 160 d)");
  design_cmd->add_option("--switch", design.switch_orifices, "The controlled baseline's two orifices (default: the "
                                                             "scene's, else the outer two)")
      ->delimiter(',')->expected(2);
  design_cmd->add_option("--verify-seeds", design_verify_seeds,
                         "Run the best schedule and the baselines in the DEM with these seeds: 1,2,5 or 1:4");
  design_cmd->add_option("--verify-top", design.verify_top, "How many of the best schedules the DEM checks (default 1)");
  design_cmd->add_option("--random-scene", design.random_scene,
                         "With --verify-seeds: the random mechanism's own multipass scene, measured beside");
  design_cmd->add_option("--threads", design.run.threads, "Engine threads per run")->check(CLI::Range(1, 256));
  design_cmd->add_option("--fill-cache", design.run.fill_cache, "Folder of saved fills (default: DIR/fills)");
  design_cmd->add_flag("--quiet", design.run.quiet, "No progress lines from the runs");

  CLI::App* map_cmd = app.add_subcommand("map", "Learned per-cycle mixing maps");
  map_cmd->require_subcommand(1);
  CLI::App* map_learn = map_cmd->add_subcommand("learn", "Learn the map of a multipass run (RUN_DIR/passes.csv)");
  jamix::study::MapComparisonDef map_def;
  map_learn->add_option("run_dir", map_def.run_dir, "Folder of a finished multipass run")->required();
  map_learn->add_option("--cells", map_def.cells, "Grid cells of the transfer operator (default 60)")->check(CLI::Range(4, 2000));
  map_learn->add_option("--cycles", map_def.cycles, "Cycles to predict (default 12)")->check(CLI::Range(1, 100000));
  map_learn->add_option("--learn-passes", map_def.learn_passes, "Learn only from each grain's passes 2..K+1 (default: all)");
  map_learn->add_option("--bootstrap", map_def.bootstrap,
                        "Resample the grains N times (each resample learns its own map) for the standard error of "
                        "M_kernel - M_dem per cycle, M_kernel_dem_err in map.json: 0 = off (default), or N in "
                        "[2, 10000]");
  map_learn->add_option("--state-window", map_def.state_window,
                        "[tau] A pass's orifice state (for the state-conditioned maps) is what was closed or jammed "
                        "during its last T tau; 0 = during the whole pass (default)");

  jamix::study::FidelityDef fidelity;
  std::string fidelity_shard = "0/1";
  CLI::App* fidelity_cmd = app.add_subcommand(
      "fidelity", "Run a scene at each level of the fidelity ladder; table of cost and error against the best level");
  fidelity_cmd->add_option("scene", fidelity.scene, "Scene file (TOML)")->required();
  fidelity_cmd->add_option("--out", fidelity.out, "Folder: <level>/seed<k>/ runs and fidelity.json, .md, .png")->required();
  fidelity_cmd->add_option("--seeds", fidelity.seeds, "Seeds per level (default 1 2 3)")->expected(1, -1);
  fidelity_cmd->add_option("--levels", fidelity.levels, "Levels to run (default all): paper soft_2e5 soft_2e4 "
                                                       "short_column disks_2d kinematic map")->expected(1, -1);
  fidelity_cmd->add_option("--budget", fidelity.budget_s, "Skip a level whose estimated CPU s per run exceeds this (default 3600)");
  fidelity_cmd->add_option("--short-column", fidelity.ladder.short_column, "Column height of the short_column level [d] (default 30)");
  fidelity_cmd->add_option("--shard", fidelity_shard, "i/n: run the DEM runs with index % n == i (default 0/1)");
  fidelity_cmd->add_flag("--report-only", fidelity.report_only, "Only write the table from finished runs");
  fidelity_cmd->add_option("--kinematic-transport", fidelity.kinematic_transport,
                           "B and b_p of the kinematic level: literature (B = 2 d, b_p = 0.5 d; default) or fitted "
                           "(to the reference grains' travel times; recorded either way)")
      ->check(CLI::IsMember({"literature", "fitted"}));
  fidelity_cmd->add_option("--threads", fidelity.run.threads, "Engine threads per run")->check(CLI::Range(1, 256));
  fidelity_cmd->add_option("--fill-cache", fidelity.run.fill_cache, "Folder of saved fills");
  fidelity_cmd->add_flag("--quiet", fidelity.run.quiet, "No progress lines");

  std::vector<std::string> plan_set;
  CLI::App* plan_cmd = app.add_subcommand("plan", "Say which fidelity level a scene would run at, why, and what it computes");
  plan_cmd->add_option("scene", scene, "Scene file (TOML)")->required();
  plan_cmd->add_option("--set", plan_set, "Override a scene key, as for run (repeatable)");

  std::string overlaps_dump;
  double overlaps_layer = 2.0;
  CLI::App* overlaps_cmd =
      app.add_subcommand("overlaps", "Contact overlaps at the floor in a dump (largest, mean, 99th percentile)");
  overlaps_cmd->add_option("dump", overlaps_dump, "A LAMMPS-style dump, e.g. RUN_DIR/snapshots/silo_final.dump")->required();
  overlaps_cmd->add_option("--layer", overlaps_layer, "Grains below this height above the floor [d] (default 2)")
      ->check(CLI::PositiveNumber);

  std::string flow_field_a, flow_field_b, flow_field_csv, flow_field_png;
  jamix::study::FlowFieldDef flow_field_def;
  CLI::App* flow_field_cmd = app.add_subcommand(
      "flow-field", "The mean velocity field between two dumps of one run, and where the grains hardly move");
  flow_field_cmd->add_option("from", flow_field_a, "The earlier dump, e.g. RUN_DIR/snapshots/silo_t00100.02.dump")
      ->required();
  flow_field_cmd->add_option("to", flow_field_b, "The later dump of the same run")->required();
  flow_field_cmd->add_option("--cell", flow_field_def.cell, "Side of the square cells [d] (default 3)")
      ->check(CLI::PositiveNumber);
  flow_field_cmd->add_option("--stagnant-below", flow_field_def.stagnant_fraction,
                             "A cell is stagnant below this fraction of the mean downward speed (default 0.1)")
      ->check(CLI::PositiveNumber);
  flow_field_cmd->add_option("--csv", flow_field_csv, "Write the cells as CSV");
  flow_field_cmd->add_option("--png", flow_field_png, "Write a picture of v_z over the mean v_z");

  CLI::App* lyapunov_cmd = app.add_subcommand("lyapunov", "Lyapunov exponent of a 1D map learned from samples");
  lyapunov_cmd->add_option("--samples", csv, "CSV with columns x,x_next (optional state)")->required();

  if (const int status = refuse_unknown_command(app, argc, argv, std::cerr); status != 0) return status;
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    namespace st = jamix::study;
    for (const auto& [cmd, threads] : {std::pair{run_cmd, run.threads}, std::pair{single_cmd, study.run.threads},
                                       std::pair{sweep_cmd, sweep.run.threads}, std::pair{fidelity_cmd, fidelity.run.threads},
                                       std::pair{design_cmd, design.run.threads}})
      if (*cmd) {
        st::warn_if_more_threads_than_cores(threads, std::cerr);
        st::install_stop_on_signal();  // a simulation stops at a checkpoint on SIGINT/SIGTERM (exit 4, resumable)
      }
    if (*run_cmd) return st::run_command(run, std::cerr);
    if (*export_cmd)
      return st::export_lammps_command(scene, dir, fill_cache, export_set, std::cerr, export_check_every,
                                       export_frame_every, export_surface_reinsert);
    if (*ingest_cmd) return st::ingest_lammps_command(deck, scene, out, std::cerr, ingest_set);
    if (*import_cmd) return st::lammps_efflux_command(dump, scene, colors, out, std::cerr);
    if (*compare_cmd) return st::compare_flow_command(a, b, max_relative, std::cout);
    if (*beverloo_cmd) return st::beverloo_command(run_dirs, png, std::cout);
    // --spread's two values (CLI::IsMember admits no other), spelled as st::spread_name spells them.
    const auto spread_of = [](const std::string& name) {
      return name == st::spread_name(st::Spread::Absolute) ? st::Spread::Absolute : st::Spread::Relative;
    };
    if (*compare_mixing_cmd) {
      if (compare_mixing_spread_opt->count() > 0 && !compare_mixing.fit)
        throw jamix::InputError("compare-mixing: --spread is the rule's spread for --fit: give --fit too");
      compare_mixing.spread = spread_of(compare_mixing_spread);
      return st::compare_mixing_command(compare_mixing, std::cout);
    }
    if (*arches_cmd) return st::arches_command(dump, scene, std::cout);
    if (*steady_cmd) {
      steady_def.spread = spread_of(steady_spread);
      return st::steady_command(csv, std::cout, steady_def, steady_column);
    }
    if (*remeasure_cmd)
      return st::remeasure_mixing_command(remeasure_run, remeasure_layout, remeasure_heights, remeasure_out, std::cout,
                                          std::cerr);
    if (*picture_cmd) return st::picture_command(picture, std::cout);
    if (*overlaps_cmd) return st::overlaps_command(overlaps_dump, overlaps_layer, std::cout);
    if (*flow_field_cmd)
      return st::flow_field_command(flow_field_a, flow_field_b, flow_field_def, flow_field_csv, flow_field_png,
                                    std::cout);
    if (*lyapunov_cmd) return jamix::mapping::lyapunov_command(csv, std::cout);
    if (*map_learn)
      return st::map_learn_command(map_def, std::cout);
    if (*fidelity_cmd) {
      if (std::sscanf(fidelity_shard.c_str(), "%d/%d", &fidelity.shard_index, &fidelity.shard_count) != 2)
        throw jamix::InputError(fmt::format("--shard {}: expected i/n, e.g. 0/2", fidelity_shard));
      return st::fidelity_study(fidelity, std::cerr);
    }
    if (*plan_cmd) return st::plan_command(st::read_scene_file(scene, plan_set), std::cout);
    if (*single_cmd) {
      if (std::sscanf(shard.c_str(), "%d/%d", &study.shard_index, &study.shard_count) != 2)
        throw jamix::InputError(fmt::format("--shard {}: expected i/n, e.g. 0/4", shard));
      return jamix::study::single_pass_study(study, std::cerr);
    }
    if (*sweep_cmd) {
      if (std::sscanf(sweep_shard.c_str(), "%d/%d", &sweep.shard_index, &sweep.shard_count) != 2)
        throw jamix::InputError(fmt::format("--shard {}: expected i/n, e.g. 0/2", sweep_shard));
      for (const std::string& g : sweep_grids) sweep.grids.push_back(jamix::study::parse_sweep_grid(g));
      sweep.seeds = jamix::study::parse_sweep_seeds(sweep_seeds);
      return jamix::study::sweep(sweep, std::cerr);
    }
    if (*design_cmd) {
      design.objective.kind = design_objective == "rate"        ? jamix::mapping::DesignObjectiveKind::MixingRate
                              : design_objective == "cycles-to" ? jamix::mapping::DesignObjectiveKind::CyclesToTarget
                                                                : jamix::mapping::DesignObjectiveKind::MixingAfter;
      design.objective.target = design_target;
      if (!design_verify_seeds.empty()) design.verify_seeds = jamix::study::parse_sweep_seeds(design_verify_seeds);
      return st::design(design, std::cerr);
    }
    if (*regime_cmd) return st::regime_command(regime_dirs, regime, std::cout);
    if (*jamstats_cmd) {
      const std::string dir = out.empty() ? run_dirs.front() : out;
      const int status = jamix::arches::jamstats_command(run_dirs, dir, std::cout, jamstats_def);
      jamix::study::jamstats_plots(dir, run_dirs.front(), std::cerr);
      return status;
    }
  } catch (const jamix::InputError& e) {
    std::cerr << "jamix: error: " << e.what() << "\n";
    return 2;
  } catch (const jamix::SimulationError& e) {
    std::cerr << "jamix: simulation stopped: " << e.what() << "\n";
    return 3;
  } catch (const std::exception& e) {
    // A bug or an unreadable file we did not anticipate: say what, not "terminate called".
    std::cerr << "jamix: internal error: " << e.what() << "\n";
    return 5;  // (4 is a run stopped on request, to be resumed)
  }
  return 0;
}
