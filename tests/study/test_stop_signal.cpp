// A run asked to stop (SIGTERM, as a job scheduler or `kill` sends it; SIGINT
// from Ctrl-C is handled the same way) writes a checkpoint where it is and
// exits with status 4, and `--resume` goes on from there (study/run/stop_request.hpp).
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <utility>

#include "cli.hpp"
#include "scratch.hpp"

#ifdef JAMIX_BINARY
namespace {

namespace fs = std::filesystem;

// The 2D silo of test_early_checks.cpp, run long enough (5000 tau, minutes)
// to be still running when the signal comes after 3 s, in its fill or its
// discharge: both must stop the same way.
std::string long_tiny_scene() {
  return "name = \"tiny\"\nseed = 3\n"
         "[silo]\norifices = 3\norifice_width = 5.0\nspacing = 8.0\nedge = 5.0\nthickness = 0.0\nfill_height = 8.0\n"
         "[contact]\nkn = 2e4\n"
         "[integration]\nduration = 5000.0\n"
         "[fill]\nke_threshold = 1e-4\n"
         "[mixing]\nheights = [3.0]\nbox_width = 8.0\n"
         "[output]\npicture_width = 300\n";
}

// Runs `jamix ARGS` and sends it SIGTERM after `seconds` (timeout keeps its exit status).
std::pair<int, std::string> jamix_terminated_after(int seconds, const std::string& args) {
  return jamix::test::run_jamix(args, "timeout --preserve-status -s TERM " + std::to_string(seconds) + " ");
}

TEST(StopSignal, ATerminatedRunCheckpointsWhereItIsAndResumes) {
  const fs::path dir = jamix::test::scratch_dir("stop_signal");
  std::ofstream(dir / "scene.toml") << long_tiny_scene();
  const std::string run = "run " + (dir / "scene.toml").string() + " --quiet --out " + (dir / "out").string();

  const auto [status, out] = jamix_terminated_after(3, run);
  EXPECT_EQ(status, 4) << out;  // stopped, to be resumed (not killed: that would be -1)
  EXPECT_NE(out.find("stopped by signal 15"), std::string::npos) << out;
  EXPECT_NE(out.find("--resume"), std::string::npos) << out;
  ASSERT_TRUE(fs::exists(dir / "out" / "checkpoint.jck")) << out;
  EXPECT_FALSE(fs::exists(dir / "out" / "summary.json"));  // not finished

  const auto [again, out2] = jamix_terminated_after(3, run + " --resume");
  EXPECT_EQ(again, 4) << out2;
  EXPECT_NE(out2.find("resuming"), std::string::npos) << out2;
  EXPECT_NE(out2.find("stopped by signal 15"), std::string::npos) << out2;
  fs::remove_all(dir);
}

// The kinematic model reads the same request (its loop is its own).
TEST(StopSignal, ATerminatedKinematicRunCheckpointsToo) {
  const fs::path dir = jamix::test::scratch_dir("stop_signal_kinematic");
  std::ofstream(dir / "scene.toml") << "fidelity = \"kinematic\"\n" << long_tiny_scene();
  const std::string run = "run " + (dir / "scene.toml").string() + " --quiet --out " + (dir / "out").string() +
                          " --set integration.duration=1e6";
  const auto [status, out] = jamix_terminated_after(3, run);
  EXPECT_EQ(status, 4) << out;
  EXPECT_NE(out.find("stopped by signal 15"), std::string::npos) << out;
  EXPECT_TRUE(fs::exists(dir / "out" / "checkpoint.jck")) << out;
  fs::remove_all(dir);
}

}  // namespace
#endif
