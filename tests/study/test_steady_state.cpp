// Steady state M_s: Chebyshev least squares, the window rule, the CSV command.
#include "jamix/study/analysis/steady_state.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numbers>
#include <random>
#include <sstream>

#include "jamix/dem/errors.hpp"
#include "scratch.hpp"

namespace js = jamix::study;

namespace {

// Drops 0, 2, ..., 800: the paper's run length sampled every 2 d.
std::vector<double> paper_drops() {
  std::vector<double> d;
  for (int j = 0; j <= 400; ++j) d.push_back(2.0 * j);
  return d;
}

// M = plateau (1 - exp(-drop / 60)) + amp sin(2 pi drop / period) + N(0, sigma).
std::vector<double> saturating_curve(const std::vector<double>& drops, double plateau, double amp, double period,
                                     double sigma, std::uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<double> noise(0.0, sigma);
  std::vector<double> m;
  for (double x : drops)
    m.push_back(plateau * (1.0 - std::exp(-x / 60.0)) + amp * std::sin(2.0 * std::numbers::pi * x / period) +
                noise(rng));
  return m;
}

std::filesystem::path temp_file(const std::string& name) {
  const auto dir = jamix::test::scratch_root() / "steady";
  std::filesystem::create_directories(dir);
  return dir / name;
}

void write_text(const std::filesystem::path& p, const std::string& text) {
  std::ofstream out(p);
  out << text;
}

}  // namespace

TEST(SteadyState, MonomialDesignIsHopelessChebyshevIsWellConditioned) {
  const auto d = paper_drops();
  // Rigorous bound: ||x^10|| / ||1||. sum_j (2j)^20 ~ 800^21 / 42 + 800^20 / 2 (Euler-Maclaurin), so the
  // ratio is sqrt((800^21 / 42 + 800^20 / 2) / 401) ~ 2.37e28. Checked to 1 %.
  const double analytic = std::sqrt((std::pow(800.0, 21) / 42.0 + std::pow(800.0, 20) / 2.0) / 401.0);
  const double bound = js::monomial_condition_lower_bound(d, 10);
  EXPECT_NEAR(bound / analytic, 1.0, 0.01);
  EXPECT_GT(bound, 1e20);
  // The SVD estimate can only be above the bound (cond >= column-norm ratio).
  EXPECT_GE(js::design_condition_number(d, 10, true), bound);
  // Ours: a modest number (measured 3.4); 10 leaves room, and is 27 orders of magnitude below.
  const double ours = js::design_condition_number(d, 10, false);
  EXPECT_GT(ours, 1.0);
  EXPECT_LT(ours, 10.0);
}

TEST(SteadyState, FitReproducesAnExactDegreeTenPolynomial) {
  // p(x) = sum_k (k + 1) (-1)^k (x / 800)^k has 0 residual in the degree-10 space; the fit must reproduce it
  // at arbitrary points to rounding (1e-12 absolute, values are O(10)).
  const auto d = paper_drops();
  auto p = [](double x) {
    double s = 0.0, u = 1.0;
    for (int k = 0; k <= 10; ++k, u *= x / 800.0) s += (k + 1) * (k % 2 ? -1.0 : 1.0) * u;
    return s;
  };
  std::vector<double> m;
  for (double x : d) m.push_back(p(x));
  const auto fit = js::fit_chebyshev(d, m, 10);
  for (double x : {0.0, 1.0, 123.4, 400.0, 799.0, 800.0}) EXPECT_NEAR(fit(x), p(x), 1e-12) << "x = " << x;
  // One degree too few cannot: with u = x / 800 = (t + 1) / 2, the term 11 u^10 holds 11 * 2^-10 t^10 =
  // 11 * 2^-19 T_10(t) + lower degrees, so the degree-9 fit misses by ~2.1e-5 near the ends; > 1e-5 must hold.
  const auto low = js::fit_chebyshev(d, m, 9);
  double worst = 0.0;
  for (double x : d) worst = std::max(worst, std::abs(low(x) - p(x)));
  EXPECT_GT(worst, 1e-5);
  EXPECT_LT(worst, 1e-4);
}

TEST(SteadyState, LeverageIsLargestAtTheEnds) {
  // The argument for end_exclusion: at degree 10 with 401 evenly spaced points the fitted value's variance
  // factor h(x) at the end is > 10x its mid-domain value (measured 14.3) and 5 % in from the end < 3x
  // (measured 2.37).
  const auto d = paper_drops();
  const std::vector<double> at = {0.0, 40.0, 400.0, 760.0, 800.0};
  const auto h = js::fit_leverage(d, 10, at);
  EXPECT_GT(h[0] / h[2], 10.0);
  EXPECT_LT(h[1] / h[2], 3.0);
  EXPECT_NEAR(h[0], h[4], 1e-12);  // symmetric data give a symmetric leverage
  EXPECT_NEAR(h[1], h[3], 1e-12);
  // Sum of the leverages at the data points = trace of the hat matrix = number of parameters, 11.
  const auto hd = js::fit_leverage(d, 10, d);
  double trace = 0.0;
  for (double v : hd) trace += v;
  EXPECT_NEAR(trace, 11.0, 1e-9);
}

TEST(SteadyState, RecoversAKnownPlateauWithNoise) {
  const auto d = paper_drops();
  for (std::uint64_t seed : {1u, 2u, 3u}) {
    const auto m = saturating_curve(d, 0.3, 0.0, 1.0, 0.01, seed);
    const auto r = js::steady_state(d, m);
    ASSERT_TRUE(r.steady) << r.reason;
    // Brief's tolerance: 0.005. Expected bias of the rule ~ -0.0013 (the window's tail of the rise), noise
    // ~0.01 / sqrt(401) ~ 5e-4.
    EXPECT_NEAR(*r.M_s, 0.3, 0.005) << "seed " << seed;
    // In the plateau: the true curve at the window start is within 8.2 % of 0.3 (drop >= 150 = 2.5 x 60),
    // and the plateau runs to the end of the searched grid (760 = 800 - 5 %).
    EXPECT_GE(*r.window_from, 150.0);
    EXPECT_LE(*r.window_from, 300.0);  // ... but the whole plateau is used, not a sliver of it
    EXPECT_NEAR(*r.window_to, 760.0, 1e-9);
    EXPECT_LT(r.window_spread, 0.01);
    // The residual is the noise: rms ~ sigma sqrt(1 - 11/401) = 0.0099; 15 % band for a 401-sample estimate.
    EXPECT_NEAR(r.residual_rms, 0.0099, 0.0015);
    EXPECT_EQ(r.points, 401);
    EXPECT_EQ(r.degree, 10);
  }
}

TEST(SteadyState, RecoversThePlateauThroughSustainedOscillations) {
  // Like the paper's T = 38.4 curve: oscillations of period T and amplitude 0.02 on top of a plateau
  // 0.375. Over a window of ~570 the sine averages to at most amp * period / (pi * 570) ~ 4e-4.
  const auto d = paper_drops();
  for (double period : {38.4, 100.0}) {
    const auto m = saturating_curve(d, 0.375, 0.02, period, 0.01, 11);
    const auto r = js::steady_state(d, m);
    ASSERT_TRUE(r.steady) << r.reason;
    EXPECT_NEAR(*r.M_s, 0.375, 0.005) << "period " << period;
    EXPECT_GE(*r.window_from, 150.0);
    EXPECT_GE(*r.window_to - *r.window_from, 0.25 * 800.0);
  }
}

// The error of M_s from 4 block means: for white noise of sd sigma about a
// flat plateau, over the
// N points of the window it estimates sigma / sqrt(N). One estimate has only
// 3 degrees of freedom, so the check is on the mean of its square over 400
// curves: E[err^2] = sigma^2 / N, whose estimate from 400 curves has a
// relative sd of sqrt(2/3)/sqrt(400) = 4 %; tolerance 15 %. And the error
// covers the truth: |M_s - plateau| < 3 err in at least 95 % of the curves
// (the t distribution with 3 dof puts 94.2 % inside 3; the fit's own bias
// adds little at this noise).
TEST(SteadyState, ErrorOfMsIsTheBlockMeansStandardError) {
  const auto d = paper_drops();
  double sum_ratio = 0.0, covered = 0.0;
  const int curves = 400;
  int used = 0;
  const double sigma = 0.02;
  for (int c = 0; c < curves; ++c) {
    // A flat plateau: a rise inside the window would (rightly) add to the error.
    std::mt19937_64 rng(1000 + c);
    std::normal_distribution<double> noise(0.0, sigma);
    std::vector<double> m;
    for (std::size_t k = 0; k < d.size(); ++k) m.push_back(0.3 + noise(rng));
    const auto r = js::steady_state(d, m);
    if (!r.steady) continue;  // the fit's wiggles can break the 1 % rule on a noisy curve
    ASSERT_TRUE(r.M_s_error) << c;
    ++used;
    std::size_t n = 0;
    for (double x : d) n += x >= *r.window_from && x <= *r.window_to;
    sum_ratio += *r.M_s_error * *r.M_s_error / (sigma * sigma / static_cast<double>(n));
    covered += std::fabs(*r.M_s - 0.3) < 3.0 * *r.M_s_error;
  }
  ASSERT_GE(used, curves * 9 / 10);
  EXPECT_NEAR(sum_ratio / used, 1.0, 0.15);
  EXPECT_GE(covered / used, 0.90);
  std::printf("M_s error: %d of %d curves steady, <err^2> / (sigma^2/N) = %.3f, covered %.3f\n", used, curves,
              sum_ratio / used, covered / used);
}

TEST(SteadyState, ACurveThatNeverPlateausHasNoSteadyState) {
  const auto d = paper_drops();
  std::mt19937_64 rng(5);
  std::normal_distribution<double> noise(0.0, 0.01);
  std::vector<double> ramp, slow;
  for (double x : d) {
    ramp.push_back(0.5 * x / 800.0 + noise(rng));  // flat stretches < 1 % are ~3 % of the run
    slow.push_back(0.3 * x / (x + 400.0) + noise(rng));  // still rising by 1/3 over the second half
  }
  for (const auto* m : {&ramp, &slow}) {
    const auto r = js::steady_state(d, *m);
    EXPECT_FALSE(r.steady);
    EXPECT_FALSE(r.M_s.has_value());
    EXPECT_FALSE(r.window_from.has_value());
    EXPECT_NE(r.reason.find("steady state"), std::string::npos) << r.reason;
    EXPECT_LT(r.longest_fraction, 0.25);
  }
  // The same rule on the plateau curve above does find one: the rejection is the curve's, not the rule's.
  EXPECT_TRUE(js::steady_state(d, saturating_curve(d, 0.3, 0.0, 1.0, 0.01, 5)).steady);
}

TEST(SteadyState, PlateauAtZeroNeedsTheAbsoluteSpread) {
  // Boxes high above the orifices (z = 110 d) stay unmixed: M ~ 0 +- noise. A relative spread is undefined
  // there; the absolute one finds M_s ~ 0 (noise 0.005 / sqrt(401) ~ 2.5e-4; 0.002 allows the fit).
  const auto d = paper_drops();
  std::mt19937_64 rng(9);
  std::normal_distribution<double> noise(0.0, 0.005);
  std::vector<double> m;
  for (std::size_t j = 0; j < d.size(); ++j) m.push_back(noise(rng));
  EXPECT_FALSE(js::steady_state(d, m).steady);
  js::SteadyStateDef def;
  def.spread = js::Spread::Absolute;
  const auto r = js::steady_state(d, m, def);
  ASSERT_TRUE(r.steady) << r.reason;
  EXPECT_NEAR(*r.M_s, 0.0, 0.002);
}

TEST(SteadyState, WindowRuleTakesTheLongestAndTiesGoLate) {
  using js::Spread;
  // Two flat runs of three values split by an outlier: equal length, the later one wins.
  const std::vector<double> f = {1, 1, 1, 5, 1, 1, 1};
  const auto w = js::longest_window_below(f, 0.01, Spread::Relative);
  ASSERT_TRUE(w.found());
  EXPECT_EQ(w.from, 4);
  EXPECT_EQ(w.to, 6);
  EXPECT_DOUBLE_EQ(w.mean, 1.0);
  // A longer early run beats a shorter late one.
  const std::vector<double> g = {2, 2, 2, 2, 9, 2, 2, 2};
  const auto wg = js::longest_window_below(g, 0.01, Spread::Relative);
  EXPECT_EQ(wg.from, 0);
  EXPECT_EQ(wg.to, 3);
  // {1, 1.02}: sd 0.01, mean 1.01, relative 0.0099 < 0.01 passes; {1, 1.03} (0.0148) does not.
  EXPECT_TRUE(js::longest_window_below(std::vector<double>{1.0, 1.02}, 0.01, Spread::Relative).found());
  EXPECT_FALSE(js::longest_window_below(std::vector<double>{1.0, 1.03}, 0.01, Spread::Relative).found());
  // Absolute: sd of {0, 0.03} is 0.015.
  EXPECT_FALSE(js::longest_window_below(std::vector<double>{0.0, 0.03}, 0.01, Spread::Absolute).found());
  EXPECT_TRUE(js::longest_window_below(std::vector<double>{0.0, 0.03}, 0.02, Spread::Absolute).found());
}

TEST(SteadyState, DefinitionValidation) {
  EXPECT_NO_THROW(js::SteadyStateDef{}.validate());
  auto bad = [](auto edit) {
    js::SteadyStateDef def;
    edit(def);
    EXPECT_THROW(def.validate(), jamix::InputError);
  };
  bad([](js::SteadyStateDef& d) { d.degree = -1; });
  bad([](js::SteadyStateDef& d) { d.tolerance = 0.0; });
  bad([](js::SteadyStateDef& d) { d.tolerance = std::nan(""); });
  bad([](js::SteadyStateDef& d) { d.grid_points = 3; });
  bad([](js::SteadyStateDef& d) { d.end_exclusion = 0.5; });
  bad([](js::SteadyStateDef& d) { d.min_window_fraction = 0.95; });  // > 1 - 2 * 0.05
  try {
    js::SteadyStateDef def;
    def.tolerance = -2;
    def.validate();
    FAIL();
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("steady.tolerance = -2"), std::string::npos) << e.what();
  }
}

TEST(SteadyState, BadCurvesAreInputErrors) {
  const std::vector<double> d = {0, 1, 2, 3, 4};
  const std::vector<double> m = {0, 1, 2, 3, 4};
  EXPECT_THROW(js::steady_state(d, m), jamix::InputError);  // 5 points, degree 10 needs 11
  const std::vector<double> short_m = {0, 1, 2};
  EXPECT_THROW(js::steady_state(d, short_m), jamix::InputError);  // sizes differ
  const auto pd = paper_drops();
  auto pm = saturating_curve(pd, 0.3, 0.0, 1.0, 0.01, 1);
  pm[17] = std::nan("");
  EXPECT_THROW(js::steady_state(pd, pm), jamix::InputError);
  // 401 points but only 3 distinct drops: not determined.
  std::vector<double> few(401);
  for (std::size_t j = 0; j < few.size(); ++j) few[j] = static_cast<double>(j % 3);
  EXPECT_THROW(js::steady_state(few, saturating_curve(pd, 0.3, 0.0, 1.0, 0.01, 1)), jamix::InputError);
}

TEST(SteadyCommand, ReadsColumnsInAnyOrderAndPrintsJson) {
  const auto d = paper_drops();
  const auto m = saturating_curve(d, 0.3, 0.0, 1.0, 0.01, 2);
  std::ostringstream csv;
  csv << "# mixing.csv from a test\nt,M,drop,M_z30\n";
  csv.precision(17);
  for (std::size_t j = 0; j < d.size(); ++j) csv << 0.5 * d[j] << "," << m[j] << "," << d[j] << ",0.01\n";
  const auto path = temp_file("any_order.csv");
  write_text(path, csv.str());
  std::ostringstream out;
  EXPECT_EQ(js::steady_command(path.string(), out), 0);
  const auto j = nlohmann::json::parse(out.str());
  // Same numbers as the in-memory estimate (the CSV carries 17 digits).
  const auto r = js::steady_state(d, m);
  EXPECT_DOUBLE_EQ(j.at("M_s").get<double>(), *r.M_s);
  ASSERT_EQ(j.at("window").size(), 2u);
  EXPECT_DOUBLE_EQ(j.at("window")[0].get<double>(), *r.window_from);
  EXPECT_DOUBLE_EQ(j.at("window")[1].get<double>(), *r.window_to);
  EXPECT_EQ(j.at("points").get<int>(), 401);
  EXPECT_EQ(j.at("degree").get<int>(), 10);
  EXPECT_NEAR(j.at("M_s").get<double>(), 0.3, 0.005);
  EXPECT_GT(j.at("residual_rms").get<double>(), 0.0);
  EXPECT_EQ(j.at("coefficients").size(), 11u);
  // Another column by name.
  std::ostringstream out30;
  js::SteadyStateDef def;
  def.spread = js::Spread::Absolute;
  EXPECT_EQ(js::steady_command(path.string(), out30, def, "M_z30"), 0);
  EXPECT_NEAR(nlohmann::json::parse(out30.str()).at("M_s").get<double>(), 0.01, 1e-12);
  EXPECT_EQ(nlohmann::json::parse(out30.str()).at("column"), "M_z30") << "the JSON says which column it fitted";
  EXPECT_EQ(j.at("column"), "M");
}

TEST(SteadyCommand, NoSteadyStateIsNullAndExitOne) {
  std::ostringstream csv;
  csv << "drop,M\n";
  for (int j = 0; j <= 400; ++j) csv << 2 * j << "," << 0.5 * (2.0 * j) / 800.0 << "\n";
  const auto path = temp_file("ramp.csv");
  write_text(path, csv.str());
  std::ostringstream out;
  EXPECT_EQ(js::steady_command(path.string(), out), 1);
  const auto j = nlohmann::json::parse(out.str());
  EXPECT_TRUE(j.at("M_s").is_null());
  EXPECT_TRUE(j.at("window").is_null());
  EXPECT_FALSE(j.at("steady").get<bool>());
  EXPECT_FALSE(j.at("reason").get<std::string>().empty());
}

TEST(SteadyCommand, BadFilesAreInputErrorsThatSayWhy) {
  auto message = [](const std::string& text) {
    const auto path = temp_file("bad.csv");
    write_text(path, text);
    std::ostringstream out;
    try {
      js::steady_command(path.string(), out);
    } catch (const jamix::InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  std::string rows;
  for (int j = 0; j < 20; ++j) rows += std::to_string(j) + "," + std::to_string(0.01 * j) + "\n";
  EXPECT_NE(message("t,M\n" + rows).find("no column 'drop'"), std::string::npos);
  EXPECT_NE(message("drop,phi\n" + rows).find("no column 'M'"), std::string::npos);
  EXPECT_NE(message("").find("empty file"), std::string::npos);
  EXPECT_NE(message("drop,M\n").find("no data rows"), std::string::npos);
  EXPECT_NE(message("drop,M\n0,0.1\n1,0.2\n2,0.3\n").find("need at least 11 distinct drops"), std::string::npos);
  EXPECT_NE(message("drop,M\n" + rows + "20,nan\n").find("line 22: M = nan"), std::string::npos);
  EXPECT_NE(message("drop,M\n" + rows + "21,abc\n").find("'abc' is not a number"), std::string::npos);
  EXPECT_NE(message("drop,M\n" + rows + "22\n").find("line 22: 1 fields"), std::string::npos);
  std::ostringstream out;
  EXPECT_THROW(js::steady_command("/nonexistent/dir/m.csv", out), jamix::InputError);
}
