#pragma once
// The names of the fidelity ladder's levels and observables: what a scene's
// `fidelity` key and `[observe.tolerance]` table may name. They sit with the
// scene, which checks them; what each level does, and how the observables are
// measured, is models/fidelity.hpp's.

#include <string>
#include <vector>

namespace jamix::study {

struct FidelityLevel {
  std::string name;
  std::string description;
  bool dem = true;  ///< runs the DEM engine (else a reduced model)
};

/// The ladder, most faithful first (models/fidelity.hpp describes each).
const std::vector<FidelityLevel>& fidelity_levels();
/// Observable names, as models/fidelity.hpp defines them.
const std::vector<std::string>& fidelity_observables();

}  // namespace jamix::study
