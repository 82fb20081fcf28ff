// M re-measured from a run's dumps in another band layout
// (analysis/remeasure_mixing.hpp, `jamix remeasure-mixing`):
// - on hand-made dumps of a centred two-orifice silo, the counts of each box
//   are known, so M in both readings is an exact fraction;
// - the drop of a dump's row is the mixing row's at its time, or linear
//   between rows; a dump beyond the rows is left out and listed;
// - on a real centred run, the run's own layout gives back the run's own
//   mixing.csv at the dumps' times (the meter is the run's): this is the
//   comparison that a broken colour map or box would fail;
// - refusals: a contiguous run read as centred, a bad layout name;
// - `jamix picture` draws a dump in either reading, with the boxes.
#include <cairo.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "jamix/dem/errors.hpp"
#include "jamix/dem/snapshot.hpp"
#include "jamix/study/analysis/mixing_curve.hpp"
#include "jamix/study/analysis/remeasure_mixing.hpp"
#include "jamix/study/cli/commands.hpp"
#include "jamix/study/plot/plot.hpp"
#include "jamix/study/run/run.hpp"
#include "jamix/study/run/scene.hpp"
#include "scratch.hpp"

namespace {

namespace fs = std::filesystem;
namespace js = jamix::study;
using jamix::dem::BandLayout;
using jamix::dem::Snapshot;

// Two orifices at x = 22.5 and 37.5 d (edge 22.5, spacing 15): centred bands
// [15, 30) (colour 0) and [30, 45) (colour 1), uncoloured strips [0, 15) and
// [45, 60). Boxes 18 d wide at z = 4 d: [13.5, 31.5) and [28.5, 46.5).
jamix::dem::SiloGeometry two_orifices() {
  jamix::dem::SiloGeometry g;
  g.orifices = 2;
  g.spacing = 15.0;
  g.edge = 22.5;
  g.band_layout = BandLayout::Centered;
  return g;
}

nlohmann::json two_orifice_scene() {
  return {{"silo",
           {{"orifices", 2}, {"orifice_width", 3.0}, {"spacing", 15.0}, {"edge", 22.5}, {"thickness", 3.0},
            {"band_layout", "centered"}}},
          {"mixing", {{"heights", {4.0}}, {"box_height", 4.0}, {"box_width", 18.0}}}};
}

int centred_colour(double x) { return x < 15.0 ? -1 : x < 30.0 ? 0 : x < 45.0 ? 1 : -1; }

// One grain per d along x at z = 4 d, coloured by the centred layout, and a
// frozen uncoloured floor grain at x = 10 d.
Snapshot initial_row() {
  Snapshot s;
  s.has_color = true;
  for (int i = 0; i < 60; ++i) {
    const double x = i + 0.5;
    s.id.push_back(i + 1);
    s.type.push_back(1);
    s.position.push_back({x, 1.5, 4.0});
    s.radius.push_back(0.5);
    s.velocity.push_back({0, 0, 0});
    s.color.push_back(centred_colour(x));
  }
  s.id.push_back(100);
  s.type.push_back(2);
  s.position.push_back({10.0, 1.5, -0.5});
  s.radius.push_back(0.5);
  s.velocity.push_back({0, 0, 0});
  s.color.push_back(-1);
  return s;
}

// The same grains with every colour-0 grain lifted out of the boxes (z = 50 d).
Snapshot band_0_lifted(double t) {
  Snapshot s = initial_row();
  s.time = t;
  for (std::size_t j = 0; j < s.size(); ++j)
    if (s.color[j] == 0) s.position[j].z() = 50.0;
  return s;
}

void write_dump(const fs::path& p, const Snapshot& s) {
  std::ofstream o(p);
  jamix::dem::write_lammps_dump(o, s);
}

// A run folder of the two-orifice silo: the initial dump, the lifted dump at
// t = 10 (a mixing row's time), 15 (between rows) and 30 tau (after the last row).
fs::path hand_made_run(const std::string& name) {
  const fs::path d = jamix::test::scratch_dir(name);
  fs::remove_all(d);
  fs::create_directories(d / "snapshots");
  write_dump(d / "snapshots" / "silo_initial.dump", initial_row());
  write_dump(d / "snapshots" / "silo_t00010.00.dump", band_0_lifted(10.0));
  Snapshot fed = band_0_lifted(15.0);  // two strip grains in box 1 replaced by the feed's new ids
  for (std::size_t j = 0; j < fed.size(); ++j)
    if (fed.position[j].x() < 15.0 && fed.position[j].x() > 13.0) fed.id[j] += 1000;
  write_dump(d / "snapshots" / "silo_t00015.00.dump", fed);
  write_dump(d / "snapshots" / "silo_t00030.00.dump", band_0_lifted(30.0));
  std::ofstream(d / "mixing.csv") << "t,drop,M,M_z4\n0,0,0,0\n10,2,1,1\n20,4,1,1\n";
  std::ofstream(d / "summary.json") << nlohmann::json{{"scene", two_orifice_scene()}}.dump();
  return d;
}

TEST(RemeasureMixing, UncolouredGrainsTakeTheOuterBandOfTheirSide) {
  const Snapshot s = initial_row();
  const auto g = two_orifices();
  const std::vector<int> c = js::colours_in_layout(s, g, BandLayout::Contiguous);
  ASSERT_EQ(c.size(), s.size());
  for (std::size_t j = 0; j + 1 < s.size(); ++j) {
    const double x = s.position[j].x();
    const int expected = x < 15.0 ? 0 : x < 30.0 ? 0 : x < 45.0 ? 1 : 1;  // middle at x = 30 d
    EXPECT_EQ(c[j], expected) << "x = " << x;
  }
  EXPECT_EQ(c.back(), -1) << "a frozen grain keeps its colour";
  EXPECT_EQ(js::colours_in_layout(s, g, BandLayout::Centered), s.color) << "the run's own layout changes nothing";
}

TEST(RemeasureMixing, HandMadeDumpsGiveTheExactFractions) {
  const fs::path d = hand_made_run("remeasure_hand");
  const auto scene = two_orifice_scene();
  // Box 1 holds 15 grains of colour 0 at the start (x = 15.5..29.5), and 2
  // more (x = 13.5, 14.5) read as contiguous; box 2 holds 15 of colour 1,
  // and 16 read as contiguous (x = 45.5). With band 0 lifted out: centred,
  // phi = (0, 1) and M = 1; contiguous, phi = (2/17, 1) and M = 15/17.
  const js::RemeasuredMixing own = js::remeasure_mixing(d.string(), scene, {BandLayout::Centered, {}});
  const js::RemeasuredMixing contiguous = js::remeasure_mixing(d.string(), scene, {BandLayout::Contiguous, {}});
  for (const js::RemeasuredMixing* r : {&own, &contiguous}) {
    ASSERT_EQ(r->t.size(), 3u) << "the initial dump's row, then the dumps at 10 and 15 tau";
    EXPECT_DOUBLE_EQ(r->t[0], 0.0);
    EXPECT_DOUBLE_EQ(r->M[0][0], 0.0) << "the reference measured against itself";
    EXPECT_DOUBLE_EQ(r->t[1], 10.0);
    EXPECT_DOUBLE_EQ(r->drop[1], 2.0) << "the row at the dump's time";
    EXPECT_DOUBLE_EQ(r->drop[2], 3.0) << "half-way between the rows at 10 and 20 tau";
    ASSERT_EQ(r->left_out.size(), 1u);
    EXPECT_NE(r->left_out[0].find("silo_t00030.00.dump"), std::string::npos) << r->left_out[0];
  }
  constexpr double kExact = 1e-12;  // fractions of small integers
  // The boxes' union [13.5, 46.5) holds the strip grains at 13.5 and 14.5 d and the 16 from 30.5 to 45.5 d once
  // band 0 is lifted: 18 grains, of which the two relabelled at t = 15 tau are fed.
  EXPECT_NEAR(contiguous.fed_share[1][0], 0.0, kExact);
  EXPECT_NEAR(contiguous.fed_share[2][0], 2.0 / 18.0, kExact);
  EXPECT_NEAR(own.M[1][0], 1.0, kExact);
  EXPECT_NEAR(contiguous.M[1][0], 15.0 / 17.0, kExact);
  EXPECT_NEAR(contiguous.M[2][0], 15.0 / 17.0, kExact);
  // The must-fail check of the comparison: the two readings of the same dump differ.
  EXPECT_GT(std::abs(own.M[1][0] - contiguous.M[1][0]), 0.1);
  fs::remove_all(d);
}

TEST(RemeasureMixing, TheCommandWritesAMixingCsvThatTheReadersTake) {
  const fs::path d = hand_made_run("remeasure_command");
  std::ostringstream out, log;
  ASSERT_EQ(js::remeasure_mixing_command(d.string(), "contiguous", {}, "", out, log), 0);
  const auto j = nlohmann::json::parse(out.str());
  EXPECT_EQ(j["rows"], 3);
  EXPECT_EQ(j["run_band_layout"], "centered");
  const js::MixingCurve c = js::read_mixing_csv((d / "mixing_contiguous.csv").string());
  ASSERT_EQ(c.t.size(), 3u);
  ASSERT_EQ(c.heights, std::vector<double>{4.0});
  EXPECT_NEAR(c.M[0][2], 15.0 / 17.0, 1e-8);  // mixing.csv's 8 significant digits
  EXPECT_NE(log.str().find("silo_t00015.00.dump"), std::string::npos) << "a progress line per dump";
  EXPECT_THROW(js::remeasure_mixing_command(d.string(), "centred", {}, "", out, log), jamix::InputError);
  // The run's own mixing.csv is never the output.
  EXPECT_THROW(js::remeasure_mixing_command(d.string(), "contiguous", {}, (d / "mixing.csv").string(), out, log),
               jamix::InputError);
  // With no later dump to measure, the command fails and says why.
  for (const char* f : {"silo_t00010.00.dump", "silo_t00015.00.dump", "silo_t00030.00.dump"})
    fs::remove(d / "snapshots" / f);
  try {
    js::remeasure_mixing_command(d.string(), "contiguous", {}, "", out, log);
    FAIL() << "a run without later dumps gave a file";
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("no dump after silo_initial.dump"), std::string::npos) << e.what();
  }
  fs::remove_all(d);
}

TEST(RemeasureMixing, AContiguousRunDoesNotReadAsCentred) {
  const fs::path d = hand_made_run("remeasure_contiguous");
  nlohmann::json scene = two_orifice_scene();
  scene["silo"].erase("band_layout");
  try {
    js::remeasure_mixing(d.string(), scene, {BandLayout::Centered, {}});
    FAIL() << "a contiguous run was read as centred";
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("contiguous"), std::string::npos) << e.what();
  }
  scene["silo"].erase("edge");
  EXPECT_THROW(js::scene_geometry_from_json(scene, "s.json"), jamix::InputError);
  fs::remove_all(d);
}

// `jamix picture`: the same dump drawn in the run's own colours and read as contiguous bands. At 10 px per d
// (600 px over the 60 d view) the strip grain at x = 5.5 d, z = 4 d is centred on pixel (55, 40): uncoloured in the
// dump's colours, band 0's in the contiguous reading; the one at x = 50.5 d band 1's. With --boxes, the left edge
// of box 0 (x = 13.5 d) is a 2 px black line through pixel (135, 30), where no grain is (z = 5 d).
TEST(RemeasureMixing, ThePictureDrawsTheDumpInEitherLayoutWithTheBoxes) {
  const fs::path d = hand_made_run("picture_layouts");
  js::PictureDef def;
  def.dump = (d / "snapshots" / "silo_t00010.00.dump").string();
  def.width_px = 600;
  def.view = {0.0, 60.0, 0.0, 8.0};
  const auto draw = [&](const std::string& layout, bool boxes, const std::string& name) {
    js::PictureDef p = def;
    p.run_dir = layout.empty() && !boxes ? "" : d.string();
    p.layout = layout;
    p.boxes = boxes;
    p.out = (d / name).string();
    std::ostringstream out;
    EXPECT_EQ(js::picture_command(p, out), 0);
    EXPECT_NE(out.str().find(name), std::string::npos) << out.str();
    return p.out;
  };
  const auto pixel_of = [](const std::string& png, int px, int py) {
    cairo_surface_t* img = cairo_image_surface_create_from_png(png.c_str());
    EXPECT_EQ(cairo_surface_status(img), CAIRO_STATUS_SUCCESS) << png;
    EXPECT_EQ(cairo_image_surface_get_width(img), 600);
    EXPECT_EQ(cairo_image_surface_get_height(img), 80);
    const auto* q = cairo_image_surface_get_data(img) + py * cairo_image_surface_get_stride(img) + 4 * px;
    const js::Rgb c{q[2], q[1], q[0]};  // B, G, R, A on little-endian
    cairo_surface_destroy(img);
    return c;
  };
  const js::SiloRenderDef colours;
  const std::string own = draw("", false, "own.png");
  const std::string contiguous = draw("contiguous", false, "contiguous.png");
  const std::string with_boxes = draw("contiguous", true, "boxes.png");
  EXPECT_EQ(pixel_of(own, 55, 40), colours.uncoloured_color);
  EXPECT_EQ(pixel_of(contiguous, 55, 40), colours.band_colors[0]);
  EXPECT_EQ(pixel_of(own, 505, 40), colours.uncoloured_color);
  EXPECT_EQ(pixel_of(contiguous, 505, 40), colours.band_colors[1]);
  EXPECT_EQ(pixel_of(contiguous, 135, 30), colours.background);
  EXPECT_EQ(pixel_of(with_boxes, 135, 30), (js::Rgb{0, 0, 0}));
  // A layout or boxes need the run (its scene); a view is 4 numbers.
  js::PictureDef bad = def;
  bad.out = (d / "bad.png").string();
  bad.layout = "contiguous";
  try {
    std::ostringstream out;
    js::picture_command(bad, out);
    ADD_FAILURE() << "a layout without --run was accepted";
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("--run"), std::string::npos) << e.what();
  }
  bad.run_dir = d.string();
  bad.layout = "diagonal";
  std::ostringstream ignored;
  EXPECT_THROW(js::picture_command(bad, ignored), jamix::InputError);
  bad.layout.clear();
  bad.view = {0.0, 60.0, 0.0};
  EXPECT_THROW(js::picture_command(bad, ignored), jamix::InputError);
  EXPECT_FALSE(fs::exists(d / "bad.png"));
  fs::remove_all(d);
}

TEST(RemeasureMixing, DropAtTimeInterpolatesAndRefusesOutside) {
  js::MixingCurve c;
  c.t = {0.0, 1.0, 3.0};
  c.drop = {0.0, 0.5, 2.5};
  EXPECT_DOUBLE_EQ(js::drop_at_time(c, 1.0), 0.5);
  EXPECT_DOUBLE_EQ(js::drop_at_time(c, 2.0), 1.5);
  EXPECT_DOUBLE_EQ(js::drop_at_time(c, 0.0), 0.0);
  EXPECT_THROW(js::drop_at_time(c, 3.5), jamix::InputError);
  EXPECT_THROW(js::drop_at_time(c, -0.5), jamix::InputError);
  // A row's time as mixing.csv writes it (8 significant digits) is the dump's time (17 digits), even at the end.
  const double t_dump = 1234.56781234;
  const js::MixingCurve written = [&] {
    const fs::path d = jamix::test::scratch_dir("remeasure_rounded");
    std::ofstream(d / "mixing.csv") << js::mixing_csv_header({4.0}) << js::mixing_csv_row(0.0, 0.0, {0.0})
                                    << js::mixing_csv_row(t_dump, 150.0, {0.3});
    return js::read_mixing_csv((d / "mixing.csv").string());
  }();
  ASSERT_NE(written.t.back(), t_dump) << "the row's time is rounded";
  EXPECT_DOUBLE_EQ(js::drop_at_time(written, t_dump), 150.0);
}

// A real centred run (a tiny 2D silo with 3 d wall strips): read in its own
// layout, the dumps give the run's own mixing rows at their times.
TEST(RemeasureMixing, TheRunsOwnLayoutGivesBackItsMixingRows) {
  const fs::path d = jamix::test::scratch_dir("remeasure_real");
  fs::remove_all(d);
  const std::string toml =
      "name = \"tiny centred\"\nseed = " + std::to_string(jamix::test::chaotic_seed(5)) + "\n"
      "[silo]\norifices = 3\norifice_width = 5.0\nspacing = 8.0\nedge = 7.0\nthickness = 0.0\n"
      "band_layout = \"centered\"\nfill_height = 8.0\nfeed = \"single-pass\"\n"
      "[contact]\nkn = 2e4\n[integration]\nduration = 12.0\n[fill]\nke_threshold = 1e-4\n"
      "[mixing]\nheights = [3.0, 5.0]\nbox_width = 10.0\n"
      "[output]\nsnapshot_every = 4.0\npicture_every = 1e9\n";
  const js::Scene scene = js::parse_scene(toml, (d / "scene.toml").string());
  js::RunConfig config;
  config.out = d.string();
  config.quiet = true;
  std::ostringstream log;
  ASSERT_EQ(js::run_scene(scene, config, log), 0) << log.str();
  const js::RemeasuredMixing r = js::remeasure_mixing(d.string(), scene.to_json(), {BandLayout::Centered, {}});
  const js::MixingCurve rows = js::read_mixing_csv((d / "mixing.csv").string());
  ASSERT_EQ(r.t.size(), 4u) << "the initial dump and those at 4, 8 and 12 tau (silo_final.dump is the last one)";
  int compared = 0;
  for (std::size_t k = 0; k < r.t.size(); ++k)
    for (std::size_t j = 0; j < rows.t.size(); ++j)
      if (std::abs(rows.t[j] - r.t[k]) < 1e-6) {
        ++compared;
        EXPECT_DOUBLE_EQ(r.drop[k], rows.drop[j]);
        for (std::size_t h = 0; h < 2; ++h)
          EXPECT_NEAR(r.M[k][h], rows.M[h][j], 1e-7) << "t " << r.t[k] << " z " << r.heights[h];  // 8 digits
      }
  EXPECT_EQ(compared, 4) << "the dumps' times are mixing rows' times";
  // Read as contiguous the outer boxes (10 d wide over orifices 7 d from the walls) reach 1 d into the strips,
  // whose grains then count for them: the two readings of one trajectory differ.
  const js::RemeasuredMixing c = js::remeasure_mixing(d.string(), scene.to_json(), {BandLayout::Contiguous, {}});
  ASSERT_EQ(c.t.size(), r.t.size());
  double largest_difference = 0.0;
  for (std::size_t k = 1; k < r.t.size(); ++k) largest_difference = std::max(largest_difference, std::abs(c.M[k][0] - r.M[k][0]));
  EXPECT_GT(largest_difference, 1e-3);
  fs::remove_all(d);
}

}  // namespace
