// The paper's regime check (study/analysis/regime.hpp) on hand-made runs whose answer
// is known exactly: the times are multiples of 0.05 tau (the efflux sampling
// step), so every figure below is exact up to one sampling step. With no
// warm-up the exits are read from 5 tau (the window) on: before, no orifice
// can have had an exit that recently.
#include <gtest/gtest.h>

#include "jamix/study/analysis/regime.hpp"

namespace {

using jamix::arches::Event;
using jamix::arches::EventKind;
using jamix::arches::RunRecord;

// Three orifices over [0, 400] tau. Orifices 1 and 2 always flow (an exit
// every 0.5 tau); orifice 3 jams at 10 + 30 i and unjams at 20 + 30 i for
// i < jams, exiting only while it flows.
RunRecord two_always_flowing(int jams) {
  RunRecord run;
  run.name = "synthetic";
  run.orifices = 3;
  run.t_start = 0.0;
  run.t_end = 400.0;
  auto jammed3 = [&](double t) {
    for (int i = 0; i < jams; ++i)
      if (t >= 10.0 + 30.0 * i && t < 20.0 + 30.0 * i) return true;
    return false;
  };
  for (double t = 0.25; t < 400.0; t += 0.5) {
    run.efflux.push_back({t, -1, 1, -1, 0.0});
    run.efflux.push_back({t, -1, 2, -1, 0.0});
    if (!jammed3(t)) run.efflux.push_back({t, -1, 3, -1, 0.0});
  }
  for (int i = 0; i < jams; ++i) {
    run.events.push_back({10.0 + 30.0 * i, EventKind::Jam, 3, {}});
    run.events.push_back({20.0 + 30.0 * i, EventKind::Unjam, 3, {}});
  }
  return run;
}

jamix::study::RegimeCriteria criteria() {
  jamix::study::RegimeCriteria c;
  c.warmup = 0.0;
  return c;
}

TEST(Regime, TwoAlwaysFlowingAndTwelveJamsMeetsEveryCriterion) {
  const auto c = jamix::study::check_regime(two_always_flowing(12), criteria());
  EXPECT_EQ(c.jams, 12);
  EXPECT_EQ(c.unjams, 12);
  EXPECT_DOUBLE_EQ(c.t_end - c.t_from, 400.0);
  EXPECT_NEAR(c.p_flowing_ge2, 1.0, 1e-12);
  EXPECT_NEAR(c.p_exits_ge2, 1.0, 1e-12);
  EXPECT_EQ(c.all_jammed_time, 0.0);
  EXPECT_EQ(c.no_exit_time, 0.0);
  EXPECT_TRUE(c.met());
}

TEST(Regime, NineJamsAreTooFew) {
  const auto c = jamix::study::check_regime(two_always_flowing(9), criteria());
  EXPECT_EQ(c.jams, 9);
  EXPECT_TRUE(c.never_all_jammed);
  EXPECT_TRUE(c.two_flowing);
  EXPECT_FALSE(c.enough_jams);
  EXPECT_FALSE(c.met());
}

TEST(Regime, ARunShorterThanTheMinimumAfterItsWarmupFails) {
  auto crit = criteria();
  crit.warmup = 150.0;  // leaves 250 tau < 300
  const auto c = jamix::study::check_regime(two_always_flowing(12), crit);
  EXPECT_DOUBLE_EQ(c.t_from, 150.0);
  EXPECT_FALSE(c.long_enough);
  EXPECT_FALSE(c.met());
  // Exactly the minimum, as a run that sums its steps ends it: long enough.
  RunRecord exact = two_always_flowing(10);  // its last event at 290 tau
  exact.t_end = 319.9999999999989;
  std::erase_if(exact.efflux, [](const auto& e) { return e.t > 319.9; });
  crit.warmup = 20.0;
  EXPECT_TRUE(jamix::study::check_regime(exact, crit).long_enough);
}

// Every orifice jammed for the last 20 tau: the detector sees 20 tau with
// none flowing; the exits (the last at 379.75) see 400 - 384.75 = 15.25 tau
// with no exit in the last 5 tau.
TEST(Regime, AMomentWithEveryOrificeJammedFailsByBothSources) {
  RunRecord run = two_always_flowing(12);
  std::erase_if(run.efflux, [](const auto& e) { return e.orifice != 3 && e.t > 380.0 && e.t < 400.0; });
  // Orifice 3's last jam ended at 350; all three jam at 380 until the end.
  std::erase_if(run.efflux, [](const auto& e) { return e.orifice == 3 && e.t > 380.0; });
  for (int k = 1; k <= 3; ++k) run.events.push_back({380.0, EventKind::Jam, k, {}});
  const auto c = jamix::study::check_regime(run, criteria());
  EXPECT_NEAR(c.all_jammed_time, 20.0, 1e-9);
  EXPECT_NEAR(c.no_exit_time, 15.25, 0.05 + 1e-9);  // one sampling step
  EXPECT_FALSE(c.never_all_jammed);
  EXPECT_FALSE(c.met());
}

// The efflux-based fraction alone: orifices 2 and 3 stop exiting after
// 300 tau with no jam event (as a detector that missed an arch would leave
// it): from 299.75 + 5 tau on only orifice 1 has recent exits, so the exits
// give p(>= 2) = (304.75 - 5) / (400 - 5), while the detector still says 1.
TEST(Regime, ExitsAloneCanFailWhatTheDetectorPasses) {
  RunRecord run = two_always_flowing(12);
  std::erase_if(run.efflux, [](const auto& e) { return e.orifice != 1 && e.t > 300.0; });
  const auto c = jamix::study::check_regime(run, criteria());
  EXPECT_NEAR(c.p_flowing_ge2, 1.0, 1e-12);
  EXPECT_NEAR(c.p_exits_ge2, 299.75 / 395.0, 0.05 / 395.0 + 1e-12);  // one sampling step
  EXPECT_FALSE(c.two_flowing);
  EXPECT_FALSE(c.met());
}

}  // namespace
