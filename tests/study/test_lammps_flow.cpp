// A small version of the flow-rate comparison against LAMMPS (docs/validation.md):
// jamix runs tests/data/lammps_flow_small/scene.toml (two orifices of 4 d,
// quasi-3D, ~900 grains, 40 tau) and its flow rate per orifice must agree
// with LAMMPS's run of the exported scene (committed lammps_summary.json).
// The two runs start from the same packing but diverge chaotically, so they
// agree statistically: within 3 combined standard errors (block means over
// 10 sub-windows, flow.hpp), i.e. a false alarm rate of about 0.3 % per
// orifice, and within 15 % (the small run's counting error is ~4 % each).
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "jamix/study/cli/commands.hpp"
#include "jamix/study/run/run.hpp"
#include "jamix/study/run/scene.hpp"
#include "scratch.hpp"

namespace {

namespace fs = std::filesystem;

TEST(LammpsFlow, SmallSiloAgreesWithLammps) {
  const std::string data = std::string(JAMIX_TEST_DATA_DIR) + "/lammps_flow_small/";
  const auto scene = jamix::study::read_scene_file(data + "scene.toml");
  const fs::path out = jamix::test::scratch_dir("lammps_small");
  jamix::study::RunConfig config;
  config.out = out.string();
  config.quiet = true;
  std::ostringstream log;
  ASSERT_EQ(jamix::study::run_scene(scene, config, log), 0) << log.str();

  std::ostringstream report;
  const int status = jamix::study::compare_flow_command(out.string(), data + "lammps_summary.json", 0.15, report);
  const auto result = nlohmann::json::parse(report.str());
  for (const auto& row : result["orifices"]) {
    SCOPED_TRACE(row.dump());
    EXPECT_LT(row["sigmas"].get<double>(), 3.0);
    EXPECT_LT(row["relative"].get<double>(), 0.15);
  }
  std::printf("%s\n", report.str().c_str());
  // compare-flow's own verdict uses 2 sigma: report it, but the test's bound is the 3 sigma above.
  (void)status;
  fs::remove_all(out);
}

TEST(LammpsFlow, ComparisonRejectsADifferentFlow) {
  // The must-fail case: a reference with the flow scaled by 1.3 is refused.
  const std::string data = std::string(JAMIX_TEST_DATA_DIR) + "/lammps_flow_small/";
  std::ifstream in(data + "lammps_summary.json");
  nlohmann::json ref = nlohmann::json::parse(in);
  nlohmann::json scaled = ref;
  for (auto& r : scaled["flow_rate"]) r = r.get<double>() * 1.3;
  scaled["flow_rate_total"] = ref["flow_rate_total"].get<double>() * 1.3;
  const fs::path dir = jamix::test::scratch_dir("compare_flow");
  std::ofstream(dir / "a.json") << ref.dump();
  std::ofstream(dir / "b.json") << scaled.dump();
  std::ostringstream same, differ;
  EXPECT_EQ(jamix::study::compare_flow_command((dir / "a.json").string(), (dir / "a.json").string(), 0.05, same), 0);
  EXPECT_EQ(jamix::study::compare_flow_command((dir / "a.json").string(), (dir / "b.json").string(), 0.05, differ), 1);
  fs::remove_all(dir);
}

}  // namespace
