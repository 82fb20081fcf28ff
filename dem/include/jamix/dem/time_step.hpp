#pragma once
// Collision time, restitution and the stability bound of the integrator, for
// the linear spring-dashpot of contact_law.hpp. A step is chosen as a fraction
// of the collision time of the lightest pair (MercuryDPM style) and refused
// when it exceeds the stability bound.

#include "jamix/dem/contact_law.hpp"

namespace jamix::dem {

/// Damped-oscillator contact duration for a head-on collision:
/// m_eff x'' + m_eff gamma_n x' + k_n x = 0 separates after
/// t_c = pi / sqrt(k_n/m_eff - gamma_n^2/4). Throws InputError when overdamped.
double collision_time(const ContactParams& c, double meff);

/// Normal restitution of the same collision: e = exp(-gamma_n t_c / 2).
double restitution(const ContactParams& c, double meff);

/// Largest stable step of velocity Verlet (LAMMPS fix nve/sphere) for a
/// damped oscillator whose damping uses the half-step velocity.
///
/// Derivation: with u_n the half-step velocity used by the force at step n,
///   u_{n+1} = (1 - gamma dt) u_n - omega^2 dt x_n,   x_{n+1} = x_n + dt u_{n+1}.
/// The amplification matrix has trace 2 - omega^2 dt^2 - gamma dt and
/// determinant 1 - gamma dt; the Jury conditions reduce to
/// omega^2 dt^2 + 2 gamma dt < 4, i.e. dt < (sqrt(gamma^2 + 4 omega^2) - gamma) / omega^2
/// (2/omega when undamped).
double oscillator_stability_bound(double omega, double gamma);

/// The bound for the stiffest mode of a pair of the lightest grains: the normal
/// mode (omega^2 = k_n/m_eff, damping gamma_n) and the tangential mode with
/// rotation (omega^2 = k_t (1/m_i + R_i^2/I_i + 1/m_j + R_j^2/I_j), damping gamma_t).
/// `inertia_factor` is I/(m R^2): 2/5 for spheres, 1/2 for disks.
double stability_bound(const ContactParams& c, double lightest_mass, double inertia_factor);

/// Default step: this fraction of the lightest pair's collision time.
inline constexpr double kDefaultStepsPerCollision = 50.0;

/// The step "auto" means: t_c / steps_per_collision (50 unless a scene says
/// otherwise) for a pair of the lightest grains (m_eff = lightest_mass / 2).
inline double auto_time_step(const ContactParams& c, double lightest_mass,
                             double steps_per_collision = kDefaultStepsPerCollision) {
  return collision_time(c, 0.5 * lightest_mass) / steps_per_collision;
}

}  // namespace jamix::dem
