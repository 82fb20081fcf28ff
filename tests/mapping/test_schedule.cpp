// Valve schedules on learned maps (mapping/schedule.hpp): the window
// kernels, the throughput and the search, on a synthetic family whose best
// schedule is known by hand.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <random>

#include "jamix/dem/errors.hpp"
#include "jamix/mapping/schedule.hpp"

using namespace jamix::mapping;

namespace {

// Two orifices at x = 5 and 15 on [0, 20], bands [0, 10] and [10, 20], boxes
// of width 10: box i is band i, so M = 2 (1 - <phi>) and M = 1 is fully mixed.
MixingSetup two_boxes() {
  MixingSetup s;
  s.geometry.orifices = 2;
  s.geometry.orifice_width = 3.0;
  s.geometry.spacing = 10.0;
  s.geometry.edge = 5.0;
  s.geometry.thickness = 0.0;
  s.band_edges = {0.0, 10.0, 20.0};
  s.box_width = 10.0;
  return s;
}

constexpr int kCells = 20;
constexpr double kWidth = 20.0;

// A column-stochastic kernel that spreads a grain uniformly over its block of [lo, hi) cells.
Eigen::MatrixXd block_mixer(const std::vector<std::pair<int, int>>& blocks) {
  Eigen::MatrixXd P = Eigen::MatrixXd::Identity(kCells, kCells);
  for (const auto& [lo, hi] : blocks)
    for (int j = lo; j < hi; ++j) {
      P.col(j).setZero();
      for (int i = lo; i < hi; ++i) P(i, j) = 1.0 / (hi - lo);
    }
  return P;
}

TransferKernel kernel_of(const Eigen::MatrixXd& P) {
  TransferKernel k;
  k.cells = kCells;
  k.width = kWidth;
  k.P = P;
  k.P_stderr = Eigen::MatrixXd::Zero(kCells, kCells);
  k.column_samples.assign(kCells, 100);
  k.empty_column.assign(kCells, false);
  return k;
}

StateModel state_of(std::uint32_t state, const Eigen::MatrixXd& P, double drop_rate = 1.0, double pass_drop = 1.0) {
  StateModel m;
  m.state = state;
  m.kernel = kernel_of(P);
  m.first_pass = kernel_of(P);
  m.pass_drop.assign(kCells, pass_drop);
  m.first_pass_drop.assign(kCells, pass_drop);
  m.drop_rate = drop_rate;
  return m;
}

// A: each band mixed within itself (no grain changes band: M stays 0).
// B: the middle [5, 15) mixed (half of each box's colour crosses once; B again undoes nothing and adds nothing).
// Alternating them mixes fully in the limit; neither alone does.
ScheduleModel a_and_b(double b_drop_rate = 1.0) {
  ScheduleModel m;
  m.states = {state_of(0, block_mixer({{0, 10}, {10, 20}})), state_of(1, block_mixer({{5, 15}}), b_drop_rate)};
  m.cycle_drop = 1.0;
  return m;
}

}  // namespace

TEST(Schedule, StateFractionsOverPartialPeriods) {
  // A for 1 d, B for 3 d, repeated; window [0.5, 4.5) holds A in [0.5, 1) and [4, 4.5), B in [1, 4).
  const ValveSchedule s{{{0, 1.0}, {1, 3.0}}};
  const auto f = state_fractions(s, 2, 0.5, 4.5);
  EXPECT_NEAR(f[0], 0.25, 1e-12);  // exact: 1 d of 4 d
  EXPECT_NEAR(f[1], 0.75, 1e-12);
  // Many whole periods: the shares of one period.
  const auto g = state_fractions(s, 2, 0.0, 4000.0);
  EXPECT_NEAR(g[0], 0.25, 1e-12);
}

TEST(Schedule, SingleStatesByHand) {
  const ScheduleModel m = a_and_b();
  const MixingSetup setup = two_boxes();
  DesignObjective obj;
  obj.cycles = 6;
  // A alone never moves a grain out of its band: M = 0 at every cycle (exact up to rounding).
  const auto a = score_schedule(m, {{{0, 1.0}}}, setup, obj);
  for (double M : a.M) EXPECT_NEAR(M, 0.0, 1e-12);
  // B alone: after one cycle each box keeps [0, 5) of its colour and half of [5, 10): phi = 0.75, M = 0.5, and
  // B is idempotent, so M stays 0.5 (exact).
  const auto b = score_schedule(m, {{{1, 1.0}}}, setup, obj);
  EXPECT_NEAR(b.M[0], 0.0, 1e-12);
  for (std::size_t n = 1; n < b.M.size(); ++n) EXPECT_NEAR(b.M[n], 0.5, 1e-12);
  // B then A then B: phi = 0.75, 0.75, 0.625 (by hand: A spreads 7.5 of colour 1 over [0, 10), B then
  // spreads [5, 15)'s 3.75 + 1.25 over both halves): M = 0.5, 0.5, 0.75.
  const auto bab = score_schedule(m, {{{1, 1.0}, {0, 1.0}}}, setup, obj);
  EXPECT_NEAR(bab.M[1], 0.5, 1e-12);
  EXPECT_NEAR(bab.M[2], 0.5, 1e-12);
  EXPECT_NEAR(bab.M[3], 0.75, 1e-12);
}

TEST(Schedule, SearchFindsTheAlternationAndThePenaltyUndoesIt) {
  const MixingSetup setup = two_boxes();
  ScheduleFamily fam;
  fam.states = {0, 1};
  fam.phase_drops = {1.0};
  fam.max_phases = 2;
  const ScheduleSearch search = family_schedules(fam, 2);
  EXPECT_TRUE(search.exhaustive);
  EXPECT_EQ(search.family_size, 2u + 4u);
  // [A A] and [B B] are [A] and [B] held: four distinct schedules.
  EXPECT_EQ(search.schedules.size(), 4u);
  DesignObjective obj;
  obj.cycles = 8;
  const auto ranked = rank_schedules(a_and_b(), search.schedules, setup, obj);
  // Known best: alternation (either order), well above B alone's 0.5.
  ASSERT_EQ(ranked.front().schedule.phases.size(), 2u);
  EXPECT_NE(ranked.front().schedule.phases[0].state, ranked.front().schedule.phases[1].state);
  EXPECT_GT(ranked.front().M.back(), 0.9);
  EXPECT_NEAR(ranked[2].M.back(), 0.5, 1e-12);  // then B alone, then A alone
  EXPECT_NEAR(ranked[3].M.back(), 0.0, 1e-12);

  // The rate objective: A or B alone leave a block unmixed for ever (|lambda_2| = 1, rate 0, exact); the
  // alternation mixes at a finite rate.
  DesignObjective rate;
  rate.kind = DesignObjectiveKind::MixingRate;
  rate.cycles = 8;
  const auto by_rate = rank_schedules(a_and_b(), search.schedules, setup, rate);
  ASSERT_EQ(by_rate.front().schedule.phases.size(), 2u);
  EXPECT_GT(by_rate.front().mixing_rate, 0.1);
  EXPECT_NEAR(by_rate[2].mixing_rate, 0.0, 1e-9);
  EXPECT_NEAR(by_rate[3].mixing_rate, 0.0, 1e-9);

  // B discharges at half the rate: alternation keeps 1 / (1/2 (1 + 2)) = 2/3 of the throughput (exact).
  const ScheduleModel slow_b = a_and_b(0.5);
  EXPECT_NEAR(schedule_throughput(slow_b, {{{0, 1.0}, {1, 1.0}}}), 2.0 / 3.0, 1e-12);
  // A penalty of 10 per lost throughput: A alone (score 0) beats B (0.5 - 5) and the alternation (< 1 - 10/3).
  obj.throughput_penalty = 10.0;
  const auto penalised = rank_schedules(slow_b, search.schedules, setup, obj);
  ASSERT_EQ(penalised.front().schedule.phases.size(), 1u);
  EXPECT_EQ(penalised.front().schedule.phases[0].state, 0);
  EXPECT_NEAR(penalised.front().score, 0.0, 1e-12);
}

TEST(Schedule, FastSwitchingMixesTheKernelsAndHeldGrainsStay) {
  ScheduleModel m = a_and_b();
  // Phases of 0.1 d in windows of 1 d: every window is half A and half B, equal pass drops: (A + B) / 2,
  // and the fill, whose first passes last one window, leaves in window 0 the same way.
  const auto P = schedule_windows(m, {{{0, 0.1}, {1, 0.1}}}, 3);
  const Eigen::MatrixXd half = 0.5 * (m.states[0].kernel.P + m.states[1].kernel.P);
  EXPECT_LT((P[1].cycling - half).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((P[0].from_fill - half).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT(P[0].fill_stays.cwiseAbs().maxCoeff(), 1e-12);
  // A state whose passes last 4 windows of drop: a quarter of each cell's grains leave per window, the rest stay.
  m.states[1].pass_drop.assign(kCells, 4.0);
  m.states[1].first_pass_drop.assign(kCells, 4.0);
  const auto Q = schedule_windows(m, {{{1, 1.0}}}, 2);
  const Eigen::MatrixXd quarter =
      0.75 * Eigen::MatrixXd::Identity(kCells, kCells) + 0.25 * m.states[1].kernel.P;
  EXPECT_LT((Q[1].cycling - quarter).cwiseAbs().maxCoeff(), 1e-12);
  EXPECT_LT((Q[0].fill_stays.array() - 0.75).abs().maxCoeff(), 1e-12);
  // The cycling matrix stays column-stochastic; what leaves the fill and what stays in it add up to 1.
  for (const auto& w : Q) {
    EXPECT_NO_THROW(check_column_stochastic(w.cycling, 1e-12));
    EXPECT_LT(((w.from_fill.colwise().sum().transpose() + w.fill_stays).array() - 1.0).abs().maxCoeff(), 1e-12);
  }
  // Grains that never leave (no pass seen: D infinite) stay in the fill: M stays 0.
  m.states[1].first_pass_drop.assign(kCells, std::numeric_limits<double>::infinity());
  DesignObjective obj;
  obj.cycles = 3;
  for (double M : score_schedule(m, {{{1, 1.0}}}, two_boxes(), obj).M) EXPECT_NEAR(M, 0.0, 1e-12);
}

TEST(Schedule, LearnedKernelsFindTheSameBest) {
  // The family learned from sampled passes, not given: 4000 samples per state drawn from A and B.
  std::mt19937_64 rng(7);
  std::uniform_real_distribution<double> u(0.0, 1.0);
  ScheduleModel exact = a_and_b(), learned = exact;
  for (auto& st : learned.states) {
    std::vector<MapSample> samples;
    for (int k = 0; k < 4000; ++k) {
      const double x = kWidth * u(rng);
      const int j = std::min(kCells - 1, static_cast<int>(x));
      double r = u(rng), acc = 0.0;
      int i = 0;
      for (; i < kCells - 1; ++i)
        if ((acc += st.kernel.P(i, j)) > r) break;
      samples.push_back({x, i + u(rng), st.state});
    }
    st.kernel = learn_kernel(samples, {kCells, kWidth});
    st.first_pass = st.kernel;
  }
  ScheduleFamily fam;
  fam.states = {0, 1};
  fam.phase_drops = {1.0};
  const auto schedules = family_schedules(fam, 2).schedules;
  DesignObjective obj;
  obj.cycles = 8;
  const auto a = rank_schedules(exact, schedules, two_boxes(), obj);
  const auto b = rank_schedules(learned, schedules, two_boxes(), obj);
  // A B A B and B A B A tie exactly (A changes no band's content, and acts first on the uniform bands), so the
  // learned search may pick either: it must alternate.
  ASSERT_EQ(b.front().schedule.phases.size(), 2u);
  EXPECT_NE(b.front().schedule.phases[0].state, b.front().schedule.phases[1].state);
  EXPECT_NEAR(a[0].M.back(), a[1].M.back(), 1e-12);
  // ~200 samples per column: binomial column errors ~0.02, so M(8) within a few hundredths.
  EXPECT_NEAR(a.front().M.back(), b.front().M.back(), 0.05);
}

TEST(Schedule, BadInputIsRefused) {
  const ScheduleModel m = a_and_b();
  // A phase naming a state the model lacks must fail, as must a phase of no drop.
  EXPECT_THROW(schedule_windows(m, {{{2, 1.0}}}, 2), jamix::InputError);
  EXPECT_THROW(schedule_windows(m, {{{0, 0.0}}}, 2), jamix::InputError);
  ScheduleModel bad = m;
  bad.states[1].kernel.cells = 10;
  EXPECT_THROW(bad.validate(), jamix::InputError);
  bad = m;
  bad.states[1].state = 0;  // twice the same state
  EXPECT_THROW(bad.validate(), jamix::InputError);
  ScheduleFamily fam;
  fam.states = {0, 5};
  fam.phase_drops = {1.0};
  EXPECT_THROW(family_schedules(fam, 2), jamix::InputError);
}

TEST(Schedule, RandomSearchBeyondTheLimit) {
  ScheduleFamily fam;
  fam.states = {0, 1};
  fam.phase_drops = {1.0, 2.0, 3.0};
  fam.max_phases = 4;  // 6 + 36 + 216 + 1296 = 1554 schedules
  fam.max_schedules = 100;
  const auto s = family_schedules(fam, 2);
  EXPECT_FALSE(s.exhaustive);
  EXPECT_EQ(s.family_size, 1554u);
  EXPECT_LE(s.schedules.size(), 100u);
  EXPECT_GT(s.schedules.size(), 10u);
  // Seeded: the same draw twice.
  const auto t = family_schedules(fam, 2);
  ASSERT_EQ(s.schedules.size(), t.schedules.size());
  for (std::size_t k = 0; k < s.schedules.size(); ++k)
    EXPECT_EQ(s.schedules[k].phases.size(), t.schedules[k].phases.size());
}
