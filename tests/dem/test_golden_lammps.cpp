// Golden data from an independent engine: Debian's LAMMPS (29 Sep 2021, GRANULAR
// package) ran tests/data/golden/in.golden_dampflag{0,1}, made by make_golden.py
// in that folder (`python3 make_golden.py`): 96 mobile grains, compressed in a box
// of frozen grains (overlaps up to 0.015 d), random velocities (|v_i| <= 1 d/tau)
// and spins (|w_i| <= 4 /tau), periodic in y, gravity on,
// gran/hooke/history 2e5 NULL 50 NULL 0.5 dampflag, dt = 1e-4, 1000 steps.
// jamix starts from LAMMPS's step-0 frame and must reproduce every later frame.
#include <gtest/gtest.h>

#include <algorithm>
#include <cstdio>
#include <string>

#include "golden_dump.hpp"
#include "jamix/dem/world.hpp"

namespace {

using jamix::Vec3;
using jamix::dem::World;
using jamix::dem::WorldDef;
using jamix::test::DumpFrame;
using jamix::test::read_dump_frames;
using jamix::test::worst_relative_error;

// Tolerance: the 1e-9 relative. Both engines evaluate the same
// formulas in double precision; they differ only in the order of floating-point
// sums (per-grain accumulation, gravity added after contacts in both), i.e.
// ~1e-16 per step, amplified by the collisions over 1000 steps (measured: below
// 1e-10 at every frame).
constexpr double kGoldenTolerance = 1e-9;

struct GoldenRun {
  std::vector<DumpFrame> frames;
  std::unique_ptr<World> world;
};

GoldenRun start_from_frame0(int dampflag) {
  GoldenRun g;
  g.frames = read_dump_frames(std::string(JAMIX_TEST_DATA_DIR) + "/golden/golden_dampflag" +
                              std::to_string(dampflag) + ".dump");
  WorldDef def;
  def.dt = 1e-4;
  def.contact.kn = 2e5;
  def.contact.kt_over_kn = 2.0 / 7.0;  // LAMMPS Kt = NULL
  def.contact.gamma_n = 50.0;
  def.contact.gamma_t = 25.0;          // LAMMPS gamma_t = NULL means gamma_n / 2
  def.contact.mu = 0.5;
  def.contact.dampflag = dampflag != 0;
  def.skin = 0.1;
  def.domain_lo = Vec3(-3.0, 0.0, -3.0);
  def.domain_hi = Vec3(10.0, 4.0, 7.0);
  def.period_y = 4.0;  // the generator's PERIOD_Y
  def.max_diameter = 1.15;
  g.world = std::make_unique<World>(def);
  const DumpFrame& f0 = g.frames.at(0);
  for (std::size_t r = 0; r < f0.rows(); ++r) {
    jamix::dem::GrainDef grain;
    grain.id = static_cast<std::int64_t>(f0.column.at("id")[r]);
    grain.wall = f0.column.at("type")[r] == 2.0;
    grain.diameter = 2.0 * f0.column.at("radius")[r];
    grain.mass = f0.column.at("mass")[r];
    grain.position = f0.vec("x", "y", "z", r);
    grain.velocity = f0.vec("vx", "vy", "vz", r);
    grain.angular_velocity = f0.vec("omegax", "omegay", "omegaz", r);
    g.world->add_grain(grain);
  }
  return g;
}

// Per-quantity worst error of our mobile grains against a frame.
struct FrameErrors {
  double position, velocity, omega, force, torque;
};

FrameErrors compare(const World& w, const DumpFrame& ref, double period_y) {
  std::vector<Vec3> ours[5], theirs[5];
  for (std::size_t r = 0; r < ref.rows(); ++r) {
    if (ref.column.at("type")[r] == 2.0) continue;  // LAMMPS's fix freeze zeroes the floor's forces
    const auto slot = w.slot_of(static_cast<std::int64_t>(ref.column.at("id")[r]));
    EXPECT_GE(slot, 0);
    Vec3 x = w.state().position[slot], xr = ref.vec("x", "y", "z", r);
    x[1] -= period_y * std::round((x[1] - xr[1]) / period_y);  // same periodic image as LAMMPS
    ours[0].push_back(x), theirs[0].push_back(xr);
    ours[1].push_back(w.state().velocity[slot]), theirs[1].push_back(ref.vec("vx", "vy", "vz", r));
    ours[2].push_back(w.state().angular_velocity[slot]), theirs[2].push_back(ref.vec("omegax", "omegay", "omegaz", r));
    ours[3].push_back(w.state().force[slot]), theirs[3].push_back(ref.vec("fx", "fy", "fz", r));
    ours[4].push_back(w.state().torque[slot]), theirs[4].push_back(ref.vec("tqx", "tqy", "tqz", r));
  }
  return {worst_relative_error(ours[0], theirs[0]), worst_relative_error(ours[1], theirs[1]),
          worst_relative_error(ours[2], theirs[2]), worst_relative_error(ours[3], theirs[3]),
          worst_relative_error(ours[4], theirs[4])};
}

class GoldenLammps : public ::testing::TestWithParam<int> {};

TEST_P(GoldenLammps, ForcesTorquesAndTrajectoriesMatchEveryFrame) {
  GoldenRun g = start_from_frame0(GetParam());
  ASSERT_EQ(g.frames.size(), 11u);  // steps 0, 100, ..., 1000
  const double period_y = g.world->def().period_y;
  g.world->setup();  // step 0 forces: LAMMPS's setup pass, history not advanced
  for (const DumpFrame& frame : g.frames) {
    g.world->run(static_cast<std::uint64_t>(frame.step) - g.world->step_count());
    const FrameErrors e = compare(*g.world, frame, period_y);
    SCOPED_TRACE("step " + std::to_string(frame.step));
    std::printf("step %ld: worst relative error x %.2e v %.2e w %.2e F %.2e T %.2e\n", frame.step, e.position,
                e.velocity, e.omega, e.force, e.torque);
    EXPECT_LT(e.position, kGoldenTolerance);
    EXPECT_LT(e.velocity, kGoldenTolerance);
    EXPECT_LT(e.omega, kGoldenTolerance);
    EXPECT_LT(e.force, kGoldenTolerance);
    EXPECT_LT(e.torque, kGoldenTolerance);
  }
}

// Classifies the touching pairs of the current state: with tangential history,
// and among those, sliding (tangential force within 5 % of the Coulomb cap;
// re-evaluated with the full-step velocities, hence the margin) or sticking.
struct ContactCensus {
  int with_history = 0, sliding = 0, sticking = 0;
};

ContactCensus census(const World& w) {
  ContactCensus c;
  const auto& nl = w.neighbors();
  const auto& s = w.state();
  const auto law = jamix::dem::HookeHistoryLaw::from(w.def().contact);
  for (std::size_t i = 0; i + 1 < nl.offsets().size(); ++i) {
    for (auto k = nl.offsets()[i]; k < nl.offsets()[i + 1]; ++k) {
      if (nl.shear()[k].isZero(0.0)) continue;
      ++c.with_history;
      const auto j = jamix::dem::NeighborList::index_of(nl.partners()[k]);
      Vec3 d = s.position[i] - s.position[j];
      d += nl.image_offset(nl.partners()[k]);
      Vec3 shear = nl.shear()[k];  // a copy: the evaluation below must not disturb the run
      const jamix::dem::ContactInput in{d, d.squaredNorm(), s.radius[i], s.radius[j],
                                        s.velocity[i] - s.velocity[j], s.angular_velocity[i],
                                        s.angular_velocity[j], 1.0 / (s.inv_mass[i] + s.inv_mass[j])};
      const auto out = jamix::dem::hooke_history(law, in, shear, w.dt(), false);
      const Vec3 n = d.normalized();
      const Vec3 fn = out.force.dot(n) * n;
      const double ratio = (out.force - fn).norm() / (law.mu * fn.norm());
      (ratio > 0.95 ? c.sliding : c.sticking) += 1;
    }
  }
  return c;
}

TEST_P(GoldenLammps, TwoThreadsMatchToo) {
  // Threads change only the order of floating-point sums (world.hpp): the
  // same tolerance against LAMMPS holds with two threads.
  GoldenRun g = start_from_frame0(GetParam());
  g.world->set_threads(2);
  g.world->setup();
  const double period_y = g.world->def().period_y;
  for (const DumpFrame& frame : g.frames) {
    g.world->run(static_cast<std::uint64_t>(frame.step) - g.world->step_count());
    const FrameErrors e = compare(*g.world, frame, period_y);
    SCOPED_TRACE("step " + std::to_string(frame.step));
    EXPECT_LT(std::max({e.position, e.velocity, e.omega, e.force, e.torque}), kGoldenTolerance);
  }
}

TEST_P(GoldenLammps, ExercisesHistoryAndTheCoulombCap) {
  // The comparison above is only meaningful if the run builds up tangential
  // history and puts contacts on the Coulomb cap while others stick.
  GoldenRun g = start_from_frame0(GetParam());
  ContactCensus total;
  for (int block = 0; block < 10; ++block) {
    g.world->run(100);
    const ContactCensus c = census(*g.world);
    total.with_history += c.with_history, total.sliding += c.sliding, total.sticking += c.sticking;
  }
  std::printf("contacts with history, summed over 10 frames: %d (sliding %d, sticking %d)\n", total.with_history,
              total.sliding, total.sticking);
  EXPECT_GE(total.with_history, 1000);
  EXPECT_GE(total.sliding, 10);
  EXPECT_GE(total.sticking, 100);
}

INSTANTIATE_TEST_SUITE_P(Dampflag, GoldenLammps, ::testing::Values(0, 1),
                         [](const auto& info) { return "dampflag" + std::to_string(info.param); });

TEST(GoldenComparison, RejectsAPerturbedReference) {
  // The must-fail case: the helper that accepts our forces must reject a
  // reference perturbed by 1e-7 relative in one component of one grain.
  GoldenRun g = start_from_frame0(1);
  g.world->run(100);
  DumpFrame perturbed = g.frames.at(1);
  ASSERT_EQ(perturbed.step, 100);
  const double period_y = g.world->def().period_y;
  EXPECT_LT(compare(*g.world, perturbed, period_y).force, kGoldenTolerance);
  std::size_t row = 0;
  while (perturbed.column.at("type")[row] == 2.0) ++row;  // first mobile grain
  perturbed.column.at("fz")[row] *= 1.0 + 1e-7;
  EXPECT_GT(compare(*g.world, perturbed, period_y).force, kGoldenTolerance);
}

}  // namespace
