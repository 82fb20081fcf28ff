#include "jamix/mapping/iteration.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>

#include "jamix/dem/errors.hpp"

namespace jamix::mapping {

void MixingSetup::validate() const {
  geometry.validate();
  const int n_o = geometry.orifices;
  if (n_o < 2)
    throw InputError(fmt::format("mixing: silo.orifices = {}; M = (1 - <phi>)/(1 - 1/n_o) needs n_o >= 2", n_o));
  if (n_o > 255)
    throw InputError(fmt::format("mixing: silo.orifices = {}; tracer colours are stored in 8 bits, need n_o <= 255", n_o));
  if (!(box_width > 0.0) || !std::isfinite(box_width))
    throw InputError(fmt::format("mixing.box_width = {} d: need a finite width > 0", box_width));
  if (band_edges.empty()) return;
  const double L = geometry.width();
  if (static_cast<int>(band_edges.size()) != n_o + 1)
    throw InputError(fmt::format("mixing.band_edges has {} values: need n_o + 1 = {} (one band per orifice)",
                                 band_edges.size(), n_o + 1));
  const double tol = 1e-9 * L;
  if (std::abs(band_edges.front()) > tol || std::abs(band_edges.back() - L) > tol)
    throw InputError(fmt::format("mixing.band_edges run from {} to {} d: need 0 to L = {} d", band_edges.front(),
                                 band_edges.back(), L));
  for (std::size_t k = 1; k < band_edges.size(); ++k)
    if (!(band_edges[k] > band_edges[k - 1]))
      throw InputError(fmt::format("mixing.band_edges[{}] = {} d is not above band_edges[{}] = {} d: need strictly "
                                   "increasing edges",
                                   k, band_edges[k], k - 1, band_edges[k - 1]));
}

std::vector<double> MixingSetup::edges() const {
  if (!band_edges.empty()) {
    auto e = band_edges;
    e.front() = 0.0;
    e.back() = geometry.width();
    return e;
  }
  const int n_o = geometry.orifices;
  std::vector<double> e(n_o + 1);
  for (int k = 0; k <= n_o; ++k) e[k] = geometry.width() * k / n_o;
  return e;
}

std::vector<double> bands_between_orifices(const dem::SiloGeometry& geometry) {
  std::vector<double> e{0.0};
  for (int k = 1; k < geometry.orifices; ++k)
    e.push_back(0.5 * (geometry.orifice_center(k) + geometry.orifice_center(k + 1)));
  e.push_back(geometry.width());
  return e;
}

double mixing_index(std::span<const double> phi) {
  if (phi.size() < 2)
    throw InputError(fmt::format("mixing index: {} boxes; M needs n_o >= 2", phi.size()));
  double mean = 0.0;
  for (double p : phi) mean += p / static_cast<double>(phi.size());
  return (1.0 - mean) / (1.0 - 1.0 / static_cast<double>(phi.size()));
}

namespace {

double overlap(double a0, double a1, double b0, double b1) { return std::max(0.0, std::min(a1, b1) - std::max(a0, b0)); }

struct Boxes {
  std::vector<double> lo, hi;
};

Boxes make_boxes(const MixingSetup& setup) {
  Boxes b;
  const double L = setup.geometry.width();
  for (int k = 1; k <= setup.geometry.orifices; ++k) {
    const double c = setup.geometry.orifice_center(k);
    b.lo.push_back(std::max(0.0, c - 0.5 * setup.box_width));
    b.hi.push_back(std::min(L, c + 0.5 * setup.box_width));
  }
  return b;
}

std::vector<std::string> band_warnings(const MixingSetup& setup, const std::vector<double>& edges) {
  std::vector<std::string> w;
  for (int k = 1; k <= setup.geometry.orifices; ++k) {
    const double c = setup.geometry.orifice_center(k);
    if (c < edges[k - 1] || c > edges[k])
      w.push_back(fmt::format("orifice {} at x = {} d lies outside its own colour band [{}, {}] d; "
                              "bands_between_orifices() centres bands on orifices",
                              k, c, edges[k - 1], edges[k]));
  }
  return w;
}

void check_width(double stepper_width, const MixingSetup& setup, const char* what) {
  const double L = setup.geometry.width();
  if (std::abs(stepper_width - L) > 1e-9 * L)
    throw InputError(fmt::format("{}: the map is on [0, {}] d but the silo width is L = {} d; they must match", what,
                                 stepper_width, L));
}

double reflect_into(double x, double L) {
  if (x < 0.0) x = -x;
  if (x > L) x = 2.0 * L - x;
  return std::clamp(x, 0.0, L);
}

}  // namespace

std::vector<double> fully_mixed_phi(const MixingSetup& setup) {
  setup.validate();
  const auto e = setup.edges();
  const Boxes b = make_boxes(setup);
  const double L = setup.geometry.width();
  std::vector<double> phi;
  for (int i = 0; i < setup.geometry.orifices; ++i) {
    const double own = overlap(b.lo[i], b.hi[i], e[i], e[i + 1]);
    if (!(own > 0.0))
      throw InputError(fmt::format("mixing: box {} [{}, {}] d does not overlap its band [{}, {}] d", i + 1, b.lo[i],
                                   b.hi[i], e[i], e[i + 1]));
    phi.push_back((b.hi[i] - b.lo[i]) * ((e[i + 1] - e[i]) / L) / own);
  }
  return phi;
}

KernelStepper::KernelStepper(const TransferKernel& kernel)
    : cells_(kernel.cells), width_(kernel.width), cell_width_(kernel.cell_width()) {
  check_column_stochastic(kernel.P);
  columns_.resize(cells_);
  std::vector<double> scaled, keep;
  std::vector<int> rows, alias, small, large;
  for (int j = 0; j < cells_; ++j) {
    rows.clear();
    scaled.clear();
    for (int i = 0; i < cells_; ++i)
      if (kernel.P(i, j) > 0.0) rows.push_back(i);
    const int m = static_cast<int>(rows.size());
    columns_[j] = {static_cast<std::uint32_t>(slots_.size()), static_cast<std::uint32_t>(m)};
    double total = 0.0;
    for (int r : rows) total += kernel.P(r, j);
    for (int r : rows) scaled.push_back(kernel.P(r, j) / total * m);
    // Vose's alias method: every slot holds probability mass 1/m, split
    // between its own row and at most one alias.
    keep.assign(m, 1.0);
    alias.resize(m);
    for (int k = 0; k < m; ++k) alias[k] = k;
    small.clear();
    large.clear();
    for (int k = 0; k < m; ++k) (scaled[k] < 1.0 ? small : large).push_back(k);
    while (!small.empty() && !large.empty()) {
      const int s = small.back(), l = large.back();
      small.pop_back();
      keep[s] = scaled[s];
      alias[s] = l;
      scaled[l] -= 1.0 - scaled[s];
      if (scaled[l] < 1.0) {
        large.pop_back();
        small.push_back(l);
      }
    }
    for (int k = 0; k < m; ++k) {
      // keep in [0, 1] as a 32-bit fixed-point threshold; a full slot aliases to itself.
      const double t = std::clamp(keep[k], 0.0, 1.0) * 4294967296.0;
      slots_.push_back({static_cast<std::uint32_t>(std::min(t, 4294967295.0)), rows[k],
                        keep[k] >= 1.0 ? rows[k] : rows[alias[k]]});
    }
  }
}

void KernelStepper::advance(std::span<double> x, std::size_t, std::mt19937_64& rng) const {
  const double inv_dx = 1.0 / cell_width_;
  constexpr double two_m32 = 1.0 / 4294967296.0;
  const Column* columns = columns_.data();
  const Slot* slots = slots_.data();
  // One mt19937_64 draw seeds this cycle's splitmix64 stream (Steele, Lea &
  // Flood 2014; passes BigCrush): ~1.5 ns per draw instead of ~5-13 ns, and
  // still fully determined by the caller's seed.
  std::uint64_t state = rng();
  for (double& xi : x) {
    const int j = std::clamp(static_cast<int>(xi * inv_dx), 0, cells_ - 1);
    state += 0x9e3779b97f4a7c15ULL;
    std::uint64_t r = state;
    r = (r ^ (r >> 30)) * 0xbf58476d1ce4e5b9ULL;
    r = (r ^ (r >> 27)) * 0x94d049bb133111ebULL;
    r ^= r >> 31;
    const Column c = columns[j];
    const std::uint64_t v = (r >> 32) * c.size;  // slot = high part, threshold fraction = low part
    const Slot& s = slots[c.offset + static_cast<std::uint32_t>(v >> 32)];
    // Branch-free select: the comparison is a coin flip and a branch would mispredict half the time.
    const std::int32_t keep = -static_cast<std::int32_t>(static_cast<std::uint32_t>(v) < s.threshold);
    const std::int32_t row = s.alias ^ ((s.row ^ s.alias) & keep);
    xi = (row + static_cast<double>(static_cast<std::uint32_t>(r)) * two_m32) * cell_width_;
  }
}

SmoothMapStepper::SmoothMapStepper(TabulatedMap map, double width, bool with_spread)
    : map_(std::move(map)), width_(width), with_spread_(with_spread) {
  if (!(width > 0.0)) throw InputError(fmt::format("smooth map stepper: width = {} d; need > 0", width));
  for (std::size_t k = 0; k < map_.value.size(); ++k)
    if (!std::isfinite(map_.value[k]) || !std::isfinite(map_.spread[k]))
      throw InputError(fmt::format("smooth map stepper: the tabulated map is not finite at node {}", k));
}

void SmoothMapStepper::advance(std::span<double> x, std::size_t, std::mt19937_64& rng) const {
  std::normal_distribution<double> normal(0.0, 1.0);
  for (double& xi : x) {
    double next = map_.value_at(xi);
    if (with_spread_) next += map_.spread_at(xi) * normal(rng);
    xi = reflect_into(next, width_);
  }
}

SwitchedStepper::SwitchedStepper(std::vector<std::uint32_t> states,
                                 std::vector<std::shared_ptr<const TracerStepper>> steppers,
                                 std::vector<std::uint32_t> sequence)
    : steppers_(std::move(steppers)) {
  if (states.size() != steppers_.size() || steppers_.empty())
    throw InputError(fmt::format("switched stepper: {} states but {} steppers; need one stepper per state (>= 1)",
                                 states.size(), steppers_.size()));
  for (const auto& s : steppers_) {
    if (!s) throw InputError("switched stepper: a stepper is null");
    if (std::abs(s->width() - steppers_.front()->width()) > 1e-9 * steppers_.front()->width())
      throw InputError("switched stepper: the state maps have different widths");
  }
  for (std::size_t n = 0; n < sequence.size(); ++n) {
    const auto it = std::find(states.begin(), states.end(), sequence[n]);
    if (it == states.end())
      throw InputError(fmt::format("switched stepper: state {} at cycle {} has no map", sequence[n], n));
    sequence_.push_back(static_cast<int>(it - states.begin()));
  }
}

void SwitchedStepper::advance(std::span<double> x, std::size_t cycle, std::mt19937_64& rng) const {
  if (cycle >= sequence_.size())
    throw InputError(fmt::format("switched stepper: cycle {} but the state sequence has only {} entries", cycle,
                                 sequence_.size()));
  steppers_[sequence_[cycle]]->advance(x, cycle, rng);
}

SwitchedStepper make_state_stepper(const StateConditionedMaps& maps, double width,
                                   std::vector<std::uint32_t> sequence, bool with_spread, int nodes) {
  std::vector<std::shared_ptr<const TracerStepper>> steppers;
  for (const auto& m : maps.maps)
    steppers.push_back(
        std::make_shared<SmoothMapStepper>(TabulatedMap::from(m, 0.0, width, nodes), width, with_spread));
  return SwitchedStepper(maps.statistics.states, std::move(steppers), std::move(sequence));
}

void TracerOptions::validate() const {
  if (tracers < 1 || tracers > 1000000000)
    throw InputError(fmt::format("tracers = {}: need 1 .. 1e9", tracers));
  if (cycles < 0 || cycles > 10000000) throw InputError(fmt::format("cycles = {}: need 0 .. 1e7", cycles));
}

MixingHistory iterate_tracers(const TracerStepper& stepper, const MixingSetup& setup, const TracerOptions& options) {
  setup.validate();
  options.validate();
  check_width(stepper.width(), setup, "iterate_tracers");
  const double L = setup.geometry.width();
  const int n_o = setup.geometry.orifices;
  const auto edges = setup.edges();
  const Boxes boxes = make_boxes(setup);
  MixingHistory h;
  h.warnings = band_warnings(setup, edges);

  std::mt19937_64 rng(options.seed);
  std::uniform_real_distribution<double> unit(0.0, 1.0);
  const std::size_t N = options.tracers;
  std::vector<double> x(N);
  std::vector<std::uint8_t> colour(N);
  for (std::size_t t = 0; t < N; ++t) {
    x[t] = (static_cast<double>(t) + unit(rng)) * L / static_cast<double>(N);
    const auto band = std::upper_bound(edges.begin() + 1, edges.end() - 1, x[t]) - (edges.begin() + 1);
    colour[t] = static_cast<std::uint8_t>(band);
  }
  std::vector<double> count(n_o);
  auto measure = [&]() {
    std::fill(count.begin(), count.end(), 0.0);
    std::size_t inside = 0;
    // Branch-free counts: after mixing, colours and positions are uncorrelated and branches mispredict.
    std::vector<std::size_t> hits(n_o, 0);
    for (std::size_t t = 0; t < N; ++t) {
      const double xi = x[t];
      const int c = colour[t];
      hits[c] += static_cast<std::size_t>((xi >= boxes.lo[c]) & (xi <= boxes.hi[c]));
      inside += static_cast<std::size_t>((xi >= 0.0) & (xi <= L));  // NaN fails both, so it counts as lost
    }
    for (int i = 0; i < n_o; ++i) count[i] = static_cast<double>(hits[i]);
    return inside;
  };
  h.in_domain.push_back(measure());
  h.initial_box_amount = count;
  for (int i = 0; i < n_o; ++i)
    if (count[i] == 0.0)
      throw InputError(fmt::format("iterate_tracers: box {} holds no tracer of its colour at cycle 0; use more "
                                   "tracers (tracers = {}) or check the bands",
                                   i + 1, N));
  auto record = [&]() {
    std::vector<double> phi(n_o);
    for (int i = 0; i < n_o; ++i) phi[i] = count[i] / h.initial_box_amount[i];
    h.M.push_back(mixing_index(phi));
    h.phi.push_back(std::move(phi));
  };
  record();
  for (int n = 0; n < options.cycles; ++n) {
    stepper.advance(x, static_cast<std::size_t>(n), rng);
    h.in_domain.push_back(measure());
    record();
  }
  h.final_positions = std::move(x);
  return h;
}

CellColours cell_colours(const MixingSetup& setup, int cells, double width) {
  setup.validate();
  check_width(width, setup, "concentration_mixing");
  if (cells < 1) throw InputError(fmt::format("concentration_mixing: {} cells; need at least 1", cells));
  const int n_o = setup.geometry.orifices;
  const double dx = width / cells;
  const auto edges = setup.edges();
  const Boxes boxes = make_boxes(setup);
  CellColours c;
  c.warnings = band_warnings(setup, edges);
  c.amounts.resize(cells, n_o);
  c.box_weight.resize(cells, n_o);
  for (int j = 0; j < cells; ++j)
    for (int k = 0; k < n_o; ++k) {
      c.amounts(j, k) = overlap(j * dx, (j + 1) * dx, edges[k], edges[k + 1]);
      c.box_weight(j, k) = overlap(j * dx, (j + 1) * dx, boxes.lo[k], boxes.hi[k]) / dx;
    }
  return c;
}

std::vector<double> own_colour_in_boxes(const CellColours& grid, const Eigen::MatrixXd& amounts) {
  std::vector<double> a(grid.box_weight.cols());
  for (Eigen::Index i = 0; i < grid.box_weight.cols(); ++i) a[i] = amounts.col(i).dot(grid.box_weight.col(i));
  return a;
}

void MixingHistory::record(const std::vector<double>& box_amounts) {
  if (initial_box_amount.empty()) {
    initial_box_amount = box_amounts;
    for (std::size_t i = 0; i < box_amounts.size(); ++i)
      if (!(box_amounts[i] > 0.0))
        throw InputError(fmt::format("concentration_mixing: box {} holds none of its colour at cycle 0", i + 1));
  }
  std::vector<double> p(box_amounts.size());
  for (std::size_t i = 0; i < p.size(); ++i) p[i] = box_amounts[i] / initial_box_amount[i];
  M.push_back(mixing_index(p));
  phi.push_back(std::move(p));
}

MixingHistory concentration_mixing(const TransferKernel& kernel, const MixingSetup& setup, int cycles) {
  check_column_stochastic(kernel.P);
  if (cycles < 0) throw InputError(fmt::format("concentration_mixing: cycles = {}; need >= 0", cycles));
  const CellColours grid = cell_colours(setup, kernel.cells, kernel.width);
  MixingHistory h;
  h.warnings = grid.warnings;
  // m.col(c) = amount [d] of colour c per cell.
  Eigen::MatrixXd m = grid.amounts;
  for (int step = 0; step <= cycles; ++step) {
    if (step > 0) m = kernel.P * m;
    h.record(own_colour_in_boxes(grid, m));
  }
  return h;
}

}  // namespace jamix::mapping
