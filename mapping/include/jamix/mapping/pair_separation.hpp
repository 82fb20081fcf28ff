#pragma once
// Finite-time exponents straight from the DEM: how fast two grains that
// re-enter the free surface at almost the same x and time drift apart over
// the following cycles, with no map learned in between.
//
// For a pair entering at x_a, x_b (delta_0 = |x_a - x_b|), delta_k is the
// distance of their exits after k further passes each, and
//   g_k = < ln(delta_k / delta_0) >   over pairs,
// so g_k / k is a finite-time exponent. Two limits bound what it can say:
//  - the noise floor: the DEM is not a deterministic map of x alone (depth,
//    y, neighbours and the orifice state all matter), so even delta_0 -> 0
//    gives delta_1 ~ sigma, the one-cycle spread. For delta_0 well below
//    sigma, g_1 ~ ln(sigma/delta_0) measures that noise, not stretching;
//  - saturation: delta_k cannot exceed the width; uncorrelated grains sit
//    at the mean distance of two independent exit points (about L/3 for
//    uniform ones).
// Both are measured and returned, so a number between them is read as such.
#include <cstddef>
#include <span>
#include <vector>

#include "jamix/mapping/samples.hpp"

namespace jamix::mapping {

struct PairSeparationOptions {
  double max_initial_separation = 1.0;   ///< [d] pairs re-enter closer than this in x
  double min_initial_separation = 1e-6;  ///< [d] and at least this far apart (ln 0 guard)
  double max_entry_time_gap = 2.0;       ///< [tau] and within this time of each other
  int cycles = 5;                        ///< [-] passes followed after the pairing

  /// Throws InputError naming the field: 0 < min < max, time gap > 0, cycles in [1, 1000].
  void validate() const;
};

struct PairSeparation {
  std::vector<double> mean_log_growth;  ///< [-] g_k for k = 1..cycles (entry k-1)
  std::vector<double> standard_error;   ///< [-] of g_k over pairs (pairs share no pass)
  std::vector<std::size_t> pairs;       ///< [-] pairs followed k passes
  double mean_initial_separation = 0.0;  ///< [d] <delta_0>
  /// [d] mean delta_1 of the closest fifth of the pairs (by delta_0): what one
  /// cycle makes of (almost) no initial separation.
  double noise_floor = 0.0;
  /// [d] mean |x_a - x_b| of exits of passes paired at random: the saturation level.
  double saturation = 0.0;
  std::size_t zero_separations = 0;  ///< [-] delta_k == 0 (left out of g_k)
};

/// Pairs passes that are not a grain's first (those began at the free
/// surface; `first[i]` marks the others) greedily by entry time, each pass in
/// at most one pair, and follows each pair's grains through their next
/// passes. `width` [d] is the silo width (for the saturation estimate's
/// range check only). Throws InputError when first.size() != passes.size().
PairSeparation pair_separation(std::span<const PassRecord> passes, const std::vector<bool>& first, double width,
                               const PairSeparationOptions& options = {});

}  // namespace jamix::mapping
