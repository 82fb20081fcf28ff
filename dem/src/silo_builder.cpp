#include "jamix/dem/silo_builder.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "jamix/dem/errors.hpp"

namespace jamix::dem {

const char* floor_kind_name(FloorKind f) { return f == FloorKind::Lattice ? "lattice" : "clear-gap"; }

namespace {
// A lattice floor leaves out the grains centred inside orifice k's span D (one test, used by both
// orifice_gap() and the builder, so the two cannot disagree on a grain at the span's edge).
bool inside_span(const SiloGeometry& g, int k, double x) {
  return std::fabs(x - g.orifice_center(k)) < 0.5 * g.orifice_width;
}
}  // namespace

std::vector<double> SiloBuildDef::floor_lattice() const {
  // From the left wall's bottom grain (x = -r_w) to the right wall's (x = L + r_w).
  const double rw = 0.5 * largest_diameter(), s = lattice_spacing(), end = geometry.width() + rw;
  std::vector<double> xs;
  for (int i = 1; -rw + i * s < end - 1e-9; ++i) xs.push_back(-rw + i * s);
  return xs;
}

OrificeGap SiloBuildDef::orifice_gap(int k) const {
  const double xc = geometry.orifice_center(k), half = 0.5 * geometry.orifice_width, rw = 0.5 * largest_diameter();
  if (floor == FloorKind::ClearGap) return {xc - half, xc + half};
  // Lattice: the flanking grains are the nearest ones whose centres are not inside the span.
  double left = -rw, right = geometry.width() + rw;  // the wall grains, if no lattice grain is left there
  for (double x : floor_lattice()) {
    if (inside_span(geometry, k, x)) continue;
    if (x < xc) left = std::max(left, x);
    else right = std::min(right, x);
  }
  return {left + rw, right - rw};
}

void SiloBuildDef::validate() const {
  if (!(polydispersity >= 0.0 && polydispersity < 0.5))
    throw InputError(fmt::format("particles.polydispersity = {}: must lie in [0, 0.5) (diameters uniform in "
                                 "[1 - p, 1 + p] d; the paper uses 0.15)",
                                 polydispersity));
  geometry.validate(largest_diameter());
  if (!(fill_height >= 3.0 * largest_diameter()))
    throw InputError(fmt::format("silo.fill_height = {} d: must be at least 3 grain diameters ({} d)", fill_height,
                                 3.0 * largest_diameter()));
  if (!(wall_spacing > 0.0 && wall_spacing <= 1.0))
    throw InputError(fmt::format("wall spacing = {} d: must lie in (0, 1] so grains cannot slip through the walls",
                                 wall_spacing));
  if (!(lattice_gap >= 0.0))
    throw InputError(fmt::format("fill lattice gap = {} d: must be >= 0, or the initial grains overlap", lattice_gap));
  if (!(packing_fraction >= 0.0 && packing_fraction < 1.0))
    throw InputError(fmt::format("fill packing fraction = {}: must lie in [0, 1)", packing_fraction));
  if (floor == FloorKind::Lattice) {
    if (!(floor_spacing >= 0.0 && floor_spacing <= largest_diameter()))
      throw InputError(fmt::format("silo.floor_spacing = {} d: must lie in (0, {}] (the largest diameter: no gaps "
                                   "between floor grains), or 0 for the largest diameter",
                                   floor_spacing, largest_diameter()));
    for (int k = 1; k <= geometry.orifices; ++k) {
      const OrificeGap gap = orifice_gap(k);
      if (!(gap.clear_width() > smallest_diameter()))
        throw InputError(fmt::format(
            "silo.floor = \"lattice\": orifice {} of span D = {} d builds a clear gap of {:.3f} d on this lattice "
            "(spacing {} d), not wider than the smallest grain ({} d): nothing could leave; widen silo.orifice_width",
            k, geometry.orifice_width, gap.clear_width(), lattice_spacing(), smallest_diameter()));
      if (k > 1 && !(gap.lo > orifice_gap(k - 1).hi + largest_diameter()))
        throw InputError(fmt::format("silo.floor = \"lattice\": orifices {} and {} leave no floor grain between them; "
                                     "increase silo.spacing",
                                     k - 1, k));
    }
  }
}

namespace {

double settled_fraction(const SiloBuildDef& def) {
  if (def.packing_fraction > 0.0) return def.packing_fraction;
  return def.geometry.is_2d() ? 0.82 : 0.58;
}

// Mean grain volume (3D, d^3 pi/6) or area (2D, d^2 pi/4) for d uniform in [1-p, 1+p].
double mean_grain_measure(const SiloBuildDef& def) {
  const double a = def.smallest_diameter(), b = def.largest_diameter();
  if (b - a < 1e-12) return def.geometry.is_2d() ? std::numbers::pi / 4.0 : std::numbers::pi / 6.0;
  if (def.geometry.is_2d()) return std::numbers::pi / 4.0 * (b * b * b - a * a * a) / (3.0 * (b - a));
  return std::numbers::pi / 6.0 * (b * b * b * b - a * a * a * a) / (4.0 * (b - a));
}

// Lattice of the dilute fill: cells of side a in x and z (and in y across the thickness).
struct FillLattice {
  double a;
  int nx, ny;
  double x0, y0, dy;
};

FillLattice fill_lattice(const SiloBuildDef& def) {
  const double a = def.largest_diameter() + def.lattice_gap;
  const double L = def.geometry.width();
  FillLattice f{a, std::max(1, static_cast<int>(std::floor(L / a))), 1, 0, 0, 0};
  f.x0 = 0.5 * (L - (f.nx - 1) * a);
  if (!def.geometry.is_2d()) {
    f.ny = std::max(1, static_cast<int>(std::floor(def.geometry.thickness / a)));
    f.dy = def.geometry.thickness / f.ny;
    f.y0 = 0.5 * f.dy;
  }
  return f;
}

std::size_t grains_needed(const SiloBuildDef& def) { return static_cast<std::size_t>(std::llround(mobile_grain_count(def))); }

// Evenly spaced centres from a to b inclusive, spacing at most s.
std::vector<double> spaced(double a, double b, double s) {
  if (b < a) return {};
  const int n = std::max(1, static_cast<int>(std::ceil((b - a) / s - 1e-9)));
  std::vector<double> v(n + 1);
  for (int i = 0; i <= n; ++i) v[i] = a + (b - a) * i / n;
  return v;
}

}  // namespace

double mobile_grain_count(const SiloBuildDef& def) {
  const double depth = def.geometry.is_2d() ? 1.0 : def.geometry.thickness;
  const double volume = def.geometry.width() * depth * def.fill_height;
  return std::round(settled_fraction(def) * volume / mean_grain_measure(def));
}

double wall_grain_estimate(const SiloBuildDef& def) {
  // As build_silo lays them: two side walls from the floor's level to wall_top,
  // and a floor (with its plugs) across L plus the wall grains' radii; one
  // row per wall_spacing across the thickness.
  const double rw = 0.5 * def.largest_diameter(), ws = def.wall_spacing;
  const double rows = def.geometry.is_2d() ? 1.0 : std::max(1.0, std::ceil(def.geometry.thickness / ws - 1e-9));
  const double side = std::max(1.0, std::ceil((wall_top(def) + rw) / ws - 1e-9)) + 1.0;
  const double floor_spacing = def.floor == FloorKind::Lattice ? def.lattice_spacing() : ws;
  const double floor = std::ceil((def.geometry.width() + 2.0 * rw) / floor_spacing);
  return rows * (2.0 * side + floor);
}

double initial_column_height(const SiloBuildDef& def) {
  const FillLattice f = fill_lattice(def);
  const std::size_t per_layer = static_cast<std::size_t>(f.nx) * f.ny;
  const std::size_t layers = (grains_needed(def) + per_layer - 1) / per_layer;
  return 0.5 * f.a + layers * f.a;
}

double wall_top(const SiloBuildDef& def) {
  return def.wall_height > 0.0 ? def.wall_height : initial_column_height(def) + 2.0;
}

WorldDef silo_world_def(const SiloBuildDef& def, double column_top) {
  WorldDef w;
  w.dimension = def.geometry.is_2d() ? Dimension::Two : Dimension::Three;
  w.max_diameter = def.largest_diameter();
  w.sort_every = 20;  // grains flow: keep slots in cell order for memory locality
  w.period_y = def.geometry.is_2d() ? 0.0 : def.geometry.thickness;
  const double margin = 2.0 * def.largest_diameter();
  w.domain_lo = Vec3(-margin, 0.0, -margin);
  w.domain_hi = Vec3(def.geometry.width() + margin, w.period_y, column_top + margin);
  return w;
}

int color_band(const SiloGeometry& g, double x) {
  const double strip = g.uncolored_strip();
  if (strip > 0.0 && (x < strip || x >= g.width() - strip)) return -1;
  // Band boundaries half-way between neighbouring orifice centres.
  const double k = std::floor((x - g.edge) / g.spacing + 0.5);
  return static_cast<int>(std::clamp(k, 0.0, static_cast<double>(g.orifices - 1)));
}

BandSpan color_band_span(const SiloGeometry& g, int band) {
  const double strip = g.uncolored_strip();
  return {band == 0 ? strip : g.orifice_center(band) + 0.5 * g.spacing,
          band == g.orifices - 1 ? g.width() - strip : g.orifice_center(band + 1) + 0.5 * g.spacing};
}

BandSpan uncolored_strip_span(const SiloGeometry& g, bool right) {
  const double strip = g.uncolored_strip();
  return right ? BandSpan{g.width() - strip, g.width()} : BandSpan{0.0, strip};
}

BandSpan feed_span(const SiloGeometry& g, int color, double exit_x) {
  if (color < 0 && g.uncolored_strip() > 0.0) return uncolored_strip_span(g, exit_x >= 0.5 * g.width());
  return color_band_span(g, std::clamp(color, 0, g.orifices - 1));
}

SiloLayout build_silo(World& world, const SiloBuildDef& def, std::mt19937_64& rng) {
  def.validate();
  const SiloGeometry& g = def.geometry;
  const double dw = def.largest_diameter(), rw = 0.5 * dw;
  const double L = g.width();
  SiloLayout layout;
  layout.column_top = initial_column_height(def);
  const double top = wall_top(def);

  std::vector<double> ys{0.0};
  if (!g.is_2d()) {
    const int ny = std::max(1, static_cast<int>(std::ceil(g.thickness / def.wall_spacing - 1e-9)));
    ys.resize(ny);
    for (int j = 0; j < ny; ++j) ys[j] = (j + 0.5) * g.thickness / ny;
  }
  auto add_wall = [&](double x, double z) {
    for (double y : ys) {
      GrainDef w;
      w.wall = true;
      w.diameter = dw;
      w.position = Vec3(x, y, z);
      world.add_grain(w);
      ++layout.wall_grains;
    }
  };

  // Side walls: centres one radius outside the inner faces, from the floor's level up.
  for (double z : spaced(-rw, top, def.wall_spacing)) {
    add_wall(-rw, z);
    add_wall(L + rw, z);
  }
  auto add_plug = [&](double x) {
    for (double y : ys) {
      GrainDef p;
      p.wall = true;
      p.diameter = dw;
      p.position = Vec3(x, y, -rw);
      layout.plug_ids.push_back(world.info().id[world.add_grain(p)]);
    }
  };
  if (def.floor == FloorKind::ClearGap) {
    // Floor segments between the orifices; the grains next to orifice k sit at
    // x_k -/+ (D/2 + r_w) so the open gap between their surfaces is D.
    double seg_start = -rw + def.wall_spacing;
    for (int k = 1; k <= g.orifices + 1; ++k) {
      const double seg_end = k <= g.orifices ? def.orifice_gap(k).lo - rw : L + rw - def.wall_spacing;
      for (double x : spaced(seg_start, seg_end, def.wall_spacing)) add_wall(x, -rw);
      if (k <= g.orifices) seg_start = def.orifice_gap(k).hi + rw;
    }
    // Plugs: frozen grains filling each gap, removed when the orifice opens.
    for (int k = 1; k <= g.orifices; ++k) {
      const auto xs = spaced(def.orifice_gap(k).lo - rw, def.orifice_gap(k).hi + rw, def.wall_spacing);
      for (std::size_t q = 1; q + 1 < xs.size(); ++q) add_plug(xs[q]);
    }
  } else {
    // Lattice: the grains whose centres fall inside an orifice's span are its plugs.
    for (double x : def.floor_lattice()) {
      bool inside = false;
      for (int k = 1; k <= g.orifices; ++k) inside |= inside_span(g, k, x);
      if (inside) add_plug(x);
      else add_wall(x, -rw);
    }
  }

  // The dilute fill: a lattice of cells of side a = largest diameter + gap, one
  // grain per cell with a random diameter and a random offset that keeps it
  // inside its cell, so no two grains overlap.
  const FillLattice f = fill_lattice(def);
  const std::size_t needed = grains_needed(def);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  std::size_t made = 0;
  for (int layer = 0; made < needed; ++layer) {
    const double z = 0.5 * f.a + layer * f.a;
    for (int i = 0; i < f.nx && made < needed; ++i)
      for (int j = 0; j < f.ny && made < needed; ++j) {
        GrainDef gr;
        gr.diameter = def.smallest_diameter() + (def.largest_diameter() - def.smallest_diameter()) * unit(rng);
        const double room = 0.5 * (f.a - gr.diameter);  // free play inside the cell
        const double x = f.x0 + i * f.a + room * (2.0 * unit(rng) - 1.0);
        const double y = g.is_2d() ? 0.0 : f.y0 + j * f.dy;
        gr.position = Vec3(x, y, z + room * (2.0 * unit(rng) - 1.0));
        gr.color = color_band(g, x);
        world.add_grain(gr);
        ++made;
      }
  }
  layout.mobile_grains = made;
  return layout;
}

}  // namespace jamix::dem
