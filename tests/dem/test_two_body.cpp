// Two-body physics with analytic answers: head-on collisions (restitution and
// contact time of the damped oscillator), energy conservation without damping,
// and a grain sliding on a frozen floor until it rolls.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <numbers>
#include <ostream>

#include "jamix/dem/time_step.hpp"
#include "jamix/dem/world.hpp"

namespace {

using jamix::Vec3;
using jamix::dem::ContactParams;
using jamix::dem::Dimension;
using jamix::dem::GrainDef;
using jamix::dem::World;
using jamix::dem::WorldDef;

struct Collision {
  double restitution;   // -(normal relative velocity after) / (before)
  double contact_time;  // [tau] from first overlap to separation
  double energy_ratio;  // kinetic energy after / before
};

// Two grains approach head-on along x (no gravity) at relative speed 1 d/tau.
// With `frozen_partner` the second grain is a frozen wall grain (d = 1.15) and
// the first moves at 1 d/tau. The step is t_c / steps_per_collision.
// Overlap start and end are located by linear interpolation of the gap between
// steps: before the first overlap and after separation no force acts, so the
// discrete trajectory is a straight line there and the interpolation is exact.
Collision collide(const ContactParams& contact, bool frozen_partner, double steps_per_collision) {
  const double m = 1.0;  // a d = 1 grain
  const double meff = frozen_partner ? m : 0.5 * m;
  WorldDef def;
  def.contact = contact;
  def.gravity = Vec3::Zero();
  def.dt = jamix::dem::collision_time(contact, meff) / steps_per_collision;
  def.domain_lo = Vec3(-5, -5, -5);
  def.domain_hi = Vec3(5, 5, 5);
  World w(def);
  const double d2 = frozen_partner ? 1.15 : 1.0;
  const double radsum = 0.5 + 0.5 * d2;
  const double gap0 = 0.01;
  GrainDef a;
  a.position = Vec3(-0.5 * (radsum + gap0), 0, 0);
  a.velocity = Vec3(frozen_partner ? 1.0 : 0.5, 0, 0);
  GrainDef b;
  b.diameter = d2;
  b.position = Vec3(0.5 * (radsum + gap0), 0, 0);
  b.velocity = Vec3(frozen_partner ? 0.0 : -0.5, 0, 0);
  b.wall = frozen_partner;
  w.add_grain(a);
  w.add_grain(b);
  const double ke0 = w.kinetic_energy();
  const double vrel0 = a.velocity[0] - b.velocity[0];

  auto gap = [&] { return (w.state().position[1] - w.state().position[0]).norm() - radsum; };
  double t_start = -1, t_end = -1;
  double g_prev = gap();
  for (int s = 0; s < 100000 && t_end < 0; ++s) {
    w.step();
    const double g = gap();
    const double t = w.time();
    if (t_start < 0 && g < 0) t_start = t - def.dt * g / (g - g_prev);           // gap crossed 0 downward
    if (t_start >= 0 && g >= 0 && g_prev < 0) t_end = t - def.dt * g / (g - g_prev);  // and upward
    g_prev = g;
  }
  w.run(10);  // free flight: velocities are final
  const double vrel1 = w.state().velocity[0][0] - w.state().velocity[1][0];
  return {-vrel1 / vrel0, t_end - t_start, w.kinetic_energy() / ke0};
}

struct HeadOnCase {
  double kn;
  bool frozen_partner;
};

void PrintTo(const HeadOnCase& c, std::ostream* os) {
  *os << "k_n " << c.kn << (c.frozen_partner ? ", frozen partner" : ", mobile pair");
}

class HeadOn : public ::testing::TestWithParam<HeadOnCase> {};

TEST_P(HeadOn, RestitutionAndContactTimeMatchTheDampedOscillator) {
  ContactParams c;  // gamma_n = 50, the paper's value
  c.kn = GetParam().kn;
  const double meff = GetParam().frozen_partner ? 1.0 : 0.5;
  // Analytic values (time_step.hpp): t_c = pi / sqrt(k_n/m_eff - gamma_n^2/4), e = exp(-gamma_n t_c / 2).
  const double tc = std::numbers::pi / std::sqrt(c.kn / meff - 0.25 * c.gamma_n * c.gamma_n);
  const double e = std::exp(-0.5 * c.gamma_n * tc);
  // dt = t_c/2000: velocity Verlet's phase error ~ (pi/2000)^2/24 ~ 1e-7 and the
  // half-step lag of the dashpot velocity ~ gamma_n dt / 2 <= 2e-4 relative
  // (k_n = 2e4), both well inside the 1e-3.
  const Collision got = collide(c, GetParam().frozen_partner, 2000.0);
  constexpr double kRelTol = 1e-3;  // issue 2
  std::printf("k_n %.0e %s: t_c %.6g (rel err %.1e), e %.6f (rel err %.1e)\n", c.kn,
              GetParam().frozen_partner ? "frozen partner" : "mobile pair", tc, got.contact_time / tc - 1.0, e,
              got.restitution / e - 1.0);
  EXPECT_NEAR(got.contact_time / tc, 1.0, kRelTol) << "t_c analytic " << tc;
  EXPECT_NEAR(got.restitution / e, 1.0, kRelTol) << "e analytic " << e;
}

INSTANTIATE_TEST_SUITE_P(Stiffness, HeadOn,
                         ::testing::Values(HeadOnCase{2e4, false}, HeadOnCase{2e5, false}, HeadOnCase{2e6, false},
                                           HeadOnCase{2e7, false}, HeadOnCase{2e4, true}, HeadOnCase{2e5, true},
                                           HeadOnCase{2e6, true}, HeadOnCase{2e7, true}),
                         [](const auto& info) {
                           return "kn" + std::to_string(static_cast<long>(info.param.kn)) +
                                  (info.param.frozen_partner ? "_frozen_partner" : "_mobile_pair");
                         });

TEST(HeadOn, AtTheDefaultStepTheErrorIsStillSmall) {
  // At the engine's default dt = t_c/50 the restitution is off by the dashpot
  // lag, of order gamma_n dt; this documents the size of that error at the
  // paper's stiffness (k_n = 2e6: gamma_n t_c / 50 ~ 0.0016).
  ContactParams c;
  c.kn = 2e6;
  const double tc = jamix::dem::collision_time(c, 0.5);
  const double e = std::exp(-0.5 * c.gamma_n * tc);
  const Collision got = collide(c, false, jamix::dem::kDefaultStepsPerCollision);
  std::printf("dt = t_c/50: restitution rel err %.1e, contact time rel err %.1e\n", got.restitution / e - 1.0,
              got.contact_time / tc - 1.0);
  EXPECT_NEAR(got.restitution / e, 1.0, 5e-3);
  EXPECT_NEAR(got.contact_time / tc, 1.0, 0.02 + 1e-3);  // one step of 1/50 resolution at most
}

// Issue 8's stiffness extremes: k_n from 2e3 (the study scenes) to 2e8 at
// the automatic step t_c/50, gamma_n scaled with sqrt(k_n) so that every
// case has the paper's restitution (gamma_n = 50 at k_n = 2e6: e = 0.96).
// The errors are those of the default step (AtTheDefaultStepTheErrorIsStillSmall)
// at every stiffness: the step scales with t_c, so the collision is resolved
// by the same 50 steps whatever k_n; double precision is far from its limit
// (the overlap at 2e8 is ~1e-4 d on positions ~1 d: 12 significant digits left).
TEST(HeadOn, StiffnessFrom2e3To2e8AtTheAutomaticStep) {
  const double e_paper = [] {
    ContactParams c;
    c.kn = 2e6;
    c.gamma_n = 50.0;
    return std::exp(-0.5 * c.gamma_n * jamix::dem::collision_time(c, 0.5));
  }();
  for (double kn : {2e3, 2e4, 2e5, 2e6, 2e7, 2e8}) {
    ContactParams c;
    c.kn = kn;
    c.gamma_n = 50.0 * std::sqrt(kn / 2e6);
    const double tc = jamix::dem::collision_time(c, 0.5);
    const double e = std::exp(-0.5 * c.gamma_n * tc);
    EXPECT_NEAR(e, e_paper, 1e-12) << "the scaling keeps the restitution";
    const Collision got = collide(c, false, jamix::dem::kDefaultStepsPerCollision);
    std::printf("k_n %.0e, dt = t_c/50: t_c %.3e (rel err %.1e), e %.5f (rel err %.1e)\n", kn, tc,
                got.contact_time / tc - 1.0, e, got.restitution / e - 1.0);
    EXPECT_NEAR(got.restitution / e, 1.0, 5e-3) << "k_n " << kn;
    EXPECT_NEAR(got.contact_time / tc, 1.0, 0.02 + 1e-3) << "k_n " << kn;
  }
}

TEST(EnergyConservation, UndampedCollisionKeepsKineticEnergy) {
  for (double kn : {2e4, 2e5, 2e6, 2e7}) {
    ContactParams c;
    c.kn = kn;
    c.gamma_n = 0.0;
    const Collision got = collide(c, false, 2000.0);
    // Velocity Verlet is symplectic: with no damping the energy after the
    // contact equals the energy before up to O((omega dt)^2) terms of the
    // entry/exit steps (~1e-7 at t_c/2000); the issue asks for 1e-6.
    std::printf("k_n %.0e undamped: energy after/before - 1 = %.1e\n", kn, got.energy_ratio - 1.0);
    EXPECT_NEAR(got.energy_ratio, 1.0, 1e-6) << "k_n " << kn;
    EXPECT_NEAR(got.restitution, 1.0, 1e-6) << "k_n " << kn;
  }
}

// A grain launched without spin on a frozen floor slides, friction spins it up,
// and it rolls on at v0 / (1 + m R^2 / I): 5/7 v0 for a sphere (I = 2/5 m R^2),
// 2/3 v0 for a disk (I = 1/2 m R^2). The floor is one frozen grain of radius
// 1000 d: over the ~0.5 d the grain travels its surface tilts by < 1e-3 rad,
// changing the final speed by far less than the 1 % tolerance.
double rolling_speed_ratio(Dimension dim, double mu = 0.5) {
  WorldDef def;
  def.dimension = dim;
  def.contact.mu = mu;
  def.dt = 1e-4;
  def.max_diameter = 2000.0;
  def.domain_lo = Vec3(-10, -10, -10);
  def.domain_hi = Vec3(10, 10, 10);
  World w(def);
  const double kn = def.contact.kn;
  GrainDef floor;
  floor.diameter = 2000.0;
  floor.wall = true;
  floor.position = Vec3(0, 0, -1000.0);
  w.add_grain(floor);
  GrainDef g;
  const double m = jamix::dem::grain_mass(1.0, dim);
  g.position = Vec3(0, 0, 0.5 - m * 1.0 / kn);  // resting overlap m g / k_n
  const double v0 = 1.0;
  g.velocity = Vec3(v0, 0, 0);
  const auto slot = w.add_grain(g);
  w.run(20000);  // 2 tau; sliding stops after 2 v0 / (7 mu g) ~ 0.6 tau (sphere)
  // Average over the last 0.5 tau: the stuck tangential spring leaves a
  // ringing of amplitude ~ mu g / omega_t ~ 1e-3 d/tau.
  double sum = 0.0;
  const int samples = 5000;
  for (int s = 0; s < samples; ++s) {
    w.step();
    sum += w.state().velocity[slot][0];
  }
  const double v = sum / samples;
  std::printf("%s: rolling speed / v0 = %.5f\n", dim == Dimension::Three ? "sphere" : "disk", v / v0);
  // Rolling without slipping: the contact point is at rest.
  const double slip = v + w.state().angular_velocity[slot][1] * -0.5;  // v_x - w_y R, contact below centre
  if (mu > 0.0) {
    EXPECT_LT(std::fabs(slip), 0.01 * v);
  } else {
    // No friction: nothing spins the grain up; it slides on for ever.
    EXPECT_LT(w.state().angular_velocity[slot].norm(), 1e-9);
  }
  return v / v0;
}

TEST(Rolling, SphereEndsAtFiveSevenths) {
  EXPECT_NEAR(rolling_speed_ratio(Dimension::Three), 5.0 / 7.0, 0.01 * 5.0 / 7.0);  // issue: within 1 %
}

// Friction extremes (issue 8): the final rolling speed does not depend on mu
// (only how soon it is reached, 2 v0 / (7 mu g)); with mu = 0 the grain keeps
// sliding at v0, sped up only by the 1000 d floor's slope as it slides off
// the top (about g x 1.25e-3 x 2.5 tau ~ 3e-3 v0; measured 1.0025, inside 1 %).
TEST(Rolling, FrictionExtremes) {
  EXPECT_NEAR(rolling_speed_ratio(Dimension::Three, 1.0), 5.0 / 7.0, 0.01 * 5.0 / 7.0);
  EXPECT_NEAR(rolling_speed_ratio(Dimension::Three, 0.0), 1.0, 0.01);
}

TEST(Rolling, DiskEndsAtTwoThirds) {
  EXPECT_NEAR(rolling_speed_ratio(Dimension::Two), 2.0 / 3.0, 0.01 * 2.0 / 3.0);
}

}  // namespace
