#include "jamix/study/analysis/schedule_model.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "jamix/dem/errors.hpp"
#include "jamix/study/analysis/map_compare.hpp"

namespace jamix::study {

void ScheduleModelDef::validate() const {
  if (runs.empty()) throw InputError("schedule model: no runs; need one multipass run per valve state");
  for (std::size_t a = 0; a < runs.size(); ++a)
    for (std::size_t b = a + 1; b < runs.size(); ++b)
      if (runs[a].state == runs[b].state)
        throw InputError(fmt::format("schedule model: runs '{}' and '{}' are both state {}; one run per state",
                                     runs[a].run_dir, runs[b].run_dir, mapping::state_name(runs[a].state)));
  if (cells < 4 || cells > 2000)
    throw InputError(fmt::format("schedule model: cells = {}; need 4 <= cells <= 2000", cells));
  if (!(warmup_cycles >= 0.0) || !std::isfinite(warmup_cycles))
    throw InputError(fmt::format("schedule model: warmup_cycles = {}; need a finite value >= 0", warmup_cycles));
}

namespace {

// One pass with its drops at entry and exit.
struct TimedPass {
  double x_from, x_exit, drop_entry, drop_exit;  // x_from: the previous exit (the fill position for a first pass)
  bool first;
};

// A training run as read: its grains' passes in drop, and the fill's grains that never left.
struct LoadedRun {
  std::vector<std::vector<TimedPass>> by_grain;  // grains in increasing id, passes in time order
  std::vector<double> never_left_x;              // [d] fill grains with no pass
  double drop_end = 0.0, t_end = 0.0;            // [d], [tau] the run's last sample
};

struct LoadedRuns {
  mapping::MixingSetup setup;
  std::vector<LoadedRun> runs;  // as def.runs
};

// Reads every run once (summary.json, passes.csv, mixing.csv, snapshots/silo_initial.dump).
LoadedRuns load_runs(const ScheduleModelDef& def) {
  LoadedRuns out;
  for (std::size_t r = 0; r < def.runs.size(); ++r) {
    const std::string& dir = def.runs[r].run_dir;
    const MultipassRun run = load_multipass_run(dir, "schedule model");
    const mapping::MixingSetup setup{run.geometry, mapping::bands_between_orifices(run.geometry), run.box_width};
    if (r == 0) {
      out.setup = setup;
    } else {
      const auto& g0 = out.setup.geometry;
      const auto& g = run.geometry;
      if (g.orifices != g0.orifices || g.orifice_width != g0.orifice_width || g.spacing != g0.spacing ||
          g.edge != g0.edge || run.box_width != out.setup.box_width)
        throw InputError(fmt::format("schedule model: '{}' is another silo than '{}' (orifices, widths, spacing, "
                                     "edge or box width differ); the states must be learned on one silo",
                                     dir, def.runs.front().run_dir));
    }
    const DropClock clock = read_drop_clock(dir);
    LoadedRun lr;
    lr.drop_end = clock.drop.back();
    lr.t_end = clock.t.back();
    for (const auto& group : mapping::passes_by_grain(run.passes.passes)) {
      std::vector<TimedPass> ps;
      for (std::size_t o = 0; o < group.size(); ++o) {
        // A cycle runs from exit to exit: the move from the exit to where the grain settled on the
        // surface (within silo.settle_search) is part of it, as in map learn's samples.
        const auto& p = run.passes.passes[group[o]];
        const double from = o > 0 ? run.passes.passes[group[o - 1]].x_exit : p.x_entry;
        ps.push_back({from, p.x_exit, clock.at(p.t_entry), clock.at(p.t_exit), run.passes.first[group[o]]});
      }
      lr.by_grain.push_back(std::move(ps));
    }
    // The fill's grains without a pass never left: their first passes are censored.
    for (const FillGrain& g : fill_grains_never_left(dir, run.passes, "schedule model")) lr.never_left_x.push_back(g.x);
    out.runs.push_back(std::move(lr));
  }
  return out;
}

// A bootstrap resample of run `r`: its grains drawn with replacement (all of a drawn grain's passes), and
// as many grains that never left, drawn with replacement from those.
LoadedRun resample(const LoadedRun& run, std::uint64_t seed, std::size_t r) {
  LoadedRun out;
  out.drop_end = run.drop_end;
  out.t_end = run.t_end;
  if (!run.by_grain.empty()) {
    std::mt19937_64 rng(seed * 1000003ULL + r);
    std::uniform_int_distribution<std::size_t> draw(0, run.by_grain.size() - 1);
    for (std::size_t k = 0; k < run.by_grain.size(); ++k) out.by_grain.push_back(run.by_grain[draw(rng)]);
  }
  if (!run.never_left_x.empty()) {
    std::mt19937_64 rng(seed * 1000003ULL + r + 500);
    std::uniform_int_distribution<std::size_t> draw(0, run.never_left_x.size() - 1);
    for (std::size_t k = 0; k < run.never_left_x.size(); ++k) out.never_left_x.push_back(run.never_left_x[draw(rng)]);
  }
  return out;
}

LearnedScheduleModel learn(const ScheduleModelDef& def, const LoadedRuns& loaded) {
  LearnedScheduleModel out;
  out.setup = loaded.setup;
  const std::vector<LoadedRun>& data = loaded.runs;

  // H_c: the mean drop of a surface pass over every state's passes.
  double sum = 0.0;
  std::size_t count = 0;
  for (const LoadedRun& run : data) {
    double s_r = 0.0;
    std::size_t n_r = 0;
    for (const auto& g : run.by_grain)
      for (const auto& p : g)
        if (!p.first) s_r += p.drop_exit - p.drop_entry, ++n_r;
    out.mean_pass_drop.push_back(n_r ? s_r / n_r : NAN);
    sum += s_r, count += n_r;
  }
  if (count == 0)
    throw InputError("schedule model: no pass from the surface in any run; run the states long enough for grains to "
                     "cycle (several column heights of drop)");
  const double Hc = sum / static_cast<double>(count);
  out.model.cycle_drop = Hc;

  const double L = out.setup.geometry.width();
  const mapping::KernelOptions grid{def.cells, L};
  for (std::size_t r = 0; r < data.size(); ++r) {
    const std::string& dir = def.runs[r].run_dir;
    const double warm = def.warmup_cycles * Hc;
    const double span = data[r].drop_end - warm;
    if (!(data[r].drop_end >= warm + Hc))
      throw InputError(fmt::format("schedule model: '{}' discharged a mean drop of {:.3g} d; the warm-up ({} pass "
                                   "drops of {:.3g} d) and one pass more need {:.3g} d: run it longer",
                                   dir, data[r].drop_end, def.warmup_cycles, Hc, warm + Hc));
    // Each sample with the drop it adds to its start cell's sum: a surface pass's own drop, a first
    // pass's drop at exit (its start is the discharge's).
    std::vector<mapping::MapSample> surface, first;
    std::vector<double> surface_drop, first_drop;
    for (const auto& g : data[r].by_grain)
      for (const auto& p : g) {
        const mapping::MapSample s{std::clamp(p.x_from, 0.0, L), std::clamp(p.x_exit, 0.0, L), def.runs[r].state};
        if (p.first) {
          first.push_back(s);
          first_drop.push_back(p.drop_exit);
        } else if (p.drop_exit >= warm) {
          surface.push_back(s);
          surface_drop.push_back(p.drop_exit - p.drop_entry);
        }
      }
    if (surface.empty() || first.empty())
      throw InputError(fmt::format("schedule model: '{}' has {} surface passes after the warm-up and {} first "
                                   "passes; need some of both",
                                   dir, surface.size(), first.size()));
    mapping::StateModel m;
    m.state = def.runs[r].state;
    m.kernel = mapping::learn_kernel(surface, grid);
    m.first_pass = mapping::learn_kernel(first, grid);
    std::vector<double> drop_sum(def.cells, 0.0), first_drop_sum(def.cells, 0.0), still_in(def.cells, 0.0);
    for (std::size_t k = 0; k < surface.size(); ++k) drop_sum[m.kernel.cell_of(surface[k].x)] += surface_drop[k];
    for (std::size_t k = 0; k < first.size(); ++k) first_drop_sum[m.kernel.cell_of(first[k].x)] += first_drop[k];
    // The fill's grains that never left: censored first passes, each in at least the run's whole drop.
    for (double x : data[r].never_left_x) still_in[m.kernel.cell_of(x)] += 1.0;
    constexpr double kNever = std::numeric_limits<double>::infinity();
    for (int j = 0; j < def.cells; ++j) {
      const double nj = static_cast<double>(m.kernel.column_samples[j]);
      m.pass_drop.push_back(nj > 0 ? std::max(drop_sum[j] / nj, 1e-9) : kNever);
      // Exponential rate with censoring: (exit drops + the run's drop for each grain still in) / exits.
      const double fj = static_cast<double>(m.first_pass.column_samples[j]);
      m.first_pass_drop.push_back(fj > 0 ? std::max((first_drop_sum[j] + still_in[j] * data[r].drop_end) / fj, 1e-9)
                                         : kNever);
    }
    m.drop_rate = data[r].drop_end / data[r].t_end;
    out.model.states.push_back(std::move(m));
    out.samples.push_back(surface.size());
    out.first_samples.push_back(first.size());
    out.drop_span.push_back(span);
  }
  out.model.validate();
  return out;
}

LoadedRuns resampled(const LoadedRuns& loaded, std::uint64_t seed) {
  LoadedRuns out{loaded.setup, {}};
  for (std::size_t r = 0; r < loaded.runs.size(); ++r) out.runs.push_back(resample(loaded.runs[r], seed, r));
  return out;
}

}  // namespace

LearnedScheduleModel learn_schedule_model(const ScheduleModelDef& def) {
  def.validate();
  const LoadedRuns loaded = load_runs(def);
  return learn(def, def.resample_seed != 0 ? resampled(loaded, def.resample_seed) : loaded);
}

std::vector<mapping::ScheduleModel> resampled_schedule_models(const ScheduleModelDef& def, int count) {
  def.validate();
  const LoadedRuns loaded = load_runs(def);
  std::vector<mapping::ScheduleModel> out;
  for (int b = 1; b <= count; ++b) out.push_back(learn(def, resampled(loaded, static_cast<std::uint64_t>(b))).model);
  return out;
}

}  // namespace jamix::study
