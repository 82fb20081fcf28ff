#pragma once
// Test helpers: a multi-frame reader for the LAMMPS custom dumps in
// tests/data/golden, and the comparison used against them.
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include "jamix/dem/vec3.hpp"

namespace jamix::test {

/// One dump frame: every column by name, rows sorted as in the file.
struct DumpFrame {
  long step = 0;
  std::map<std::string, std::vector<double>> column;
  std::size_t rows() const { return column.empty() ? 0 : column.begin()->second.size(); }
  Vec3 vec(const std::string& a, const std::string& b, const std::string& c, std::size_t row) const {
    return {column.at(a)[row], column.at(b)[row], column.at(c)[row]};
  }
};

inline std::vector<DumpFrame> read_dump_frames(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot open " + path);
  std::vector<DumpFrame> frames;
  std::string line;
  std::size_t natoms = 0;
  while (std::getline(in, line)) {
    if (line.rfind("ITEM: TIMESTEP", 0) == 0) {
      frames.emplace_back();
      std::getline(in, line);
      frames.back().step = std::stol(line);
    } else if (line.rfind("ITEM: NUMBER OF ATOMS", 0) == 0) {
      std::getline(in, line);
      natoms = std::stoul(line);
    } else if (line.rfind("ITEM: ATOMS", 0) == 0) {
      std::istringstream h(line.substr(11));
      std::vector<std::string> names;
      for (std::string n; h >> n;) names.push_back(n);
      for (std::size_t r = 0; r < natoms; ++r) {
        std::getline(in, line);
        std::istringstream row(line);
        for (const auto& n : names) {
          double v;
          row >> v;
          frames.back().column[n].push_back(v);
        }
      }
    }
  }
  return frames;
}

/// Worst relative difference between two lists of vectors. Each vector's error
/// is |a - b| / max(|b|, floor), where floor = floor_fraction x rms |b| keeps
/// near-zero vectors (a grain with almost no force) from dominating.
inline double worst_relative_error(const std::vector<Vec3>& ours, const std::vector<Vec3>& reference,
                                   double floor_fraction = 1e-3) {
  if (ours.size() != reference.size()) return INFINITY;
  double sum_sq = 0.0;
  for (const Vec3& b : reference) sum_sq += b.squaredNorm();
  const double floor = floor_fraction * std::sqrt(sum_sq / std::max<std::size_t>(1, reference.size()));
  double worst = 0.0;
  for (std::size_t i = 0; i < ours.size(); ++i) {
    const double scale = std::max(reference[i].norm(), floor);
    const double err = scale > 0.0 ? (ours[i] - reference[i]).norm() / scale : (ours[i] - reference[i]).norm();
    if (!(err <= worst)) worst = err;  // NaN propagates as a failure
  }
  return worst;
}

}  // namespace jamix::test
