// Numerical and protocol extremes of a whole run (issue: the fidelity
// ladder): the smallest orifice the geometry allows jams and the run ends
// with a report; the largest flows without jams and keeps every grain; a
// switching period T near 0 switches once per sample and ends after
// switches x T of drop; a T far above the paper's 38.4 d never switches
// within the run, and the closed orifice lets nothing out.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "jamix/arches/events.hpp"
#include "jamix/study/run.hpp"
#include "jamix/study/scene.hpp"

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
  std::vector<std::pair<double, int>> exits;  // t, orifice
};

Result run(const std::string& name, const std::vector<std::string>& set) {
  const fs::path dir = fs::temp_directory_path() / ("jamix_extreme_" + name);
  fs::remove_all(dir);
  RunConfig c;
  c.out = dir.string();
  c.quiet = true;
  c.fill_cache = (fs::temp_directory_path() / "jamix_extreme_fills").string();
  std::ostringstream log;
  EXPECT_EQ(run_scene(parse_scene(kSilo, "extreme.toml", set), c, log), 0);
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
    if (std::sscanf(line.c_str(), "%lf,%ld,%d", &t, &id, &k) == 3) r.exits.emplace_back(t, k);
  }
  return r;
}

TEST(Extremes, SmallestOrificeJamsAndTheRunEndsWithAReport) {
  // The geometry allows any width above the largest grain (1.15 d): 1.2 d.
  const Result r = run("small", {"silo.orifice_width=1.2", "integration.duration=200", "silo.edge=3.0"});
  const std::string why = r.summary["ended_because"];
  EXPECT_NE(why.find("every orifice jammed"), std::string::npos) << why;
  EXPECT_LT(r.summary["t_end"].get<double>(), 60.0);  // long before the planned 200 tau
  int jams = 0;
  for (const auto& e : r.events) jams += e.kind == jamix::arches::EventKind::Jam;
  EXPECT_EQ(jams, 3);
  EXPECT_LT(r.exits.size(), 60u);  // a handful of grains, not a flow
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

int count(const Result& r, jamix::arches::EventKind kind, int orifice = 0) {
  int n = 0;
  for (const auto& e : r.events) n += e.kind == kind && (orifice == 0 || e.orifice == orifice);
  return n;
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
  EXPECT_LT(r.summary["t_end"].get<double>(), 60.0);
  EXPECT_LT(r.summary["drop"].get<double>(), 5.0);  // not one period of drop
  EXPECT_EQ(count(r, jamix::arches::EventKind::Jam, 1), 0);  // the closed one is closed, not jammed
  EXPECT_EQ(count(r, jamix::arches::EventKind::Jam), 2);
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
  // Nothing leaves through the closed orifice once the grains already below the valve are out (1 tau).
  int late = 0, other = 0;
  for (const auto& [t, k] : r.exits) {
    if (k == 1 && t > 1.0) ++late;
    if (k != 1) ++other;
  }
  EXPECT_EQ(late, 0);
  EXPECT_GT(other, 50);
}

}  // namespace
