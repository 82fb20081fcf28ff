#include "jamix/study/analysis/flow_field.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <unordered_map>

#include "jamix/dem/errors.hpp"

namespace jamix::study {

namespace {
void require_positive(double v, const char* name) {
  if (!(v > 0.0) || !std::isfinite(v))
    throw InputError(fmt::format("flow-field: {} = {}; need a finite number > 0", name, v));
}
}  // namespace

FlowField flow_field(const dem::Snapshot& a, const dem::Snapshot& b, const FlowFieldDef& def) {
  require_positive(def.cell, "cell");
  require_positive(def.max_rise, "max_rise");
  require_positive(def.stagnant_fraction, "stagnant_fraction");
  const double dt = b.time - a.time;
  if (!(dt > 0.0))
    throw InputError(fmt::format("flow-field: the second dump (t = {} tau) is not later than the first (t = {} tau)",
                                 b.time, a.time));
  std::unordered_map<std::int64_t, std::size_t> in_b;
  in_b.reserve(b.size());
  for (std::size_t j = 0; j < b.size(); ++j)
    if (!b.is_frozen(j)) in_b.emplace(b.id[j], j);

  struct Move {
    double x, z, v_x, v_z;  // midpoint [d], velocity [d/tau]
  };
  std::vector<Move> moves;
  FlowField f;
  f.t_from = a.time;
  f.t_to = b.time;
  f.cell = def.cell;
  double x_lo = std::numeric_limits<double>::infinity(), x_hi = -x_lo, z_lo = x_lo, z_hi = -x_lo;
  double sum_v_z = 0.0;
  for (std::size_t i = 0; i < a.size(); ++i) {
    if (a.is_frozen(i)) continue;
    const auto it = in_b.find(a.id[i]);
    if (it == in_b.end()) {  // it left through an orifice (single pass: its replacement has a new id)
      ++f.not_followed;
      continue;
    }
    const Vec3 &p = a.position[i], &q = b.position[it->second];
    for (int k = 0; k < 3; ++k)
      if (!std::isfinite(p[k]) || !std::isfinite(q[k]))
        throw InputError(fmt::format("flow-field: grain {} has a position that is not a finite number", a.id[i]));
    if (q[2] - p[2] > def.max_rise) {  // put back at the surface between the dumps (multipass)
      ++f.not_followed;
      continue;
    }
    const Move m{0.5 * (p[0] + q[0]), 0.5 * (p[2] + q[2]), (q[0] - p[0]) / dt, (q[2] - p[2]) / dt};
    moves.push_back(m);
    sum_v_z += m.v_z;
    x_lo = std::min(x_lo, m.x), x_hi = std::max(x_hi, m.x);
    z_lo = std::min(z_lo, m.z), z_hi = std::max(z_hi, m.z);
  }
  if (moves.empty())
    throw InputError(fmt::format("flow-field: no mobile grain is in both dumps (t = {} and {} tau)", a.time, b.time));
  f.followed = moves.size();
  f.mean_v_z = sum_v_z / static_cast<double>(moves.size());
  // Speeds are judged against the mean downward speed: a silo that did not drain between the dumps (all
  // jammed, say) has none, and every ratio would be noise.
  if (!(-f.mean_v_z * dt >= kLeastMeanDrop))
    throw InputError(fmt::format("flow-field: the grains followed dropped {:.3g} d on average between t = {} and {} "
                                 "tau; need a downward flow of at least {} d to measure the field against",
                                 -f.mean_v_z * dt, a.time, b.time, kLeastMeanDrop));
  // Cell edges at whole multiples of the cell from x = 0 and z = 0 (a side wall's inner face and
  // the floor), so that cells line up with the silo, not with wherever the first grain happened to be.
  f.x_lo = std::floor(x_lo / def.cell) * def.cell;
  f.z_lo = std::floor(z_lo / def.cell) * def.cell;
  f.nx = std::max(1, static_cast<int>(std::floor((x_hi - f.x_lo) / def.cell)) + 1);
  f.nz = std::max(1, static_cast<int>(std::floor((z_hi - f.z_lo) / def.cell)) + 1);
  f.cells.assign(static_cast<std::size_t>(f.nx) * f.nz, FlowCell{});
  std::vector<double> sum_sq(f.cells.size(), 0.0);
  for (int iz = 0; iz < f.nz; ++iz)
    for (int ix = 0; ix < f.nx; ++ix) {
      FlowCell& c = f.cells[static_cast<std::size_t>(iz) * f.nx + ix];
      c.x_lo = f.x_lo + ix * def.cell;
      c.z_lo = f.z_lo + iz * def.cell;
    }
  for (const Move& m : moves) {
    const int ix = std::clamp(static_cast<int>(std::floor((m.x - f.x_lo) / def.cell)), 0, f.nx - 1);
    const int iz = std::clamp(static_cast<int>(std::floor((m.z - f.z_lo) / def.cell)), 0, f.nz - 1);
    const std::size_t k = static_cast<std::size_t>(iz) * f.nx + ix;
    FlowCell& c = f.cells[k];
    ++c.grains;
    c.v_x += m.v_x;
    c.v_z += m.v_z;
    sum_sq[k] += m.v_z * m.v_z;
  }
  for (std::size_t k = 0; k < f.cells.size(); ++k) {
    FlowCell& c = f.cells[k];
    if (c.grains == 0) continue;
    const double n = static_cast<double>(c.grains);
    c.v_x /= n;
    c.v_z /= n;
    if (c.grains >= 2) {
      const double var = std::max(0.0, (sum_sq[k] - n * c.v_z * c.v_z) / (n - 1.0));
      c.v_z_err = std::sqrt(var / n);
    }
  }
  return f;
}

StagnantSummary stagnant_summary(const FlowField& f, const FlowFieldDef& def) {
  require_positive(def.stagnant_fraction, "stagnant_fraction");
  StagnantSummary s;
  s.speed_threshold = def.stagnant_fraction * std::fabs(f.mean_v_z);
  const auto counted = [&](const FlowCell& c) { return c.grains >= def.min_grains; };
  const auto stagnant = [&](const FlowCell& c) { return counted(c) && std::hypot(c.v_x, c.v_z) < s.speed_threshold; };
  for (const FlowCell& c : f.cells)
    if (counted(c)) {
      ++s.cells;
      if (stagnant(c)) ++s.stagnant;
    }
  // Next to each wall: the first column of cells from that side that holds any counted cell
  // (the wall's own frozen grains are not followed, so the grid's edge column may be empty).
  for (int side = 0; side < 2; ++side) {
    for (int step = 0; step < f.nx; ++step) {
      const int ix = side == 0 ? step : f.nx - 1 - step;
      bool any = false;
      for (int iz = 0; iz < f.nz && !any; ++iz) any = counted(f.at(ix, iz));
      if (!any) continue;
      int iz = 0;
      while (iz < f.nz && !counted(f.at(ix, iz))) ++iz;  // below the lowest grains (a floor of frozen grains)
      const int first = iz;
      while (iz < f.nz && stagnant(f.at(ix, iz))) ++iz;
      s.wall_stagnant_height[side] = iz > first ? f.at(ix, iz - 1).z_lo + f.cell : 0.0;
      s.wall_column_x[side][0] = f.x_lo + ix * f.cell;
      s.wall_column_x[side][1] = f.x_lo + (ix + 1) * f.cell;
      break;
    }
  }
  return s;
}

}  // namespace jamix::study
