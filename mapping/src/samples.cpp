#include "jamix/mapping/samples.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <map>
#include <charconv>
#include <cmath>
#include <fstream>
#include <istream>
#include <numeric>

#include "jamix/dem/errors.hpp"

namespace jamix::mapping {

void PassRecord::validate() const {
  auto finite = [&](double v, const char* name) {
    if (!std::isfinite(v))
      throw InputError(fmt::format("pass of grain {}: {} = {} is not a finite number", id, name, v));
  };
  finite(x_entry, "x_entry");
  finite(x_exit, "x_exit");
  finite(t_entry, "t_entry");
  finite(t_exit, "t_exit");
  if (t_exit < t_entry)
    throw InputError(fmt::format("pass of grain {}: t_exit = {} tau is before t_entry = {} tau; need t_exit >= t_entry",
                                 id, t_exit, t_entry));
}

std::vector<MapSample> samples_from_passes(std::span<const PassRecord> passes) {
  std::vector<std::size_t> order(passes.size());
  std::iota(order.begin(), order.end(), std::size_t{0});
  for (const auto& p : passes) p.validate();
  std::stable_sort(order.begin(), order.end(), [&](std::size_t a, std::size_t b) {
    if (passes[a].id != passes[b].id) return passes[a].id < passes[b].id;
    return passes[a].t_entry < passes[b].t_entry;
  });
  std::vector<MapSample> out;
  out.reserve(passes.size());
  for (std::size_t k : order) out.push_back({passes[k].x_entry, passes[k].x_exit, passes[k].state});
  return out;
}

std::vector<std::vector<std::size_t>> passes_by_grain(std::span<const PassRecord> passes) {
  std::map<std::int64_t, std::vector<std::size_t>> by_grain;
  for (std::size_t k = 0; k < passes.size(); ++k) by_grain[passes[k].id].push_back(k);
  std::vector<std::vector<std::size_t>> out;
  out.reserve(by_grain.size());
  for (auto& [id, ks] : by_grain) {
    std::sort(ks.begin(), ks.end(), [&](std::size_t a, std::size_t b) { return passes[a].t_entry < passes[b].t_entry; });
    out.push_back(std::move(ks));
  }
  return out;
}

namespace {

std::string_view trim(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t' || s.front() == '\r')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t' || s.back() == '\r')) s.remove_suffix(1);
  return s;
}

std::vector<std::string_view> split_commas(std::string_view line) {
  std::vector<std::string_view> fields;
  std::size_t start = 0;
  while (true) {
    std::size_t comma = line.find(',', start);
    fields.push_back(trim(line.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start)));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return fields;
}

bool skippable(std::string_view line) {
  std::string_view t = trim(line);
  return t.empty() || t.front() == '#';
}

double parse_number(std::string_view field, const std::string& source, std::size_t line_no, std::string_view column) {
  double v = 0.0;
  const char* first = field.data();
  const char* last = field.data() + field.size();
  if (!field.empty() && *first == '+') ++first;  // from_chars rejects a leading '+'
  auto [ptr, ec] = std::from_chars(first, last, v);
  if (field.empty() || ec != std::errc() || ptr != last || !std::isfinite(v))
    throw InputError(fmt::format("{} line {}: column `{}` = '{}' is not a finite number", source, line_no, column,
                                 field));
  return v;
}

std::uint32_t parse_state(std::string_view field, const std::string& source, std::size_t line_no) {
  std::uint32_t v = 0;
  auto [ptr, ec] = std::from_chars(field.data(), field.data() + field.size(), v);
  if (field.empty() || ec != std::errc() || ptr != field.data() + field.size())
    throw InputError(fmt::format(
        "{} line {}: column `state` = '{}' is not allowed; need a non-negative integer below 2^32 (a bitmask)", source,
        line_no, field));
  return v;
}

}  // namespace

std::vector<MapSample> read_samples_csv(std::istream& in, const std::string& source_name) {
  std::string line;
  std::size_t line_no = 0;
  bool have_header = false;
  while (std::getline(in, line)) {
    ++line_no;
    if (!skippable(line)) {
      have_header = true;
      break;
    }
  }
  if (!have_header)
    throw InputError(fmt::format("{}: empty file; need a header line with columns x,x_next (optional state)",
                                 source_name));
  const auto header = split_commas(line);
  const std::size_t none = header.size();
  std::size_t col_x = none, col_next = none, col_state = none;
  for (std::size_t c = 0; c < header.size(); ++c) {
    if (header[c] == "x") col_x = c;
    if (header[c] == "x_next") col_next = c;
    if (header[c] == "state") col_state = c;
  }
  for (auto [col, name] : {std::pair{col_x, "x"}, std::pair{col_next, "x_next"}})
    if (col == none)
      throw InputError(fmt::format("{} line {}: missing column `{}` in header '{}'; need columns x,x_next (optional "
                                   "state), in any order",
                                   source_name, line_no, name, trim(line)));

  std::vector<MapSample> samples;
  while (std::getline(in, line)) {
    ++line_no;
    if (skippable(line)) continue;
    const auto fields = split_commas(line);
    if (fields.size() != header.size())
      throw InputError(fmt::format("{} line {}: {} fields, but the header has {} columns", source_name, line_no,
                                   fields.size(), header.size()));
    MapSample s;
    s.x = parse_number(fields[col_x], source_name, line_no, "x");
    s.x_next = parse_number(fields[col_next], source_name, line_no, "x_next");
    if (col_state != none) s.state = parse_state(fields[col_state], source_name, line_no);
    samples.push_back(s);
  }
  if (samples.empty())
    throw InputError(fmt::format("{}: no samples after the header; need at least one line x,x_next", source_name));
  return samples;
}

std::vector<MapSample> read_samples_csv_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw InputError(fmt::format("samples file '{}' cannot be opened", path));
  return read_samples_csv(in, path);
}

bool is_chained(const MapSample& previous, const MapSample& next) {
  const double scale = std::max({std::abs(previous.x_next), std::abs(next.x), 1.0});
  return std::abs(previous.x_next - next.x) <= 1e-12 * scale;
}

void check_samples_in_domain(std::span<const MapSample> samples, double lo, double hi) {
  for (std::size_t k = 0; k < samples.size(); ++k) {
    const auto& s = samples[k];
    for (auto [v, name] : {std::pair{s.x, "x"}, std::pair{s.x_next, "x_next"}})
      if (!std::isfinite(v) || v < lo || v > hi)
        throw InputError(fmt::format("sample {}: {} = {} lies outside the domain [{}, {}]", k, name, v, lo, hi));
  }
}

}  // namespace jamix::mapping
