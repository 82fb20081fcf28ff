#pragma once
// Two grains colliding in free space: the engine's own collision, measured.
// The analytic head-on answers are in time_step.hpp (t_c, e); this steps the
// real World so that tests can hold it to them and the time-step study
// (bench/bench_time_step.cpp, docs/performance.md) can measure how far a
// coarser step moves each observable.

#include "jamix/dem/contact_law.hpp"

namespace jamix::dem {

/// One collision of a grain against a second grain, no gravity.
struct CollisionDef {
  ContactParams contact = ContactParams::defaults();
  double dt = 0.0;              ///< [tau] time step; > 0
  double diameter = 1.0;        ///< [d] the moving grain's, and a mobile partner's (mass d^3)
  bool frozen_partner = false;  ///< the partner is a frozen wall grain of d = 1.15 (else a mobile grain of `diameter`)
  double speed = 1.0;           ///< [d/tau] relative speed before the collision
  double impact_angle_deg = 0;  ///< [deg] angle between the relative velocity and the line of centres, in [0, 90)
  double phase = 0;             ///< [-] in [0, 1): where in a step the touch falls, as a fraction of dt (the
                                ///< discrete errors depend on it; average or bound over it)
};

/// What came out of it. Normal and tangential parts are taken against the
/// line of centres at first touch (before) and at separation (after).
struct CollisionResult {
  double restitution = 0;             ///< [-] -(normal relative velocity after) / (before)
  double tangential_restitution = 0;  ///< [-] -(tangential contact-point velocity after) / (before); 0 head-on
  double contact_time = 0;            ///< [tau] first overlap to separation, interpolated between steps
  double energy_ratio = 0;            ///< [-] kinetic energy (with rotation) after / before
  double max_overlap = 0;             ///< [d] deepest overlap seen at a step
};

/// Steps the collision until the grains separate (InputError if dt <= 0 or
/// the angle is out of range; SimulationError if they never separate).
CollisionResult collide_two_grains(const CollisionDef& def);

}  // namespace jamix::dem
