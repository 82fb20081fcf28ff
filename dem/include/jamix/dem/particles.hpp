#pragma once
// Grain storage as structure-of-arrays. Hot data (read or written every step
// by the force loop and the integrator) is kept apart from cold bookkeeping
// (ids, colours, flags read by I/O and analysis), as in Box2D v3.

#include <cstdint>
#include <vector>

#include "jamix/dem/vec3.hpp"

namespace jamix::dem {

/// Per-grain data the solver touches every step. Index i is a slot, not an
/// identity: slots may be reordered or compacted; ParticleInfo::id is stable.
struct ParticleState {
  std::vector<Vec3> position;          ///< [d]
  std::vector<Vec3> velocity;          ///< [d/tau]
  std::vector<Vec3> angular_velocity;  ///< [1/tau]
  std::vector<Vec3> force;             ///< [m g]
  std::vector<Vec3> torque;            ///< [m g d]
  std::vector<double> radius;          ///< [d]
  std::vector<double> mass;            ///< [m] (gravity); kept for frozen grains so they can be released
  std::vector<double> inv_mass;        ///< [1/m]; 0 while frozen, which also makes m_eff the partner's mass
  std::vector<double> inv_inertia;     ///< [1/(m d^2)]; 0 while frozen

  std::size_t size() const { return position.size(); }
  bool is_frozen(std::size_t i) const { return inv_mass[i] == 0.0; }
};

/// Cold per-grain bookkeeping, same slot order as ParticleState.
struct ParticleInfo {
  std::vector<std::int64_t> id;  ///< stable identity, never reused within a run
  std::vector<std::int32_t> color;  ///< colour band (0-based), -1 for none
  std::vector<std::uint8_t> wall;   ///< 1 for wall/floor grains, frozen for ever (dump type 2)

  std::size_t size() const { return id.size(); }
};

/// Shape of the grains: quasi-3D spheres or 2D disks in the x-z plane.
enum class Dimension : int { Three = 3, Two = 2 };

/// Mass of a grain of diameter d in units of the mass of a d = 1 grain:
/// spheres of density 6/pi weigh d^3, disks of area density 4/pi weigh d^2.
inline double grain_mass(double diameter, Dimension dim) {
  return dim == Dimension::Three ? diameter * diameter * diameter : diameter * diameter;
}

/// I / (m R^2): 2/5 for a solid sphere, 1/2 for a disk.
inline double inertia_factor(Dimension dim) { return dim == Dimension::Three ? 0.4 : 0.5; }

/// Everything needed to create one grain.
struct GrainDef {
  Vec3 position{0, 0, 0};          ///< [d]
  Vec3 velocity{0, 0, 0};          ///< [d/tau]
  Vec3 angular_velocity{0, 0, 0};  ///< [1/tau]
  double diameter = 1.0;           ///< [d]
  double mass = 0.0;               ///< [m]; 0 means grain_mass(diameter, dimension)
  bool wall = false;               ///< a wall/floor grain: frozen for ever
  std::int32_t color = -1;         ///< colour band, -1 for none
  std::int64_t id = -1;            ///< -1 assigns the next free id
};

}  // namespace jamix::dem
