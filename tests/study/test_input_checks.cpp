// Analysis input checked for consistency, and messages that say what is
// wrong (issue 17 items 9 and 10): a dump whose header and rows disagree, a
// dump of another silo than the scene, runs of different silos pooled, values
// that overflow the arithmetic, unknown commands, a folder where a file is due
// and the other way round, a run planned longer than any machine lasts. Each
// is refused with exit 2 and a message naming the file or the key; none runs
// more than a second of simulation.
#include <gtest/gtest.h>

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <random>
#include <set>
#include <sstream>
#include <string>
#include <tuple>
#include <vector>

#include "cli.hpp"
#include "jamix/dem/silo_builder.hpp"
#include "jamix/dem/snapshot.hpp"
#include "jamix/dem/world.hpp"
#include "jamix/study/run/scene.hpp"
#include "scratch.hpp"

#ifdef JAMIX_BINARY
namespace {

namespace fs = std::filesystem;
using jamix::test::run_jamix;

// The silo of test_early_checks.cpp: 3 orifices in 2D, a fill of about a second.
std::string tiny_silo(const std::string& silo_keys = "orifices = 3\norifice_width = 5.0\nspacing = 8.0\nedge = 5.0\n"
                                                      "thickness = 0.0\n") {
  return "name = \"tiny\"\nseed = 3\n[silo]\n" + silo_keys + "fill_height = 8.0\n";
}
std::string tiny_scene() {
  return tiny_silo() +
         "[contact]\nkn = 2e4\n[integration]\nduration = 1.0\n[fill]\nke_threshold = 1e-4\n"
         "[mixing]\nheights = [3.0]\nbox_width = 8.0\n[output]\npicture_width = 300\n";
}

// The silo of `scene_toml` as built, its plugs taken out (as jamix run's snapshots have it), as a dump: no step.
std::string silo_dump(const std::string& scene_toml, bool keep_plugs = false) {
  const auto scene = jamix::study::parse_scene(scene_toml, "dump.toml", {}, jamix::study::SceneUse::Silo);
  jamix::dem::World world(jamix::dem::silo_world_def(scene.silo, scene.run));
  std::mt19937_64 rng(1);
  const jamix::dem::SiloLayout layout = jamix::dem::build_silo(world, scene.silo, rng);
  const jamix::dem::Snapshot all = world.snapshot();
  const std::set<std::int64_t> plugs(layout.plug_ids.begin(), layout.plug_ids.end());
  jamix::dem::Snapshot snap = all;
  snap.id.clear();
  snap.type.clear();
  snap.position.clear();
  snap.radius.clear();
  snap.velocity.clear();
  snap.color.clear();
  for (std::size_t i = 0; i < all.size(); ++i) {
    if (!keep_plugs && plugs.count(all.id[i])) continue;
    snap.id.push_back(all.id[i]);
    snap.type.push_back(all.type[i]);
    snap.position.push_back(all.position[i]);
    snap.radius.push_back(all.radius[i]);
    snap.velocity.push_back(all.velocity[i]);
    snap.color.push_back(all.color[i]);
  }
  std::ostringstream out;
  jamix::dem::write_lammps_dump(out, snap);
  return out.str();
}

// The dump with its NUMBER OF ATOMS line replaced by `count`.
std::string with_atom_count(const std::string& dump, const std::string& count) {
  const std::string item = "ITEM: NUMBER OF ATOMS\n";
  const auto at = dump.find(item) + item.size();
  return dump.substr(0, at) + count + dump.substr(dump.find('\n', at));
}

using jamix::test::contains;
using jamix::test::expect_refused;

class InputChecks : public ::testing::Test {
 protected:
  void SetUp() override { dir_ = jamix::test::scratch_dir("input_checks"); }
  void TearDown() override { fs::remove_all(dir_); }
  std::string write(const std::string& name, const std::string& text) const {
    std::ofstream(dir_ / name) << text;
    return (dir_ / name).string();
  }
  fs::path dir_;
};

// --- Item 9: analysis input checked for consistency ---

// The header says N atoms: a row more (read as if it were not there), a row
// less, a negative or non-numeric count are each named; the count was read
// unsigned (-5 became 2^64 - 5: "unexpected end of file").
TEST_F(InputChecks, ADumpWhoseAtomCountDisagreesWithItsRowsIsRefused) {
  const std::string scene = write("scene.toml", tiny_silo());
  const std::string dump = silo_dump(tiny_silo());
  const std::string item = "ITEM: NUMBER OF ATOMS\n";
  const std::size_t atoms = std::stoul(dump.substr(dump.find(item) + item.size()));
  auto arches = [&](const std::string& text) {
    return run_jamix("arches --dump " + write("silo.dump", text) + " --scene " + scene);
  };
  const std::string file = (dir_ / "silo.dump").string();
  expect_refused(arches(with_atom_count(dump, std::to_string(atoms - 1))),
                 {file, fmt::format("more atom rows than ITEM: NUMBER OF ATOMS = {} (line 6)", atoms - 1), "damaged"});
  expect_refused(arches(with_atom_count(dump, std::to_string(atoms + 1))),
                 {file, fmt::format("ends after {} of the {} atom rows", atoms, atoms + 1), "truncated"});
  expect_refused(arches(with_atom_count(dump, "-5")), {file + ":6", "NUMBER OF ATOMS = -5", "atom count is invalid"});
  expect_refused(arches(with_atom_count(dump, "many")), {file + ":6", "NUMBER OF ATOMS is 'many'", "whole number"});
  // Must pass: the count as written, and a second frame after the first (a dump of several instants).
  auto [status, out] = arches(dump);
  EXPECT_EQ(status, 0) << out;
  std::tie(status, out) = arches(dump + "\n" + dump);
  EXPECT_EQ(status, 0) << out;
}

// An arch found in the dump of another silo is no arch of the scene's: other
// walls, other orifices, another thickness, no floor, or plugs still in are
// each refused, naming the dump, the scene and what differs.
TEST_F(InputChecks, ArchesRefusesADumpOfAnotherSilo) {
  const std::string scene = write("scene.toml", tiny_silo());
  auto arches = [&](const std::string& dump_text) {
    return run_jamix("arches --dump " + write("other.dump", dump_text) + " --scene " + scene);
  };
  const std::string not_this = (dir_ / "other.dump").string() + " is not a dump of the silo in " + scene;
  // Two orifices instead of three: the right wall stands elsewhere.
  expect_refused(arches(silo_dump(tiny_silo("orifices = 2\norifice_width = 5.0\nspacing = 8.0\nedge = 5.0\n"
                                            "thickness = 0.0\n"))),
                 {not_this, "side walls have their inner faces at x = 0 and 18 d", "the scene's at 0 and 26 d"});
  // The same width L = 26 d, the orifices 1 d to the right.
  expect_refused(arches(silo_dump(tiny_silo("orifices = 3\norifice_width = 5.0\nspacing = 7.0\nedge = 6.0\n"
                                            "thickness = 0.0\n"))),
                 {not_this, "orifice 1's opening in the dump's floor spans x = [3.5, 8.5] d, the scene's [2.5, 7.5] d"});
  // Narrower orifices at the same places.
  expect_refused(arches(silo_dump(tiny_silo("orifices = 3\norifice_width = 4.0\nspacing = 8.0\nedge = 5.0\n"
                                            "thickness = 0.0\n"))),
                 {not_this, "orifice 1's opening", "[3, 7] d, the scene's [2.5, 7.5] d"});
  // A quasi-3D silo's dump (periodic in y) against the 2D scene.
  expect_refused(arches(silo_dump(tiny_silo("orifices = 3\norifice_width = 5.0\nspacing = 8.0\nedge = 5.0\n"
                                            "thickness = 3.0\n"))),
                 {not_this, "periodic in y over 3 d", "2D silo"});
  // Plugs in (a dump of the fill): no opening at all.
  expect_refused(arches(silo_dump(tiny_silo(), true)),
                 {not_this, "floor has 0 openings (none)", "3 orifices (x = 5, 13, 21 d)", "plugged"});
  // No frozen grains: nothing for an arch to rest on, nothing to compare.
  std::string mobile_only = "ITEM: TIMESTEP\n0\nITEM: NUMBER OF ATOMS\n1\nITEM: BOX BOUNDS ff ff ff\n-2 28\n0 0\n-2 16\n"
                            "ITEM: ATOMS id type x y z radius\n1 1 5 0 1 0.5\n";
  expect_refused(arches(mobile_only), {not_this, "no frozen (type 2) floor grains"});
  // Must pass: a dump of this silo, and of a quasi-3D silo against its own scene.
  auto [status, out] = arches(silo_dump(tiny_silo()));
  EXPECT_EQ(status, 0) << out;
  const std::string thick = tiny_silo("orifices = 3\norifice_width = 5.0\nspacing = 8.0\nedge = 5.0\nthickness = 3.0\n");
  std::tie(status, out) =
      run_jamix("arches --dump " + write("thick.dump", silo_dump(thick)) + " --scene " + write("thick.toml", thick));
  EXPECT_EQ(status, 0) << out;
  // Must fail again: that quasi-3D scene against a thicker silo's dump.
  expect_refused(run_jamix("arches --dump " +
                           write("thicker.dump", silo_dump(tiny_silo("orifices = 3\norifice_width = 5.0\nspacing = 8.0\n"
                                                                     "edge = 5.0\nthickness = 4.0\n"))) +
                           " --scene " + (dir_ / "thick.toml").string()),
                 {"periodic in y over 4 d, the scene has silo.thickness = 3 d"});
}

// A scene that gives the silo is enough for an analysis of a dump: it asked
// for [integration] duration, which only a run needs.
TEST_F(InputChecks, ArchesNeedsOnlyTheSiloOfItsScene) {
  const std::string scene = write("silo_only.toml", tiny_silo());
  const auto [status, out] = run_jamix("arches --dump " + write("silo.dump", silo_dump(tiny_silo())) + " --scene " + scene);
  EXPECT_EQ(status, 0) << out;
  EXPECT_TRUE(contains(out, "\"orifices\"")) << out;
  // Must pass: the silo is still checked.
  expect_refused(run_jamix("arches --dump " + (dir_ / "silo.dump").string() + " --scene " +
                           write("bad.toml", tiny_silo("orifices = 3\norifice_width = -5.0\n"))),
                 {"silo.orifice_width"});
}

// Runs of a 2-orifice and a 5-orifice silo were pooled orifice by orifice.
TEST_F(InputChecks, JamstatsRefusesRunsOfDifferentOrificeCounts) {
  auto run_folder = [&](const std::string& name, const std::string& summary) {
    fs::create_directories(dir_ / name);
    std::ofstream(dir_ / name / "efflux.csv") << "t,id,orifice,color,x_exit\n0.5,1,1,0,3\n1.5,2,2,0,18\n";
    std::ofstream(dir_ / name / "events.jsonl") << "{\"t\": 1.0, \"event\": \"jam\", \"orifice\": 1}\n";
    if (!summary.empty()) std::ofstream(dir_ / name / "summary.json") << summary;
    return (dir_ / name).string();
  };
  const std::string two = run_folder("two", R"({"orifices": 2})"), five = run_folder("five", R"({"orifices": 5})");
  const std::string out = " --out " + (dir_ / "stats").string();
  expect_refused(run_jamix("jamstats " + two + " " + five + out),
                 {"run '" + five + "' has 5 orifices but run '" + two + "' 2", "one silo"});
  // A run without a summary that names orifice 3 cannot be of the 2-orifice silo.
  const std::string three = run_folder("three", "");
  std::ofstream(dir_ / "three" / "efflux.csv", std::ios::app) << "2.5,3,3,0,33\n";
  expect_refused(run_jamix("jamstats " + two + " " + three + out),
                 {"run '" + three + "' names orifice 3 but run '" + two + "' has 2 orifices"});
  // Must pass: two runs of one silo.
  const auto [status, text] = run_jamix("jamstats " + two + " " + run_folder("two_again", R"({"orifices": 2})") + out);
  EXPECT_EQ(status, 0) << text;
}

// Finite values near 1e300 overflow in the fit's squares: it said "steady"
// with null errors.
TEST_F(InputChecks, SteadyRefusesValuesThatOverflowItsArithmetic) {
  auto curve = [&](const std::string& name, double scale) {
    std::ostringstream csv;
    csv << "drop,M\n";
    std::mt19937_64 rng(1);
    std::normal_distribution<double> noise(0.0, 0.001);
    for (int i = 0; i <= 400; ++i) {
      const double x = 2.0 * i;
      csv << fmt::format("{:.17g},{:.17g}\n", x, scale * (0.3 * (1.0 - std::exp(-x / 60.0)) + noise(rng)));
    }
    return write(name, csv.str());
  };
  const std::string big = curve("big.csv", 1e300);
  expect_refused(run_jamix("steady --csv " + big), {"steady state:", "not finite", "rescale"});
  // Must pass: the same curve at scale 1 is steady.
  const auto [status, out] = run_jamix("steady --csv " + curve("ok.csv", 1.0));
  EXPECT_EQ(status, 0) << out;
  EXPECT_TRUE(contains(out, "\"steady\":true")) << out;
}

// --- Item 10: messages that mislead ---

// An unknown command was "A subcommand is required", and with --help after it
// the main help with exit 0.
TEST_F(InputChecks, AnUnknownCommandIsNamedWithTheCommandsThereAre) {
  for (const std::string args : {"frobnicate", "frobnicate --help", "frobnicate --out x"})
    expect_refused(run_jamix(args), {"unknown command 'frobnicate'", "the commands of jamix are: run,", "plan"});
  expect_refused(run_jamix("rnu scene.toml"), {"unknown command 'rnu' (did you mean 'run'?)"});
  expect_refused(run_jamix("study single-pas --help"),
                 {"unknown command 'single-pas' (did you mean 'single-pass'?)", "the commands of jamix study are"});
  // Must pass: known commands and their help.
  for (const std::string args : {"--help", "run --help", "study single-pass --help", "--version"}) {
    const auto [status, out] = run_jamix(args);
    EXPECT_EQ(status, 0) << args << ": " << out;
  }
}

// A folder where a file is due was "missing duration" (a scene) or "an empty
// file" (steady, arches); a file where a run folder is due was "missing".
TEST_F(InputChecks, AFolderWhereAFileIsDueAndTheOtherWayRoundAreCalledSo) {
  const std::string folder = dir_.string(), file = write("scene.toml", tiny_scene());
  expect_refused(run_jamix("run " + folder + " --out " + (dir_ / "out").string()),
                 {"scene file '" + folder + "' is a folder", "expected a scene file"});
  EXPECT_FALSE(fs::exists(dir_ / "out"));
  expect_refused(run_jamix("steady --csv " + folder), {"--csv " + folder, "is a folder", "CSV file"});
  expect_refused(run_jamix("arches --dump " + folder + " --scene " + file),
                 {"dump file '" + folder + "' is a folder", "expected a LAMMPS-style text dump"});
  expect_refused(run_jamix("jamstats " + file), {"'" + file + "' is a file", "expected a run folder"});
  // Must pass: a missing run folder is still called missing.
  expect_refused(run_jamix("jamstats " + folder + "/none"), {"run directory '" + folder + "/none' does not exist"});
}

// drop = 1e12 ran until it was killed, unannounced: jamix run says how long
// the plan is before the fill, and refuses one past a year of CPU unless told.
TEST_F(InputChecks, ARunPlannedPastAYearOfCpuIsRefusedUnlessAllowed) {
  std::string text = tiny_scene();
  text.replace(text.find("duration = 1.0"), 14, "drop = 1e12");
  const std::string scene = write("long.toml", text), out = (dir_ / "out").string();
  expect_refused(run_jamix("run " + scene + " --quiet --out " + out),
                 {scene, "planned discharge: a mean drop of 1e+12 d (integration.drop)", "years of CPU",
                  "more than a year", "--allow-long"});
  EXPECT_FALSE(fs::exists(dir_ / "out"));
  // --allow-long lets it past (to the next check: --resume of a folder without a checkpoint), saying how long.
  auto [status, log] = run_jamix("run " + scene + " --quiet --allow-long --resume --out " + out);
  EXPECT_EQ(status, 2) << log;
  EXPECT_TRUE(contains(log, "jamix: tiny: planned discharge: a mean drop of 1e+12 d")) << log;
  EXPECT_TRUE(contains(log, "no checkpoint")) << log;
  // jamix plan says the same.
  std::tie(status, log) = run_jamix("plan " + scene);
  EXPECT_EQ(status, 0) << log;
  EXPECT_TRUE(contains(log, "more than a year: jamix run refuses it without --allow-long")) << log;
  // Must pass: a short run is announced and not refused.
  std::tie(status, log) = run_jamix("run " + write("short.toml", tiny_scene()) + " --quiet --resume --out " + out);
  EXPECT_TRUE(contains(log, "planned discharge: 1 tau (integration.duration)")) << log;
  EXPECT_FALSE(contains(log, "--allow-long")) << log;
}

// A truncated saved fill is named and made again; the message spoke of a run
// that "cannot be resumed", which a fill is not.
TEST_F(InputChecks, ATruncatedSavedFillIsNamedAndMadeAgain) {
  const std::string scene = write("scene.toml", tiny_scene()), fills = (dir_ / "fills").string();
  auto [status, log] = run_jamix("run " + scene + " --quiet --fill-cache " + fills + " --out " + (dir_ / "a").string());
  ASSERT_EQ(status, 0) << log;
  ASSERT_EQ(std::distance(fs::directory_iterator(fills), fs::directory_iterator{}), 1);
  const fs::path fill = fs::directory_iterator(fills)->path();
  fs::resize_file(fill, fs::file_size(fill) / 2);
  std::tie(status, log) = run_jamix("run " + scene + " --quiet --fill-cache " + fills + " --out " + (dir_ / "b").string());
  EXPECT_EQ(status, 0) << log;
  EXPECT_TRUE(contains(log, "ignoring the saved fill " + fill.string() + ": checkpoint")) << log;
  EXPECT_TRUE(contains(log, "damaged")) << log;
  EXPECT_TRUE(contains(log, "filling anew (the new fill replaces it)")) << log;
  EXPECT_FALSE(contains(log, "cannot be resumed")) << log;
  EXPECT_GT(fs::file_size(fill), 0u);
}

}  // namespace
#endif
