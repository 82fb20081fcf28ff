#pragma once
// The DEM against its learned map: learn the per-cycle map from a multipass
// run's pass records (optionally only from each grain's first cycles),
// iterate it, and set the predicted M per cycle beside the DEM's own, with
// the error, the cost of each, the spectrum, the Lyapunov estimate and the
// grain-pair finite-time exponents. `jamix map learn` prints and writes this.
#include <cstdint>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "jamix/arches/events.hpp"
#include "jamix/dem/silo_geometry.hpp"
#include "jamix/mapping/iteration.hpp"
#include "jamix/mapping/kernel.hpp"
#include "jamix/mapping/lyapunov.hpp"
#include "jamix/mapping/pair_separation.hpp"
#include "jamix/mapping/passes_io.hpp"

namespace jamix::study {

struct MapComparisonDef {
  std::string run_dir;           ///< finished multipass run (summary.json, passes.csv)
  int cells = 60;                ///< [-] transfer-operator grid cells
  int cycles = 12;               ///< [-] cycles to predict
  int learn_passes = 0;          ///< [-] K > 0: learn only from each grain's passes 2..K+1; 0 = all but the first
  std::size_t tracers = 200000;  ///< [-] tracers per map form (the DEM's grains after pass K, repeated)
  std::uint64_t seed = 1;        ///< [-] tracer placement and steps
  int start_cycle = 0;           ///< [-] predict from the DEM's state after this pass; 0 = max(1, learn_passes) (jamix map learn: its first predicted cycle is then one it learned from)
  int bootstrap = 0;             ///< [-] B > 0: resamples of the grains for M_kernel_dem_err (jamix map learn --bootstrap)
  bool kernel_only = false;      ///< only the kernel and its prediction (no smooth map, spectrum, refinement, exponents): the fidelity ladder's map level
  /// [tau] A pass's orifice state (the condition of the state-conditioned
  /// maps): the orifices closed by a valve or jammed at some time during its
  /// last state_window tau; 0 = during the whole pass.
  double state_window = 0.0;
  /// [-] In a state's kernel, a column with fewer samples of that state
  /// takes the pooled kernel's column (mapping::learn_state_kernels_with_fallback).
  std::size_t min_state_column_samples = 10;

  /// Throws InputError naming the field: cells in [4, 2000], cycles in [1, 100000], learn_passes >= 0, tracers >= 100,
  /// bootstrap 0 or in [2, 10000], state_window >= 0 and finite, min_state_column_samples >= 1.
  void validate() const;
};

/// The two mechanisms of multipass mixing the paper names, separated pass by
/// pass: surface avalanching (the grain's lateral move from where it was put
/// back to where it went under the surface layer, x_buried) against the flow
/// below it, whose cross flow takes a grain out through another orifice than
/// the one below where it was buried. Each shift of a grain's cycle, from its
/// previous exit to this exit, is the sum of three: insertion (exit x to the
/// settling spot, within silo.settle_search), surface (x_entry to x_buried)
/// and below (x_buried to x_exit). Over passes with a recorded burial.
struct PassMechanisms {
  std::size_t passes = 0;  ///< [-] passes from the surface whose previous exit is on record
  std::size_t buried = 0;  ///< [-] of them with a burial (the rest left before going under)
  /// [d] Root mean square of each part of the shift, and of the whole.
  double rms_insert = 0.0, rms_surface = 0.0, rms_below = 0.0, rms_total = 0.0;
  /// [-] <total * part> / <total^2>: each part's share of the mean squared
  /// shift; the three sum to 1 (a part that moves against the others has a
  /// negative share).
  double share_insert = 0.0, share_surface = 0.0, share_below = 0.0;
  /// [-] Fractions of the buried passes whose colour band changed in each
  /// part (band_change_below is the cross flow at the orifices), and over
  /// the whole cycle; *_err their binomial standard errors (passes as
  /// independent: a grain's consecutive passes are not quite).
  double band_change_insert = 0.0, band_change_surface = 0.0, band_change_below = 0.0, band_change_total = 0.0;
  double band_change_insert_err = 0.0, band_change_surface_err = 0.0, band_change_below_err = 0.0,
         band_change_total_err = 0.0;
};
/// band_edges: n_o + 1 increasing edges (mapping::bands_between_orifices).
PassMechanisms pass_mechanisms(const mapping::PassFile& passes, const std::vector<double>& band_edges);

struct MapComparison {
  std::size_t samples = 0;   ///< [-] passes the map was learned from
  std::string learned_from;  ///< which passes, in words
  std::vector<mapping::MapSample> learned_samples;  ///< the samples (x, x_next, state with the jams): `jamix lyapunov --samples` reads them
  double width = 0.0;        ///< [d] silo width L
  mapping::TransferKernel kernel;
  mapping::TransferSpectrum spectrum;
  mapping::RefinementCheck refinement;
  mapping::SampleLyapunovResult lyapunov;
  mapping::PairSeparation pairs;

  /// M after each grain's n-th pass (n = 0..), from the DEM's pass records,
  /// with boxes and bands as the map measures them, over the grains that
  /// have made n passes against where the same grains started; M_dem_err its
  /// binomial standard error (box counts as independent draws). Stops where
  /// fewer than 80 % of the grains that ever left (or 50) have made n passes:
  /// beyond that the fast-cycling grains are a biased sample.
  std::vector<double> M_dem, M_dem_err;
  std::vector<std::size_t> dem_grains;
  /// Predictions start from the DEM's own positions after pass K =
  /// start_cycle (max(1, learn_passes): the first pass begins inside the
  /// fill and is no cycle of the map) and move them one cycle at a time;
  /// entries before K are NaN.
  int start_cycle = 1;
  std::vector<double> M_kernel;  ///< [-] with the kernel
  /// [-] With bootstrap = B: the standard error of M_kernel(n) - M_dem(n)
  /// from B resamples of the grains (each learns its own kernel), so it
  /// holds the error of the map learned from this finite run as well as the
  /// DEM's; NaN where fewer than 2 resamples reach cycle n. Empty without.
  std::vector<double> M_kernel_dem_err;
  std::vector<double> M_smooth;  ///< [-] with the smooth map F plus its Gaussian spread (empty when it could not be fitted)
  /// [-] Conditioned on the orifice states: one kernel per state (a bitmask,
  /// bit k-1 for orifice k closed or jammed during the pass; see
  /// pass_states_from_events), and each tracer's n-th cycle moved by the kernel
  /// of the state its grain's own n-th pass had in the DEM: the switching
  /// sequence the DEM produced, grain by grain (a grain that made fewer
  /// passes moves with the pooled kernel). Empty when the samples have one
  /// state only (then it is M_kernel).
  std::vector<double> M_state;
  std::vector<double> M_state_dem_err;  ///< [-] as M_kernel_dem_err, for M_state (each resample learns its state kernels)
  std::vector<std::uint32_t> states;      ///< the distinct states of the learned samples, ascending
  std::vector<std::size_t> state_samples;  ///< [-] samples per state
  std::size_t state_replaced_columns = 0;  ///< [-] state-kernel columns taken from the pooled kernel (all states)
  bool jams_in_states = false;             ///< the run's events.jsonl was read, so states hold jams as well as valves
  PassMechanisms mechanisms;               ///< surface avalanching against the flow below (not with kernel_only)
  /// [-] M after n cycles of discharge, a cycle being a mean drop of the
  /// column's height (drop_per_cycle, the paper's "one flow cycle"):
  /// mixing_per_drop; empty without snapshots/silo_initial.dump or with kernel_only.
  std::vector<double> M_drop, M_drop_err;
  double drop_per_cycle = 0.0;             ///< [d] silo.fill_height
  std::vector<std::string> warnings;

  double dem_wall_s = 0.0;        ///< [s] the run's discharge wall time
  double dem_cycles = 0.0;        ///< [-] passes per grain the run made (mean)
  double map_learn_s = 0.0;       ///< [s] learning kernel, smooth map, spectrum and exponents
  double map_iterate_s = 0.0;     ///< [s] iterating both map forms for `cycles`
};

/// A finished multipass run folder, read: its summary, geometry, box width
/// and pass records.
struct MultipassRun {
  nlohmann::json summary;
  dem::SiloGeometry geometry;
  double box_width = 0.0;       ///< [d] mixing.box_width
  mapping::PassFile passes;
  bool jams_in_states = false;  ///< events.jsonl was read into the pass states
};
/// Throws InputError (starting with `who`) for a folder without summary.json
/// or passes.csv, or a run that is not multipass. with_states: the pass
/// states get the run's jams (and, with a window, its valves) from
/// events.jsonl (pass_states_from_events).
MultipassRun load_multipass_run(const std::string& run_dir, const std::string& who, bool with_states = false,
                                double state_window = 0.0);

/// The pass states from the run's events. passes.csv's state holds only the
/// valves (the recorder writes a pass when its grain leaves, before the jam
/// detector, which needs jamming.jam_time of quiet, has decided about the
/// time just before); the events hold both: an orifice is jammed from a jam
/// event's t (the last exit before it) to its unjam's t, a valve closing, or
/// the end, and closed from valve_close to valve_open. Bit k-1 of a pass's
/// state is set when orifice k was jammed or closed at some time during
/// [t_exit - window, t_exit] (window = 0: the whole pass, [t_entry, t_exit],
/// where passes.csv's valve bits are kept as well). Events out of time order
/// are sorted.
void pass_states_from_events(mapping::PassFile& passes, std::vector<arches::Event> events, double window = 0.0);

/// M after each grain's n-th pass, n = 0..max_cycles, from a finished
/// multipass run's pass records alone (the DEM side of compare_map_with_dem,
/// with the same boxes, grains and stopping rule as MapComparison::M_dem).
/// Every model that writes passes.csv (DEM, kinematic) is measured by it.
struct CycleMixing {
  std::vector<double> M, M_err;     ///< [-] M(n) and its binomial standard error
  std::vector<std::size_t> grains;  ///< [-] grains that have made n passes
};
CycleMixing mixing_per_cycle(const std::string& run_dir, int max_cycles);

/// A grain of the fill at the start of the discharge: where, which colour.
struct FillGrain {
  double x = 0.0;  ///< [d]
  int color = 0;   ///< colour band, 0-based
};
/// The fill's mobile grains that never left (no pass in `passes`), read from
/// the run's snapshots/silo_initial.dump. Throws InputError (starting with
/// `who`) when the dump is missing or has no colours.
std::vector<FillGrain> fill_grains_never_left(const std::string& run_dir, const mapping::PassFile& passes,
                                              const std::string& who);

/// M after each cycle of discharge rather than of each grain's own passes:
/// cycle n ends at a mean drop of n drop_per_cycle, and each grain is where
/// its last exit before then put it (where it started in the fill if it has
/// not left yet: the grains that never left are read from
/// snapshots/silo_initial.dump); n = 0..max_cycles as far as the run's drop reaches. The
/// grains, boxes and errors of mixing_per_cycle. What the valve-schedule
/// model predicts (mapping/schedule.hpp): a valve that holds some grains
/// back makes them cycle later, which a count of each grain's passes hides.
CycleMixing mixing_per_drop(const std::string& run_dir, double drop_per_cycle, int max_cycles);

/// The mean drop against time of a run, from its mixing.csv (t, drop), for
/// the drop at a pass's entry or exit.
struct DropClock {
  std::vector<double> t, drop;  ///< [tau], [d]: increasing t (a repeated last row is dropped)
  /// [d] Linear between rows; before the first row its drop, after the last its drop.
  double at(double time) const;
};
/// Throws InputError naming the run for a missing or malformed mixing.csv,
/// fewer than 2 rows, or t that does not increase.
DropClock read_drop_clock(const std::string& run_dir);

/// Learns, iterates and compares. Throws InputError for a run that is not
/// multipass, lacks its files, or has fewer than 100 complete passes.
MapComparison compare_map_with_dem(const MapComparisonDef& def);

/// The largest |M_map(n) - M_dem(n)| over n = first..last cycle both have
/// (NaN map entries skipped), and the largest divided by the DEM's standard
/// error there (the worst z-score). Pass first = start_cycle + 1: at K both
/// are the same by construction.
struct MapError {
  double max_abs = 0.0;  ///< [-]
  double max_z = 0.0;    ///< [-] in DEM standard errors
  double rms_z = 0.0;    ///< [-] root mean square of the z-scores over the cycles compared
  int cycles = 0;        ///< [-] cycles compared
};
MapError map_error(const std::vector<double>& M_map, const std::vector<double>& M_dem,
                   const std::vector<double>& M_dem_err, int first);

}  // namespace jamix::study
