// A run's mixing curve and its window mean (study/analysis/mixing_curve.hpp),
// and `jamix compare-mixing` on hand-made curves whose means and block
// errors are worked out by hand.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <sstream>
#include <vector>

#include "jamix/dem/errors.hpp"
#include "jamix/study/analysis/mixing_curve.hpp"
#include "jamix/study/cli/commands.hpp"
#include "scratch.hpp"

namespace {

namespace fs = std::filesystem;
using jamix::study::MixingCurve;

// Rows at drop 0, 1, ..., 19 d; M_z4 = `low` on rows 0..11 and `high` on 12..19
// (so the window [4, 19] d holds 8 of each), M_z8 = 0.05 throughout.
fs::path write_run(const std::string& name, double low = 0.1, double high = 0.3) {
  const fs::path dir = jamix::test::scratch_dir(name);
  std::ofstream f(dir / "mixing.csv");
  f << "t,drop,M,M_z4,M_z8\n";
  for (int i = 0; i < 20; ++i) {
    const double m = i < 12 ? low : high;  // the window [4, 19] holds rows 4..19: 8 low, 8 high
    f << i * 10.0 << "," << i << "," << m << "," << m << ",0.05\n";
  }
  return dir;
}

TEST(MixingCurve, WindowMeanAndBlockErrorAsWorkedOutByHand) {
  const MixingCurve c = jamix::study::read_mixing_csv((write_run("mixing_curve_a") / "mixing.csv").string());
  ASSERT_EQ(c.heights, (std::vector<double>{4.0, 8.0}));
  ASSERT_EQ(c.drop.size(), 20u);
  // Rows 4..19 (16 rows), 4 blocks of 4: means 0.1, 0.1, 0.3, 0.3; mean 0.2; block sd
  // sqrt(4 x 0.01 / 3) = 0.11547, error sd / 2 = 0.057735.
  const auto w = jamix::study::mixing_window(c, 0, 4.0, 19.0);
  EXPECT_EQ(w.rows, 16);
  EXPECT_NEAR(w.mean, 0.2, 1e-12);
  EXPECT_NEAR(w.error, std::sqrt(0.04 / 3.0) / 2.0, 1e-12);
  // A constant curve has no error.
  const auto flat = jamix::study::mixing_window(c, 1, 4.0, 19.0);
  EXPECT_NEAR(flat.mean, 0.05, 1e-12);
  EXPECT_NEAR(flat.error, 0.0, 1e-12);
  // Too short a window for 4 blocks is refused, not averaged.
  EXPECT_THROW(jamix::study::mixing_window(c, 0, 4.0, 10.0), jamix::InputError);  // 7 rows < 8
  EXPECT_THROW(jamix::study::mixing_window(c, 2, 4.0, 19.0), jamix::InputError);  // no third height
}

TEST(MixingCurve, ACutLastLineIsDroppedButABrokenRowIsRefused) {
  const fs::path dir = jamix::test::scratch_dir("mixing_curve_cut");
  {
    std::ofstream f(dir / "mixing.csv");
    f << "t,drop,M,M_z4\n0,0,0,0\n1,1,0.1,0.1\n2,2,0.2,0.1";  // the crash cut the last row inside a number
  }
  EXPECT_EQ(jamix::study::read_mixing_csv((dir / "mixing.csv").string()).drop.size(), 2u);
  {
    std::ofstream f(dir / "mixing.csv");
    f << "t,drop,M,M_z4\n0,0,0,0\n1,1,0.1,x\n";
  }
  try {
    jamix::study::read_mixing_csv((dir / "mixing.csv").string());
    FAIL() << "a field that is not a number was read";
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("line 3: 'x' is not a number"), std::string::npos) << e.what();
  }
  {
    std::ofstream f(dir / "mixing.csv");
    f << "t,drop,M,M_z4\n0,0,0,0\n1,1,0.1\n2,2,0.2,0.2\n";
  }
  try {
    jamix::study::read_mixing_csv((dir / "mixing.csv").string());
    FAIL() << "a row with a missing field was read";
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("line 3: 3 fields, the header has 4"), std::string::npos) << e.what();
  }
}

// compare-mixing's definition, with the arguments these tests vary.
jamix::study::CompareMixingDef compare(std::vector<std::string> runs, std::vector<double> heights, double from, double to,
                                       std::vector<std::string> labels = {}) {
  jamix::study::CompareMixingDef def;
  def.runs = std::move(runs), def.heights = std::move(heights), def.from = from, def.to = to;
  def.labels = std::move(labels);
  return def;
}

TEST(MixingCurve, CompareMixingTabulatesEachRunAndDrawsThem) {
  const fs::path a = write_run("mixing_curve_run_a"), b = write_run("mixing_curve_run_b", 0.2, 0.2);
  const fs::path png = jamix::test::scratch_dir("mixing_curve_png") / "M.png";
  const fs::path profile = png.parent_path() / "profile.png";
  std::ostringstream out;
  auto def = compare({a.string(), b.string()}, {4.0}, 4.0, 19.0, {"contiguous", "centered"});
  def.png = png.string(), def.profile_png = profile.string();
  ASSERT_EQ(jamix::study::compare_mixing_command(def, out), 0);
  const std::string t = out.str();
  EXPECT_NE(t.find("| contiguous | 19.0 | 0.200 +- 0.058 |"), std::string::npos) << t;
  EXPECT_NE(t.find("| centered | 19.0 | 0.200 +- 0.000 |"), std::string::npos) << t;
  EXPECT_GT(fs::file_size(png), 1000u);
  EXPECT_GT(fs::file_size(profile), 1000u);
  EXPECT_NE(t.find("wrote " + profile.string()), std::string::npos) << t;
  // Without labels, each run is named by its folder, given with a trailing slash or as its mixing.csv.
  std::ostringstream named;
  ASSERT_EQ(jamix::study::compare_mixing_command(compare({a.string() + "/", (b / "mixing.csv").string()}, {4.0}, 4.0, 1e30),
                                                 named),
            0);
  EXPECT_NE(named.str().find("| " + a.filename().string() + " | 19.0 |"), std::string::npos) << named.str();
  EXPECT_NE(named.str().find("| " + b.filename().string() + " | 19.0 |"), std::string::npos) << named.str();
  EXPECT_NE(named.str().find("each run's end"), std::string::npos) << named.str();
  // Two runs of one folder name under different parents are named with their parents, to tell them apart.
  const fs::path twins = jamix::test::scratch_dir("mixing_curve_twins");
  for (const char* parent : {"sp_a", "sp_b"}) {
    fs::create_directories(twins / parent / "H80_s1");
    fs::copy_file(a / "mixing.csv", twins / parent / "H80_s1" / "mixing.csv");
  }
  std::ostringstream twin_names;
  ASSERT_EQ(jamix::study::compare_mixing_command(
                compare({(twins / "sp_a/H80_s1").string(), (twins / "sp_b/H80_s1").string()}, {4.0}, 4.0, 19.0),
                twin_names),
            0);
  EXPECT_NE(twin_names.str().find("| sp_a/H80_s1 | 19.0 |"), std::string::npos) << twin_names.str();
  EXPECT_NE(twin_names.str().find("| sp_b/H80_s1 | 19.0 |"), std::string::npos) << twin_names.str();
  fs::remove_all(twins);
  // A height one run lacks is named, with the heights it has.
  try {
    std::ostringstream o;
    jamix::study::compare_mixing_command(compare({a.string()}, {6.0}, 4.0, 19.0), o);
    FAIL() << "a missing height was accepted";
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no boxes at z = 6 d (it has 4, 8)"), std::string::npos) << e.what();
  }
}

// mixing_boxes.csv: two heights of three boxes; box k at z = 4 d holds phi = 1 - 0.1 k on
// rows 0..11 and 1 - 0.2 k on 12..19, so over [4, 19] d its mean is 1 - 0.15 k with the
// block error of a 0.1 k step (as M_z4 above: sqrt(4 (0.05 k)^2 / 3) / 2).
TEST(MixingCurve, BoxFractionsAreReadPerBoxAndTabulated) {
  const fs::path a = write_run("mixing_boxes_run");
  {
    std::ofstream f(a / "mixing_boxes.csv");
    f << "t,drop,phi_z4_o1,phi_z4_o2,phi_z4_o3,phi_z8_o1,phi_z8_o2,phi_z8_o3\n";
    for (int i = 0; i < 20; ++i) {
      f << i * 10.0 << "," << i;
      for (int k = 1; k <= 3; ++k) f << "," << (i < 12 ? 1.0 - 0.1 * k : 1.0 - 0.2 * k);
      f << ",1,1,1\n";
    }
  }
  const auto boxes = jamix::study::read_mixing_boxes_csv((a / "mixing_boxes.csv").string());
  ASSERT_EQ(boxes.heights, (std::vector<double>{4.0, 8.0}));
  ASSERT_EQ(boxes.orifices, 3);
  for (int k = 1; k <= 3; ++k) {
    const auto w = jamix::study::mixing_window(jamix::study::box_curve(boxes, k), 0, 4.0, 19.0);
    EXPECT_NEAR(w.mean, 1.0 - 0.15 * k, 1e-12) << "box " << k;
    EXPECT_NEAR(w.error, std::sqrt(4.0 * 0.0025 * k * k / 3.0) / 2.0, 1e-12) << "box " << k;
  }
  EXPECT_THROW(jamix::study::box_curve(boxes, 4), jamix::InputError);
  const fs::path b = write_run("mixing_boxes_none");  // a run from before mixing_boxes.csv
  std::ostringstream out;
  auto def = compare({a.string(), b.string()}, {4.0}, 4.0, 19.0, {"with", "without"});
  def.boxes = true;
  ASSERT_EQ(jamix::study::compare_mixing_command(def, out), 0);
  EXPECT_NE(out.str().find("| run | box 1 | box 2 | box 3 |\n|---|---|---|---|\n| with | 0.850 +- 0.029 | 0.700 +- 0.058 | 0.550 +- 0.087 |"), std::string::npos)
      << out.str();
  EXPECT_NE(out.str().find("| without | no mixing_boxes.csv"), std::string::npos) << out.str();
  // Columns out of order are refused by name.
  std::ofstream(b / "mixing_boxes.csv") << "t,drop,phi_z4_o1,phi_z4_o3\n0,0,1,1\n";
  try {
    jamix::study::read_mixing_boxes_csv((b / "mixing_boxes.csv").string());
    FAIL() << "a file with orifice 2 missing was read";
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("column 'phi_z4_o3': expected orifice 2 next"), std::string::npos) << e.what();
  }
}

}  // namespace

namespace {

// An AR(1) series x_{i+1} = phi x_i + e_i with unit normal e: tau_int = (1 + phi) / (2 (1 - phi)) rows exactly, and
// the variance of x is 1 / (1 - phi^2). Started from its stationary distribution.
std::vector<double> ar1(double phi, std::size_t n, std::mt19937_64& rng) {
  std::normal_distribution<double> e(0.0, 1.0);
  std::vector<double> x(n);
  x[0] = e(rng) / std::sqrt(1.0 - phi * phi);
  for (std::size_t i = 1; i < n; ++i) x[i] = phi * x[i - 1] + e(rng);
  return x;
}

}  // namespace

// The estimator against the exact tau_int of AR(1) series, and the error of the mean it gives (the estimated sd and
// tau of each series) against the spread of the means of many independent series. The naive error sd / sqrt(N),
// which a broken estimator (tau stuck at 1/2) would give, must fail the same comparison.
TEST(MixingCurve, AutocorrelationTimeOfAr1SeriesAndTheErrorOfTheirMean) {
  const double phi = 0.9, tau_exact = (1.0 + phi) / (2.0 * (1.0 - phi));  // 9.5 rows
  const std::size_t n = 4000, series = 200;
  std::mt19937_64 rng(12345);
  double tau_sum = 0.0, mean_sum = 0.0, mean_sq = 0.0, error_sum = 0.0, naive_sum = 0.0;
  int converged = 0;
  for (std::size_t s = 0; s < series; ++s) {
    const std::vector<double> x = ar1(phi, n, rng);
    const auto a = jamix::study::integrated_autocorrelation(x);
    tau_sum += a.tau;
    converged += a.converged;
    double m = 0.0, var = 0.0;
    for (double v : x) m += v;
    m /= static_cast<double>(n);
    for (double v : x) var += (v - m) * (v - m);
    var /= static_cast<double>(n - 1);
    mean_sum += m, mean_sq += m * m;
    error_sum += std::sqrt(var * 2.0 * a.tau / n);  // what window_correlation reports as the error
    naive_sum += std::sqrt(var / n);
  }
  EXPECT_EQ(converged, static_cast<int>(series));
  // Over 200 series the mean tau has a relative sd of about sqrt(2 (2 W + 1) / N) / sqrt(200) = 1.5 % (W ~ 48 rows);
  // the estimate is biased low by the mean's subtraction, about 2 tau / N x W / tau ~ 2.4 %, and by the window's
  // cut, ~exp(-5): 10 % is over 5 sd beyond the bias.
  EXPECT_NEAR(tau_sum / series, tau_exact, 0.10 * tau_exact);
  const double spread = std::sqrt((mean_sq - mean_sum * mean_sum / series) / (series - 1));
  // The spread of 200 means has a relative sd of 1 / sqrt(2 x 199) = 5 %: 15 % is 3 sd.
  EXPECT_NEAR(error_sum / series, spread, 0.15 * spread);
  EXPECT_GT(std::fabs(naive_sum / series - spread), 0.15 * spread) << "the must-fail case: iid errors, 4.4x too small";
  // White noise: tau = 1/2.
  std::normal_distribution<double> e(0.0, 1.0);
  std::vector<double> white(n);
  for (double& v : white) v = e(rng);
  const auto w = jamix::study::integrated_autocorrelation(white);
  EXPECT_TRUE(w.converged);
  EXPECT_NEAR(w.tau, 0.5, 0.15);  // one series: sd ~ 0.5 sqrt(2 (2 W + 1) / N) ~ 0.03 for W ~ 3
  // A series much shorter than its correlation (tau = 99.5 rows, N = 200): the window runs out at N / 4 first.
  const auto short_run = jamix::study::integrated_autocorrelation(ar1(0.99, 200, rng));
  EXPECT_FALSE(short_run.converged);
  EXPECT_EQ(short_run.window, 50);
  // A constant series (0.05 is not exact in binary: its mean's rounding must not read as correlation).
  const auto flat = jamix::study::integrated_autocorrelation(std::vector<double>(1000, 0.05));
  EXPECT_TRUE(flat.converged);
  EXPECT_EQ(flat.tau, 0.5);
  EXPECT_THROW(jamix::study::integrated_autocorrelation(std::vector<double>(7, 1.0)), jamix::InputError);
}

// window_correlation gives the correlation in d of drop: tau_int (rows) times the rows' spacing, here 0.25 d.
TEST(MixingCurve, WindowCorrelationIsInDOfDrop) {
  std::mt19937_64 rng(7);
  const std::vector<double> x = ar1(0.8, 4000, rng);  // tau_int = 4.5 rows = 1.125 d
  MixingCurve c;
  c.heights = {4.0};
  c.M.resize(1);
  for (std::size_t i = 0; i < x.size(); ++i) {
    c.t.push_back(static_cast<double>(i));
    c.drop.push_back(0.25 * static_cast<double>(i));
    c.M[0].push_back(0.2 + 0.01 * x[i]);
  }
  const auto w = jamix::study::window_correlation(c, 0, 0.0, 1e30);
  EXPECT_TRUE(w.converged);
  EXPECT_EQ(w.rows, 4000);
  // One series of 4000 rows: tau's relative sd ~ sqrt(2 x 47 / 4000) = 15 %; 35 % is over 2 sd.
  EXPECT_NEAR(w.correlation, 1.125, 0.35 * 1.125);
  // Its error: 0.01 sd(x) sqrt(2 tau / N), sd(x) = 1 / sqrt(1 - 0.64).
  const double expected = 0.01 / std::sqrt(0.36) * std::sqrt(9.0 / 4000.0);
  EXPECT_NEAR(w.error, expected, 0.35 * expected);
  EXPECT_THROW(jamix::study::window_correlation(c, 0, 0.0, 1.0), jamix::InputError);  // 5 rows
  EXPECT_THROW(jamix::study::window_correlation(c, 1, 0.0, 1e30), jamix::InputError);  // no such height
}

namespace {

// --fit: the paper's rule on each whole curve. A saturating curve 0.3 (1 - exp(-drop / 20)) sampled every d over
// 0..400 d has a steady state; a linear ramp has none and is said to have none.
TEST(MixingCurve, CompareMixingFitGivesThePapersSteadyStateOrSaysThereIsNone) {
  const fs::path plateau = jamix::test::scratch_dir("mixing_fit_plateau"), ramp = jamix::test::scratch_dir("mixing_fit_ramp");
  {
    std::ofstream p(plateau / "mixing.csv"), r(ramp / "mixing.csv");
    p << "t,drop,M,M_z4\n";
    r << "t,drop,M,M_z4\n";
    for (int i = 0; i <= 400; ++i) {
      const double m = 0.3 * (1.0 - std::exp(-i / 20.0)), q = 0.3 * i / 400.0;
      p << i << "," << i << "," << m << "," << m << "\n";
      r << i << "," << i << "," << q << "," << q << "\n";
    }
  }
  const fs::path png = jamix::test::scratch_dir("mixing_fit_png") / "fit.png";
  auto def = compare({plateau.string(), ramp.string()}, {4.0}, 100.0, 1e30, {"plateau", "ramp"});
  def.fit = true;
  def.png = png.string();
  std::ostringstream out;
  ASSERT_EQ(jamix::study::compare_mixing_command(def, out), 0);
  const std::string t = out.str();
  // The window starts where the rise has decayed below 1 % of M_inf (the rule's bias, steady_state.hpp): M_s is
  // within 1 % of 0.3.
  const auto row = t.rfind("| plateau | ");  // the last table: M_s
  ASSERT_NE(row, std::string::npos) << t;
  EXPECT_NEAR(std::stod(t.substr(row + std::string("| plateau | ").size())), 0.3, 0.003) << t;
  EXPECT_NE(t.find("| ramp | none | longest:"), std::string::npos) << t;
  EXPECT_GT(fs::file_size(png), 1000u);
}

}  // namespace

namespace {

// A run folder holding a summary.json whose scene has silo.fill_height = H, and a mixing.csv of M(drop) at z = 4 d
// sampled every d over 0..400 d.
fs::path write_column_run(const std::string& name, double H, double (*M)(double)) {
  const fs::path dir = jamix::test::scratch_dir(name);
  std::ofstream(dir / "summary.json") << fmt::format(R"({{"scene": {{"silo": {{"fill_height": {}}}}}}})", H);
  std::ofstream f(dir / "mixing.csv");
  f << "t,drop,M,M_z4\n";
  for (int i = 0; i <= 400; ++i) f << i << "," << i << "," << M(i) << "," << M(i) << "\n";
  return dir;
}

// --column-png: M_s against each run's fill height, read from its summary.json or given by --column-height. A
// plateau near 0 (0.005 +- 0.001, slow enough for the degree-10 fit to follow) has a steady state by the
// absolute spread (sd 0.0007 < 0.01) and none by the relative one (sd / mean = 14 % > 1 %), so --spread decides
// whether its point is drawn; a ramp never has one.
TEST(MixingCurve, ColumnFigureDrawsEachRunsSteadyStateAgainstItsFillHeight) {
  const fs::path low = write_column_run("column_low", 20.0, [](double d) { return 0.005 + 0.001 * std::sin(d / 40.0); });
  const fs::path high = write_column_run("column_high", 160.0, [](double d) { return 0.3 * (1.0 - std::exp(-d / 20.0)); });
  const fs::path ramp = write_column_run("column_ramp", 80.0, [](double d) { return 0.3 * d / 400.0; });
  const fs::path png = jamix::test::scratch_dir("column_png") / "column.png";
  auto def = compare({low.string(), high.string(), ramp.string()}, {4.0}, 100.0, 1e30, {"H20", "H160", "ramp"});
  def.fit = true;
  def.column_png = png.string();
  for (const auto spread : {jamix::study::Spread::Absolute, jamix::study::Spread::Relative}) {
    def.spread = spread;
    fs::remove(png);
    std::ostringstream out;
    ASSERT_EQ(jamix::study::compare_mixing_command(def, out), 0);
    const std::string t = out.str();
    EXPECT_TRUE(fs::exists(png)) << t;
    EXPECT_NE(t.find("wrote " + png.string()), std::string::npos) << t;
    EXPECT_NE(t.find("ramp at z = 4 d"), std::string::npos) << "the ramp has no M_s: " << t;
    // The near-zero plateau: steady by the absolute spread only.
    const bool absolute = spread == jamix::study::Spread::Absolute;
    EXPECT_EQ(t.find("H20 at z = 4 d") == std::string::npos, absolute) << t;
    EXPECT_EQ(t.find("| H20 | 0.005") != std::string::npos, absolute) << t;
  }
  // The figure's points, listed in the output per box height, go by H: here the ramp (80 d) has none.
  {
    def.spread = jamix::study::Spread::Absolute;
    std::ostringstream out;
    ASSERT_EQ(jamix::study::compare_mixing_command(def, out), 0);
    EXPECT_NE(out.str().find("column figure, z = 4 d: H [d], M_s: (20, 0.005) (160, 0."), std::string::npos)
        << out.str();
  }
  // Given heights replace the summaries'; their count must match the runs', and a height must be > 0.
  def.column_heights = {25.0, 150.0, 90.0};
  std::ostringstream given;
  ASSERT_EQ(jamix::study::compare_mixing_command(def, given), 0);
  EXPECT_NE(given.str().find("M_s: (25, 0.005) (150, 0."), std::string::npos) << given.str();
  for (const std::vector<double>& bad : {std::vector<double>{20.0}, std::vector<double>{20.0, 0.0, 80.0}}) {
    def.column_heights = bad;
    std::ostringstream o;
    try {
      jamix::study::compare_mixing_command(def, o);
      ADD_FAILURE() << "--column-height of " << bad.size() << " values was accepted";
    } catch (const jamix::InputError& e) {
      EXPECT_NE(std::string(e.what()).find("--column-height"), std::string::npos) << e.what();
    }
  }
  // A mixing file is read with the scene of the folder that holds it; one in a folder without a scene must have
  // its height given, and the message says so.
  def.column_heights.clear();
  def.labels.clear();
  def.runs = {(low / "mixing.csv").string()};
  std::ostringstream in_folder;
  ASSERT_EQ(jamix::study::compare_mixing_command(def, in_folder), 0);
  EXPECT_NE(in_folder.str().find("M_s: (20, 0.005)"), std::string::npos) << in_folder.str();
  const fs::path bare = jamix::test::scratch_dir("column_bare");
  fs::copy_file(low / "mixing.csv", bare / "reading.csv", fs::copy_options::overwrite_existing);
  def.runs = {(bare / "reading.csv").string()};
  try {
    std::ostringstream o;
    jamix::study::compare_mixing_command(def, o);
    ADD_FAILURE() << "a file without a column height was accepted";
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("give --column-height"), std::string::npos) << e.what();
  }
  // Without --fit the points are the window means over [100 d, end]: every run has one, in the order of H.
  def.runs = {low.string(), high.string(), ramp.string()};
  def.labels = {"H20", "H160", "ramp"};
  def.fit = false;
  fs::remove(png);
  std::ostringstream means;
  ASSERT_EQ(jamix::study::compare_mixing_command(def, means), 0);
  EXPECT_TRUE(fs::exists(png));
  EXPECT_NE(means.str().find("H [d], M: (20, 0.005) (80, 0.1"), std::string::npos) << means.str();
  EXPECT_NE(means.str().find(") (160, 0.3"), std::string::npos) << means.str();
  EXPECT_EQ(means.str().find("no steady state"), std::string::npos) << means.str();
}

}  // namespace
