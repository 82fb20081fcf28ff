#pragma once
// The DEM against its learned map: learn the per-cycle map from a multipass
// run's pass records (optionally only from each grain's first cycles),
// iterate it, and set the predicted M per cycle beside the DEM's own, with
// the error, the cost of each, the spectrum, the Lyapunov estimate and the
// grain-pair finite-time exponents. `jamix map learn` prints and writes this.
#include <cstdint>
#include <string>
#include <vector>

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

  /// Throws InputError naming the field: cells in [4, 2000], cycles in [1, 100000], learn_passes >= 0, tracers >= 100,
  /// bootstrap 0 or in [2, 10000].
  void validate() const;
};

struct MapComparison {
  std::size_t samples = 0;   ///< [-] passes the map was learned from
  std::string learned_from;  ///< which passes, in words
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
  std::vector<std::string> warnings;

  double dem_wall_s = 0.0;        ///< [s] the run's discharge wall time
  double dem_cycles = 0.0;        ///< [-] passes per grain the run made (mean)
  double map_learn_s = 0.0;       ///< [s] learning kernel, smooth map, spectrum and exponents
  double map_iterate_s = 0.0;     ///< [s] iterating both map forms for `cycles`
};

/// M after each grain's n-th pass, n = 0..max_cycles, from a finished
/// multipass run's pass records alone (the DEM side of compare_map_with_dem,
/// with the same boxes, grains and stopping rule as MapComparison::M_dem).
/// Every model that writes passes.csv (DEM, kinematic) is measured by it.
struct CycleMixing {
  std::vector<double> M, M_err;     ///< [-] M(n) and its binomial standard error
  std::vector<std::size_t> grains;  ///< [-] grains that have made n passes
};
CycleMixing mixing_per_cycle(const std::string& run_dir, int max_cycles);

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
