// The fill's settle test (study/run/fill.hpp).
#include <gtest/gtest.h>

#include <cmath>

#include "jamix/dem/world.hpp"
#include "jamix/study/run/fill.hpp"

namespace {

using jamix::Vec3;
using jamix::dem::GrainDef;
using jamix::dem::World;
using jamix::dem::WorldDef;

// A grain squeezed between two frozen grains on the x axis, spinning about x,
// the line of its two contacts: what held the quickstart's fill above its
// threshold for 400 tau. Spin about a contact normal makes no tangential slip
// (v_t = (omega x n) R = 0), so the Hookean history law, like LAMMPS's, never
// slows it.
World squeezed_spinner(double spin) {
  WorldDef def;
  def.gravity = Vec3::Zero();
  def.dt = 1e-4;
  def.domain_lo = Vec3(-5, -5, -5);
  def.domain_hi = Vec3(5, 5, 5);
  World w(def);
  const double overlap = 1e-3;  // [d] each side, held by the frozen neighbours
  GrainDef left, right, middle;
  left.wall = right.wall = true;
  left.position = Vec3(-(1.0 - overlap), 0, 0);
  right.position = Vec3(1.0 - overlap, 0, 0);
  middle.angular_velocity = Vec3(spin, 0, 0);
  w.add_grain(left);
  w.add_grain(right);
  w.add_grain(middle);
  return w;
}

TEST(Fill, SpinAboutTheContactLineIsNotDamped) {
  World w = squeezed_spinner(1.0);
  const double e0 = w.kinetic_energy();
  w.run(20000);  // 2 tau: hundreds of contact times at k_n = 2e5
  // The physics the settle test must live with: the spin stays (to 1e-9
  // relative: no torque arises at all, only rounding), the grain stays put.
  EXPECT_NEAR(w.kinetic_energy(), e0, 1e-9 * e0);
  EXPECT_LT(w.translational_kinetic_energy(), 1e-20);
}

TEST(Fill, SettlesOnTranslationWhileAGrainSpins) {
  World w = squeezed_spinner(1.0);
  jamix::study::FillDef def;
  def.ke_threshold = 1e-8;
  def.max_time = 1.0;
  const auto r = jamix::study::settle(w, def);
  EXPECT_TRUE(r.settled);
  EXPECT_LT(r.time, 0.1);  // at the first check
  // Must fail: judged by the total energy the same grain never settles.
  EXPECT_GT(w.kinetic_energy(), def.ke_threshold * 1e4);
}

TEST(Fill, AMovingGrainIsNotSettled) {
  World w = squeezed_spinner(0.0);
  GrainDef flying;
  flying.position = Vec3(0, 3, 0);
  flying.velocity = Vec3(0, 0, 0.01);  // drifts without gravity: 1.3e-5 m g d per grain, far above the threshold
  w.add_grain(flying);
  jamix::study::FillDef def;
  def.ke_threshold = 1e-8;
  def.max_time = 0.2;
  const auto r = jamix::study::settle(w, def);
  EXPECT_FALSE(r.settled);
  EXPECT_GT(r.ke_per_grain, def.ke_threshold);
}

}  // namespace
