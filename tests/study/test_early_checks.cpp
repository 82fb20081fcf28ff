// Input that cannot work is refused before the fill (hours for the paper's
// scenes), with exit status 2 and a plain message naming what is wrong and
// what would do: folders that cannot be written, values out of range, scenes
// too large for the machine (issue 17). Every case here is refused at once,
// so the tests take milliseconds; none runs a simulation.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fmt/format.h>

#include <cstdio>
#include <random>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <tuple>
#include <utility>
#include <vector>

#include "jamix/dem/errors.hpp"
#include "jamix/dem/silo.hpp"
#include "jamix/dem/silo_builder.hpp"
#include "jamix/dem/world.hpp"
#include "jamix/study/run/scene.hpp"
#include "jamix/study/run/size_estimate.hpp"
#include "cli.hpp"
#include "scratch.hpp"

namespace {

namespace fs = std::filesystem;

// The estimate counts what the builder makes (the mobile grains exactly, the
// walls within a few per orifice), and a machine with less memory than it
// needs refuses the scene, saying how much each has.
TEST(SizeEstimate, CountsWhatTheBuilderMakesAndRefusesWhatCannotFit) {
  for (const std::string& extra : {std::string(), std::string("[silo]\nfloor = \"lattice\"\n")}) {
    const auto scene = jamix::study::parse_scene(
        "[integration]\nduration = 1\n" + extra + (extra.empty() ? "[silo]\n" : "") + "fill_height = 12\n", "size.toml");
    const jamix::study::SizeEstimate size = jamix::study::estimate_size(scene);
    jamix::dem::World world(jamix::dem::silo_world_def(scene.silo, scene.run));
    std::mt19937_64 rng(1);
    const jamix::dem::SiloLayout built = jamix::dem::build_silo(world, scene.silo, rng);
    EXPECT_EQ(size.mobile_grains, static_cast<double>(built.mobile_grains)) << extra;
    const double walls = static_cast<double>(built.wall_grains + built.plug_ids.size());
    EXPECT_NEAR(size.wall_grains, walls, 3.0 * 2 * (scene.silo.geometry.orifices + 1)) << extra;
    EXPECT_EQ(size.bytes(), size.grains() * jamix::study::kBytesPerGrain);
    EXPECT_NO_THROW(jamix::study::require_fits_in_memory(size, {size.bytes() * 1.01, 4.0 * size.bytes()}, scene));
    try {
      jamix::study::require_fits_in_memory(size, {size.bytes() * 0.5, 4.0 * size.bytes()}, scene);
      ADD_FAILURE() << "a scene twice the memory available was accepted";
    } catch (const jamix::InputError& e) {
      EXPECT_TRUE(std::string(e.what()).find("cannot fit") != std::string::npos) << e.what();
      EXPECT_TRUE(std::string(e.what()).find("silo.fill_height") != std::string::npos) << e.what();
    }
  }
}

#ifdef JAMIX_BINARY
// A tiny 2D silo (as in test_run.cpp): were any check to let it through, its
// fill would take about a second and print "filled in".
std::string tiny_scene() {
  return "name = \"tiny\"\nseed = 3\n"
         "[silo]\norifices = 3\norifice_width = 5.0\nspacing = 8.0\nedge = 5.0\nthickness = 0.0\nfill_height = 8.0\n"
         "[contact]\nkn = 2e4\n"
         "[integration]\nduration = 1.0\n"
         "[fill]\nke_threshold = 1e-4\n"
         "[mixing]\nheights = [3.0]\nbox_width = 8.0\n"
         "[output]\npicture_width = 300\n";
}

using jamix::test::contains;

// Refused (tests/common/cli.hpp), and no fill begun.
void expect_refused(const std::pair<int, std::string>& result, const std::vector<std::string>& parts) {
  jamix::test::expect_refused(result, parts);
  EXPECT_FALSE(contains(result.second, "filled in")) << result.second;
}

std::pair<int, std::string> jamix(const std::string& args) { return jamix::test::run_jamix(args); }

class EarlyChecks : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = jamix::test::scratch_dir("early_checks");
    scene_ = (dir_ / "scene.toml").string();
    std::ofstream(scene_) << tiny_scene();
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string run(const std::string& args) const { return "run " + scene_ + " --quiet " + args; }
  fs::path dir_;
  std::string scene_;
};

// --out must be a folder jamix can make and write in (it was a raw filesystem
// error with exit 5 for the first three, and for a fill cache that is a file
// it came only after the fill).
TEST_F(EarlyChecks, AnOutputFolderThatCannotBeWrittenIsRefused) {
  std::ofstream(dir_ / "a_file") << "not a folder\n";
  const std::string file = (dir_ / "a_file").string();
  expect_refused(jamix(run("--out " + file)), {"--out " + file, "is a file, not a folder"});
  expect_refused(jamix(run("--out " + file + "/run")),
                                 {"--out " + file + "/run", file + " is a file", "no folder can be made below it"});
  expect_refused(jamix(run("--out /dev/null")), {"--out /dev/null", "not a folder"});
  expect_refused(jamix(run("--out " + (dir_ / "out").string() + " --fill-cache " + file)),
                                 {"--fill-cache " + file, "is a file, not a folder"});
  EXPECT_FALSE(fs::exists(dir_ / "out" / "efflux.csv"));
}

TEST_F(EarlyChecks, AnOutputFolderWithoutWritePermissionIsRefused) {
  // root may write anywhere, so the folder's mode refuses nothing there: no check to make.
  if (::geteuid() == 0) GTEST_SKIP() << "running as root, where a folder's permissions do not stop a write";
  const fs::path locked = dir_ / "locked";
  fs::create_directories(locked);
  fs::permissions(locked, fs::perms::owner_read | fs::perms::owner_exec);
  expect_refused(jamix(run("--out " + locked.string())), {"--out " + locked.string(), "cannot write"});
  expect_refused(jamix(run("--out " + (locked / "run").string())),
                                 {"--out " + (locked / "run").string(), "cannot create"});
  expect_refused(jamix(run("--out " + (dir_ / "out").string() + " --fill-cache " + locked.string())),
                                 {"--fill-cache " + locked.string(), "cannot write"});
  fs::permissions(locked, fs::perms::owner_all);
}

// compare-flow on a summary without flow rates (an unfinished run's, another
// tool's) names the file and the key; it was a raw JSON message with exit 5.
TEST_F(EarlyChecks, CompareFlowNamesASummaryWithoutFlowRates) {
  std::ofstream(dir_ / "a.json") << R"({"flow_rate": [1.0, 2.0], "flow_rate_err": [0.1, 0.1]})";
  std::ofstream(dir_ / "b.json") << R"({"scene": {}})";
  std::ofstream(dir_ / "c.json") << R"({"flow_rate": "fast", "flow_rate_err": [0.1]})";
  const std::string a = (dir_ / "a.json").string(), b = (dir_ / "b.json").string(), c = (dir_ / "c.json").string();
  expect_refused(jamix("compare-flow " + a + " " + b), {b, "no flow_rate", "finished jamix run"});
  expect_refused(jamix("compare-flow " + c + " " + a), {c, "flow_rate is \"fast\""});
  // Must pass: two summaries with flow rates compare (and agree with themselves).
  const auto [status, out] = jamix("compare-flow " + a + " " + a);
  EXPECT_EQ(status, 0) << out;
}

// Past what the engine can index (28 bits), a scene is refused as it is read,
// naming the grain count and the limit: a billion orifices, or the paper's
// silo filled 10^6 d high, used to allocate for 40 s and die of bad_alloc.
TEST_F(EarlyChecks, ASiloTooLargeForTheEngineIsRefusedAsItIsRead) {
  std::ofstream(dir_ / "paper.toml") << "[integration]\nduration = 1.0\n";
  for (const char* set : {"silo.orifices=1000000000", "silo.fill_height=1e6"})
    expect_refused(jamix("run " + (dir_ / "paper.toml").string() + " --out " + (dir_ / "out").string() + " --set " + set),
                   {"grains", "the engine holds at most 268435455", "make it smaller"});
  EXPECT_FALSE(fs::exists(dir_ / "out"));
}

// Within the engine's limit but past this machine's memory: jamix run prints the
// size and refuses before building anything; jamix plan prints the same size.
TEST_F(EarlyChecks, ASiloTooLargeForThisMachineIsRefusedBeforeTheFill) {
  std::ofstream(dir_ / "paper.toml") << "[integration]\nduration = 1.0\n[silo]\nfill_height = 7e5\n";
  const auto scene = jamix::study::read_scene_file((dir_ / "paper.toml").string());
  const jamix::study::SizeEstimate size = jamix::study::estimate_size(scene);
  ASSERT_LT(size.grains(), 268435455.0);
  if (size.bytes() <= jamix::study::machine_memory().available)
    GTEST_SKIP() << "this machine has the " << size.bytes() / (1 << 30) << " GiB the scene needs";
  const auto result = jamix("run " + (dir_ / "paper.toml").string() + " --out " + (dir_ / "out").string());
  expect_refused(result, {"cannot fit", "this machine has", "silo.fill_height"});
  EXPECT_FALSE(fs::exists(dir_ / "out"));
  // The size line, up to the machine's (which changes from moment to moment), as both commands print it.
  auto size_line = [](const std::string& out) {
    const auto at = out.find("about ");
    return at == std::string::npos ? std::string() : out.substr(at, out.find("; this machine", at) - at);
  };
  const auto [plan_status, plan] = jamix("plan " + (dir_ / "paper.toml").string());
  EXPECT_EQ(plan_status, 0) << plan;
  EXPECT_TRUE(contains(plan, "size: about ")) << plan;
  EXPECT_TRUE(contains(plan, "it cannot fit: jamix run refuses it")) << plan;
  EXPECT_FALSE(size_line(plan).empty()) << plan;
  EXPECT_EQ(size_line(plan), size_line(result.second)) << plan << result.second;
}

// More threads than cores is accepted but warned about (256 threads on 2
// cores ran 30 times slower than 2, without a word).
TEST_F(EarlyChecks, MoreThreadsThanCoresAreWarnedAbout) {
  const int cores = jamix::study::machine_cores();
  if (cores >= 256) GTEST_SKIP() << "--threads stops at 256";
  // --resume of an empty folder: refused (no checkpoint) before anything runs.
  const std::string resume = " --out " + (dir_ / "empty").string() + " --resume --threads ";
  auto [status, out] = jamix(run(resume + std::to_string(cores + 1)));
  EXPECT_EQ(status, 2) << out;
  EXPECT_TRUE(contains(out, fmt::format("warning: --threads {} is more than the {} cores", cores + 1, cores))) << out;
  // Must pass: as many threads as cores are not warned about.
  std::tie(status, out) = jamix(run(resume + std::to_string(cores)));
  EXPECT_FALSE(contains(out, "warning: --threads")) << out;
}

#endif
}  // namespace
