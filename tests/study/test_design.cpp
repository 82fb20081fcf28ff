// `jamix design` (study/sweeps/design.hpp): closed states and schedule
// protocols written for the scene, and the whole design on the tiny
// multipass silo: training runs held in their state, the model, the search.
#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <set>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "jamix/dem/errors.hpp"
#include "jamix/dem/snapshot.hpp"
#include "jamix/study/analysis/map_compare.hpp"
#include "jamix/study/run/scene.hpp"
#include "jamix/study/sweeps/design.hpp"
#include "scratch.hpp"

namespace {

namespace fs = std::filesystem;
using namespace jamix::study;

const std::string kTinyScene = std::string(JAMIX_SOURCE_DIR) + "/scenes/tiny_multipass.toml";

TEST(Design, ClosedStatesParseAndBadOnesAreNamed) {
  EXPECT_EQ(parse_closed_state("open", 3), 0u);
  EXPECT_EQ(parse_closed_state("2", 3), 2u);
  EXPECT_EQ(parse_closed_state("1+3", 3), 5u);
  for (const char* bad : {"4", "1+x", "", "0", "1+2+3"}) {
    try {
      parse_closed_state(bad, 3);
      ADD_FAILURE() << "'" << bad << "' accepted";
    } catch (const jamix::InputError& e) {
      EXPECT_NE(std::string(e.what()).find("closed state"), std::string::npos) << e.what();
    }
  }
}

TEST(Design, ScheduleProtocolIsWhatTheSceneTakes) {
  // All open for 2 d, then 1 and 3 closed for 3 d, repeated, to a drop of 6 d.
  const jamix::mapping::ValveSchedule s{{{0, 2.0}, {1, 3.0}}};
  const std::string toml = schedule_protocol_toml({0u, 5u}, s, 6.0);
  EXPECT_EQ(toml,
            "[{drop = 2, orifice = 1, action = \"close\"}, {drop = 2, orifice = 3, action = \"close\"}, "
            "{drop = 5, orifice = 1, action = \"open\"}, {drop = 5, orifice = 3, action = \"open\"}]");
  const Scene scene = read_scene_file(kTinyScene, {"protocol.kind=\"schedule\"", "protocol.schedule=" + toml});
  ASSERT_EQ(scene.protocol.schedule.size(), 4u);
  EXPECT_EQ(*scene.protocol.schedule[2].drop, 5.0);
  EXPECT_TRUE(scene.protocol.schedule[2].open);
}

TEST(Design, TinySiloEndToEnd) {
  const fs::path dir = jamix::test::scratch_dir("design_tiny");
  DesignDef def;
  def.scene = kTinyScene;
  def.closed = {"open", "2"};
  def.phase_drops = {4.0};
  def.max_phases = 2;
  def.objective.cycles = 4;
  def.train_cycles = 2.0;
  def.bootstrap = 3;
  def.top = 2;
  def.out = dir.string();
  def.run.quiet = true;
  def.run.fill_cache = jamix::test::fill_cache_dir();
  std::ostringstream log;
  ASSERT_EQ(design(def, log), 0) << log.str();
  // Trained: the family's states and the controlled baseline's (1 and 3 of 3 orifices).
  for (const char* s : {"open", "2", "1", "3"}) EXPECT_TRUE(fs::exists(dir / "train" / (std::string("closed=") + s) / "summary.json")) << s;
  // Physics of the closed state's run: after the region over orifice 2 has drained (the grains below the
  // frozen region at closing may still leave), nothing leaves through it.
  std::ifstream efflux(dir / "train" / "closed=2" / "efflux.csv");
  std::string line;
  std::getline(efflux, line);
  int late_through_2 = 0, exits = 0;
  while (std::getline(efflux, line)) {
    double t = 0;
    long id = 0;
    int orifice = 0;
    char comma;
    std::istringstream ss(line);
    ss >> t >> comma >> id >> comma >> orifice;
    ++exits;
    if (t > 5.0 && orifice == 2) ++late_through_2;
  }
  EXPECT_GT(exits, 100);
  EXPECT_EQ(late_through_2, 0);

  std::ifstream in(dir / "design.json");
  ASSERT_TRUE(in);
  const nlohmann::json j = nlohmann::json::parse(in);
  // With one orifice of three closed the silo discharges more slowly (drop per tau), all open is the fastest.
  for (const auto& st : j.at("model").at("states")) {
    if (st.at("state") == "open")
      EXPECT_DOUBLE_EQ(st.at("throughput").get<double>(), 1.0);
    else
      EXPECT_LT(st.at("throughput").get<double>(), 0.95) << st.at("state");
  }
  // H_c, the mean drop of a pass, is of the order of the column (8 d).
  const double Hc = j.at("model").at("cycle_drop");
  EXPECT_GT(Hc, 3.0);
  EXPECT_LT(Hc, 20.0);
  // {open, 2} for 4 d with up to two phases: open, 2 held, open-2 and 2-open.
  EXPECT_EQ(j.at("family").at("schedules").get<int>(), 4);
  std::set<std::string> names;
  for (const auto& c : j.at("candidates")) {
    names.insert(c.at("name").get<std::string>());
    EXPECT_DOUBLE_EQ(c.at("M").at(0).get<double>(), 0.0);  // every colour in its own band at the start
    EXPECT_EQ(c.at("M").size(), 5u);
  }
  EXPECT_TRUE(names.count("best") && names.count("open") && names.count("controlled"));
  EXPECT_TRUE(fs::exists(dir / "design.csv") && fs::exists(dir / "design.md") && fs::exists(dir / "design_M.png"));
  // M per window of drop counts every grain of the fill, those that never left included (without them a valve
  // that holds grains back reads as mixing): as many grains at every window as mobile grains at the start.
  const CycleMixing held = mixing_per_drop((dir / "train" / "closed=2").string(), Hc, 3);
  const jamix::dem::Snapshot start =
      jamix::dem::read_lammps_dump_file((dir / "train" / "closed=2" / "snapshots" / "silo_initial.dump").string());
  const auto mobile = static_cast<std::size_t>(std::count(start.type.begin(), start.type.end(), 1));
  ASSERT_EQ(held.M.size(), 4u);
  EXPECT_DOUBLE_EQ(held.M[0], 0.0);
  for (std::size_t g : held.grains) EXPECT_EQ(g, mobile);
  // A second call reuses the training runs.
  std::ostringstream again;
  ASSERT_EQ(design(def, again), 0);
  EXPECT_NE(again.str().find("is finished; reused"), std::string::npos);
}

}  // namespace
