#include "jamix/study/analysis/mixing_curve.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <iterator>
#include <sstream>

#include "jamix/dem/errors.hpp"

namespace jamix::study {

namespace {
double number(const std::string& text, const std::string& path, std::size_t line) {
  try {
    std::size_t used = 0;
    const double v = std::stod(text, &used);
    if (used == text.size()) return v;
  } catch (const std::exception&) {
  }
  throw InputError(fmt::format("'{}' line {}: '{}' is not a number", path, line, text));
}
}  // namespace

MixingCurve read_mixing_csv(const std::string& path) {
  std::ifstream file(path);
  if (!file) throw InputError(fmt::format("cannot open '{}'", path));
  const std::string text((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  // A crash can cut the last line anywhere, even inside a number: a file that
  // does not end in a newline has its last line dropped.
  std::stringstream in(text);
  std::string line;
  std::getline(in, line);
  std::vector<std::string> cols;
  {
    std::stringstream h(line);
    for (std::string name; std::getline(h, name, ',');) cols.push_back(name);
  }
  if (cols.size() < 4 || cols[0] != "t" || cols[1] != "drop" || cols[2] != "M")
    throw InputError(fmt::format("'{}': header '{}' is not a mixing.csv's (t,drop,M,M_z<h>...)", path, line));
  MixingCurve c;
  for (std::size_t k = 3; k < cols.size(); ++k) {
    if (cols[k].rfind("M_z", 0) != 0)
      throw InputError(fmt::format("'{}': column '{}' is not M_z<height>", path, cols[k]));
    c.heights.push_back(number(cols[k].substr(3), path, 1));
  }
  c.M.resize(c.heights.size());
  std::vector<std::string> lines;
  for (; std::getline(in, line);) lines.push_back(line);
  if (!text.empty() && text.back() != '\n' && !lines.empty()) lines.pop_back();
  for (std::size_t row = 0; row < lines.size(); ++row) {
    if (lines[row].empty()) continue;
    std::stringstream r(lines[row]);
    std::vector<double> v;
    for (std::string x; std::getline(r, x, ',');) v.push_back(number(x, path, row + 2));
    if (v.size() != cols.size())
      throw InputError(fmt::format("'{}' line {}: {} fields, the header has {}", path, row + 2, v.size(), cols.size()));
    c.t.push_back(v[0]), c.drop.push_back(v[1]);
    for (std::size_t k = 0; k < c.heights.size(); ++k) c.M[k].push_back(v[3 + k]);
  }
  return c;
}

MixingWindow mixing_window(const MixingCurve& curve, std::size_t height_index, double from, double to, int blocks) {
  if (height_index >= curve.heights.size())
    throw InputError(fmt::format("mixing window: height index {} but the curve has {} heights", height_index,
                                 curve.heights.size()));
  if (blocks < 2) throw InputError(fmt::format("mixing window: {} blocks: need at least 2 for an error", blocks));
  MixingWindow w;
  w.from = from;
  w.to = curve.drop.empty() ? to : std::min(to, curve.drop.back());
  std::vector<double> m;
  for (std::size_t i = 0; i < curve.drop.size(); ++i)
    if (curve.drop[i] >= from && curve.drop[i] <= to) m.push_back(curve.M[height_index][i]);
  w.rows = static_cast<int>(m.size());
  if (w.rows < 2 * blocks)
    throw InputError(fmt::format("mixing window [{}, {}] d of drop holds {} rows: need at least {} for {} blocks", from,
                                 w.to, w.rows, 2 * blocks, blocks));
  // Equal blocks of n rows; the last rows beyond blocks x n are left out (w.rows counts those used).
  const std::size_t n = m.size() / static_cast<std::size_t>(blocks);
  w.rows = static_cast<int>(n) * blocks;
  std::vector<double> means(static_cast<std::size_t>(blocks), 0.0);
  for (int b = 0; b < blocks; ++b) {
    for (std::size_t i = 0; i < n; ++i) means[b] += m[b * n + i];
    means[b] /= static_cast<double>(n);
  }
  double mu = 0.0;
  for (double x : means) mu += x;
  mu /= blocks;
  double ss = 0.0;
  for (double x : means) ss += (x - mu) * (x - mu);
  w.mean = mu;
  w.error = std::sqrt(ss / (blocks - 1)) / std::sqrt(static_cast<double>(blocks));
  return w;
}

}  // namespace jamix::study
