// The silo built out of grains: orifice gaps of the right width, no overlaps
// in the initial lattice, colour bands centred over the orifices, bad geometry
// refused by name.
#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "jamix/dem/errors.hpp"
#include "jamix/dem/silo_builder.hpp"

namespace {

using jamix::Vec3;
using jamix::dem::SiloBuildDef;
using jamix::dem::World;

SiloBuildDef small_silo(double thickness) {
  SiloBuildDef s;
  s.geometry.orifices = 3;
  s.geometry.orifice_width = 3.0;
  s.geometry.spacing = 8.0;
  s.geometry.edge = 5.0;
  s.geometry.thickness = thickness;
  s.fill_height = 8.0;
  return s;
}

struct Built {
  std::unique_ptr<World> world;
  jamix::dem::SiloLayout layout;
};

Built build(const SiloBuildDef& s, std::uint64_t seed = 1) {
  Built b;
  b.world = std::make_unique<World>(jamix::dem::silo_world_def(s, jamix::dem::initial_column_height(s)));
  std::mt19937_64 rng(seed);
  b.layout = jamix::dem::build_silo(*b.world, s, rng);
  return b;
}

class SiloBuilder : public ::testing::TestWithParam<double> {};  // thickness: 3 (quasi-3D) or 0 (2D)

TEST_P(SiloBuilder, InitialLatticeHasNoOverlaps) {
  SiloBuildDef s = small_silo(GetParam());
  s.polydispersity = 0.3;  // the widest spread the issue asks about
  const Built b = build(s);
  const auto& st = b.world->state();
  const double py = b.world->def().period_y;
  for (std::size_t i = 0; i < st.size(); ++i) {
    if (b.world->info().wall[i]) continue;
    for (std::size_t j = 0; j < st.size(); ++j) {
      if (j == i) continue;
      Vec3 d = st.position[i] - st.position[j];
      if (py > 0) d[1] -= py * std::round(d[1] / py);
      ASSERT_GE(d.norm(), st.radius[i] + st.radius[j] - 1e-12) << "grains " << i << " and " << j;
    }
  }
  EXPECT_GT(b.layout.mobile_grains, 50u);
}

// The surfaces of the floor grains (plugs left out) nearest to x = xc on either side, measured
// from the built World: what a grain falling through the orifice meets.
std::pair<double, double> flanking_faces(const Built& b, double xc) {
  const auto& st = b.world->state();
  std::vector<bool> plug(st.size(), false);
  for (auto id : b.layout.plug_ids) plug[b.world->slot_of(id)] = true;
  double left_face = -1e9, right_face = 1e9;
  for (std::size_t i = 0; i < st.size(); ++i) {
    if (!b.world->info().wall[i] || plug[i] || st.position[i][2] > 0.0) continue;
    const double x = st.position[i][0], r = st.radius[i];
    if (x < xc) left_face = std::max(left_face, x + r);
    else right_face = std::min(right_face, x - r);
  }
  return {left_face, right_face};
}

TEST_P(SiloBuilder, OrificeGapsAreExactlyD) {
  SiloBuildDef s = small_silo(GetParam());
  const Built b = build(s);
  for (int k = 1; k <= s.geometry.orifices; ++k) {
    const double xc = s.geometry.orifice_center(k);
    const auto [left_face, right_face] = flanking_faces(b, xc);
    EXPECT_NEAR(right_face - left_face, s.geometry.orifice_width, 1e-9) << "orifice " << k;
    EXPECT_NEAR(0.5 * (right_face + left_face), xc, 1e-9) << "orifice " << k;
  }
}

TEST_P(SiloBuilder, ColourBandsAreCentredOverOrifices) {
  const SiloBuildDef s = small_silo(GetParam());
  for (int k = 1; k <= s.geometry.orifices; ++k)
    EXPECT_EQ(jamix::dem::color_band(s.geometry, s.geometry.orifice_center(k)), k - 1);
  // Boundaries half-way between orifices: 5 + 4 = 9 separates bands 0 and 1.
  EXPECT_EQ(jamix::dem::color_band(s.geometry, 8.99), 0);
  EXPECT_EQ(jamix::dem::color_band(s.geometry, 9.01), 1);
  EXPECT_EQ(jamix::dem::color_band(s.geometry, 0.0), 0);
  EXPECT_EQ(jamix::dem::color_band(s.geometry, s.geometry.width()), s.geometry.orifices - 1);
}

// The centred layout on the paper's controlled geometry (edge 22.5 d, w = 15 d):
// band k-1 spans the 15 d centred over orifice k, the 15 d by each wall are
// uncoloured; on the random geometry (edge 7.5 d, w = 14.875 d) the strip
// would be 0.06 d, under kMinUncoloredStrip, so the layout is the contiguous one.
TEST(ColourBands, CenteredLayoutLeavesTheWallStripsUncoloured) {
  using jamix::dem::BandLayout;
  using jamix::dem::color_band;
  jamix::dem::SiloGeometry g;  // the controlled geometry: L = 105 d
  g.band_layout = BandLayout::Centered;
  EXPECT_DOUBLE_EQ(g.uncolored_strip(), 15.0);
  EXPECT_EQ(color_band(g, 14.99), -1);
  EXPECT_EQ(color_band(g, 15.01), 0);
  EXPECT_EQ(color_band(g, 29.99), 0);
  EXPECT_EQ(color_band(g, 30.01), 1);
  EXPECT_EQ(color_band(g, 89.99), 4);
  EXPECT_EQ(color_band(g, 90.01), -1);
  EXPECT_EQ(color_band(g, 0.0), -1);
  const auto outer = jamix::dem::color_band_span(g, 0), inner = jamix::dem::color_band_span(g, 2);
  EXPECT_DOUBLE_EQ(outer.lo, 15.0);
  EXPECT_DOUBLE_EQ(outer.hi, 30.0);
  EXPECT_DOUBLE_EQ(inner.lo, 45.0);
  EXPECT_DOUBLE_EQ(inner.hi, 60.0);
  // An uncoloured replacement goes to the strip on its leaver's side.
  EXPECT_DOUBLE_EQ(jamix::dem::feed_span(g, -1, 20.0).hi, 15.0);
  EXPECT_DOUBLE_EQ(jamix::dem::feed_span(g, -1, 80.0).lo, 90.0);
  // The contiguous layout of the same geometry: the outer bands reach the walls.
  g.band_layout = BandLayout::Contiguous;
  EXPECT_DOUBLE_EQ(g.uncolored_strip(), 0.0);
  EXPECT_EQ(color_band(g, 0.0), 0);
  EXPECT_DOUBLE_EQ(jamix::dem::color_band_span(g, 0).lo, 0.0);
  // The random geometry: too narrow a strip to keep.
  jamix::dem::SiloGeometry r;
  r.edge = 7.5, r.spacing = 14.875, r.orifice_width = 2.3, r.band_layout = BandLayout::Centered;
  EXPECT_DOUBLE_EQ(r.uncolored_strip(), 0.0);
  EXPECT_EQ(color_band(r, 0.0), 0);
}

// The one parser of the layout names (scene key, --band-layout options, a run's summary): each name reads back as
// its layout, and nothing else is a layout, not even a name in other case or with a space.
TEST(ColourBands, LayoutNamesReadBack) {
  using jamix::dem::BandLayout;
  for (BandLayout b : {BandLayout::Contiguous, BandLayout::Centered})
    EXPECT_EQ(jamix::dem::band_layout_from_name(jamix::dem::band_layout_name(b)), b);
  for (const char* bad : {"", "Centered", "centred", "contiguous ", "lowest"})
    EXPECT_FALSE(jamix::dem::band_layout_from_name(bad).has_value()) << bad;
  EXPECT_STREQ(jamix::dem::band_layout_names(), "\"contiguous\" or \"centered\"");
}

INSTANTIATE_TEST_SUITE_P(Thickness, SiloBuilder, ::testing::Values(3.0, 0.0),
                         [](const auto& info) { return info.param > 0 ? "quasi3D" : "disks2D"; });

TEST(SiloBuilder, SameSeedSameSilo) {
  const Built a = build(small_silo(3.0), 42), b = build(small_silo(3.0), 42), c = build(small_silo(3.0), 43);
  EXPECT_EQ(a.world->state().position, b.world->state().position);
  EXPECT_EQ(a.world->state().radius, b.world->state().radius);
  EXPECT_NE(a.world->state().radius, c.world->state().radius);
}

std::string error_of(const SiloBuildDef& s) {
  try {
    s.validate();
  } catch (const jamix::InputError& e) {
    return e.what();
  }
  return "";
}

// The lattice floor (silo.floor = "lattice"): grains of the largest diameter
// at spacing s from x = -r_w, those centred inside |x - x_k| < D/2 left out.
// By hand for D = 2, s = d_w = 1.15, x_i = -0.575 + 1.15 i: orifice 1 (x = 5)
// loses 4.025 and 5.175, its flanks are 2.875 and 6.325, clear gap
// 6.325 - 2.875 - 1.15 = 2.3 d; orifices 2 (13) and 3 (21) the same by the
// same count (12.075, 13.225 out; 20.125, 21.275 out).
TEST_P(SiloBuilder, LatticeFloorLeavesOutTheSpanAndBuildsTheGapItReports) {
  SiloBuildDef s = small_silo(GetParam());
  s.geometry.orifice_width = 2.0;
  s.floor = jamix::dem::FloorKind::Lattice;
  ASSERT_EQ(error_of(s), "");
  for (int k = 1; k <= 3; ++k) EXPECT_NEAR(s.orifice_gap(k).clear_width(), 2.3, 1e-9) << "orifice " << k;
  const Built b = build(s);
  const auto& st = b.world->state();
  std::vector<bool> plug(st.size(), false);
  for (auto id : b.layout.plug_ids) plug[b.world->slot_of(id)] = true;
  for (int k = 1; k <= s.geometry.orifices; ++k) {
    const double xc = s.geometry.orifice_center(k);
    // Plugs are exactly the floor grains inside the span.
    for (std::size_t i = 0; i < st.size(); ++i)
      if (b.world->info().wall[i] && st.position[i][2] < 0.0 && std::fabs(st.position[i][0] - xc) < 1.0) {
        EXPECT_TRUE(plug[i]) << "a floor grain inside orifice " << k << "'s span at " << st.position[i][0];
      }
    const auto [left_face, right_face] = flanking_faces(b, xc);
    EXPECT_NEAR(left_face, s.orifice_gap(k).lo, 1e-9) << "orifice " << k;
    EXPECT_NEAR(right_face, s.orifice_gap(k).hi, 1e-9) << "orifice " << k;
  }
  // The default floor reports D itself.
  s.floor = jamix::dem::FloorKind::ClearGap;
  EXPECT_NEAR(s.orifice_gap(2).clear_width(), 2.0, 1e-12);
}

TEST(SiloBuilder, BadGeometryIsRefusedByName) {
  SiloBuildDef s = small_silo(3.0);
  EXPECT_EQ(error_of(s), "");
  s.polydispersity = 0.6;  // grains up to 1.6 d in a lattice made for 1 d: refused, never clamped
  EXPECT_NE(error_of(s).find("particles.polydispersity = 0.6"), std::string::npos) << error_of(s);
  s = small_silo(3.0);
  s.geometry.spacing = 3.5;  // orifices of width 3 overlap
  EXPECT_NE(error_of(s).find("silo.spacing = 3.5"), std::string::npos) << error_of(s);
  s = small_silo(3.0);
  s.geometry.orifice_width = 1.0;  // narrower than a grain
  EXPECT_NE(error_of(s).find("silo.orifice_width = 1"), std::string::npos) << error_of(s);
  s = small_silo(3.0);
  s.geometry.edge = 1.0;  // extreme orifice cuts into the wall
  EXPECT_NE(error_of(s).find("silo.edge = 1"), std::string::npos) << error_of(s);
  s = small_silo(3.0);
  s.geometry.thickness = 1.0;  // thinner than the largest grain
  EXPECT_NE(error_of(s).find("silo.thickness = 1"), std::string::npos) << error_of(s);
  s = small_silo(3.0);
  s.fill_height = 2.0;
  EXPECT_NE(error_of(s).find("silo.fill_height = 2"), std::string::npos) << error_of(s);
  // A lattice floor whose span leaves a gap no grain passes (D = 1.2, s = 0.3: flanks 4.225 and
  // 5.725 around x = 5, clear gap 0.35 d) names the orifice and the gap.
  s = small_silo(3.0);
  s.geometry.orifice_width = 1.2;
  s.floor = jamix::dem::FloorKind::Lattice;
  s.floor_spacing = 0.3;
  EXPECT_NE(error_of(s).find("orifice 1 of span D = 1.2 d builds a clear gap of 0.350 d"), std::string::npos)
      << error_of(s);
  s.floor_spacing = 1.3;  // wider than the grains: holes in the floor
  EXPECT_NE(error_of(s).find("silo.floor_spacing = 1.3"), std::string::npos) << error_of(s);
}

}  // namespace
