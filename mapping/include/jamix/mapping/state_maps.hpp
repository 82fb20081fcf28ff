#pragma once
// State-conditioned maps: one map per distinct jam/valve state, and the
// statistics of the state sequence.
//
// The state of a cycle (PassRecord::state, a bitmask of jammed or closed
// orifices) selects which map moves the grain. Frequencies count samples;
// transitions count consecutive samples k -> k+1 only where they are chained
// (samples[k+1].x == samples[k].x_next), i.e. along orbits.
#include <Eigen/Dense>
#include <cstdint>
#include <span>
#include <vector>

#include "jamix/mapping/kernel.hpp"
#include "jamix/mapping/samples.hpp"
#include "jamix/mapping/smooth_map.hpp"

namespace jamix::mapping {

struct StateStatistics {
  std::vector<std::uint32_t> states;     ///< distinct state values, ascending
  std::vector<std::size_t> counts;       ///< [-] samples per state
  std::vector<double> frequencies;       ///< [-] counts / total
  Eigen::MatrixXd transition_counts;     ///< [-] (a, b): chained links from states[a] to states[b]
  /// [-] row-stochastic estimate P(next = b | now = a); a row with no links is all zero.
  Eigen::MatrixXd transitions;
  std::size_t links = 0;                 ///< [-] chained consecutive pairs (0: samples are no orbit)

  /// Index of `state` in `states`, or -1.
  int index_of(std::uint32_t state) const;
};

/// Throws InputError for an empty sample set.
StateStatistics state_statistics(std::span<const MapSample> samples);

struct StateConditionedMaps {
  StateStatistics statistics;
  std::vector<SmoothMap> maps;  ///< maps[a] learned from the samples with state statistics.states[a]
};

/// One smooth map per distinct state. Throws InputError (naming the state)
/// when a state has too few samples to fit.
StateConditionedMaps learn_state_maps(std::span<const MapSample> samples, const LocalRegressionOptions& options = {});

/// One kernel per distinct state (same order as state_statistics(samples).states).
std::vector<TransferKernel> learn_state_kernels(std::span<const MapSample> samples, const KernelOptions& options);

/// One kernel per distinct state, as learn_state_kernels, except that a
/// column with fewer than `min_column_samples` samples of its state is the
/// `pooled` kernel's column (with its errors and sample count): where a state
/// was seen too rarely to learn its move, grains move as in all states
/// together rather than not at all (an empty column is the identity).
/// `pooled` must have options' cells and width. `replaced_columns`, when
/// given, receives how many columns were taken from it, over all states.
std::vector<TransferKernel> learn_state_kernels_with_fallback(std::span<const MapSample> samples,
                                                              const KernelOptions& options,
                                                              const TransferKernel& pooled,
                                                              std::size_t min_column_samples,
                                                              std::size_t* replaced_columns = nullptr);

/// A Markov chain of state indices: starts at `initial`, then index b follows
/// a with probability transitions(a, b) (rows must sum to 1). Deterministic
/// given the seed.
std::vector<int> markov_chain(const Eigen::MatrixXd& transitions, int initial, std::size_t length, std::uint64_t seed);

/// A state sequence of `cycles` values drawn from the statistics: a Markov
/// chain on `transitions` when every row has links, otherwise independent
/// draws from `frequencies`; starts from `initial` (must be a known state).
/// Deterministic given the seed.
std::vector<std::uint32_t> simulate_states(const StateStatistics& statistics, std::size_t cycles,
                                           std::uint32_t initial, std::uint64_t seed);

}  // namespace jamix::mapping
