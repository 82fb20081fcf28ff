// Contact graphs, blocking and arch extraction on constructed configurations.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <numbers>
#include <set>
#include <sstream>

#include "jamix/arches/arch_detection.hpp"
#include "jamix/dem/errors.hpp"
#include "silo_builder.hpp"

namespace jamix::arches {
namespace {

using testing::ArcArch;
using testing::kFloorDiameter;
using testing::SceneBuilder;

dem::SiloGeometry one_orifice(double D, double thickness) {
  dem::SiloGeometry g;
  g.orifices = 1;
  g.orifice_width = D;
  g.edge = 12.0;
  g.spacing = 15.0;
  g.thickness = thickness;
  return g;
}

/// Id of the floor grain at the gap edge (i = 0) on one side, in row y.
std::int64_t floor_id(const SceneBuilder& b, int k, bool left, int i, double y) {
  const double x = b.floor_x(k, left, i);
  for (std::size_t n = 0; n < b.snap.size(); ++n)
    if (b.snap.type[n] == 2 && std::abs(b.snap.position[n][0] - x) < 1e-12 &&
        std::abs(b.snap.position[n][1] - y) < 1e-12)
      return b.snap.id[n];
  return -1;
}

std::vector<std::int64_t> add_arch(SceneBuilder& b, const ArcArch& arch) {
  std::vector<std::int64_t> ids;
  for (const Vec3& p : arch.centres) ids.push_back(b.add_mobile(p, arch.d));
  return ids;
}

/// Pairs of grains within 1e-9 d of touching (the construction's contact list).
std::set<std::pair<std::int64_t, std::int64_t>> touching_pairs(const dem::Snapshot& s, double period) {
  std::set<std::pair<std::int64_t, std::int64_t>> out;
  for (std::size_t i = 0; i < s.size(); ++i)
    for (std::size_t j = i + 1; j < s.size(); ++j) {
      Vec3 d = s.position[j] - s.position[i];
      if (period > 0) d[1] -= period * std::round(d[1] / period);
      if (d.norm() - s.radius[i] - s.radius[j] < 1e-9) out.insert({s.id[i], s.id[j]});
    }
  return out;
}

ContactGraphVertex vertex_of(const ContactGraph& g, std::int64_t id) {
  for (auto v : boost::make_iterator_range(boost::vertices(g)))
    if (g[v].id == id) return v;
  throw std::logic_error("id not in graph");
}

TEST(ArcFixture, ConstructionTouchesAsIntended) {
  // The fixture itself: consecutive arch grains touch, the end grains touch the gap-edge
  // floor grains, and no arch grain touches anything else (checked within 1e-9 d).
  SceneBuilder b(one_orifice(3.0, 0.0));
  b.add_floor();
  const ArcArch arch = testing::solve_arc_arch(b, 1, 6, 1.0, 0.0);
  const auto ids = add_arch(b, arch);
  const auto pairs = touching_pairs(b.snap, 0.0);
  const std::int64_t left = floor_id(b, 1, true, 0, 0.0), right = floor_id(b, 1, false, 0, 0.0);
  std::set<std::pair<std::int64_t, std::int64_t>> mobile_pairs;
  for (auto p : pairs)
    if (std::find(ids.begin(), ids.end(), p.second) != ids.end()) mobile_pairs.insert(p);
  std::set<std::pair<std::int64_t, std::int64_t>> expected{{left, ids.front()}, {right, ids.back()}};
  for (std::size_t i = 0; i + 1 < ids.size(); ++i) expected.insert({ids[i], ids[i + 1]});
  EXPECT_EQ(mobile_pairs, expected);
}

TEST(ContactGraph, ToleranceAndImageShift) {
  // Two d = 1 grains: a gap of 0.005 d is below tol * (r_i + r_j) = 0.01 d, a gap of 0.02 d is not.
  dem::SiloGeometry g = one_orifice(3.0, 3.0);
  ArchDetectionDef def;
  {
    SceneBuilder b(g);
    const double x = g.orifice_center(1);
    b.add_mobile(Vec3(x, 0.2, 2.0));
    b.add_mobile(Vec3(x + 1.005, 0.2, 2.0));
    b.add_mobile(Vec3(x + 3.0, 0.2, 2.0));
    b.add_mobile(Vec3(x + 4.02, 0.2, 2.0));
    EXPECT_EQ(boost::num_edges(build_contact_graph(b.snap, g, def, 1)), 1u);
  }
  {
    // y = 0.2 and y = 2.9 in a period of 3: they touch through the boundary (dy = -0.3); from the
    // first grain the partner's touching image is at 2.9 - 3 = -0.1, a shift of -1 period.
    SceneBuilder b(g);
    const double x = g.orifice_center(1);
    const auto a = b.add_mobile(Vec3(x, 0.2, 2.0));
    const auto c = b.add_mobile(Vec3(x + 0.9, 2.9, 2.0));
    const ContactGraph cg = build_contact_graph(b.snap, g, def, 1);
    ASSERT_EQ(boost::num_edges(cg), 1u);
    const auto e = *boost::edges(cg).first;
    EXPECT_EQ(image_shift_from(cg, e, vertex_of(cg, a)), -1);
    EXPECT_EQ(image_shift_from(cg, e, vertex_of(cg, c)), +1);
    EXPECT_NEAR(cg[e].gap, std::sqrt(0.81 + 0.09) - 1.0, 1e-12);  // exact geometry, rounding only
  }
}

TEST(Arch2D, KnownArchFoundWithExactIdsAndMetrics) {
  // 6 touching d = 1 grains over a D = 3 gap, a second layer resting in their notches (touching
  // two arch grains each, not each other), a grain sitting on the left floor beside the arch, and
  // one hanging under the arch touching only grain 3. The arch is the inner chain exactly.
  SceneBuilder b(one_orifice(3.0, 0.0));
  b.add_floor();
  const ArcArch arch = testing::solve_arc_arch(b, 1, 6, 1.0, 0.0);
  const auto ids = add_arch(b, arch);
  for (const Vec3& p : testing::notch_positions(arch, b.geometry.orifice_center(1))) b.add_mobile(p);
  // On the floor: in the notch of floor grains 2 and 3 left of the gap (touching both).
  const double xf = 0.5 * (b.floor_x(1, true, 2) + b.floor_x(1, true, 3));
  const double zf = -0.5 * kFloorDiameter + std::sqrt(std::pow(0.5 * (1.0 + kFloorDiameter), 2) -
                                                       std::pow(0.5 * kFloorDiameter, 2));
  b.add_mobile(Vec3(xf, 0.0, zf));
  // Hanging grain: straight below arch grain 3 (index 2), touching it only, towards the circle centre.
  const Vec3 toward_centre = (Vec3(b.geometry.orifice_center(1), 0, 0) - arch.centres[2]).normalized();
  b.add_mobile(arch.centres[2] + toward_centre * 1.0);

  const OrificeArch a = detect_arch(b.snap, b.geometry, ArchDetectionDef{}, 1);
  ASSERT_TRUE(a.blocked);
  EXPECT_FALSE(a.wraps);
  EXPECT_FALSE(a.used_fallback);
  EXPECT_EQ(a.arch_ids, ids);
  EXPECT_EQ(a.chain_ids, ids);
  EXPECT_EQ(a.left_support_id, floor_id(b, 1, true, 0, 0.0));
  EXPECT_EQ(a.right_support_id, floor_id(b, 1, false, 0, 0.0));
  // Span: end centres at angles pi/2 +- 2.5 step on the circle of radius R: 2 R sin(2.5 step).
  EXPECT_NEAR(a.span, 2 * arch.radius * std::sin(2.5 * arch.step), 1e-12);  // rounding only
  // Height: top pair at R cos(step/2), ends at R cos(2.5 step).
  EXPECT_NEAR(a.height, arch.radius * (std::cos(0.5 * arch.step) - std::cos(2.5 * arch.step)), 1e-12);
  EXPECT_NEAR(a.top_z, arch.radius * std::cos(0.5 * arch.step), 1e-12);
  // Interior angle of a regular chain on a circle, on the inner side: pi - step.
  ASSERT_EQ(a.angles_deg.size(), 6u);
  const double interior = 180.0 - arch.step * 180.0 / std::numbers::pi;
  for (int i = 1; i <= 4; ++i) EXPECT_NEAR(a.angles_deg[i], interior, 1e-9) << "grain " << i;
  EXPECT_GE(a.max_angle_deg, interior - 1e-9);
  EXPECT_LT(a.max_angle_deg, 180.0);  // a smooth arch has no defect
  EXPECT_EQ(a.unstable_grains, 0);
  // Every blocking set reaches h*; this chain's top is the two middle grains.
  EXPECT_LE(a.threshold_z, a.top_z + 1e-12);
}

TEST(Arch2D, RemovingOneContactUnblocks) {
  SceneBuilder b(one_orifice(3.0, 0.0));
  b.add_floor();
  const ArcArch arch = testing::solve_arc_arch(b, 1, 7, 1.0, 0.0);
  const auto ids = add_arch(b, arch);
  ContactGraph g = build_contact_graph(b.snap, b.geometry, ArchDetectionDef{}, 1);
  ASSERT_TRUE(analyze_contact_graph(g, 0.0, 1).blocked);
  for (std::size_t i = 0; i + 1 < ids.size(); ++i) {
    ContactGraph cut = g;
    boost::remove_edge(vertex_of(cut, ids[i]), vertex_of(cut, ids[i + 1]), cut);
    EXPECT_FALSE(analyze_contact_graph(cut, 0.0, 1).blocked) << "contact " << i;
  }
  // The same in space: lift the top grain 0.05 d (gap 0.05 > 0.01 tolerance on both sides).
  b.snap.position[b.snap.size() - 4][2] += 0.05;  // ids are in insertion order: index 3 of 7 is the top
  EXPECT_FALSE(detect_arch(b.snap, b.geometry, ArchDetectionDef{}, 1).blocked);
}

TEST(Arch2D, CutContactReroutesThroughTheNotchGrain) {
  // With the notch layer, cutting arch contact (i, i+1) leaves the notch grain between them as the
  // only bridge: the new lowest chain is the old one with that grain inserted.
  SceneBuilder b(one_orifice(3.0, 0.0));
  b.add_floor();
  const ArcArch arch = testing::solve_arc_arch(b, 1, 6, 1.0, 0.0);
  const auto ids = add_arch(b, arch);
  std::vector<std::int64_t> notch;
  for (const Vec3& p : testing::notch_positions(arch, b.geometry.orifice_center(1))) notch.push_back(b.add_mobile(p));
  ContactGraph g = build_contact_graph(b.snap, b.geometry, ArchDetectionDef{}, 1);
  const int i = 2;
  boost::remove_edge(vertex_of(g, ids[i]), vertex_of(g, ids[i + 1]), g);
  const OrificeArch a = analyze_contact_graph(g, 0.0, 1);
  ASSERT_TRUE(a.blocked);
  std::vector<std::int64_t> expected(ids.begin(), ids.begin() + i + 1);
  expected.push_back(notch[i]);
  expected.insert(expected.end(), ids.begin() + i + 1, ids.end());
  EXPECT_EQ(a.chain_ids, expected);
  // The notch grain sits above the line of its two neighbours: its inner angle is the
  // equilateral triangle's 60 degrees, its neighbours' rise above 180 (defects).
  EXPECT_NEAR(a.angles_deg[i + 1], 60.0, 1e-9);
  EXPECT_GT(a.max_angle_deg, 180.0);
}

/// A heap on the floor left of orifice k: layer 1 in the notches of the floor, layer j+1 in the
/// notches of layer j (each grain touches the two below it); layer 1 reaches the gap edge grain.
std::vector<std::int64_t> add_left_heap(SceneBuilder& b, int k, int layers, double y) {
  std::vector<std::int64_t> ids;
  std::vector<Vec3> below;
  const double rf = 0.5 * kFloorDiameter;
  for (int i = 0; i < layers + 1; ++i) below.emplace_back(b.floor_x(k, true, i), y, -rf);
  double r_below = rf;
  for (int layer = 0; layer < layers; ++layer) {
    std::vector<Vec3> next;
    for (std::size_t i = 0; i + 1 < below.size(); ++i) {
      const Vec3 mid = 0.5 * (below[i] + below[i + 1]);
      const double half = 0.5 * (below[i] - below[i + 1]).norm(), reach = r_below + 0.5;
      next.push_back(mid + Vec3(0, 0, std::sqrt(reach * reach - half * half)));
    }
    for (const Vec3& p : next) ids.push_back(b.add_mobile(p));
    below = next;
    r_below = 0.5;
  }
  return ids;
}

TEST(Arch2D, HeapOnOneSideDoesNotBlock) {
  for (double thickness : {0.0, 3.0}) {
    SceneBuilder b(one_orifice(3.0, thickness));
    b.add_floor();
    for (double y : b.floor_rows()) add_left_heap(b, 1, 4, y);
    const OrificeArch a = detect_arch(b.snap, b.geometry, ArchDetectionDef{}, 1);
    EXPECT_FALSE(a.blocked) << "thickness " << thickness;
    EXPECT_GT(a.window_contacts, 0u);  // the heap is one connected mass, it just spans nothing
    EXPECT_TRUE(a.arch_ids.empty());
  }
}

TEST(ArchQuasi3D, ChainThatDoesNotWrapDoesNotBlock) {
  // One row of the arch in a 3 d thick periodic silo: grains pass beside it.
  for (double thickness : {0.0, 3.0}) {
    SceneBuilder b(one_orifice(3.0, thickness));
    b.add_floor();
    add_arch(b, testing::solve_arc_arch(b, 1, 6, 1.0, b.floor_rows()[0]));
    EXPECT_EQ(detect_arch(b.snap, b.geometry, ArchDetectionDef{}, 1).blocked, thickness == 0.0)
        << "thickness " << thickness;
  }
  // Two overlapping rows 0.9 d apart in y (a ladder of zero-winding loops), once straddling the
  // periodic boundary (y = 0.5 and 2.6 = -0.4 + 3) and once not (1.5 and 0.6): 2.1 d of the
  // 3 d period stays open, so neither wraps.
  for (double y_second : {2.6, 0.6}) {
    SceneBuilder b(one_orifice(3.0, 3.0));
    b.add_floor();
    const double y_first = y_second > 2 ? 0.5 : 1.5;
    add_arch(b, testing::solve_arc_arch(b, 1, 6, 1.0, y_first));
    ArcArch second = testing::solve_arc_arch(b, 1, 6, 1.0, y_first);
    for (Vec3& p : second.centres) p[1] = y_second;
    add_arch(b, second);
    const OrificeArch a = detect_arch(b.snap, b.geometry, ArchDetectionDef{}, 1);
    EXPECT_FALSE(a.blocked) << "second row at y = " << y_second;
    EXPECT_GE(a.window_contacts, 5u + 5u + 6u);  // both chains and the 6 rungs are contacts
  }
}

/// Three rows of the same arch at y = 0.5, 1.5, 2.5 (T = 3): neighbours in y touch, the last row
/// touching the first through the periodic boundary. Returns ids per row.
std::vector<std::vector<std::int64_t>> add_vault(SceneBuilder& b, int n, double y_shift) {
  std::vector<std::vector<std::int64_t>> rows;
  for (double y : b.floor_rows()) {
    ArcArch arch = testing::solve_arc_arch(b, 1, n, 1.0, 0.0);
    for (Vec3& p : arch.centres) p[1] = std::fmod(y + y_shift, b.geometry.thickness);
    rows.push_back(add_arch(b, arch));
  }
  return rows;
}

TEST(ArchQuasi3D, VaultBlocksWrapsAndReachesThreshold) {
  SceneBuilder b(one_orifice(3.0, 3.0));
  b.add_floor();
  const auto rows = add_vault(b, 6, 0.0);
  const OrificeArch a = detect_arch(b.snap, b.geometry, ArchDetectionDef{}, 1);
  ASSERT_TRUE(a.blocked);
  EXPECT_TRUE(a.wraps);
  // The chain is one whole row, left to right.
  EXPECT_TRUE(std::find(rows.begin(), rows.end(), a.chain_ids) != rows.end());
  // The wrap cycle is the three grains with the same x, one per row.
  ASSERT_EQ(a.wrap_ids.size(), 3u);
  std::set<double> xs;
  for (auto id : a.wrap_ids) xs.insert(b.snap.position[static_cast<std::size_t>(id - 1)][0]);
  EXPECT_EQ(xs.size(), 1u);
  EXPECT_EQ(a.arch_ids.size(), 6u + 2u);
  // The union is a blocking set, so its top is exactly h*.
  EXPECT_DOUBLE_EQ(a.top_z, a.threshold_z);
  // The reported arch alone (with the floor) still blocks: keep only floor + arch grains.
  dem::Snapshot only = b.snap;
  only.id.clear(), only.type.clear(), only.position.clear(), only.radius.clear(), only.velocity.clear(),
      only.color.clear();
  for (std::size_t i = 0; i < b.snap.size(); ++i)
    if (b.snap.type[i] == 2 || std::find(a.arch_ids.begin(), a.arch_ids.end(), b.snap.id[i]) != a.arch_ids.end()) {
      only.id.push_back(b.snap.id[i]);
      only.type.push_back(b.snap.type[i]);
      only.position.push_back(b.snap.position[i]);
      only.radius.push_back(b.snap.radius[i]);
      only.velocity.push_back(b.snap.velocity[i]);
      only.color.push_back(-1);
    }
  EXPECT_TRUE(detect_arch(only, b.geometry, ArchDetectionDef{}, 1).blocked);
}

TEST(ArchQuasi3D, ChainPlusRingHasExactIds) {
  // One row of 7 grains plus two grains beside the top one (same x, z; y + 1 and y + 2): a ring of
  // three around y through the chain. Under the stated definition this blocks, and the arch is
  // exactly the chain followed by the two ring grains.
  SceneBuilder b(one_orifice(3.0, 3.0));
  b.add_floor();
  const ArcArch arch = testing::solve_arc_arch(b, 1, 7, 1.0, 0.5);
  const auto chain = add_arch(b, arch);
  const auto r1 = b.add_mobile(arch.centres[3] + Vec3(0, 1.0, 0));
  const auto r2 = b.add_mobile(arch.centres[3] + Vec3(0, 2.0, 0));
  const OrificeArch a = detect_arch(b.snap, b.geometry, ArchDetectionDef{}, 1);
  ASSERT_TRUE(a.blocked);
  EXPECT_EQ(a.chain_ids, chain);
  std::vector<std::int64_t> expected = chain;
  expected.push_back(r1);
  expected.push_back(r2);
  std::vector<std::int64_t> got = a.arch_ids;
  EXPECT_EQ(std::set<std::int64_t>(got.begin(), got.end()), std::set<std::int64_t>(expected.begin(), expected.end()));
  EXPECT_EQ(got.size(), expected.size());
  // Remove a ring grain: no winding loop left, no block.
  b.snap.position.back()[2] += 0.5;
  EXPECT_FALSE(detect_arch(b.snap, b.geometry, ArchDetectionDef{}, 1).blocked);
}

TEST(ArchQuasi3D, RingAboveTheChainIsJoinedToIt) {
  // The ring of three sits one diameter above the top chain grain (its y = 0.5 member touching
  // that grain), so no winding cycle passes through a chain grain: the arch is the chain plus the
  // ring, joined by the touching pair, and h* is the ring's height.
  SceneBuilder b(one_orifice(3.0, 3.0));
  b.add_floor();
  const ArcArch arch = testing::solve_arc_arch(b, 1, 7, 1.0, 0.5);
  const auto chain = add_arch(b, arch);
  const Vec3 above = arch.centres[3] + Vec3(0, 0, 1.0);
  const std::vector<std::int64_t> ring{b.add_mobile(above), b.add_mobile(above + Vec3(0, 1, 0)),
                                       b.add_mobile(above + Vec3(0, 2, 0))};
  const OrificeArch a = detect_arch(b.snap, b.geometry, ArchDetectionDef{}, 1);
  ASSERT_TRUE(a.blocked);
  EXPECT_EQ(a.chain_ids, chain);
  std::vector<std::int64_t> expected = chain;
  expected.insert(expected.end(), ring.begin(), ring.end());
  EXPECT_EQ(std::set<std::int64_t>(a.arch_ids.begin(), a.arch_ids.end()),
            std::set<std::int64_t>(expected.begin(), expected.end()));
  EXPECT_EQ(a.arch_ids.size(), expected.size());
  EXPECT_DOUBLE_EQ(a.threshold_z, above[2]);
  EXPECT_DOUBLE_EQ(a.top_z, above[2]);
}

TEST(ArchQuasi3D, ShiftByHalfPeriodGivesTheSameAnswer) {
  // The vault and the chain+ring, with every grain (floor included) shifted by T/2 in y and
  // wrapped back into [0, T): rows then straddle the boundary. Same JSON answer.
  for (int scene = 0; scene < 2; ++scene) {
    auto build = [&](double shift) {
      SceneBuilder b(one_orifice(3.0, 3.0));
      b.add_floor();
      if (scene == 0) {
        add_vault(b, 6, 0.0);
      } else {
        const ArcArch arch = testing::solve_arc_arch(b, 1, 7, 1.0, 0.5);
        add_arch(b, arch);
        b.add_mobile(arch.centres[3] + Vec3(0, 1.0, 0));
        b.add_mobile(arch.centres[3] + Vec3(0, 2.0, 0));
      }
      for (Vec3& p : b.snap.position) p[1] = std::fmod(p[1] + shift, 3.0);
      return b;
    };
    const SceneBuilder plain = build(0.0), shifted = build(1.5);
    const auto a = detect_arches_json(plain.snap, plain.geometry, ArchDetectionDef{});
    const auto s = detect_arches_json(shifted.snap, shifted.geometry, ArchDetectionDef{});
    EXPECT_TRUE(a["orifices"][0]["blocked"].get<bool>());
    EXPECT_EQ(a, s) << "scene " << scene;
  }
}

TEST(ArchQuasi3D, ThinPeriodTouchesOwnImage) {
  // Thickness 1.15 = one diameter of 1.15 d grains: each touches its own image (gap 0), so one row
  // of such grains already wraps and blocks.
  SceneBuilder b(one_orifice(3.0, 1.15));
  b.add_floor();
  const ArcArch arch = testing::solve_arc_arch(b, 1, 5, 1.15, b.floor_rows()[0]);
  const auto ids = add_arch(b, arch);
  const OrificeArch a = detect_arch(b.snap, b.geometry, ArchDetectionDef{}, 1);
  ASSERT_TRUE(a.blocked);
  EXPECT_TRUE(a.wraps);
  EXPECT_EQ(a.chain_ids, ids);
  ASSERT_EQ(a.wrap_ids.size(), 1u);  // a self-loop: the grain and its own image
}

TEST(ArchJson, MultiOrificeAndLammpsDumpRoundTrip) {
  // Two orifices: an arch over orifice 1, a heap beside orifice 2. The JSON names the arch of 1 only,
  // and reading the scene back from a LAMMPS text dump gives the same answer.
  dem::SiloGeometry g = one_orifice(3.0, 0.0);
  g.orifices = 2;
  SceneBuilder b(g);
  b.add_floor();
  const auto ids = add_arch(b, testing::solve_arc_arch(b, 1, 7, 1.0, 0.0));
  add_left_heap(b, 2, 3, 0.0);
  const auto j = detect_arches_json(b.snap, g, ArchDetectionDef{});
  ASSERT_EQ(j["orifices"].size(), 2u);
  EXPECT_EQ(j["orifices"][0]["orifice"], 1);
  EXPECT_TRUE(j["orifices"][0]["blocked"].get<bool>());
  EXPECT_EQ(j["orifices"][0]["arch"].get<std::vector<std::int64_t>>(), ids);
  EXPECT_EQ(j["orifices"][1]["orifice"], 2);
  EXPECT_FALSE(j["orifices"][1]["blocked"].get<bool>());
  EXPECT_TRUE(j["orifices"][1]["arch"].empty());
  EXPECT_EQ(j["dimension"], "2d");
  std::stringstream dump;
  dem::write_lammps_dump(dump, b.snap);
  const dem::Snapshot back = dem::read_lammps_dump(dump);
  EXPECT_EQ(detect_arches_json(back, g, ArchDetectionDef{}), j);
}

TEST(ArchInput, BadInputIsAnInputError) {
  SceneBuilder b(one_orifice(3.0, 0.0));
  b.add_floor();
  ArchDetectionDef def;
  def.window_height = -1.0;
  EXPECT_THROW(def.validate(), InputError);
  def = ArchDetectionDef{};
  def.contact_tolerance = 0.9;
  EXPECT_THROW(detect_arch(b.snap, b.geometry, def, 1), InputError);
  EXPECT_THROW(detect_arch(b.snap, b.geometry, ArchDetectionDef{}, 0), InputError);
  EXPECT_THROW(detect_arch(b.snap, b.geometry, ArchDetectionDef{}, 2), InputError);
  dem::Snapshot bad = b.snap;
  bad.radius.pop_back();
  EXPECT_THROW(detect_arch(bad, b.geometry, ArchDetectionDef{}, 1), InputError);
  bad = b.snap;
  bad.position[3][2] = std::nan("");
  EXPECT_THROW(detect_arch(bad, b.geometry, ArchDetectionDef{}, 1), InputError);
  bad = b.snap;
  bad.has_velocity = false;
  EXPECT_THROW(window_kinetic_energy(bad, b.geometry, ArchDetectionDef{}, 1), InputError);
  // A well-formed but empty window is fine: nothing blocks.
  EXPECT_FALSE(detect_arch(b.snap, b.geometry, ArchDetectionDef{}, 1).blocked);
}

TEST(ArchKinetic, WindowKineticEnergyPerGrain) {
  // A d = 1 grain has mass 1 (density 6/pi): at speed 1 its KE is 1/2; with a grain at rest
  // beside it the mean is 1/4. A d = 0.5 grain at speed 2 has mass 1/8 and KE 1/4. Exact.
  SceneBuilder b(one_orifice(3.0, 0.0));
  b.add_floor();
  const double x = b.geometry.orifice_center(1);
  b.add_mobile(Vec3(x, 0, 2), 1.0, Vec3(1, 0, 0));
  EXPECT_DOUBLE_EQ(window_kinetic_energy(b.snap, b.geometry, ArchDetectionDef{}, 1), 0.5);
  b.add_mobile(Vec3(x + 2, 0, 2));
  EXPECT_DOUBLE_EQ(window_kinetic_energy(b.snap, b.geometry, ArchDetectionDef{}, 1), 0.25);
  b.add_mobile(Vec3(x - 2, 0, 2), 0.5, Vec3(0, 0, -2));
  EXPECT_DOUBLE_EQ(window_kinetic_energy(b.snap, b.geometry, ArchDetectionDef{}, 1), (0.5 + 0 + 0.25) / 3);
  b.add_mobile(Vec3(x, 0, 30), 1.0, Vec3(5, 0, 0));  // above the window: not counted
  EXPECT_DOUBLE_EQ(window_kinetic_energy(b.snap, b.geometry, ArchDetectionDef{}, 1), (0.5 + 0 + 0.25) / 3);
}

}  // namespace
}  // namespace jamix::arches
