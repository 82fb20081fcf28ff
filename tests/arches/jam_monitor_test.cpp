// Jam state machine and the events.jsonl format.
#include <gtest/gtest.h>

#include <cmath>
#include <sstream>

#include "jamix/arches/jam_monitor.hpp"
#include "jamix/dem/errors.hpp"
#include "silo_builder.hpp"

namespace jamix::arches {
namespace {

BlockCheck blocked_check(double ke = 0.0) {
  BlockCheck c;
  c.arch.blocked = true;
  c.arch.arch_ids = {11, 12, 13};
  c.arch.span = 2.5;
  c.kinetic_energy = ke;
  return c;
}

TEST(JamMonitor, JamIsDatedAtTheLastExitAndUnjamAtTheNext) {
  JamMonitor m(1, JamDetectorDef{}, 0.0);  // jam_time 5 tau
  int checks = 0;
  auto check = [&](int) {
    ++checks;
    return blocked_check();
  };
  for (double t : {1.0, 2.0, 3.0}) m.on_efflux(t, 1);
  EXPECT_TRUE(m.advance(7.9, check).empty());  // quiet 4.9 < 5: not even checked
  EXPECT_EQ(checks, 0);
  EXPECT_EQ(m.advance(8.5, check), std::vector<int>{1});
  EXPECT_EQ(checks, 1);
  EXPECT_EQ(m.state(1), OrificeState::Jammed);
  m.advance(15.0, check);  // a jammed orifice is not checked again
  EXPECT_EQ(checks, 1);
  m.on_efflux(20.0, 1);
  EXPECT_EQ(m.state(1), OrificeState::Flowing);
  m.on_efflux(21.0, 1);
  m.on_efflux(22.0, 1);
  m.advance(30.0, check);
  const auto ev = m.take_events();
  ASSERT_EQ(ev.size(), 3u);
  EXPECT_EQ(ev[0].kind, EventKind::Jam);
  EXPECT_DOUBLE_EQ(ev[0].t, 3.0);  // the last exit, not the detection time
  EXPECT_DOUBLE_EQ(ev[0].extra["detected_at"].get<double>(), 8.5);
  EXPECT_EQ(ev[0].extra["avalanche"], 3);
  EXPECT_EQ(ev[0].extra["avalanche_start"], "start");
  EXPECT_EQ(ev[0].extra["arch"], nlohmann::json({11, 12, 13}));
  EXPECT_EQ(ev[1].kind, EventKind::Unjam);
  EXPECT_DOUBLE_EQ(ev[1].t, 20.0);
  EXPECT_DOUBLE_EQ(ev[1].extra["duration"].get<double>(), 17.0);
  EXPECT_DOUBLE_EQ(ev[1].extra["jam_t"].get<double>(), 3.0);
  EXPECT_EQ(ev[2].kind, EventKind::Jam);
  EXPECT_DOUBLE_EQ(ev[2].t, 22.0);
  EXPECT_EQ(ev[2].extra["avalanche"], 3);  // 20 (the unjamming exit), 21, 22
  EXPECT_EQ(ev[2].extra["avalanche_start"], "unjam");
  EXPECT_TRUE(m.take_events().empty());
}

TEST(JamMonitor, ValveClosedIsNeverAJam) {
  JamMonitor m(1, JamDetectorDef{}, 0.0);
  int checks = 0;
  auto check = [&](int) {
    ++checks;
    return blocked_check();
  };
  m.on_efflux(1.0, 1);
  m.on_valve(4.0, 1, false);
  m.on_efflux(4.5, 1);  // a grain still falling out below the closed valve
  EXPECT_TRUE(m.advance(100.0, check).empty());
  EXPECT_EQ(checks, 0);
  EXPECT_EQ(m.state(1), OrificeState::ValveClosed);
  m.on_valve(100.0, 1, true);
  EXPECT_TRUE(m.advance(104.9, check).empty());  // the quiet clock restarted at the opening
  EXPECT_EQ(m.advance(105.0, check), std::vector<int>{1});
  m.on_valve(110.0, 1, false);  // closing a jammed orifice ends the jam, censored
  const auto ev = m.take_events();
  ASSERT_EQ(ev.size(), 4u);
  EXPECT_EQ(ev[0].kind, EventKind::ValveClose);
  EXPECT_FALSE(ev[0].extra["was_jammed"].get<bool>());
  EXPECT_EQ(ev[1].kind, EventKind::ValveOpen);
  EXPECT_EQ(ev[2].kind, EventKind::Jam);
  EXPECT_DOUBLE_EQ(ev[2].t, 100.0);
  EXPECT_EQ(ev[2].extra["avalanche"], 0);
  EXPECT_EQ(ev[2].extra["avalanche_start"], "valve_open");
  EXPECT_EQ(ev[3].kind, EventKind::ValveClose);
  EXPECT_TRUE(ev[3].extra["was_jammed"].get<bool>());
  EXPECT_DOUBLE_EQ(ev[3].extra["jam_duration"].get<double>(), 10.0);
}

TEST(JamMonitor, NeedsBlockAndSettledEnergy) {
  JamMonitor m(1, JamDetectorDef{}, 0.0);
  BlockCheck open;  // no arch
  EXPECT_FALSE(m.on_check(10.0, 1, open));
  EXPECT_FALSE(m.on_check(11.0, 1, blocked_check(0.5)));          // a grain still moving
  EXPECT_FALSE(m.on_check(12.0, 1, blocked_check(std::nan(""))));  // unknown energy never settles
  EXPECT_FALSE(m.on_check(13.0, 1, blocked_check(1.1e-3)));        // just above 1e-3
  EXPECT_TRUE(m.on_check(14.0, 1, blocked_check(1e-3)));
  const auto ev = m.take_events();
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_DOUBLE_EQ(ev[0].t, 0.0);  // nothing ever left: dated at the start
}

TEST(JamMonitor, MovingGrainNearTheGapDoesNotMakeAJam) {
  // A real arch over a D = 3 gap, and a grain falling through the gap below it at 1.5 d/tau:
  // blocked, but the window energy is far above the threshold. Once it is at rest: jam.
  dem::SiloGeometry g;
  g.orifices = 1;
  g.orifice_width = 3.0;
  g.edge = 12.0;
  g.thickness = 0.0;
  testing::SceneBuilder b(g);
  b.add_floor();
  for (const Vec3& p : testing::solve_arc_arch(b, 1, 6, 1.0, 0.0).centres) b.add_mobile(p);
  b.add_mobile(Vec3(g.orifice_center(1), 0.0, -0.3), 1.0, Vec3(0, 0, -1.5));
  const ArchDetectionDef def;
  auto check = [&](int k) {
    return BlockCheck{detect_arch(b.snap, g, def, k), window_kinetic_energy(b.snap, g, def, k)};
  };
  JamMonitor m(1, JamDetectorDef{}, 0.0);
  m.on_efflux(2.0, 1);
  const BlockCheck moving = check(1);
  EXPECT_TRUE(moving.arch.blocked);
  EXPECT_NEAR(moving.kinetic_energy, 0.5 * 1.5 * 1.5 / 7.0, 1e-15);  // 7 window grains, one of mass 1 moving
  EXPECT_TRUE(m.advance(8.0, check).empty());
  b.snap.velocity.back() = Vec3::Zero();
  EXPECT_EQ(m.advance(9.0, check), std::vector<int>{1});
  const auto ev = m.take_events();
  ASSERT_EQ(ev.size(), 1u);
  EXPECT_EQ(ev[0].extra["arch_size"], 6);
}

TEST(JamMonitor, UnjamNamesTheOrificesThatFlowedDuringTheJam) {
  JamMonitor m(3, JamDetectorDef{}, 0.0);
  m.on_efflux(2.0, 3);
  m.on_efflux(3.0, 1);
  m.on_efflux(3.0, 2);
  auto check = [](int) { return blocked_check(); };
  // At 8.6 orifices 1 and 2 have been quiet 5.6 tau, orifice 3 6.6 tau: all jam (3 at t = 2,
  // before 1 jams at t = 3, so 3 never flows during 1's jam).
  EXPECT_EQ(m.advance(8.6, check), (std::vector<int>{1, 2, 3}));
  for (double t : {9.0, 10.0, 11.0}) m.on_efflux(t, 2);  // 2 unjams at 9 and flows
  m.on_efflux(12.0, 1);                                   // 1 unjams; 3 stayed jammed
  const auto ev = m.take_events();
  ASSERT_EQ(ev.size(), 5u);
  const Event& unjam1 = ev[4];
  EXPECT_EQ(unjam1.kind, EventKind::Unjam);
  EXPECT_EQ(unjam1.orifice, 1);
  EXPECT_EQ(unjam1.extra["flowing_others"], nlohmann::json({2}));
  EXPECT_EQ(unjam1.extra["others_exits"]["2"], 3);  // exits of 2 in (3, 12]: 9, 10, 11
  EXPECT_EQ(unjam1.extra["others_exits"]["3"], 0);
}

TEST(JamMonitor, BadInputIsAnInputError) {
  JamDetectorDef def;
  def.jam_time = 0.0;
  EXPECT_THROW(def.validate(), InputError);
  EXPECT_THROW(JamMonitor(1, def), InputError);
  EXPECT_THROW(JamMonitor(0, JamDetectorDef{}), InputError);
  JamMonitor m(2, JamDetectorDef{}, 0.0);
  m.on_efflux(5.0, 1);
  EXPECT_THROW(m.on_efflux(4.0, 2), InputError);  // time went backwards
  EXPECT_THROW(m.on_efflux(6.0, 3), InputError);  // no orifice 3
  EXPECT_THROW(m.on_valve(std::nan(""), 1, false), InputError);
}

TEST(EventsJsonl, RoundTripAndErrors) {
  JamMonitor m(2, JamDetectorDef{}, 0.0);
  m.on_efflux(1.25, 1);
  m.advance(7.0, [](int) { return blocked_check(); });
  m.on_valve(8.0, 2, false);
  m.on_efflux(9.0, 1);
  std::stringstream file;
  const auto events = m.take_events();
  for (const Event& e : events) write_event_line(file, e);
  const auto back = read_events_jsonl(file, "mem");
  ASSERT_EQ(back.size(), events.size());
  for (std::size_t i = 0; i < back.size(); ++i) EXPECT_EQ(to_json(back[i]), to_json(events[i]));
  // Each line carries t, event and orifice (counted from 1).
  std::stringstream again;
  write_event_line(again, events[0]);
  const auto j = nlohmann::json::parse(again.str());
  EXPECT_EQ(j["event"], "jam");
  EXPECT_EQ(j["orifice"], 1);
  EXPECT_DOUBLE_EQ(j["t"].get<double>(), 1.25);

  for (const char* bad : {"{\"t\": 1, \"event\": \"jam\"}", "{\"t\": 1, \"event\": \"clog\", \"orifice\": 1}",
                          "{\"t\": \"x\", \"event\": \"jam\", \"orifice\": 1}",
                          "{\"t\": 1, \"event\": \"jam\", \"orifice\": 0}", "{not json"}) {
    std::stringstream in(std::string("\n") + bad + "\n");
    try {
      read_events_jsonl(in, "bad.jsonl");
      ADD_FAILURE() << "accepted: " << bad;
    } catch (const InputError& e) {
      EXPECT_NE(std::string(e.what()).find("bad.jsonl:2"), std::string::npos) << e.what();
    }
  }
}

}  // namespace
}  // namespace jamix::arches
