#include "jamix/dem/two_body.hpp"

#include <fmt/format.h>

#include <cmath>
#include <numbers>

#include "jamix/dem/errors.hpp"
#include "jamix/dem/world.hpp"

namespace jamix::dem {

namespace {

// Contact-point tangential velocity of a relative to b, along the unit
// tangent t in the x-z plane, for the line of centres n (a towards b) and
// spins about y. A grain's surface point at offset r from its centre moves
// at v + w x r.
double tangential_slip(const ParticleState& s, const Vec3& n, const Vec3& t, double ra, double rb) {
  const Vec3 va = s.velocity[0] + s.angular_velocity[0].cross(ra * n);
  const Vec3 vb = s.velocity[1] + s.angular_velocity[1].cross(-rb * n);
  return (va - vb).dot(t);
}

}  // namespace

CollisionResult collide_two_grains(const CollisionDef& def) {
  if (!(def.dt > 0.0) || !std::isfinite(def.dt))
    throw InputError(fmt::format("collision: dt = {} [tau]; allowed: a finite step > 0", def.dt));
  if (!(def.impact_angle_deg >= 0.0 && def.impact_angle_deg < 90.0))
    throw InputError(fmt::format("collision: impact_angle_deg = {}; allowed: [0, 90)", def.impact_angle_deg));
  if (!(def.phase >= 0.0 && def.phase < 1.0))
    throw InputError(fmt::format("collision: phase = {}; allowed: [0, 1)", def.phase));
  if (!(def.diameter > 0.0 && def.diameter <= 1.15))
    throw InputError(fmt::format("collision: diameter = {} [d]; allowed: (0, 1.15]", def.diameter));
  def.contact.validate();

  WorldDef wd;
  wd.contact = def.contact;
  wd.gravity = Vec3::Zero();
  wd.dt = def.dt;
  wd.domain_lo = Vec3(-5, -5, -5);
  wd.domain_hi = Vec3(5, 5, 5);
  World w(wd);
  const double db = def.frozen_partner ? 1.15 : def.diameter;
  const double ra = 0.5 * def.diameter, rb = 0.5 * db;
  const double radsum = ra + rb;
  const double angle = def.impact_angle_deg * std::numbers::pi / 180.0;
  const Vec3 vrel(def.speed * std::cos(angle), 0, def.speed * std::sin(angle));
  GrainDef a;
  a.diameter = def.diameter;
  a.velocity = def.frozen_partner ? vrel : Vec3(0.5 * vrel);
  GrainDef b;
  b.diameter = db;
  b.velocity = def.frozen_partner ? Vec3::Zero() : Vec3(-0.5 * vrel);
  b.wall = def.frozen_partner;
  // They would touch with their line of centres along x (so the impact angle
  // is the one asked for) after a free flight that closes a 0.01 d gap (and
  // `phase` of a step more); start them that flight earlier, on their lines.
  const double flight = 0.01 / vrel[0] + def.phase * def.dt;
  a.position = Vec3(-0.5 * radsum, 0, 0) - flight * a.velocity;
  b.position = Vec3(0.5 * radsum, 0, 0) - flight * b.velocity;
  w.add_grain(a);
  w.add_grain(b);
  const double ke0 = w.kinetic_energy();

  const auto& s = w.state();
  auto centre_line = [&] { return Vec3((s.position[1] - s.position[0]).normalized()); };
  auto gap = [&] { return (s.position[1] - s.position[0]).norm() - radsum; };
  // The tangent: n crossed with the y axis stays in the x-z plane, along +z at first.
  auto tangent = [](const Vec3& n) { return Vec3(n.cross(Vec3::UnitY()).normalized()); };

  CollisionResult out;
  double vn_before = 0, vt_before = 0;
  double t_start = -1, t_end = -1;
  double g_prev = gap();
  const long max_steps = 1000000;
  for (long step = 0; step < max_steps && t_end < 0; ++step) {
    if (t_start < 0) {  // still in free flight: the velocities before the touch
      const Vec3 n = centre_line();
      vn_before = (s.velocity[0] - s.velocity[1]).dot(n);
      vt_before = tangential_slip(s, n, tangent(n), ra, rb);
    }
    w.step();
    const double g = gap();
    out.max_overlap = std::max(out.max_overlap, -g);
    // Free flight is a straight line, so the crossings interpolate exactly.
    if (t_start < 0 && g < 0) t_start = w.time() - def.dt * g / (g - g_prev);
    if (t_start >= 0 && g >= 0 && g_prev < 0) t_end = w.time() - def.dt * g / (g - g_prev);
    g_prev = g;
  }
  if (t_end < 0)
    throw SimulationError(fmt::format("collision: the grains never separated in {} steps of dt = {}", max_steps, def.dt));
  w.run(10);  // free flight: the velocities are final
  const Vec3 n = centre_line();
  out.restitution = -(s.velocity[0] - s.velocity[1]).dot(n) / vn_before;
  out.tangential_restitution = vt_before != 0.0 ? -tangential_slip(s, n, tangent(n), ra, rb) / vt_before : 0.0;
  out.contact_time = t_end - t_start;
  out.energy_ratio = w.kinetic_energy() / ke0;
  return out;
}

}  // namespace jamix::dem
