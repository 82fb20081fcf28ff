// Finite-time exponents from grain pairs (mapping/pair_separation.hpp) on
// synthetic pass records whose per-cycle map is known exactly.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "jamix/dem/errors.hpp"
#include "jamix/mapping/pair_separation.hpp"

using namespace jamix::mapping;

namespace {

constexpr double kWidth = 60.0;  // [d]

// Two grains per starting point x0 (x0 and x0 + d0), both entering at time
// t, each then making `cycles` passes under x' = F(x) + noise, re-entering
// where it left; one first pass (inside the fill) precedes each grain's
// surface passes, as in a real run.
struct Synthetic {
  std::vector<PassRecord> passes;
  std::vector<bool> first;
  std::int64_t next_id = 0;

  template <class F>
  void add_grain(double x0, double t0, int cycles, F&& map, double noise, std::mt19937_64& rng) {
    std::normal_distribution<double> n(0.0, 1.0);
    const std::int64_t id = next_id++;
    passes.push_back({id, 0, 0.0, x0, t0 - 5.0, t0, 0});  // first pass: ends where the surface passes begin
    first.push_back(true);
    double x = x0, t = t0;
    for (int k = 0; k < cycles; ++k) {
      const double y = map(x) + noise * n(rng);
      passes.push_back({id, 0, x, y, t, t + 10.0, 0});
      first.push_back(false);
      x = y, t += 10.0;
    }
  }
};

}  // namespace

// A linear stretch about the centre, x' = c + s (x - c): each pair's
// separation grows by exactly s per cycle, so g_k = k ln s.
TEST(PairSeparation, LinearStretchGivesKLnS) {
  const double s = 1.5, c = 0.5 * kWidth;
  auto F = [&](double x) { return c + s * (x - c); };
  Synthetic syn;
  std::mt19937_64 rng(1);
  for (int p = 0; p < 200; ++p) {
    const double x0 = c + 0.01 * (p - 100), t0 = 100.0 * p;  // pairs far apart in time: never mixed up
    syn.add_grain(x0, t0, 4, F, 0.0, rng);
    syn.add_grain(x0 + 1e-3, t0 + 0.1, 4, F, 0.0, rng);
  }
  PairSeparationOptions opt;
  opt.cycles = 4;
  const PairSeparation r = pair_separation(syn.passes, syn.first, kWidth, opt);
  ASSERT_EQ(r.mean_log_growth.size(), 4u);
  for (int k = 1; k <= 4; ++k) {
    // Every later surface pass pairs again (the grains are still within 1 d):
    // a pair formed at a grain's o-th surface pass is followed 5 - o cycles.
    EXPECT_EQ(r.pairs[k - 1], 200u * (5 - k)) << k;
    // Exact up to rounding of x near c (1e-3 differences of numbers ~30: ~1e-11 relative).
    EXPECT_NEAR(r.mean_log_growth[k - 1], k * std::log(s), 1e-8) << k;
  }
  // <d0> over the 800 pairs: 1e-3 (1 + s + s^2 + s^3) / 4.
  EXPECT_NEAR(r.mean_initial_separation, 1e-3 * (1 + s + s * s + s * s * s) / 4, 1e-9);
}

// Pure noise and no stretch (F = identity plus N(0, sigma^2) per cycle):
// for d0 << sigma the separation after one cycle is |N(0, 2 sigma^2)|, mean
// 2 sigma / sqrt(pi): the noise floor. Separations of unrelated uniform exits
// average L/3: the saturation.
TEST(PairSeparation, NoiseFloorAndSaturationAreTheKnownMeans) {
  const double sigma = 0.3;
  Synthetic syn;
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(5.0, kWidth - 5.0);
  for (int p = 0; p < 4000; ++p) {
    const double x0 = u(rng), t0 = 100.0 * p;
    syn.add_grain(x0, t0, 1, [](double x) { return x; }, sigma, rng);
    syn.add_grain(x0 + 1e-4, t0 + 0.1, 1, [](double x) { return x; }, sigma, rng);
  }
  const PairSeparation r = pair_separation(syn.passes, syn.first, kWidth, {});
  const double floor = 2.0 * sigma / std::sqrt(M_PI);
  // Mean of |N(0, 2 sigma^2)| over the closest fifth (800 pairs): sd of the mean
  // = sqrt(2 sigma^2 (1 - 2/pi)) / sqrt(800) = 0.0090; 4 sd.
  EXPECT_NEAR(r.noise_floor, floor, 0.036);
  // g_1 = <ln(|N| / 1e-4)>: far above zero, i.e. the pairs "separate" with no stretching at all.
  EXPECT_GT(r.mean_log_growth[0], std::log(floor / 1e-4) - 1.0);
  // Exits uniform on [5, 55] (plus the small noise): mean distance 50/3; the
  // mean of 4000 |U1 - U2| has sd (50/sqrt(18))/sqrt(4000) = 0.19; 4 sd.
  EXPECT_NEAR(r.saturation, 50.0 / 3.0, 0.75);
}

// Pairs are formed only within the time gap, only between different grains,
// each pass at most once, and identical positions are left out (ln 0).
TEST(PairSeparation, PairingRules) {
  Synthetic syn;
  std::mt19937_64 rng(3);
  auto id = [](double x) { return x; };
  syn.add_grain(10.0, 0.0, 2, id, 0.0, rng);
  syn.add_grain(10.0, 0.5, 2, id, 0.0, rng);    // same x as grain 0: below min_initial_separation
  syn.add_grain(10.2, 50.0, 2, id, 0.0, rng);   // grain 2
  syn.add_grain(10.3, 55.0, 2, id, 0.0, rng);   // 5 tau after grain 2: outside the 2 tau gap
  syn.add_grain(10.25, 51.0, 2, id, 0.0, rng);  // grain 4: 0.05 d from grain 2
  syn.add_grain(10.21, 51.5, 2, id, 0.0, rng);  // grain 5: 0.01 d from grain 2, so grain 2 takes it
  const PairSeparation r = pair_separation(syn.passes, syn.first, kWidth, {});
  // Grain 2 pairs with grain 5 at both of its surface passes (t = 50 and 60);
  // grain 4 is left without a partner (grain 5 is taken, grain 3 too late).
  EXPECT_EQ(r.pairs[0], 2u);
  EXPECT_NEAR(r.mean_initial_separation, 0.01, 1e-12);
  EXPECT_NEAR(r.mean_log_growth[0], 0.0, 1e-9);  // identity map: no growth
  EXPECT_THROW(pair_separation(syn.passes, std::vector<bool>(3), kWidth, {}), jamix::InputError);
  PairSeparationOptions bad;
  bad.max_initial_separation = 0.0;
  EXPECT_THROW(pair_separation(syn.passes, syn.first, kWidth, bad), jamix::InputError);
}
