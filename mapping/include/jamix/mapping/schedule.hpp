#pragma once
// Valve schedules on learned maps: what a schedule of valve states does to
// the mixing, predicted from one learned model per state, and the search
// for the schedule that mixes best (`jamix design`, docs/design.md).
//
// The model. A schedule is a periodic list of phases, each a valve state (a
// bitmask: bit k-1 set when orifice k is closed) held for a mean drop. The
// clock is the mean drop, as the controlled protocol's; window k is the drop
// [k H_c, (k+1) H_c), H_c the mean drop of a pass, and M after window n is
// what study::mixing_per_drop measures in the DEM (each grain where its last
// exit before a drop of n H_c put it, or in the fill if it has not left).
// Each state s was learned from a multipass DEM run held in s: its kernel
// P_s (where a pass from the surface that starts in cell j ends), its
// first-pass kernel P1_s (from the fill position to the first exit), and per
// cell the mean drop a pass lasts, D_s(j), and a grain's first pass from the
// fill, D1_s(j). The grains are two populations: those still on their first
// pass (in the fill) and those cycling. The model assumes a pass is moved by
// the state it ends in, each state's flow sets in at once when its phase
// begins, and a grain leaves at the rate 1/D of the state it is in. In
// window k, f_s(k) the share of the window in state s, a cycling grain of
// cell j leaves with probability
//     p(k, j) = min(1, sum_s f_s(k) H_c / D_s(j)),
// then by the mixture of the states' kernels weighted by their rates,
//     w_s(k, j) = (f_s(k) / D_s(j)) / sum_r f_r(k) / D_r(j),
// and otherwise stays; a fill grain the same with D1 and P1 (and then
// cycles). Fast switching (phases much shorter than H_c) gives every window
// the same mixture; slow switching the switched sequence of kernels. What it
// leaves out: the transient of the flow after a valve switches (piles
// collapsing into a newly opened orifice), and a second pass within one
// window (D < H_c counts as one).
#include <Eigen/Dense>
#include <cstdint>
#include <string>
#include <vector>

#include "jamix/mapping/iteration.hpp"
#include "jamix/mapping/kernel.hpp"

namespace jamix::mapping {

/// What one valve state does, learned from a run held in it.
struct StateModel {
  std::uint32_t state = 0;        ///< bit k-1 set when orifice k is closed
  TransferKernel kernel;          ///< P_s: passes from the surface, start cell -> end cell
  TransferKernel first_pass;      ///< P1_s: first passes, the fill position -> the first exit
  /// [d] D_s(j): mean drop a surface pass from cell j lasts; infinity where none was seen (no grain leaves).
  std::vector<double> pass_drop;
  /// [d] D1_s(j): mean drop to the first exit of the fill's grains in cell j (grains still
  /// in at the run's end count as censored: the exponential rate's estimate); infinity where none left.
  std::vector<double> first_pass_drop;
  double drop_rate = 0.0;         ///< [d/tau] mean drop per tau while in this state (the throughput)
};

/// One phase of a schedule.
struct SchedulePhase {
  int state = 0;      ///< index into ScheduleModel::states
  double drop = 0.0;  ///< [d] mean drop the phase lasts, > 0
};

/// A periodic valve schedule: the phases, repeated from drop 0.
struct ValveSchedule {
  std::vector<SchedulePhase> phases;
  double period() const;  ///< [d] sum of the phases' drops
};

struct ScheduleModel {
  std::vector<StateModel> states;  ///< distinct states, all on one grid
  double cycle_drop = 0.0;         ///< [d] H_c, the mean drop of a pass

  /// Throws InputError: at least one state, distinct states, one grid
  /// (cells and width) for every kernel and rate, rates >= 0 and finite,
  /// drop_rate > 0, cycle_drop > 0.
  void validate() const;
};

/// Throws InputError for an empty schedule, a phase drop that is not > 0 and
/// finite, or a state index outside [0, n_states).
void check_schedule(const ValveSchedule& schedule, std::size_t n_states);

/// f_s: the share of the drop window [a, b) (a < b) the schedule spends in
/// each of n_states states; they sum to 1.
std::vector<double> state_fractions(const ValveSchedule& schedule, std::size_t n_states, double a, double b);

/// What window k does to each population.
struct WindowTransfer {
  Eigen::MatrixXd cycling;    ///< column j: where the cycling grains of cell j are after the window (column-stochastic)
  Eigen::MatrixXd from_fill;  ///< column j: where the fill grains of cell j that leave in the window go (column sum p1(k, j))
  Eigen::VectorXd fill_stays; ///< 1 - p1(k, j): the fill grains of cell j still in after it
};
/// The windows k = 0..cycles-1, as the header says.
std::vector<WindowTransfer> schedule_windows(const ScheduleModel& model, const ValveSchedule& schedule, int cycles);

/// M(n), n = 0..cycles: every grain starts in the fill, the colours uniform
/// in their bands, and the windows move both populations.
MixingHistory schedule_mixing(const ScheduleModel& model, const ValveSchedule& schedule, const MixingSetup& setup,
                              int cycles);

/// [-] The schedule's mean drop rate over one period, as a fraction of the
/// fastest state's: sum of drops / sum of (drop / drop_rate), over max drop_rate.
double schedule_throughput(const ScheduleModel& model, const ValveSchedule& schedule);

/// What a schedule is judged by.
enum class DesignObjectiveKind {
  MixingAfter,     ///< M after `cycles` cycles
  /// -ln(slowest mode) per cycle over the `cycles` windows: the larger of |lambda_2| of the product of the
  /// windows' cycling matrices (on the cells the schedule's states have passes from) and the share of a cell's
  /// fill grains still in after them (grains held back for good: rate 0).
  MixingRate,
  CyclesToTarget,  ///< the first cycle with M >= target (fewer is better)
};

struct DesignObjective {
  DesignObjectiveKind kind = DesignObjectiveKind::MixingAfter;
  int cycles = 10;                  ///< [-] cycles predicted, >= 1
  double target = 0.5;              ///< [-] CyclesToTarget: the M to reach, in (0, 1]
  /// [-] score = value - penalty (1 - throughput): what a lost share of
  /// throughput is worth in M (MixingAfter), in 1/cycle (MixingRate) or in
  /// cycles (CyclesToTarget, where value is -cycles); 0 = throughput free.
  double throughput_penalty = 0.0;

  /// Throws InputError naming the field.
  void validate() const;
  /// "M(10)", "rate(10)", "cycles to M >= 0.5".
  std::string describe() const;
};

struct ScheduleScore {
  ValveSchedule schedule;
  std::vector<double> M;        ///< [-] predicted M(n), n = 0..cycles
  double mixing_rate = 0.0;     ///< [1/cycle] -ln(slowest mode) / N (DesignObjectiveKind::MixingRate)
  double throughput = 1.0;      ///< [-] schedule_throughput
  int cycles_to_target = -1;    ///< [-] first n with M(n) >= target; -1 when not within `cycles`
  double value = 0.0;           ///< the objective before the penalty (CyclesToTarget: -cycles, -(cycles+1) when not reached)
  double score = 0.0;           ///< value - penalty (1 - throughput): higher is better
};

ScheduleScore score_schedule(const ScheduleModel& model, const ValveSchedule& schedule, const MixingSetup& setup,
                             const DesignObjective& objective);

/// The schedules a search looks at: every periodic list of 1..max_phases
/// phases, each a state of `states` held for one of `phase_drops`, as long as
/// there are at most max_schedules of them; otherwise max_schedules drawn at
/// random (seeded) from that set. Schedules equal after merging neighbouring
/// phases of the same state (cyclically) are kept once: the first found.
struct ScheduleFamily {
  std::vector<int> states;           ///< indices into the model's states, at least one
  std::vector<double> phase_drops;   ///< [d] each > 0, at least one
  int max_phases = 2;                ///< [-] in [1, 8]
  std::size_t max_schedules = 100000;  ///< [-] exhaustive up to this many, random search beyond
  std::uint64_t seed = 1;            ///< random search's draws

  void validate(std::size_t n_states) const;
};

struct ScheduleSearch {
  std::vector<ValveSchedule> schedules;
  bool exhaustive = true;  ///< false: a random sample of the family
  std::size_t family_size = 0;  ///< [-] schedules in the family before merging duplicates (may be a saturated count)
};
ScheduleSearch family_schedules(const ScheduleFamily& family, std::size_t n_states);

/// Scores each schedule; returns them best first (ties keep the input order).
std::vector<ScheduleScore> rank_schedules(const ScheduleModel& model, const std::vector<ValveSchedule>& schedules,
                                          const MixingSetup& setup, const DesignObjective& objective);

/// "closed 2 for 4 d, closed 1+3 for 2 d" style text; state names from the
/// model ("open" for state 0).
std::string describe_schedule(const ScheduleModel& model, const ValveSchedule& schedule);
/// "open", "1", "1+3": the closed orifices of a state.
std::string state_name(std::uint32_t state);

}  // namespace jamix::mapping
