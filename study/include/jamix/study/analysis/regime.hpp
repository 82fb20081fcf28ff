#pragma once
// The paper's random-mechanism regime, checked on one finished run
// (docs/jamming.md, issue 18). The paper: orifices of "D = 2 d" jam and unjam
// by themselves, "ensuring flow through at least two orifices at any point of
// time". A run shows that regime when, after its warm-up,
//   - it lasted at least `min_time`;
//   - no moment had every orifice jammed, by the jam detector (events.jsonl)
//     and by the exits alone (efflux.csv: no orifice with an exit in the last
//     `window`);
//   - at least two orifices were flowing for at least `min_p_ge2` of the time,
//     again by both sources (an orifice counts as flowing from efflux.csv when
//     it had an exit in the last `window`);
//   - at least `min_jams` jams and `min_unjams` unjams happened (events).
// The exits are read from `window` after the run's start at the earliest
// (before, no orifice can have had an exit that recently).
// Both sources are kept because they can disagree: the detector calls an
// orifice jammed when an arch closes it, the exits only when nothing has come
// out for `window` tau.
//
//   jamix regime RUN_DIR... [--warmup T]

#include <iosfwd>
#include <string>
#include <vector>

#include "jamix/arches/jamstats.hpp"

namespace jamix::study {

struct RegimeCriteria {
  double min_time = 300.0;   ///< [tau] run time after the warm-up
  double window = 5.0;       ///< [tau] efflux.csv: an orifice flows if it had an exit this recently
  double min_p_ge2 = 0.95;   ///< least fraction of the time with >= 2 orifices flowing
  long min_jams = 10;        ///< least jams after the warm-up
  long min_unjams = 10;      ///< least unjams after the warm-up
  double warmup = -1.0;      ///< [tau] statistics begin this long after the start; < 0: the run's jamming.warmup
};

struct RegimeCheck {
  std::string run;
  double t_from = 0.0, t_end = 0.0;  ///< [tau] the window the check covers
  long jams = 0, unjams = 0;         ///< after the warm-up (events.jsonl)
  double p_flowing_ge2 = 0.0;        ///< events.jsonl: fraction of the time with >= 2 orifices flowing
  double p_exits_ge2 = 0.0;          ///< efflux.csv: the same, an exit in the last `window` meaning flowing
  double all_jammed_time = 0.0;      ///< [tau] events.jsonl: time with no orifice flowing
  double no_exit_time = 0.0;         ///< [tau] efflux.csv: time with no orifice's exit in the last `window`
  double exits_ge2_time = 0.0;       ///< [tau] efflux.csv: time with >= 2 orifices' exits in the last `window` ...
  double exits_sampled_time = 0.0;   ///< [tau] ... of this much sampled (p_exits_ge2 is their ratio; pools add them)

  bool long_enough = false, never_all_jammed = false, two_flowing = false, enough_jams = false;
  /// Every criterion holds.
  bool met() const { return long_enough && never_all_jammed && two_flowing && enough_jams; }
};

/// From efflux alone, sampled every 0.05 tau over [t_from, t_end]: element m
/// is the time during which exactly m orifices had an exit within the last
/// `window` tau (m = 0 .. the number of orifices).
std::vector<double> time_by_recent_exits(const arches::RunRecord& run, double t_from, double t_end, double window);

/// Checks one run (events and efflux already read, e.g. by arches::read_run_dir).
RegimeCheck check_regime(const arches::RunRecord& run, const RegimeCriteria& criteria);

/// `jamix regime`: one Markdown row per run folder, each criterion with its
/// figure from both sources; a last line says how many runs met all of them.
/// Returns 0 (a run outside the regime is a result, not an error).
int regime_command(const std::vector<std::string>& dirs, const RegimeCriteria& criteria, std::ostream& out);

}  // namespace jamix::study
