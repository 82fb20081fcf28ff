#include "jamix/study/run/fidelity_levels.hpp"

namespace jamix::study {

const std::vector<FidelityLevel>& fidelity_levels() {
  static const std::vector<FidelityLevel> levels = {
      {"paper", "quasi-3D DEM, k_n = 2e6, gamma_n = 50 (e = 0.96), dt = t_c/50: the paper's grains", true, 2e6},
      // The step's rungs: the paper's grains at coarser steps, so that their
      // error against the reference is the step's alone (docs/fidelity.md).
      {"paper_step35", "paper with dt = t_c/35", true, 2e6, 35},
      {"paper_step25", "paper with dt = t_c/25", true, 2e6, 25},
      {"paper_step20", "paper with dt = t_c/20", true, 2e6, 20},
      {"soft_2e5", "k_n = 2e5, gamma_n scaled to keep e = 0.96, automatic step sqrt(10) larger", true, 2e5},
      {"soft_2e4", "k_n = 2e4, the same scaling", true, 2e4},
      {"short_column", "soft_2e4 with a short column fed at the top", true, 2e4, 50, true},
      {"disks_2d", "short_column in 2D disks", true, 2e4, 50, true, true},
      {"kinematic", "no contacts: kinematic velocity field, Markov jamming, fitted to the best DEM level", false},
      {"map", "the learned map, multipass mixing only", false},
  };
  return levels;
}

const std::vector<std::string>& fidelity_observables() {
  static const std::vector<std::string> names = {"flow_rate", "M_mean", "M_end", "M_s",
                                                 "jam_rate",  "avalanche", "M_cycle"};
  return names;
}

}  // namespace jamix::study
