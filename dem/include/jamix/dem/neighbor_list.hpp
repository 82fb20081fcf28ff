#pragma once
// Half Verlet list built from a cell list, with the contact history (LAMMPS's
// shear displacement) stored beside each entry so the force loop reads it with
// the partner index. History survives rebuilds, reordering and removal of
// grains (rebuild's `old_to_new` map).
//
// An entry (i, j) with i < j is stored once, in i's row. The partner word packs
// j (28 bits) with the periodic images that make x_i - x_j the minimum image
// in y and in z (2 bits each): delta = x_i - x_j + image_offset(partner).
// Positions are wrapped into the periodic box at each rebuild only, so an
// entry's image stays valid until the next rebuild.

#include <algorithm>
#include <cstdint>
#include <span>
#include <vector>

#include "jamix/dem/particles.hpp"
#include "jamix/dem/vec3.hpp"

namespace jamix::dem {

struct NeighborListDef {
  double skin = 0.1;         ///< [d] extra reach beyond contact; rebuild when a grain moved skin/2
  Vec3 domain_lo{0, 0, 0};   ///< [d] lower corner of the cell grid (grains outside are clamped in)
  Vec3 domain_hi{1, 1, 1};   ///< [d] upper corner of the cell grid
  double period_y = 0.0;     ///< [d] periodic length in y from y = 0, 0 = not periodic
  double period_z = 0.0;     ///< [d] periodic length in z from domain_lo.z, 0 = not periodic
  double max_radius = 0.575; ///< [d] largest grain radius the list must handle
  int max_cells = 1 << 22;   ///< cap on grid cells (memory guard for huge domains)

  void validate() const;
};

class NeighborList {
 public:
  static constexpr std::uint32_t kIndexMask = (1u << 28) - 1;
  static constexpr std::uint32_t kRemoved = 0xffffffffu;
  /// The most grains a list can index (a partner's index has 28 bits; the
  /// all-ones entry is kRemoved): World::add_grain refuses one more.
  static constexpr std::size_t kMaxGrains = kIndexMask;

  NeighborList() = default;
  explicit NeighborList(const NeighborListDef& def);

  /// True when some grain moved more than skin/2 since the last build (or the
  /// list was never built / was invalidated).
  bool needs_rebuild(std::span<const Vec3> position) const;
  /// [d^2] The squared displacement since the build beyond which a grain
  /// makes the list stale: (skin / 2)^2. needs_rebuild and the integrator's
  /// fused test (World::stage_kick_drift) both use it.
  double rebuild_distance_sq() const { return 0.25 * def_.skin * def_.skin; }
  void invalidate() { valid_ = false; }
  bool is_valid() const { return valid_; }
  /// A new skin [d] for the next rebuild (which it forces).
  void set_skin(double skin) {
    NeighborListDef d = def_;
    d.skin = skin;
    d.validate();
    def_ = d;
    valid_ = false;
  }

  /// Threads for rebuild (OpenMP); the list built is the same for any count.
  void set_threads(int threads) { threads_ = std::max(1, threads); }

  /// Wraps y into the period, bins grains, builds the half list (frozen-frozen
  /// pairs excluded) and carries over the history of touching pairs.
  /// `old_to_new[i_old]` gives the new slot of old grain i_old (kRemoved if it
  /// is gone); empty means slots did not change.
  void rebuild(ParticleState& state, std::span<const std::uint32_t> old_to_new = {});

  // Read access for the force loop (CSR layout).
  std::span<const std::uint32_t> offsets() const { return offsets_; }
  std::span<const std::uint32_t> partners() const { return partners_; }
  /// The row (grain i) of each entry, so the force loop runs over entries in
  /// one flat loop instead of a short inner loop per grain (rows hold about
  /// three entries: the inner loop's exit was mispredicted once per grain).
  std::span<const std::uint32_t> rows() const { return rows_; }
  std::span<Vec3> shear() { return shear_; }
  std::span<const Vec3> shear() const { return shear_; }
  /// One byte per entry: 1 when the pair touched at the last force evaluation
  /// (or, after a rebuild or restore, carries shear history). The force loop
  /// reads this, not the 24-byte shear, to know whether a contact ended.
  std::span<std::uint8_t> touch() { return touch_; }
  std::span<const std::uint8_t> touch() const { return touch_; }
  static std::uint32_t index_of(std::uint32_t partner) { return partner & kIndexMask; }
  /// What to add to x_i - x_j for the entry's periodic images.
  Vec3 image_offset(std::uint32_t partner) const {
    return {0.0, shift_y_[(partner >> 28) & 3u], shift_z_[partner >> 30]};
  }
  /// The raw tables (0, +period, -period, 0) for the force loop.
  const double* shift_y() const { return shift_y_; }
  const double* shift_z() const { return shift_z_; }

  /// Puts grain `slot`, just moved to state.position[slot] (World::place), into the list without a rebuild: its old
  /// entries go (a moved grain has no contact history), and its new neighbours come from the cells of the last
  /// build, searched at their positions then, as a rebuild with this grain there would list them; grains placed
  /// earlier since that build are tested directly. Every other entry and its history stay. Rows stay sorted by
  /// partner, so the force sums keep their order. Costs O(grains + entries). Returns false, changing nothing,
  /// where it cannot (no valid list, or cells no longer those of the build): the caller then invalidates the list.
  bool patch_placed(const ParticleState& state, std::uint32_t slot);

  std::size_t entries() const { return partners_.size(); }
  std::uint64_t builds() const { return builds_; }
  /// Changes whenever the entries do (a rebuild, a restore or a patch): what derived per-thread data is keyed on.
  std::uint64_t version() const { return version_; }
  const NeighborListDef& def() const { return def_; }

  /// History of pair (i, j) as seen from i, or zero if the pair is not listed.
  Vec3 history(std::uint32_t i, std::uint32_t j) const;

  /// Restores a list saved with the accessors above (checkpoints): the exact
  /// list, history and build positions, so a resumed run repeats bit for bit.
  void restore(std::vector<std::uint32_t> offsets, std::vector<std::uint32_t> partners, std::vector<Vec3> shear,
               std::vector<Vec3> position_at_build, std::uint64_t builds);
  std::span<const Vec3> position_at_build() const { return position_at_build_; }

  /// The grains' slots in cell order (the order a spatial sort gives them):
  /// element k is the slot that should move to position k.
  std::vector<std::uint32_t> cell_order(const ParticleState& state);

  /// Bytes held by the list (capacity, not size), for the memory budget.
  std::size_t memory_bytes() const;

 private:
  struct CellGrid;
  void bin(const ParticleState& state);
  void bin(std::span<const Vec3> position);
  /// The cell bin() puts a grain at x in (x already wrapped; outside the grid it is clamped into the edge cells).
  std::uint32_t cell_of(const Vec3& x) const;
  /// x wrapped into the periodic box, as each rebuild wraps the positions.
  void wrap(Vec3& x) const;
  /// rows_ for grains [begin, end) from offsets_ (rows_ already sized).
  void fill_rows(std::size_t begin, std::size_t end);

  NeighborListDef def_{};
  double shift_y_[4] = {0, 0, 0, 0};
  double shift_z_[4] = {0, 0, 0, 0};
  std::vector<std::uint32_t> offsets_{0};
  std::vector<std::uint32_t> partners_;
  std::vector<std::uint32_t> rows_;
  std::vector<Vec3> shear_;
  std::vector<std::uint8_t> touch_;
  std::vector<Vec3> position_at_build_;
  bool valid_ = false;
  std::uint64_t builds_ = 0;
  std::uint64_t version_ = 0;
  bool bins_match_build_ = false;                 // cell_grains_ etc. are the last build's (cell_order rebins)
  std::vector<std::uint32_t> placed_since_build_;  // patched in since the last build, not where the cells have them

  // Cell-list scratch, kept between builds to avoid reallocation.
  int ncell_[3] = {1, 1, 1};
  double cell_inv_[3] = {1, 1, 1};
  std::vector<std::uint32_t> cell_start_;
  std::vector<std::uint32_t> cell_grains_;
  std::vector<std::uint32_t> grain_cell_;
  // The rebuild's copy, in cell order, of what its candidate loop reads of each grain.
  struct alignas(32) BinnedGrain {
    double x, y, z, r;  // [d] position (wrapped into the box), radius
  };
  std::vector<BinnedGrain> binned_;
  std::vector<std::uint8_t> binned_frozen_;  // 1 for a frozen grain (frozen-frozen pairs are not listed)
  int threads_ = 1;
  // Rebuild scratch: the previous list (its history is carried over), and
  // per thread the rows it built and one row's candidates.
  std::vector<std::uint32_t> old_offsets_, old_partners_;
  std::vector<Vec3> old_shear_;
  std::vector<std::vector<std::uint32_t>> thread_partners_, row_scratch_;
};

}  // namespace jamix::dem
