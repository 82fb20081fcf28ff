#pragma once
// Iterating a learned per-cycle map with tracers, and the mixing index M per
// cycle measured the way the DEM measures it.
//
// Tracers start uniform over [0, L] (stratified: one per interval L/N, at a
// random point in it) and take the colour of the band they start in. Box i
// has width l centred on orifice i, x_i = edge + (i-1) spacing; phi_i =
// N_i(n)/N_i(0) counts tracers of colour i inside box i; <phi> is the mean
// over the n_o boxes and M = (1 - <phi>)/(1 - 1/n_o). So M(0) = 0, and M = 1
// when every box holds colour i at its fully mixed share.
#include <cstdint>
#include <memory>
#include <random>
#include <span>
#include <string>
#include <vector>

#include "jamix/dem/silo_geometry.hpp"
#include "jamix/mapping/kernel.hpp"
#include "jamix/mapping/smooth_map.hpp"
#include "jamix/mapping/state_maps.hpp"

namespace jamix::mapping {

/// Where the colour bands and the measuring boxes are.
struct MixingSetup {
  dem::SiloGeometry geometry;      ///< orifice centres and the width L = geometry.width()
  std::vector<double> band_edges;  ///< [d] n_o + 1 increasing edges from 0 to L; empty = n_o equal-width bands
  double box_width = 18.0;         ///< [d] l: box i spans [x_i - l/2, x_i + l/2] (clipped to [0, L])

  /// Throws InputError naming the field: a valid geometry with n_o >= 2,
  /// box_width > 0, band edges (when given) n_o + 1 strictly increasing from 0 to L.
  void validate() const;
  /// The band edges in use (equal-width when band_edges is empty).
  std::vector<double> edges() const;
};

/// Band edges at the midpoints between neighbouring orifices, the outer
/// bands reaching the walls: each band is centred on its orifice except
/// the outermost, which also take the wall strips.
std::vector<double> bands_between_orifices(const dem::SiloGeometry& geometry);

/// M = (1 - <phi>)/(1 - 1/n_o) for n_o = phi.size() >= 2.
double mixing_index(std::span<const double> phi);

/// phi_i when the colours are fully mixed with uniform density:
/// |box_i| (|band_i| / L) / |box_i ∩ band_i|; M of these is the fully mixed M.
std::vector<double> fully_mixed_phi(const MixingSetup& setup);

/// Moves tracers by one cycle.
class TracerStepper {
 public:
  virtual ~TracerStepper() = default;
  /// Advance every x by cycle `cycle` (0-based), keeping it in [0, width()].
  virtual void advance(std::span<double> x, std::size_t cycle, std::mt19937_64& rng) const = 0;
  virtual double width() const = 0;  ///< [d] L
};

/// Each tracer in cell j jumps to a cell drawn from column j of P (Walker
/// alias table: O(1) per draw). One 64-bit random number per tracer step:
/// high 32 bits pick the table slot and its threshold, low 32 bits the
/// uniform position within the new cell. Each cycle takes one draw from the
/// caller's mt19937_64 to seed a splitmix64 stream for its tracer steps (the
/// speed target needs ~1 ns per draw), so results are fixed by the seed.
/// Slot choice bias from the 32-bit split is at most m / 2^32 per slot.
class KernelStepper final : public TracerStepper {
 public:
  explicit KernelStepper(const TransferKernel& kernel);
  void advance(std::span<double> x, std::size_t cycle, std::mt19937_64& rng) const override;
  double width() const override { return width_; }

 private:
  int cells_ = 0;
  double width_ = 0.0, cell_width_ = 0.0;
  struct Column {
    std::uint32_t offset, size;  // slice of slots_
  };
  struct Slot {
    std::uint32_t threshold;  // keep `row` when the 32-bit fraction < threshold, else take `alias`
    std::int32_t row, alias;
  };
  std::vector<Column> columns_;
  std::vector<Slot> slots_;
};

/// x' = F(x) + sigma(x) xi, xi ~ N(0, 1) (or sigma = 0), then reflected into
/// [0, L] at the walls (x < 0 -> -x, x > L -> 2L - x; clamped if still out).
/// Reflection keeps tracers near a wall near it, as a wall does to grains.
class SmoothMapStepper final : public TracerStepper {
 public:
  SmoothMapStepper(TabulatedMap map, double width, bool with_spread = true);
  void advance(std::span<double> x, std::size_t cycle, std::mt19937_64& rng) const override;
  double width() const override { return width_; }

 private:
  TabulatedMap map_;
  double width_ = 0.0;
  bool with_spread_ = true;
};

/// Cycle n uses the stepper of state sequence[n].
class SwitchedStepper final : public TracerStepper {
 public:
  /// steppers[a] moves tracers in state states[a]; every value in `sequence`
  /// must be one of `states` (else InputError); all steppers share one width.
  SwitchedStepper(std::vector<std::uint32_t> states, std::vector<std::shared_ptr<const TracerStepper>> steppers,
                  std::vector<std::uint32_t> sequence);
  /// Throws InputError when cycle >= sequence length.
  void advance(std::span<double> x, std::size_t cycle, std::mt19937_64& rng) const override;
  double width() const override { return steppers_.front()->width(); }

 private:
  std::vector<std::shared_ptr<const TracerStepper>> steppers_;
  std::vector<int> sequence_;  // index into steppers_ per cycle
};

/// A SwitchedStepper over the learned state maps: state a moves tracers by
/// its smooth map (tabulated on [0, width] with `nodes` nodes) plus, when
/// with_spread, its Gaussian spread; cycle n uses state sequence[n].
SwitchedStepper make_state_stepper(const StateConditionedMaps& maps, double width,
                                   std::vector<std::uint32_t> sequence, bool with_spread = true, int nodes = 4097);

struct TracerOptions {
  std::size_t tracers = 100000;  ///< [-] number of tracers
  int cycles = 10;               ///< [-] cycles to iterate
  std::uint64_t seed = 1;        ///< [-] seeds std::mt19937_64: placement and every step

  /// Throws InputError: tracers in [n_o, 1e9], cycles in [0, 1e7].
  void validate() const;
};

struct MixingHistory {
  std::vector<double> M;                        ///< [-] M(n), n = 0..cycles; M(0) = 0
  std::vector<std::vector<double>> phi;         ///< [-] phi[n][i]
  std::vector<double> initial_box_amount;       ///< N_i(0): tracers (or, for concentrations, [d] of colour i)
  std::vector<std::size_t> in_domain;           ///< [-] tracers inside [0, L] after each cycle (tracers only)
  std::vector<double> final_positions;          ///< [d] tracer x after the last cycle (tracers only)
  std::vector<std::string> warnings;            ///< e.g. an orifice outside its own band

  /// Appends cycle n from the amount of each colour i in box i (the first
  /// call sets initial_box_amount; InputError when a box holds none of its colour then).
  void record(const std::vector<double>& box_amounts);
};

/// Iterates tracers with `stepper` (whose width must equal the silo width).
/// Throws InputError when a box holds no tracer of its colour at cycle 0.
MixingHistory iterate_tracers(const TracerStepper& stepper, const MixingSetup& setup, const TracerOptions& options);

/// Colour amounts on n equal cells of [0, width] (width must be the silo's):
/// amounts(j, c) = |cell j ∩ band c| [d], the colours uniform in their bands
/// at the start; box_weight(j, i) = |cell j ∩ box i| / |cell j|.
struct CellColours {
  Eigen::MatrixXd amounts, box_weight;
  std::vector<std::string> warnings;  ///< as MixingHistory::warnings
};
CellColours cell_colours(const MixingSetup& setup, int cells, double width);
/// The amount of colour i in box i, for amounts(j, c) on the grid's cells.
std::vector<double> own_colour_in_boxes(const CellColours& grid, const Eigen::MatrixXd& amounts);

/// The infinite-tracer limit for a kernel: per colour c the amount vector
/// m_c[j] = |cell j ∩ band c| evolves as m^{n+1} = P m^n; the amount of colour
/// i in box i is sum_j m_i[j] |cell j ∩ box i| / dx (uniform within a cell).
MixingHistory concentration_mixing(const TransferKernel& kernel, const MixingSetup& setup, int cycles);

}  // namespace jamix::mapping
