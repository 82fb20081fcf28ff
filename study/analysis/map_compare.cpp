#include "jamix/study/analysis/map_compare.hpp"

#include "jamix/dem/snapshot.hpp"
#include "jamix/study/analysis/remeasure_mixing.hpp"
#include "jamix/study/analysis/steady_state.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <set>
#include <fstream>
#include <nlohmann/json.hpp>
#include <limits>
#include <map>
#include <random>

#include "jamix/dem/errors.hpp"
#include "jamix/mapping/smooth_map.hpp"
#include "jamix/mapping/state_maps.hpp"

namespace jamix::study {

namespace fs = std::filesystem;

void MapComparisonDef::validate() const {
  if (cells < 4 || cells > 2000) throw InputError(fmt::format("map learn: --cells {}: must be in [4, 2000]", cells));
  if (cycles < 1 || cycles > 100000)
    throw InputError(fmt::format("map learn: --cycles {}: must be in [1, 100000]", cycles));
  if (learn_passes < 0) throw InputError(fmt::format("map learn: --learn-passes {}: must be >= 0", learn_passes));
  if (start_cycle < 0 || (start_cycle > 0 && start_cycle >= cycles))
    throw InputError(fmt::format("map learn: start cycle {}: must be 0 (automatic) or in [1, cycles = {})", start_cycle,
                                 cycles));
  if (tracers < 100) throw InputError(fmt::format("map learn: tracers = {}: must be >= 100", tracers));
  if (bootstrap < 0 || bootstrap == 1 || bootstrap > 10000)
    throw InputError(
        fmt::format("map learn: --bootstrap {}: must be 0 (off) or a number of resamples in [2, 10000]", bootstrap));
  if (!std::isfinite(state_window) || state_window < 0.0)
    throw InputError(fmt::format("map learn: --state-window {}: must be >= 0 tau (0: the whole pass)", state_window));
  if (min_state_column_samples < 1)
    throw InputError("map learn: min_state_column_samples = 0: must be >= 1");
}

void pass_states_from_events(mapping::PassFile& passes, std::vector<arches::Event> events, double window) {
  arches::sort_events(events);
  struct Spell {
    int orifice;
    double from, to;
  };
  std::vector<Spell> spells;
  std::map<int, double> jammed_since, closed_since;  // orifice -> t its open spell began
  const double end = std::numeric_limits<double>::infinity();
  auto close_spell = [&](std::map<int, double>& open, int orifice, double t) {
    if (const auto it = open.find(orifice); it != open.end()) {
      spells.push_back({orifice, it->second, t});
      open.erase(it);
    }
  };
  for (const arches::Event& e : events) {
    if (e.orifice > 32) throw InputError(fmt::format("pass states: orifice {} in the events; a state holds 32", e.orifice));
    switch (e.kind) {
      case arches::EventKind::Jam: jammed_since.try_emplace(e.orifice, e.t); break;
      case arches::EventKind::Unjam: close_spell(jammed_since, e.orifice, e.t); break;
      case arches::EventKind::ValveClose:  // a valve closing ends a jam (the monitor's rule); closed from here on
        close_spell(jammed_since, e.orifice, e.t);
        closed_since.try_emplace(e.orifice, e.t);
        break;
      case arches::EventKind::ValveOpen: close_spell(closed_since, e.orifice, e.t); break;
    }
  }
  for (auto* open : {&jammed_since, &closed_since})
    for (const auto& [orifice, from] : *open) spells.push_back({orifice, from, end});
  for (mapping::PassRecord& p : passes.passes) {
    const double t0 = window > 0.0 ? std::max(p.t_entry, p.t_exit - window) : p.t_entry;
    // passes.csv rounds times to 10 digits, the events keep them whole: a jam dated to this pass's own
    // exit (the last before it) must not count, so the overlap is judged a rounding step inside.
    const double eps = 1e-9 * std::max(1.0, std::abs(p.t_exit));
    std::uint32_t state = window > 0.0 ? 0u : p.state;  // passes.csv's valves cover the whole pass
    for (const Spell& sp : spells)
      if (sp.from < p.t_exit - eps && sp.to > t0 + eps) state |= 1u << (sp.orifice - 1);
    p.state = state;
  }
}

PassMechanisms pass_mechanisms(const mapping::PassFile& passes, const std::vector<double>& band_edges) {
  if (band_edges.size() < 3) throw InputError("pass mechanisms: need the edges of at least two colour bands");
  const int bands = static_cast<int>(band_edges.size()) - 1;
  auto band = [&](double x) {
    const auto k = std::upper_bound(band_edges.begin(), band_edges.end(), x) - band_edges.begin() - 1;
    return std::clamp(static_cast<int>(k), 0, bands - 1);
  };
  PassMechanisms m;
  double ii = 0, ss = 0, bb = 0, tt = 0, ti = 0, ts = 0, tb = 0;
  std::size_t ci = 0, cs = 0, cb = 0, ct = 0;
  for (const auto& ks : mapping::passes_by_grain(passes.passes))
    for (std::size_t o = 1; o < ks.size(); ++o) {
      const mapping::PassRecord& p = passes.passes[ks[o]];
      if (passes.first[ks[o]]) continue;
      ++m.passes;
      if (!std::isfinite(p.x_buried)) continue;
      ++m.buried;
      const double x_prev = passes.passes[ks[o - 1]].x_exit;
      const double di = p.x_entry - x_prev, ds = p.x_buried - p.x_entry, db = p.x_exit - p.x_buried;
      const double dt = di + ds + db;
      ii += di * di, ss += ds * ds, bb += db * db, tt += dt * dt, ti += dt * di, ts += dt * ds, tb += dt * db;
      ci += band(p.x_entry) != band(x_prev);
      cs += band(p.x_buried) != band(p.x_entry);
      cb += band(p.x_exit) != band(p.x_buried);
      ct += band(p.x_exit) != band(x_prev);
    }
  if (m.buried == 0) return m;
  const double n = static_cast<double>(m.buried);
  m.rms_insert = std::sqrt(ii / n), m.rms_surface = std::sqrt(ss / n), m.rms_below = std::sqrt(bb / n);
  m.rms_total = std::sqrt(tt / n);
  if (tt > 0) m.share_insert = ti / tt, m.share_surface = ts / tt, m.share_below = tb / tt;
  auto fraction = [&](std::size_t c, double& f, double& err) {
    f = static_cast<double>(c) / n;
    err = std::sqrt(f * (1.0 - f) / n);
  };
  fraction(ci, m.band_change_insert, m.band_change_insert_err);
  fraction(cs, m.band_change_surface, m.band_change_surface_err);
  fraction(cb, m.band_change_below, m.band_change_below_err);
  fraction(ct, m.band_change_total, m.band_change_total_err);
  return m;
}

namespace {

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// Each grain's passes in time order, keeping only grains whose first pass
// (from inside the fill) is on record: their starting x is known.
struct GrainPasses {
  int color = 0;
  std::vector<std::size_t> passes;  // indices into PassFile::passes
};

std::vector<GrainPasses> grains_with_start(const mapping::PassFile& f,
                                           const std::vector<std::vector<std::size_t>>& by_grain) {
  std::vector<GrainPasses> out;
  for (const auto& ks : by_grain) {
    if (!f.first[ks.front()]) continue;
    out.push_back({f.passes[ks.front()].color, ks});
  }
  return out;
}

// Every grain that has made at least max(n, 1) passes: its x after the n-th
// (n = 0: where it started), its x at the start, and its colour.
struct GrainAt {
  double x, x_start;
  int color;
};
std::vector<GrainAt> positions_after(const mapping::PassFile& f, const std::vector<GrainPasses>& grains, int n) {
  std::vector<GrainAt> xs;
  for (const GrainPasses& g : grains) {
    if (static_cast<int>(g.passes.size()) < std::max(n, 1)) continue;
    const double x0 = f.passes[g.passes.front()].x_entry;
    xs.push_back({n == 0 ? x0 : f.passes[g.passes[n - 1]].x_exit, x0, g.color});
  }
  return xs;
}

// Own-colour counts per box, at x (or, with at_start, at x_start).
std::vector<double> box_counts(const std::vector<GrainAt>& xs, const mapping::MixingSetup& setup, bool at_start = false) {
  const auto& g = setup.geometry;
  std::vector<double> count(g.orifices, 0.0);
  for (const GrainAt& p : xs) {
    if (p.color < 0 || p.color >= g.orifices) continue;
    const double x = at_start ? p.x_start : p.x;
    const double lo = g.orifice_center(p.color + 1) - 0.5 * setup.box_width;
    const double hi = g.orifice_center(p.color + 1) + 0.5 * setup.box_width;
    if (x >= lo && x < hi) count[p.color] += 1.0;
  }
  return count;
}

// M and its binomial standard error from box counts against the counts at
// the start (n0): phi_i = count_i / n0_i, Var phi_i = phi_i (1 - phi_i) / n0_i.
std::pair<double, double> mixing_from_counts(const std::vector<double>& count, const std::vector<double>& n0) {
  const std::size_t no = n0.size();
  std::vector<double> phi(no);
  double var_mean_phi = 0.0;
  for (std::size_t i = 0; i < no; ++i) {
    phi[i] = n0[i] > 0 ? count[i] / n0[i] : 0.0;
    const double p = std::clamp(phi[i], 0.0, 1.0);
    if (n0[i] > 0) var_mean_phi += p * (1.0 - p) / n0[i];
  }
  var_mean_phi /= static_cast<double>(no * no);
  return {mapping::mixing_index(phi), std::sqrt(var_mean_phi) / (1.0 - 1.0 / static_cast<double>(no))};
}

// M after each grain's n-th pass, from the DEM's own pass records and measured
// as the map measures it (boxes in x): x_0 is where the grain started (its
// first pass's entry), x_n its exit after pass n. phi_i compares the grains
// that have made n passes with where the same grains started, so a
// shrinking population does not read as mixing. Grains cycle at different
// rates (short paths over flowing orifices, long ones near walls and closed
// valves), so the grains that have made many passes are a biased sample:
// the series stops where fewer than 80 % of the grains (or 50) have made n
// (in the 8-cycle controlled run 68 % had made 8 passes, and their M was
// 0.31 against 0.24 predicted; through 7 passes, 84 %, the two agree).
void dem_mixing_per_pass(const mapping::PassFile& f, const std::vector<GrainPasses>& grains,
                         const mapping::MixingSetup& setup, int max_n, MapComparison& r) {
  for (int n = 0; n <= max_n; ++n) {
    const auto xs = positions_after(f, grains, n);
    if (xs.size() < 50 || 5 * xs.size() < 4 * grains.size()) break;
    const auto [M, err] = mixing_from_counts(box_counts(xs, setup), box_counts(xs, setup, true));
    r.M_dem.push_back(M);
    r.M_dem_err.push_back(err);
    r.dem_grains.push_back(xs.size());
  }
}

// The state kernels' steppers (steppers[a] for statistics.states[a]), with
// the pooled kernel's columns where a state saw too few samples; learned
// only when the samples have more than one state (else steppers is empty).
struct StateSteppers {
  mapping::StateStatistics statistics;
  std::vector<mapping::KernelStepper> steppers;
  std::size_t replaced_columns = 0;
};
StateSteppers state_steppers(const std::vector<mapping::MapSample>& samples, const mapping::TransferKernel& pooled,
                             const MapComparisonDef& def) {
  StateSteppers s;
  s.statistics = mapping::state_statistics(samples);
  if (s.statistics.states.size() < 2) return s;
  for (const mapping::TransferKernel& k : mapping::learn_state_kernels_with_fallback(
           samples, {pooled.cells, pooled.width}, pooled, def.min_state_column_samples, &s.replaced_columns))
    s.steppers.emplace_back(k);
  return s;
}

// The map's prediction from the DEM's own state after pass K: every grain's
// x_K, repeated `replicas` times (so the map's own sampling noise is small
// against the DEM's), moved by `pooled` one cycle at a time. M(n) for
// n = K..max_n uses the DEM's starting counts, so M(K) equals the DEM's.
// With by_state (state kernels learned), each tracer's n-th cycle moves
// with the kernel of the state its grain's own n-th pass had in the DEM; a
// grain that has not made n passes, or whose pass has a state no kernel was
// learned for, moves with `pooled`.
std::vector<double> predict_from_dem(const mapping::TracerStepper& pooled, const mapping::PassFile& f,
                                     const std::vector<GrainPasses>& grains, const mapping::MixingSetup& setup, int K,
                                     int max_n, std::size_t tracers, std::uint64_t seed,
                                     const StateSteppers* by_state = nullptr) {
  std::vector<double> M(max_n + 1, std::numeric_limits<double>::quiet_NaN());
  std::vector<const GrainPasses*> started;  // the grains positions_after(K) keeps, in its order
  for (const GrainPasses& g : grains)
    if (static_cast<int>(g.passes.size()) >= std::max(K, 1)) started.push_back(&g);
  const auto start = positions_after(f, grains, K);
  if (start.empty()) return M;
  const std::size_t replicas = std::max<std::size_t>(1, tracers / start.size());
  std::vector<double> n0 = box_counts(start, setup, true);  // the same grains where they started
  for (double& v : n0) v *= static_cast<double>(replicas);
  std::vector<GrainAt> moved;
  std::vector<const GrainPasses*> grain_of;
  for (std::size_t rep = 0; rep < replicas; ++rep)
    for (std::size_t k = 0; k < start.size(); ++k) {
      moved.push_back({std::clamp(start[k].x, 0.0, pooled.width()), start[k].x_start, start[k].color});
      grain_of.push_back(started[k]);
    }
  const std::size_t kernels = by_state ? by_state->steppers.size() : 0;
  std::mt19937_64 rng(seed);
  std::vector<std::vector<std::size_t>> group(kernels + 1);  // tracers per state kernel; the last: pooled
  std::vector<double> x;
  for (int n = K; n <= max_n; ++n) {
    if (n > K) {
      for (auto& members : group) members.clear();
      for (std::size_t t = 0; t < moved.size(); ++t) {
        const GrainPasses& g = *grain_of[t];
        int a = -1;
        if (kernels > 0 && static_cast<int>(g.passes.size()) >= n)  // its n-th pass: index n - 1
          a = by_state->statistics.index_of(f.passes[g.passes[n - 1]].state);
        group[a >= 0 ? static_cast<std::size_t>(a) : kernels].push_back(t);
      }
      for (std::size_t a = 0; a <= kernels; ++a) {
        if (group[a].empty()) continue;
        x.resize(group[a].size());
        for (std::size_t i = 0; i < x.size(); ++i) x[i] = moved[group[a][i]].x;
        const mapping::TracerStepper& stepper = a < kernels ? by_state->steppers[a] : pooled;
        stepper.advance(x, static_cast<std::size_t>(n - 1), rng);
        for (std::size_t i = 0; i < x.size(); ++i) moved[group[a][i]].x = x[i];
      }
    }
    M[n] = mixing_from_counts(box_counts(moved, setup), n0).first;
  }
  return M;
}

// One sample per complete pass that began at the free surface (a first
// pass began inside the fill and is not a cycle of the map); with
// learn_passes = K only each grain's passes 2..K+1 (the first cycles).
// A sample maps the previous exit to this exit: the grain settles on the
// surface within silo.settle_search of where it left, and that shift is
// part of the cycle the map must reproduce.
std::vector<mapping::MapSample> samples_of(const mapping::PassFile& passes,
                                           const std::vector<std::vector<std::size_t>>& by_grain, int learn_passes,
                                           double L) {
  std::vector<mapping::MapSample> samples;
  for (const auto& ks : by_grain) {
    for (std::size_t o = 0; o < ks.size(); ++o) {
      const std::size_t k = ks[o];
      if (passes.first[k]) continue;
      if (learn_passes > 0 && static_cast<int>(o) > learn_passes) break;
      const double from = o > 0 ? passes.passes[ks[o - 1]].x_exit : passes.passes[k].x_entry;
      samples.push_back({std::clamp(from, 0.0, L), std::clamp(passes.passes[k].x_exit, 0.0, L),
                         passes.passes[k].state});
    }
  }
  return samples;
}

// The standard error of M_kernel(n) - M_dem(n) from a bootstrap over grains:
// each resample draws the grains with replacement, with all their passes,
// learns its own kernel from them and sets its prediction beside its own
// DEM M. It holds both the DEM's sampling error and the error of a map
// learned from the same finite run, and their correlation; M_dem_err holds
// only the first.
// With by_state, the same for the state-conditioned prediction (second).
struct BootstrapErrors {
  std::vector<double> kernel, state;
};
// The sample standard deviation per cycle of the differences summed in sum, sum_sq over count resamples.
std::vector<double> standard_deviations(const std::vector<double>& sum, const std::vector<double>& sum_sq,
                                        const std::vector<int>& count) {
  std::vector<double> err(sum.size(), std::numeric_limits<double>::quiet_NaN());
  for (std::size_t n = 0; n < sum.size(); ++n)
    if (count[n] > 1) {
      const double mean = sum[n] / count[n];
      err[n] = std::sqrt(std::max(0.0, (sum_sq[n] - count[n] * mean * mean) / (count[n] - 1)));
    }
  return err;
}
BootstrapErrors bootstrap_difference_error(const MapComparisonDef& def, const mapping::PassFile& passes,
                                           const std::vector<std::vector<std::size_t>>& by_grain,
                                           const mapping::MixingSetup& setup, double L, int K, bool by_state) {
  const std::size_t cycles = static_cast<std::size_t>(def.cycles) + 1;
  std::vector<double> sum(cycles, 0.0), sum_sq(cycles, 0.0), sum_s(cycles, 0.0), sum_sq_s(cycles, 0.0);
  std::vector<int> count(cycles, 0), count_s(cycles, 0);
  std::mt19937_64 rng(def.seed ^ 0x9e3779b97f4a7c15ull);
  std::uniform_int_distribution<std::size_t> pick(0, by_grain.size() - 1);
  const std::size_t tracers = std::max<std::size_t>(100, def.tracers / 10);  // the map's own noise stays small
  for (int b = 0; b < def.bootstrap; ++b) {
    std::vector<std::vector<std::size_t>> drawn(by_grain.size());
    for (auto& g : drawn) g = by_grain[pick(rng)];
    const std::vector<mapping::MapSample> samples = samples_of(passes, drawn, def.learn_passes, L);
    if (samples.size() < 100) continue;
    const mapping::TransferKernel kernel = mapping::learn_kernel(samples, {def.cells, L});
    const std::vector<GrainPasses> grains = grains_with_start(passes, drawn);
    MapComparison dem;
    dem_mixing_per_pass(passes, grains, setup, def.cycles, dem);
    const std::vector<double> M = predict_from_dem(mapping::KernelStepper(kernel), passes, grains, setup, K,
                                                   def.cycles, tracers, def.seed + 1 + static_cast<std::uint64_t>(b));
    for (std::size_t n = 0; n < std::min(cycles, dem.M_dem.size()); ++n) {
      if (!std::isfinite(M[n])) continue;
      const double d = M[n] - dem.M_dem[n];
      sum[n] += d, sum_sq[n] += d * d, ++count[n];
    }
    if (!by_state) continue;
    const StateSteppers st = state_steppers(samples, kernel, def);
    const std::vector<double> Ms = predict_from_dem(mapping::KernelStepper(kernel), passes, grains, setup, K, def.cycles,
                                                    tracers, def.seed + 7919 + static_cast<std::uint64_t>(b), &st);
    for (std::size_t n = 0; n < std::min(cycles, dem.M_dem.size()); ++n) {
      if (!std::isfinite(Ms[n])) continue;
      const double d = Ms[n] - dem.M_dem[n];
      sum_s[n] += d, sum_sq_s[n] += d * d, ++count_s[n];
    }
  }
  BootstrapErrors e;
  e.kernel = standard_deviations(sum, sum_sq, count);
  if (by_state) e.state = standard_deviations(sum_s, sum_sq_s, count_s);
  return e;
}

}  // namespace

// with_states: the pass states get the run's jams (and, with a window, its valves) from events.jsonl.
MultipassRun load_multipass_run(const std::string& run_dir, const std::string& who, bool with_states,
                                double state_window) {
  const fs::path dir(run_dir);
  std::ifstream sin(dir / "summary.json");
  if (!sin) throw InputError(fmt::format("{}: no summary.json in '{}' (is it a finished run?)", who, run_dir));
  MultipassRun run;
  run.summary = nlohmann::json::parse(sin);
  const auto& silo = run.summary.at("scene").at("silo");
  if (silo.at("feed") != "multipass")
    throw InputError(fmt::format("{}: '{}' is a {} run; the map is learned from multipass pass records", who,
                                 run_dir, silo.at("feed").get<std::string>()));
  const SceneGeometry scene_geometry = scene_geometry_from_json(run.summary.at("scene"), run_dir);
  run.geometry = scene_geometry.silo;
  if (run.geometry.uncolored_strip() > 0.0)
    throw InputError(fmt::format("{}: '{}' has silo.band_layout = \"centered\" with uncoloured strips by the walls; "
                                 "the multipass analyses (the map's tracers, M per cycle and per drop) assume "
                                 "contiguous bands over the whole width (mapping::bands_between_orifices)",
                                 who, run_dir));
  run.box_width = scene_geometry.mixing.box_width;
  if (!fs::exists(dir / "passes.csv"))
    throw InputError(fmt::format("{}: '{}' has no passes.csv (observe.passes was false)", who, run_dir));
  run.passes = mapping::read_passes_csv_file((dir / "passes.csv").string());
  // Jams are in the events only when the run detected them (observe.events); events.jsonl is always written.
  const bool detected = run.summary.at("scene").value("observe", nlohmann::json::object()).value("events", true);
  if (with_states && detected && fs::exists(dir / "events.jsonl")) {
    pass_states_from_events(run.passes, arches::read_events_file((dir / "events.jsonl").string()), state_window);
    run.jams_in_states = true;
  }
  return run;
}

CycleMixing mixing_per_cycle(const std::string& run_dir, int max_cycles) {
  const MultipassRun run = load_multipass_run(run_dir, "mixing per cycle");
  const mapping::MixingSetup setup{run.geometry, mapping::bands_between_orifices(run.geometry), run.box_width};
  const auto grains = grains_with_start(run.passes, mapping::passes_by_grain(run.passes.passes));
  MapComparison r;
  dem_mixing_per_pass(run.passes, grains, setup, max_cycles, r);
  return {r.M_dem, r.M_dem_err, r.dem_grains};
}

namespace {

// mixing_per_drop on a run already read (map learn has it).
CycleMixing mixing_per_drop_of(const MultipassRun& run, const std::string& run_dir, double drop_per_cycle,
                               int max_cycles) {
  if (!(drop_per_cycle > 0.0) || !std::isfinite(drop_per_cycle))
    throw InputError(fmt::format("mixing per drop: drop_per_cycle = {} d; need a finite drop > 0", drop_per_cycle));
  const DropClock clock = read_drop_clock(run_dir);
  const mapping::MixingSetup setup{run.geometry, mapping::bands_between_orifices(run.geometry), run.box_width};
  const auto grains = grains_with_start(run.passes, mapping::passes_by_grain(run.passes.passes));
  std::vector<std::vector<double>> exit_drops(grains.size());
  for (std::size_t g = 0; g < grains.size(); ++g)
    for (std::size_t k : grains[g].passes) exit_drops[g].push_back(clock.at(run.passes.passes[k].t_exit));
  // The fill's grains that never left have no pass: they count where they started,
  // or a valve that holds grains back would hide them.
  std::vector<GrainAt> never_left;
  for (const FillGrain& g : fill_grains_never_left(run_dir, run.passes, "mixing per drop"))
    never_left.push_back({g.x, g.x, g.color});
  CycleMixing out;
  for (int n = 0; n <= max_cycles && n * drop_per_cycle <= clock.drop.back() + 1e-9; ++n) {
    std::vector<GrainAt> xs = never_left;
    for (std::size_t g = 0; g < grains.size(); ++g) {
      const auto& ks = grains[g].passes;
      const double x0 = run.passes.passes[ks.front()].x_entry;
      double x = x0;
      for (std::size_t o = 0; o < ks.size() && exit_drops[g][o] <= n * drop_per_cycle; ++o)
        x = run.passes.passes[ks[o]].x_exit;
      xs.push_back({x, x0, grains[g].color});
    }
    const auto [M, err] = mixing_from_counts(box_counts(xs, setup), box_counts(xs, setup, true));
    out.M.push_back(M);
    out.M_err.push_back(err);
    out.grains.push_back(xs.size());
  }
  return out;
}

}  // namespace

MapComparison compare_map_with_dem(const MapComparisonDef& def) {
  def.validate();
  const MultipassRun run = load_multipass_run(def.run_dir, "map learn", !def.kernel_only, def.state_window);
  const nlohmann::json& summary = run.summary;
  const dem::SiloGeometry& geometry = run.geometry;
  const double L = geometry.width();
  const double box_width = run.box_width;

  MapComparison r;
  r.width = L;
  r.dem_wall_s = summary.value("wall_s", 0.0);
  const mapping::PassFile& passes = run.passes;
  const double grains = summary.value("grains", 0.0);
  if (grains > 0) r.dem_cycles = static_cast<double>(passes.passes.size()) / grains;

  const auto t_learn = std::chrono::steady_clock::now();
  const std::vector<std::vector<std::size_t>> by_grain = mapping::passes_by_grain(passes.passes);
  const std::vector<mapping::MapSample> samples = samples_of(passes, by_grain, def.learn_passes, L);
  if (samples.size() < 100)
    throw InputError(fmt::format("map learn: only {} complete passes in '{}'; run longer (at least a few hundred)",
                                 samples.size(), def.run_dir));
  r.samples = samples.size();
  r.learned_samples = samples;
  r.learned_from = def.learn_passes > 0 ? fmt::format("passes 2..{} of each grain", def.learn_passes + 1)
                                        : "all passes but each grain's first";

  r.kernel = mapping::learn_kernel(samples, {def.cells, L});
  const mapping::MixingSetup setup{geometry, mapping::bands_between_orifices(geometry), box_width};
  const std::vector<GrainPasses> grains_list = grains_with_start(passes, by_grain);
  r.start_cycle = def.start_cycle > 0 ? def.start_cycle : std::max(1, def.learn_passes);
  if (def.kernel_only) {
    r.map_learn_s = seconds_since(t_learn);
    dem_mixing_per_pass(passes, grains_list, setup, def.cycles, r);
    const auto t_iter = std::chrono::steady_clock::now();
    r.M_kernel = predict_from_dem(mapping::KernelStepper(r.kernel), passes, grains_list, setup, r.start_cycle,
                                  def.cycles, def.tracers, def.seed);
    r.map_iterate_s = seconds_since(t_iter);
    if (def.bootstrap > 0)
      r.M_kernel_dem_err = bootstrap_difference_error(def, passes, by_grain, setup, L, r.start_cycle, false).kernel;
    return r;
  }
  r.spectrum = mapping::transfer_spectrum(r.kernel);
  r.refinement = mapping::refinement_check(samples, {std::max(10, def.cells / 4), L});
  mapping::SampleLyapunovOptions lopt;
  lopt.by_state = false;
  r.lyapunov = mapping::lyapunov_from_samples(samples, lopt);
  mapping::PairSeparationOptions popt;
  popt.cycles = std::min(def.cycles, 5);
  r.pairs = mapping::pair_separation(passes.passes, passes.first, L, popt);
  std::unique_ptr<mapping::SmoothMapStepper> smooth;
  try {
    const mapping::SmoothMap F = mapping::SmoothMap::fit(samples);
    smooth = std::make_unique<mapping::SmoothMapStepper>(mapping::TabulatedMap::from(F, 0.0, L), L, true);
  } catch (const InputError& e) {
    r.warnings.push_back(std::string("smooth map not fitted: ") + e.what());
  }
  r.map_learn_s = seconds_since(t_learn);

  dem_mixing_per_pass(passes, grains_list, setup, def.cycles, r);
  // The first pass starts inside the fill, not at the surface, so it is no
  // cycle of the map: predictions start from the DEM's state after pass K.
  const auto t_iter = std::chrono::steady_clock::now();
  r.M_kernel = predict_from_dem(mapping::KernelStepper(r.kernel), passes, grains_list, setup, r.start_cycle, def.cycles,
                                def.tracers, def.seed);
  if (smooth)
    r.M_smooth = predict_from_dem(*smooth, passes, grains_list, setup, r.start_cycle, def.cycles, def.tracers, def.seed);
  r.map_iterate_s = seconds_since(t_iter);
  r.jams_in_states = run.jams_in_states;
  r.mechanisms = pass_mechanisms(passes, setup.band_edges);
  // The paper's own cycle: a mean drop of the column's height ("v_z dt / d = 80 d" at H = 80 d).
  r.drop_per_cycle = summary.at("scene").at("silo").at("fill_height");
  if (fs::exists(fs::path(def.run_dir) / "snapshots" / "silo_initial.dump")) {
    const CycleMixing by_drop = mixing_per_drop_of(run, def.run_dir, r.drop_per_cycle, def.cycles);
    r.M_drop = by_drop.M;
    r.M_drop_err = by_drop.M_err;
  }
  const StateSteppers st = state_steppers(samples, r.kernel, def);
  r.states = st.statistics.states;
  r.state_samples = st.statistics.counts;
  const bool by_state = !st.steppers.empty();
  if (by_state) {
    r.state_replaced_columns = st.replaced_columns;
    r.M_state = predict_from_dem(mapping::KernelStepper(r.kernel), passes, grains_list, setup, r.start_cycle,
                                 def.cycles, def.tracers, def.seed, &st);
  }
  if (def.bootstrap > 0) {  // after the timing: the cost of the map is that of one
    BootstrapErrors e = bootstrap_difference_error(def, passes, by_grain, setup, L, r.start_cycle, by_state);
    r.M_kernel_dem_err = std::move(e.kernel);
    r.M_state_dem_err = std::move(e.state);
  }
  return r;
}

MapError map_error(const std::vector<double>& M_map, const std::vector<double>& M_dem,
                   const std::vector<double>& M_dem_err, int first) {
  MapError e;
  double z2 = 0.0;
  const std::size_t n = std::min({M_map.size(), M_dem.size(), M_dem_err.size()});
  for (std::size_t k = static_cast<std::size_t>(std::max(first, 0)); k < n; ++k) {
    if (!std::isfinite(M_map[k])) continue;
    const double d = std::abs(M_map[k] - M_dem[k]);
    const double z = M_dem_err[k] > 0 ? d / M_dem_err[k] : std::numeric_limits<double>::infinity();
    e.max_abs = std::max(e.max_abs, d);
    e.max_z = std::max(e.max_z, z);
    z2 += z * z;
    ++e.cycles;
  }
  if (e.cycles > 0) e.rms_z = std::sqrt(z2 / e.cycles);
  return e;
}

double DropClock::at(double time) const {
    const auto it = std::upper_bound(t.begin(), t.end(), time);
    if (it == t.begin()) return drop.front();
    if (it == t.end()) return drop.back();
    const std::size_t k = static_cast<std::size_t>(it - t.begin());
    const double f = (time - t[k - 1]) / (t[k] - t[k - 1]);
    return drop[k - 1] + f * (drop[k] - drop[k - 1]);
}

DropClock read_drop_clock(const std::string& run_dir) {
  const CurveData c = read_curve_csv((fs::path(run_dir) / "mixing.csv").string(), "t");
  DropClock clock;
  for (std::size_t k = 0; k < c.value.size(); ++k) {
    // The run's last sample may be written twice (the end of the discharge repeats it).
    if (!clock.t.empty() && c.value[k] == clock.t.back() && c.drop[k] == clock.drop.back()) continue;
    clock.t.push_back(c.value[k]);
    clock.drop.push_back(c.drop[k]);
  }
  if (clock.t.size() < 2)
    throw InputError(fmt::format("'{}' mixing.csv has {} rows; need the discharge's (t, drop) rows",
                                 run_dir, clock.t.size()));
  for (std::size_t k = 1; k < clock.t.size(); ++k)
    if (!(clock.t[k] > clock.t[k - 1]))
      throw InputError(fmt::format("'{}' mixing.csv: t does not increase at data row {}", run_dir, k + 1));
  return clock;
}

std::vector<FillGrain> fill_grains_never_left(const std::string& run_dir, const mapping::PassFile& passes,
                                              const std::string& who) {
  const fs::path initial = fs::path(run_dir) / "snapshots" / "silo_initial.dump";
  if (!fs::exists(initial))
    throw InputError(fmt::format("{}: '{}' has no snapshots/silo_initial.dump; the fill's grains that never left "
                                 "are read from it",
                                 who, run_dir));
  const dem::Snapshot start = dem::read_lammps_dump_file(initial.string());
  if (!start.has_color)
    throw InputError(fmt::format("{}: '{}' snapshots/silo_initial.dump has no color column", who, run_dir));
  std::set<std::int64_t> left;
  for (const auto& p : passes.passes) left.insert(p.id);
  std::vector<FillGrain> out;
  for (std::size_t i = 0; i < start.id.size(); ++i)
    if (start.type[i] == 1 && !left.count(start.id[i])) out.push_back({start.position[i][0], start.color[i]});
  return out;
}

CycleMixing mixing_per_drop(const std::string& run_dir, double drop_per_cycle, int max_cycles) {
  return mixing_per_drop_of(load_multipass_run(run_dir, "mixing per drop"), run_dir, drop_per_cycle, max_cycles);
}

}  // namespace jamix::study
