// Local polynomial fit of the mean map: values, slopes, spread, bandwidth, jumps.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "jamix/dem/errors.hpp"
#include "jamix/mapping/smooth_map.hpp"

using namespace jamix::mapping;

namespace {
template <class F>
std::vector<MapSample> uniform_samples(F f, int n, double noise, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<MapSample> s;
  for (int k = 0; k < n; ++k) {
    const double x = u(rng);
    s.push_back({x, f(x) + noise * g(rng), 0});
  }
  return s;
}
}  // namespace

TEST(SmoothMap, ReproducesAQuadraticExactly) {
  // Local quadratic regression is exact for a quadratic at any bandwidth:
  // only round-off (1e-9 on O(1) values) remains, at interior and edge points.
  const auto f = [](double x) { return 0.2 + 0.5 * x - 0.7 * x * x; };
  const auto s = uniform_samples(f, 2000, 0.0, 1);
  for (double h : {0.0, 0.05}) {  // 0: cross-validated
    LocalRegressionOptions o;
    o.bandwidth = h;
    const SmoothMap m = SmoothMap::fit(s, o);
    for (double x : {0.001, 0.1, 0.5, 0.93, 0.999}) {
      const LocalFit fit = m.evaluate(x);
      EXPECT_NEAR(fit.value, f(x), 1e-9) << "x = " << x;
      EXPECT_NEAR(fit.slope, 0.5 - 1.4 * x, 1e-9) << "x = " << x;
      EXPECT_EQ(fit.degree, 2);
    }
    EXPECT_LT(m.spread(0.5), 1e-7);  // no noise
  }
}

TEST(SmoothMap, NoisyLineSlopeAndSpread) {
  const double sigma = 0.02;
  const auto s = uniform_samples([](double x) { return 0.3 + 0.5 * x; }, 5000, sigma, 2);
  const SmoothMap m = SmoothMap::fit(s);
  for (double x : {0.2, 0.5, 0.8}) {
    const LocalFit f = m.evaluate(x);
    ASSERT_TRUE(f.has_slope());
    EXPECT_GT(f.slope_stderr, 0.0);
    EXPECT_NEAR(f.slope, 0.5, 4.0 * f.slope_stderr) << "x = " << x;
    // sigma^2 is a local mean of ~1000+ squared residuals (relative sd of
    // sigma ~ sqrt(1/(2 n)) < 2.5 %): 10 % is 4 of those.
    EXPECT_NEAR(m.spread(x), sigma, 0.1 * sigma) << "x = " << x;
  }
  EXPECT_TRUE(m.jumps().empty());
}

TEST(SmoothMap, SlopeErrorCoversTheTruthForACurvedMap) {
  // F = 0.5 + 0.4 sin(2 pi x), noise 0.01: CV balances bias and noise; the
  // slope at three points lies within 4 standard errors plus the smoothing
  // bias bound |F'''| h^2 / 6 (|F'''| <= 0.4 (2 pi)^3).
  const auto f = [](double x) { return 0.5 + 0.4 * std::sin(2.0 * M_PI * x); };
  const auto s = uniform_samples(f, 5000, 0.01, 3);
  const SmoothMap m = SmoothMap::fit(s);
  const double h = m.bandwidth();
  for (double x : {0.2, 0.45, 0.7}) {
    const LocalFit fit = m.evaluate(x);
    const double exact = 0.8 * M_PI * std::cos(2.0 * M_PI * x);
    EXPECT_NEAR(fit.slope, exact, 4.0 * fit.slope_stderr + 0.4 * std::pow(2.0 * M_PI, 3) * h * h / 6.0)
        << "x = " << x << ", h = " << h;
  }
}

TEST(SmoothMap, BandwidthGrowsWithNoise) {
  // Noise-free samples: CV takes the smallest h tried (the fit only loses by
  // smoothing). With noise the optimum moves out (for local quadratic the
  // MSE-optimal h scales like sigma^(2/9)); CV's own noise on a 16-point grid
  // (steps of x1.4) can tie neighbouring noise levels, hence <= for those.
  const auto f = [](double x) { return 0.5 + 0.4 * std::sin(2.0 * M_PI * x); };
  const SmoothMap m0 = SmoothMap::fit(uniform_samples(f, 4000, 0.0, 4));
  const double h1 = SmoothMap::fit(uniform_samples(f, 4000, 0.002, 4)).bandwidth();
  const double h2 = SmoothMap::fit(uniform_samples(f, 4000, 0.1, 4)).bandwidth();
  EXPECT_TRUE(m0.bandwidth_at_grid_floor());
  EXPECT_LT(m0.bandwidth() * 10.0, h1);
  EXPECT_LE(h1, h2);
}

TEST(SmoothMap, FindsTheCutsOfACutAndShuffleMap) {
  // A = [0, 1/4) -> +3/4, B = [1/4, 5/8) -> +1/8, C = [5/8, 1) -> -5/8.
  const auto f = [](double x) { return x < 0.25 ? x + 0.75 : (x < 0.625 ? x + 0.125 : x - 0.625); };
  const auto s = uniform_samples(f, 4000, 0.0, 5);
  const SmoothMap m = SmoothMap::fit(s);
  ASSERT_EQ(m.jumps().size(), 2u);
  // Located within the gap between neighbouring samples (< 0.005 for 4000 uniform samples w.h.p.).
  EXPECT_NEAR(m.jumps()[0].x, 0.25, 0.005);
  EXPECT_NEAR(m.jumps()[0].step, 0.375 - 1.0, 0.01);
  EXPECT_NEAR(m.jumps()[1].x, 0.625, 0.005);
  EXPECT_NEAR(m.jumps()[1].step, 0.0 - 0.75, 0.01);
  // Windows stop at the cuts: slope 1 right up to them.
  for (double x : {0.24, 0.26, 0.62, 0.63}) EXPECT_NEAR(m.derivative(x), 1.0, 1e-9) << "x = " << x;
  EXPECT_FALSE(m.looks_multivalued());
}

TEST(SmoothMap, NoFalseJumpsForSmoothNoisyMapsOrOutliers) {
  const auto logistic = [](double x) { return 4.0 * x * (1.0 - x); };
  EXPECT_TRUE(SmoothMap::fit(uniform_samples(logistic, 5000, 0.0, 6)).jumps().empty());
  EXPECT_TRUE(SmoothMap::fit(uniform_samples(logistic, 5000, 0.01, 7)).jumps().empty());
  // One sample 0.5 off a noisy line is an outlier, not a cut.
  auto s = uniform_samples([](double x) { return 0.3 + 0.5 * x; }, 5000, 0.02, 8);
  s[100].x_next += 0.5;
  EXPECT_TRUE(SmoothMap::fit(s).jumps().empty());
}

TEST(SmoothMap, RejectsBadInput) {
  EXPECT_THROW(SmoothMap::fit(std::vector<MapSample>(3, MapSample{0.1, 0.2, 0})), jamix::InputError);
  std::vector<MapSample> same(50, MapSample{0.4, 0.2, 0});
  EXPECT_THROW(SmoothMap::fit(same), jamix::InputError);
  auto s = uniform_samples([](double x) { return x; }, 100, 0.0, 9);
  s[3].x_next = std::numeric_limits<double>::quiet_NaN();
  EXPECT_THROW(SmoothMap::fit(s), jamix::InputError);
  LocalRegressionOptions o;
  o.degree = 3;
  EXPECT_THROW(o.validate(), jamix::InputError);
  o = {};
  o.bandwidth = -1.0;
  EXPECT_THROW(o.validate(), jamix::InputError);
  o = {};
  o.jump_factor = 1.0;
  EXPECT_THROW(o.validate(), jamix::InputError);
}

TEST(SmoothMap, TabulatedMapInterpolatesTheFit) {
  const auto f = [](double x) { return 0.2 + 0.5 * x - 0.7 * x * x; };
  const SmoothMap m = SmoothMap::fit(uniform_samples(f, 2000, 0.0, 10));
  const TabulatedMap t = TabulatedMap::from(m, 0.0, 1.0, 101);
  EXPECT_NEAR(t.value_at(0.3), m.value(0.3), 1e-12);  // a node
  // Linear interpolation of a quadratic between nodes 0.01 apart: error <= |F''| dx^2 / 8 = 1.4e-4 / 8.
  EXPECT_NEAR(t.value_at(0.305), f(0.305), 1.4 * 1e-4 / 8.0 + 1e-9);
  EXPECT_NEAR(t.slope_at(0.5), 0.5 - 1.4 * 0.5, 1e-9);
  EXPECT_EQ(t.value_at(-1.0), t.value.front());  // clamped outside
  EXPECT_THROW(TabulatedMap::from(m, 1.0, 0.0, 11), jamix::InputError);
}
