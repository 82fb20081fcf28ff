// The silo at run time: exits through the right orifice, the three feed
// modes, valves that freeze exactly their region, events, the blow-up guard.
#include <gtest/gtest.h>

#include <map>
#include <random>
#include <set>

#include "jamix/dem/errors.hpp"
#include "jamix/dem/silo.hpp"
#include "scratch.hpp"

namespace {

using jamix::Vec3;
using namespace jamix::dem;

// A small 2D silo (fast): 3 orifices of width 5 d (disks clog easily below
// ~5 d), ~250 disks, soft grains.
SiloBuildDef small_build() {
  SiloBuildDef b;
  b.geometry.orifices = 3;
  b.geometry.orifice_width = 5.0;
  b.geometry.spacing = 8.0;
  b.geometry.edge = 5.0;
  b.geometry.thickness = 0.0;
  b.fill_height = 8.0;
  return b;
}

// A chaotic run: every test on it must pass for any seed (JAMIX_TEST_SEED).
Silo settled_silo(FeedMode feed, std::uint64_t seed = jamix::test::chaotic_seed(5),
                  double settle_search = SiloRunDef{}.settle_search, FeedColor feed_color = FeedColor::Leaver,
                  const SiloBuildDef& b = small_build()) {
  WorldDef wd = silo_world_def(b, initial_column_height(b));
  wd.contact.kn = 2e4;
  wd.dt = 2e-4;
  World w(wd);
  std::mt19937_64 rng(seed);
  SiloLayout layout = build_silo(w, b, rng);
  w.run(40000);  // 8 tau of sedimentation onto the plugged floor
  SiloRunDef run;
  run.feed = feed;
  run.settle_search = settle_search;
  run.feed_color = feed_color;
  Silo silo(std::move(w), b, run, layout, seed);
  silo.remove_plugs();
  return silo;
}

struct Log : SiloObserver {
  std::vector<EffluxEvent> efflux;
  std::vector<InsertEvent> inserts;
  std::vector<ValveEvent> valves;
  void on_efflux(const EffluxEvent& e) override { efflux.push_back(e); }
  void on_insert(const InsertEvent& e) override { inserts.push_back(e); }
  void on_valve(const ValveEvent& e) override { valves.push_back(e); }
};

// Watches every (re)insertion: how close the new grain came to any other
// (centre distance / radii sum; >= 1 means it touches nothing) and how high
// it was put.
struct InsertionCheck : SiloObserver {
  explicit InsertionCheck(const Silo& s) : silo(&s) {}
  const Silo* silo;
  double worst = 1.0;    // smallest centre distance / radii sum at insertion
  double highest = 0.0;  // [d] highest insertion
  void on_insert(const InsertEvent& e) override {
    const auto& s = silo->world().state();
    const auto slot = silo->world().slot_of(e.id);
    for (std::size_t j = 0; j < s.size(); ++j)
      if (static_cast<std::int64_t>(j) != slot)
        worst = std::min(worst, (s.position[j] - e.position).norm() / (s.radius[j] + s.radius[slot]));
    highest = std::max(highest, e.position[2]);
  }
};

std::map<int, int> color_counts(const World& w) {
  std::map<int, int> c;
  for (std::size_t i = 0; i < w.size(); ++i)
    if (!w.info().wall[i]) ++c[w.info().color[i]];
  return c;
}

TEST(Silo, GrainsLeaveThroughTheNearestOrifice) {
  Silo silo = settled_silo(FeedMode::None);
  Log log;
  silo.subscribe(&log);
  const std::size_t before = silo.world().mobile_count();
  silo.run(30000);  // 6 tau (the first leavers need ~2 tau to fall from rest to the exit depth)
  ASSERT_GT(log.efflux.size(), 20u);
  EXPECT_EQ(silo.world().mobile_count() + log.efflux.size(), before);  // feed none: gone for good
  const auto& g = silo.geometry();
  for (const auto& e : log.efflux) {
    // A grain can only have fallen through the gap: |x - x_k| < D/2 + its radius.
    EXPECT_LT(std::fabs(e.x_exit - g.orifice_center(e.orifice)), 0.5 * g.orifice_width + 0.6) << "id " << e.id;
    EXPECT_GE(e.color, 0);
  }
  std::uint64_t total = 0;
  for (auto n : silo.exits()) total += n;
  EXPECT_EQ(total, log.efflux.size());
}

TEST(Silo, SinglePassKeepsEveryColourAndNeverOverlaps) {
  Silo silo = settled_silo(FeedMode::SinglePass);
  const auto counts0 = color_counts(silo.world());
  InsertionCheck check(silo);
  Log log;
  silo.subscribe(&log);
  silo.subscribe(&check);
  silo.run(30000);
  ASSERT_GT(log.inserts.size(), 20u);
  EXPECT_EQ(log.inserts.size(), log.efflux.size());
  EXPECT_EQ(color_counts(silo.world()), counts0);
  EXPECT_GE(check.worst, 1.0);  // inserted grains touch nothing
  // New grains get new ids, placed within their colour's band.
  std::set<std::int64_t> exited;
  for (const auto& e : log.efflux) exited.insert(e.id);
  for (const auto& e : log.inserts) {
    EXPECT_FALSE(exited.count(e.id)) << "a new grain reused the id of a leaver";
    EXPECT_EQ(color_band(silo.geometry(), e.position[0]), e.color);
  }
}

// band_layout = centered: bands one spacing wide over their orifices, the
// strips by the walls uncoloured. The feed keeps each strip's column as it
// keeps each band's: an uncoloured leaver comes back uncoloured, in the strip
// on its side of the silo, and every colour's count (-1 included) is kept.
TEST(Silo, CenteredBandsKeepTheUncolouredStripsByTheWalls) {
  SiloBuildDef b = small_build();
  b.geometry.edge = 8.0;  // strips of edge - spacing/2 = 4 d by each wall
  b.geometry.band_layout = BandLayout::Centered;
  ASSERT_DOUBLE_EQ(b.geometry.uncolored_strip(), 4.0);
  Silo silo = settled_silo(FeedMode::SinglePass, jamix::test::chaotic_seed(5), SiloRunDef{}.settle_search,
                           FeedColor::Leaver, b);
  const auto counts0 = color_counts(silo.world());
  ASSERT_GT(counts0.count(-1), 0u) << "the strips hold no grain";
  Log log;
  silo.subscribe(&log);
  silo.run(60000);  // 12 tau
  ASSERT_EQ(log.inserts.size(), log.efflux.size());
  const double L = silo.geometry().width();
  long uncoloured = 0;
  for (std::size_t n = 0; n < log.efflux.size(); ++n) {
    const EffluxEvent& e = log.efflux[n];
    const InsertEvent& ins = log.inserts[n];
    EXPECT_EQ(ins.color, e.color) << "leaver " << e.id;
    EXPECT_EQ(color_band(silo.geometry(), ins.position[0]), ins.color) << "x " << ins.position[0];
    if (e.color < 0) {
      ++uncoloured;
      EXPECT_EQ(ins.position[0] < 0.5 * L, e.x_exit < 0.5 * L) << "an uncoloured grain came back on the other side";
    }
  }
  EXPECT_GT(uncoloured, 0) << "no uncoloured grain left: the strips' feed went untested";
  EXPECT_EQ(color_counts(silo.world()), counts0);
}

// feed_color = lowest: each replacement goes on the column whose surface is
// lowest, in that column's colour, so the columns keep their heights: with
// the middle orifice closed (the outer bands drain fastest), the band
// surfaces stay within two grain diameters of one another. (The leaver rule
// fails this: spreads of 2.7 and 3.5 d for test seeds 1 and 2.)
TEST(Silo, SinglePassToTheLowestColumnKeepsTheSurfaceFlat) {
  Silo silo = settled_silo(FeedMode::SinglePass, jamix::test::chaotic_seed(5), SiloRunDef{}.settle_search,
                           FeedColor::Lowest);
  silo.close_orifice(2);
  Log log;
  silo.subscribe(&log);
  silo.run(60000);  // 12 tau
  ASSERT_GT(log.inserts.size(), 20u);
  ASSERT_EQ(log.inserts.size(), log.efflux.size());
  for (const auto& ins : log.inserts) EXPECT_EQ(color_band(silo.geometry(), ins.position[0]), ins.color);
  // Each band's surface: the mean resting height of a mean grain at four x across it.
  const SiloGeometry& g = silo.geometry();
  double lo = 1e9, hi = -1e9;
  for (int b = 0; b < g.orifices; ++b) {
    const auto span = color_band_span(g, b);
    double h = 0.0;
    for (int q = 0; q < 4; ++q)
      h += resting_height(silo.world(), silo.run_def(), span.lo + (q + 0.5) * (span.hi - span.lo) / 4.0, 0.0, 0.5, -1);
    lo = std::min(lo, h / 4.0), hi = std::max(hi, h / 4.0);
  }
  EXPECT_LT(hi - lo, 2.0) << "band surfaces from " << lo << " to " << hi << " d";
}

// feed_color = orifice: each replacement goes on the band above the orifice
// its leaver left by, in that band's colour, so colour counts move by exactly
// the cross flow (leavers whose colour is not their orifice's band).
TEST(Silo, SinglePassByOrificeRefillsTheDrainedBand) {
  Silo silo = settled_silo(FeedMode::SinglePass, jamix::test::chaotic_seed(5), SiloRunDef{}.settle_search,
                           FeedColor::Orifice);
  auto counts = color_counts(silo.world());
  // The middle orifice closed: its band drains through the outer two, so
  // grains surely leave by another band's orifice.
  silo.close_orifice(2);
  Log log;
  silo.subscribe(&log);
  silo.run(60000);  // 12 tau
  ASSERT_GT(log.inserts.size(), 20u);
  ASSERT_EQ(log.inserts.size(), log.efflux.size());
  long crossed = 0;
  for (std::size_t n = 0; n < log.efflux.size(); ++n) {
    const EffluxEvent& e = log.efflux[n];
    const InsertEvent& ins = log.inserts[n];  // a leaver's replacement is announced right after it
    EXPECT_EQ(ins.color, e.orifice - 1) << "leaver " << e.id;
    EXPECT_EQ(color_band(silo.geometry(), ins.position[0]), ins.color);
    --counts[e.color];
    ++counts[ins.color];
    crossed += e.color != e.orifice - 1;
  }
  EXPECT_EQ(color_counts(silo.world()), counts);
  // Some grains left by another band's orifice, so the two rules really
  // differ on this run (under the default rule the first EXPECT above fails).
  EXPECT_GT(crossed, 0) << "no cross flow: the test cannot tell the rules apart";
}

// The same grain goes back on the surface at the x where it left: exactly
// with settle_search = 0, within settle_search (1 d) by default.
TEST(Silo, MultipassPutsTheSameGrainBackWhereItLeft) {
  for (double search : {0.0, 1.0}) {
    Silo silo = settled_silo(FeedMode::Multipass, 5, search);
    std::set<std::int64_t> ids0(silo.world().info().id.begin(), silo.world().info().id.end());
    Log log;
    silo.subscribe(&log);
    silo.run(30000);
    ASSERT_GT(log.inserts.size(), 20u);
    std::set<std::int64_t> ids1(silo.world().info().id.begin(), silo.world().info().id.end());
    EXPECT_EQ(ids0, ids1);
    int moved = 0;
    for (std::size_t k = 0; k < log.inserts.size(); ++k) {
      EXPECT_EQ(log.inserts[k].id, log.efflux[k].id);
      EXPECT_TRUE(log.inserts[k].reinserted);
      const double dx = std::fabs(log.inserts[k].position[0] - log.efflux[k].x_exit);
      EXPECT_LE(dx, search + 1e-12) << "settle_search " << search;
      moved += dx > 1e-12;
      // On the pile, not at the floor: the crater over an orifice of this
      // tiny silo dips to about 2 d, the rest of the surface lies near 8 d.
      EXPECT_GT(log.inserts[k].position[2], 1.5);
    }
    if (search > 0.0) {
      EXPECT_GT(moved, 0) << "the search never moved a grain: is it on?";
    }
  }
}

// Regression: reinserting on the highest grain of any kind put grains on
// others still in flight, and in ~20 tau the strips above the orifices grew
// columns of airborne grains tens of d high (the mean drop ran away). Now a
// grain rests on the pile (grains that touch something), never overlaps one
// in flight, and the pile stays near the fill height.
TEST(Silo, ReinsertionRestsOnThePile) {
  Silo silo = settled_silo(FeedMode::Multipass);
  InsertionCheck check(silo);
  silo.subscribe(&check);
  silo.run(200000);  // 40 tau: about 4 passes per grain
  std::uint64_t exits = 0;
  for (auto n : silo.exits()) exits += n;
  ASSERT_GT(exits, 500u);
  EXPECT_GE(check.worst, 1.0);
  // Fill height 8 d. At ~4 reinsertions per tau into each orifice's strip
  // the heaps over the orifices stand steep and high in this tiny silo
  // (22.6 d at the end of the 40 tau here: a real pile, fed faster than it
  // spreads); the runaway put grains at 105 d.
  EXPECT_LT(check.highest, 30.0);
  double top = 0.0;
  const auto& st = silo.world().state();
  for (std::size_t i = 0; i < st.size(); ++i)
    if (!silo.world().info().wall[i]) top = std::max(top, st.position[i][2]);
  EXPECT_LT(top, 30.0);
}

TEST(Silo, ValveFreezesItsRegionAndStopsTheFlow) {
  Silo silo = settled_silo(FeedMode::SinglePass);
  Log log;
  silo.subscribe(&log);
  silo.run(15000);  // flowing
  silo.close_orifice(2);
  ASSERT_EQ(log.valves.size(), 1u);
  EXPECT_FALSE(log.valves[0].open);
  const auto& g = silo.geometry();
  const auto& s = silo.world().state();
  std::vector<std::int64_t> frozen;
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (silo.world().info().wall[i]) continue;
    // The default region: the clear gap plus one largest grain (ValveDef::width).
    const double half = 0.5 * (g.orifice_width + small_build().largest_diameter());
    const bool in_region = std::fabs(s.position[i][0] - g.orifice_center(2)) < half && s.position[i][2] > 0.0 &&
                           s.position[i][2] < 5.0;
    EXPECT_EQ(s.is_frozen(i), in_region) << "grain " << silo.world().info().id[i];
    if (in_region) frozen.push_back(silo.world().info().id[i]);
  }
  EXPECT_EQ(static_cast<int>(frozen.size()), log.valves[0].grains);
  EXPECT_GT(frozen.size(), 3u);
  std::map<std::int64_t, Vec3> held;
  for (auto id : frozen) held[id] = s.position[silo.world().slot_of(id)];
  const double t_close = silo.world().time();
  silo.run(10000);
  // Only the grains already in the throat when it closed (the event lists them) may leave.
  const std::set<std::int64_t> below(log.valves[0].below.begin(), log.valves[0].below.end());
  for (const auto& e : log.efflux)
    if (e.orifice == 2 && e.t > t_close) {
      EXPECT_TRUE(below.count(e.id)) << "grain " << e.id << " left through the closed orifice 2 at t = " << e.t;
    }
  for (auto& [id, x] : held) EXPECT_EQ(silo.world().state().position[silo.world().slot_of(id)], x);
  silo.open_orifice(2);
  EXPECT_EQ(log.valves.back().grains, static_cast<int>(frozen.size()));
  const std::size_t n = log.efflux.size();
  silo.run(20000);
  int through_2 = 0;
  for (std::size_t k = n; k < log.efflux.size(); ++k) through_2 += log.efflux[k].orifice == 2;
  EXPECT_GT(through_2, 5);  // flows again
  EXPECT_THROW(silo.close_orifice(4), jamix::InputError);
}

TEST(Silo, ThreadsAndRunPiecesLeaveTheFlowBitIdentical) {
  // Silo::run steps the world in pieces that end at the exit checks (each a
  // World::run with the drift fused into the step before); on more threads
  // the force sums keep the one-thread order. Neither may change a bit of the
  // flow: walls, gravity, exits and reinsertion included.
  Silo a = settled_silo(FeedMode::Multipass), b = a, c = a;
  Log log_a, log_b, log_c;
  a.subscribe(&log_a), b.subscribe(&log_b), c.subscribe(&log_c);
  b.mutable_world().set_threads(2);
  c.mutable_world().set_threads(3);
  a.run(20000);
  for (int s = 0; s < 20000; ++s) b.step();
  c.run(12345), c.run(7655);
  ASSERT_GT(log_a.efflux.size(), 10u);  // the test must see grains leave and come back
  for (const Silo* other : {&b, &c}) {
    ASSERT_EQ(other->world().size(), a.world().size());
    for (std::size_t i = 0; i < a.world().size(); ++i) {
      ASSERT_EQ(other->world().state().position[i], a.world().state().position[i]) << "grain " << i;
      ASSERT_EQ(other->world().state().velocity[i], a.world().state().velocity[i]) << "grain " << i;
    }
  }
  for (const Log* other : {&log_b, &log_c}) {
    ASSERT_EQ(other->efflux.size(), log_a.efflux.size());
    for (std::size_t e = 0; e < log_a.efflux.size(); ++e) {
      EXPECT_EQ(other->efflux[e].id, log_a.efflux[e].id);
      EXPECT_EQ(other->efflux[e].t, log_a.efflux[e].t);
    }
  }
}

TEST(Silo, GuardStopsOnABlowUpAndSaysWhere) {
  Silo silo = settled_silo(FeedMode::None);
  silo.check_health();  // a settled silo is healthy
  auto& st = silo.mutable_world().mutable_state();
  // Push one mobile grain halfway into another.
  std::uint32_t a = 0;
  while (silo.world().info().wall[a]) ++a;
  std::uint32_t b = a + 1;
  while (silo.world().info().wall[b]) ++b;
  st.position[b] = st.position[a] + Vec3(0.5 * (st.radius[a] + st.radius[b]), 0, 0);
  silo.mutable_world().mutable_neighbors().rebuild(silo.mutable_world().mutable_state());
  try {
    silo.check_health();
    FAIL() << "a 50 % overlap passed the guard";
  } catch (const jamix::SimulationError& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("overlap by 50.0 %"), std::string::npos) << m;
    EXPECT_NE(m.find(std::to_string(silo.world().info().id[a])), std::string::npos) << m;
    EXPECT_NE(m.find("step"), std::string::npos) << m;
  }
  st.velocity[a] = Vec3(std::nan(""), 0, 0);
  EXPECT_THROW(silo.check_health(), jamix::SimulationError);
}

}  // namespace

// Every grain the feed puts back enters the neighbour list by a patch (World::set_patch_placements, on by default)
// instead of a rebuild. Whatever the patch does, the force loop must see every touching pair: checked against all
// pairs, the periodic image in y included, after every run piece of a quasi-3D silo with the single-pass feed, for
// the patched world and, as the control, for one that rebuilds.
TEST(Silo, PatchedPlacementsKeepEveryTouchingPairListed) {
  SiloBuildDef b = small_build();
  b.geometry.thickness = 3.0;
  b.geometry.orifice_width = 3.0;
  b.fill_height = 6.0;
  for (bool patch : {true, false}) {
    WorldDef wd = silo_world_def(b, initial_column_height(b));
    wd.contact.kn = 2e4;
    wd.dt = 2e-4;
    World w(wd);
    w.set_patch_placements(patch);
    std::mt19937_64 rng(jamix::test::chaotic_seed(6));
    SiloLayout layout = build_silo(w, b, rng);
    w.run(20000);
    SiloRunDef run;
    run.feed = FeedMode::SinglePass;
    Silo silo(std::move(w), b, run, layout, 6);
    silo.remove_plugs();
    Log log;
    silo.subscribe(&log);
    const double py = silo.world().def().period_y;
    ASSERT_GT(py, 0.0);
    silo.run(12000);  // 2.4 tau: the first leavers need ~2 tau to reach the exit depth
    int touching = 0, missing = 0;
    for (int piece = 0; piece < 400; ++piece) {
      silo.run(20);
      const auto& s = silo.world().state();
      const auto& nl = silo.world().neighbors();
      for (std::size_t i = 0; i < s.size(); ++i)
        for (std::size_t j = i + 1; j < s.size(); ++j) {
          if (s.is_frozen(i) && s.is_frozen(j)) continue;  // wall-wall pairs are never listed
          Vec3 d = s.position[i] - s.position[j];
          d[1] -= py * std::round(d[1] / py);
          if (d.norm() >= s.radius[i] + s.radius[j]) continue;
          ++touching;
          bool listed = false;
          for (auto k = nl.offsets()[i]; k < nl.offsets()[i + 1] && !listed; ++k)
            listed = NeighborList::index_of(nl.partners()[k]) == j;
          missing += !listed;
        }
    }
    EXPECT_GT(log.inserts.size(), 30u) << "patch " << patch;
    EXPECT_GT(touching, 100000) << "patch " << patch;
    EXPECT_EQ(missing, 0) << "patch " << patch << ": touching pairs absent from the list";
  }
}
