#pragma once
// The mean velocity field of a silo between two dumps of one run, on a grid of
// the x-z plane: where the grains flow, and where they hardly move. It puts a
// number on what a picture shows: the paper reports "particles flowing within
// all regions of the silo ... eliminating the presence of any stagnant
// regions", and jamix's 160 d column shows slow strips along the walls
// (docs/reproduction.md). An analyzer: it only reads snapshots.
//
// Each grain present (same id, mobile) in both dumps is followed: its velocity
// is its displacement over the time between the dumps, and it is counted in the
// cell holding the midpoint of its two positions (an Eulerian average of the
// Lagrangian moves, exact for a steady field that varies slowly over one move).
// A grain that rose by more than FlowFieldDef::max_rise was put back at the
// surface between the dumps (a multipass silo) and is not followed.
#include <cstddef>
#include <string>
#include <vector>

#include "jamix/dem/snapshot.hpp"

namespace jamix::study {

struct FlowFieldDef {
  double cell = 3.0;         ///< [d] side of the square cells in x and z
  double max_rise = 1.0;     ///< [d] a grain that rose more than this was re-inserted: not followed
  std::size_t min_grains = 5;  ///< [-] cells with fewer followed grains have no value (above the surface, say)
  /// [-] a cell is stagnant when its speed |v| is below this fraction of the
  /// mean downward speed of all followed grains.
  double stagnant_fraction = 0.1;
};

struct FlowCell {
  double x_lo = 0, z_lo = 0;  ///< [d] lower corner; the cell is FlowField::cell wide and high
  std::size_t grains = 0;     ///< [-] followed grains whose midpoint lies in the cell
  double v_x = 0, v_z = 0;    ///< [d/tau] their mean velocity (0 when grains == 0)
  double v_z_err = 0;         ///< [d/tau] standard error of v_z over the cell's grains (0 below 2 grains)
  bool has_value() const { return grains > 0; }
};

struct FlowField {
  double t_from = 0, t_to = 0;  ///< [tau] times of the two dumps
  double cell = 0;              ///< [d]
  double x_lo = 0, z_lo = 0;    ///< [d] lower corner of cell (0, 0): whole multiples of `cell`
  int nx = 0, nz = 0;           ///< cells along x and z
  std::vector<FlowCell> cells;  ///< nx * nz, row by row from the bottom: cells[iz * nx + ix]
  std::size_t followed = 0;     ///< [-] mobile grains in both dumps, not re-inserted
  std::size_t not_followed = 0; ///< [-] mobile grains of the first dump that left or were re-inserted
  double mean_v_z = 0;          ///< [d/tau] mean v_z of the followed grains (< 0: downward)

  const FlowCell& at(int ix, int iz) const { return cells[static_cast<std::size_t>(iz) * nx + ix]; }
};

/// [d] The least mean drop of the followed grains between the two dumps that flow_field accepts.
inline constexpr double kLeastMeanDrop = 1e-3;

/// The field between dumps `a` and `b` (b later). Throws InputError when b is
/// not later than a, a cell size or threshold is not positive and finite, a
/// position is not finite, no grain can be followed, or the followed grains
/// dropped less than kLeastMeanDrop on average (nothing to measure against).
/// In a multipass run a grain that left, was put back and sank below its
/// first position within the window is followed with a wrong move: keep the
/// window shorter than a grain's pass.
FlowField flow_field(const dem::Snapshot& a, const dem::Snapshot& b, const FlowFieldDef& def = {});

/// What the field says about stagnant material.
struct StagnantSummary {
  std::size_t cells = 0;           ///< [-] cells with at least min_grains followed grains (the packing)
  std::size_t stagnant = 0;        ///< [-] of those, the stagnant ones
  /// [d] per side (0: the low-x wall, 1: the high-x wall): the height z of
  /// the top of the stagnant cells that rise from the lowest counted cell of
  /// the column of cells next to that wall, up to the first cell that flows
  /// or holds fewer than min_grains (0 when the lowest one flows).
  double wall_stagnant_height[2] = {0, 0};
  /// [d] the x range of the column of cells each height was measured in: the
  /// grid is aligned to x = 0, so where the silo's width is not a whole number
  /// of cells the high-x column is a part cell, or the one before it.
  double wall_column_x[2][2] = {{0, 0}, {0, 0}};
  double speed_threshold = 0;      ///< [d/tau] the stagnant_fraction x |mean_v_z| a stagnant cell is below
};
StagnantSummary stagnant_summary(const FlowField& field, const FlowFieldDef& def = {});

}  // namespace jamix::study
