// State-conditioned maps and state-sequence statistics.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "jamix/dem/errors.hpp"
#include "jamix/mapping/state_maps.hpp"

using namespace jamix::mapping;

namespace {
// A chained orbit switched by a two-state Markov chain between the r = 4
// logistic (state 0) and the line x -> 0.5 x + 0.25 (state 6), which keep x in [0, 1].
std::vector<MapSample> switched_orbit(std::size_t n, std::uint64_t seed, const Eigen::MatrixXd& T) {
  const auto seq = markov_chain(T, 0, n, seed);
  std::vector<MapSample> s;
  double x = 0.1234;
  for (std::size_t k = 0; k < n; ++k) {
    const double y = seq[k] == 0 ? 4.0 * x * (1.0 - x) : 0.5 * x + 0.25;
    s.push_back({x, y, seq[k] == 0 ? 0u : 6u});
    x = y;
  }
  return s;
}

Eigen::MatrixXd two_state() {
  Eigen::MatrixXd T(2, 2);
  T << 0.9, 0.1, 0.3, 0.7;
  return T;
}
}  // namespace

TEST(StateStatistics, FrequenciesAndTransitionsOfAMarkovOrbit) {
  const std::size_t N = 40000;
  const auto s = switched_orbit(N, 4, two_state());
  const StateStatistics st = state_statistics(s);
  ASSERT_EQ(st.states, (std::vector<std::uint32_t>{0u, 6u}));
  EXPECT_EQ(st.links, N - 1);  // every consecutive pair is chained
  EXPECT_EQ(st.counts[0] + st.counts[1], N);
  // Stationary pi = (0.75, 0.25). The chain's lag-1 correlation rho = 1 -
  // 0.1 - 0.3 = 0.6 inflates the variance of a frequency by (1+rho)/(1-rho) = 4.
  const double se_pi = std::sqrt(0.75 * 0.25 / N * 4.0);
  EXPECT_NEAR(st.frequencies[0], 0.75, 4.0 * se_pi);
  // Each row is a binomial estimate from counts[a] links.
  for (int a = 0; a < 2; ++a) {
    EXPECT_NEAR(st.transitions.row(a).sum(), 1.0, 1e-12);
    for (int b = 0; b < 2; ++b) {
      const double p = two_state()(a, b);
      EXPECT_NEAR(st.transitions(a, b), p, 4.0 * std::sqrt(p * (1.0 - p) / st.counts[a])) << a << "->" << b;
    }
  }
}

TEST(StateStatistics, UnchainedSamplesGiveNoTransitions) {
  auto s = switched_orbit(2000, 5, two_state());
  std::mt19937_64 rng(1);
  std::shuffle(s.begin(), s.end(), rng);  // same pairs, orbit order destroyed
  const StateStatistics st = state_statistics(s);
  EXPECT_LT(st.links, 5u);  // a chance chain needs an exact x match
  EXPECT_NEAR(st.frequencies[0] + st.frequencies[1], 1.0, 1e-12);
  EXPECT_THROW(state_statistics({}), jamix::InputError);
}

TEST(StateMaps, OneMapPerStateRecoversEachMap) {
  const auto s = switched_orbit(8000, 6, two_state());
  const StateConditionedMaps m = learn_state_maps(s);
  ASSERT_EQ(m.maps.size(), 2u);
  // Noise-free: local quadratic is exact for both the quadratic and the line
  // (round-off 1e-8).
  for (double x : {0.2, 0.6}) {
    EXPECT_NEAR(m.maps[0].value(x), 4.0 * x * (1.0 - x), 1e-8);
    EXPECT_NEAR(m.maps[0].derivative(x), 4.0 - 8.0 * x, 1e-8);
  }
  // The line's samples only cover where the orbit was before a state-6 cycle;
  // check inside that range.
  const double mid = 0.5 * (m.maps[1].x_min() + m.maps[1].x_max());
  EXPECT_NEAR(m.maps[1].derivative(mid), 0.5, 1e-8);
  const auto kernels = learn_state_kernels(s, KernelOptions{20, 1.0});
  ASSERT_EQ(kernels.size(), 2u);
  EXPECT_EQ(kernels[0].column_samples.size(), 20u);
}

TEST(StateMaps, TooFewSamplesInAStateNamesIt) {
  auto s = switched_orbit(500, 7, two_state());
  s[10].state = 9;  // a state seen once
  try {
    learn_state_maps(s);
    FAIL() << "a one-sample state cannot be fitted";
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("state 9"), std::string::npos) << e.what();
  }
}

TEST(MarkovChain, DeterministicValidatedAndSimulatedFromStatistics) {
  const auto a = markov_chain(two_state(), 1, 1000, 3), b = markov_chain(two_state(), 1, 1000, 3);
  EXPECT_EQ(a, b);
  EXPECT_EQ(a[0], 1);
  EXPECT_NE(a, markov_chain(two_state(), 1, 1000, 4));
  Eigen::MatrixXd bad = two_state();
  bad(0, 0) = 0.8;  // row sums to 0.9
  EXPECT_THROW(markov_chain(bad, 0, 10, 1), jamix::InputError);
  EXPECT_THROW(markov_chain(two_state(), 2, 10, 1), jamix::InputError);

  const StateStatistics st = state_statistics(switched_orbit(20000, 8, two_state()));
  const auto seq = simulate_states(st, 20000, 6u, 11);
  EXPECT_EQ(seq[0], 6u);
  std::size_t zeros = 0;
  for (auto v : seq) zeros += v == 0u;
  // Simulated chain from the estimated transitions: stationary share ~0.75,
  // se sqrt(0.75 0.25 4 / 2e4) = 0.006 for each of the two chains; 4 se of the difference.
  EXPECT_NEAR(static_cast<double>(zeros) / seq.size(), st.frequencies[0], 4.0 * 0.006 * std::sqrt(2.0));
  EXPECT_THROW(simulate_states(st, 10, 3u, 1), jamix::InputError);  // unknown initial state
}

// The state kernels with the pooled kernel's columns where a state saw too
// few samples: exact on hand-made samples over 4 cells of [0, 4].
TEST(StateKernels, RarelySeenColumnsAreThePooledKernels) {
  std::vector<MapSample> s;
  for (int j = 0; j < 4; ++j)
    for (int k = 0; k < 12; ++k) s.push_back({j + 0.5, std::fmod(j + 1.5, 4.0), 0u});  // state 0: cell j -> j + 1
  for (int k = 0; k < 12; ++k) s.push_back({0.5, 0.5, 1u});                            // state 1: cell 0 stays, 12 samples
  for (int k = 0; k < 3; ++k) s.push_back({2.5, 0.5, 1u});                             // ... cell 2 -> 0, only 3
  const KernelOptions options{4, 4.0};
  const TransferKernel pooled = learn_kernel(s, options);
  std::size_t replaced = 0;
  const auto k = learn_state_kernels_with_fallback(s, options, pooled, 10, &replaced);
  ASSERT_EQ(k.size(), 2u);
  EXPECT_EQ(replaced, 3u);  // state 1's cells 1, 2 (3 < 10 samples) and 3
  EXPECT_DOUBLE_EQ(k[1].P(0, 0), 1.0);               // its own column: 12 samples
  for (int j = 1; j < 4; ++j)
    for (int i = 0; i < 4; ++i) EXPECT_DOUBLE_EQ(k[1].P(i, j), pooled.P(i, j)) << i << "," << j;
  EXPECT_DOUBLE_EQ(pooled.P(0, 2), 3.0 / 15.0);      // the pooled column 2 holds state 1's three samples too
  for (int j = 0; j < 4; ++j) EXPECT_DOUBLE_EQ(k[0].P((j + 1) % 4, j), 1.0);  // state 0: every column its own
  // Must fail: without the fallback state 1's cell 2 is its 3 samples alone, not the pooled column.
  const auto own = learn_state_kernels(s, options);
  EXPECT_NE(own[1].P(0, 2), k[1].P(0, 2));
  // A pooled kernel of another grid is refused by name.
  EXPECT_THROW(learn_state_kernels_with_fallback(s, {5, 4.0}, pooled, 10), jamix::InputError);
}
