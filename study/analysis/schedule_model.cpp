#include "jamix/study/analysis/schedule_model.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <limits>
#include <random>


#include "jamix/dem/errors.hpp"
#include "jamix/study/analysis/map_compare.hpp"

namespace jamix::study {

namespace fs = std::filesystem;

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

}  // namespace

LearnedScheduleModel learn_schedule_model(const ScheduleModelDef& def) {
  def.validate();
  LearnedScheduleModel out;
  struct RunPasses {
    std::vector<std::vector<TimedPass>> by_grain;  // after resampling
    std::vector<double> never_left_x;              // [d] fill grains with no pass (after resampling)
    double drop_end = 0.0, t_end = 0.0;
  };
  std::vector<RunPasses> data;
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
    RunPasses rp;
    rp.drop_end = clock.drop.back();
    rp.t_end = clock.t.back();
    const auto groups = mapping::passes_by_grain(run.passes.passes);
    std::vector<std::size_t> pick(groups.size());
    for (std::size_t g = 0; g < groups.size(); ++g) pick[g] = g;
    if (def.resample_seed != 0 && !groups.empty()) {
      std::mt19937_64 rng(def.resample_seed * 1000003ULL + r);
      std::uniform_int_distribution<std::size_t> draw(0, groups.size() - 1);
      for (auto& p : pick) p = draw(rng);
    }
    // The fill's grains without a pass never left: their first passes are censored.
    std::vector<double> stayed;
    for (const FillGrain& g : fill_grains_never_left(dir, run.passes, "schedule model")) stayed.push_back(g.x);
    // Resampled with the grains: as many of them, drawn with replacement.
    if (def.resample_seed != 0 && !stayed.empty()) {
      std::mt19937_64 rng(def.resample_seed * 1000003ULL + r + 500);
      std::uniform_int_distribution<std::size_t> draw(0, stayed.size() - 1);
      for (std::size_t k = 0; k < stayed.size(); ++k) rp.never_left_x.push_back(stayed[draw(rng)]);
    } else {
      rp.never_left_x = stayed;
    }
    for (std::size_t g : pick) {
      std::vector<TimedPass> ps;
      for (std::size_t o = 0; o < groups[g].size(); ++o) {
        // A cycle runs from exit to exit: the move from the exit to where the grain settled on the
        // surface (within silo.settle_search) is part of it, as in map learn's samples.
        const auto& p = run.passes.passes[groups[g][o]];
        const double from = o > 0 ? run.passes.passes[groups[g][o - 1]].x_exit : p.x_entry;
        ps.push_back({from, p.x_exit, clock.at(p.t_entry), clock.at(p.t_exit), run.passes.first[groups[g][o]]});
      }
      rp.by_grain.push_back(std::move(ps));
    }
    data.push_back(std::move(rp));
  }

  // H_c: the mean drop of a surface pass over every state's passes.
  double sum = 0.0;
  std::size_t count = 0;
  for (std::size_t r = 0; r < data.size(); ++r) {
    double s_r = 0.0;
    std::size_t n_r = 0;
    for (const auto& g : data[r].by_grain)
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
    std::vector<mapping::MapSample> surface, first;
    std::vector<double> drop_sum(def.cells, 0.0), first_drop_sum(def.cells, 0.0), still_in(def.cells, 0.0);
    auto cell_of = [&](double x) {
      return std::clamp(static_cast<int>(std::floor(x / L * def.cells)), 0, def.cells - 1);
    };
    for (const auto& g : data[r].by_grain)
      for (const auto& p : g) {
        const mapping::MapSample s{std::clamp(p.x_from, 0.0, L), std::clamp(p.x_exit, 0.0, L), def.runs[r].state};
        if (p.first) {
          first.push_back(s);
          first_drop_sum[cell_of(s.x)] += p.drop_exit;
        } else if (p.drop_exit >= warm) {
          surface.push_back(s);
          drop_sum[cell_of(s.x)] += p.drop_exit - p.drop_entry;
        }
      }
    // The fill's grains that never left: censored first passes, each in at least the run's whole drop.
    for (double x : data[r].never_left_x) still_in[cell_of(x)] += 1.0;
    if (surface.empty() || first.empty())
      throw InputError(fmt::format("schedule model: '{}' has {} surface passes after the warm-up and {} first "
                                   "passes; need some of both",
                                   dir, surface.size(), first.size()));
    mapping::StateModel m;
    m.state = def.runs[r].state;
    m.kernel = mapping::learn_kernel(surface, grid);
    m.first_pass = mapping::learn_kernel(first, grid);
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

}  // namespace jamix::study
