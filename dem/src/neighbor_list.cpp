#include "jamix/dem/neighbor_list.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <limits>
#include <tuple>

#include "jamix/dem/errors.hpp"
#include "this_thread.hpp"

namespace jamix::dem {

namespace {
// The distinct cell layers next to layer c (itself included) along an axis of n layers, into out; returns how many
// (with 1 or 2 periodic layers, -1 and +1 coincide).
int neighbour_layers(int c, int n, bool periodic, int* out) {
  int m = 0;
  for (int d = -1; d <= 1; ++d) {
    int l = c + d;
    if (periodic) l = ((l % n) + n) % n;
    else if (l < 0 || l >= n) continue;
    if (std::find(out, out + m, l) == out + m) out[m++] = l;
  }
  return m;
}
}  // namespace

void NeighborListDef::validate() const {
  if (!(skin > 0.0) || !std::isfinite(skin))
    throw InputError(fmt::format("neighbor skin = {} d: must be a positive number (typical 0.1 to 0.3)", skin));
  if (!(max_radius > 0.0)) throw InputError(fmt::format("largest grain radius = {} d: must be positive", max_radius));
  for (int a = 0; a < 3; ++a)
    if (!(domain_hi[a] >= domain_lo[a]))
      throw InputError(fmt::format("neighbor grid domain axis {}: upper bound {} below lower bound {}", a,
                                   domain_hi[a], domain_lo[a]));
  const double cutoff = 2.0 * max_radius + skin;
  if (period_y < 0.0) throw InputError(fmt::format("period_y = {}: must be >= 0", period_y));
  if (period_z < 0.0) throw InputError(fmt::format("period_z = {}: must be >= 0", period_z));
  // One periodic image per pair keeps the list simple and exact: a pair can
  // then never touch through two images at once.
  if (period_y > 0.0 && period_y < 2.0 * cutoff)
    throw InputError(fmt::format(
        "periodic thickness {} d is below twice the neighbour cutoff (2 x (largest diameter {} + skin {}) = {} d): "
        "a pair could touch through two periodic images; use a thicker silo or a smaller skin",
        period_y, 2.0 * max_radius, skin, 2.0 * cutoff));
  if (period_z > 0.0 && period_z < 2.0 * cutoff)
    throw InputError(fmt::format("periodic height {} d is below twice the neighbour cutoff {} d", period_z, 2.0 * cutoff));
}

NeighborList::NeighborList(const NeighborListDef& def) : def_(def) {
  def_.validate();
  shift_y_[1] = def_.period_y;
  shift_y_[2] = -def_.period_y;
  shift_z_[1] = def_.period_z;
  shift_z_[2] = -def_.period_z;
}

bool NeighborList::needs_rebuild(std::span<const Vec3> position) const {
  if (!valid_ || position.size() != position_at_build_.size()) return true;
  const double limit_sq = rebuild_distance_sq();
  for (std::size_t i = 0; i < position.size(); ++i)
    if ((position[i] - position_at_build_[i]).squaredNorm() > limit_sq) return true;
  return false;
}

void NeighborList::bin(const ParticleState& state) { bin(std::span<const Vec3>(state.position)); }

std::uint32_t NeighborList::cell_of(const Vec3& x) const {
  const double y0 = def_.period_y > 0.0 ? 0.0 : def_.domain_lo[1];
  auto clamp_cell = [&](double coord, double lo, int a) {
    const int c = static_cast<int>(std::floor((coord - lo) * cell_inv_[a]));
    return std::clamp(c, 0, ncell_[a] - 1);
  };
  const int cx = clamp_cell(x[0], def_.domain_lo[0], 0);
  const int cy = clamp_cell(x[1], y0, 1);
  const int cz = clamp_cell(x[2], def_.domain_lo[2], 2);
  return static_cast<std::uint32_t>((cz * ncell_[1] + cy) * ncell_[0] + cx);
}

void NeighborList::wrap(Vec3& x) const {
  const double py = def_.period_y, pz = def_.period_z;
  if (py > 0.0) x[1] -= py * std::floor(x[1] / py);
  if (pz > 0.0) x[2] -= pz * std::floor((x[2] - def_.domain_lo[2]) / pz);
}

void NeighborList::bin(std::span<const Vec3> position) {
  const double cutoff = 2.0 * def_.max_radius + def_.skin;
  const std::size_t n = position.size();
  double extent[3];
  for (int a = 0; a < 3; ++a) extent[a] = def_.domain_hi[a] - def_.domain_lo[a];
  if (def_.period_y > 0.0) extent[1] = def_.period_y;
  if (def_.period_z > 0.0) extent[2] = def_.period_z;
  long total = 1;
  for (int a = 0; a < 3; ++a) {
    ncell_[a] = std::max(1, static_cast<int>(std::floor(extent[a] / cutoff)));
    total *= ncell_[a];
  }
  // Coarsen the grid until it fits the memory guard (correct, only slower).
  while (total > def_.max_cells) {
    total = 1;
    for (int a = 0; a < 3; ++a) {
      ncell_[a] = std::max(1, ncell_[a] / 2);
      total *= ncell_[a];
    }
  }
  for (int a = 0; a < 3; ++a) cell_inv_[a] = extent[a] > 0.0 ? ncell_[a] / extent[a] : 0.0;

  grain_cell_.resize(n);
  cell_start_.assign(static_cast<std::size_t>(total) + 1, 0);
  for (std::size_t i = 0; i < n; ++i) {
    const std::uint32_t c = cell_of(position[i]);
    grain_cell_[i] = c;
    ++cell_start_[c + 1];
  }
  for (std::size_t c = 1; c < cell_start_.size(); ++c) cell_start_[c] += cell_start_[c - 1];
  cell_grains_.resize(n);
  std::vector<std::uint32_t> fill(cell_start_.begin(), cell_start_.end() - 1);
  for (std::size_t i = 0; i < n; ++i) cell_grains_[fill[grain_cell_[i]]++] = static_cast<std::uint32_t>(i);
}

void NeighborList::rebuild(ParticleState& state, std::span<const std::uint32_t> old_to_new) {
  const std::size_t n = state.size();
  if (n > kIndexMask) throw InputError(fmt::format("{} grains exceed the neighbour list's limit of {}", n, kIndexMask));
  const int nt = std::max(1, threads_);

  // 1. The old list is kept aside: its history goes into the new one at the
  //    end. When slots moved (old_to_new given: reordering, removal), the
  //    history of touching pairs (non-zero shear) is listed in new slots,
  //    oriented a < b (the stored shear is seen from the lower slot), and
  //    sorted; otherwise old row i is merged straight into new row i.
  old_offsets_.swap(offsets_);
  old_partners_.swap(partners_);
  old_shear_.swap(shear_);
  struct Kept {
    std::uint32_t a, b;
    Vec3 shear;
  };
  std::vector<Kept> kept;
  const std::size_t old_n = old_offsets_.empty() ? 0 : old_offsets_.size() - 1;
  if (!old_to_new.empty()) {
    for (std::size_t i = 0; i < old_n; ++i) {
      for (std::uint32_t k = old_offsets_[i]; k < old_offsets_[i + 1]; ++k) {
        if (old_shear_[k].isZero(0.0)) continue;
        const std::uint32_t a = old_to_new[i], b = old_to_new[index_of(old_partners_[k])];
        if (a == kRemoved || b == kRemoved) continue;
        if (a < b) kept.push_back({a, b, old_shear_[k]});
        else kept.push_back({b, a, -old_shear_[k]});
      }
    }
    std::sort(kept.begin(), kept.end(), [](const Kept& l, const Kept& r) { return std::tie(l.a, l.b) < std::tie(r.a, r.b); });
  }

  // 2. Wrap into the periodic box; images are fixed from here to the next build.
  const double py = def_.period_y, pz = def_.period_z;
  Vec3* pos = state.position.data();
#pragma omp parallel for schedule(static) num_threads(nt) if (nt > 1)
  for (std::size_t i = 0; i < n; ++i) wrap(pos[i]);

  // 3. Cells, then the half list row by row: each thread builds the rows of
  //    a contiguous range of grains into its own buffer; the buffers are then
  //    laid end to end. Rows do not depend on each other, so the list is the
  //    same for any thread count.
  bin(state);
  // What the candidate loop reads of each grain, copied in cell order (the order of cell_grains_): a row of
  // stencil cells is then one stretch of memory, not grains scattered over three arrays. (Position, radius and
  // inverse mass from the state, the loop was 19 % of a step on the 160 d column: docs/performance.md.)
  binned_.resize(n);
  binned_frozen_.resize(n);
  {
    const Vec3* p = state.position.data();
    const double* r = state.radius.data();
    const double* im = state.inv_mass.data();
#pragma omp parallel for schedule(static) num_threads(nt) if (nt > 1)
    for (std::size_t q = 0; q < n; ++q) {
      const std::uint32_t j = cell_grains_[q];
      binned_[q] = {p[j][0], p[j][1], p[j][2], r[j]};
      binned_frozen_[q] = im[j] == 0.0 ? 1 : 0;
    }
  }
  // The stencil's layers along y and z, per layer, once per build rather than per grain.
  auto layer_table = [](int cells, bool periodic) {
    std::vector<std::array<int, 4>> table(static_cast<std::size_t>(cells));  // up to 3 layers, then their count
    for (int c = 0; c < cells; ++c) table[c][3] = neighbour_layers(c, cells, periodic, table[c].data());
    return table;
  };
  const std::vector<std::array<int, 4>> layers_y = layer_table(ncell_[1], py > 0.0);
  const std::vector<std::array<int, 4>> layers_z = layer_table(ncell_[2], pz > 0.0);
  // Minimum image without branches: a component beyond half a period gets
  // image code 2 (subtract the period) or 1 (add it); no period, no image.
  const double half_y = py > 0.0 ? 0.5 * py : std::numeric_limits<double>::infinity();
  const double half_z = pz > 0.0 ? 0.5 * pz : std::numeric_limits<double>::infinity();
  const double skin = def_.skin;
  const BinnedGrain* binned = binned_.data();
  const std::uint8_t* binned_frozen = binned_frozen_.data();
  const std::uint32_t* cell_start = cell_start_.data();
  const std::uint32_t* cell_grains = cell_grains_.data();
  offsets_.assign(n + 1, 0);
  thread_partners_.resize(nt);
  row_scratch_.resize(nt);
#pragma omp parallel num_threads(nt) if (nt > 1)
  {
    const int id = this_thread();
    const std::size_t i_begin = n * id / nt, i_end = n * (id + 1) / nt;
    // Thread 0's rows come first in the list: it builds them in place.
    std::vector<std::uint32_t>& out = id == 0 ? partners_ : thread_partners_[id];
    std::vector<std::uint32_t>& row = row_scratch_[id];
    out.clear();
    for (std::size_t i = i_begin; i < i_end; ++i) {
      const std::uint32_t c = grain_cell_[i];
      const int cx = static_cast<int>(c % ncell_[0]);
      const int cy = static_cast<int>((c / ncell_[0]) % ncell_[1]);
      const int cz = static_cast<int>(c / (ncell_[0] * ncell_[1]));
      const std::array<int, 4>& stencil_y = layers_y[cy];
      const std::array<int, 4>& stencil_z = layers_z[cz];
      const double xi0 = pos[i][0], xi1 = pos[i][1], xi2 = pos[i][2];
      const double ri_skin = state.radius[i] + skin;
      const std::uint8_t frozen_i = state.inv_mass[i] == 0.0 ? 1 : 0;
      // Every candidate is written into the next place of the row and kept
      // (the count advanced) only when it is a list entry: the tests are
      // unpredictable, so the loop does not branch on them.
      const int x_lo = std::max(cx - 1, 0), x_hi = std::min(cx + 1, ncell_[0] - 1);
      std::size_t m = 0;
      for (int sz = 0; sz < stencil_z[3]; ++sz) {
        for (int sy = 0; sy < stencil_y[3]; ++sy) {
          const std::uint32_t first = static_cast<std::uint32_t>((stencil_z[sz] * ncell_[1] + stencil_y[sy]) * ncell_[0]);
          // Cells x_lo .. x_hi of one row of the grid are contiguous in cell_grains_. A cell lists its grains in
          // slot order, so its last is its highest slot; a row of cells with none above i adds nothing to the half
          // list (j > i) and is skipped. In cell order (World reorders the slots so) that is most rows below i.
          std::uint32_t top = 0;
          for (int x = x_lo; x <= x_hi; ++x) {
            const std::uint32_t c_end = cell_start[first + x + 1];
            if (c_end > cell_start[first + x]) top = std::max(top, cell_grains[c_end - 1]);
          }
          if (top <= i) continue;
          const std::uint32_t q_end = cell_start[first + x_hi + 1];
          std::uint32_t q = cell_start[first + x_lo];
          if (row.size() < m + (q_end - q)) row.resize(2 * (m + (q_end - q)));
          for (; q < q_end; ++q) {
            const std::uint32_t j = cell_grains[q];
            const BinnedGrain& g = binned[q];
            double d1 = xi1 - g.y, d2 = xi2 - g.z;
            const std::uint32_t code_y = d1 > half_y ? 2u : (d1 < -half_y ? 1u : 0u);
            const std::uint32_t code_z = d2 > half_z ? 2u : (d2 < -half_z ? 1u : 0u);
            d1 += shift_y_[code_y];
            d2 += shift_z_[code_z];
            const double d0 = xi0 - g.x;
            const double reach = ri_skin + g.r;
            const bool near = d0 * d0 + d1 * d1 + d2 * d2 < reach * reach;
            const bool listed = near & (j > i) & !(frozen_i & binned_frozen[q]);
            row[m] = j | (code_y << 28) | (code_z << 30);
            m += listed;
          }
        }
      }
      std::sort(row.begin(), row.begin() + m,
                [](std::uint32_t l, std::uint32_t r) { return index_of(l) < index_of(r); });
      out.insert(out.end(), row.begin(), row.begin() + m);
      offsets_[i + 1] = static_cast<std::uint32_t>(m);  // row length; summed below
    }
  }
  for (std::size_t i = 0; i < n; ++i) offsets_[i + 1] += offsets_[i];
  const std::size_t entries = offsets_[n];
  partners_.resize(entries);  // keeps thread 0's rows, built in place
  shear_.assign(entries, Vec3::Zero());
  touch_.assign(entries, 0);
  rows_.resize(entries);

  // 4. Lay the buffers end to end and carry the history over, each thread
  //    on its own grains again.
#pragma omp parallel num_threads(nt) if (nt > 1)
  {
    const int id = this_thread();
    const std::size_t i_begin = n * id / nt, i_end = n * (id + 1) / nt;
    if (id > 0) {
      const std::vector<std::uint32_t>& out = thread_partners_[id];
      std::copy(out.begin(), out.end(), partners_.begin() + offsets_[i_begin]);
    }
    fill_rows(i_begin, i_end);
    if (old_to_new.empty()) {
      // Both rows are sorted by partner: a merge.
      for (std::size_t i = i_begin; i < std::min(i_end, old_n); ++i) {
        std::uint32_t q = old_offsets_[i];
        const std::uint32_t q_end = old_offsets_[i + 1];
        for (std::uint32_t k = offsets_[i]; k < offsets_[i + 1] && q < q_end; ++k) {
          const std::uint32_t j = index_of(partners_[k]);
          while (q < q_end && index_of(old_partners_[q]) < j) ++q;
          if (q < q_end && index_of(old_partners_[q]) == j && !old_shear_[q].isZero(0.0)) {
            shear_[k] = old_shear_[q];
            touch_[k] = 1;
          }
        }
      }
    } else {
      // The kept pairs of this thread's grains start where a reaches i_begin.
      std::size_t q = static_cast<std::size_t>(
          std::lower_bound(kept.begin(), kept.end(), i_begin, [](const Kept& l, std::size_t a) { return l.a < a; }) -
          kept.begin());
      for (std::size_t i = i_begin; i < i_end && q < kept.size(); ++i) {
        for (std::uint32_t k = offsets_[i]; k < offsets_[i + 1] && q < kept.size(); ++k) {
          const std::uint32_t j = index_of(partners_[k]);
          while (q < kept.size() && std::tie(kept[q].a, kept[q].b) < std::tie(i, j)) ++q;
          if (q < kept.size() && kept[q].a == i && kept[q].b == j) {
            shear_[k] = kept[q].shear;
            touch_[k] = 1;
          }
        }
        while (q < kept.size() && kept[q].a == i) ++q;
      }
    }
  }

  // The old list has given its history to the new one: release it rather than keep it beside the new one until
  // the next rebuild. Kept, it was a fifth of the memory (4 + 4 + 24 bytes per entry, 3.8 entries per particle on
  // the 160 d column: ~120 of 506 bytes per particle); the next rebuild allocates its list afresh instead of
  // reusing these buffers (docs/performance.md measures what that costs).
  std::vector<std::uint32_t>().swap(old_offsets_);
  std::vector<std::uint32_t>().swap(old_partners_);
  std::vector<Vec3>().swap(old_shear_);
  position_at_build_.assign(state.position.begin(), state.position.end());
  valid_ = true;
  ++builds_;
  ++version_;
  bins_match_build_ = true;
  placed_since_build_.clear();
}

bool NeighborList::patch_placed(const ParticleState& state, std::uint32_t p) {
  const std::size_t n = state.size();
  if (!valid_ || !bins_match_build_ || position_at_build_.size() != n || offsets_.size() != n + 1 || p >= n ||
      grain_cell_.size() != n)
    return false;
  auto placed = [&](std::uint32_t j) {
    return std::find(placed_since_build_.begin(), placed_since_build_.end(), j) != placed_since_build_.end();
  };
  const bool again = placed(p);
  const double py = def_.period_y, pz = def_.period_z;
  // Distances and images from p's position as the state has it (the force loop adds the images to it), its cell
  // from that position wrapped into the box as bin() would have it.
  const Vec3 xp = state.position[p];
  Vec3 xw = xp;
  wrap(xw);
  const double half_y = py > 0.0 ? 0.5 * py : std::numeric_limits<double>::infinity();
  const double half_z = pz > 0.0 ? 0.5 * pz : std::numeric_limits<double>::infinity();
  const double* rad = state.radius.data();
  const double* inv_mass = state.inv_mass.data();
  const bool frozen_p = inv_mass[p] == 0.0;
  // The new neighbours j of p, each with the partner word of its row min(p, j) (delta = x_row - x_other).
  struct New {
    std::uint32_t row, word;
  };
  std::vector<New> found;
  auto consider = [&](std::uint32_t j) {
    if (j == p || (frozen_p && inv_mass[j] == 0.0)) return;
    const Vec3& xj = position_at_build_[j];
    double d0 = xp[0] - xj[0], d1 = xp[1] - xj[1], d2 = xp[2] - xj[2];
    const std::uint32_t cy = d1 > half_y ? 2u : (d1 < -half_y ? 1u : 0u);
    const std::uint32_t cz = d2 > half_z ? 2u : (d2 < -half_z ? 1u : 0u);
    d1 += shift_y_[cy];
    d2 += shift_z_[cz];
    const double reach = rad[p] + def_.skin + rad[j];
    if (!(d0 * d0 + d1 * d1 + d2 * d2 < reach * reach)) return;
    // Seen from j's row (j < p) the difference flips sign, and so does each image: code 1 <-> 2.
    auto flip = [](std::uint32_t c) { return c == 0u ? 0u : 3u - c; };
    if (p < j) found.push_back({p, j | (cy << 28) | (cz << 30)});
    else found.push_back({j, p | (flip(cy) << 28) | (flip(cz) << 30)});
  };
  // Cells around p's new place, as bin() would give it.
  const std::uint32_t cell = cell_of(xw);
  const int cx = static_cast<int>(cell % ncell_[0]);
  const int cyc = static_cast<int>((cell / ncell_[0]) % ncell_[1]);
  const int czc = static_cast<int>(cell / (ncell_[0] * ncell_[1]));
  int sy[3], sz[3];
  const int nsy = neighbour_layers(cyc, ncell_[1], py > 0.0, sy), nsz = neighbour_layers(czc, ncell_[2], pz > 0.0, sz);
  const int x_lo = std::max(cx - 1, 0), x_hi = std::min(cx + 1, ncell_[0] - 1);
  for (int a = 0; a < nsz; ++a)
    for (int b = 0; b < nsy; ++b) {
      const std::uint32_t first = static_cast<std::uint32_t>((sz[a] * ncell_[1] + sy[b]) * ncell_[0]);
      for (std::uint32_t q = cell_start_[first + x_lo]; q < cell_start_[first + x_hi + 1]; ++q)
        if (!placed(cell_grains_[q])) consider(cell_grains_[q]);  // placed ones are not where their cell says
    }
  for (std::uint32_t j : placed_since_build_) consider(j);
  std::sort(found.begin(), found.end(), [](const New& l, const New& r) {
    return l.row != r.row ? l.row < r.row : index_of(l.word) < index_of(r.word);
  });
  // The list again, row by row: p's old entries out, the new ones in at their place in partner order.
  std::vector<std::uint32_t> offsets(n + 1, 0), partners;
  std::vector<Vec3> shear;
  std::vector<std::uint8_t> touch;
  partners.reserve(partners_.size() + found.size());
  shear.reserve(partners.capacity());
  touch.reserve(partners.capacity());
  std::size_t f = 0;
  for (std::size_t i = 0; i < n; ++i) {
    for (std::uint32_t k = offsets_[i]; k < offsets_[i + 1]; ++k) {
      const std::uint32_t j = index_of(partners_[k]);
      if (i == p || j == p) continue;
      for (; f < found.size() && found[f].row == i && index_of(found[f].word) < j; ++f)
        partners.push_back(found[f].word), shear.push_back(Vec3::Zero()), touch.push_back(0);
      partners.push_back(partners_[k]), shear.push_back(shear_[k]), touch.push_back(touch_[k]);
    }
    for (; f < found.size() && found[f].row == i; ++f)
      partners.push_back(found[f].word), shear.push_back(Vec3::Zero()), touch.push_back(0);
    offsets[i + 1] = static_cast<std::uint32_t>(partners.size());
  }
  offsets_.swap(offsets);
  partners_.swap(partners);
  shear_.swap(shear);
  touch_.swap(touch);
  rows_.resize(partners_.size());
  fill_rows(0, n);
  position_at_build_[p] = xp;  // where the drift's rebuild test measures p from
  if (!again) placed_since_build_.push_back(p);
  ++version_;
  return true;
}

void NeighborList::fill_rows(std::size_t begin, std::size_t end) {
  for (std::size_t i = begin; i < end; ++i)
    std::fill(rows_.begin() + offsets_[i], rows_.begin() + offsets_[i + 1], static_cast<std::uint32_t>(i));
}

std::vector<std::uint32_t> NeighborList::cell_order(const ParticleState& state) {
  bin(state);
  bins_match_build_ = false;
  return cell_grains_;  // counting sort by cell: grains of cell 0, then cell 1, ...
}

Vec3 NeighborList::history(std::uint32_t i, std::uint32_t j) const {
  const bool flip = j < i;
  if (flip) std::swap(i, j);
  if (i + 1 >= offsets_.size()) return Vec3::Zero();
  for (std::uint32_t k = offsets_[i]; k < offsets_[i + 1]; ++k)
    if (index_of(partners_[k]) == j) return flip ? Vec3(-shear_[k]) : shear_[k];
  return Vec3::Zero();
}

void NeighborList::restore(std::vector<std::uint32_t> offsets, std::vector<std::uint32_t> partners,
                           std::vector<Vec3> shear, std::vector<Vec3> position_at_build, std::uint64_t builds) {
  if (offsets.empty() || offsets.back() != partners.size() || partners.size() != shear.size() ||
      position_at_build.size() + 1 != offsets.size())
    throw InputError("checkpoint neighbour list is inconsistent (sizes do not match)");
  offsets_ = std::move(offsets);
  partners_ = std::move(partners);
  shear_ = std::move(shear);
  touch_.resize(shear_.size());
  for (std::size_t k = 0; k < shear_.size(); ++k) touch_[k] = shear_[k].isZero(0.0) ? 0 : 1;
  position_at_build_ = std::move(position_at_build);
  rows_.resize(partners_.size());
  fill_rows(0, offsets_.size() - 1);
  builds_ = builds;
  ++version_;
  valid_ = true;
  // The cells of the build, for patch_placed: the grains at their build positions, the ones placed since then at
  // their places (where a patch looks for them either way), so a resumed run patches as the first one would.
  std::vector<Vec3> wrapped(position_at_build_);
  for (Vec3& x : wrapped) wrap(x);
  bin(std::span<const Vec3>(wrapped));
  bins_match_build_ = true;
  placed_since_build_.clear();
}

std::size_t NeighborList::memory_bytes() const {
  std::size_t scratch = 0;
  for (const auto& v : thread_partners_) scratch += v.capacity() * sizeof(std::uint32_t);
  for (const auto& v : row_scratch_) scratch += v.capacity() * sizeof(std::uint32_t);
  return offsets_.capacity() * sizeof(std::uint32_t) + partners_.capacity() * sizeof(std::uint32_t) +
         rows_.capacity() * sizeof(std::uint32_t) + old_offsets_.capacity() * sizeof(std::uint32_t) +
         old_partners_.capacity() * sizeof(std::uint32_t) + old_shear_.capacity() * sizeof(Vec3) +
         shear_.capacity() * sizeof(Vec3) + touch_.capacity() + position_at_build_.capacity() * sizeof(Vec3) +
         cell_start_.capacity() * sizeof(std::uint32_t) + cell_grains_.capacity() * sizeof(std::uint32_t) +
         grain_cell_.capacity() * sizeof(std::uint32_t) + binned_.capacity() * sizeof(BinnedGrain) +
         binned_frozen_.capacity() + scratch;
}

}  // namespace jamix::dem
