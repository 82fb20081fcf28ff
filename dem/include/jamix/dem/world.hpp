#pragma once
// The DEM engine: grains, contacts, gravity and time stepping, nothing else.
//
// One step of World::step() reads as named stages (Box2D v3 style), each a
// private member below:
//   stage_kick_drift      v += dt/2 F/m, x += dt v, w += dt/2 T/I   (fix nve/sphere, first half)
//   stage_neighbors       rebuild the Verlet list when a grain moved skin/2
//   stage_forces_and_kick, per thread on its own rows, in one parallel region:
//     contact_rows        clear F, T; Hookean history law over the list
//     finish_grains       gravity on mobile grains, then
//                         v += dt/2 F/m, w += dt/2 T/I                (fix nve/sphere, second half)
// World::run(n) does the next step's stage_kick_drift inside finish_grains on
// all but the last of its steps (GrainUpdate holds the per-grain formulas).
// Frozen grains (walls, and grains held by a closed valve) have zero inverse
// mass and inertia: the integrator leaves them at rest and the contact law
// sees them as infinitely heavy, exactly as LAMMPS's fix freeze.

#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include "jamix/dem/contact_law.hpp"
#include "jamix/dem/neighbor_list.hpp"
#include "jamix/dem/particles.hpp"
#include "jamix/dem/snapshot.hpp"
#include "jamix/dem/vec3.hpp"

namespace jamix::dem {

struct WorldDef {
  Dimension dimension = Dimension::Three;  ///< spheres (quasi-3D) or disks in the x-z plane
  Vec3 gravity{0.0, 0.0, -1.0};            ///< [g] acceleration of gravity
  double dt = 1.0e-4;                      ///< [tau] time step; see time_step.hpp for choosing it
  ContactParams contact{};                 ///< the contact law's parameters
  double skin = 0.1;                       ///< [d] Verlet skin
  Vec3 domain_lo{0, 0, 0};                 ///< [d] region of the cell grid (grains outside still work)
  Vec3 domain_hi{10, 10, 10};              ///< [d]
  double period_y = 0.0;                   ///< [d] periodic length in y; 0 = not periodic (must be 0 in 2D)
  double period_z = 0.0;                   ///< [d] periodic length in z from domain_lo.z; 0 = not periodic
  double max_diameter = 1.15;              ///< [d] largest grain diameter that will ever be added
  int sort_every = 0;                      ///< [rebuilds] reorder slots in cell order every this many list
                                           ///< rebuilds, for memory locality; 0 = never (slots stay put)

  static WorldDef defaults() { return {}; }
  /// Throws InputError naming the field, its value and what is allowed.
  void validate() const;
};

class World {
 public:
  explicit World(const WorldDef& def);

  /// Adds one grain; returns its slot. Throws InputError for a diameter above
  /// WorldDef::max_diameter or a non-finite position.
  std::uint32_t add_grain(const GrainDef& grain);

  /// Removes grains by slot (e.g. those that left through an orifice).
  /// Slots of the remaining grains are compacted, keeping their order; the
  /// contact history of the remaining pairs is kept.
  void remove_grains(std::span<const std::uint32_t> slots);

  /// Worker threads for the force loop and the integrator (OpenMP). Results
  /// differ from one thread's only by the order of floating-point sums.
  void set_threads(int threads);
  /// Changes the Verlet skin [d] (a tuning knob; the physics does not depend on it).
  void set_skin(double skin);
  int threads() const { return threads_; }
  /// Whether place() puts the grain into the neighbour list without a rebuild (NeighborList::patch_placed) instead
  /// of invalidating the list. A speed option for feeds that put grains back one by one: the touching pairs are the
  /// same either way (tested), only the rebuilds' timing, and with it the slot reordering and the periodic
  /// wrapping, move. On by default: 1.09 x on the single-pass study scene (docs/performance.md).
  void set_patch_placements(bool on) { patch_placements_ = on; }
  bool patch_placements() const { return patch_placements_; }

  /// Moves a grain to a new place with a new velocity and no spin (feed:
  /// re-insertion at the free surface). Its contacts are all new.
  void place(std::uint32_t slot, const Vec3& position, const Vec3& velocity);

  /// Gives slot `slot` a new identity (single-pass feed reuses the slot of a
  /// grain that left for the new grain that replaces it).
  void renew(std::uint32_t slot, std::int64_t new_id, std::int32_t color);
  std::int64_t next_id() const { return next_id_; }
  std::int64_t take_next_id() { return next_id_++; }
  void set_next_id(std::int64_t id) { next_id_ = id; }

  /// Valve API: freeze holds a grain at rest (v = w = 0, infinite mass for its
  /// partners); release gives it back its mass and inertia. Wall grains cannot
  /// be released.
  void freeze(std::uint32_t slot);
  void release(std::uint32_t slot);

  /// Computes forces for the current state without advancing the history
  /// (LAMMPS's setup pass). step() calls it when needed.
  void setup();

  /// Advances one time step.
  void step();
  /// Advances n steps.
  void run(std::uint64_t steps);

  // State (read-only for analyzers; controllers use the valve API above).
  const ParticleState& state() const { return state_; }
  const ParticleInfo& info() const { return info_; }
  const NeighborList& neighbors() const { return neighbors_; }
  const WorldDef& def() const { return def_; }
  std::size_t size() const { return state_.size(); }
  std::uint64_t step_count() const { return step_; }
  double time() const { return time_; }
  double dt() const { return def_.dt; }

  /// Slot of a grain id, or -1.
  std::int64_t slot_of(std::int64_t id) const;

  /// [m g d] translational + rotational kinetic energy of the mobile grains.
  double kinetic_energy() const;
  /// [m g d] translational kinetic energy of the mobile grains only: what
  /// says whether a packing is at rest. (A grain held between two contacts
  /// with opposite normals can spin about that line for ever: the Hookean
  /// history law, like LAMMPS's, has no twisting resistance.)
  double translational_kinetic_energy() const;
  /// [m d / tau] total momentum of the mobile grains.
  Vec3 momentum() const;
  std::size_t mobile_count() const;
  /// [m] lightest mobile grain, for the stability bound.
  double lightest_mobile_mass() const;

  /// Snapshot of all grains (dump types: wall grains 2, others 1).
  Snapshot snapshot() const;

  /// Bytes held per grain (state, bookkeeping, neighbour list with history).
  std::size_t memory_bytes() const;

  /// Direct write access for engine tests and checkpoint restore only.
  ParticleState& mutable_state() { return state_; }
  ParticleInfo& mutable_info() { return info_; }
  NeighborList& mutable_neighbors() { return neighbors_; }
  void restore_clock(std::uint64_t step, double time) { step_ = step; time_ = time; }
  void set_needs_setup(bool v) { needs_setup_ = v; }
  bool needs_setup() const { return needs_setup_; }

 private:
  void stage_kick_drift();
  void stage_neighbors();
  /// What follows the contact forces of a row range in stage_forces_and_kick.
  enum class StepEnd {
    ForcesOnly,    // gravity only (setup())
    Kick,          // gravity and the second half kick (the end of a run)
    KickAndDrift,  // that, then the next step's first half kick and drift (inside a run)
  };
  /// Contact forces, gravity and what `step_end` asks for, each thread on its
  /// own row range. setup() runs it without history update, with ForcesOnly.
  void stage_forces_and_kick(bool update_history, StepEnd step_end);
  struct GrainUpdate;
  /// A force and torque for another thread's grain: f[slot] -= force, t[slot] -= torque.
  struct Spill {
    std::uint32_t slot;
    Vec3 force, torque;
  };
  /// Where contact_rows puts contributions it must not add at once (all
  /// empty on one thread).
  struct RowSinks {
    const std::uint8_t* shared = nullptr;  // per slot: 1 = a partner in an earlier thread's rows
    std::vector<Spill>* spill = nullptr;    // for grains j >= own_end (later threads')
    std::vector<Spill>* deferred = nullptr; // for own shared grains, added after the earlier threads' spills
  };
  /// The force loop over rows [begin, end), accumulating into f and t, except
  /// what `sinks` takes.
  void contact_rows(std::size_t begin, std::size_t end, std::size_t own_end, Vec3* f, Vec3* t, bool update_history,
                    RowSinks sinks);
  /// Puts the slots in cell order (and tells the neighbour list where they went).
  void reorder_by_cell();
  /// Row ranges for the threads, in proportion to their measured speed, and
  /// their shared_ grains (recomputed at each list rebuild).
  void balance_rows();
  /// Gravity and the integrator on the grains for_each_slot visits, after
  /// their forces are final; returns the drift's rebuild test (1: one moved
  /// half the skin).
  template <class ForEachSlot>
  int finish_grains(const GrainUpdate& update, StepEnd step_end, ForEachSlot&& for_each_slot);
  /// Copies positions and radii into scan_points_ (after a rebuild moved grains into the periodic box).
  void refresh_scan_points();
  void check_time_step() const;

  WorldDef def_;
  HookeHistoryLaw law_;
  ParticleState state_;
  ParticleInfo info_;
  NeighborList neighbors_;
  std::uint64_t step_ = 0;
  double time_ = 0.0;
  std::int64_t next_id_ = 1;
  bool needs_setup_ = true;
  int threads_ = 1;
  /// Position and radius of each grain packed in 32 aligned bytes: the list
  /// scan reads one of these per entry (one cache access instead of a
  /// 24-byte position, which straddles lines, plus a radius elsewhere). A
  /// copy of state_, refreshed by every drift (and after a rebuild), so it
  /// is never older than the step that reads it.
  struct alignas(32) ScanPoint {
    double x, y, z, r;
  };
  std::vector<ScanPoint> scan_points_;
  std::vector<std::vector<Spill>> spills_;                        // per thread: contributions to later threads' grains
  std::vector<std::vector<Spill>> deferred_;                      // per thread: contributions to its shared grains
  std::vector<std::uint8_t> shared_flag_;                         // per slot: in shared_
  std::vector<std::size_t> row_bounds_;                           // threads_ + 1 row boundaries
  std::vector<std::vector<std::uint32_t>> shared_;                // per thread: its grains in earlier threads' rows
  std::uint64_t row_bounds_build_ = ~0ull;                        // list build they were made for
  std::vector<double> range_work_;                                // per thread: work units per step of its range
  std::vector<double> busy_seconds_;                              // per thread: [s] in its rows since the balance
  std::uint64_t busy_steps_ = 0;                                  // steps those seconds cover
  std::vector<double> post_seconds_;                              // per thread: [s] after the barrier since the balance
  std::vector<std::size_t> late_grains_;                          // per thread: own grains finished after the barrier
  std::vector<double> thread_speed_;                              // per thread: [work units/s], smoothed; 0 = unknown
  bool patch_placements_ = true;
  bool list_stale_ = true;                                        // a grain moved skin/2 (the drift's test)
  bool forces_cleared_ = false;                                   // the last finish_grains zeroed F and T (inside a run)
  std::vector<int> moved_;                                        // per thread: the drift's test on its range
};

}  // namespace jamix::dem
