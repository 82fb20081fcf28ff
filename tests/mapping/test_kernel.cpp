// Ulam kernel: stochasticity, sampling errors, empty columns, spectrum.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "jamix/dem/errors.hpp"
#include "jamix/mapping/kernel.hpp"
#include "jamix/mapping/lyapunov.hpp"
#include "jamix/mapping/smooth_map.hpp"

using namespace jamix::mapping;

namespace {
// Samples of a deterministic map at M stratified points (i + 0.5)/M of [0, 1].
// For a piecewise-linear map whose pieces start and end on cell edges, each
// cell's points land in image cells in exact proportion, so the learned
// kernel is the exact Ulam matrix.
template <class F>
std::vector<MapSample> stratified(F f, int M) {
  std::vector<MapSample> s;
  for (int i = 0; i < M; ++i) {
    const double x = (i + 0.5) / M;
    s.push_back({x, f(x), 0});
  }
  return s;
}

// Cut-and-shuffle on [0, 1]: pieces A = [0, 1/4), B = [1/4, 5/8), C = [5/8, 1)
// are laid down in the order C, B, A. A piecewise isometry: slope 1 everywhere.
double cut_and_shuffle(double x) {
  if (x < 0.25) return x + 0.75;
  if (x < 0.625) return x + 0.125;
  return x - 0.625;
}

double tent2(double x) { return 2.0 * std::min(x, 1.0 - x); }
}  // namespace

TEST(Kernel, ColumnsAreStochasticWithBinomialErrors) {
  // Cell 0 of 4 (width 0.25): 3 samples land in cell 1, 1 in cell 2.
  std::vector<MapSample> s = {{0.1, 0.3, 0}, {0.2, 0.4, 0}, {0.05, 0.26, 0}, {0.15, 0.6, 0}, {0.9, 0.1, 0}};
  const TransferKernel k = learn_kernel(s, KernelOptions{4, 1.0});
  EXPECT_EQ(k.column_samples[0], 4u);
  EXPECT_DOUBLE_EQ(k.P(1, 0), 0.75);
  EXPECT_DOUBLE_EQ(k.P(2, 0), 0.25);
  // Binomial standard error sqrt(p (1 - p) / n_j) with p = 3/4, n_j = 4.
  EXPECT_DOUBLE_EQ(k.P_stderr(1, 0), std::sqrt(0.75 * 0.25 / 4.0));
  EXPECT_DOUBLE_EQ(k.P(0, 3), 1.0);
  EXPECT_DOUBLE_EQ(k.P_stderr(0, 3), 0.0);  // p = 1: no spread
  for (int j = 0; j < 4; ++j) EXPECT_NEAR(k.P.col(j).sum(), 1.0, 1e-15);
  EXPECT_NO_THROW(check_column_stochastic(k.P));
}

TEST(Kernel, EmptyColumnsBecomeFlaggedIdentityAndLeaveTheSpectrum) {
  // Samples only start in [0, 0.5) of 10 cells: columns 5..9 are empty.
  std::mt19937_64 rng(3);
  std::uniform_real_distribution<double> u(0.0, 0.5);
  std::vector<MapSample> s;
  for (int k = 0; k < 2000; ++k) {
    const double x = u(rng);
    s.push_back({x, 2.0 * x * (1.0 - x) + 0.1, 0});  // lands in [0.1, 0.6): some mass into empty cell 5
  }
  const TransferKernel k = learn_kernel(s, KernelOptions{10, 1.0});
  EXPECT_EQ(k.empty_columns(), 5u);
  for (int j = 5; j < 10; ++j) {
    EXPECT_TRUE(k.empty_column[j]);
    EXPECT_EQ(k.P(j, j), 1.0);
  }
  check_column_stochastic(k.P);
  const TransferSpectrum sp = transfer_spectrum(k);
  EXPECT_EQ(sp.cells_used, 5);
  EXPECT_EQ(sp.cells_excluded, 5);
  EXPECT_GT(sp.excluded_mass, 0.0);  // some samples landed in cell 5, which has no column of its own
  EXPECT_TRUE(sp.leading_is_one);
}

TEST(Kernel, RejectsBadInput) {
  EXPECT_THROW(learn_kernel({}, KernelOptions{10, 1.0}), jamix::InputError);
  std::vector<MapSample> outside = {{0.5, 1.2, 0}};
  EXPECT_THROW(learn_kernel(outside, KernelOptions{10, 1.0}), jamix::InputError);
  std::vector<MapSample> ok = {{0.5, 0.2, 0}};
  EXPECT_THROW(learn_kernel(ok, KernelOptions{0, 1.0}), jamix::InputError);
  EXPECT_THROW(learn_kernel(ok, KernelOptions{10, -1.0}), jamix::InputError);
}

TEST(Kernel, NonStochasticMatrixIsRejected) {
  // Must-fail cases: a column summing to 0.9, a negative entry, a non-square matrix.
  Eigen::MatrixXd P = Eigen::MatrixXd::Identity(3, 3);
  P(0, 1) = 0.0;
  P(1, 1) = 0.9;
  EXPECT_THROW(check_column_stochastic(P), jamix::InputError);
  EXPECT_THROW(transfer_spectrum(P), jamix::InputError);
  Eigen::MatrixXd N = Eigen::MatrixXd::Identity(2, 2);
  N(0, 0) = 1.5;
  N(1, 0) = -0.5;
  EXPECT_THROW(check_column_stochastic(N), jamix::InputError);
  EXPECT_THROW(check_column_stochastic(Eigen::MatrixXd::Constant(2, 3, 0.5)), jamix::InputError);
}

TEST(KernelSpectrum, CutAndShuffleIsAPermutationWithUnitLambda2AndZeroExponent) {
  for (int n : {8, 16, 32}) {  // cuts at 1/4, 5/8 and their images lie on cell edges
    const TransferKernel k = learn_kernel(stratified(cut_and_shuffle, 64 * n), KernelOptions{n, 1.0});
    for (int j = 0; j < n; ++j) EXPECT_DOUBLE_EQ(k.P.col(j).maxCoeff(), 1.0) << "column " << j << " is not a permutation";
    const TransferSpectrum sp = transfer_spectrum(k);
    EXPECT_TRUE(sp.leading_is_one);
    // A permutation's eigenvalues are roots of unity: |lambda_2| = 1 up to
    // the eigen-solver's round-off (1e-10 for n <= 32).
    EXPECT_NEAR(sp.lambda2_modulus, 1.0, 1e-10) << "n = " << n;
    EXPECT_NEAR(sp.mixing_rate, 0.0, 1e-10);
  }
  // Zero Lyapunov exponent: the map is an isometry on each piece (F' = 1).
  const Map1D map{cut_and_shuffle, [](double) { return 1.0; }, 0.0, 1.0};
  OrbitOptions o;
  o.steps = 10000;
  const LyapunovResult direct = lyapunov_orbit(map, 0.3, o);
  ASSERT_TRUE(direct.valid);
  EXPECT_EQ(direct.lambda, 0.0);  // every term is ln 1 = 0 exactly
  // From samples: the fit finds the two cuts and fits slope 1 on each piece.
  std::mt19937_64 rng(5);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  std::vector<MapSample> s;
  for (int k = 0; k < 4000; ++k) {
    const double x = u(rng);
    s.push_back({x, cut_and_shuffle(x), 0});
  }
  const SampleLyapunovResult fromsamples = lyapunov_from_samples(s);
  ASSERT_EQ(fromsamples.states.size(), 1u);
  ASSERT_EQ(fromsamples.states[0].jumps.size(), 2u);
  // Local quadratic regression reproduces a line exactly: only round-off remains.
  EXPECT_NEAR(fromsamples.estimate.lambda, 0.0, 1e-9);
  bool warned = false;
  for (const auto& w : fromsamples.warnings) warned |= w.find("blind to cutting") != std::string::npos;
  EXPECT_TRUE(warned) << "the jumps must be reported";
}

TEST(KernelSpectrum, TentMapKernelMixes) {
  // Exact Ulam matrix of the slope-2 tent on n = 64 = 2^6 cells: each cell
  // maps onto two whole cells, P^6 = (1/n) 1 1^T, so every eigenvalue but the
  // leading one is 0. Round-off in a nilpotent block of size 6 moves them to
  // ~ (1e-16)^(1/6) = 2e-3; 0.01 allows for that.
  const TransferKernel k = learn_kernel(stratified(tent2, 64 * 64), KernelOptions{64, 1.0});
  const TransferSpectrum sp = transfer_spectrum(k);
  EXPECT_TRUE(sp.leading_is_one);
  EXPECT_NEAR(sp.leading.real(), 1.0, 1e-10);
  EXPECT_LT(sp.lambda2_modulus, 0.01);
  EXPECT_GT(sp.mixing_rate, 4.0);  // -ln 0.01 = 4.6
}

namespace {
// Ornstein-Uhlenbeck step x' = c + a (x - c) + s xi on [0, 1], c = 1/2,
// stationary sd 1/12 (walls 6 sd away). Its transfer operator has eigenvalues
// a^k (Hermite eigenfunctions), so lambda_2 = a exactly.
constexpr double kOuA = 0.6;
constexpr double kOuSd = 1.0 / 12.0;
const double kOuS = kOuSd * std::sqrt(1.0 - kOuA * kOuA);

Eigen::MatrixXd ou_ulam_matrix(int n) {
  // P(i, j) = mean over cell j (20-point midpoint rule) of the Gaussian
  // probability of landing in cell i, renormalised to [0, 1].
  Eigen::MatrixXd P = Eigen::MatrixXd::Zero(n, n);
  const double dx = 1.0 / n, r2 = kOuS * std::sqrt(2.0);
  const int q = 20;
  for (int j = 0; j < n; ++j)
    for (int m = 0; m < q; ++m) {
      const double x = (j + (m + 0.5) / q) * dx, mu = 0.5 + kOuA * (x - 0.5);
      const double total = 0.5 * (std::erf((1.0 - mu) / r2) - std::erf(-mu / r2));
      for (int i = 0; i < n; ++i)
        P(i, j) += 0.5 * (std::erf(((i + 1) * dx - mu) / r2) - std::erf((i * dx - mu) / r2)) / total / q;
    }
  return P;
}
}  // namespace

TEST(KernelSpectrum, OrnsteinUhlenbeckLambda2IsTheContraction) {
  for (int n : {25, 50, 100}) {
    const TransferSpectrum sp = transfer_spectrum(ou_ulam_matrix(n));
    EXPECT_NEAR(sp.leading.real(), 1.0, 1e-12);
    // Exact continuous value a = 0.6; the 20-point midpoint quadrature
    // reproduces it to ~3e-8 at these n. 1e-5 leaves room for other
    // platforms' erf and eigen-solver round-off.
    EXPECT_NEAR(sp.lambda2_modulus, kOuA, 1e-5) << "n = " << n;
    EXPECT_NEAR(std::abs(sp.eigenvalues[2]), kOuA * kOuA, 1e-5);  // lambda_3 = a^2
    EXPECT_NEAR(sp.mixing_rate, -std::log(kOuA), 2e-5);
  }
}

TEST(KernelSpectrum, RefinementCheckOnSampledOrnsteinUhlenbeck) {
  std::mt19937_64 rng(3);
  std::normal_distribution<double> g(0.0, 1.0);
  std::vector<MapSample> s;
  double x = 0.5;
  const std::size_t N = 400000;
  for (std::size_t k = 0; k < N; ++k) {
    const double y = std::clamp(0.5 + kOuA * (x - 0.5) + kOuS * g(rng), 0.0, 1.0);
    s.push_back({x, y, 0});
    x = y;
  }
  const RefinementCheck rc = refinement_check(s, KernelOptions{25, 1.0});
  EXPECT_EQ(rc.cells[0], 25);
  EXPECT_EQ(rc.cells[1], 50);
  EXPECT_EQ(rc.cells[2], 100);
  for (int l = 0; l < 3; ++l) {
    const TransferSpectrum direct = transfer_spectrum(learn_kernel(s, KernelOptions{rc.cells[l], 1.0}));
    EXPECT_DOUBLE_EQ(rc.lambda2[l], direct.lambda2_modulus);
  }
  EXPECT_DOUBLE_EQ(rc.spread, std::max({rc.lambda2[0], rc.lambda2[1], rc.lambda2[2]}) -
                                  std::min({rc.lambda2[0], rc.lambda2[1], rc.lambda2[2]}));
  // For this chain lambda_2 is the lag-1 autocorrelation of x, whose
  // estimate has sd sqrt((1 - a^2)/N) = 0.0013 at N = 4e5. At 100 cells
  // (dx = 0.12 sd) the density varies by ~12 % across a cell, which shifts
  // the cell means by ~2e-4 of the sd: tolerance 4 x 0.0013 + 0.001.
  EXPECT_NEAR(rc.lambda2[2], kOuA, 4.0 * std::sqrt((1.0 - kOuA * kOuA) / N) + 0.001);
  // Coarse grids (dx = 0.48 sd at 25 cells) blur more: the refinement check
  // must show the estimate moving towards a, not away.
  EXPECT_LE(std::abs(rc.lambda2[2] - kOuA), std::abs(rc.lambda2[0] - kOuA) + 0.005);
}
