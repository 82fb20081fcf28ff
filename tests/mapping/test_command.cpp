// `jamix lyapunov --samples FILE.csv` as the CLI calls it.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "jamix/dem/errors.hpp"
#include "jamix/mapping/command.hpp"
#include "scratch.hpp"

using namespace jamix::mapping;

namespace {
std::string temp_file(const std::string& name, const std::string& text) {
  const auto dir = jamix::test::scratch_root() / "mapping";
  std::filesystem::create_directories(dir);
  const auto path = dir / name;
  std::ofstream(path) << text;
  return path.string();
}
}  // namespace

TEST(LyapunovCommand, PrintsJsonForLogisticSamples) {
  // 5000 samples of the r = 4 logistic orbit, columns in a different order,
  // one state. Expected lambda = ln 2 (local quadratic fit is exact here).
  std::ostringstream csv;
  csv.precision(17);
  csv << "x_next,x\n";
  double x = 0.2345;
  for (int k = 0; k < 5000; ++k) {
    const double y = 4.0 * x * (1.0 - x);
    csv << y << ',' << x << '\n';
    x = y;
  }
  const std::string path = temp_file("logistic.csv", csv.str());
  std::ostringstream out;
  const int rc = lyapunov_command(path, out);
  EXPECT_EQ(rc, 0);
  const auto j = nlohmann::json::parse(out.str());
  ASSERT_TRUE(j.contains("lambda") && j.contains("stderr") && j.contains("samples"));
  EXPECT_EQ(j["samples"].get<int>(), 5000);
  const double stderr_total = j["stderr"].get<double>();
  EXPECT_GT(stderr_total, 0.0);
  EXPECT_NEAR(j["lambda"].get<double>(), std::log(2.0), 4.0 * stderr_total);
  EXPECT_TRUE(j["bandwidth"].is_number());
  EXPECT_TRUE(j["valid"].get<bool>());
  EXPECT_TRUE(j.contains("transitions"));  // the samples chain into an orbit
  std::filesystem::remove(path);
}

TEST(LyapunovCommand, TwoStatesGivePerStateBandwidths) {
  std::ostringstream csv;
  csv.precision(17);
  csv << "x,x_next,state\n";
  double x = 0.2345;
  for (int k = 0; k < 4000; ++k) {
    const int state = (k / 7) % 2;  // blocks of 7 cycles
    const double y = state == 0 ? 4.0 * x * (1.0 - x) : x * (3.0 - 4.0 * x) * (3.0 - 4.0 * x);
    csv << x << ',' << y << ',' << state << '\n';
    x = y;
  }
  const std::string path = temp_file("two_states.csv", csv.str());
  std::ostringstream out;
  EXPECT_EQ(lyapunov_command(path, out), 0);
  const auto j = nlohmann::json::parse(out.str());
  ASSERT_TRUE(j["bandwidth"].is_array());
  EXPECT_EQ(j["bandwidth"].size(), 2u);
  EXPECT_EQ(j["states"].size(), 2u);
  std::filesystem::remove(path);
}

TEST(LyapunovCommand, InputErrorsPropagate) {
  std::ostringstream out;
  EXPECT_THROW(lyapunov_command("/nonexistent/samples.csv", out), jamix::InputError);
  const std::string path = temp_file("bad.csv", "x,next\n0.1,0.2\n");
  EXPECT_THROW(lyapunov_command(path, out), jamix::InputError);
  std::filesystem::remove(path);
  EXPECT_TRUE(out.str().empty());  // nothing printed before the error
}
