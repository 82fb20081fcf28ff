#include "jamix/arches/contact_graph.hpp"

#include <fmt/format.h>

#include <cmath>

#include "jamix/dem/errors.hpp"

namespace jamix::arches {

namespace {

void require_finite(double value, const char* field) {
  if (!std::isfinite(value))
    throw InputError(fmt::format("ArchDetectionDef.{} = {}: must be a finite number", field, value));
}

}  // namespace

void ArchDetectionDef::validate() const {
  require_finite(window_half_width, "window_half_width");
  require_finite(window_height, "window_height");
  require_finite(window_depth, "window_depth");
  require_finite(support_max_z, "support_max_z");
  require_finite(contact_tolerance, "contact_tolerance");
  if (window_half_width < 0)
    throw InputError(fmt::format("ArchDetectionDef.window_half_width = {} d: must be >= 0", window_half_width));
  if (!(window_height > 0))
    throw InputError(fmt::format("ArchDetectionDef.window_height = {} d: must be > 0", window_height));
  if (window_depth < 0)
    throw InputError(fmt::format("ArchDetectionDef.window_depth = {} d: must be >= 0", window_depth));
  // Beyond half a radius sum the "contact" would bridge gaps a small grain fits through.
  if (contact_tolerance < 0 || contact_tolerance > 0.5)
    throw InputError(
        fmt::format("ArchDetectionDef.contact_tolerance = {}: allowed range is [0, 0.5] (fraction of r_i + r_j)",
                    contact_tolerance));
}

void validate_snapshot(const dem::Snapshot& snap) {
  const std::size_t n = snap.id.size();
  if (snap.type.size() != n || snap.position.size() != n || snap.radius.size() != n)
    throw InputError(fmt::format("snapshot: {} ids but {} types, {} positions, {} radii (sizes must agree)", n,
                                 snap.type.size(), snap.position.size(), snap.radius.size()));
  for (std::size_t i = 0; i < n; ++i) {
    const Vec3& p = snap.position[i];
    if (!(std::isfinite(p[0]) && std::isfinite(p[1]) && std::isfinite(p[2])))
      throw InputError(fmt::format("snapshot: grain id {} has a non-finite position ({}, {}, {})", snap.id[i], p[0],
                                   p[1], p[2]));
    if (!(snap.radius[i] > 0) || !std::isfinite(snap.radius[i]))
      throw InputError(fmt::format("snapshot: grain id {} has radius {}: must be finite and > 0", snap.id[i],
                                   snap.radius[i]));
  }
}

OrificeWindow orifice_window(const dem::SiloGeometry& geometry, const ArchDetectionDef& def, int orifice) {
  if (orifice < 1 || orifice > geometry.orifices)
    throw InputError(fmt::format("orifice = {}: allowed 1..{}", orifice, geometry.orifices));
  OrificeWindow w;
  w.center = geometry.orifice_center(orifice);
  w.gap_lo = w.center - 0.5 * geometry.orifice_width;
  w.gap_hi = w.center + 0.5 * geometry.orifice_width;
  w.x_lo = w.gap_lo - def.window_half_width;
  w.x_hi = w.gap_hi + def.window_half_width;
  w.z_lo = -def.window_depth;
  w.z_hi = def.window_height;
  return w;
}

ContactGraph build_contact_graph(const dem::Snapshot& snap, const dem::SiloGeometry& geometry,
                                 const ArchDetectionDef& def, int orifice) {
  def.validate();
  validate_snapshot(snap);
  if (!(geometry.thickness >= 0) || !std::isfinite(geometry.thickness))
    throw InputError(fmt::format("silo.thickness = {} d: must be 0 (2D) or > 0", geometry.thickness));
  const OrificeWindow w = orifice_window(geometry, def, orifice);

  ContactGraph g;
  for (std::size_t i = 0; i < snap.size(); ++i) {
    const Vec3& p = snap.position[i];
    if (p[0] < w.x_lo || p[0] > w.x_hi) continue;
    GrainRole role;
    if (snap.type[i] == static_cast<int>(dem::DumpType::Frozen)) {
      if (p[2] > def.support_max_z) continue;  // wall grain, not floor
      if (p[0] < w.gap_lo)
        role = GrainRole::LeftSupport;
      else if (p[0] > w.gap_hi)
        role = GrainRole::RightSupport;
      else
        continue;  // a frozen grain inside the gap is no support of either side
    } else {
      if (p[2] < w.z_lo || p[2] > w.z_hi) continue;
      role = GrainRole::Mobile;
    }
    boost::add_vertex(ContactVertex{i, snap.id[i], role, p, snap.radius[i]}, g);
  }

  const double period = geometry.thickness;
  const bool periodic = period > 0;
  const std::size_t nv = boost::num_vertices(g);
  for (std::size_t a = 0; a < nv; ++a) {
    const ContactVertex& va = g[a];
    for (std::size_t b = a; b < nv; ++b) {
      const ContactVertex& vb = g[b];
      const double rsum = va.radius + vb.radius;
      const double reach = rsum * (1.0 + def.contact_tolerance);  // centre distance below which they touch
      const double dx = vb.position[0] - va.position[0];
      const double dz = vb.position[2] - va.position[2];
      if (std::abs(dx) >= reach || std::abs(dz) >= reach) continue;
      auto try_image = [&](int shift, double dy) {
        const double dist = std::sqrt(dx * dx + dy * dy + dz * dz);
        if (dist < reach) boost::add_edge(a, b, ContactEdge{a, shift, dist - rsum}, g);
      };
      if (!periodic) {
        if (a != b) try_image(0, 0.0);
        continue;
      }
      const double dy0 = vb.position[1] - va.position[1];
      // All shifts n with |dy0 + n T| < reach.
      const int n_lo = static_cast<int>(std::ceil((-reach - dy0) / period));
      const int n_hi = static_cast<int>(std::floor((reach - dy0) / period));
      for (int n = n_lo; n <= n_hi; ++n) {
        if (a == b && n <= 0) continue;  // a grain and its own image: count +n once, never n = 0
        try_image(n, dy0 + n * period);
      }
    }
  }
  return g;
}

}  // namespace jamix::arches
