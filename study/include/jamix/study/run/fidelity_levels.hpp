#pragma once
// The names of the fidelity ladder's levels and observables: what a scene's
// `fidelity` key and `[observe.tolerance]` table may name. They sit with the
// scene, which checks them; what each level does, and how the observables are
// measured, is models/fidelity.hpp's.

#include <string>
#include <vector>

namespace jamix::study {

/// One rung of the ladder: what it changes in a scene (models/fidelity.cpp,
/// scene_at_level, applies exactly these fields).
struct FidelityLevel {
  std::string name;
  std::string description;
  bool dem = true;                   ///< runs the DEM engine (else a reduced model)
  double kn = 0.0;                   ///< [m g / d] DEM levels: k_n, with gamma_n scaled so that e = 0.96
  double steps_per_collision = 50;   ///< [-] DEM levels: dt = t_c / this, of the lightest pair
  bool short_column = false;         ///< the column cut to the ladder's short column
  bool disks = false;                ///< 2D disks instead of the 3 d thick slab
};

/// The ladder, most faithful first (models/fidelity.hpp describes each).
const std::vector<FidelityLevel>& fidelity_levels();
/// Observable names, as models/fidelity.hpp defines them.
const std::vector<std::string>& fidelity_observables();

}  // namespace jamix::study
