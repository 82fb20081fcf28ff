#include "jamix/mapping/pair_separation.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "jamix/dem/errors.hpp"

namespace jamix::mapping {

void PairSeparationOptions::validate() const {
  if (!(min_initial_separation > 0.0) || !(max_initial_separation > min_initial_separation))
    throw InputError(fmt::format(
        "pair separation: need 0 < min_initial_separation ({}) < max_initial_separation ({}) [d]",
        min_initial_separation, max_initial_separation));
  if (!(max_entry_time_gap > 0.0))
    throw InputError(fmt::format("pair separation: max_entry_time_gap = {} [tau]: must be > 0", max_entry_time_gap));
  if (cycles < 1 || cycles > 1000)
    throw InputError(fmt::format("pair separation: cycles = {}: must be in [1, 1000]", cycles));
}

PairSeparation pair_separation(std::span<const PassRecord> passes, const std::vector<bool>& first, double width,
                               const PairSeparationOptions& options) {
  options.validate();
  if (first.size() != passes.size())
    throw InputError(fmt::format("pair separation: {} 'first' flags for {} passes", first.size(), passes.size()));
  // Each grain's passes in time order, and where each pass sits in its grain's list.
  const std::vector<std::vector<std::size_t>> by_grain = passes_by_grain(passes);
  std::vector<const std::vector<std::size_t>*> grain_of(passes.size());
  std::vector<std::size_t> order_of(passes.size());
  for (const auto& ks : by_grain)
    for (std::size_t o = 0; o < ks.size(); ++o) grain_of[ks[o]] = &ks, order_of[ks[o]] = o;
  std::vector<std::size_t> surface;  // passes that began at the free surface, by entry time
  for (std::size_t k = 0; k < passes.size(); ++k)
    if (!first[k]) surface.push_back(k);
  std::sort(surface.begin(), surface.end(), [&](std::size_t a, std::size_t b) {
    return passes[a].t_entry < passes[b].t_entry || (passes[a].t_entry == passes[b].t_entry && a < b);
  });

  // Greedy pairing: each pass with the closest unused partner entering soon after it.
  struct Pair {
    std::size_t a, b;
    double d0;
  };
  std::vector<Pair> pairs;
  std::vector<char> used(surface.size(), 0);
  for (std::size_t i = 0; i < surface.size(); ++i) {
    if (used[i]) continue;
    const PassRecord& pi = passes[surface[i]];
    std::size_t best = surface.size();
    double best_d = options.max_initial_separation;
    for (std::size_t j = i + 1; j < surface.size(); ++j) {
      const PassRecord& pj = passes[surface[j]];
      if (pj.t_entry - pi.t_entry > options.max_entry_time_gap) break;
      if (used[j] || pj.id == pi.id) continue;
      const double d = std::abs(pj.x_entry - pi.x_entry);
      if (d >= options.min_initial_separation && d < best_d) best_d = d, best = j;
    }
    if (best == surface.size()) continue;
    used[i] = used[best] = 1;
    pairs.push_back({surface[i], surface[best], best_d});
  }

  PairSeparation r;
  const int K = options.cycles;
  r.mean_log_growth.assign(K, 0.0);
  r.standard_error.assign(K, 0.0);
  r.pairs.assign(K, 0);
  std::vector<double> sum2(K, 0.0);
  std::vector<std::pair<double, double>> d0_d1;  // for the noise floor
  double d0_sum = 0.0;
  for (const Pair& p : pairs) {
    d0_sum += p.d0;
    const auto& ga = *grain_of[p.a];
    const auto& gb = *grain_of[p.b];
    for (int k = 1; k <= K; ++k) {
      const std::size_t oa = order_of[p.a] + k - 1, ob = order_of[p.b] + k - 1;
      if (oa >= ga.size() || ob >= gb.size()) break;
      const double dk = std::abs(passes[ga[oa]].x_exit - passes[gb[ob]].x_exit);
      if (k == 1) d0_d1.emplace_back(p.d0, dk);
      if (dk == 0.0) {
        ++r.zero_separations;
        continue;
      }
      const double g = std::log(dk / p.d0);
      r.mean_log_growth[k - 1] += g;
      sum2[k - 1] += g * g;
      ++r.pairs[k - 1];
    }
  }
  for (int k = 0; k < K; ++k) {
    const double n = static_cast<double>(r.pairs[k]);
    if (n < 1) {
      r.mean_log_growth[k] = r.standard_error[k] = std::nan("");
      continue;
    }
    const double mean = r.mean_log_growth[k] / n;
    r.mean_log_growth[k] = mean;
    r.standard_error[k] = n > 1 ? std::sqrt(std::max(0.0, (sum2[k] / n - mean * mean) * n / (n - 1)) / n) : std::nan("");
  }
  r.mean_initial_separation = pairs.empty() ? std::nan("") : d0_sum / static_cast<double>(pairs.size());
  if (d0_d1.empty()) {
    r.noise_floor = std::nan("");
  } else {
    // By d0 only: ties must not be broken by d1 (that would pick the smallest d1).
    std::stable_sort(d0_d1.begin(), d0_d1.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    const std::size_t m = std::max<std::size_t>(1, d0_d1.size() / 5);
    double s = 0.0;
    for (std::size_t k = 0; k < m; ++k) s += d0_d1[k].second;
    r.noise_floor = s / static_cast<double>(m);
  }
  // Saturation: exits of passes half the record apart in time are uncorrelated.
  const std::size_t half = surface.size() / 2;
  double sat = 0.0;
  for (std::size_t i = 0; i < half; ++i)
    sat += std::abs(std::clamp(passes[surface[i]].x_exit, 0.0, width) -
                    std::clamp(passes[surface[i + half]].x_exit, 0.0, width));
  r.saturation = half > 0 ? sat / static_cast<double>(half) : std::nan("");
  return r;
}

}  // namespace jamix::mapping
