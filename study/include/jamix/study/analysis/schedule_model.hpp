#pragma once
// The schedule model (mapping/schedule.hpp) learned from multipass runs,
// each held in one valve state: the kernels, the pass rates per unit of mean
// drop, the drop rate, and the mean drop of a pass. `jamix design` learns it
// from its training runs (study/sweeps/design.hpp).
#include <cstdint>
#include <string>
#include <vector>

#include "jamix/mapping/iteration.hpp"
#include "jamix/mapping/schedule.hpp"

namespace jamix::study {

/// A finished multipass run held in one valve state for its whole discharge.
struct StateRun {
  std::uint32_t state = 0;  ///< bit k-1 set when orifice k was closed
  std::string run_dir;
};

struct ScheduleModelDef {
  std::vector<StateRun> runs;  ///< one per state, distinct states, one silo
  int cells = 40;              ///< [-] kernel cells over the silo width
  /// [-] Surface passes that end before this many mean pass drops (H_c) of
  /// the discharge are left out: the flow is still settling into its state.
  double warmup_cycles = 1.0;
  /// 0: the passes as recorded. Otherwise a bootstrap resample: each run's
  /// grains drawn with replacement (seeded by this value and the run's
  /// index), all of a drawn grain's passes taken, so the spread over seeds is
  /// the model's sampling error with each grain's passes kept together.
  std::uint64_t resample_seed = 0;

  void validate() const;
};

struct LearnedScheduleModel {
  mapping::ScheduleModel model;      ///< states in the order of def.runs
  mapping::MixingSetup setup;        ///< the runs' silo, bands between orifices, their box width
  std::vector<std::size_t> samples;  ///< [-] surface passes learned from, per state
  std::vector<std::size_t> first_samples;  ///< [-] first passes (from the fill), per state
  std::vector<double> mean_pass_drop;      ///< [d] mean drop of a surface pass, per state (H_c pools them)
  std::vector<double> drop_span;           ///< [d] drop over which each state's surface passes were counted
};

/// Reads each run (summary.json, passes.csv, mixing.csv for the drop at each
/// time, snapshots/silo_initial.dump for the fill's grains that never left)
/// and learns the model. Throws InputError naming the run for a run
/// that is not multipass, a different silo, no passes after the warm-up, or
/// a drop that never reaches warmup_cycles + 1 pass drops.
LearnedScheduleModel learn_schedule_model(const ScheduleModelDef& def);

/// The models of resample seeds 1..count (each as learn_schedule_model with
/// that resample_seed), the runs read once for all of them.
std::vector<mapping::ScheduleModel> resampled_schedule_models(const ScheduleModelDef& def, int count);

}  // namespace jamix::study
