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

/// A batch of touching pairs in structure-of-arrays form, the shape the
/// force loop hands to the law so that the arithmetic runs in SIMD lanes.
struct ContactBatch {
  static constexpr int kCapacity = 64;
  int size = 0;
  // Inputs, one lane per pair (ContactInput's fields).
  alignas(64) double dx[kCapacity], dy[kCapacity], dz[kCapacity];  ///< [d] delta = x_i - x_j
  alignas(64) double rsq[kCapacity];                                 ///< [d^2]
  alignas(64) double ri[kCapacity], rj[kCapacity];                   ///< [d] radii
  alignas(64) double vx[kCapacity], vy[kCapacity], vz[kCapacity];    ///< [d/tau] v_i - v_j
  alignas(64) double wix[kCapacity], wiy[kCapacity], wiz[kCapacity]; ///< [1/tau] omega_i
  alignas(64) double wjx[kCapacity], wjy[kCapacity], wjz[kCapacity]; ///< [1/tau] omega_j
  alignas(64) double meff[kCapacity];                                ///< [m]
  // In and out: the tangential history (LAMMPS's shear), seen from i.
  alignas(64) double sx[kCapacity], sy[kCapacity], sz[kCapacity];    ///< [d]
  // Outputs: ContactOutput's fields.
  alignas(64) double fx[kCapacity], fy[kCapacity], fz[kCapacity];    ///< [m g] force on i
  alignas(64) double ax[kCapacity], ay[kCapacity], az[kCapacity];    ///< [m g] torque arm

  /// Appends one pair; returns its lane.
  int push(const ContactInput& in, const Vec3& shear) {
    const int b = size++;
    dx[b] = in.delta[0], dy[b] = in.delta[1], dz[b] = in.delta[2], rsq[b] = in.rsq;
    ri[b] = in.radius_i, rj[b] = in.radius_j;
    vx[b] = in.v_rel[0], vy[b] = in.v_rel[1], vz[b] = in.v_rel[2];
    wix[b] = in.omega_i[0], wiy[b] = in.omega_i[1], wiz[b] = in.omega_i[2];
    wjx[b] = in.omega_j[0], wjy[b] = in.omega_j[1], wjz[b] = in.omega_j[2];
    meff[b] = in.meff;
    sx[b] = shear[0], sy[b] = shear[1], sz[b] = shear[2];
    return b;
  }
  bool full() const { return size == kCapacity; }
};

/// Evaluates the Hookean history contact for every pair of a batch and
/// updates their stored tangential displacements (LAMMPS's shear history, as
/// seen from i). With `update_history` false (LAMMPS's setup pass at the start
/// of a run) the history is read but neither incremented nor rotated.
///
/// Steps, in LAMMPS's order (pair_gran_hooke_history.cpp):
///   normal force  F_n = (k_n (R_i + R_j - r) / r - m_eff gamma_n (v.delta) / r^2) delta
///   sliding velocity at the contact  v_t,rel = v_t + delta x (R_i w_i + R_j w_j) / r
///   shear += v_t,rel dt, then the component along delta is removed (rotation into the tangent plane)
///   F_t = -(k_t shear + m_eff gamma_t v_t,rel), capped at mu |F_n| (cap on the total normal force,
///   spring plus damping); on the cap the stored shear is rescaled consistently, and a pair
///   with no stored shear gets no tangential force (LAMMPS: shrmag == 0).
/// The branches are written as selections so every lane runs the same
/// instructions; norms LAMMPS takes are compared squared where only their
/// order matters. Results equal LAMMPS's up to rounding (tests/dem/test_golden_lammps.cpp).
inline void hooke_history_batch(const HookeHistoryLaw& law, ContactBatch& c, double dt, bool update_history) {
  const double dt_u = update_history ? dt : 0.0;   // history increment per step
  const double rot_u = update_history ? 1.0 : 0.0; // whether the history is rotated
  const double kn = law.kn, kt = law.kt, gn = law.gamma_n, gt = law.gamma_t, mu = law.mu;
  const double inv_kt = 1.0 / kt;
  const int n = c.size;
#pragma omp simd
  for (int b = 0; b < n; ++b) {
    const double dx = c.dx[b], dy = c.dy[b], dz = c.dz[b];
    const double r = std::sqrt(c.rsq[b]);
    const double rinv = 1.0 / r;
    const double rsqinv = rinv * rinv;
    // Normal and tangential parts of the relative velocity.
    const double vnnr = c.vx[b] * dx + c.vy[b] * dy + c.vz[b] * dz;
    const double vtx = c.vx[b] - dx * (vnnr * rsqinv), vty = c.vy[b] - dy * (vnnr * rsqinv),
                 vtz = c.vz[b] - dz * (vnnr * rsqinv);
    const double wrx = (c.ri[b] * c.wix[b] + c.rj[b] * c.wjx[b]) * rinv;
    const double wry = (c.ri[b] * c.wiy[b] + c.rj[b] * c.wjy[b]) * rinv;
    const double wrz = (c.ri[b] * c.wiz[b] + c.rj[b] * c.wjz[b]) * rinv;
    // Normal force per unit of delta (spring minus dashpot).
    const double meff = c.meff[b];
    const double damp = meff * gn * vnnr * rsqinv;
    const double ccel = kn * (c.ri[b] + c.rj[b] - r) * rinv - damp;
    // Relative tangential velocity at the contact point: v_t + delta x wr.
    const double vtrx = vtx + (dy * wrz - dz * wry);
    const double vtry = vty + (dz * wrx - dx * wrz);
    const double vtrz = vtz + (dx * wry - dy * wrx);
    // History: increment, then rotate into the tangent plane.
    double sx = c.sx[b] + vtrx * dt_u, sy = c.sy[b] + vtry * dt_u, sz = c.sz[b] + vtrz * dt_u;
    const bool had_shear = (sx * sx + sy * sy + sz * sz) != 0.0;
    const double rsht = (sx * dx + sy * dy + sz * dz) * rsqinv * rot_u;
    sx -= rsht * dx, sy -= rsht * dy, sz -= rsht * dz;
    // Tangential force and the Coulomb cap on the total normal force.
    const double damp_t = meff * gt;
    double fsx = -(kt * sx + damp_t * vtrx), fsy = -(kt * sy + damp_t * vtry), fsz = -(kt * sz + damp_t * vtrz);
    const double fs_sq = fsx * fsx + fsy * fsy + fsz * fsz;
    const double cap = mu * std::fabs(ccel * r);
    const bool slide = fs_sq > cap * cap;
    // Everything is computed in every lane and then selected, so the loop has
    // no branches (the tiny term only avoids 0/0 in lanes that do not slide).
    const double on_cap = cap / std::sqrt(fs_sq + 1e-300);
    const double scale = slide ? on_cap : 1.0;
    const double dsx = damp_t * vtrx * inv_kt, dsy = damp_t * vtry * inv_kt, dsz = damp_t * vtrz * inv_kt;
    const bool rescale = slide && had_shear;
    const double rx = scale * (sx + dsx) - dsx, ry = scale * (sy + dsy) - dsy, rz = scale * (sz + dsz) - dsz;
    c.sx[b] = rescale ? rx : sx;
    c.sy[b] = rescale ? ry : sy;
    c.sz[b] = rescale ? rz : sz;
    const double keep_slide = had_shear ? scale : 0.0;
    const double keep = slide ? keep_slide : 1.0;
    fsx *= keep, fsy *= keep, fsz *= keep;
    c.fx[b] = dx * ccel + fsx, c.fy[b] = dy * ccel + fsy, c.fz[b] = dz * ccel + fsz;
    c.ax[b] = (dy * fsz - dz * fsy) * rinv, c.ay[b] = (dz * fsx - dx * fsz) * rinv, c.az[b] = (dx * fsy - dy * fsx) * rinv;
  }
}

/// The law for one touching pair, as a pure function: a batch of one.
inline ContactOutput hooke_history(const HookeHistoryLaw& law, const ContactInput& in, Vec3& shear, double dt,
                                   bool update_history) {
  ContactBatch c;
  c.push(in, shear);
  hooke_history_batch(law, c, dt, update_history);
  shear = Vec3(c.sx[0], c.sy[0], c.sz[0]);
  return {Vec3(c.fx[0], c.fy[0], c.fz[0]), Vec3(c.ax[0], c.ay[0], c.az[0])};
}

}  // namespace jamix::dem
