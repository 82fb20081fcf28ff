// PNG output: files read back with cairo, colours found where the documented mapping puts them.
#include "jamix/study/plot/plot.hpp"

#include <cairo.h>
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "jamix/dem/errors.hpp"
#include "scratch.hpp"

namespace js = jamix::study;
using jamix::Vec3;
using js::Rgb;

namespace {

std::string temp_png(const std::string& name) {
  const auto dir = jamix::test::scratch_root() / "plot";
  std::filesystem::create_directories(dir);
  const auto p = dir / name;
  std::filesystem::remove(p);
  return p.string();
}

// A PNG read back through cairo, independently of the writer's code path.
struct Png {
  int width = 0, height = 0;
  std::vector<Rgb> pixels;
  Rgb at(int i, int j) const { return pixels[static_cast<std::size_t>(j) * static_cast<std::size_t>(width) + i]; }
  int count(Rgb c, int i0, int i1, int j0, int j1) const {  // pixels of colour c in [i0, i1) x [j0, j1)
    int n = 0;
    for (int j = std::max(0, j0); j < std::min(height, j1); ++j)
      for (int i = std::max(0, i0); i < std::min(width, i1); ++i) n += at(i, j) == c;
    return n;
  }
};

Png read_png(const std::string& path) {
  cairo_surface_t* s = cairo_image_surface_create_from_png(path.c_str());
  Png png;
  if (cairo_surface_status(s) != CAIRO_STATUS_SUCCESS) {
    ADD_FAILURE() << path << ": not a readable PNG: " << cairo_status_to_string(cairo_surface_status(s));
    cairo_surface_destroy(s);
    return png;
  }
  cairo_surface_flush(s);
  png.width = cairo_image_surface_get_width(s);
  png.height = cairo_image_surface_get_height(s);
  const int stride = cairo_image_surface_get_stride(s);
  const unsigned char* data = cairo_image_surface_get_data(s);
  const auto format = cairo_image_surface_get_format(s);
  EXPECT_TRUE(format == CAIRO_FORMAT_RGB24 || format == CAIRO_FORMAT_ARGB32);
  for (int j = 0; j < png.height; ++j)
    for (int i = 0; i < png.width; ++i) {
      // Native-endian 32-bit pixels, 0xAARRGGBB (alpha ignored: our images are opaque).
      const auto v = *reinterpret_cast<const std::uint32_t*>(data + static_cast<std::ptrdiff_t>(j) * stride + 4 * i);
      png.pixels.push_back(Rgb{static_cast<std::uint8_t>((v >> 16) & 255), static_cast<std::uint8_t>((v >> 8) & 255),
                               static_cast<std::uint8_t>(v & 255)});
    }
  cairo_surface_destroy(s);
  return png;
}

// The documented mapping, with the default layout: W 800, H 560, margins L 80, R 30, T 50, B 60, so the
// plot area is 690 x 450 px from (80, 50) to (770, 500).
double map_x(double x, double lo, double hi, bool log = false) {
  auto u = [&](double v) { return log ? std::log10(v) : v; };
  return 80.0 + (u(x) - u(lo)) / (u(hi) - u(lo)) * 690.0;
}
double map_y(double y, double lo, double hi) { return 500.0 - (y - lo) / (hi - lo) * 450.0; }

js::LinePlot fixed_plot(double x0, double x1, double y0, double y1) {
  js::LinePlot p;
  p.title = "test";
  p.x_axis = {"x", x0, x1, false};
  p.y_axis = {"y", y0, y1, false};
  p.grid = false;
  return p;
}

constexpr Rgb kRed{200, 30, 40};
constexpr Rgb kGreen{20, 160, 60};
constexpr Rgb kWhite{255, 255, 255};

}  // namespace

TEST(PlotTicks, NiceStepsAndCleanLabels) {
  auto values = [](const std::vector<js::Tick>& t) {
    std::vector<double> v;
    for (const auto& k : t) v.push_back(k.value);
    return v;
  };
  auto labels = [](const std::vector<js::Tick>& t) {
    std::vector<std::string> v;
    for (const auto& k : t) v.push_back(k.label);
    return v;
  };
  // 800 / 6 = 133 -> step 200.
  EXPECT_EQ(values(js::axis_ticks(0, 800, false)), (std::vector<double>{0, 200, 400, 600, 800}));
  // 1 / 6 -> step 0.2; labels without binary noise.
  EXPECT_EQ(labels(js::axis_ticks(0, 1, false)), (std::vector<std::string>{"0", "0.2", "0.4", "0.6", "0.8", "1"}));
  // Symmetric range: the middle tick is "0", not "-5.55112e-17".
  EXPECT_EQ(labels(js::axis_ticks(-0.3, 0.3, false)),
            (std::vector<std::string>{"-0.3", "-0.2", "-0.1", "0", "0.1", "0.2", "0.3"}));
  EXPECT_EQ(labels(js::axis_ticks(1, 1e4, true)), (std::vector<std::string>{"1", "10", "100", "1000", "10000"}));
  // Under 3 decades: 2 and 5 x 10^k as well.
  EXPECT_EQ(labels(js::axis_ticks(1, 100, true)), (std::vector<std::string>{"1", "2", "5", "10", "20", "50", "100"}));
  EXPECT_EQ(labels(js::axis_ticks(1, 5, true)), (std::vector<std::string>{"1", "2", "5"}));
  EXPECT_THROW(js::axis_ticks(1, 1, false), jamix::InputError);
  EXPECT_THROW(js::axis_ticks(0, 10, true), jamix::InputError);
}

TEST(LinePlot, WritesAPngOfTheRequestedSize) {
  js::LinePlot p;
  p.title = "M against drop";
  p.x_axis.label = "<v_z> t / d";
  p.y_axis.label = "M";
  p.layout.width = 640;
  p.layout.height = 480;
  p.add({"T = 0", {0, 100, 200, 400, 800}, {0, 0.2, 0.28, 0.3, 0.3}, kRed});
  p.add({"fit", {0, 800}, {0.3, 0.3}, Rgb{0, 0, 0}, true, true});
  const auto path = temp_png("size.png");
  p.write_png(path);
  ASSERT_TRUE(std::filesystem::exists(path));
  const Png png = read_png(path);
  EXPECT_EQ(png.width, 640);
  EXPECT_EQ(png.height, 480);
  // Something was drawn in the series colour.
  EXPECT_GT(png.count(kRed, 0, 640, 0, 480), 100);
}

TEST(LinePlot, ALineLandsWhereTheAxisMappingPutsIt) {
  auto p = fixed_plot(0, 10, 0, 1);
  js::Series s{"", {0, 10}, {0.25, 0.25}, kRed};
  s.line_width = 3.0;
  p.add(s);
  const auto path = temp_png("line.png");
  p.write_png(path);
  const Png png = read_png(path);
  // y = 0.25 -> py = 500 - 112.5 = 387.5: a 3 px line covers rows 386..388 fully.
  const int row = static_cast<int>(std::floor(map_y(0.25, 0, 1)));
  ASSERT_EQ(row, 387);
  for (double x : {1.0, 5.0, 9.0}) {
    const int col = static_cast<int>(std::floor(map_x(x, 0, 10)));
    EXPECT_EQ(png.at(col, row), kRed) << "x = " << x;
    // Flipped y would put it at 0.75 (row 162): must be background there.
    EXPECT_EQ(png.at(col, static_cast<int>(std::floor(map_y(0.75, 0, 1)))), kWhite);
  }
  // Nothing of the colour further than the line half-width + 1 px of antialiasing away.
  EXPECT_EQ(png.count(kRed, 80, 770, 50, row - 3), 0);
  EXPECT_EQ(png.count(kRed, 80, 770, row + 4, 500), 0);
}

TEST(LinePlot, MarkersAndLogAxes) {
  // Log x on [1, 1000]: x = 10 is a third of the way, px = 80 + 230 = 310; y = 0.5 -> py = 275.
  js::LinePlot p = fixed_plot(1, 1000, 0, 1);
  p.x_axis.log = true;
  js::Series s{"", {10.0}, {0.5}, kGreen};
  s.line = false;
  s.marker = js::Marker::Square;
  s.marker_size = 5.0;
  p.add(s);
  const auto path = temp_png("log.png");
  p.write_png(path);
  const Png png = read_png(path);
  // The square spans +-5 px around (310, 275), so the pixel at the rounded centre is inside it.
  const int col = static_cast<int>(std::lround(map_x(10, 1, 1000, true)));
  const int row = static_cast<int>(std::lround(map_y(0.5, 0, 1)));
  ASSERT_EQ(col, 310);
  ASSERT_EQ(row, 275);
  EXPECT_EQ(png.at(col, row), kGreen);
  // The 10 x 10 px square, and no more: 10 x 10 = 100 fully covered pixels.
  EXPECT_EQ(png.count(kGreen, 0, 800, 0, 560), 100);
  // A linear axis would have put it at px = 80 + 9/999 * 690 = 86.
  EXPECT_NE(png.at(86, row), kGreen);
  // Log axis with a value <= 0 is refused.
  js::LinePlot bad = fixed_plot(1, 1000, 0, 1);
  bad.x_axis.log = true;
  bad.add({"zero", {0.0, 1.0}, {0.1, 0.2}, kRed});
  EXPECT_THROW(bad.write_png(temp_png("bad_log.png")), jamix::InputError);
}

TEST(LinePlot, ErrorBarsSpanTheStandardError) {
  // A point at (5, 0.5) with error 0.2: the bar runs from y = 0.3 (row 365) to 0.7 (row 185) at px = 425.
  auto p = fixed_plot(0, 10, 0, 1);
  js::Series s{"", {5.0}, {0.5}, kRed};
  s.line = false;
  s.y_err = {0.2};
  p.add(s);
  const auto path = temp_png("err.png");
  p.write_png(path);
  const Png png = read_png(path);
  const int col = static_cast<int>(std::floor(map_x(5, 0, 10)));
  ASSERT_EQ(col, 425);
  for (double y : {0.32, 0.4, 0.6, 0.68}) {
    // A 2 px bar centred on x = 425.0 covers columns 424 and 425 fully.
    const int row = static_cast<int>(std::floor(map_y(y, 0, 1)));
    EXPECT_GT(png.count(kRed, col - 1, col + 1, row, row + 1), 0) << "y = " << y;
  }
  // Beyond the bar's ends (plus the cap's antialiasing) nothing is red: the bar is not 0.3 long.
  EXPECT_EQ(png.count(kRed, 80, 770, 50, static_cast<int>(map_y(0.7, 0, 1)) - 2), 0);
  EXPECT_EQ(png.count(kRed, 80, 770, static_cast<int>(map_y(0.3, 0, 1)) + 3, 500), 0);
  // An error bar per point or none; negative errors are refused.
  js::Series bad{"bad", {1.0, 2.0}, {0.1, 0.2}, kRed};
  bad.y_err = {0.1};
  EXPECT_THROW(fixed_plot(0, 10, 0, 1).add(bad), jamix::InputError);
  bad.y_err = {0.1, -0.1};
  EXPECT_THROW(fixed_plot(0, 10, 0, 1).add(bad), jamix::InputError);
  bad.y_err.clear();
  bad.point_labels = {"one"};
  EXPECT_THROW(fixed_plot(0, 10, 0, 1).add(bad), jamix::InputError);
}

TEST(LinePlot, DashedLinesHaveGaps) {
  auto coverage = [](bool dashed) {
    auto p = fixed_plot(0, 1, 0, 1);
    js::Series s{"", {0, 1}, {0.5, 0.5}, kRed};
    s.dashed = dashed;
    s.line_width = 3.0;
    p.add(s);
    const auto path = temp_png(dashed ? "dashed.png" : "solid.png");
    p.write_png(path);
    const Png png = read_png(path);
    // Row py = 275 inside the 3 px line; interior columns only.
    return png.count(kRed, 90, 760, 275, 276) / 670.0;
  };
  // Solid: every pixel of the row. Dashed 8 on / 5 off: 8/13 = 0.62 of it (+- a pixel per dash end).
  EXPECT_EQ(coverage(false), 1.0);
  const double dashed = coverage(true);
  EXPECT_GT(dashed, 0.5);
  EXPECT_LT(dashed, 0.7);
}

TEST(LinePlot, LegendListsLabelledSeries) {
  auto legend_pixels = [](bool legend, const std::string& label) {
    auto p = fixed_plot(0, 1, 0, 1);
    p.legend = legend;
    p.add({label, {0, 1}, {0.1, 0.1}, kRed});  // the data line is near the bottom, far from the legend
    const auto path = temp_png("legend.png");
    p.write_png(path);
    // Legend box: top-right of the plot area, 10 px in; its sample line is 30 px long.
    return read_png(path).count(kRed, 500, 770, 50, 120);
  };
  // A 2 px line 30 px long at a fractional x: at least 20 fully covered pixels.
  EXPECT_GE(legend_pixels(true, "T = 38.4"), 20);
  EXPECT_EQ(legend_pixels(false, "T = 38.4"), 0);
  EXPECT_EQ(legend_pixels(true, ""), 0);  // unlabelled series stay out of the legend
  // Moved to the top-left corner: the sample line is there and no longer top-right.
  auto p = fixed_plot(0, 1, 0, 1);
  p.legend_corner = js::LegendCorner::TopLeft;
  p.add({"T = 38.4", {0, 1}, {0.1, 0.1}, kRed});
  const auto path = temp_png("legend_left.png");
  p.write_png(path);
  const Png png = read_png(path);
  EXPECT_GE(png.count(kRed, 80, 200, 50, 120), 20);
  EXPECT_EQ(png.count(kRed, 500, 770, 50, 120), 0);
}

TEST(LinePlot, AutoRangeWidensTheDataByFivePercent) {
  js::LinePlot p;
  p.add({"", {0, 800}, {0.1, 0.3}, kRed});
  const auto [x0, x1] = p.x_range();
  EXPECT_DOUBLE_EQ(x0, -40.0);
  EXPECT_DOUBLE_EQ(x1, 840.0);
  const auto [y0, y1] = p.y_range();
  EXPECT_NEAR(y0, 0.09, 1e-15);
  EXPECT_NEAR(y1, 0.31, 1e-15);
  p.y_axis.min = 0.0;  // a fixed end overrides
  EXPECT_EQ(p.y_range().first, 0.0);
}

TEST(LinePlot, BadPlotsAreInputErrors) {
  js::LinePlot empty;
  const auto empty_path = temp_png("empty.png");
  EXPECT_THROW(empty.write_png(empty_path), jamix::InputError);
  EXPECT_FALSE(std::filesystem::exists(empty_path));  // nothing half-written
  js::LinePlot p;
  try {
    p.add({"M", {0, 1, 2}, {0, 1}, kRed});
    FAIL();
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("'M' has 3 x values but 2 y values"), std::string::npos) << e.what();
  }
  EXPECT_THROW(p.add({"nan", {0, 1}, {0, std::nan("")}, kRed}), jamix::InputError);
  EXPECT_THROW(p.add({"none", {}, {}, kRed}), jamix::InputError);
  auto inverted = fixed_plot(1, 0, 0, 1);
  inverted.add({"", {0, 1}, {0, 1}, kRed});
  EXPECT_THROW(inverted.write_png(temp_png("inv.png")), jamix::InputError);
  auto cramped = fixed_plot(0, 1, 0, 1);
  cramped.add({"", {0, 1}, {0, 1}, kRed});
  cramped.layout.width = 100;  // 100 - 80 - 30 < 10 px of plot area
  EXPECT_THROW(cramped.write_png(temp_png("cramped.png")), jamix::InputError);
  auto fine = fixed_plot(0, 1, 0, 1);
  fine.add({"", {0, 1}, {0, 1}, kRed});
  EXPECT_THROW(fine.write_png("/nonexistent/dir/plot.png"), jamix::InputError);
}

TEST(SiloRender, GrainColoursSitAtTheirCentres) {
  // View x [0, 20], z [0, 10] at 400 px: 20 px per d, 200 px tall; (x, z) -> (20 x, 20 (10 - z)).
  js::SiloRenderDef def;
  def.width_px = 400;
  def.view = std::array<double, 4>{0.0, 20.0, 0.0, 10.0};
  def.background = Rgb{0, 100, 0};
  def.overlays.push_back(js::OverlayRect{2.0, 8.0, 1.0, 3.0, Rgb{0, 0, 0}, 2.0});
  const std::vector<Vec3> pos = {{5, 1, 5}, {15, 1, 5}, {10, 1, 8}, {12, 0.5, 2}, {12, 2.5, 2}, {17, 1, 8}, {3, 1, 8}};
  const std::vector<double> rad(pos.size(), 0.5);
  const std::vector<int> col = {0, 0, 2, 1, 3, 7, -1};
  const std::vector<std::uint8_t> frozen = {0, 1, 0, 0, 0, 0, 0};
  const auto path = temp_png("silo.png");
  js::render_silo_png(path, pos, rad, col, frozen, def);
  const Png png = read_png(path);
  ASSERT_EQ(png.width, 400);
  ASSERT_EQ(png.height, 200);
  EXPECT_EQ(png.at(100, 100), js::kBandPalette[0]);          // (5, 5): dark red
  EXPECT_EQ(png.at(300, 100), def.frozen_color);             // (15, 5) frozen: grey, whatever its colour
  EXPECT_EQ(png.at(200, 40), js::kBandPalette[2]);           // (10, 8): white band
  EXPECT_EQ(png.at(240, 160), js::kBandPalette[1]);          // (12, 2): the y = 0.5 grain hides the y = 2.5 one
  EXPECT_EQ(png.at(340, 40), js::kBandPalette[7 % 5]);       // colours cycle through the palette
  EXPECT_EQ(png.at(60, 40), def.uncoloured_color);           // no band
  EXPECT_EQ(png.at(20, 20), def.background);                 // empty space
  // Overlay: left edge x = 2 d -> 40 px, a 2 px line covering columns 39 and 40, z from 1 to 3 -> rows 140..180.
  EXPECT_EQ(png.at(39, 160), (Rgb{0, 0, 0}));
  EXPECT_EQ(png.at(40, 160), (Rgb{0, 0, 0}));
  EXPECT_EQ(png.at(44, 160), def.background);
}

TEST(SiloRender, AutomaticViewAndSnapshot) {
  jamix::dem::Snapshot snap;
  // Grains from x 0..10, z 0..4 with r = 0.5: bounding box [-0.5, 10.5] x [-0.5, 4.5], plus 1 d margin:
  // [-1.5, 11.5] x [-1.5, 5.5], 13 x 7 d. At 260 px: 20 px per d, 140 px tall.
  for (int k = 0; k <= 10; ++k) {
    snap.id.push_back(k + 1);
    snap.type.push_back(k == 0 ? 2 : 1);
    snap.position.push_back(Vec3(k, 1.0, 0.4 * k));
    snap.radius.push_back(0.5);
    snap.velocity.push_back(Vec3::Zero());
    snap.color.push_back(k % 5);
  }
  snap.has_color = true;
  js::SiloRenderDef def;
  def.width_px = 260;
  const auto path = temp_png("snap.png");
  js::render_silo_png(path, snap, def);
  const Png png = read_png(path);
  EXPECT_EQ(png.width, 260);
  EXPECT_EQ(png.height, 140);
  // Grain k = 3 at (3, 1.2): pixel ((3 + 1.5) 20, (5.5 - 1.2) 20) = (90, 86), colour 3.
  EXPECT_EQ(png.at(90, 86), js::kBandPalette[3]);
  EXPECT_EQ(png.at(30, 110), def.frozen_color);  // k = 0, type 2 -> (30, 110)
}

TEST(SiloRender, BadInputIsAnInputError) {
  const std::vector<Vec3> pos = {{1, 1, 1}};
  const std::vector<double> rad = {0.5};
  const std::vector<int> col = {0, 1};
  EXPECT_THROW(js::render_silo_png(temp_png("bad.png"), pos, rad, col, {}), jamix::InputError);
  EXPECT_THROW(js::render_silo_png(temp_png("bad.png"), {}, {}, {}, {}), jamix::InputError);  // nothing, no view
  const std::vector<int> one = {0};
  js::SiloRenderDef def;
  def.width_px = 0;
  EXPECT_THROW(js::render_silo_png(temp_png("bad.png"), pos, rad, one, {}, def), jamix::InputError);
  def.width_px = 100;
  def.view = std::array<double, 4>{5.0, 1.0, 0.0, 1.0};
  EXPECT_THROW(js::render_silo_png(temp_png("bad.png"), pos, rad, one, {}, def), jamix::InputError);
  const std::vector<double> nan_rad = {std::nan("")};
  EXPECT_THROW(js::render_silo_png(temp_png("bad.png"), pos, nan_rad, one, {}), jamix::InputError);
}

TEST(SiloRender, MixingBoxesBecomeOverlays) {
  js::MixingMeterDef d;
  d.heights = {4.0, 30.0};
  const auto boxes = js::mixing_boxes(d, jamix::dem::SiloGeometry{});
  const auto rects = js::overlays_for(boxes);
  ASSERT_EQ(rects.size(), 10u);
  EXPECT_DOUBLE_EQ(rects[0].x_min, 13.5);
  EXPECT_DOUBLE_EQ(rects[0].z_max, 6.0);
  EXPECT_DOUBLE_EQ(rects[9].z_min, 28.0);
}
