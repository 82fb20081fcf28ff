#pragma once
// Where the orifices of a flat-bottomed multi-orifice silo are.
//
// Coordinates (docs/ARCHITECTURE.md, DESIGN.md): x from the inner face of the
// left wall, y periodic in [0, thickness), z up from the top of the floor.
// Orifice k (counted from 1) is centred at x = edge + (k - 1) * spacing.

#include <optional>
#include <string_view>

namespace jamix::dem {

/// Where the colour bands lie (the colours the mixing meter and the
/// single-pass feed use). The paper colours "five different vertical bands,
/// each centered above one of the five orifices", which reads two ways where
/// the outer orifices sit further from the walls than half a spacing:
/// - Contiguous: bands meet half-way between orifices and the outer ones
///   reach the side walls (an outer band is then edge + spacing/2 wide and
///   not centred over its orifice);
/// - Centered: every band is one spacing wide and centred over its orifice;
///   the strips between the outer bands and the walls (edge - spacing/2 wide)
///   are uncoloured (colour -1, counted in no box). A strip narrower than
///   kMinUncoloredStrip is given to the outer band, as in the contiguous layout.
enum class BandLayout { Contiguous, Centered };

/// Scene spelling: "contiguous", "centered".
const char* band_layout_name(BandLayout b);

/// The layout spelled `name` (band_layout_name's inverse); empty for any other
/// name, so each caller says which key or option held it.
std::optional<BandLayout> band_layout_from_name(std::string_view name);

/// The names band_layout_from_name accepts, quoted, for error messages:
/// "\"contiguous\" or \"centered\"".
const char* band_layout_names();

/// [d] The narrowest uncoloured strip the centred layout keeps (two grains).
inline constexpr double kMinUncoloredStrip = 2.0;

struct SiloGeometry {
  int orifices = 5;            ///< number of exit orifices n_o
  double orifice_width = 3.0;  ///< [d] gap width D of each orifice
  double spacing = 15.0;       ///< [d] centre-to-centre distance w of neighbouring orifices
  double edge = 22.5;          ///< [d] inner face of a side wall to the centre of the nearest orifice
  double thickness = 3.0;      ///< [d] periodic depth in y; 0 means 2D disks in the x-z plane
  BandLayout band_layout = BandLayout::Contiguous;  ///< where the colour bands lie (no effect on the mechanics)

  /// [d] inner width L between the side walls: 2 edge + (n_o - 1) w.
  double width() const { return 2.0 * edge + (orifices - 1) * spacing; }
  /// [d] x of the centre of orifice k, k = 1..orifices.
  double orifice_center(int k) const { return edge + (k - 1) * spacing; }
  bool is_2d() const { return thickness == 0.0; }
  /// [d] Width of the uncoloured strip beside each side wall: edge - spacing/2
  /// for the centred layout where that is at least kMinUncoloredStrip, else 0.
  double uncolored_strip() const;

  /// Throws InputError naming the field, its value and what is allowed.
  /// `largest_diameter` [d] is the largest grain diameter in the scene.
  void validate(double largest_diameter = 1.15) const;
};

}  // namespace jamix::dem
