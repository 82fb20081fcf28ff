// The DEM against its learned map (study/analysis/map_compare.hpp) on a small
// multipass silo: the map learned from the run's passes, or from only its
// first two cycles, predicts the DEM's own M per cycle within its sampling
// error, a map that does not mix fails the same check, and the cost of both
// is measured.
#include <gtest/gtest.h>

#include <cstdlib>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "jamix/dem/errors.hpp"
#include "jamix/study/analysis/map_compare.hpp"
#include "jamix/study/cli/commands.hpp"
#include "jamix/study/run/run.hpp"
#include "jamix/study/run/scene.hpp"
#include "cli.hpp"
#include "scratch.hpp"

namespace {

namespace fs = std::filesystem;
using namespace jamix::study;

// scenes/tiny_multipass.toml: 2D, three orifices of 5 d, ~210 grains, 8 d
// column, every grain put back on the surface where it left; 120 tau is
// about 13 passes per grain (about 6 s here). docs/mapping.md runs the same.
// One DEM run of scenes/<scene>.toml per test suite, in a scratch folder
// removed after the suite. A chaotic run: any seed must pass
// (JAMIX_TEST_SEED); by default the scene's own.
template <const char* Scene_, const char* Scratch>
class OneDemRun : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(jamix::test::scratch_dir(Scratch));
    std::vector<std::string> set;
    if (jamix::test::seed_overridden()) set.push_back("seed=" + std::to_string(jamix::test::chaotic_seed(0)));
    const Scene scene =
        read_scene_file(std::string(JAMIX_SOURCE_DIR) + "/scenes/" + Scene_ + ".toml", set);
    RunConfig c;
    c.out = dir_->string();
    c.quiet = true;
    std::ostringstream log;
    ASSERT_EQ(run_scene(scene, c, log), 0);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }
  static inline fs::path* dir_ = nullptr;
};

constexpr char kOpenScene[] = "tiny_multipass", kOpenScratch[] = "map_compare";
using MapAgainstDem = OneDemRun<kOpenScene, kOpenScratch>;

// Within its error, over all compared cycles. The z-scores of consecutive
// cycles are strongly correlated (they share grains), and their errors are
// bootstrap estimates from 40 resamples (themselves uncertain by about
// 1/sqrt(2 * 39) = 11 %). The bounds allow for both, so that they hold for
// any realization of a map that is right: the rms over the cycles is at
// worst one draw of |z| (cycles fully correlated), so rms z < 3 fails a
// right map with P(|z| > 3 / 1.11) = 0.7 % at most; the largest z < 4, per
// cycle P(|z| > 4 / 1.11) = 3e-4, under 3e-3 for 9 cycles. Measured on 12
// seeds of this scene (JAMIX_TEST_SEED=1..12, this machine's default build):
// rms z 0.55 - 2.16, max z 0.92 - 2.99. A per-cycle 3-sigma bound on the
// max, used before, failed 1 realization in 14 (docs/performance.md).
bool within_error(const MapError& e) { return e.rms_z < 3.0 && e.max_z < 4.0; }
void expect_within_error(const MapError& e) {
  EXPECT_TRUE(within_error(e)) << "rms z = " << e.rms_z << ", max z = " << e.max_z << ", max |dM| = " << e.max_abs;
}

// What a map that moves nothing predicts from pass K on: M stays at M_dem(K).
std::vector<double> frozen_prediction(const MapComparison& r) {
  std::vector<double> M(r.M_dem.size(), std::nan(""));
  for (std::size_t n = static_cast<std::size_t>(r.start_cycle); n < M.size(); ++n) M[n] = r.M_dem[r.start_cycle];
  return M;
}

TEST_F(MapAgainstDem, MapLearnedFromAllPassesPredictsTheDemWithinItsError) {
  MapComparisonDef def;
  def.run_dir = dir_->string();
  def.cycles = 10;
  def.bootstrap = 40;
  const MapComparison r = compare_map_with_dem(def);
  ASSERT_EQ(r.start_cycle, 1);
  ASSERT_EQ(r.M_dem.size(), 11u);  // every grain made at least 10 passes
  EXPECT_GT(r.dem_cycles, 10.0);
  // The DEM mixes: M grows well beyond its error by cycle 10.
  EXPECT_GT(r.M_dem[10], 4.0 * r.M_dem_err[10]) << r.M_dem[10];
  // The prediction starts from the DEM's own positions after pass 1.
  EXPECT_DOUBLE_EQ(r.M_kernel[1], r.M_dem[1]);
  // M per cycle of discharge (a mean drop of the 8 d column each): every grain where it started at 0,
  // and as many cycles as the run's drop holds, up to the cycles asked for.
  EXPECT_DOUBLE_EQ(r.drop_per_cycle, 8.0);
  ASSERT_FALSE(r.M_drop.empty());
  EXPECT_DOUBLE_EQ(r.M_drop[0], 0.0);
  EXPECT_EQ(r.M_drop.size(), r.M_drop_err.size());
  EXPECT_LE(r.M_drop.size(), 11u);
  // Cycles 2..10 within 3 standard errors of the difference each. The error
  // is a bootstrap over grains (each resample learns its own map), so it
  // holds the error of a map learned from this finite run as well as the
  // DEM's. Against the DEM's binomial error alone the same check failed in
  // 3 of 14 realizations of this scene (seeds, slot orders;
  // docs/performance.md): that bound left the map's own error out.
  // Consecutive cycles share grains, so this is per cycle, not joint.
  const MapError e = map_error(r.M_kernel, r.M_dem, r.M_kernel_dem_err, 2);
  EXPECT_EQ(e.cycles, 9);
  const MapError frozen = map_error(frozen_prediction(r), r.M_dem, r.M_kernel_dem_err, 2);
  std::printf("map (all passes) vs DEM, cycles 2..10: max |dM| %.3f, max z %.2f (DEM error alone: %.2f); frozen "
              "map: %.3f, z %.2f\n",
              e.max_abs, e.max_z, map_error(r.M_kernel, r.M_dem, r.M_dem_err, 2).max_z, frozen.max_abs, frozen.max_z);
  std::printf("rms z %.2f (frozen %.2f); M_dem(10) = %.3f +- %.3f, M_kernel(10) = %.3f\n", e.rms_z, frozen.rms_z,
              r.M_dem[10], r.M_dem_err[10], r.M_kernel[10]);
  expect_within_error(e);
  // Must fail: a map that moves nothing misses the DEM's mixing by far more (12 seeds: its rms z
  // 3.70 - 6.35, max z 4.95 - 8.28), and always by more than the learned map.
  EXPECT_FALSE(within_error(frozen)) << "rms z = " << frozen.rms_z << ", max z = " << frozen.max_z;
  EXPECT_GT(frozen.rms_z, e.rms_z);
  // The transfer operator of a mixing map: lambda_2 inside the unit circle.
  EXPECT_TRUE(r.spectrum.leading_is_one);
  EXPECT_LT(r.spectrum.lambda2_modulus, 1.0);
  // The mechanism split: an 8 d column buries a re-inserted grain 3 d deep before it can leave
  // again (seed 3: every one of 2547 passes), and the three parts make up each shift.
  EXPECT_GT(r.mechanisms.passes, 1000u);
  EXPECT_GE(r.mechanisms.buried, 9 * r.mechanisms.passes / 10);
  EXPECT_NEAR(r.mechanisms.share_insert + r.mechanisms.share_surface + r.mechanisms.share_below, 1.0, 1e-9);
  // Costs are measured (how they compare is a benchmark's figure, never a test's:
  // `jamix fidelity` reports it, docs/fidelity.md).
  EXPECT_GT(r.dem_wall_s, 0.0);
  EXPECT_GT(r.map_iterate_s, 0.0);
}

// Learning from the first two surface passes only (passes 2 and 3, 2 of the
// 13 cycles' data) and predicting from pass 2 to pass 10: the same per-cycle
// 3 standard errors of the difference (bootstrap), and the frozen map again
// fails them.
TEST_F(MapAgainstDem, MapLearnedFromTheFirstCyclesIsReportedWithItsError) {
  MapComparisonDef def;
  def.run_dir = dir_->string();
  def.cycles = 10;
  def.learn_passes = 2;
  def.bootstrap = 40;
  const MapComparison r = compare_map_with_dem(def);
  EXPECT_EQ(r.start_cycle, 2);
  EXPECT_TRUE(std::isnan(r.M_kernel[1]));
  EXPECT_DOUBLE_EQ(r.M_kernel[2], r.M_dem[2]);
  const MapError e = map_error(r.M_kernel, r.M_dem, r.M_kernel_dem_err, 3);
  const MapError frozen = map_error(frozen_prediction(r), r.M_dem, r.M_kernel_dem_err, 3);
  EXPECT_EQ(e.cycles, 8);
  std::printf("map (passes 2-3) vs DEM, cycles 3..10: max |dM| %.3f, max z %.2f (DEM error alone: %.2f); frozen "
              "map: %.3f\n",
              e.max_abs, e.max_z, map_error(r.M_kernel, r.M_dem, r.M_dem_err, 3).max_z, frozen.max_abs);
  std::printf("rms z %.2f (frozen %.2f)\n", e.rms_z, frozen.rms_z);
  expect_within_error(e);
  // Must fail: the frozen map predicts worse than the learned one (12 seeds: rms z 2.10 - 4.19
  // against 0.55 - 2.16, larger in each). From two passes the errors are wide enough that a
  // frozen map sometimes stays within them, so it is compared with the map, not the bound.
  EXPECT_GT(frozen.rms_z, e.rms_z);
  // Fewer samples than from all passes: two per grain at most.
  EXPECT_LE(r.samples, 2 * r.dem_grains.front());
}

// `jamix map learn --bootstrap N` writes the bootstrap error of M_kernel -
// M_dem beside the map (a few resamples and cycles: the check is that it is
// there and sound, not how large it is), and the errors against it.
TEST_F(MapAgainstDem, MapLearnCommandWritesTheBootstrapError) {
  std::ostringstream out;
  MapComparisonDef def;
  def.run_dir = dir_->string();
  def.cells = 20;
  def.cycles = 4;
  def.bootstrap = 3;
  ASSERT_EQ(map_learn_command(def, out), 0);
  std::ifstream in(*dir_ / "map" / "map.json");
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_EQ(j.at("bootstrap"), 3);
  const int K = j.at("start_cycle");
  const auto& err = j.at("M_kernel_dem_err");
  ASSERT_EQ(err.size(), j.at("M_kernel").size());
  ASSERT_EQ(err.size(), 5u);  // cycles 0..4
  for (int n = K + 1; n < 5; ++n) {
    ASSERT_TRUE(err[n].is_number()) << "cycle " << n << ": " << err[n];
    EXPECT_GT(err[n].get<double>(), 0.0) << "cycle " << n;
  }
  EXPECT_EQ(j.at("error_kernel_bootstrap").at("cycles"), 4 - K);
  EXPECT_TRUE(j.at("error_kernel_bootstrap").at("max_z").is_number());
  // What the command prints carries it too.
  EXPECT_TRUE(nlohmann::json::parse(out.str()).contains("M_kernel_dem_err"));
  // Without --bootstrap the output is what it was: no bootstrap keys.
  std::ostringstream plain;
  def.bootstrap = 0;
  ASSERT_EQ(map_learn_command(def, plain), 0);
  EXPECT_FALSE(nlohmann::json::parse(plain.str()).contains("M_kernel_dem_err"));
}

#ifdef JAMIX_BINARY
// A resample count that gives no error (1) or none at all (< 0) is refused by
// name, before any file is read.
TEST(MapCompare, BootstrapOptionIsChecked) {
  for (const char* n : {"1", "-2", "10001"})
    jamix::test::expect_refused(jamix::test::run_jamix(std::string("map learn /nonexistent/run --bootstrap ") + n),
                                {std::string("--bootstrap ") + n, "0 (off)", "[2, 10000]"});
}
#endif

// The random mechanism on the same small silo (scenes/tiny_multipass_random.toml:
// orifices of 3.1 d that jam and unjam by themselves). The pass states hold
// the jams (from events.jsonl), and the map conditioned on them, moving each
// grain's cycle with its own pass's state kernel, is judged as the pooled
// map is, by the same bounds. Measured on seeds 1-8 of this scene
// (JAMIX_TEST_SEED, this machine's default build; 60 cells, 40 resamples):
// 4 to 10 cycles compared; pooled map rms z 0.43 - 1.81, max z 0.71 - 3.34;
// conditioned rms z 0.56 - 1.51, max z 0.95 - 2.58; 3 to 7 states each;
// the frozen map rms z 5.07 - 5.91. (At 300 tau, one of six seeds had no
// jam during any pass, so one state and no conditioned map.)
constexpr char kRandomScene[] = "tiny_multipass_random", kRandomScratch[] = "map_compare_random";
using MapAgainstRandomDem = OneDemRun<kRandomScene, kRandomScratch>;

TEST_F(MapAgainstRandomDem, PooledAndStateConditionedMapsPredictTheDemWithinTheirErrors) {
  MapComparisonDef def;
  def.run_dir = dir_->string();
  def.cycles = 10;
  def.bootstrap = 40;
  const MapComparison r = compare_map_with_dem(def);
  EXPECT_TRUE(r.jams_in_states);
  // Cycles to compare: the DEM's series stops where fewer than 80 % of the grains have made n passes,
  // which a long jam beside a wall brings early, and a realization may jam out (seeds 1-8 at 400 tau: 4 to
  // 10 cycles; seeds 3, 6 and 7 jammed out at 397, 317 and 353 tau; at a 3.2 d gap 6 to 10 cycles, two of
  // seven jammed out). How many is the realization's, not the physics': each compared cycle is held to
  // the same bound, so fewer cycles test less but no less strictly. Two at least, or nothing is compared.
  ASSERT_GE(r.M_dem.size(), static_cast<std::size_t>(r.start_cycle) + 3);
  const int first = r.start_cycle + 1;
  const MapError e = map_error(r.M_kernel, r.M_dem, r.M_kernel_dem_err, first);
  const MapError frozen = map_error(frozen_prediction(r), r.M_dem, r.M_kernel_dem_err, first);
  std::printf("random: %zu cycles; pooled map rms z %.2f, max z %.2f; frozen rms z %.2f; states %zu\n",
              r.M_dem.size() - 1, e.rms_z, e.max_z, frozen.rms_z, r.states.size());
  expect_within_error(e);
  // Must fail: a map that moves nothing (the DEM mixes: M rises well beyond its error).
  EXPECT_GT(r.M_dem.back(), 4.0 * r.M_dem_err.back());
  EXPECT_FALSE(within_error(frozen)) << "rms z = " << frozen.rms_z << ", max z = " << frozen.max_z;
  // The states: every sample's state is one of r.states, with its count.
  std::size_t counted = 0;
  for (std::size_t n : r.state_samples) counted += n;
  EXPECT_EQ(counted, r.samples);
  if (r.states.size() < 2) {
    // A realization without a jam during any pass (1 of 6 seeds): nothing to condition on.
    EXPECT_TRUE(r.M_state.empty());
    return;
  }
  ASSERT_EQ(r.M_state.size(), r.M_kernel.size());
  EXPECT_DOUBLE_EQ(r.M_state[r.start_cycle], r.M_dem[r.start_cycle]);
  const MapError es = map_error(r.M_state, r.M_dem, r.M_state_dem_err, first);
  std::printf("random: state-conditioned map rms z %.2f, max z %.2f (replaced columns %zu)\n", es.rms_z, es.max_z,
              r.state_replaced_columns);
  expect_within_error(es);
  EXPECT_FALSE(within_error(map_error(frozen_prediction(r), r.M_dem, r.M_state_dem_err, first)));
}

// The pass states from the events, exactly: orifice k's bit when a jam or
// valve spell of k overlaps the pass (or its last window tau).
TEST(PassStates, JamAndValveSpellsFromTheEventsSetTheirOrificesBits) {
  jamix::mapping::PassFile f;
  auto pass = [&](double t0, double t1, std::uint32_t valves) {
    jamix::mapping::PassRecord p;
    p.t_entry = t0, p.t_exit = t1, p.state = valves;
    f.passes.push_back(p);
    f.first.push_back(false);
  };
  pass(0.0, 9.0, 0);    // before the jam of orifice 2
  pass(5.0, 12.0, 0);   // overlaps it
  pass(21.0, 30.0, 1);  // after its unjam; valve 1 was closed during it (passes.csv's bit)
  pass(25.0, 45.0, 0);  // overlaps orifice 3's jam, which never ends
  pass(10.0, 50.0, 0);  // both jams
  pass(51.0, 53.0, 0);  // after orifice 4's jam, ended by its valve closing at 50, which reopened at 52
  pass(56.0, 58.0, 0);  // orifice 4 open and flowing again
  std::vector<jamix::arches::Event> events;
  auto event = [&](double t, jamix::arches::EventKind kind, int orifice) { events.push_back({t, kind, orifice, {}}); };
  // Written out of time order, as the detector dates jams back: orifice 2's unjam comes first.
  event(20.0, jamix::arches::EventKind::Unjam, 2);
  event(10.0, jamix::arches::EventKind::Jam, 2);
  event(40.0, jamix::arches::EventKind::Jam, 3);
  event(22.0, jamix::arches::EventKind::ValveClose, 1);
  event(28.0, jamix::arches::EventKind::ValveOpen, 1);
  event(46.0, jamix::arches::EventKind::Jam, 4);
  event(50.0, jamix::arches::EventKind::ValveClose, 4);
  event(52.0, jamix::arches::EventKind::ValveOpen, 4);
  jamix::mapping::PassFile whole = f;
  pass_states_from_events(whole, events);
  // (valve 1, closed 22..28, also falls inside the fourth and fifth passes.)
  const std::vector<std::uint32_t> expected = {0u, 2u, 1u, 4u | 1u, 1u | 2u | 4u | 8u, 4u | 8u, 4u};
  for (std::size_t k = 0; k < expected.size(); ++k) EXPECT_EQ(whole.passes[k].state, expected[k]) << "pass " << k;
  // Only the last 8 tau of each pass: the fifth (42..50) no longer sees orifice 2's jam (10..20), the
  // second (5..12, all of it) still does, and the third (22..30) keeps valve 1, now from the events.
  jamix::mapping::PassFile last = f;
  pass_states_from_events(last, events, 8.0);
  EXPECT_EQ(last.passes[4].state, 4u | 8u);
  EXPECT_EQ(last.passes[1].state, 2u);
  EXPECT_EQ(last.passes[2].state, 1u);
  // With a 1 tau window the third pass (29..30) saw neither: passes.csv's whole-pass valve bit is dropped.
  jamix::mapping::PassFile short_window = f;
  pass_states_from_events(short_window, events, 1.0);
  EXPECT_EQ(short_window.passes[2].state, 0u);
  // Must fail: without the events no pass sees a jam.
  jamix::mapping::PassFile none = f;
  pass_states_from_events(none, {});
  EXPECT_NE(none.passes[1].state, whole.passes[1].state);
}

// The mechanism split, exactly, on hand-made passes over three bands of
// [0, 30] (edges 0, 10, 20, 30): grain 1 enters at 4 after leaving at 4.5,
// is buried at 12 (the surface took it into band 1) and leaves at 21 (cross
// flow into band 2); grain 2 stays in band 0; grain 3 is never buried.
TEST(PassMechanisms, ShiftsAndBandChangesPerPart) {
  jamix::mapping::PassFile f;
  auto pass = [&](long long id, double x_entry, double x_exit, double x_buried, bool first) {
    jamix::mapping::PassRecord p;
    p.id = id, p.x_entry = x_entry, p.x_exit = x_exit, p.x_buried = x_buried;
    p.t_entry = static_cast<double>(f.passes.size()), p.t_exit = p.t_entry + 1.0;
    f.passes.push_back(p);
    f.first.push_back(first);
  };
  const double nan = std::nan("");
  pass(1, 4.0, 4.5, nan, true);
  pass(1, 4.0, 21.0, 12.0, false);
  pass(2, 5.0, 5.0, nan, true);
  pass(2, 5.5, 6.0, 5.5, false);
  pass(3, 15.0, 15.0, nan, true);
  pass(3, 15.0, 16.0, nan, false);
  const PassMechanisms m = pass_mechanisms(f, {0.0, 10.0, 20.0, 30.0});
  EXPECT_EQ(m.passes, 3u);
  EXPECT_EQ(m.buried, 2u);
  // Shifts: grain 1 insert -0.5, surface 8, below 9 (total 16.5); grain 2 insert 0.5, surface 0, below 0.5 (total 1).
  EXPECT_NEAR(m.rms_insert, std::sqrt((0.25 + 0.25) / 2), 1e-12);
  EXPECT_NEAR(m.rms_surface, std::sqrt(64.0 / 2), 1e-12);
  EXPECT_NEAR(m.rms_below, std::sqrt((81.0 + 0.25) / 2), 1e-12);
  EXPECT_NEAR(m.rms_total, std::sqrt((16.5 * 16.5 + 1.0) / 2), 1e-12);
  const double tt = 16.5 * 16.5 + 1.0;
  EXPECT_NEAR(m.share_surface, 16.5 * 8.0 / tt, 1e-12);
  EXPECT_NEAR(m.share_below, (16.5 * 9.0 + 0.5) / tt, 1e-12);
  EXPECT_NEAR(m.share_insert + m.share_surface + m.share_below, 1.0, 1e-12);
  EXPECT_DOUBLE_EQ(m.band_change_surface, 0.5);  // grain 1 only
  EXPECT_DOUBLE_EQ(m.band_change_below, 0.5);    // grain 1's cross flow
  EXPECT_DOUBLE_EQ(m.band_change_insert, 0.0);
  EXPECT_DOUBLE_EQ(m.band_change_total, 0.5);
  EXPECT_NEAR(m.band_change_below_err, std::sqrt(0.25 / 2), 1e-12);
  // Must fail: one band cannot be changed.
  EXPECT_THROW(pass_mechanisms(f, {0.0, 30.0}), jamix::InputError);
}

TEST(MapCompare, BadInputNamesTheProblem) {
  MapComparisonDef def;
  def.run_dir = "/nonexistent/run";
  EXPECT_THROW(compare_map_with_dem(def), jamix::InputError);
  def.cells = 2;
  try {
    compare_map_with_dem(def);
    FAIL() << "cells = 2 accepted";
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--cells 2"), std::string::npos) << e.what();
  }
}

}  // namespace
