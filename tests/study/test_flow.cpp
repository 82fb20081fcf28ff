// Flow rates and the Beverloo fit (study/analysis/flow.hpp).
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <vector>

#include "jamix/dem/errors.hpp"
#include "jamix/study/analysis/flow.hpp"

namespace {

using jamix::study::fit_beverloo;

std::vector<double> beverloo(const std::vector<double>& D, double C, double k) {
  std::vector<double> W;
  for (double d : D) W.push_back(C * std::pow(d - k, 1.5));
  return W;
}

TEST(FlowRate, EvenlySpacedExitsGiveTheirRateWithNoScatter) {
  std::vector<double> times;
  for (int i = 0; i < 1000; ++i) times.push_back(0.05 + 0.1 * i);  // 10 grains per tau over [0, 100)
  const auto r = jamix::study::flow_rate(times, 0.0, 100.0, 10);
  EXPECT_EQ(r.count, 1000u);
  EXPECT_DOUBLE_EQ(r.rate, 10.0);
  EXPECT_NEAR(r.error, 0.0, 1e-12);  // every block holds exactly 100 exits
}

// Exact points: the linearised fit passes through them, so C and k come back
// to rounding (1e-10 relative: a handful of cube roots and a 2x2 solve).
TEST(Beverloo, RecoversTheLawFromExactPoints) {
  const std::vector<double> D{3, 4, 5, 6};
  const auto W = beverloo(D, 1.12, 1.4);
  const auto fit = fit_beverloo(D, W, {0.05, 0.05, 0.05, 0.05});
  EXPECT_NEAR(fit.C, 1.12, 1e-10 * 1.12);
  EXPECT_NEAR(fit.k, 1.4, 1e-10);
  EXPECT_NEAR(fit.chi2, 0.0, 1e-12);
  EXPECT_EQ(fit.dof, 2);
}

// Noisy points (2 % Gaussian errors, stated to the fit): over many draws the
// fitted k scatters about the truth with the spread the fit reports. The mean
// error over 400 draws must be within 4 standard errors of the mean
// (sd/sqrt(400)), and the reported k_err within 25 % of the observed scatter
// (error_scale >= 1 inflates it a little, never deflates it).
TEST(Beverloo, ReportedErrorsMatchTheScatterOfNoisyFits) {
  const std::vector<double> D{3, 4, 5, 6};
  const double C = 1.0, k = 1.5;
  const auto W0 = beverloo(D, C, k);
  std::mt19937_64 rng(11);
  std::normal_distribution<double> unit(0.0, 1.0);
  double sum = 0.0, sum_sq = 0.0, reported = 0.0;
  const int draws = 400;
  for (int n = 0; n < draws; ++n) {
    std::vector<double> W, err;
    for (double w : W0) {
      err.push_back(0.02 * w);
      W.push_back(w + err.back() * unit(rng));
    }
    const auto fit = fit_beverloo(D, W, err);
    sum += fit.k - k;
    sum_sq += (fit.k - k) * (fit.k - k);
    reported += fit.k_err;
  }
  const double mean = sum / draws, sd = std::sqrt(sum_sq / draws - mean * mean);
  EXPECT_LT(std::fabs(mean), 4.0 * sd / std::sqrt(draws)) << "mean k error " << mean << ", sd " << sd;
  EXPECT_NEAR(reported / draws, sd, 0.25 * sd);
}

// Must fail: a wrong law (W proportional to D^{5/2}) is not fitted to
// within its errors; the chi2 says so.
TEST(Beverloo, WrongExponentShowsInChiSquared) {
  const std::vector<double> D{3, 4, 5, 6, 7};
  std::vector<double> W, err;
  for (double d : D) {
    W.push_back(0.2 * std::pow(d, 2.5));
    err.push_back(0.01 * W.back());
  }
  const auto fit = fit_beverloo(D, W, err);
  EXPECT_GT(fit.chi2 / fit.dof, 10.0);
  EXPECT_GT(fit.error_scale, 3.0);
}

TEST(Beverloo, TooFewOrBadPointsAreRefused) {
  EXPECT_THROW(fit_beverloo({3, 4}, {1, 2}, {0.1, 0.1}), jamix::InputError);
  EXPECT_THROW(fit_beverloo({3, 4, 5}, {1, 2}, {0.1, 0.1, 0.1}), jamix::InputError);
  EXPECT_THROW(fit_beverloo({3, 4, 5}, {1, 0, 3}, {0.1, 0.1, 0.1}), jamix::InputError);
  EXPECT_THROW(fit_beverloo({3, 4, 5}, {3, 2, 1}, {0.1, 0.1, 0.1}), jamix::InputError);
}

}  // namespace
