// Contact overlaps at the floor (study/analysis/overlaps.hpp), on a hand-made
// snapshot whose overlaps are known exactly.
#include <gtest/gtest.h>

#include "jamix/dem/errors.hpp"
#include "jamix/study/analysis/overlaps.hpp"

namespace {

using jamix::dem::Snapshot;

void add(Snapshot& s, double x, double y, double z, double r) {
  s.id.push_back(static_cast<std::int64_t>(s.id.size() + 1));
  s.type.push_back(1);
  s.position.push_back({x, y, z});
  s.radius.push_back(r);
  s.velocity.push_back({0, 0, 0});
  s.color.push_back(0);
}

Snapshot box() {
  Snapshot s;
  s.box_lo = {0.0, 0.0, -1.0};
  s.box_hi = {20.0, 3.0, 20.0};
  s.periodic = {false, true, false};
  return s;
}

}  // namespace

TEST(FloorOverlaps, KnownPairsAcrossThePeriodicAxis) {
  Snapshot s = box();
  add(s, 2.0, 1.5, 0.5, 0.5);
  add(s, 2.99, 1.5, 0.5, 0.5);   // 0.01 d into the first (exact: 1.0 - 0.99)
  add(s, 8.0, 0.1, 0.5, 0.5);
  add(s, 8.0, 2.92, 0.5, 0.5);   // across y = 0: 0.18 apart through the boundary... see below
  add(s, 14.0, 1.0, 0.5, 0.5);
  add(s, 15.5, 1.0, 0.5, 0.5);   // 1.5 apart: no contact
  add(s, 5.0, 1.5, 9.0, 0.5);
  add(s, 5.5, 1.5, 9.0, 0.5);    // overlapping, but far above the layer: not counted
  add(s, 11.0, 1.5, -0.5, 0.5);
  add(s, 11.5, 1.5, -0.5, 0.5);  // two frozen floor grains overlapping: no force, not counted
  s.type[s.type.size() - 1] = s.type[s.type.size() - 2] = 2;
  // The periodic pair: y distance 0.1 + (3 - 2.92) = 0.18 through the boundary, 2.82 directly; with
  // radii 0.5 the overlap is 1 - 0.18 = 0.82 (exact).
  const auto st = jamix::study::floor_overlaps(s, 2.0);
  EXPECT_EQ(st.grains, 8u);
  ASSERT_EQ(st.contacts, 2u);  // without the periodic wrap it would be 1: that case must fail
  EXPECT_NEAR(st.max, 0.82, 1e-12);
  EXPECT_NEAR(st.mean, (0.01 + 0.82) / 2.0, 1e-12);
  // A periodic axis too short to find each pair once is refused, and so is a layer of no height.
  Snapshot thin = box();
  thin.box_hi[1] = 1.5;
  add(thin, 1.0, 0.5, 0.5, 0.5);
  EXPECT_THROW(jamix::study::floor_overlaps(thin, 2.0), jamix::InputError);
  EXPECT_THROW(jamix::study::floor_overlaps(s, 0.0), jamix::InputError);
}

TEST(FloorOverlaps, FlatAxisOf2dDumps) {
  Snapshot s;
  s.box_lo = {0.0, 0.0, -1.0};
  s.box_hi = {10.0, 0.0, 10.0};  // 2D: y flat
  add(s, 1.0, 0.0, 0.5, 0.5);
  add(s, 1.0, 0.0, 1.49, 0.5);  // stacked: 0.01 d
  const auto st = jamix::study::floor_overlaps(s, 2.0);
  ASSERT_EQ(st.contacts, 1u);
  EXPECT_NEAR(st.max, 0.01, 1e-12);
}
