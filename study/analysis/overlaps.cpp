#include "jamix/study/analysis/overlaps.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <nlohmann/json.hpp>
#include <ostream>
#include <unordered_map>

#include "jamix/dem/errors.hpp"

namespace jamix::study {

OverlapStats floor_overlaps(const dem::Snapshot& snap, double layer) {
  if (!(layer > 0.0) || !std::isfinite(layer))
    throw InputError(fmt::format("overlaps: layer = {} d; need a finite height > 0 above the floor", layer));
  OverlapStats st;
  st.layer = layer;
  // The layer's grains and those just above it that can touch them.
  double r_max = 0.0;
  for (double r : snap.radius) r_max = std::max(r_max, r);
  std::vector<std::size_t> in;
  for (std::size_t i = 0; i < snap.id.size(); ++i)
    if (snap.position[i][2] < layer + 2.0 * r_max) in.push_back(i);
  const double cell = std::max(2.0 * r_max, 1e-6);
  std::array<double, 3> period{0.0, 0.0, 0.0};
  for (int a = 0; a < 3; ++a)
    if (snap.periodic[a]) {
      period[a] = snap.box_hi[a] - snap.box_lo[a];
      if (period[a] < 2.0 * cell)
        throw InputError(fmt::format("overlaps: periodic axis {} is {} d long; need at least two largest diameters "
                                     "({} d) to find each pair once",
                                     "xyz"[a], period[a], 2.0 * cell));
    }
  // Cells on a grid over the box; a periodic axis wraps its cell index.
  std::array<int, 3> n{};
  for (int a = 0; a < 3; ++a)
    n[a] = std::max(1, static_cast<int>(std::floor((snap.box_hi[a] - snap.box_lo[a]) / cell)));
  auto cell_of = [&](const Vec3& p, int a) {
    const double extent = snap.box_hi[a] - snap.box_lo[a];
    if (!(extent > 0.0)) return 0;  // a flat axis (2D: y)
    const int c = static_cast<int>(std::floor((p[a] - snap.box_lo[a]) / extent * n[a]));
    return snap.periodic[a] ? ((c % n[a]) + n[a]) % n[a] : std::clamp(c, 0, n[a] - 1);
  };
  auto key = [&](int cx, int cy, int cz) { return (static_cast<long>(cz) * n[1] + cy) * n[0] + cx; };
  std::unordered_map<long, std::vector<std::size_t>> cells;
  for (std::size_t i : in) cells[key(cell_of(snap.position[i], 0), cell_of(snap.position[i], 1), cell_of(snap.position[i], 2))].push_back(i);
  std::vector<double> overlaps;
  for (std::size_t i : in) {
    if (snap.position[i][2] < layer) ++st.grains;
    // The distinct neighbour cells along each axis (a periodic axis of two cells has only two).
    std::array<std::vector<int>, 3> near;
    for (int a = 0; a < 3; ++a) {
      const int c = cell_of(snap.position[i], a);
      for (int d = -1; d <= 1; ++d) {
        int v = c + d;
        if (snap.periodic[a]) v = ((v % n[a]) + n[a]) % n[a];
        else if (v < 0 || v >= n[a]) continue;
        if (std::find(near[a].begin(), near[a].end(), v) == near[a].end()) near[a].push_back(v);
      }
    }
    for (int cz : near[2])
      for (int cy : near[1])
        for (int cx : near[0]) {
          const int cc[3] = {cx, cy, cz};
          const auto it = cells.find(key(cc[0], cc[1], cc[2]));
          if (it == cells.end()) continue;
          for (std::size_t j : it->second) {
            if (j <= i) continue;
            if (!(snap.position[i][2] < layer || snap.position[j][2] < layer)) continue;
            if (snap.type[i] != 1 && snap.type[j] != 1) continue;  // frozen against frozen: no force between them
            double d2 = 0.0;
            for (int a = 0; a < 3; ++a) {
              double d = snap.position[j][a] - snap.position[i][a];
              if (snap.periodic[a]) d -= period[a] * std::round(d / period[a]);
              d2 += d * d;
            }
            const double delta = snap.radius[i] + snap.radius[j] - std::sqrt(d2);
            if (delta > 0.0) overlaps.push_back(delta);
          }
        }
  }
  st.contacts = overlaps.size();
  if (!overlaps.empty()) {
    std::sort(overlaps.begin(), overlaps.end());
    st.max = overlaps.back();
    double sum = 0.0;
    for (double o : overlaps) sum += o;
    st.mean = sum / static_cast<double>(overlaps.size());
    st.p99 = overlaps[static_cast<std::size_t>(std::floor(0.99 * static_cast<double>(overlaps.size() - 1)))];
  }
  return st;
}

int overlaps_command(const std::string& dump, double layer, std::ostream& out) {
  const OverlapStats s = floor_overlaps(dem::read_lammps_dump_file(dump), layer);
  const nlohmann::json j = {{"dump", dump},         {"layer", s.layer}, {"grains", s.grains}, {"contacts", s.contacts},
                            {"max", s.max},         {"mean", s.mean},   {"p99", s.p99},
                            {"notes", "overlaps r_i + r_j - distance [d] of pairs with a grain below `layer` d above "
                                      "the floor, frozen grains included, periodic axes wrapped"}};
  out << j.dump(2) << "\n";
  return 0;
}

}  // namespace jamix::study
