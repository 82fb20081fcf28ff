// The mixing meter: boxes over the orifices, phi_i = N_i(t)/N_i(0), M = (1 - <phi>)/(1 - 1/n_o).
#include "jamix/study/analysis/mixing.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>

#include "jamix/dem/errors.hpp"

namespace js = jamix::study;
using jamix::Vec3;
using jamix::dem::SiloGeometry;

namespace {

// The controlled scene: edge 22.5, w 15, L 105. Its outer bands are 30 d wide, the inner ones 15 d.
SiloGeometry controlled_geometry() { return SiloGeometry{5, 3.0, 15.0, 22.5, 3.0}; }
// Equal bands: edge 7.5, w 15, L 75, every band [15 (k-1), 15 k). With box_width 15 each box holds its own
// band only, so a uniform mixture has E[phi_i] = 1/5 exactly.
SiloGeometry equal_band_geometry() { return SiloGeometry{5, 2.0, 15.0, 7.5, 3.0}; }

struct Grains {
  std::vector<Vec3> position;
  std::vector<int> color;
  std::vector<std::uint8_t> mobile;
};

// Band of a grain at x: the band centred over orifice k spans the midpoints to its neighbours; the outer
// bands reach the walls.
int band_of(double x, const SiloGeometry& g) {
  const int k = static_cast<int>(std::floor((x - (g.edge - 0.5 * g.spacing)) / g.spacing));
  return std::clamp(k, 0, g.orifices - 1);
}

// A simple cubic lattice of unit spacing filling the silo: x = 0.5 .. L - 0.5, y = 0.5, 1.5, 2.5,
// z = 0.5 .. layers - 0.5, coloured by band.
Grains lattice(const SiloGeometry& g, int layers) {
  Grains s;
  const int columns = static_cast<int>(std::lround(g.width()));
  for (int iz = 0; iz < layers; ++iz)
    for (int ix = 0; ix < columns; ++ix)
      for (int iy = 0; iy < 3; ++iy) {
        const Vec3 p(0.5 + ix, 0.5 + iy, 0.5 + iz);
        s.position.push_back(p);
        s.color.push_back(band_of(p.x(), g));
        s.mobile.push_back(1);
      }
  return s;
}

// Indices of mobile grains of colour c whose centre lies in [x0, x1) x [z0, z1), in storage order.
std::vector<std::size_t> select(const Grains& s, int c, double x0, double x1, double z0, double z1) {
  std::vector<std::size_t> out;
  for (std::size_t j = 0; j < s.position.size(); ++j) {
    const Vec3& p = s.position[j];
    if (s.color[j] == c && p.x() >= x0 && p.x() < x1 && p.z() >= z0 && p.z() < z1) out.push_back(j);
  }
  return out;
}

js::MixingMeterDef def_with(std::vector<double> heights, double width = 18.0) {
  js::MixingMeterDef d;
  d.heights = std::move(heights);
  d.box_width = width;
  return d;
}

}  // namespace

TEST(Mixing, IndexFormula) {
  EXPECT_EQ(js::mixing_index(1.0, 5), 0.0);   // no mixing
  EXPECT_EQ(js::mixing_index(0.2, 5), 1.0);   // complete mixing, <phi> = 1/n_o
  EXPECT_DOUBLE_EQ(js::mixing_index(0.6, 5), 0.5);
  EXPECT_DOUBLE_EQ(js::mixing_index(0.5, 2), 1.0);
  EXPECT_THROW(js::mixing_index(0.5, 1), jamix::InputError);  // 1 - 1/n_o = 0
}

TEST(Mixing, BoxesSitOverTheOrificesAtEachHeight) {
  const auto boxes = js::mixing_boxes(def_with({4.0, 30.0}), controlled_geometry());
  ASSERT_EQ(boxes.size(), 10u);
  // Orifice k at x = 22.5 + 15 (k - 1); box 18 wide, 4 high.
  EXPECT_EQ(boxes[0].orifice, 1);
  EXPECT_DOUBLE_EQ(boxes[0].x_min, 13.5);
  EXPECT_DOUBLE_EQ(boxes[0].x_max, 31.5);
  EXPECT_DOUBLE_EQ(boxes[0].z_min, 2.0);
  EXPECT_DOUBLE_EQ(boxes[0].z_max, 6.0);
  EXPECT_EQ(boxes[9].orifice, 5);
  EXPECT_DOUBLE_EQ(boxes[9].height, 30.0);
  EXPECT_DOUBLE_EQ(boxes[9].x_min, 82.5 - 9.0);
  EXPECT_DOUBLE_EQ(boxes[9].z_max, 32.0);
  // Half-open: the lower and left faces belong to the box, the upper and right faces do not.
  EXPECT_TRUE(boxes[0].contains(Vec3(13.5, 7.0, 2.0)));
  EXPECT_FALSE(boxes[0].contains(Vec3(31.5, 0.0, 4.0)));
  EXPECT_FALSE(boxes[0].contains(Vec3(20.0, 0.0, 6.0)));
}

TEST(Mixing, InitialCountsMatchAHandCount) {
  // Controlled scene, box z in [2, 6): 4 lattice layers x 3 rows in y = 12 grains per column. Box 1 spans
  // x in [13.5, 31.5): columns 13.5 .. 30.5 of which 13.5 .. 29.5 (17) are band 0 -> 204. Boxes 2-4 hold
  // 15 columns of their own band -> 180. Box 5, [73.5, 91.5): own band from x = 75.5 -> 16 columns -> 192.
  const auto g = controlled_geometry();
  const auto s = lattice(g, 40);
  const js::MixingMeter meter(def_with({4.0}), g, s.position, s.color, s.mobile);
  EXPECT_EQ(meter.initial_counts()[0], (std::vector<int>{204, 180, 180, 180, 192}));
}

TEST(Mixing, UnmixedStatesGiveExactlyZero) {
  const auto g = controlled_geometry();
  auto s = lattice(g, 40);
  const js::MixingMeter meter(def_with({4.0, 8.0, 30.0}), g, s.position, s.color, s.mobile);
  for (double m : meter.measure(s.position, s.color, s.mobile)) EXPECT_EQ(m, 0.0);
  // Plug flow by one layer: the bottom layer leaves, every grain drops by 1 d, a fresh layer of band colours
  // enters at the top. Different grains, same colours in every box: still exactly 0.
  Grains next;
  for (std::size_t j = 0; j < s.position.size(); ++j) {
    if (s.position[j].z() < 1.0) continue;
    next.position.push_back(s.position[j] - Vec3(0, 0, 1));
    next.color.push_back(s.color[j]);
    next.mobile.push_back(1);
  }
  for (std::size_t j = 0; j < s.position.size(); ++j)
    if (s.position[j].z() > 39.0) {
      next.position.push_back(s.position[j]);
      next.color.push_back(s.color[j]);
      next.mobile.push_back(1);
    }
  ASSERT_EQ(next.position.size(), s.position.size());
  for (double m : meter.measure(next.position, next.color, next.mobile)) EXPECT_EQ(m, 0.0);
}

TEST(Mixing, SwappingColoursBetweenTwoBoxesGivesTheHandValue) {
  // Equal bands, box width 15: every box starts with N_i(0) = 15 x 12 = 180 grains of its own colour.
  // Swap the colours of 10 band-0 grains in box 1 and 10 band-1 grains in box 2: N_1 = N_2 = 170, so
  // <phi> = (3 + 2 * 170/180) / 5 = 1 - 1/45 and M = (1/45) / (4/5) = 1/36.
  const auto g = equal_band_geometry();
  auto s = lattice(g, 40);
  const js::MixingMeter meter(def_with({4.0}, 15.0), g, s.position, s.color, s.mobile);
  EXPECT_EQ(meter.initial_counts()[0], (std::vector<int>(5, 180)));
  const auto a = select(s, 0, 0.0, 15.0, 2.0, 6.0), b = select(s, 1, 15.0, 30.0, 2.0, 6.0);
  ASSERT_GE(a.size(), 10u);
  ASSERT_GE(b.size(), 10u);
  for (int j = 0; j < 10; ++j) std::swap(s.color[a[static_cast<std::size_t>(j)]], s.color[b[static_cast<std::size_t>(j)]]);
  const auto m = meter.measure_detail(s.position, s.color, s.mobile);
  EXPECT_NEAR(m.M[0], 1.0 / 36.0, 1e-15);
  EXPECT_EQ(m.count[0], (std::vector<int>{170, 170, 180, 180, 180}));
  EXPECT_DOUBLE_EQ(m.phi[0][0], 17.0 / 18.0);
}

TEST(Mixing, AGrainInTheOverlapCountsForTheBoxOfItsColour) {
  // Controlled scene: boxes 1 ([13.5, 31.5)) and 2 ([28.5, 46.5)) overlap in [28.5, 31.5). Recolour the 12
  // band-0 grains of column x = 29.5 in the z = 4 box to colour 1: N_1 = 204 - 12 = 192, N_2 = 180 + 12 = 192.
  // <phi> = (16/17 + 16/15 + 3) / 5 = 1277/1275, so M = (-2/1275) / (4/5) = -1/510: phi_2 > 1, M < 0.
  const auto g = controlled_geometry();
  auto s = lattice(g, 40);
  const js::MixingMeter meter(def_with({4.0}), g, s.position, s.color, s.mobile);
  const auto column = select(s, 0, 29.0, 30.0, 2.0, 6.0);
  ASSERT_EQ(column.size(), 12u);
  for (std::size_t j : column) s.color[j] = 1;
  const auto m = meter.measure_detail(s.position, s.color, s.mobile);
  EXPECT_EQ(m.count[0], (std::vector<int>{192, 192, 180, 180, 192}));
  EXPECT_NEAR(m.M[0], -1.0 / 510.0, 1e-15);
}

TEST(Mixing, GrainsMovingBetweenHeightsCountInTheRightBox) {
  const auto g = equal_band_geometry();
  auto s = lattice(g, 40);
  const js::MixingMeter meter(def_with({4.0, 30.0}, 15.0), g, s.position, s.color, s.mobile);
  // Lift 6 colour-2 grains from box 3 at z = 4 into box 3 at z = 30 (z in [28, 32)):
  // z = 4: phi_3 = 174/180, <phi> = 1 - 6/900, M = (6/900)/(4/5) = 1/120; z = 30: phi_3 = 186/180, M = -1/120.
  const auto lifted = select(s, 2, 30.0, 45.0, 2.0, 6.0);
  for (int j = 0; j < 6; ++j) s.position[lifted[static_cast<std::size_t>(j)]].z() = 29.9;
  auto m = meter.measure(s.position, s.color, s.mobile);
  EXPECT_NEAR(m[0], 1.0 / 120.0, 1e-15);
  EXPECT_NEAR(m[1], -1.0 / 120.0, 1e-15);
  // A colour-0 grain from box 1 at z = 4 lands over orifice 2 at z = 30: it leaves box 1 (z = 4: 7/900 lost,
  // M = 7/720) but does not count at z = 30, where box 2 counts colour 1 only.
  const auto moved = select(s, 0, 0.0, 15.0, 2.0, 6.0).front();
  s.position[moved] = Vec3(20.5, 1.5, 30.1);
  m = meter.measure(s.position, s.color, s.mobile);
  EXPECT_NEAR(m[0], 7.0 / 720.0, 1e-15);
  EXPECT_NEAR(m[1], -1.0 / 120.0, 1e-15);
  // Half-open faces: a grain of colour 0 exactly on box 1's top face z = 6 is out, on the bottom z = 2 in.
  s.position[moved] = Vec3(7.5, 0.5, 6.0);
  EXPECT_NEAR(meter.measure(s.position, s.color, s.mobile)[0], 7.0 / 720.0, 1e-15);
  s.position[moved] = Vec3(7.5, 0.5, 2.0);
  EXPECT_NEAR(meter.measure(s.position, s.color, s.mobile)[0], 6.0 / 720.0, 1e-15);
}

TEST(Mixing, AShuffledColouringIsCompletelyMixed) {
  // Random permutations of the colours (each grain's colour i with probability K_i / N exactly).
  // E[N_i(t)] = n_i K_i / N, n_i = grains in box i. Var N_i = n_i p_i (1 - p_i) (N - n_i) / (N - 1)
  // (hypergeometric); covariances between boxes are < 4 % of the variances here and ignored, so
  // sd(M) ~ sqrt(sum_i Var N_i / N_i(0)^2) / (n_o (1 - 1/n_o)).
  struct Case {
    SiloGeometry g;
    double width;
    double expected;  // E[M]
  };
  // Equal bands, box = band: E[phi_i] = 1/5, E[M] = 1. Controlled scene (hand count, see
  // InitialCountsMatchAHandCount; 216 grains per box, p = 2/7, 1/7, 1/7, 1/7, 2/7):
  // E[phi] = (216 * 2/7 / 204, 216/7/180 (x3), 216 * 2/7 / 192), E[M] = (1 - mean) / 0.8 = 0.96544.
  const double controlled =
      (1.0 - (216.0 * 2 / 7 / 204 + 3 * 216.0 / 7 / 180 + 216.0 * 2 / 7 / 192) / 5.0) / 0.8;
  for (const Case& c : {Case{equal_band_geometry(), 15.0, 1.0}, Case{controlled_geometry(), 18.0, controlled}}) {
    const auto s = lattice(c.g, 40);
    const js::MixingMeter meter(def_with({4.0}, c.width), c.g, s.position, s.color, s.mobile);
    const auto& n0 = meter.initial_counts()[0];
    const double N = static_cast<double>(s.position.size());
    double var_sum = 0.0;
    for (int i = 0; i < 5; ++i) {
      const auto& box = meter.boxes()[static_cast<std::size_t>(i)];
      double n_i = 0, K_i = 0;
      for (std::size_t j = 0; j < s.position.size(); ++j) {
        n_i += box.contains(s.position[j]);
        K_i += s.color[j] == i;
      }
      const double p = K_i / N;
      var_sum += n_i * p * (1 - p) * (N - n_i) / (N - 1) / (double(n0[i]) * n0[i]);
    }
    const double sd = std::sqrt(var_sum) / 4.0;  // n_o (1 - 1/n_o) = 4; equal bands: 0.0165
    const int seeds = 50;
    double sum = 0, sum_sq = 0;
    for (int seed = 1; seed <= seeds; ++seed) {
      auto colors = s.color;
      std::mt19937_64 rng(static_cast<std::uint64_t>(seed));
      std::shuffle(colors.begin(), colors.end(), rng);
      const double m = meter.measure(s.position, colors, s.mobile)[0];
      sum += m;
      sum_sq += m * m;
    }
    const double mean = sum / seeds, sample_sd = std::sqrt((sum_sq - seeds * mean * mean) / (seeds - 1));
    // Mean of 50 within 4 standard errors; the sample sd within 40 % (its relative sd is 1/sqrt(98) = 10 %).
    EXPECT_NEAR(mean, c.expected, 4.0 * sd / std::sqrt(double(seeds))) << "expected sd " << sd;
    EXPECT_NEAR(sample_sd / sd, 1.0, 0.4);
    // And the unshuffled colouring is nowhere near: M = 0 is 50 sd away.
    EXPECT_GT(c.expected / sd, 50.0);
  }
}

TEST(Mixing, OnlyMobileGrainsCount) {
  const auto g = equal_band_geometry();
  auto s = lattice(g, 40);
  const js::MixingMeter meter(def_with({4.0}, 15.0), g, s.position, s.color, s.mobile);
  // Freeze (valve) 18 colour-0 grains of box 1: N_1 = 162, M = (18/900)/(4/5) = 1/40.
  const auto frozen = select(s, 0, 0.0, 15.0, 2.0, 6.0);
  for (int j = 0; j < 18; ++j) s.mobile[frozen[static_cast<std::size_t>(j)]] = 0;
  EXPECT_NEAR(meter.measure(s.position, s.color, s.mobile)[0], 1.0 / 40.0, 1e-15);
  // An empty mask means all mobile.
  EXPECT_EQ(meter.measure(s.position, s.color)[0], 0.0);
  // Uncoloured grains (-1) never count.
  for (std::size_t j : frozen) s.color[j] = -1;
  EXPECT_NEAR(meter.measure(s.position, s.color)[0], (double(frozen.size()) / 900.0) / 0.8, 1e-15);
}

TEST(Mixing, EmptyBoxAtTheStartIsAnErrorThatNamesTheBox) {
  const auto g = equal_band_geometry();
  auto s = lattice(g, 40);
  for (std::size_t j : select(s, 3, 45.0, 60.0, 28.0, 32.0)) s.mobile[j] = 0;  // box over orifice 4 at z = 30
  try {
    js::MixingMeter meter(def_with({4.0, 30.0}, 15.0), g, s.position, s.color, s.mobile);
    FAIL() << "no error";
  } catch (const jamix::InputError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("orifice 4 at z = 30 d"), std::string::npos) << what;
  }
  // A box above the fill (the lattice is 40 d high) is empty too.
  EXPECT_THROW(js::MixingMeter(def_with({110.0}), controlled_geometry(), lattice(controlled_geometry(), 40).position,
                               lattice(controlled_geometry(), 40).color),
               jamix::InputError);
}

TEST(Mixing, BadInputIsAnInputError) {
  const auto g = equal_band_geometry();
  const auto s = lattice(g, 10);
  auto bad_def = [&](js::MixingMeterDef d) { EXPECT_THROW(d.validate(), jamix::InputError); };
  bad_def(def_with({}));
  bad_def(def_with({4.0, -1.0}));
  bad_def(def_with({std::nan("")}));
  bad_def(def_with({4.0}, 0.0));
  js::MixingMeterDef tall;
  tall.box_height = std::numeric_limits<double>::infinity();
  bad_def(tall);
  EXPECT_NO_THROW(js::MixingMeterDef{}.validate());
  // Sizes that do not pair up.
  const std::vector<int> short_colors(s.color.begin(), s.color.end() - 1);
  EXPECT_THROW(js::MixingMeter(def_with({4.0}, 15.0), g, s.position, short_colors), jamix::InputError);
  const js::MixingMeter meter(def_with({4.0}, 15.0), g, s.position, s.color);
  EXPECT_THROW(meter.measure(s.position, short_colors), jamix::InputError);
  const std::vector<std::uint8_t> short_mask(3, 1);
  EXPECT_THROW(meter.measure(s.position, s.color, short_mask), jamix::InputError);
  // One orifice: M is undefined.
  SiloGeometry one = g;
  one.orifices = 1;
  EXPECT_THROW(js::mixing_boxes(def_with({4.0}), one), jamix::InputError);
}

TEST(Mixing, SnapshotOverloadsAgreeAndSkipFrozenGrains) {
  const auto g = equal_band_geometry();
  auto s = lattice(g, 40);
  jamix::dem::Snapshot snap;
  for (std::size_t j = 0; j < s.position.size(); ++j) {
    snap.id.push_back(static_cast<std::int64_t>(j + 1));
    snap.type.push_back(1);
    snap.position.push_back(s.position[j]);
    snap.radius.push_back(0.5);
    snap.velocity.push_back(Vec3::Zero());
    snap.color.push_back(s.color[j]);
  }
  snap.has_color = true;
  // Frozen floor-like grains of colour 0 inside box 1: type 2, never counted.
  for (int j = 0; j < 5; ++j) {
    snap.id.push_back(100000 + j);
    snap.type.push_back(2);
    snap.position.push_back(Vec3(1.0 + j, 1.0, 3.0));
    snap.radius.push_back(0.575);
    snap.velocity.push_back(Vec3::Zero());
    snap.color.push_back(0);
  }
  const js::MixingMeter meter(def_with({4.0}, 15.0), g, snap);
  EXPECT_EQ(meter.initial_counts()[0], (std::vector<int>(5, 180)));
  // Same swap as SwappingColoursBetweenTwoBoxesGivesTheHandValue, applied to the snapshot.
  const auto a = select(s, 0, 0.0, 15.0, 2.0, 6.0), b = select(s, 1, 15.0, 30.0, 2.0, 6.0);
  for (int j = 0; j < 10; ++j)
    std::swap(snap.color[a[static_cast<std::size_t>(j)]], snap.color[b[static_cast<std::size_t>(j)]]);
  EXPECT_NEAR(meter.measure(snap)[0], 1.0 / 36.0, 1e-15);
  snap.has_color = false;
  EXPECT_THROW(meter.measure(snap), jamix::InputError);
}
