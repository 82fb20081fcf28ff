#include "jamix/mapping/state_maps.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "jamix/dem/errors.hpp"

namespace jamix::mapping {

int StateStatistics::index_of(std::uint32_t state) const {
  const auto it = std::lower_bound(states.begin(), states.end(), state);
  return it != states.end() && *it == state ? static_cast<int>(it - states.begin()) : -1;
}

StateStatistics state_statistics(std::span<const MapSample> samples) {
  if (samples.empty()) throw InputError("state statistics: no samples");
  StateStatistics st;
  for (const auto& s : samples) st.states.push_back(s.state);
  std::sort(st.states.begin(), st.states.end());
  st.states.erase(std::unique(st.states.begin(), st.states.end()), st.states.end());
  const int m = static_cast<int>(st.states.size());
  st.counts.assign(m, 0);
  st.transition_counts = Eigen::MatrixXd::Zero(m, m);
  for (std::size_t k = 0; k < samples.size(); ++k) {
    const int a = st.index_of(samples[k].state);
    ++st.counts[a];
    if (k + 1 < samples.size() && is_chained(samples[k], samples[k + 1])) {
      st.transition_counts(a, st.index_of(samples[k + 1].state)) += 1.0;
      ++st.links;
    }
  }
  st.frequencies.resize(m);
  for (int a = 0; a < m; ++a) st.frequencies[a] = static_cast<double>(st.counts[a]) / samples.size();
  st.transitions = Eigen::MatrixXd::Zero(m, m);
  for (int a = 0; a < m; ++a) {
    const double row = st.transition_counts.row(a).sum();
    if (row > 0.0) st.transitions.row(a) = st.transition_counts.row(a) / row;
  }
  return st;
}

namespace {
std::vector<MapSample> samples_of_state(std::span<const MapSample> samples, std::uint32_t state) {
  std::vector<MapSample> out;
  for (const auto& s : samples)
    if (s.state == state) out.push_back(s);
  return out;
}
}  // namespace

StateConditionedMaps learn_state_maps(std::span<const MapSample> samples, const LocalRegressionOptions& options) {
  StateConditionedMaps out;
  out.statistics = state_statistics(samples);
  for (std::uint32_t state : out.statistics.states) {
    const auto mine = samples_of_state(samples, state);
    try {
      out.maps.push_back(SmoothMap::fit(mine, options));
    } catch (const InputError& e) {
      throw InputError(fmt::format("state {} ({} samples): {}", state, mine.size(), e.what()));
    }
  }
  return out;
}

std::vector<TransferKernel> learn_state_kernels(std::span<const MapSample> samples, const KernelOptions& options) {
  const StateStatistics st = state_statistics(samples);
  std::vector<TransferKernel> out;
  for (std::uint32_t state : st.states) out.push_back(learn_kernel(samples_of_state(samples, state), options));
  return out;
}

std::vector<TransferKernel> learn_state_kernels_with_fallback(std::span<const MapSample> samples,
                                                              const KernelOptions& options,
                                                              const TransferKernel& pooled,
                                                              std::size_t min_column_samples,
                                                              std::size_t* replaced_columns) {
  options.validate();
  if (pooled.cells != options.cells || pooled.width != options.width)
    throw InputError(fmt::format("state kernels: the pooled kernel has {} cells over {} d; need {} over {} d",
                                 pooled.cells, pooled.width, options.cells, options.width));
  std::vector<TransferKernel> out = learn_state_kernels(samples, options);
  std::size_t replaced = 0;
  for (TransferKernel& k : out)
    for (int j = 0; j < k.cells; ++j) {
      if (k.column_samples[j] >= min_column_samples) continue;
      k.P.col(j) = pooled.P.col(j);
      k.P_stderr.col(j) = pooled.P_stderr.col(j);
      k.column_samples[j] = pooled.column_samples[j];
      k.empty_column[j] = pooled.empty_column[j];
      ++replaced;
    }
  if (replaced_columns) *replaced_columns = replaced;
  return out;
}

std::vector<int> markov_chain(const Eigen::MatrixXd& transitions, int initial, std::size_t length, std::uint64_t seed) {
  const int m = static_cast<int>(transitions.rows());
  if (m == 0 || transitions.cols() != m)
    throw InputError(fmt::format("markov_chain: transition matrix is {} x {}; need square, non-empty", transitions.rows(),
                                 transitions.cols()));
  for (int a = 0; a < m; ++a) {
    if ((transitions.row(a).array() < 0.0).any() || std::abs(transitions.row(a).sum() - 1.0) > 1e-9)
      throw InputError(fmt::format("markov_chain: row {} of the transition matrix sums to {} or has a negative entry; "
                                   "need a row-stochastic matrix",
                                   a, transitions.row(a).sum()));
  }
  if (initial < 0 || initial >= m)
    throw InputError(fmt::format("markov_chain: initial state index {}; need 0..{}", initial, m - 1));
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  std::vector<int> out;
  out.reserve(length);
  int current = initial;
  for (std::size_t n = 0; n < length; ++n) {
    out.push_back(current);
    const double u = uniform(rng);
    double cumulative = 0.0;
    int next = m - 1;
    for (int b = 0; b < m; ++b) {
      cumulative += transitions(current, b);
      if (u < cumulative) {
        next = b;
        break;
      }
    }
    current = next;
  }
  return out;
}

std::vector<std::uint32_t> simulate_states(const StateStatistics& statistics, std::size_t cycles,
                                           std::uint32_t initial, std::uint64_t seed) {
  int current = statistics.index_of(initial);
  if (current < 0) throw InputError(fmt::format("simulate_states: initial state {} never occurs in the samples", initial));
  const int m = static_cast<int>(statistics.states.size());
  bool markov = statistics.links > 0;
  for (int a = 0; a < m && markov; ++a) markov = statistics.transitions.row(a).sum() > 0.0;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uniform(0.0, 1.0);
  auto draw = [&](auto&& probability) {
    const double u = uniform(rng);
    double cumulative = 0.0;
    for (int b = 0; b < m; ++b) {
      cumulative += probability(b);
      if (u < cumulative) return b;
    }
    return m - 1;
  };
  std::vector<std::uint32_t> out;
  out.reserve(cycles);
  for (std::size_t n = 0; n < cycles; ++n) {
    out.push_back(statistics.states[current]);
    current = markov ? draw([&](int b) { return statistics.transitions(current, b); })
                     : draw([&](int b) { return statistics.frequencies[b]; });
  }
  return out;
}

}  // namespace jamix::mapping
