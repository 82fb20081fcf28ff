#include "jamix/mapping/schedule.hpp"

#include <fmt/format.h>
#include <fmt/ranges.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <set>

#include "jamix/dem/errors.hpp"

namespace jamix::mapping {

double ValveSchedule::period() const {
  double p = 0.0;
  for (const auto& ph : phases) p += ph.drop;
  return p;
}

namespace {

void check_grid(const TransferKernel& k, int cells, double width, std::uint32_t state, const char* what) {
  if (k.cells != cells || std::abs(k.width - width) > 1e-9 * width)
    throw InputError(fmt::format("schedule model: state {}'s {} kernel is {} cells on [0, {}] d; every kernel "
                                 "needs the first state's grid, {} cells on [0, {}] d",
                                 state_name(state), what, k.cells, k.width, cells, width));
}

void check_drops(const std::vector<double>& d, int cells, std::uint32_t state, const char* what) {
  if (static_cast<int>(d.size()) != cells)
    throw InputError(fmt::format("schedule model: state {}'s {} has {} values; need one per cell ({})",
                                 state_name(state), what, d.size(), cells));
  for (double v : d)
    if (!(v > 0.0))
      throw InputError(fmt::format("schedule model: state {}'s {} holds {} d; need drops > 0 (infinity where no "
                                   "grain left)",
                                   state_name(state), what, v));
}

// Drop spent in state `s` over [0, x): whole periods, then the part of the last.
double drop_in_state(const ValveSchedule& schedule, double period, int s, double x) {
  const double whole = std::floor(x / period);
  double in_s = 0.0, per_period = 0.0, start = 0.0;
  const double rest = x - whole * period;
  for (const auto& ph : schedule.phases) {
    if (ph.state == s) {
      per_period += ph.drop;
      in_s += std::clamp(rest - start, 0.0, ph.drop);
    }
    start += ph.drop;
  }
  return whole * per_period + in_s;
}

std::string schedule_key(const ValveSchedule& s) {
  std::string key;
  for (const auto& ph : s.phases) key += fmt::format("{}:{:.12g};", ph.state, ph.drop);
  return key;
}

// Neighbouring phases of one state merged; a schedule of one state only is that state held (drop 1).
ValveSchedule merged(const ValveSchedule& s) {
  ValveSchedule m;
  for (const auto& ph : s.phases) {
    if (!m.phases.empty() && m.phases.back().state == ph.state)
      m.phases.back().drop += ph.drop;
    else
      m.phases.push_back(ph);
  }
  bool one_state = true;
  for (const auto& ph : m.phases) one_state = one_state && ph.state == m.phases.front().state;
  if (one_state) m.phases = {{m.phases.front().state, 1.0}};
  return m;
}

}  // namespace

std::string state_name(std::uint32_t state) {
  if (state == 0) return "open";
  std::vector<int> closed;
  for (int k = 0; k < 32; ++k)
    if (state & (1u << k)) closed.push_back(k + 1);
  return fmt::format("{}", fmt::join(closed, "+"));
}

void ScheduleModel::validate() const {
  if (states.empty()) throw InputError("schedule model: no states; need at least one learned valve state");
  if (!(cycle_drop > 0.0) || !std::isfinite(cycle_drop))
    throw InputError(fmt::format("schedule model: cycle_drop = {} d; need a finite mean drop per pass > 0", cycle_drop));
  const int cells = states.front().kernel.cells;
  const double width = states.front().kernel.width;
  std::set<std::uint32_t> seen;
  for (const auto& s : states) {
    if (!seen.insert(s.state).second)
      throw InputError(fmt::format("schedule model: state {} is given twice; each state needs one model",
                                   state_name(s.state)));
    check_grid(s.kernel, cells, width, s.state, "surface");
    check_grid(s.first_pass, cells, width, s.state, "first-pass");
    check_column_stochastic(s.kernel.P);
    check_column_stochastic(s.first_pass.P);
    check_drops(s.pass_drop, cells, s.state, "pass_drop");
    check_drops(s.first_pass_drop, cells, s.state, "first_pass_drop");
    if (!(s.drop_rate > 0.0) || !std::isfinite(s.drop_rate))
      throw InputError(fmt::format("schedule model: state {}'s drop_rate = {} d/tau; need a finite rate > 0",
                                   state_name(s.state), s.drop_rate));
  }
}

void check_schedule(const ValveSchedule& schedule, std::size_t n_states) {
  if (schedule.phases.empty()) throw InputError("schedule: no phases; need at least one (state, drop) phase");
  for (std::size_t p = 0; p < schedule.phases.size(); ++p) {
    const auto& ph = schedule.phases[p];
    if (ph.state < 0 || static_cast<std::size_t>(ph.state) >= n_states)
      throw InputError(fmt::format("schedule: phase {} uses state index {}; the model has states 0..{}", p + 1,
                                   ph.state, n_states - 1));
    if (!(ph.drop > 0.0) || !std::isfinite(ph.drop))
      throw InputError(fmt::format("schedule: phase {} lasts a drop of {} d; need a finite drop > 0", p + 1, ph.drop));
  }
}

std::vector<double> state_fractions(const ValveSchedule& schedule, std::size_t n_states, double a, double b) {
  check_schedule(schedule, n_states);
  if (!(b > a) || !std::isfinite(a) || !std::isfinite(b) || a < 0.0)
    throw InputError(fmt::format("schedule: drop window [{}, {}) d; need 0 <= a < b, finite", a, b));
  const double period = schedule.period();
  std::vector<double> f(n_states, 0.0);
  for (std::size_t s = 0; s < n_states; ++s) {
    const int si = static_cast<int>(s);
    f[s] = (drop_in_state(schedule, period, si, b) - drop_in_state(schedule, period, si, a)) / (b - a);
  }
  return f;
}

namespace {

// The parts below take a model already validated (the public functions validate it, once per call;
// rank_schedules once for all its schedules).

std::vector<WindowTransfer> windows_of(const ScheduleModel& model, const ValveSchedule& schedule, int cycles) {
  check_schedule(schedule, model.states.size());
  if (cycles < 1) throw InputError(fmt::format("schedule: cycles = {}; need >= 1", cycles));
  const int n = model.states.front().kernel.cells;
  const std::size_t S = model.states.size();
  // Column j of a population's window matrix: leave with p = min(1, sum_s f_s H_c / D_s(j)) by the states'
  // kernels weighted by f_s / D_s(j); the rest stay (`stay_on_diagonal`) or are returned apart.
  auto population = [&](const std::vector<double>& f, bool fill, bool stay_on_diagonal, Eigen::VectorXd* stays) {
    Eigen::MatrixXd P = Eigen::MatrixXd::Zero(n, n);
    for (int j = 0; j < n; ++j) {
      double rate = 0.0;
      for (std::size_t s = 0; s < S; ++s) {
        const StateModel& m = model.states[s];
        const double w = f[s] / (fill ? m.first_pass_drop[j] : m.pass_drop[j]);  // 0 where D is infinite
        if (!(w > 0.0)) continue;
        P.col(j) += w * (fill ? m.first_pass.P.col(j) : m.kernel.P.col(j));
        rate += w;
      }
      const double p = std::min(1.0, rate * model.cycle_drop);
      if (rate > 0.0) P.col(j) *= p / rate;
      if (stay_on_diagonal) P(j, j) += 1.0 - p;
      if (stays) (*stays)(j) = 1.0 - p;
    }
    return P;
  };
  std::vector<WindowTransfer> out;
  out.reserve(cycles);
  for (int k = 0; k < cycles; ++k) {
    const auto f = state_fractions(schedule, S, k * model.cycle_drop, (k + 1) * model.cycle_drop);
    WindowTransfer w;
    w.fill_stays.resize(n);
    w.cycling = population(f, false, true, nullptr);
    w.from_fill = population(f, true, false, &w.fill_stays);
    out.push_back(std::move(w));
  }
  return out;
}

// The model's grid of cells with the colours and boxes of `setup`.
CellColours colours_of(const ScheduleModel& model, const MixingSetup& setup) {
  return cell_colours(setup, model.states.front().kernel.cells, model.states.front().kernel.width);
}

MixingHistory mixing_of(const std::vector<WindowTransfer>& windows, const CellColours& grid) {
  MixingHistory h;
  h.warnings = grid.warnings;
  Eigen::MatrixXd fill = grid.amounts, cycling = Eigen::MatrixXd::Zero(fill.rows(), fill.cols());
  h.record(own_colour_in_boxes(grid, fill));
  for (const WindowTransfer& w : windows) {
    cycling = w.cycling * cycling + w.from_fill * fill;
    fill = w.fill_stays.asDiagonal() * fill;
    h.record(own_colour_in_boxes(grid, cycling + fill));
  }
  return h;
}

double throughput_of(const ScheduleModel& model, const ValveSchedule& schedule) {
  check_schedule(schedule, model.states.size());
  double fastest = 0.0;
  for (const auto& s : model.states) fastest = std::max(fastest, s.drop_rate);
  double drop = 0.0, time = 0.0;
  for (const auto& ph : schedule.phases) {
    drop += ph.drop;
    time += ph.drop / model.states[ph.state].drop_rate;
  }
  return drop / time / fastest;
}

}  // namespace

std::vector<WindowTransfer> schedule_windows(const ScheduleModel& model, const ValveSchedule& schedule, int cycles) {
  model.validate();
  return windows_of(model, schedule, cycles);
}

MixingHistory schedule_mixing(const ScheduleModel& model, const ValveSchedule& schedule, const MixingSetup& setup,
                              int cycles) {
  model.validate();
  return mixing_of(windows_of(model, schedule, cycles), colours_of(model, setup));
}

double schedule_throughput(const ScheduleModel& model, const ValveSchedule& schedule) {
  model.validate();
  return throughput_of(model, schedule);
}

void DesignObjective::validate() const {
  if (cycles < 1 || cycles > 100000)
    throw InputError(fmt::format("design: cycles = {}; need 1 <= cycles <= 100000", cycles));
  if (kind == DesignObjectiveKind::CyclesToTarget && !(target > 0.0 && target <= 1.0))
    throw InputError(fmt::format("design: target M = {}; need 0 < target <= 1", target));
  if (!(throughput_penalty >= 0.0) || !std::isfinite(throughput_penalty))
    throw InputError(fmt::format("design: throughput_penalty = {}; need a finite value >= 0", throughput_penalty));
}

std::string DesignObjective::describe() const {
  switch (kind) {
    case DesignObjectiveKind::MixingAfter: return fmt::format("M({})", cycles);
    case DesignObjectiveKind::MixingRate: return fmt::format("mixing rate over {} cycles", cycles);
    case DesignObjectiveKind::CyclesToTarget: return fmt::format("cycles to M >= {}", target);
  }
  return "";
}

namespace {

ScheduleScore score(const ScheduleModel& model, const ValveSchedule& schedule, const CellColours& grid,
                    const DesignObjective& objective, bool with_rate) {
  ScheduleScore r;
  r.schedule = schedule;
  const auto windows = windows_of(model, schedule, objective.cycles);
  r.M = mixing_of(windows, grid).M;
  r.throughput = throughput_of(model, schedule);
  for (std::size_t n = 0; n < r.M.size(); ++n)
    if (r.M[n] >= objective.target) {
      r.cycles_to_target = static_cast<int>(n);
      break;
    }
  if (with_rate || objective.kind == DesignObjectiveKind::MixingRate) {
    // The spectrum of the product of the windows' cycling matrices.
    TransferKernel product;
    product.cells = model.states.front().kernel.cells;
    product.width = model.states.front().kernel.width;
    product.P = Eigen::MatrixXd::Identity(product.cells, product.cells);
    Eigen::VectorXd fill_left = Eigen::VectorXd::Ones(product.cells);
    for (const auto& w : windows) {
      product.P = w.cycling * product.P;
      fill_left = fill_left.cwiseProduct(w.fill_stays);
    }
    // Kept: the cells some state of this schedule has passes from (a pass starts where the last one
    // left, so only cells over orifices have any); the rest never move and would each add an eigenvalue 1.
    product.empty_column.assign(product.cells, true);
    for (const auto& ph : schedule.phases)
      for (int j = 0; j < product.cells; ++j)
        if (model.states[ph.state].kernel.column_samples[j] > 0) product.empty_column[j] = false;
    // The slowest mode: the cycling grains' |lambda_2|, or the fill grains that are still in after the N
    // windows (a schedule that holds grains back for good never mixes them), over the cells the fill has
    // grains in (a first pass from them was seen in some state).
    double l2 = transfer_spectrum(product).lambda2_modulus;
    for (int j = 0; j < product.cells; ++j)
      for (const auto& st : model.states)
        if (st.first_pass.column_samples[j] > 0) {
          l2 = std::max(l2, fill_left(j));
          break;
        }
    r.mixing_rate = l2 > 0.0 ? -std::log(l2) / objective.cycles : std::numeric_limits<double>::infinity();
  } else {
    r.mixing_rate = std::numeric_limits<double>::quiet_NaN();
  }
  switch (objective.kind) {
    case DesignObjectiveKind::MixingAfter: r.value = r.M.back(); break;
    case DesignObjectiveKind::MixingRate: r.value = r.mixing_rate; break;
    case DesignObjectiveKind::CyclesToTarget:
      r.value = -(r.cycles_to_target >= 0 ? r.cycles_to_target : objective.cycles + 1);
      break;
  }
  r.score = r.value - objective.throughput_penalty * (1.0 - r.throughput);
  return r;
}

}  // namespace

ScheduleScore score_schedule(const ScheduleModel& model, const ValveSchedule& schedule, const MixingSetup& setup,
                             const DesignObjective& objective) {
  objective.validate();
  model.validate();
  return score(model, schedule, colours_of(model, setup), objective, true);
}

void ScheduleFamily::validate(std::size_t n_states) const {
  if (states.empty()) throw InputError("design family: no states; need at least one valve state");
  for (int s : states)
    if (s < 0 || static_cast<std::size_t>(s) >= n_states)
      throw InputError(fmt::format("design family: state index {}; the model has states 0..{}", s, n_states - 1));
  if (phase_drops.empty()) throw InputError("design family: no phase drops; need at least one (--phase-drop)");
  for (double d : phase_drops)
    if (!(d > 0.0) || !std::isfinite(d))
      throw InputError(fmt::format("design family: phase drop {} d; need finite drops > 0", d));
  if (max_phases < 1 || max_phases > 8)
    throw InputError(fmt::format("design family: max_phases = {}; need 1 <= max_phases <= 8", max_phases));
  if (max_schedules < 1) throw InputError("design family: max_schedules = 0; need at least 1");
}

ScheduleSearch family_schedules(const ScheduleFamily& family, std::size_t n_states) {
  family.validate(n_states);
  std::vector<SchedulePhase> options;
  for (int s : family.states)
    for (double d : family.phase_drops) options.push_back({s, d});
  const double m = static_cast<double>(options.size());
  // Family size, saturating (m^k grows fast).
  std::vector<double> per_length(family.max_phases + 1, 0.0);
  double total = 0.0;
  for (int k = 1; k <= family.max_phases; ++k) total += (per_length[k] = std::pow(m, k));
  ScheduleSearch out;
  out.family_size = total > 1e18 ? std::numeric_limits<std::size_t>::max() : static_cast<std::size_t>(total);
  std::set<std::string> seen;
  auto keep = [&](const ValveSchedule& s) {
    if (seen.insert(schedule_key(merged(s))).second) out.schedules.push_back(s);
  };
  if (total <= static_cast<double>(family.max_schedules)) {
    for (int k = 1; k <= family.max_phases; ++k) {
      std::vector<std::size_t> digit(k, 0);
      while (true) {
        ValveSchedule s;
        for (int p = 0; p < k; ++p) s.phases.push_back(options[digit[p]]);
        keep(s);
        int p = k - 1;
        while (p >= 0 && ++digit[p] == options.size()) digit[p--] = 0;
        if (p < 0) break;
      }
    }
    return out;
  }
  out.exhaustive = false;
  std::mt19937_64 rng(family.seed);
  std::discrete_distribution<int> length(per_length.begin(), per_length.end());
  std::uniform_int_distribution<std::size_t> pick(0, options.size() - 1);
  for (std::size_t draw = 0; draw < family.max_schedules; ++draw) {
    ValveSchedule s;
    const int k = length(rng);
    for (int p = 0; p < k; ++p) s.phases.push_back(options[pick(rng)]);
    keep(s);
  }
  return out;
}

std::vector<ScheduleScore> rank_schedules(const ScheduleModel& model, const std::vector<ValveSchedule>& schedules,
                                          const MixingSetup& setup, const DesignObjective& objective) {
  objective.validate();
  model.validate();
  const CellColours grid = colours_of(model, setup);
  std::vector<ScheduleScore> r;
  r.reserve(schedules.size());
  for (const auto& s : schedules) r.push_back(score(model, s, grid, objective, false));
  std::stable_sort(r.begin(), r.end(), [](const ScheduleScore& a, const ScheduleScore& b) { return a.score > b.score; });
  return r;
}

std::string describe_schedule(const ScheduleModel& model, const ValveSchedule& schedule) {
  const ValveSchedule m = merged(schedule);
  auto name = [&](int s) {
    const std::uint32_t st = model.states.at(s).state;
    return st == 0 ? std::string("all open") : "closed " + state_name(st);
  };
  if (m.phases.size() == 1) return name(m.phases.front().state) + " throughout";
  std::string text;
  for (const auto& ph : schedule.phases) text += fmt::format("{}{} for {:g} d", text.empty() ? "" : ", ", name(ph.state), ph.drop);
  return text;
}

}  // namespace jamix::mapping
