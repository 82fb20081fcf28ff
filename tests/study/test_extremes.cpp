// Numerical and protocol extremes of a whole run (issue: the fidelity
// ladder): the smallest orifice the geometry allows jams and the run ends
// with a report; the largest flows without jams and keeps every grain; a
// switching period T near 0 switches once per sample and ends after
// switches x T of drop; a T far above the paper's 38.4 d never switches
// within the run, and the closed orifice lets nothing out.
//
// These runs are chaotic: another build, CPU or seed (JAMIX_TEST_SEED) steps
// another realization. So they assert what must hold in any realization
// (every orifice jammed and the run ended for it; only grains already under
// a closed valve leave through it), never what one realization did.
#include <gtest/gtest.h>

#include <set>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "jamix/arches/events.hpp"
#include "jamix/study/run/run.hpp"
#include "jamix/study/run/scene.hpp"
#include "scratch.hpp"

namespace {

namespace fs = std::filesystem;
using namespace jamix::study;

// Three orifices 6 d apart in a 3 d thick slab, soft grains, an 8 d column.
const std::string kSilo = R"(name = "extreme"
seed = 2
[silo]
orifices = 3
orifice_width = 3.0
spacing = 6.0
edge = 3.0
thickness = 3.0
fill_height = 8.0
[contact]
kn = 2e4
[fill]
ke_threshold = 1e-4
[observe]
snapshots = false
mixing = false
)";

struct Result {
  nlohmann::json summary;
  std::vector<jamix::arches::Event> events;
  struct Exit {
    double t;
    long id;
    int orifice;
  };
  std::vector<Exit> exits;
};

Result run(const std::string& name, std::vector<std::string> set) {
  const fs::path dir = jamix::test::scratch_dir("extreme_" + name);
  RunConfig c;
  c.out = dir.string();
  c.quiet = true;
  c.fill_cache = jamix::test::fill_cache_dir();  // this test run's own: the fills are shared by its tests only
  set.insert(set.begin(), "seed=" + std::to_string(jamix::test::chaotic_seed(2)));
  std::ostringstream log;
  EXPECT_EQ(run_scene(parse_scene(kSilo, "extreme.toml", set), c, log), 0) << log.str();
  Result r;
  std::ifstream in(dir / "summary.json");
  in >> r.summary;
  r.events = jamix::arches::read_events_file((dir / "events.jsonl").string());
  std::ifstream ef(dir / "efflux.csv");
  std::string line;
  std::getline(ef, line);
  while (std::getline(ef, line)) {
    double t;
    long id;
    int k;
    if (std::sscanf(line.c_str(), "%lf,%ld,%d", &t, &id, &k) == 3) r.exits.push_back({t, id, k});
  }
  return r;
}

int count(const Result& r, jamix::arches::EventKind kind, int orifice = 0) {
  int n = 0;
  for (const auto& e : r.events) n += e.kind == kind && (orifice == 0 || e.orifice == orifice);
  return n;
}

TEST(Extremes, SmallestOrificeJamsAndTheRunEndsWithAReport) {
  // The geometry allows any width above the largest grain (1.15 d): 1.2 d.
  const Result r = run("small", {"silo.orifice_width=1.2", "integration.duration=200", "silo.edge=3.0"});
  const std::string why = r.summary["ended_because"];
  EXPECT_NE(why.find("every orifice jammed"), std::string::npos) << why;
  EXPECT_LT(r.summary["t_end"].get<double>(), 200.0);  // it ended for that reason, not at the planned end
  // Every orifice jammed, and each is jammed at the end: one jam more than unjams. How many
  // times each jammed first is the realization's; the count is not asserted.
  for (int k = 1; k <= 3; ++k) {
    EXPECT_GE(count(r, jamix::arches::EventKind::Jam, k), 1) << "orifice " << k;
    EXPECT_EQ(count(r, jamix::arches::EventKind::Jam, k), count(r, jamix::arches::EventKind::Unjam, k) + 1)
        << "orifice " << k;
  }
  // A 1.2 d slot passes grains only one at a time between arches: a handful per orifice and
  // jam, not a flow. The bound is generous (the widest realizations seen let ~10 through
  // each jam); a flow through a 1.2 d slot would pass hundreds.
  const auto jams = static_cast<std::size_t>(count(r, jamix::arches::EventKind::Jam));
  EXPECT_LT(r.exits.size(), 40 * jams);
}

TEST(Extremes, LargestOrificeFlowsAndKeepsEveryGrain) {
  // The largest width the spacing allows: spacing > D + largest grain, so D = 4.8 d; edge >= D/2 + 1.15.
  const Result wide = run("wide", {"silo.orifice_width=4.8", "silo.edge=3.6", "integration.duration=15"});
  const Result base = run("base", {"silo.edge=3.6", "integration.duration=15"});
  for (const auto& e : wide.events) EXPECT_NE(e.kind, jamix::arches::EventKind::Jam) << "a 4.8 d orifice jammed";
  double w_wide = 0, w_base = 0;
  for (int k = 0; k < 3; ++k) w_wide += wide.summary["flow_rate"][k].get<double>(), w_base += base.summary["flow_rate"][k].get<double>();
  // Wider orifices let more out (Beverloo: (4.8 - 1.2)^1.5 / (3 - 1.2)^1.5 = 2.8; at least 1.5 here, the
  // three merging into one wide slot).
  EXPECT_GT(w_wide, 1.5 * w_base);
  // Single pass: every grain that left was replaced, so as many as right after the fill (same cached fill).
  const Result start = run("wide0", {"silo.orifice_width=4.8", "silo.edge=3.6", "integration.duration=0"});
  EXPECT_EQ(wide.summary["grains"].get<int>(), start.summary["grains"].get<int>());
  EXPECT_GT(wide.exits.size(), 200u);
}

TEST(Extremes, ControlledRunWhoseOpenOrificesJamEnds) {
  // The controlled protocol switches on drop: with orifice 1 closed (period 0) and 2, 3 jammed nothing
  // flows, the drop stops, and the valve would never move. The run must end with that reason
  // (it used to wait for the drop for ever), long before its planned 14 periods of 5 d.
  const Result r = run("small_controlled", {"silo.orifice_width=1.2", "silo.edge=3.0", "protocol.kind=\"controlled\"",
                                            "protocol.T=5.0", "protocol.switch_orifices=[1, 3]",
                                            "protocol.switches=14", "integration.duration=200"});
  // (The 200 tau cap keeps a regression from hanging the test: it would end at the cap instead.)
  const std::string why = r.summary["ended_because"];
  EXPECT_NE(why.find("every open orifice jammed"), std::string::npos) << why;
  EXPECT_LT(r.summary["t_end"].get<double>(), 200.0);
  EXPECT_LT(r.summary["drop"].get<double>(), 5.0);  // not one period of drop
  EXPECT_EQ(count(r, jamix::arches::EventKind::Jam, 1), 0);  // the closed one is closed, not jammed
  for (int k : {2, 3})  // each open one jammed and is jammed at the end (how often: the realization's)
    EXPECT_EQ(count(r, jamix::arches::EventKind::Jam, k), count(r, jamix::arches::EventKind::Unjam, k) + 1)
        << "orifice " << k;
}

TEST(Extremes, TNearZeroSwitchesOncePerSampleAndEndsAfterSwitchesTimesT) {
  const Result r = run("t_small", {"protocol.kind=\"controlled\"", "protocol.T=0.001", "protocol.switches=14",
                                   "protocol.switch_orifices=[1, 3]"});
  // The controlled run's own end: 14 periods of 0.001 d of drop (one sample per switch at most, so a little more).
  EXPECT_GE(r.summary["drop"].get<double>(), 14 * 0.001);
  EXPECT_LT(r.summary["drop"].get<double>(), 0.2);
  EXPECT_EQ(r.summary["periods"].get<int>(), 14);
  // 14 periods: orifice 1 closed in the 7 even ones, orifice 3 in the 7 odd ones; never both at once.
  EXPECT_EQ(count(r, jamix::arches::EventKind::ValveClose, 1), 7);
  EXPECT_EQ(count(r, jamix::arches::EventKind::ValveClose, 3), 7);
  int closed = 0, most = 0;
  for (const auto& e : r.events) {
    if (e.kind == jamix::arches::EventKind::ValveClose) ++closed;
    if (e.kind == jamix::arches::EventKind::ValveOpen) --closed;
    most = std::max(most, closed);
  }
  EXPECT_EQ(most, 1);
}

TEST(Extremes, TFarAboveThePapersNeverSwitchesAndTheClosedOrificeIsShut) {
  const Result r = run("t_large", {"protocol.kind=\"controlled\"", "protocol.T=1000", "protocol.switches=14",
                                   "protocol.switch_orifices=[1, 3]", "integration.drop=1.5"});
  EXPECT_EQ(count(r, jamix::arches::EventKind::ValveClose), 1);  // orifice 1, at the start
  EXPECT_EQ(count(r, jamix::arches::EventKind::ValveClose, 1), 1);
  EXPECT_EQ(count(r, jamix::arches::EventKind::ValveOpen), 0);
  EXPECT_GE(r.summary["drop"].get<double>(), 1.5);
  // Through the closed orifice leave only the grains that were already below the floor top in
  // its throat when the valve closed (the event lists them): nothing passes the frozen region.
  std::set<long> below;
  for (const auto& e : r.events)
    if (e.kind == jamix::arches::EventKind::ValveClose && e.orifice == 1)
      for (const auto& id : e.extra.at("below")) below.insert(id.get<long>());
  int through_closed = 0, other = 0;
  for (const auto& x : r.exits) {
    if (x.orifice == 1) {
      ++through_closed;
      EXPECT_TRUE(below.count(x.id)) << "grain " << x.id << " left through the closed orifice at t = " << x.t
                                     << " tau; it was not below the valve when it closed";
    } else {
      ++other;
    }
  }
  EXPECT_LE(through_closed, static_cast<int>(below.size()));
  EXPECT_GT(other, 50);  // the open orifices flow (3 d slots: hundreds of grains in 1.5 d of drop)
}

}  // namespace
