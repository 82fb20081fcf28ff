#pragma once
// The contact force law: Hookean spring-dashpot with tangential history and a
// Coulomb cap (Silbert et al. 2001), with the exact meaning of LAMMPS
// `pair_style gran/hooke/history Kn Kt gamma_n gamma_t xmu dampflag`.
//
// Written as a pure function of a small coefficient struct so it can be tested
// alone (tests/dem/test_contact_law.cpp) and inlined into the neighbour loop.

#include <cmath>

#include "jamix/dem/vec3.hpp"

namespace jamix::dem {

/// User-facing contact parameters (scene section [contact]). Units: mass m of a
/// d = 1 grain, length d, time tau = sqrt(d/g).
struct ContactParams {
  double kn = 2.0e5;             ///< [m g / d] normal spring stiffness k_n (paper: 2e6; Rycroft 2009: 2e5)
  double kt_over_kn = 2.0 / 7.0; ///< [-] k_t / k_n; 2/7 is LAMMPS's Kt = NULL and makes the tangential
                                 ///< and normal oscillation periods equal for spheres
  double gamma_n = 50.0;         ///< [1/tau] normal damping rate (force = m_eff gamma_n v_n)
  double gamma_t = 0.0;          ///< [1/tau] tangential damping rate (force = m_eff gamma_t v_t)
  double mu = 0.5;               ///< [-] Coulomb friction coefficient, cap |F_t| <= mu |F_n|
  bool dampflag = true;          ///< LAMMPS dampflag: false switches tangential damping off whatever gamma_t says

  static ContactParams defaults() { return {}; }

  /// MercuryDPM-style physics-level setter: the stiffness and damping that give
  /// a head-on collision between grains of effective mass `meff` [m] the
  /// contact time `t_c` [tau] and normal restitution `e` in (0, 1].
  /// Inverts e = exp(-gamma_n t_c / 2), t_c = pi / sqrt(k_n/m_eff - gamma_n^2/4).
  static ContactParams from_collision(double t_c, double e, double meff);

  /// Throws InputError naming the `contact.` key, its value and what is allowed.
  void validate() const;

  double kt() const { return kt_over_kn * kn; }
  double effective_gamma_t() const { return dampflag ? gamma_t : 0.0; }
};

/// The coefficients the kernel needs, precomputed once from ContactParams.
struct HookeHistoryLaw {
  double kn;       ///< [m g / d]
  double kt;       ///< [m g / d]
  double gamma_n;  ///< [1/tau]
  double gamma_t;  ///< [1/tau], already zero when dampflag is off
  double mu;       ///< [-]

  static HookeHistoryLaw from(const ContactParams& p) {
    return {p.kn, p.kt(), p.gamma_n, p.effective_gamma_t(), p.mu};
  }
};

/// What the law needs to know about one touching pair (i, j).
struct ContactInput {
  Vec3 delta;       ///< [d] x_i - x_j (minimum image); the normal points from j to i
  double rsq;       ///< [d^2] |delta|^2, strictly less than (radius_i + radius_j)^2
  double radius_i;  ///< [d]
  double radius_j;  ///< [d]
  Vec3 v_rel;       ///< [d/tau] v_i - v_j
  Vec3 omega_i;     ///< [1/tau]
  Vec3 omega_j;     ///< [1/tau]
  double meff;      ///< [m] m_i m_j / (m_i + m_j); the mobile grain's mass when the partner is frozen
};

/// The law's result: the force on i (j gets -force) and the lever term from
/// which both torques follow: torque_i = -R_i * torque_arm, torque_j = -R_j * torque_arm.
struct ContactOutput {
  Vec3 force;       ///< [m g] on grain i
  Vec3 torque_arm;  ///< [m g] (delta x F_t) / r
};

/// Evaluates the Hookean history contact for a touching pair and updates the
/// stored tangential displacement `shear` [d] (LAMMPS's shear history, as seen
/// from i). With `update_history` false (LAMMPS's setup pass at the start of a
/// run) the history is read but neither incremented nor rotated.
///
/// Steps, in LAMMPS's order:
///   normal force  F_n = (k_n (R_i + R_j - r) / r - m_eff gamma_n (v.delta) / r^2) delta
///   sliding velocity at the contact  v_t,rel = v_t + delta x (R_i w_i + R_j w_j) / r
///   shear += v_t,rel dt, then the component along delta is removed (rotation into the tangent plane)
///   F_t = -(k_t shear + m_eff gamma_t v_t,rel), capped at mu |F_n| (cap on the total normal force,
///   spring plus damping); on the cap the stored shear is rescaled consistently.
inline ContactOutput hooke_history(const HookeHistoryLaw& law, const ContactInput& in, Vec3& shear, double dt,
                                   bool update_history) {
  const double r = std::sqrt(in.rsq);
  const double rinv = 1.0 / r;
  const double rsqinv = 1.0 / in.rsq;
  const Vec3& delta = in.delta;

  // Normal and tangential parts of the relative velocity.
  const double vnnr = in.v_rel.dot(delta);
  const Vec3 vt = in.v_rel - delta * (vnnr * rsqinv);
  const Vec3 wr = (in.radius_i * in.omega_i + in.radius_j * in.omega_j) * rinv;

  // Normal force magnitude per unit of delta (spring minus dashpot).
  const double damp = in.meff * law.gamma_n * vnnr * rsqinv;
  const double ccel = law.kn * (in.radius_i + in.radius_j - r) * rinv - damp;

  // Relative tangential velocity at the contact point, rotation included.
  const Vec3 vtr = vt + delta.cross(wr);

  if (update_history) shear += vtr * dt;
  const double shrmag = shear.norm();
  if (update_history) shear -= delta * (shear.dot(delta) * rsqinv);

  const double damp_t = in.meff * law.gamma_t;
  Vec3 fs = -(law.kt * shear + damp_t * vtr);

  // Coulomb cap on the total normal force.
  const double fs_mag = fs.norm();
  const double fn_cap = law.mu * std::fabs(ccel * r);
  if (fs_mag > fn_cap) {
    if (shrmag != 0.0) {
      const double scale = fn_cap / fs_mag;
      const Vec3 damp_shear = damp_t * vtr / law.kt;
      shear = scale * (shear + damp_shear) - damp_shear;
      fs *= scale;
    } else {
      fs.setZero();
    }
  }

  return {delta * ccel + fs, delta.cross(fs) * rinv};
}

}  // namespace jamix::dem
