#pragma once
// The paper's mixing meter (Methodology).
//
// Boxes of height h = 4 d and width l = 18 d, spanning the full thickness in
// y, are centred at a height z above the floor and horizontally over each
// orifice centre x_k = edge + (k - 1) spacing. Colour i (0-based) is the band
// centred over orifice i + 1, so box i's "own colour" is i. With
//   phi_i = N_i(t) / N_i(0),  N_i = mobile grains of colour i inside box i,
//   <phi> = sum_i phi_i / n_o,  M = (1 - <phi>) / (1 - 1/n_o),
// M = 0 when every box holds as many grains of its own colour as at the start
// and M = 1 when each holds the share a uniform mixture would give (<phi> =
// 1/n_o, exactly so when the colours are equally abundant and each box starts
// with its own colour only).
//
// Notes that follow from the definition, not choices of ours:
// - With l = 18 d > w = 15 d neighbouring boxes overlap by 3 d. A grain in an
//   overlap counts for whichever of the two boxes has its colour, so at the
//   start a box also contains 1.5 d of its neighbour's band, and a perfect
//   mixture gives M a little below 1 (0.966 for the controlled scene).
// - phi_i can exceed 1 (more of a box's own colour drifts in than out), so M
//   can be slightly negative.
// Grain membership: centre in x in [x_k - l/2, x_k + l/2) and z in
// [z - h/2, z + h/2) (half-open, so a grain on a shared face counts once);
// y is not tested (full thickness). Only mobile grains count.
#include <cstdint>
#include <span>
#include <vector>

#include "jamix/dem/silo_geometry.hpp"
#include "jamix/dem/snapshot.hpp"
#include "jamix/dem/vec3.hpp"

namespace jamix::study {

struct MixingMeterDef {
  std::vector<double> heights = {4.0};  ///< [d] box centres above the floor (paper: 4; also 6, 8, 30, 110)
  double box_height = 4.0;              ///< [d] h, vertical size of each box
  double box_width = 18.0;              ///< [d] l, horizontal size of each box

  /// Throws InputError naming the field, its value and the allowed range.
  void validate() const;
};

/// One measuring box.
struct MixingBox {
  int orifice = 1;     ///< [-] orifice k (1-based) the box is centred over; its own colour is k - 1
  double height = 0;   ///< [d] z of the box centre
  double x_min = 0;    ///< [d] x range [x_min, x_max)
  double x_max = 0;
  double z_min = 0;    ///< [d] z range [z_min, z_max)
  double z_max = 0;
  bool contains(const Vec3& p) const { return p.x() >= x_min && p.x() < x_max && p.z() >= z_min && p.z() < z_max; }
};

/// All boxes, height-major: boxes[h * n_o + (k - 1)] is over orifice k at heights[h].
/// Validates def; throws InputError for fewer than 2 orifices (M divides by 1 - 1/n_o).
std::vector<MixingBox> mixing_boxes(const MixingMeterDef& def, const dem::SiloGeometry& geometry);

/// M = (1 - <phi>) / (1 - 1/n_o). Throws InputError for orifices < 2.
double mixing_index(double mean_phi, int orifices);

/// Everything one measurement computes.
struct MixingMeasurement {
  std::vector<double> M;                 ///< [-] per height, in def.heights order
  std::vector<std::vector<double>> phi;  ///< [-] phi[h][i] = N_i(t) / N_i(0)
  std::vector<std::vector<int>> count;   ///< [-] count[h][i] = N_i(t)
};

/// Records N_i(0) for every box from the initial grains, then measures M at
/// later instants. Grains may come and go between instants (single-pass feed,
/// re-insertion): only counts matter, not identities.
class MixingMeter {
 public:
  /// `position`, `color` and (if not empty) `mobile` describe the same grains
  /// in the same order; an empty `mobile` means every grain is mobile, else a
  /// grain counts when mobile[j] != 0. Colours outside 0..n_o-1 (e.g. -1,
  /// uncoloured) never count. Throws InputError for mismatched sizes, a bad
  /// def or geometry, or a box with N_i(0) = 0 (naming the orifice and height).
  MixingMeter(MixingMeterDef def, const dem::SiloGeometry& geometry, std::span<const Vec3> position,
              std::span<const int> color, std::span<const std::uint8_t> mobile = {});
  /// From a snapshot: needs its colour column; frozen (type 2) grains never count.
  MixingMeter(MixingMeterDef def, const dem::SiloGeometry& geometry, const dem::Snapshot& initial);

  /// M per height (def().heights order).
  std::vector<double> measure(std::span<const Vec3> position, std::span<const int> color,
                              std::span<const std::uint8_t> mobile = {}) const;
  std::vector<double> measure(const dem::Snapshot& snap) const;
  /// M with phi_i and N_i(t) per box.
  MixingMeasurement measure_detail(std::span<const Vec3> position, std::span<const int> color,
                                   std::span<const std::uint8_t> mobile = {}) const;
  MixingMeasurement measure_detail(const dem::Snapshot& snap) const;

  const MixingMeterDef& def() const { return def_; }
  int orifices() const { return orifices_; }
  /// Height-major, as mixing_boxes.
  const std::vector<MixingBox>& boxes() const { return boxes_; }
  /// N_i(0): initial_counts()[h][i].
  const std::vector<std::vector<int>>& initial_counts() const { return initial_; }

 private:
  std::vector<std::vector<int>> count(std::span<const Vec3> position, std::span<const int> color,
                                      std::span<const std::uint8_t> mobile) const;

  MixingMeterDef def_;
  int orifices_ = 0;
  std::vector<MixingBox> boxes_;
  std::vector<std::vector<int>> initial_;
};

}  // namespace jamix::study
