#pragma once
// `jamix sweep`: any scene keys swept over a grid, several seeds per grid
// point, every variant an ordinary resumable run folder, then one table of
// each grid point's jamming and flow observables pooled over its seeds.
//
//   jamix sweep SCENE.toml --grid silo.orifice_width=2.0:3.0:0.2 --seeds 1:2 --out DIR
//
// Variants: the Cartesian product of the grids (in the order given, the last
// key varying fastest) times the seeds. Variant i lives in
// DIR/<key>=<value>[__<key>=<value>...]__seed=<s>/: a folder with a
// summary.json is finished and skipped, one with a checkpoint is resumed, so
// a stopped sweep goes on where it was. `shard = {i, n}` runs the variants
// whose index is i modulo n (one process per core, or a cluster's job
// array); the report gathers whatever is finished, from any shard.
//
// Report (DIR/sweep.csv, sweep.json, sweep.md, sweep_<observable>.png against
// the first grid key), per grid point, from `arches::analyze_runs` over its
// finished seeds with each run's jamming.warmup (docs/scenes.md):
//   time          [tau] run time after the warm-up, summed over seeds
//   jams, unjams  counts after the warm-up
//   jam_rate      jams per tau of an orifice flowing (Poisson, Garwood 95 % interval)
//   unjam_rate    unjams per tau of an orifice jammed
//   p_flowing_ge2 fraction of the time with at least two orifices flowing (jam detector's states)
//   p_exits_ge2   the same from efflux.csv alone: at least two orifices with an exit in the last 5 tau
//   mean_flowing  time-averaged number of orifices flowing
//   avalanche     mean grains per complete avalanche, with its 95 % interval
//   all_jammed    seeds that ended with every orifice jammed, and the mean time it took them
//   flow_rate     mean over seeds of the total flow rate [grains/tau], with the standard error
//   M_end         mean over seeds of the last M in mixing.csv, where observed
//   regime_runs   seeds that show the paper's random-mechanism regime (regime.hpp)
//   jam_survival  Kaplan-Meier survival of jam durations, [duration, S] pairs
//   by_neighbours_flowing  jam and unjam rates by the number of adjacent orifices
//                 flowing, over all orifices and split into those beside a wall
//                 (one adjacent orifice) and the inner ones (markov_rates.json's pools)
// Plots: the rates, p_flowing_ge2, mean_flowing, avalanche and the time to all
// jammed, with `reference` points (read_sweep_references) drawn beside them;
// and the jam survival curves, one per grid point (sweep_jam_survival.png).

#include <iosfwd>
#include <string>
#include <vector>

#include "jamix/study/run/run.hpp"

namespace jamix::study {

/// One swept key and its values, each as a scene value (the text after `=` in --set).
struct SweepGrid {
  std::string key;                  ///< scene key, e.g. silo.orifice_width
  std::vector<std::string> values;  ///< e.g. {"2.0", "2.2"}
};

/// Parses `KEY=V1,V2,...` or `KEY=FROM:TO:STEP` (inclusive, FROM <= TO, STEP > 0).
/// Commas inside [...] or quotes do not split. Throws InputError naming the
/// argument and what is allowed.
SweepGrid parse_sweep_grid(const std::string& arg);
/// Parses `1,2,5` or `1:4` (inclusive) into seeds >= 0.
std::vector<int> parse_sweep_seeds(const std::string& arg);

struct SweepDef {
  std::string scene;                  ///< base scene file
  std::vector<std::string> set;       ///< --set overrides applied to every variant before the grid
  std::vector<SweepGrid> grids;       ///< at least one
  std::vector<int> seeds{1};          ///< seeds per grid point
  std::string out;                    ///< sweep folder
  int shard_index = 0, shard_count = 1;
  bool report_only = false;           ///< only gather the finished variants
  double warmup = -1.0;               ///< [tau] statistics begin this long after each run's start; < 0: each run's jamming.warmup
  std::string reference;              ///< optional CSV of reference points for the plots (read_sweep_references)
  RunConfig run{};                    ///< threads, fill cache, quiet (out and resume are set per variant)

  void validate() const;
};

/// A reference value to draw on one of the report's plots (e.g. a paper's
/// statement), as a labelled marker.
struct SweepReference {
  std::string observable;  ///< plot name: jam_rate, unjam_rate, p_flowing_ge2, mean_flowing, avalanche, all_jammed_time
  double x = 0.0, y = 0.0; ///< in the plot's units (x: the first grid key)
  std::string label;       ///< written beside the marker
};

/// Reads `observable,x,y,label` lines (a header line and lines starting with
/// '#' are skipped; the label may hold commas). Throws InputError naming the
/// file, the line and what is allowed.
std::vector<SweepReference> read_sweep_references(const std::string& path);

/// Folder name of a variant: "<key>=<value>__...__seed=<s>" (quotes dropped).
std::string sweep_variant_name(const std::vector<std::pair<std::string, std::string>>& point, int seed);

/// Checks every variant's scene before running any (a bad key or value fails
/// at once, not after hours), runs or resumes this shard's variants, then
/// writes the report from all finished ones. Returns 0.
int sweep(const SweepDef& def, std::ostream& log);

}  // namespace jamix::study
