// The flow field between two dumps (analysis/flow_field.hpp): on snapshots
// made by hand, whose moves are known exactly, each cell's mean velocity is
// the mean of the moves of the grains whose midpoints it holds; grains that
// left or were put back are not followed; stagnant cells and their height by
// each wall are those the construction made; and the field map's PNG puts
// each cell's colour where its doc says.
#include <gtest/gtest.h>

#include <cairo.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "jamix/dem/errors.hpp"
#include "jamix/dem/snapshot.hpp"
#include "jamix/study/analysis/flow_field.hpp"
#include "jamix/study/cli/commands.hpp"
#include "jamix/study/plot/plot.hpp"
#include "scratch.hpp"

namespace {

using jamix::dem::Snapshot;
namespace js = jamix::study;

void add(Snapshot& s, std::int64_t id, double x, double z, int type = 1) {
  s.id.push_back(id);
  s.type.push_back(type);
  s.position.push_back({x, 0.5, z});
  s.radius.push_back(0.5);
  s.velocity.push_back({0, 0, 0});
  s.color.push_back(-1);
}

// A 12 d x 12 d silo of one grain per d^2 at t = 10 tau, and the same grains at
// t = 20 tau moved by v_z(x) = -0.02 (1 + x) d/tau for x > 3 d (at most 2.5 d);
// the grains at x < 3 d (the low-x wall's strip) stay, except that those at
// z > 6 d move down at 0.05 d/tau (0.5 d: their midpoints stay above z = 6 d).
// One grain leaves, one is put back 30 d higher, and a frozen wall grain is in both.
struct Pair {
  Snapshot a, b;
};
Pair silo_pair() {
  Pair p;
  p.a.time = 10.0;
  p.b.time = 20.0;
  for (Snapshot* s : {&p.a, &p.b}) {
    s->box_lo = {-1, 0, -1};
    s->box_hi = {13, 1, 40};
  }
  std::int64_t id = 1;
  for (int i = 0; i < 12; ++i)
    for (int k = 0; k < 12; ++k, ++id) {
      const double x = i + 0.5, z = k + 0.5;
      add(p.a, id, x, z);
      double v_z = x > 3.0 ? -0.02 * (1.0 + x) : (z > 6.0 ? -0.05 : 0.0);
      if (id == 7) continue;   // left through an orifice
      if (id == 8) v_z = 3.0;  // put back 30 d higher (multipass)
      add(p.b, id, x, z + v_z * 10.0);
    }
  add(p.a, 1000, -0.5, 3.0, 2);
  add(p.b, 1000, -0.5, 3.0, 2);
  return p;
}

TEST(FlowField, EachCellHoldsTheMeanMoveOfTheGrainsWhoseMidpointsItHolds) {
  const Pair p = silo_pair();
  js::FlowFieldDef def;
  def.cell = 3.0;
  const js::FlowField f = js::flow_field(p.a, p.b, def);
  EXPECT_EQ(f.followed, 144u - 2u);
  EXPECT_EQ(f.not_followed, 2u);
  EXPECT_DOUBLE_EQ(f.t_from, 10.0);
  EXPECT_DOUBLE_EQ(f.t_to, 20.0);
  // The expected field, recomputed from the same construction cell by cell.
  std::map<std::pair<int, int>, std::pair<double, int>> expect;
  double sum = 0.0;
  int n = 0;
  for (int i = 0; i < 12; ++i)
    for (int k = 0; k < 12; ++k) {
      const int id = i * 12 + k + 1;
      if (id == 7 || id == 8) continue;
      const double x = i + 0.5, z = k + 0.5;
      const double v_z = x > 3.0 ? -0.02 * (1.0 + x) : (z > 6.0 ? -0.05 : 0.0);
      const double mid = z + 0.5 * v_z * 10.0;
      auto& e = expect[{static_cast<int>(std::floor(x / 3.0)), static_cast<int>(std::floor(mid / 3.0))}];
      e.first += v_z, e.second += 1;
      sum += v_z, ++n;
    }
  EXPECT_NEAR(f.mean_v_z, sum / n, 1e-12);  // sums of the same doubles in another order: 1e-12 d/tau
  ASSERT_DOUBLE_EQ(f.x_lo, 0.0);            // cell edges at multiples of 3 d from x = 0 and z = 0
  int checked = 0;
  for (int iz = 0; iz < f.nz; ++iz)
    for (int ix = 0; ix < f.nx; ++ix) {
      const js::FlowCell& c = f.at(ix, iz);
      const auto it = expect.find({ix, static_cast<int>(std::floor(c.z_lo / 3.0 + 0.5))});
      if (it == expect.end()) {
        EXPECT_EQ(c.grains, 0u) << ix << " " << iz;
        continue;
      }
      ASSERT_EQ(c.grains, static_cast<std::size_t>(it->second.second)) << ix << " " << iz;
      EXPECT_NEAR(c.v_z, it->second.first / it->second.second, 1e-12) << ix << " " << iz;
      EXPECT_NEAR(c.v_x, 0.0, 1e-15);
      ++checked;
    }
  EXPECT_EQ(checked, static_cast<int>(expect.size()));
}

TEST(FlowField, TheStillStripByTheLowWallIsStagnantUpToItsTop) {
  const Pair p = silo_pair();
  js::FlowFieldDef def;
  def.cell = 3.0;
  const js::FlowField f = js::flow_field(p.a, p.b, def);
  const js::StagnantSummary s = js::stagnant_summary(f, def);
  // The strip x < 3 d is still up to z = 6 d, its two lowest cells; its grains above move at 0.05 d/tau,
  // above 10 % of the mean speed (about 0.14 d/tau). By the high-x wall all flow.
  EXPECT_DOUBLE_EQ(s.wall_stagnant_height[0], 6.0);
  EXPECT_DOUBLE_EQ(s.wall_stagnant_height[1], 0.0);
  EXPECT_DOUBLE_EQ(s.wall_column_x[0][0], 0.0);
  EXPECT_DOUBLE_EQ(s.wall_column_x[1][1], 12.0);
  EXPECT_EQ(s.stagnant, 2u);
  EXPECT_NEAR(s.speed_threshold, 0.1 * std::fabs(f.mean_v_z), 1e-15);
  // The other extreme: a threshold above every speed in the field makes every counted cell stagnant.
  def.stagnant_fraction = 100.0;
  const js::StagnantSummary all = js::stagnant_summary(f, def);
  EXPECT_EQ(all.stagnant, all.cells);
  EXPECT_GT(all.wall_stagnant_height[1], 6.0);
}

TEST(FlowField, RefusesDumpsOutOfOrderAndBadCells) {
  const Pair p = silo_pair();
  EXPECT_THROW(js::flow_field(p.b, p.a), jamix::InputError);
  js::FlowFieldDef def;
  def.cell = 0.0;
  EXPECT_THROW(js::flow_field(p.a, p.b, def), jamix::InputError);
  Snapshot empty = p.b;
  empty.id.assign(empty.id.size(), -5);  // no grain of the first dump is in it
  EXPECT_THROW(js::flow_field(p.a, empty), jamix::InputError);
  Snapshot still = p.a;  // nothing drained: no downward speed to judge the cells against
  still.time = 20.0;
  EXPECT_THROW(js::flow_field(p.a, still), jamix::InputError);
}

TEST(FlowField, TheCommandWritesTheCellsAndAMapWhoseColoursSitWhereItSays) {
  const auto dir = jamix::test::scratch_dir("flow_field");
  const Pair p = silo_pair();
  for (const auto& [name, s] : {std::pair{"a.dump", &p.a}, std::pair{"b.dump", &p.b}}) {
    std::ofstream o(dir / name);
    jamix::dem::write_lammps_dump(o, *s);
  }
  js::FlowFieldDef def;
  def.cell = 3.0;
  def.min_grains = 1;
  std::ostringstream out;
  ASSERT_EQ(js::flow_field_command((dir / "a.dump").string(), (dir / "b.dump").string(), def,
                                   (dir / "cells.csv").string(), (dir / "field.png").string(), out),
            0);
  const auto j = nlohmann::json::parse(out.str());
  EXPECT_EQ(j["followed"], 142);
  EXPECT_DOUBLE_EQ(j["wall_stagnant_height"][0].get<double>(), 6.0);
  std::ifstream csv(dir / "cells.csv");
  std::string line;
  std::getline(csv, line);
  EXPECT_EQ(line, "x,z,grains,v_x,v_z,v_z_err,v_z_over_mean,stagnant");
  int rows = 0, stagnant = 0;
  while (std::getline(csv, line)) {
    ++rows;
    stagnant += line.back() == '1';
  }
  EXPECT_EQ(stagnant, 2);
  EXPECT_GE(rows, 16);

  // The picture: the still cell (0, 0) is the scale's low end, a fast cell its colour by v_z / <v_z>.
  const js::FlowField f = js::flow_field(p.a, p.b, def);
  cairo_surface_t* img = cairo_image_surface_create_from_png((dir / "field.png").string().c_str());
  ASSERT_EQ(cairo_surface_status(img), CAIRO_STATUS_SUCCESS);
  const int stride = cairo_image_surface_get_stride(img);
  const unsigned char* data = cairo_image_surface_get_data(img);
  const auto pixel = [&](int ix, int iz) {
    const int c = static_cast<int>(std::lround(f.cell * 6));  // FieldMap's default 6 px per d
    const int px = js::kFieldMapMarginLeft + ix * c + c / 2, py = js::kFieldMapMarginTop + (f.nz - 1 - iz) * c + c / 2;
    const auto* q = data + py * stride + 4 * px;  // CAIRO_FORMAT_RGB24: B, G, R, unused on little-endian
    return js::Rgb{q[2], q[1], q[0]};
  };
  // Grains moved below z = 0, so the grid begins under it: the cells from z = 0 up are rows iz0, iz0 + 1, ...
  const int iz0 = static_cast<int>(std::lround(-f.z_lo / f.cell));
  ASSERT_GT(iz0, 0);
  EXPECT_EQ(pixel(0, iz0 - 1), (js::Rgb{255, 255, 255}));  // no grain there: the empty colour
  EXPECT_EQ(pixel(0, iz0), js::sequential_color(0.0));
  const js::FlowCell& fast = f.at(3, iz0 + 1);
  ASSERT_GT(fast.grains, 0u);
  EXPECT_EQ(pixel(3, iz0 + 1), js::sequential_color(fast.v_z / f.mean_v_z / 2.0));
  EXPECT_NE(pixel(3, iz0 + 1), pixel(0, iz0));
  cairo_surface_destroy(img);
  std::filesystem::remove_all(dir);
}

TEST(SequentialColor, RunsFromDarkPurpleToYellowAndClampsOutside) {
  EXPECT_EQ(js::sequential_color(0.0), (js::Rgb{68, 1, 84}));
  EXPECT_EQ(js::sequential_color(1.0), (js::Rgb{253, 231, 37}));
  EXPECT_EQ(js::sequential_color(-3.0), js::sequential_color(0.0));
  EXPECT_EQ(js::sequential_color(7.0), js::sequential_color(1.0));
  EXPECT_EQ(js::sequential_color(0.5), (js::Rgb{33, 144, 141}));  // a stop
  // Halfway between the first two stops.
  EXPECT_EQ(js::sequential_color(1.0 / 16.0), (js::Rgb{70, 23, 103}));
}

}  // namespace
