// Lyapunov exponents against exact values (literature notes, "Mixing maps and chaos").
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "jamix/dem/errors.hpp"
#include "jamix/mapping/lyapunov.hpp"
#include "jamix/mapping/state_maps.hpp"

using namespace jamix::mapping;

namespace {
const double kLn2 = std::log(2.0);

Map1D logistic(double r) {
  return {[r](double x) { return r * x * (1.0 - x); }, [r](double x) { return r * (1.0 - 2.0 * x); }, 0.0, 1.0};
}
Map1D tent(double A) {
  return {[A](double x) { return A * std::min(x, 1.0 - x); }, [A](double x) { return x < 0.5 ? A : -A; }, 0.0, 1.0};
}
Map1D skew_tent(double a) {
  return {[a](double x) { return x < a ? x / a : (1.0 - x) / (1.0 - a); },
          [a](double x) { return x < a ? 1.0 / a : -1.0 / (1.0 - a); }, 0.0, 1.0};
}
Map1D doubling() {
  return {[](double x) { return x < 0.5 ? 2.0 * x : 2.0 * x - 1.0; }, [](double) { return 2.0; }, 0.0, 1.0};
}
// Chebyshev cubic x -> x (3 - 4x)^2: conjugate to theta -> 3 theta mod 1 by
// x = sin^2(pi theta), as the r = 4 logistic is to theta -> 2 theta.
Map1D chebyshev3() {
  return {[](double x) { return x * (3.0 - 4.0 * x) * (3.0 - 4.0 * x); },
          [](double x) { return 48.0 * x * x - 48.0 * x + 9.0; }, 0.0, 1.0};
}
double skew_tent_exponent(double a) { return -a * std::log(a) - (1.0 - a) * std::log(1.0 - a); }

OrbitOptions orbit(std::size_t steps, double kick = 0.0) {
  OrbitOptions o;
  o.steps = steps;
  o.kick = kick;
  return o;
}

bool mentions(const std::vector<std::string>& lines, const std::string& word) {
  for (const auto& l : lines)
    if (l.find(word) != std::string::npos) return true;
  return false;
}

// Orbit samples (x_k, F(x_k) + noise): x on the exact orbit, the observation
// of the image noisy.
std::vector<MapSample> orbit_samples(const Map1D& m, double x0, std::size_t n, double noise, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<MapSample> s;
  double x = x0;
  for (std::size_t k = 0; k < n; ++k) {
    const double y = m.value(x);
    s.push_back({x, y + noise * g(rng), 0});
    x = y;
  }
  return s;
}
}  // namespace

// ---- deterministic 1D maps along an orbit ---------------------------------

TEST(LyapunovOrbit, LogisticR4IsLn2) {
  const LyapunovResult r = lyapunov_orbit(logistic(4.0), 0.1234, orbit(1000000));
  ASSERT_TRUE(r.valid) << (r.diagnostics.empty() ? "" : r.diagnostics[0]);
  EXPECT_TRUE(r.halves_agree);
  EXPECT_EQ(r.samples, 1000000u);
  // ln|F'(x_k)| = ln 2 + c(theta_{k+1}) - c(theta_k), c = ln|h'|, by the
  // conjugacy x = h(theta) = sin^2(pi theta) to the doubling map: the sum
  // telescopes, so the batch means are very tight (~1e-5). The two end terms
  // add |c| <= 10 each (except within e^-10 of theta = 0, 1/2) over n = 1e6:
  // bias bound 2e-5.
  EXPECT_NEAR(r.lambda, kLn2, 4.0 * r.standard_error + 2e-5);
  // A tiny per-step kick (1e-12) keeps rounding from locking the orbit onto a
  // cycle; it moves lambda by O(1e-12).
  const LyapunovResult k = lyapunov_orbit(logistic(4.0), 0.1234, orbit(1000000, 1e-12));
  ASSERT_TRUE(k.valid);
  EXPECT_NEAR(k.lambda, kLn2, 4.0 * k.standard_error + 2e-5);
}

TEST(LyapunovOrbit, ZeroDerivativeAndCollapseAreFlaggedNotAveraged) {
  // x0 = 1/2: F'(x0) = 0 (ln 0), then 1/2 -> 1 -> 0, and 0 is a fixed point
  // with F'(0) = 4: repelling, reached only because 1/2 is exact in binary.
  OrbitOptions o = orbit(1000);
  o.transient = 0;
  const LyapunovResult r = lyapunov_orbit(logistic(4.0), 0.5, o);
  EXPECT_FALSE(r.valid);
  EXPECT_TRUE(std::isnan(r.lambda));
  EXPECT_EQ(r.zero_derivative_hits, 1u);
  EXPECT_EQ(r.cycle_period, 1u);
  EXPECT_NEAR(r.cycle_exponent, std::log(4.0), 1e-12);
  EXPECT_TRUE(mentions(r.diagnostics, "collapsed"));
}

TEST(LyapunovOrbit, SuperstableFixedPointIsMinusInfinity) {
  // r = 2: the fixed point 1/2 has F'(1/2) = 0, so lambda = -infinity.
  const LyapunovResult r = lyapunov_orbit(logistic(2.0), 0.1, orbit(10000));
  ASSERT_TRUE(r.valid);
  EXPECT_EQ(r.lambda, -std::numeric_limits<double>::infinity());
  EXPECT_TRUE(mentions(r.diagnostics, "superstable"));
}

TEST(LyapunovOrbit, TentSlopeAIsLnA) {
  // |F'| = A everywhere, so every term is ln A: exact up to summation round-off.
  for (double A : {1.3, 1.7, 1.95}) {
    const LyapunovResult r = lyapunov_orbit(tent(A), 0.1234, orbit(200000));
    ASSERT_TRUE(r.valid) << "A = " << A << ": " << (r.diagnostics.empty() ? "" : r.diagnostics[0]);
    EXPECT_NEAR(r.lambda, std::log(A), 1e-12) << "A = " << A;
  }
}

TEST(LyapunovOrbit, SlopeTwoTentAndDoublingCollapseInDoublePrecision) {
  // Each step shifts the binary expansion by one bit, so after ~53 steps x is
  // exactly 0, a repelling fixed point (F'(0) = 2): the guard must refuse to
  // report a number.
  for (const Map1D& m : {tent(2.0), doubling()}) {
    const LyapunovResult r = lyapunov_orbit(m, 0.1234, orbit(100000));
    EXPECT_FALSE(r.valid);
    EXPECT_TRUE(std::isnan(r.lambda));
    EXPECT_EQ(r.cycle_period, 1u);
    EXPECT_TRUE(mentions(r.diagnostics, "collapsed"));
    // With a 1e-12 kick per step the orbit keeps its low bits random and
    // never collapses; |F'| = 2 everywhere gives ln 2 exactly.
    const LyapunovResult k = lyapunov_orbit(m, 0.1234, orbit(100000, 1e-12));
    ASSERT_TRUE(k.valid);
    EXPECT_NEAR(k.lambda, kLn2, 1e-12);
  }
}

TEST(LyapunovOrbit, SkewTent) {
  const double exact = skew_tent_exponent(0.3);
  EXPECT_NEAR(exact, 0.61086, 5e-6);  // literature value, 5 decimals
  const LyapunovResult r = lyapunov_orbit(skew_tent(0.3), 0.1234, orbit(1000000));
  ASSERT_TRUE(r.valid);
  // Terms are ln(1/a) or ln(1/(1-a)) by branch: tolerance 4 batch-means errors (~4e-4 each).
  EXPECT_NEAR(r.lambda, exact, 4.0 * r.standard_error);
  EXPECT_GT(r.standard_error, 0.0);
}

TEST(LyapunovOrbit, PeriodThreeWindowIsNegative) {
  // r = 3.83: attracting period-3 orbit. Reference: Newton on F^3(x) = x from
  // x = 0.15, then lambda = ln|F'(x1) F'(x2) F'(x3)| / 3.
  const double r = 3.83;
  auto F = [r](double x) { return r * x * (1.0 - x); };
  auto dF = [r](double x) { return r * (1.0 - 2.0 * x); };
  double x = 0.15;
  for (int i = 0; i < 60; ++i) {
    const double a = F(x), b = F(a);
    x -= (F(b) - x) / (dF(x) * dF(a) * dF(b) - 1.0);
  }
  const double multiplier = dF(x) * dF(F(x)) * dF(F(F(x)));
  ASSERT_LT(std::abs(multiplier), 1.0);  // attracting
  const double expected = std::log(std::abs(multiplier)) / 3.0;
  const LyapunovResult res = lyapunov_orbit(logistic(r), 0.1234, orbit(100000));
  ASSERT_TRUE(res.valid);
  EXPECT_LT(res.lambda, 0.0);
  EXPECT_EQ(res.cycle_period % 3, 0u);
  EXPECT_NEAR(res.lambda, expected, 1e-9);  // both are the same cycle; only round-off differs
}

TEST(LyapunovOrbit, ContractingLinearMap) {
  const Map1D lin{[](double x) { return 0.5 * x + 0.25; }, [](double) { return 0.5; }, 0.0, 1.0};
  const LyapunovResult r = lyapunov_orbit(lin, 0.9, orbit(10000));
  ASSERT_TRUE(r.valid);
  EXPECT_NEAR(r.lambda, std::log(0.5), 1e-15);
  EXPECT_TRUE(mentions(r.diagnostics, "attracting"));
}

TEST(LyapunovOrbit, BadInputAndOrbitsLeavingTheDomain) {
  const Map1D expanding{[](double x) { return 1.5 * x; }, [](double) { return 1.5; }, 0.0, 1.0};
  const LyapunovResult r = lyapunov_orbit(expanding, 0.5, orbit(100));
  EXPECT_FALSE(r.valid);
  EXPECT_TRUE(mentions(r.diagnostics, "left the domain"));
  EXPECT_THROW(lyapunov_orbit(logistic(4.0), 1.5, orbit(100)), jamix::InputError);
  OrbitOptions odd = orbit(100);
  odd.batches = 5;
  EXPECT_THROW(lyapunov_orbit(logistic(4.0), 0.3, odd), jamix::InputError);
  EXPECT_THROW(lyapunov_orbit(Map1D{}, 0.3, orbit(100)), jamix::InputError);
}

// ---- batch means -----------------------------------------------------------

TEST(BatchMeans, IndependentValuesGiveTheClassicalError) {
  std::mt19937_64 rng(17);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<double> v(64000);
  double sum = 0.0;
  for (double& x : v) sum += (x = g(rng));
  const BatchMeans b = batch_means(v, 32);
  EXPECT_NEAR(b.mean, sum / v.size(), 1e-14);
  // sd 1, N = 64000: se = 1/sqrt(N). With 32 batches the estimate has a
  // relative sd of 1/sqrt(2 * 31) = 0.13; 4 of those: 0.51.
  EXPECT_NEAR(b.standard_error * std::sqrt(64000.0), 1.0, 0.51);
  EXPECT_TRUE(b.halves_agree);
}

TEST(BatchMeans, DriftFailsTheConvergenceCheck) {
  // Must-fail: the second half sits 1 higher; the halves cannot agree.
  std::vector<double> v(6400);
  std::mt19937_64 rng(1);
  std::normal_distribution<double> g(0.0, 0.1);
  for (std::size_t k = 0; k < v.size(); ++k) v[k] = (k < v.size() / 2 ? 0.0 : 1.0) + g(rng);
  EXPECT_FALSE(batch_means(v, 32).halves_agree);
  EXPECT_THROW(batch_means(std::vector<double>(10, 1.0), 32), jamix::InputError);
  EXPECT_THROW(batch_means(v, 7), jamix::InputError);
}

// ---- random switching --------------------------------------------------------

TEST(LyapunovSwitched, LogisticAndChebyshevCubicUnderMarkovSwitching) {
  // Both maps are conjugate, by the same h(theta) = sin^2(pi theta), to
  // theta -> m theta mod 1 with m = 2 and 3. Along any state sequence the
  // Jacobians multiply to prod m_{s_k} times h'(theta_n)/h'(theta_0), so
  // lambda = (1/n) sum ln m_{s_k} + (c_n - c_0)/n with |c| <= 20 except
  // within e^-20 of theta = 0, 1/2: bias bound 40/n.
  Eigen::MatrixXd T(2, 2);
  T << 0.9, 0.1, 0.3, 0.7;
  const std::size_t n = 200000;
  OrbitOptions o = orbit(n);
  const auto seq = markov_chain(T, 0, o.transient + n, 4);
  const std::vector<Map1D> maps{logistic(4.0), chebyshev3()};
  const LyapunovResult r = lyapunov_switched(maps, seq, 0.1234, o);
  ASSERT_TRUE(r.valid);
  double expected = 0.0;
  for (std::size_t k = o.transient; k < o.transient + n; ++k) expected += std::log(seq[k] == 0 ? 2.0 : 3.0);
  expected /= n;
  EXPECT_NEAR(r.lambda, expected, 4.0 * r.standard_error + 40.0 / n);
  // and near the stationary mix pi = (0.75, 0.25) of ln 2 and ln 3.
  EXPECT_NEAR(r.lambda, 0.75 * kLn2 + 0.25 * std::log(3.0), 0.02);
}

TEST(LyapunovSwitched, CommonRepellingFixedPointIsFlagged) {
  // Doubling and slope-2 tent both fix 0 with |F'| = 2 and both shift bits:
  // the switched orbit reaches 0 exactly and must be refused.
  Eigen::MatrixXd T(2, 2);
  T << 0.5, 0.5, 0.5, 0.5;
  OrbitOptions o = orbit(10000);
  const auto seq = markov_chain(T, 0, o.transient + o.steps, 2);
  const std::vector<Map1D> maps{doubling(), tent(2.0)};
  const LyapunovResult r = lyapunov_switched(maps, seq, 0.1234, o);
  EXPECT_FALSE(r.valid);
  EXPECT_TRUE(mentions(r.diagnostics, "collapsed"));
  EXPECT_THROW(lyapunov_switched(maps, std::vector<int>(10, 0), 0.1234, o), jamix::InputError);  // too short
  std::vector<int> bad = seq;
  bad[5] = 2;
  EXPECT_THROW(lyapunov_switched(maps, bad, 0.1234, o), jamix::InputError);
}

// ---- products of matrices -----------------------------------------------------

TEST(LyapunovMatrices, ArnoldCatMap) {
  const auto cat = [](const Eigen::Vector2d& v) {
    return Eigen::Vector2d(std::fmod(2.0 * v[0] + v[1], 1.0), std::fmod(v[0] + v[1], 1.0));
  };
  const auto jac = [](const Eigen::Vector2d&) {
    Eigen::Matrix2d J;
    J << 2, 1, 1, 1;
    return J;
  };
  const LyapunovSpectrum s = lyapunov_map_2d(cat, jac, Eigen::Vector2d(0.1, 0.2), orbit(100000));
  ASSERT_TRUE(s.valid);
  const double exact = std::log((3.0 + std::sqrt(5.0)) / 2.0);
  EXPECT_NEAR(exact, 0.962424, 5e-7);  // literature value, 6 decimals
  // Constant J: after the 1000-step transient the tangent frame is aligned
  // to (lambda_2/lambda_1)^2000 ~ 0, so only round-off remains.
  EXPECT_NEAR(s.exponents[0], exact, 1e-9);
  EXPECT_NEAR(s.exponents[1], -exact, 1e-9);
}

TEST(LyapunovMatrices, HenonMap) {
  const double a = 1.4, b = 0.3;
  const auto henon = [=](const Eigen::Vector2d& v) { return Eigen::Vector2d(1.0 - a * v[0] * v[0] + v[1], b * v[0]); };
  const auto jac = [=](const Eigen::Vector2d& v) {
    Eigen::Matrix2d J;
    J << -2.0 * a * v[0], 1.0, b, 0.0;
    return J;
  };
  const LyapunovSpectrum s = lyapunov_map_2d(henon, jac, Eigen::Vector2d(0.1, 0.1), orbit(1000000));
  ASSERT_TRUE(s.valid);
  // Literature ~0.419 (3 decimals: +/- 0.0005 rounding) plus 4 batch-means errors.
  EXPECT_NEAR(s.exponents[0], 0.419, 4.0 * s.standard_errors[0] + 0.0005);
  // R_11 R_22 = |det J| = b every step, so lambda_1 + lambda_2 = ln b up to round-off.
  EXPECT_NEAR(s.exponents[0] + s.exponents[1], std::log(b), 1e-9);
}

TEST(LyapunovMatrices, RandomFibonacci) {
  // t_n = t_{n-1} +/- t_{n-2}: (t_n, t_{n-1}) = [[1, +/-1], [1, 0]] (t_{n-1}, t_{n-2}),
  // signs fair coin flips. Viswanath's constant: ln 1.13198824... = 0.1239756.
  std::mt19937_64 rng(9);
  const auto step = [&](std::size_t, Eigen::MatrixXd& J) {
    J << 1.0, (rng() & 1u) ? 1.0 : -1.0, 1.0, 0.0;
  };
  const LyapunovSpectrum s = lyapunov_matrix_product(2, step, orbit(2000000));
  ASSERT_TRUE(s.valid);
  EXPECT_NEAR(s.leading(), 0.1239756, 4.0 * s.standard_errors[0] + 1e-7);  // 1e-7: the constant's rounding
  // det = -(+/-1): |det| = 1, so the exponents sum to 0.
  EXPECT_NEAR(s.exponents[0] + s.exponents[1], 0.0, 1e-9);
}

TEST(LyapunovMatrices, SingularProductAndDivergenceAreFlagged) {
  const auto zero = [](std::size_t, Eigen::MatrixXd& J) { J.setZero(); };
  EXPECT_FALSE(lyapunov_matrix_product(2, zero, orbit(100)).valid);
  const auto blowup = [](const Eigen::Vector2d& v) { return Eigen::Vector2d(1e10 * v[0], v[1]); };
  const auto jac = [](const Eigen::Vector2d&) {
    Eigen::Matrix2d J;
    J << 1e10, 0, 0, 1;
    return J;
  };
  const LyapunovSpectrum s = lyapunov_map_2d(blowup, jac, Eigen::Vector2d(1.0, 1.0), orbit(100));
  EXPECT_FALSE(s.valid);
  EXPECT_TRUE(mentions(s.diagnostics, "diverged"));
  EXPECT_THROW(lyapunov_matrix_product(0, zero, orbit(100)), jamix::InputError);
}

// ---- from samples ------------------------------------------------------------

TEST(LyapunovSamples, LogisticOrbitWithAndWithoutNoise) {
  // Noise-free: local quadratic regression reproduces F = 4x(1-x) exactly,
  // so the estimate is the orbit average of ln|4 - 8x_k|: 4 batch-means errors.
  const auto clean = orbit_samples(logistic(4.0), 0.1234, 10000, 0.0, 1);
  const SampleLyapunovResult r = lyapunov_from_samples(clean);
  EXPECT_EQ(r.estimate.samples, 10000u);
  EXPECT_NEAR(r.estimate.lambda, kLn2, 4.0 * r.estimate.standard_error);
  EXPECT_EQ(r.orbit_links, 9999u);
  // Observation noise 1e-3 on the image: the slope noise enters through
  // E ln|F' + e| - ln|F'| ~ -se^2/(2 F'^2); integrated over the arcsine density
  // around the zero of F' it is ~ se(F')/(4 pi) < 1e-4 (se(F') ~ 1e-3 here).
  // Bound 1e-3, plus 4 standard errors (which include the propagated fit noise).
  const auto noisy = orbit_samples(logistic(4.0), 0.1234, 10000, 1e-3, 2);
  const SampleLyapunovResult n = lyapunov_from_samples(noisy);
  EXPECT_NEAR(n.estimate.lambda, kLn2, 4.0 * n.estimate.standard_error + 1e-3);
  EXPECT_GT(n.estimate.standard_error_fit, 0.0);
}

TEST(LyapunovSamples, SkewTentAndTentWithTheKinkBiasBound) {
  // Samples x uniform (the invariant density of both maps, rho = 1). The fit
  // is exact on each linear piece; within about one bandwidth h of the kink
  // the fitted slope turns from one side's to the other's. If it turned
  // linearly across the full window [-h, h], the loss would be
  // 2 h rho <ln|t|>_{[-1,1]} = -2 h: the bias bound used below is 2 h rho.
  std::mt19937_64 rng(21);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::normal_distribution<double> g(0.0, 1.0);
  struct Case {
    Map1D map;
    double exact;
    double noise;
  };
  for (const Case& c : {Case{skew_tent(0.3), skew_tent_exponent(0.3), 0.0},
                        Case{skew_tent(0.3), skew_tent_exponent(0.3), 1e-3},
                        Case{tent(2.0), kLn2, 0.0}, Case{tent(2.0), kLn2, 1e-3}}) {
    std::vector<MapSample> s;
    for (int k = 0; k < 10000; ++k) {
      const double x = u(rng);
      s.push_back({x, c.map.value(x) + c.noise * g(rng), 0});
    }
    const SampleLyapunovResult r = lyapunov_from_samples(s);
    const double h = r.states[0].bandwidth;
    EXPECT_NEAR(r.estimate.lambda, c.exact, 4.0 * r.estimate.standard_error + 2.0 * h)
        << "noise " << c.noise << ", h " << h;
    EXPECT_TRUE(r.states[0].jumps.empty());  // a kink is not a cut
  }
}

TEST(LyapunovSamples, PeriodThreeWindowFromNoisySamples) {
  // r = 3.83 with dynamical noise 1e-4: the orbit jitters around the
  // attracting 3-cycle (larger noise, ~1e-3, kicks it across the nearby
  // saddle-node's ghost into intermittent chaos, where lambda > 0). The
  // reference is the true (1/N) sum ln|F'(x_k)| on the same samples; the
  // quadratic is fitted without bias, so 4 standard errors (dominated by
  // the fit: the samples span only ~1e-4 around each cycle point).
  const Map1D m = logistic(3.83);
  std::mt19937_64 rng(1);
  std::normal_distribution<double> g(0.0, 1.0);
  double x = 0.1234;
  for (int k = 0; k < 1000; ++k) x = m.value(x);
  std::vector<MapSample> s;
  double reference = 0.0;
  const std::size_t N = 10000;
  for (std::size_t k = 0; k < N; ++k) {
    const double y = m.value(x) + 1e-4 * g(rng);
    reference += std::log(std::abs(m.derivative(x))) / N;
    s.push_back({x, y, 0});
    x = y;
  }
  ASSERT_LT(reference, 0.0);
  const SampleLyapunovResult r = lyapunov_from_samples(s);
  EXPECT_LT(r.estimate.lambda, 0.0);
  EXPECT_NEAR(r.estimate.lambda, reference, 4.0 * r.estimate.standard_error);
  // Noise-free samples sit on three points: no slope can be learned, and the
  // result says so instead of giving a number.
  std::vector<MapSample> exact;
  for (int k = 0; k < 1000; ++k) x = m.value(x);  // settle onto the floating-point cycle
  for (std::size_t k = 0; k < 3000; ++k) {
    const double y = m.value(x);
    exact.push_back({x, y, 0});
    x = y;
  }
  const SampleLyapunovResult e = lyapunov_from_samples(exact);
  EXPECT_FALSE(e.estimate.valid);
  EXPECT_TRUE(std::isnan(e.estimate.lambda));
  EXPECT_TRUE(mentions(e.warnings, "no identifiable"));
}

TEST(LyapunovSamples, ContractingMapWithNoise) {
  // AR(1): x' = 0.5 x + 0.25 + 0.05 xi. F' = 0.5 everywhere, lambda = ln 0.5.
  // The batch means barely vary (F' is nearly constant); the error is the
  // fit's, which standard_error_fit propagates.
  std::mt19937_64 rng(8);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<MapSample> s;
  double x = 0.5;
  for (int k = 0; k < 10000; ++k) {
    const double y = 0.5 * x + 0.25 + 0.05 * g(rng);
    s.push_back({x, y, 0});
    x = y;
  }
  const SampleLyapunovResult r = lyapunov_from_samples(s);
  EXPECT_LT(r.estimate.lambda, 0.0);
  EXPECT_NEAR(r.estimate.lambda, std::log(0.5), 4.0 * r.estimate.standard_error);
  EXPECT_GT(r.estimate.standard_error_fit, r.estimate.standard_error_sampling);
}

TEST(LyapunovSamples, StateConditionedSwitchedOrbit) {
  // Samples along a Markov-switched orbit of logistic / Chebyshev cubic, with
  // the state recorded. One map per state recovers each F'_s; the reference
  // is the true (1/N) sum ln|F'_{s_k}(x_k)| over the same samples, so only
  // the fit error is tested. Noise-free: the quadratic is fitted exactly, the
  // cubic with slope bias |F'''| h^2 / 6 = 16 h^2 (~4e-5 at the chosen h ~
  // 1.6e-3); divided by |F'| and averaged (log-divergent near the zeros of
  // F', cut at |F'| ~ 4e-5) it stays below 1e-3.
  Eigen::MatrixXd T(2, 2);
  T << 0.9, 0.1, 0.3, 0.7;
  const std::size_t N = 10000;
  const auto seq = markov_chain(T, 0, N, 4);
  const std::vector<Map1D> maps{logistic(4.0), chebyshev3()};
  std::vector<MapSample> s;
  double x = 0.1234, reference = 0.0;
  for (std::size_t k = 0; k < N; ++k) {
    const double y = maps[seq[k]].value(x);
    reference += std::log(std::abs(maps[seq[k]].derivative(x))) / N;
    s.push_back({x, y, static_cast<std::uint32_t>(seq[k])});
    x = y;
  }
  const SampleLyapunovResult r = lyapunov_from_samples(s);
  ASSERT_EQ(r.states.size(), 2u);
  EXPECT_LT(r.states[1].bandwidth, 0.01);
  EXPECT_NEAR(r.estimate.lambda, reference, 4.0 * r.estimate.standard_error + 1e-3);
  EXPECT_NEAR(r.states[0].mean_log_slope, kLn2, 0.05);  // each state's own average, loose: ~2500-7500 samples
  // Must-fail: pooling both states into one "map" is not a map at all.
  SampleLyapunovOptions pooled;
  pooled.by_state = false;
  const SampleLyapunovResult p = lyapunov_from_samples(s, pooled);
  EXPECT_TRUE(p.states[0].multivalued);
  EXPECT_TRUE(mentions(p.warnings, "do not look like one map"));
  EXPECT_GT(std::abs(p.estimate.lambda - reference), 10.0 * r.estimate.standard_error);
}

TEST(LyapunovSamples, WarningsAndErrors) {
  // 500 samples: warned as few; a 300/200 state split: the small state warned.
  const auto s = orbit_samples(logistic(4.0), 0.1234, 500, 0.0, 1);
  const SampleLyapunovResult r = lyapunov_from_samples(s);
  EXPECT_TRUE(mentions(r.warnings, "only 500 samples"));
  auto split = s;
  for (std::size_t k = 0; k < 150; ++k) split[k].state = 1;
  SampleLyapunovOptions o;
  o.min_samples_per_state = 200;
  EXPECT_TRUE(mentions(lyapunov_from_samples(split, o).warnings, "state 1 has only 150 samples"));
  // Errors: no samples; all x equal (a collapsed orbit); too few for the batches.
  EXPECT_THROW(lyapunov_from_samples({}), jamix::InputError);
  std::vector<MapSample> same(100, MapSample{0.3, 0.3, 0});
  EXPECT_THROW(lyapunov_from_samples(same), jamix::InputError);
  EXPECT_THROW(lyapunov_from_samples(std::vector<MapSample>(s.begin(), s.begin() + 10)), jamix::InputError);
}
