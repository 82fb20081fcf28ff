#pragma once
// Constructed grain configurations for the arches tests, built from geometry:
// a floor of frozen grains (diameter 1.15 d, tops at z = 0) with a gap of width
// D at each orifice, and arches of touching grains whose positions are solved
// from the touching conditions (nothing copied from the code under test).
#include <cmath>
#include <cstdint>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "jamix/dem/silo_geometry.hpp"
#include "jamix/dem/snapshot.hpp"

namespace jamix::arches::testing {

constexpr double kFloorDiameter = 1.15;  // [d] frozen floor grains: the largest diameter (DESIGN.md)

struct SceneBuilder {
  dem::SiloGeometry geometry;
  dem::Snapshot snap;
  std::int64_t next_id = 1;

  explicit SceneBuilder(const dem::SiloGeometry& g) : geometry(g) {
    snap.box_lo = Vec3(0, 0, -2);
    snap.box_hi = Vec3(g.width(), g.thickness > 0 ? g.thickness : 1.0, 40);
    snap.periodic = {false, g.thickness > 0, false};
    snap.has_velocity = true;
    snap.has_color = false;
  }

  std::int64_t add(int type, const Vec3& p, double radius, const Vec3& v = Vec3::Zero()) {
    snap.id.push_back(next_id);
    snap.type.push_back(type);
    snap.position.push_back(p);
    snap.radius.push_back(radius);
    snap.velocity.push_back(v);
    snap.color.push_back(-1);
    return next_id++;
  }
  std::int64_t add_mobile(const Vec3& p, double d = 1.0, const Vec3& v = Vec3::Zero()) {
    return add(1, p, 0.5 * d, v);
  }

  /// y rows of the floor (and of vault layers): ceil(T / 1.15) rows evenly spaced;
  /// one row at y = 0 in 2D.
  std::vector<double> floor_rows() const {
    if (geometry.thickness == 0.0) return {0.0};
    const int n = static_cast<int>(std::ceil(geometry.thickness / kFloorDiameter - 1e-12));
    std::vector<double> rows;
    for (int j = 0; j < n; ++j) rows.push_back((j + 0.5) * geometry.thickness / n);
    return rows;
  }

  /// Centre x of the i-th floor grain (i = 0 at the gap edge) left or right of orifice k.
  double floor_x(int k, bool left, int i) const {
    const double r = 0.5 * kFloorDiameter;
    const double c = geometry.orifice_center(k), half = 0.5 * geometry.orifice_width;
    return left ? c - half - r - i * kFloorDiameter : c + half + r + i * kFloorDiameter;
  }

  /// Touching floor grains, `per_side` on each side of every orifice gap.
  void add_floor(int per_side = 6) {
    const double r = 0.5 * kFloorDiameter;
    for (int k = 1; k <= geometry.orifices; ++k)
      for (double y : floor_rows())
        for (int i = 0; i < per_side; ++i)
          for (bool left : {true, false}) add(2, Vec3(floor_x(k, left, i), y, -r), r);
  }
};

/// A symmetric chain of n touching grains of diameter d over orifice k, centres
/// on a circle about (x_k, z = 0), whose end grains touch the gap-edge floor
/// grains. R is solved by bisection of |P_end(R) - F_edge| = (d + 1.15) / 2.
struct ArcArch {
  int n = 0;
  double d = 1.0, radius = 0.0, step = 0.0;  ///< step: angle between neighbours [rad]
  std::vector<Vec3> centres;                 ///< left to right (y = the given row)
};

inline ArcArch solve_arc_arch(const SceneBuilder& b, int k, int n, double d, double y) {
  const double c = b.geometry.orifice_center(k);
  const Vec3 edge(b.floor_x(k, true, 0), y, -0.5 * kFloorDiameter);
  const double touch = 0.5 * (d + kFloorDiameter);
  auto end_centre = [&](double R) {
    const double step = 2.0 * std::asin(d / (2.0 * R));
    const double a0 = 0.5 * std::numbers::pi + 0.5 * (n - 1) * step;
    return Vec3(c + R * std::cos(a0), y, R * std::sin(a0));
  };
  auto f = [&](double R) { return (end_centre(R) - edge).norm() - touch; };
  double lo = 0.5 * b.geometry.orifice_width, hi = 20.0;
  if (!(f(lo) * f(hi) < 0)) throw std::logic_error("solve_arc_arch: no bracket");
  for (int it = 0; it < 200; ++it) {
    const double mid = 0.5 * (lo + hi);
    (f(lo) * f(mid) <= 0 ? hi : lo) = mid;
  }
  ArcArch arch;
  arch.n = n;
  arch.d = d;
  arch.radius = 0.5 * (lo + hi);
  arch.step = 2.0 * std::asin(d / (2.0 * arch.radius));
  for (int i = 0; i < n; ++i) {
    const double a = 0.5 * std::numbers::pi + (0.5 * (n - 1) - i) * arch.step;
    arch.centres.emplace_back(c + arch.radius * std::cos(a), y, arch.radius * std::sin(a));
  }
  return arch;
}

/// Grains of diameter d resting outside the arc in the notch of each pair of
/// neighbours (touching both: apex of the equilateral triangle on their chord).
inline std::vector<Vec3> notch_positions(const ArcArch& arch, double centre_x) {
  std::vector<Vec3> out;
  for (int i = 0; i + 1 < arch.n; ++i) {
    const Vec3 mid = 0.5 * (arch.centres[i] + arch.centres[i + 1]);
    Vec3 outward = mid - Vec3(centre_x, mid[1], 0.0);
    outward[1] = 0.0;
    outward.normalize();
    out.push_back(mid + outward * (std::sqrt(3.0) / 2.0 * arch.d));
  }
  return out;
}

}  // namespace jamix::arches::testing
