#pragma once
// Where the orifices of a flat-bottomed multi-orifice silo are.
//
// Coordinates (docs/ARCHITECTURE.md, DESIGN.md): x from the inner face of the
// left wall, y periodic in [0, thickness), z up from the top of the floor.
// Orifice k (counted from 1) is centred at x = edge + (k - 1) * spacing.

namespace jamix::dem {

struct SiloGeometry {
  int orifices = 5;            ///< number of exit orifices n_o
  double orifice_width = 3.0;  ///< [d] gap width D of each orifice
  double spacing = 15.0;       ///< [d] centre-to-centre distance w of neighbouring orifices
  double edge = 22.5;          ///< [d] inner face of a side wall to the centre of the nearest orifice
  double thickness = 3.0;      ///< [d] periodic depth in y; 0 means 2D disks in the x-z plane

  /// [d] inner width L between the side walls: 2 edge + (n_o - 1) w.
  double width() const { return 2.0 * edge + (orifices - 1) * spacing; }
  /// [d] x of the centre of orifice k, k = 1..orifices.
  double orifice_center(int k) const { return edge + (k - 1) * spacing; }
  bool is_2d() const { return thickness == 0.0; }

  /// Throws InputError naming the field, its value and what is allowed.
  /// `largest_diameter` [d] is the largest grain diameter in the scene.
  void validate(double largest_diameter = 1.15) const;
};

}  // namespace jamix::dem
