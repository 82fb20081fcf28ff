// Tracer iteration and the mixing index M per cycle.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <memory>

#include "jamix/dem/errors.hpp"
#include "jamix/mapping/iteration.hpp"
#include "jamix/mapping/kernel.hpp"
#include "jamix/mapping/smooth_map.hpp"

using namespace jamix::mapping;

namespace {
// The controlled scene (DESIGN.md): 5 orifices, w = 15 d, edge 22.5 d, L = 105 d.
jamix::dem::SiloGeometry controlled() { return jamix::dem::SiloGeometry{}; }

MixingSetup midpoint_setup() {
  MixingSetup m;
  m.geometry = controlled();
  m.band_edges = bands_between_orifices(m.geometry);
  return m;
}

// Exact Ulam kernel of the slope-2 tent on [0, L] with 70 cells (dx = 1.5 d):
// band edges 30, 45, 60, 75 d and box edges 13.5, 28.5, ... d all lie on
// cell edges. Stratified samples make it exact (each cell maps onto two
// whole cells, half each).
TransferKernel tent_kernel(double L, int cells) {
  std::vector<MapSample> s;
  const int M = cells * 64;
  for (int i = 0; i < M; ++i) {
    const double x = (i + 0.5) * L / M;
    s.push_back({x, 2.0 * std::min(x, L - x), 0});
  }
  return learn_kernel(s, KernelOptions{cells, L});
}

// Standard error of M from counting noise: N_i(n) is a sum of independent
// tracer indicators, var ~ N_i(n); phi_i = N_i(n)/N_i(0).
double m_stderr(const MixingHistory& h, std::size_t n) {
  const std::size_t boxes = h.initial_box_amount.size();
  double var = 0.0;
  for (std::size_t i = 0; i < boxes; ++i) {
    const double Ni = h.phi[n][i] * h.initial_box_amount[i];
    var += Ni / (h.initial_box_amount[i] * h.initial_box_amount[i]);
  }
  return std::sqrt(var) / boxes / (1.0 - 1.0 / boxes);
}

TabulatedMap identity_with_spread(double L, double sigma) {
  TabulatedMap t;
  t.lo = 0.0;
  t.hi = L;
  t.value = {0.0, L};
  t.slope = {1.0, 1.0};
  t.spread = {sigma, sigma};
  return t;
}
}  // namespace

TEST(Mixing, FullyMixedPhiByHand) {
  // Midpoint bands [0,30], [30,45], [45,60], [60,75], [75,105]; boxes of 18 d
  // centred on 22.5, 37.5, ... Box 1 [13.5, 31.5] meets its band over 16.5 d:
  // phi_1 = 18 (30/105) / 16.5; inner boxes: 18 (15/105) / 15.
  const auto phi = fully_mixed_phi(midpoint_setup());
  ASSERT_EQ(phi.size(), 5u);
  EXPECT_NEAR(phi[0], 18.0 * (30.0 / 105.0) / 16.5, 1e-12);
  EXPECT_NEAR(phi[2], 18.0 * (15.0 / 105.0) / 15.0, 1e-12);
  EXPECT_NEAR(phi[4], phi[0], 1e-12);
  const double mean = (2 * phi[0] + 3 * phi[2]) / 5.0;
  EXPECT_NEAR(mixing_index(phi), (1.0 - mean) / 0.8, 1e-12);
  EXPECT_THROW(mixing_index(std::vector<double>{0.5}), jamix::InputError);
}

TEST(Mixing, TentKernelMixesFromZeroToTheFullyMixedValue) {
  const MixingSetup setup = midpoint_setup();
  const double L = setup.geometry.width();
  const TransferKernel k = tent_kernel(L, 70);
  const KernelStepper stepper(k);
  const TracerOptions opt{200000, 20, 42};
  const MixingHistory h = iterate_tracers(stepper, setup, opt);
  ASSERT_EQ(h.M.size(), 21u);
  EXPECT_EQ(h.M[0], 0.0);  // phi_i(0) = N_i(0)/N_i(0) = 1 exactly
  EXPECT_TRUE(h.warnings.empty());
  const double M_mixed = mixing_index(fully_mixed_phi(setup));
  EXPECT_GT(M_mixed, 0.96);  // 0.9656 by hand (FullyMixedPhiByHand)
  // The tent preserves the uniform density and mixes: after 20 cycles M sits
  // at the fully mixed value within counting noise (4 standard errors).
  EXPECT_NEAR(h.M[20], M_mixed, 4.0 * m_stderr(h, 20));
  // Conservation: every tracer stays in [0, L] every cycle.
  for (std::size_t n = 0; n < h.in_domain.size(); ++n) EXPECT_EQ(h.in_domain[n], opt.tracers) << "cycle " << n;
  for (double x : h.final_positions) ASSERT_TRUE(x >= 0.0 && x <= L);

  // The infinite-tracer limit: same kernel, concentrations. With band and
  // box edges on cell edges, E[N_i(n)] / N_i(0) is exactly its phi_i(n).
  const MixingHistory c = concentration_mixing(k, setup, 60);
  EXPECT_EQ(c.M[0], 0.0);
  // P is doubly stochastic (each cell has preimages of total length dx) and
  // primitive, so m_c -> the uniform share geometrically; by 60 cycles the
  // remainder (5e-9 at 20 cycles) is below round-off scale.
  EXPECT_NEAR(c.M[60], M_mixed, 1e-12);
  for (std::size_t n = 1; n <= 20; ++n) EXPECT_NEAR(h.M[n], c.M[n], 4.0 * m_stderr(h, n)) << "cycle " << n;
}

TEST(Mixing, DeterministicBySeed) {
  const MixingSetup setup = midpoint_setup();
  const KernelStepper stepper(tent_kernel(setup.geometry.width(), 70));
  const MixingHistory a = iterate_tracers(stepper, setup, TracerOptions{5000, 5, 7});
  const MixingHistory b = iterate_tracers(stepper, setup, TracerOptions{5000, 5, 7});
  const MixingHistory c = iterate_tracers(stepper, setup, TracerOptions{5000, 5, 8});
  EXPECT_EQ(a.M, b.M);
  EXPECT_EQ(a.final_positions, b.final_positions);
  EXPECT_NE(a.final_positions, c.final_positions);
}

TEST(Mixing, DiffusionMatchesTheMethodOfImages) {
  // Identity map plus Gaussian spread sigma, reflected at the walls: after n
  // cycles a tracer from y is distributed as the Gaussian of sd sigma sqrt(n)
  // folded at 0 and L (folding commutes with symmetric steps), so
  // phi_i(n) = (1/|A_i|) int_box dx int_band dy [G(x-y) + G(x+y) + G(2L-x-y)],
  // A_i = box_i ∩ band_i.
  const MixingSetup setup = midpoint_setup();
  const double L = setup.geometry.width(), sigma = 3.0;
  const SmoothMapStepper stepper(identity_with_spread(L, sigma), L);
  const MixingHistory h = iterate_tracers(stepper, setup, TracerOptions{200000, 10, 3});
  const auto edges = setup.edges();
  auto band_mass = [&](double x, double a, double b, double s) {  // int_a^b of the folded kernel at x
    auto Phi = [](double z) { return 0.5 * std::erfc(-z / std::sqrt(2.0)); };
    return (Phi((x - a) / s) - Phi((x - b) / s)) + (Phi((-x - a) / s) - Phi((-x - b) / s)) +
           (Phi((2 * L - x - a) / s) - Phi((2 * L - x - b) / s));
  };
  for (int n : {1, 4, 10}) {
    const double s = sigma * std::sqrt(static_cast<double>(n));
    std::vector<double> phi;
    for (int i = 0; i < 5; ++i) {
      const double c = setup.geometry.orifice_center(i + 1);
      const double lo = c - 9.0, hi = c + 9.0;
      const double a = edges[i], b = edges[i + 1];
      const double own = std::min(hi, b) - std::max(lo, a);
      const int q = 2000;  // midpoint rule over the box; the integrand is smooth on the scale s >= 3 d
      double sum = 0.0;
      for (int m = 0; m < q; ++m) sum += band_mass(lo + (m + 0.5) * (hi - lo) / q, a, b, s) * (hi - lo) / q;
      phi.push_back(sum / own);
    }
    const double expected = mixing_index(phi);
    EXPECT_GT(expected, 0.0);
    EXPECT_NEAR(h.M[n], expected, 4.0 * m_stderr(h, n)) << "cycle " << n;
  }
}

TEST(Mixing, LearnedSmoothTentMixesToTheFullyMixedValue) {
  // Learn F from noise-free tent samples on [0, L], tabulate it, iterate with
  // the learned spread (~0): the smooth path (2b -> 3 ii) mixes like the tent.
  const MixingSetup setup = midpoint_setup();
  const double L = setup.geometry.width();
  std::vector<MapSample> s;
  for (int i = 0; i < 4000; ++i) {
    const double x = (i + 0.5) * L / 4000;
    s.push_back({x, 2.0 * std::min(x, L - x), 0});
  }
  const SmoothMap map = SmoothMap::fit(s);
  EXPECT_LT(map.spread(50.0), 1e-6 * L);
  const SmoothMapStepper stepper(TabulatedMap::from(map, 0.0, L), L);
  const MixingHistory h = iterate_tracers(stepper, setup, TracerOptions{100000, 25, 5});
  EXPECT_EQ(h.M[0], 0.0);
  EXPECT_NEAR(h.M[25], mixing_index(fully_mixed_phi(setup)), 4.0 * m_stderr(h, 25));
  for (double x : h.final_positions) ASSERT_TRUE(x >= 0.0 && x <= L);
}

TEST(Mixing, SwitchedStepperFollowsTheStateSequence) {
  const MixingSetup setup = midpoint_setup();
  const double L = setup.geometry.width();
  auto still = std::make_shared<SmoothMapStepper>(identity_with_spread(L, 0.0), L, false);
  auto tent = std::make_shared<KernelStepper>(tent_kernel(L, 70));
  const SwitchedStepper switched({0u, 5u}, {still, tent}, {0u, 0u, 5u, 0u, 5u});
  const MixingHistory h = iterate_tracers(switched, setup, TracerOptions{20000, 5, 1});
  EXPECT_EQ(h.M[1], 0.0);  // state 0 leaves every tracer where it is
  EXPECT_EQ(h.M[2], 0.0);
  EXPECT_GT(h.M[3], 0.3);  // one tent cycle already mixes
  EXPECT_EQ(h.M[4], h.M[3]);
  EXPECT_NE(h.M[5], h.M[4]);
  // Must-fail: a state with no map, and more cycles than states.
  EXPECT_THROW(SwitchedStepper({0u, 5u}, {still, tent}, {0u, 3u}), jamix::InputError);
  EXPECT_THROW(iterate_tracers(switched, setup, TracerOptions{20000, 6, 1}), jamix::InputError);
}

TEST(Mixing, LearnedStateMapsDriveTheTracers) {
  // Two states on [0, L]: 0 = tent (mixes), 3 = identity (holds). Learn one
  // map per state from samples, then drive tracers with a given sequence:
  // M holds in identity cycles and changes in tent cycles.
  const MixingSetup setup = midpoint_setup();
  const double L = setup.geometry.width();
  std::vector<MapSample> s;
  for (int i = 0; i < 3000; ++i) {
    const double x = (i + 0.5) * L / 3000;
    s.push_back({x, 2.0 * std::min(x, L - x), 0u});
    s.push_back({x, x, 3u});
  }
  const StateConditionedMaps maps = learn_state_maps(s);
  const SwitchedStepper stepper = make_state_stepper(maps, L, {3u, 0u, 3u, 0u});
  const MixingHistory h = iterate_tracers(stepper, setup, TracerOptions{50000, 4, 2});
  // Identity is fitted exactly (a line), tabulated exactly, spread ~0: a
  // tracer moves by round-off only, which cannot cross a box edge except
  // for tracers within ~1e-12 d of one (none in practice).
  EXPECT_EQ(h.M[1], 0.0);
  EXPECT_GT(h.M[2], 0.3);
  EXPECT_NEAR(h.M[3], h.M[2], 1e-4);  // a boundary tracer or two at most
  EXPECT_GT(std::abs(h.M[4] - h.M[3]), 1e-3);  // M need not grow monotonically (one tent cycle overshoots)
}

TEST(Mixing, SetupValidationAndWarnings) {
  MixingSetup bad = midpoint_setup();
  bad.band_edges[2] = bad.band_edges[1];  // not increasing
  EXPECT_THROW(bad.validate(), jamix::InputError);
  MixingSetup few = midpoint_setup();
  few.band_edges.pop_back();
  EXPECT_THROW(few.validate(), jamix::InputError);
  MixingSetup box = midpoint_setup();
  box.box_width = 0.0;
  EXPECT_THROW(box.validate(), jamix::InputError);

  // Equal-width bands (21 d) on the controlled silo put orifice 1 (22.5 d)
  // outside band 1 [0, 21]: a warning, not an error.
  MixingSetup equal;
  equal.geometry = controlled();
  const KernelStepper stepper(tent_kernel(equal.geometry.width(), 70));
  const MixingHistory h = iterate_tracers(stepper, equal, TracerOptions{20000, 1, 1});
  EXPECT_FALSE(h.warnings.empty());
  // The random scene (D = 2 d, edge 7.5 d; L = 2 edge + 4 w = 75 d): equal
  // bands of 15 d are centred on the orifices.
  MixingSetup random_scene;
  random_scene.geometry.orifice_width = 2.0;
  random_scene.geometry.edge = 7.5;
  const KernelStepper stepper2(tent_kernel(random_scene.geometry.width(), 50));
  EXPECT_TRUE(iterate_tracers(stepper2, random_scene, TracerOptions{20000, 1, 1}).warnings.empty());

  // The kernel's width must be the silo's.
  EXPECT_THROW(iterate_tracers(stepper2, equal, TracerOptions{20000, 1, 1}), jamix::InputError);
  // Too few tracers to populate every box with its own colour.
  EXPECT_THROW(iterate_tracers(stepper, equal, TracerOptions{3, 1, 1}), jamix::InputError);
}

// Issue 8: a map iterated for 1e6 cycles loses no tracer (every one stays in
// [0, L], none turns NaN) and still measures what it should: the slope-2
// tent's invariant density is uniform, so late M averages the fully mixed
// value. 100 tracers keep this a few seconds; the kernel and the smooth map with
// spread (reflected at the walls) both run the full million.
TEST(Mixing, AMillionCyclesLoseNoTracer) {
  const MixingSetup setup = midpoint_setup();
  const double L = setup.geometry.width();
  TracerOptions opt;
  opt.tracers = 100;
  opt.cycles = 1000000;
  const TransferKernel k = tent_kernel(L, 70);
  const KernelStepper kernel(k);
  const SmoothMapStepper smooth(identity_with_spread(L, 2.0), L, true);
  const double M_mixed = mixing_index(fully_mixed_phi(setup));
  for (const TracerStepper* stepper : {static_cast<const TracerStepper*>(&kernel), static_cast<const TracerStepper*>(&smooth)}) {
    const MixingHistory h = iterate_tracers(*stepper, setup, opt);
    ASSERT_EQ(h.in_domain.size(), static_cast<std::size_t>(opt.cycles) + 1);
    EXPECT_EQ(*std::min_element(h.in_domain.begin(), h.in_domain.end()), opt.tracers);
    EXPECT_EQ(*std::max_element(h.in_domain.begin(), h.in_domain.end()), opt.tracers);
    // Mean of M over the last 1e5 cycles: each M has a counting error of ~0.2
    // with 100 tracers (about 7 per box); the samples decorrelate within a few
    // cycles for the tent and within L^2 / (pi^2 sigma^2) ~ 300 cycles for a
    // 2 d spread across 105 d, so the mean is good to ~0.01; tolerance 0.05.
    double sum = 0.0;
    for (std::size_t n = h.M.size() - 100000; n < h.M.size(); ++n) sum += h.M[n];
    EXPECT_NEAR(sum / 100000.0, M_mixed, 0.05);
  }
}
