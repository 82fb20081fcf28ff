// Engine-level invariants: momentum conservation and Newton's third law,
// periodic images, history across rebuilds and removals, frozen grains,
// the 2D mode, the time-step guard and bad input.
#include <gtest/gtest.h>

#include <cmath>
#include <optional>
#include <random>

#include "jamix/dem/checkpoint.hpp"
#include "jamix/dem/errors.hpp"
#include "jamix/dem/time_step.hpp"
#include "jamix/dem/world.hpp"

namespace {

using jamix::Vec3;
using jamix::dem::Dimension;
using jamix::dem::GrainDef;
using jamix::dem::World;
using jamix::dem::WorldDef;

// A random overlapping cluster, periodic in y, with no gravity and no walls:
// nothing external acts on it.
World random_cluster(std::uint64_t seed, int n, double period_y = 4.0) {
  WorldDef def;
  def.gravity = Vec3::Zero();
  def.period_y = period_y;
  def.domain_lo = Vec3(0, 0, 0);
  def.domain_hi = Vec3(8, period_y, 8);
  def.contact.gamma_t = 10.0;
  World w(def);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  for (int i = 0; i < n; ++i) {
    GrainDef g;
    g.diameter = 0.85 + 0.3 * u(rng);
    g.position = Vec3(2 + 4 * u(rng), period_y * u(rng), 2 + 4 * u(rng));
    g.velocity = Vec3(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5);
    g.angular_velocity = Vec3(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5) * 4.0;
    w.add_grain(g);
  }
  return w;
}

TEST(World, MomentumIsConservedAndForcesBalance) {
  World w = random_cluster(7, 120);  // dense enough to have many overlaps
  w.setup();
  const Vec3 p0 = w.momentum();
  double force_scale = 0.0;
  for (int s = 0; s < 2000; ++s) {
    w.step();
    Vec3 total = Vec3::Zero();
    double sum_abs = 0.0;
    for (const Vec3& f : w.state().force) total += f, sum_abs += f.norm();
    force_scale = std::max(force_scale, sum_abs);
    // Every pair force enters twice with opposite signs: the total is zero up to rounding.
    ASSERT_LT(total.norm(), 1e-12 * std::max(1.0, sum_abs)) << "step " << s;
  }
  EXPECT_GT(force_scale, 100.0);  // contacts really acted
  const double p_scale = 120 * 0.5;  // ~ n m |v|
  EXPECT_LT((w.momentum() - p0).norm(), 1e-12 * p_scale);
}

TEST(World, ForcesDoNotDependOnWhereThePeriodicSeamLies) {
  // Shifting every grain in y by a fraction of the period changes which pairs
  // touch through the seam, not the physics.
  World a = random_cluster(11, 80);
  World b = random_cluster(11, 80);
  for (auto& x : b.mutable_state().position) x[1] += 1.7;
  a.setup(), b.setup();
  for (int s = 0; s < 200; ++s) a.step(), b.step();
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_LT((a.state().force[i] - b.state().force[i]).norm(), 1e-8 * (1 + a.state().force[i].norm()));
    EXPECT_LT((a.state().velocity[i] - b.state().velocity[i]).norm(), 1e-10);
  }
}

TEST(World, PeriodicZActsAcrossTheSeamAndWraps) {
  // Two overlapping grains, once straddling the periodic seam in z and once
  // in the middle of the box: the same forces; a falling grain wraps to the top.
  auto pair_force = [](double z_a, double z_b) {
    WorldDef def;
    def.gravity = Vec3::Zero();
    def.domain_lo = Vec3(0, 0, -5);
    def.domain_hi = Vec3(4, 4, 15);
    def.period_y = 4.0;
    def.period_z = 20.0;
    World w(def);
    GrainDef a, b;
    a.position = Vec3(2, 2, z_a);
    b.position = Vec3(2.1, 2, z_b);
    a.velocity = Vec3(0, 0, -0.3);
    w.add_grain(a);
    w.add_grain(b);
    w.setup();
    return w.state().force[0];
  };
  const Vec3 bulk = pair_force(5.0, 5.0 - 0.95);
  const Vec3 seam = pair_force(-4.8, -4.8 - 0.95 + 20.0);  // b sits just below the top, a's image neighbour
  EXPECT_GT(bulk.norm(), 1.0);
  EXPECT_LT((bulk - seam).norm(), 1e-9 * bulk.norm());
  WorldDef def;
  def.domain_lo = Vec3(0, 0, -5);
  def.domain_hi = Vec3(4, 0, 15);
  def.period_z = 20.0;
  World w(def);
  GrainDef g;
  g.position = Vec3(2, 0, -4.9);
  g.velocity = Vec3(0, 0, -2);
  w.add_grain(g);
  w.run(2000);  // 0.2 tau: falls ~0.42 d through the bottom
  EXPECT_GT(w.state().position[0][2], 14.0);
  EXPECT_LT(w.state().position[0][2], 15.0);
}

TEST(World, ListIsCompleteAgainstBruteForce) {
  World w = random_cluster(3, 150);
  w.setup();
  w.run(20);  // the list was built at step 0 and is still in use
  const auto& s = w.state();
  const double py = w.def().period_y;
  int expected = 0, found = 0;
  for (std::size_t i = 0; i < s.size(); ++i)
    for (std::size_t j = i + 1; j < s.size(); ++j) {
      Vec3 d = s.position[i] - s.position[j];
      d[1] -= py * std::round(d[1] / py);
      if (d.norm() < s.radius[i] + s.radius[j]) {  // touching now: must be listed
        ++expected;
        const auto& nl = w.neighbors();
        for (auto k = nl.offsets()[i]; k < nl.offsets()[i + 1]; ++k)
          if (jamix::dem::NeighborList::index_of(nl.partners()[k]) == j) ++found;
      }
    }
  EXPECT_GT(expected, 50);
  EXPECT_EQ(found, expected);
}

TEST(World, HistorySurvivesRebuildAndRemoval) {
  World w = random_cluster(5, 100);
  w.setup();
  w.run(200);
  // Pick a touching pair with history.
  const auto& nl = w.neighbors();
  std::uint32_t a = 0, b = 0;
  Vec3 h = Vec3::Zero();
  for (std::uint32_t i = 0; i + 1 < nl.offsets().size() && h.isZero(0.0); ++i)
    for (auto k = nl.offsets()[i]; k < nl.offsets()[i + 1]; ++k)
      if (!nl.shear()[k].isZero(0.0)) {
        a = i, b = jamix::dem::NeighborList::index_of(nl.partners()[k]), h = nl.shear()[k];
        break;
      }
  ASSERT_FALSE(h.isZero(0.0));
  const auto id_a = w.info().id[a], id_b = w.info().id[b];
  // A forced rebuild keeps it.
  w.mutable_neighbors().rebuild(w.mutable_state());
  EXPECT_EQ(w.neighbors().history(a, b), h);
  // Removing a grain before both shifts their slots; the history follows the ids.
  w.remove_grains(std::vector<std::uint32_t>{0});
  const auto na = static_cast<std::uint32_t>(w.slot_of(id_a)), nb = static_cast<std::uint32_t>(w.slot_of(id_b));
  if (a != 0 && b != 0) {
    EXPECT_EQ(w.neighbors().history(na, nb), h);
    EXPECT_EQ(w.neighbors().history(nb, na), Vec3(-h));  // seen from the other grain
  }
  EXPECT_EQ(w.size(), 99u);
}

// True when two worlds hold the same grains in exactly the same state, bit for bit.
::testing::AssertionResult same_bits(const World& a, const World& b) {
  if (a.size() != b.size()) return ::testing::AssertionFailure() << "sizes " << a.size() << " and " << b.size();
  for (std::size_t i = 0; i < a.size(); ++i) {
    const auto& x = a.state();
    const auto& y = b.state();
    if (x.position[i] != y.position[i] || x.velocity[i] != y.velocity[i] ||
        x.angular_velocity[i] != y.angular_velocity[i] || x.force[i] != y.force[i] || x.torque[i] != y.torque[i])
      return ::testing::AssertionFailure() << "grain " << i << " differs";
  }
  return ::testing::AssertionSuccess();
}

TEST(World, ThreadCountLeavesTheTrajectoryBitIdentical) {
  // Each grain's force terms are added in list-entry order on any number of
  // threads (terms for a grain another thread's rows reach are deferred,
  // World::stage_forces_and_kick), so 1, 2 and 3 threads give the same bits,
  // whatever split the timing-driven balance picks.
  World one = random_cluster(21, 150);
  one.run(100);
  for (int threads : {2, 3}) {
    World many = random_cluster(21, 150);
    many.set_threads(threads);
    many.run(60), many.run(40);  // two runs: the balance is redone after a list rebuild
    EXPECT_TRUE(same_bits(one, many)) << threads << " threads";
  }
  // The control that must fail: one coordinate a single ulp away, so same_bits does compare.
  World nudged = one;
  auto& x = nudged.mutable_state().position[17][0];
  x = std::nextafter(x, 1e9);
  EXPECT_FALSE(same_bits(one, nudged));
}

TEST(World, MoreThreadsThanGrainsStillGiveTheSameBits) {
  // Empty row ranges, a thread whose grains are all shared, and threads
  // changed between runs: the sums keep the one-thread order throughout.
  World one = random_cluster(3, 6), many = random_cluster(3, 6);
  for (World* w : {&one, &many})  // a chain of overlapping grains, so that there are contacts to sum
    for (std::size_t i = 0; i < w->size(); ++i)
      w->mutable_state().position[i] = Vec3(3.0 + 0.8 * i, 2.0, 3.0 + 0.3 * (i % 2));
  one.run(3);
  std::size_t touching = 0;
  for (std::uint8_t t : one.neighbors().touch()) touching += t;
  ASSERT_GT(touching, 2u) << "no contacts: the test would compare free flight only";
  one.run(47);
  many.set_threads(8);
  many.run(20);
  many.set_threads(3);
  many.run(30);
  EXPECT_TRUE(same_bits(one, many));
}

TEST(World, RunOfNStepsEqualsNSingleSteps) {
  // run(n) fuses each step's first half kick and drift into the step before;
  // the state between runs must not show it.
  for (int threads : {1, 2}) {
    World fused = random_cluster(9, 150), single = random_cluster(9, 150);
    fused.set_threads(threads), single.set_threads(threads);
    fused.run(80);
    for (int s = 0; s < 80; ++s) single.step();
    EXPECT_TRUE(same_bits(fused, single)) << threads << " threads";
    EXPECT_EQ(fused.step_count(), single.step_count());
  }
}

TEST(NeighborList, ParallelRebuildBuildsTheSameList) {
  // Rows are built by thread in grain ranges and laid end to end: with two
  // threads the list, its history and its row index must equal one thread's
  // exactly, on a plain rebuild and on one that moves slots (removal).
  World base = random_cluster(5, 150);
  base.run(3);  // overlapping contacts with history (the cluster flies apart later)
  std::size_t with_history = 0;
  for (std::uint8_t t : base.neighbors().touch()) with_history += t;
  ASSERT_GT(with_history, 50u);
  for (bool remove : {false, true}) {
    World one = base, two = base;
    two.set_threads(2);
    for (World* w : {&one, &two}) {
      for (auto& x : w->mutable_state().position) x[0] += 0.01;  // moved: a fresh list
      if (remove) w->remove_grains(std::vector<std::uint32_t>{3, 77});
      else w->mutable_neighbors().rebuild(w->mutable_state());
    }
    const auto& a = one.neighbors();
    const auto& b = two.neighbors();
    ASSERT_EQ(a.entries(), b.entries());
    EXPECT_TRUE(std::equal(a.offsets().begin(), a.offsets().end(), b.offsets().begin()));
    EXPECT_TRUE(std::equal(a.partners().begin(), a.partners().end(), b.partners().begin()));
    EXPECT_TRUE(std::equal(a.rows().begin(), a.rows().end(), b.rows().begin()));
    EXPECT_TRUE(std::equal(a.shear().begin(), a.shear().end(), b.shear().begin()));
    EXPECT_TRUE(std::equal(a.touch().begin(), a.touch().end(), b.touch().begin()));
    // The row index is the CSR layout read the other way.
    for (std::size_t i = 0; i + 1 < a.offsets().size(); ++i)
      for (auto k = a.offsets()[i]; k < a.offsets()[i + 1]; ++k) ASSERT_EQ(a.rows()[k], i);
    std::size_t kept = 0;
    for (std::uint8_t t : b.touch()) kept += t;
    EXPECT_GT(kept, with_history / 2) << (remove ? "after removal" : "plain rebuild");  // history carried over
  }
}

TEST(World, SameThreadCountRepeatsBitForBit) {
  // The split among threads follows measured speed, which differs from run
  // to run; the sums do not: two runs agree exactly.
  World a = random_cluster(21, 150), b = random_cluster(21, 150);
  a.set_threads(2), b.set_threads(2);
  a.run(100), b.run(100);
  for (std::size_t i = 0; i < a.size(); ++i) {
    ASSERT_EQ(a.state().position[i], b.state().position[i]) << "grain " << i;
    ASSERT_EQ(a.state().force[i], b.state().force[i]) << "grain " << i;
  }
}

TEST(World, CellOrderingKeepsIdsAndHistory) {
  // A world that reorders its slots on every rebuild evolves exactly like one
  // that never does, grain by grain (compared by id).
  World plain = random_cluster(4, 120);
  WorldDef def = plain.def();
  def.sort_every = 1;
  World sorted(def);
  for (std::size_t i = 0; i < plain.size(); ++i) {
    GrainDef g;
    g.id = plain.info().id[i];
    g.diameter = 2 * plain.state().radius[i];
    g.position = plain.state().position[i];
    g.velocity = plain.state().velocity[i];
    g.angular_velocity = plain.state().angular_velocity[i];
    sorted.add_grain(g);
  }
  plain.run(300), sorted.run(300);
  EXPECT_GT(sorted.neighbors().builds(), 2u);
  double worst = 0.0;
  for (std::size_t i = 0; i < plain.size(); ++i) {
    const auto j = sorted.slot_of(plain.info().id[i]);
    ASSERT_GE(j, 0);
    Vec3 d = plain.state().position[i] - sorted.state().position[j];
    d[1] -= 4.0 * std::round(d[1] / 4.0);
    worst = std::max(worst, d.norm());
  }
  EXPECT_LT(worst, 1e-10);
}

TEST(World, FrozenGrainsNeverMoveAndReleaseFalls) {
  WorldDef def;
  def.domain_hi = Vec3(4, 4, 4);
  World w(def);
  GrainDef wall;
  wall.wall = true;
  wall.position = Vec3(1, 0, 1);
  wall.velocity = Vec3(1, 1, 1);  // ignored for walls
  GrainDef g;
  g.position = Vec3(3, 0, 3);
  const auto iw = w.add_grain(wall);
  const auto ig = w.add_grain(g);
  w.freeze(ig);
  w.run(1000);
  EXPECT_EQ(w.state().position[iw], Vec3(1, 0, 1));
  EXPECT_EQ(w.state().position[ig], Vec3(3, 0, 3));  // held by a "valve"
  w.release(ig);
  w.run(1000);  // 0.1 tau of free fall: z drops by g t^2 / 2 = 0.005
  EXPECT_NEAR(w.state().position[ig][2], 3.0 - 0.5 * 0.1 * 0.1, 1e-9);
  EXPECT_THROW(w.release(iw), jamix::InputError);
}

TEST(World, DisksStayInTheirPlane) {
  WorldDef def;
  def.dimension = Dimension::Two;
  def.domain_hi = Vec3(10, 0, 10);
  World w(def);
  std::mt19937_64 rng(9);
  std::uniform_real_distribution<double> u(0, 1);
  for (int i = 0; i < 60; ++i) {
    GrainDef g;
    g.diameter = 0.85 + 0.3 * u(rng);
    g.position = Vec3(1 + 8 * u(rng), 0.3, 1 + 8 * u(rng));  // y is dropped for disks
    g.velocity = Vec3(u(rng) - 0.5, 5.0, u(rng) - 0.5);
    g.angular_velocity = Vec3(1, u(rng), 1);
    w.add_grain(g);
  }
  EXPECT_DOUBLE_EQ(w.state().mass[0], std::pow(2 * w.state().radius[0], 2));  // area density 4/pi
  w.run(2000);
  for (std::size_t i = 0; i < w.size(); ++i) {
    EXPECT_EQ(w.state().position[i][1], 0.0);
    EXPECT_EQ(w.state().velocity[i][1], 0.0);
    EXPECT_EQ(w.state().angular_velocity[i][0], 0.0);
    EXPECT_EQ(w.state().angular_velocity[i][2], 0.0);
  }
}

TEST(World, StepAboveTheStabilityBoundIsRefused) {
  WorldDef def;
  def.contact.kn = 2e6;
  def.dt = 1e-3;  // bound for the lightest grain (d = 0.85) is ~6e-4
  World w(def);
  GrainDef g;
  g.diameter = 0.85;
  w.add_grain(g);
  try {
    w.step();
    FAIL() << "a step above the bound was accepted";
  } catch (const jamix::InputError& e) {
    const std::string msg = e.what();
    EXPECT_NE(msg.find("integration.dt = 0.001"), std::string::npos) << msg;
    EXPECT_NE(msg.find("k_n = 2000000"), std::string::npos) << msg;
    EXPECT_NE(msg.find("lightest grain (mass 0.6141"), std::string::npos) << msg;
  }
}

TEST(TimeStep, StabilityBoundIsTheVerletLimit) {
  // Undamped: dt_max = 2 / omega. Damped: the root of omega^2 dt^2 + 2 gamma dt = 4.
  EXPECT_DOUBLE_EQ(jamix::dem::oscillator_stability_bound(100.0, 0.0), 0.02);
  const double dt = jamix::dem::oscillator_stability_bound(100.0, 50.0);
  EXPECT_NEAR(1e4 * dt * dt + 100.0 * dt, 4.0, 1e-12);
}

TEST(TimeStep, BoundIsSharp) {
  // A grain squeezed between two frozen grains is a single oscillator with
  // omega^2 = 2 k_n / m, the normal mode the bound is computed for (a pair of
  // equal grains, m_eff = m/2). Undamped, just under the bound it oscillates
  // with its initial amplitude; just over, the amplitude grows by ~1.5x per
  // step until the grain is thrown out. (The integrator is tested, not the
  // guard, so the guard is skipped.)
  for (double factor : {0.98, 1.02}) {
    jamix::dem::ContactParams c;
    c.gamma_n = 0.0;
    c.mu = 0.0;
    const double omega = std::sqrt(2.0 * c.kn / 1.0);
    WorldDef def;
    def.contact = c;
    def.gravity = Vec3::Zero();
    def.dt = factor * jamix::dem::oscillator_stability_bound(omega, 0.0);
    World w(def);
    GrainDef left, right, middle;
    left.wall = right.wall = true;
    left.position = Vec3(4.0, 0, 4.0);
    right.position = Vec3(5.8, 0, 4.0);     // both overlaps 0.1 d
    middle.position = Vec3(4.901, 0, 4.0);  // 0.001 d off centre
    w.add_grain(left);
    w.add_grain(right);
    const auto m = w.add_grain(middle);
    w.set_needs_setup(false);
    w.mutable_neighbors().rebuild(w.mutable_state());
    double max_speed = 0.0;
    for (int s = 0; s < 400; ++s) {
      w.step();
      max_speed = std::max(max_speed, w.state().velocity[m].norm());
    }
    // Stable: max speed = omega x 0.001 ~ 0.63 d/tau. Unstable: thrown out at tens of d/tau.
    if (factor < 1.0) {
      EXPECT_LT(max_speed, 1.0) << "dt = 0.98 x bound";
    } else {
      EXPECT_GT(max_speed, 10.0) << "dt = 1.02 x bound";
    }
  }
}

TEST(WorldDef, BadInputNamesTheField) {
  WorldDef def;
  def.dt = -1.0;
  EXPECT_THROW(World{def}, jamix::InputError);
  def = WorldDef{};
  def.dimension = Dimension::Two;
  def.period_y = 3.0;
  EXPECT_THROW(World{def}, jamix::InputError);
  def = WorldDef{};
  def.period_y = 2.0;  // below 2 x (1.15 + 0.1)
  try {
    World w(def);
    FAIL();
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("periodic thickness 2 d"), std::string::npos) << e.what();
  }
  World w{WorldDef{}};
  GrainDef g;
  g.diameter = 1.3;  // larger than max_diameter = 1.15
  EXPECT_THROW(w.add_grain(g), jamix::InputError);
}

}  // namespace

namespace {

// A loose lattice of grains without periodic axes (a rebuild's wrapping would round the positions at other times),
// without slot reordering and with gentle velocities, so that placements, not motion, force the rebuilds, and the
// rebuilds' timing alone cannot change a bit.
World open_cluster(std::uint64_t seed) {
  WorldDef def;
  def.gravity = Vec3::Zero();
  def.domain_lo = Vec3(0, 0, 0);
  def.domain_hi = Vec3(9, 9, 9);
  def.contact.gamma_t = 10.0;
  World w(def);
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> u(0, 1);
  for (int i = 0; i < 6; ++i)
    for (int j = 0; j < 5; ++j)
      for (int k = 0; k < 5; ++k) {
        GrainDef g;
        g.diameter = 0.9 + 0.12 * u(rng);
        g.position = Vec3(2 + 1.02 * i, 2 + 1.02 * j, 2 + 1.02 * k) + 0.01 * Vec3(u(rng), u(rng), u(rng));
        g.velocity = Vec3(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5);
        g.angular_velocity = Vec3(u(rng) - 0.5, u(rng) - 0.5, u(rng) - 0.5) * 4.0;
        w.add_grain(g);
      }
  return w;
}

// A spot in the box, far from where grain `slot` is, at which it touches nothing (brute force), drawn from rng.
Vec3 free_spot(const World& w, std::uint32_t slot, std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(0, 1);
  const auto& s = w.state();
  for (int attempt = 0; attempt < 10000; ++attempt) {
    const Vec3 x(1 + 7 * u(rng), 1 + 7 * u(rng), 1 + 7 * u(rng));
    bool clear = (x - s.position[slot]).norm() > 3.0;  // far from where it was: its old neighbours lose it
    for (std::size_t j = 0; j < s.size() && clear; ++j)
      clear = j == slot || (x - s.position[j]).norm() > s.radius[slot] + s.radius[j] + 0.02;
    if (clear) return x;
  }
  return s.position[slot];
}

}  // namespace

// A grain put back elsewhere (World::place, as the single-pass feed does at every exit) enters the neighbour list
// by a patch instead of a rebuild: the touching pairs, their order in each row and every other pair's history are
// those of the full rebuild, so the trajectory is the same bit for bit, with fewer rebuilds. A run resumed from a
// checkpoint taken between patches goes on patching as the uninterrupted one does.
TEST(World, PatchedPlacementsGiveTheTrajectoryOfFullRebuilds) {
  World rebuilt = open_cluster(31), patched = open_cluster(31);
  rebuilt.set_patch_placements(false);
  patched.set_patch_placements(true);
  rebuilt.run(5), patched.run(5);
  std::optional<World> resumed;
  std::mt19937_64 rng(8);
  const int n = static_cast<int>(rebuilt.size());
  for (int round = 0; round < 60; ++round) {
    rebuilt.run(20), patched.run(20);
    if (resumed) resumed->run(20);
    // One or two placements per round, the second sometimes next to the first.
    for (int k = 0; k < 1 + round % 2; ++k) {
      const auto slot = static_cast<std::uint32_t>((37 * round + 11 * k) % n);
      const Vec3 spot = free_spot(rebuilt, slot, rng);
      rebuilt.place(slot, spot, Vec3::Zero());
      patched.place(slot, spot, Vec3::Zero());
      if (resumed) resumed->place(slot, spot, Vec3::Zero());
    }
    if (round == 30) {  // a checkpoint between a patch and the next rebuild
      resumed.emplace(open_cluster(31));
      resumed->set_patch_placements(true);
      jamix::dem::restore_world(*resumed, jamix::dem::save_world(patched));
    }
    ASSERT_TRUE(same_bits(rebuilt, patched)) << "round " << round;
  }
  rebuilt.run(50), patched.run(50), resumed->run(50);
  EXPECT_TRUE(same_bits(rebuilt, patched));
  EXPECT_TRUE(same_bits(patched, *resumed));
  EXPECT_LT(patched.neighbors().builds() * 3, rebuilt.neighbors().builds()) << "the patch did not run";
  // The control that must fail: one placement not made in the patched world.
  World missed = patched;
  rebuilt.place(5, free_spot(rebuilt, 5, rng), Vec3::Zero());
  rebuilt.run(20), missed.run(20);
  EXPECT_FALSE(same_bits(rebuilt, missed));
}
