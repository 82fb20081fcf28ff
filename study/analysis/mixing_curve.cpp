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

// The rows of a record file with a header: a cut last line (no newline) dropped, every field a number.
struct CsvTable {
  std::vector<std::string> columns;
  std::vector<std::vector<double>> rows;
};
CsvTable read_numeric_csv(const std::string& path) {
  std::ifstream file(path);
  if (!file) throw InputError(fmt::format("cannot open '{}'", path));
  const std::string text((std::istreambuf_iterator<char>(file)), std::istreambuf_iterator<char>());
  std::stringstream in(text);
  CsvTable table;
  std::string line;
  std::getline(in, line);
  {
    std::stringstream h(line);
    for (std::string name; std::getline(h, name, ',');) table.columns.push_back(name);
  }
  std::vector<std::string> lines;
  for (; std::getline(in, line);) lines.push_back(line);
  if (!text.empty() && text.back() != '\n' && !lines.empty()) lines.pop_back();
  for (std::size_t row = 0; row < lines.size(); ++row) {
    if (lines[row].empty()) continue;
    std::stringstream r(lines[row]);
    std::vector<double> v;
    for (std::string x; std::getline(r, x, ',');) v.push_back(number(x, path, row + 2));
    if (v.size() != table.columns.size())
      throw InputError(fmt::format("'{}' line {}: {} fields, the header has {}", path, row + 2, v.size(),
                                   table.columns.size()));
    table.rows.push_back(std::move(v));
  }
  return table;
}
}  // namespace

std::string mixing_csv_header(const std::vector<double>& heights) {
  std::string header = "t,drop,M";
  for (double h : heights) header += fmt::format(",M_z{:g}", h);
  return header + "\n";
}

std::string mixing_csv_row(double t, double drop, const std::vector<double>& M) {
  std::string row = fmt::format("{:.8g},{:.8g},{:.8g}", t, drop, M.at(0));
  for (double v : M) row += fmt::format(",{:.8g}", v);
  return row + "\n";
}

MixingCurve read_mixing_csv(const std::string& path) {
  const CsvTable table = read_numeric_csv(path);
  const auto& cols = table.columns;
  if (cols.size() < 4 || cols[0] != "t" || cols[1] != "drop" || cols[2] != "M") {
    std::string header;
    for (const auto& name : cols) header += (header.empty() ? "" : ",") + name;
    throw InputError(fmt::format("'{}': header '{}' is not a mixing.csv's (t,drop,M,M_z<h>...)", path, header));
  }
  MixingCurve c;
  for (std::size_t k = 3; k < cols.size(); ++k) {
    if (cols[k].rfind("M_z", 0) != 0)
      throw InputError(fmt::format("'{}': column '{}' is not M_z<height>", path, cols[k]));
    c.heights.push_back(number(cols[k].substr(3), path, 1));
  }
  c.M.resize(c.heights.size());
  for (const auto& v : table.rows) {
    c.t.push_back(v[0]), c.drop.push_back(v[1]);
    for (std::size_t k = 0; k < c.heights.size(); ++k) c.M[k].push_back(v[3 + k]);
  }
  return c;
}

MixingBoxes read_mixing_boxes_csv(const std::string& path) {
  const CsvTable table = read_numeric_csv(path);
  const auto& cols = table.columns;
  if (cols.size() < 3 || cols[0] != "t" || cols[1] != "drop")
    throw InputError(fmt::format("'{}': the header does not start 't,drop,phi_z<h>_o<k>': not a mixing_boxes.csv", path));
  MixingBoxes b;
  // phi_z<h>_o<k>: a new height starts at k = 1; within a height k counts up from 1.
  int k_expected = 1;
  for (std::size_t c = 2; c < cols.size(); ++c) {
    const std::size_t o = cols[c].rfind("_o");
    if (cols[c].rfind("phi_z", 0) != 0 || o == std::string::npos)
      throw InputError(fmt::format("'{}': column '{}' is not phi_z<height>_o<orifice>", path, cols[c]));
    const double h = number(cols[c].substr(5, o - 5), path, 1);
    const int k = static_cast<int>(number(cols[c].substr(o + 2), path, 1));
    if (k == 1 && c > 2) {
      if (b.orifices == 0) b.orifices = k_expected - 1;
      if (k_expected - 1 != b.orifices)
        throw InputError(fmt::format("'{}': column '{}': each height must have the same boxes", path, cols[c]));
      k_expected = 1;
    }
    if (k != k_expected)
      throw InputError(fmt::format("'{}': column '{}': expected orifice {} next", path, cols[c], k_expected));
    if (k == 1) b.heights.push_back(h);
    else if (h != b.heights.back())
      throw InputError(fmt::format("'{}': column '{}': the boxes of z = {:g} d are not all together", path, cols[c],
                                   b.heights.back()));
    ++k_expected;
  }
  if (b.orifices == 0) b.orifices = k_expected - 1;
  if (k_expected - 1 != b.orifices)
    throw InputError(fmt::format("'{}': the last height has {} boxes, the others {}", path, k_expected - 1, b.orifices));
  b.phi.assign(b.heights.size(), std::vector<std::vector<double>>(static_cast<std::size_t>(b.orifices)));
  for (const auto& v : table.rows) {
    b.t.push_back(v[0]), b.drop.push_back(v[1]);
    for (std::size_t h = 0; h < b.heights.size(); ++h)
      for (int k = 0; k < b.orifices; ++k)
        b.phi[h][static_cast<std::size_t>(k)].push_back(v[2 + h * static_cast<std::size_t>(b.orifices) + k]);
  }
  return b;
}

MixingCurve box_curve(const MixingBoxes& boxes, int orifice) {
  if (orifice < 1 || orifice > boxes.orifices)
    throw InputError(fmt::format("box curve: orifice {} but the file has boxes over orifices 1 to {}", orifice,
                                 boxes.orifices));
  MixingCurve c;
  c.t = boxes.t, c.drop = boxes.drop, c.heights = boxes.heights;
  for (const auto& at_height : boxes.phi) c.M.push_back(at_height[static_cast<std::size_t>(orifice - 1)]);
  return c;
}

namespace {
// The rows of a window of drop [from, to] at one height: M, and their drop [d]. `what` names the caller in errors.
struct WindowRows {
  std::vector<double> M, drop;
};
WindowRows window_rows(const MixingCurve& curve, std::size_t height_index, double from, double to, const char* what) {
  if (height_index >= curve.heights.size())
    throw InputError(fmt::format("{}: height index {} but the curve has {} heights", what, height_index,
                                 curve.heights.size()));
  WindowRows r;
  for (std::size_t i = 0; i < curve.drop.size(); ++i)
    if (curve.drop[i] >= from && curve.drop[i] <= to) r.M.push_back(curve.M[height_index][i]), r.drop.push_back(curve.drop[i]);
  return r;
}
}  // namespace

MixingWindow mixing_window(const MixingCurve& curve, std::size_t height_index, double from, double to, int blocks) {
  std::vector<double> m = window_rows(curve, height_index, from, to, "mixing window").M;
  if (blocks < 2) throw InputError(fmt::format("mixing window: {} blocks: need at least 2 for an error", blocks));
  MixingWindow w;
  w.from = from;
  w.to = curve.drop.empty() ? to : std::min(to, curve.drop.back());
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

MixingCorrelation window_correlation(const MixingCurve& curve, std::size_t height_index, double from, double to) {
  const WindowRows rows = window_rows(curve, height_index, from, to, "window correlation");
  const std::vector<double>& m = rows.M;
  const std::vector<double>& at = rows.drop;
  if (m.size() < 8)
    throw InputError(fmt::format("window correlation: [{}, {}] d of drop holds {} rows: need at least 8", from, to,
                                 m.size()));
  const Autocorrelation a = integrated_autocorrelation(m);
  double mean = 0.0, var = 0.0;
  for (double x : m) mean += x;
  mean /= static_cast<double>(m.size());
  for (double x : m) var += (x - mean) * (x - mean);
  var /= static_cast<double>(m.size() - 1);
  MixingCorrelation c;
  c.correlation = a.tau * (at.back() - at.front()) / static_cast<double>(m.size() - 1);  // rows x [d per row]
  c.error = std::sqrt(var * 2.0 * a.tau / static_cast<double>(m.size()));
  c.converged = a.converged;
  c.rows = static_cast<int>(m.size());
  return c;
}

Autocorrelation integrated_autocorrelation(const std::vector<double>& x, double c) {
  const std::size_t n = x.size();
  if (n < 8) throw InputError(fmt::format("autocorrelation: {} values: need at least 8", n));
  double mean = 0.0;
  for (double v : x) mean += v;
  mean /= static_cast<double>(n);
  // C(k) = 1/N sum (x_i - mean)(x_{i+k} - mean): the biased estimate, whose sum over k is better behaved.
  auto cov = [&](std::size_t k) {
    double s = 0.0;
    for (std::size_t i = 0; i + k < n; ++i) s += (x[i] - mean) * (x[i + k] - mean);
    return s / static_cast<double>(n);
  };
  const double c0 = cov(0);
  Autocorrelation a;
  // A constant series (up to the rounding of its mean): nothing to correlate.
  if (!(c0 > 1e-24 * (mean * mean + 1e-300))) {
    a.converged = true;
    return a;
  }
  const std::size_t w_max = n / 4;
  double tau = 0.5;
  for (std::size_t w = 1; w <= w_max; ++w) {
    tau += cov(w) / c0;
    a.window = static_cast<int>(w);
    if (static_cast<double>(w) >= c * tau) {
      a.converged = true;
      break;
    }
  }
  a.tau = std::max(tau, 0.5);  // a negative sum (anticorrelated noise) is not a reason to shrink the error below iid
  return a;
}

}  // namespace jamix::study
