#pragma once
// Filling a silo by sedimentation (Landry et al. 2003, as in the paper): the
// dilute lattice made by dem::build_silo falls under gravity until the kinetic
// energy per grain drops below a threshold (paper: 1e-8 m g d).

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <functional>
#include <vector>

#include "jamix/dem/world.hpp"
#include "jamix/study/run/progress.hpp"

namespace jamix::study {

struct FillDef {
  double ke_threshold = 1e-8;  ///< [m g d] stop when the translational kinetic energy per mobile grain is below this
  double max_time = 400.0;     ///< [tau] give up (and say so) after this much settling time
  double check_every = 0.05;   ///< [tau] how often the kinetic energy is evaluated

  /// Throws InputError naming `fill.<field>`, the value and what is allowed.
  void validate() const;
};

struct FillResult {
  bool settled = false;         ///< kinetic energy fell below the threshold within max_time
  double time = 0.0;            ///< [tau] settling time
  std::uint64_t steps = 0;      ///< steps taken
  double ke_per_grain = 0.0;    ///< [m g d] translational, at the end
  double wall_s = 0.0;          ///< [s] wall-clock time
  double surface_height = 0.0;  ///< [d] mean height of the free surface
};

/// Runs the world until settled, or until world.time() - t_start reaches
/// max_time. Progress (if given) is reported on a log scale of kinetic energy
/// between the first check and the threshold. `after_check` (if given) runs
/// after every check, e.g. to write a checkpoint; a resumed fill passes the
/// original `t_start` so max_time keeps its meaning.
FillResult settle(dem::World& world, const FillDef& def, Progress* progress = nullptr,
                  const std::function<void(const FillResult&)>& after_check = {}, double t_start = -1.0);

/// [d] The free surface as a profile: the top (z + r) of the highest mobile
/// grain in each of floor(width / bin) equal x-bins over [0, width], -inf in a
/// bin that holds none. Grains below the floor (z <= 0: leaving) and grains
/// in free fall (v_z < -1 sqrt(g d): silo.reinsert = "fall" drops them from
/// the top) are not the surface.
std::vector<double> free_surface_profile(const dem::World& world, double width, double bin = 2.0);
/// The bin of free_surface_profile that holds x, for a profile of `bins` bins over [0, width].
inline int free_surface_bin(double x, double width, int bins) {
  return std::clamp(static_cast<int>(std::floor(x / width * bins)), 0, bins - 1);
}

/// [d] Mean of free_surface_profile over its bins that hold a grain: the
/// free-surface height of a packing (0 when none does).
double free_surface_height(const dem::World& world, double width, double bin = 2.0);

}  // namespace jamix::study
