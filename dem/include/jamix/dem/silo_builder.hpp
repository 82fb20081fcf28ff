#pragma once
// Builds the multi-orifice silo of the paper out of grains: side walls and a
// floor of frozen grains of the largest diameter with gaps for the orifices,
// and a dilute, non-overlapping lattice of mobile grains to sediment into it.
//
// Walls: frozen grains centred one radius outside the inner faces (x = 0,
// x = L, z = 0), on a lattice of spacing <= 1 d (no grain of d >= 0.85 d can
// slip through). Orifice k is a gap in the floor, made one of two ways
// (SiloBuildDef::floor):
//   clear-gap  the floor grains nearest to it have their surfaces exactly D
//              apart (the default: D is the clear gap as built);
//   lattice    the floor is a lattice of grains of the largest diameter at
//              spacing s, and the grains whose centres fall inside the span
//              |x - x_k| < D/2 are left out, as one would make it in LAMMPS:
//              the clear gap then depends on where the lattice falls, from
//              about D - s - d_max to D + s - d_max (orifice_gap() says).
// While filling, the gaps are plugged by frozen "plug" grains that opening
// removes.

#include <cstdint>
#include <random>
#include <vector>

#include "jamix/dem/silo_geometry.hpp"
#include "jamix/dem/world.hpp"

namespace jamix::dem {

/// How the floor's orifices are cut (see the top of this file).
enum class FloorKind { ClearGap, Lattice };
/// Scene spelling: "clear-gap", "lattice".
const char* floor_kind_name(FloorKind f);

/// The opening of one orifice as built: the inner surfaces of its two
/// flanking floor grains, at their centre height.
struct OrificeGap {
  double lo = 0.0;  ///< [d] x of the left flanking grain's right surface
  double hi = 0.0;  ///< [d] x of the right flanking grain's left surface
  double clear_width() const { return hi - lo; }  ///< [d] the clear gap
  double center() const { return 0.5 * (lo + hi); }
};

struct SiloBuildDef {
  SiloGeometry geometry{};
  FloorKind floor = FloorKind::ClearGap; ///< how orifices are cut in the floor
  double floor_spacing = 0.0;    ///< [d] lattice floor: centre spacing of its grains; 0 = the largest diameter (touching)
  double polydispersity = 0.15;  ///< [-] diameters uniform in [1 - p, 1 + p] d (paper: 0.15)
  double fill_height = 160.0;    ///< [d] target height of the settled packing H
  double wall_spacing = 1.0;     ///< [d] centre spacing of wall and floor grains (<= 1 keeps grains in)
  double lattice_gap = 0.05;     ///< [d] clearance between neighbouring grains in the initial lattice
  double packing_fraction = 0.0; ///< [-] settled packing fraction used to size the fill; 0 = 0.58 (spheres) or 0.82 (disks)
  double wall_height = 0.0;      ///< [d] side-wall height; 0 = the initial column's height plus 2 d

  double largest_diameter() const { return 1.0 + polydispersity; }
  double smallest_diameter() const { return 1.0 - polydispersity; }
  /// [d] Centre spacing of a lattice floor's grains (floor_spacing resolved).
  double lattice_spacing() const { return floor_spacing > 0.0 ? floor_spacing : largest_diameter(); }
  /// [d] x of every grain centre of a lattice floor, left wall to right wall,
  /// the orifices' left-out grains included (they become the plugs).
  std::vector<double> floor_lattice() const;
  /// Orifice k (1-based) as this floor builds it.
  OrificeGap orifice_gap(int k) const;
  /// Throws InputError naming the key (silo.*, particles.*), the value and what is allowed.
  void validate() const;
};

/// Which slots of a World the builder made, by role.
struct SiloLayout {
  std::vector<std::int64_t> plug_ids;  ///< ids of the frozen grains closing the orifices during the fill
  std::size_t wall_grains = 0;
  std::size_t mobile_grains = 0;
  double column_top = 0.0;  ///< [d] top of the initial (dilute) column
};

/// The World definition for a silo: cell-grid domain, periodic thickness (or 2D),
/// largest diameter. The caller sets contact parameters and dt.
WorldDef silo_world_def(const SiloBuildDef& def, double column_top);

/// Mobile grains the builder makes for `def`, as a double so that any
/// geometry, however large, can be counted before it is built.
double mobile_grain_count(const SiloBuildDef& def);
/// Wall, floor and plug grains the builder makes for `def`, within a few per
/// orifice (counted without building, for size estimates). Meaningful once
/// mobile_grain_count(def) is one a World can hold.
double wall_grain_estimate(const SiloBuildDef& def);

/// Height of the dilute column needed to settle to fill_height.
double initial_column_height(const SiloBuildDef& def);

/// [d] Height of the centres of the top wall grains.
double wall_top(const SiloBuildDef& def);

/// Colour band of a grain at x (g.band_layout): band k-1 is over orifice k,
/// bands meet half-way between orifices; the outer bands reach the walls, or
/// (centred layout) stop one half spacing beyond their orifice, and x in the
/// strip beyond is uncoloured: -1.
int color_band(const SiloGeometry& g, double x);

/// [d] The x-range [lo, hi] of colour band `band` (0-based): where
/// color_band gives `band`. The single-pass feed draws new grains in it.
struct BandSpan {
  double lo, hi;
};
BandSpan color_band_span(const SiloGeometry& g, int band);

/// [d] The uncoloured strip by the left (right = false) or right wall:
/// [0, s] or [L - s, L], s = g.uncolored_strip() (empty where s = 0).
BandSpan uncolored_strip_span(const SiloGeometry& g, bool right);

/// [d] Where a single-pass replacement of colour `color` goes: its band, or
/// for an uncoloured grain (-1, centred layout only) the uncoloured strip on
/// the side of the silo where it left (exit_x < L/2: the left one), so each
/// strip's column is kept as each band's is. Colours beyond the bands clamp
/// to the nearest band where the layout has no strip.
BandSpan feed_span(const SiloGeometry& g, int color, double exit_x);

/// Adds walls, floor, plugs and the dilute lattice of mobile grains (random
/// diameters and small random offsets from `rng`, coloured by band).
SiloLayout build_silo(World& world, const SiloBuildDef& def, std::mt19937_64& rng);

}  // namespace jamix::dem
