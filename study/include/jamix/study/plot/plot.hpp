#pragma once
// PNG figures with cairo: line plots (M against drop, M_s against T, ...) and
// front views of a silo coloured by band, like the paper's figures.
//
// LinePlot pixel mapping (what tests and callers can rely on): the plot area
// is the rectangle [L, W - R] x [T, H - B] of the image, W x H = layout.width
// x layout.height and L, R, T, B the layout margins. A data point (x, y) is
// drawn at
//   px = L + (u(x) - u(x_lo)) / (u(x_hi) - u(x_lo)) * (W - L - R)
//   py = (H - B) - (u(y) - u(y_lo)) / (u(y_hi) - u(y_lo)) * (H - T - B)
// with u = identity, or log10 on a log axis, and [lo, hi] the axis range
// (x_range(), y_range()). Pixel (i, j) of the PNG covers [i, i + 1) x [j, j + 1),
// so the point falls in pixel (floor(px), floor(py)).
#include <array>
#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <utility>
#include <vector>

#include "jamix/dem/snapshot.hpp"
#include "jamix/dem/vec3.hpp"
#include "jamix/study/analysis/mixing.hpp"

namespace jamix::study {

/// An 8-bit colour: what ends up in the PNG, exactly, where a shape covers a pixel fully.
struct Rgb {
  std::uint8_t r = 0, g = 0, b = 0;
  bool operator==(const Rgb&) const = default;
};

/// The band colours left to right, as in the paper's figures: dark red, pink,
/// white, light blue, dark blue.
inline constexpr std::array<Rgb, 5> kBandPalette = {
    Rgb{150, 20, 30}, Rgb{240, 140, 150}, Rgb{255, 255, 255}, Rgb{140, 180, 235}, Rgb{20, 45, 150}};

/// Colours of the series of a line plot, one per series in turn (wrap with % size()).
inline constexpr std::array<Rgb, 9> kSeriesPalette = {
    Rgb{31, 119, 180}, Rgb{214, 39, 40},  Rgb{44, 160, 44},   Rgb{148, 103, 189}, Rgb{255, 127, 14},
    Rgb{140, 86, 75},  Rgb{227, 119, 194}, Rgb{127, 127, 127}, Rgb{23, 190, 207}};

/// Marker shapes; Fig. 3 of the paper uses circle, diamond, triangles up, left and down.
enum class Marker { None, Circle, Square, Diamond, TriangleUp, TriangleLeft, TriangleDown };

struct Series {
  std::string label;              ///< legend entry; empty keeps the series out of the legend
  std::vector<double> x;          ///< data x, same length as y
  std::vector<double> y;
  Rgb color{0, 0, 0};
  bool line = true;               ///< connect consecutive points
  bool dashed = false;            ///< dash the line (8 px on, 5 px off)
  double line_width = 2.0;        ///< [px]
  Marker marker = Marker::None;   ///< drawn at every point when not None
  double marker_size = 4.0;       ///< [px] marker radius (half its width)
  std::vector<double> y_err{};    ///< empty, or one standard error per point: a bar from y - err to y + err (cut at the plot's edge)
  std::vector<std::string> point_labels{};  ///< empty, or one text per point, written to the right of it ("" for none)
};

struct Axis {
  std::string label;
  std::optional<double> min;  ///< fixed lower end; empty = from the data (see LinePlot::x_range)
  std::optional<double> max;  ///< fixed upper end; empty = from the data
  bool log = false;           ///< log10 scale: data and range must be > 0
};

struct PlotLayout {
  int width = 800;           ///< [px] image width W
  int height = 560;          ///< [px] image height H
  int margin_left = 80;      ///< [px] L: room for y tick labels and the y label
  int margin_right = 30;     ///< [px] R
  int margin_top = 50;       ///< [px] T: room for the title
  int margin_bottom = 60;    ///< [px] B: room for x tick labels and the x label
  double font_size = 14.0;   ///< [px] tick labels; title and axis labels 1.15x
};

/// One tick: its data value and the label printed under (x) or beside (y) it.
struct Tick {
  double value = 0.0;
  std::string label;
};

/// Ticks inside [lo, hi]. Linear: multiples of a step 1, 2 or 5 x 10^k, the
/// smallest such step giving at most `target` intervals. Log: the decades
/// 10^k, with 2 and 5 x 10^k added when the range spans fewer than 3 decades.
/// Labels print the value with up to 6 significant digits (0.2, not 0.2000000001).
std::vector<Tick> axis_ticks(double lo, double hi, bool log, int target = 6);

/// Corner of the plot area that holds the legend box (10 px in from both edges).
enum class LegendCorner { TopRight, TopLeft, BottomRight, BottomLeft };

class LinePlot {
 public:
  std::string title;
  Axis x_axis;
  Axis y_axis;
  PlotLayout layout;
  bool legend = true;  ///< a box listing the labelled series (none when no series has a label)
  LegendCorner legend_corner = LegendCorner::TopRight;
  bool grid = true;    ///< light grey lines at the ticks

  /// Adds a series. Throws InputError when x and y differ in length, a value
  /// is not finite, or the series is empty.
  LinePlot& add(Series s);
  const std::vector<Series>& series() const { return series_; }

  /// Axis ranges used for drawing: the fixed ends where given, else the data's
  /// extent widened by 5 % of it at each free end (on a log axis, 5 % of the
  /// decades spanned); a single value v is widened to v -+ max(|v| / 10, 1)
  /// (log: v / 2 .. 2 v). Throws InputError for an empty plot, a log axis with
  /// a value or fixed end <= 0, or lo >= hi.
  std::pair<double, double> x_range() const;
  std::pair<double, double> y_range() const;

  /// Draws and writes the PNG (W x H, RGB). Throws InputError as above, for a
  /// layout without room for a plot area, or when the file cannot be written.
  void write_png(const std::string& path) const;

 private:
  std::pair<double, double> range(const Axis& axis, bool is_x) const;
  std::vector<Series> series_;
};

/// A rectangle to draw on a silo picture, in the silo's x-z coordinates.
struct OverlayRect {
  double x_min = 0, x_max = 0;  ///< [d]
  double z_min = 0, z_max = 0;  ///< [d]
  Rgb color{0, 0, 0};
  double line_width = 2.0;      ///< [px]
};

/// Outline rectangles of the mixing boxes (e.g. MixingMeter::boxes()).
std::vector<OverlayRect> overlays_for(std::span<const MixingBox> boxes, Rgb color = Rgb{0, 0, 0});

struct SiloRenderDef {
  int width_px = 800;  ///< [px] image width; the height follows from the view's aspect ratio
  /// [d] x_min, x_max, z_min, z_max shown; empty = the grains' bounding box (centre -+ radius) plus `margin`.
  std::optional<std::array<double, 4>> view;
  double margin = 1.0;                                                ///< [d] around the automatic view
  std::vector<Rgb> band_colors{kBandPalette.begin(), kBandPalette.end()};  ///< colour c uses band_colors[c % size]
  Rgb frozen_color{128, 128, 128};   ///< wall and floor grains
  Rgb uncoloured_color{200, 170, 110};  ///< mobile grains with colour < 0 (no band)
  Rgb background{255, 255, 255};
  Rgb outline_color{70, 70, 70};     ///< thin edge so white grains show on white; drawn when r >= 2 px
  std::vector<OverlayRect> overlays; ///< drawn over the grains
};

/// Front view (x to the right, z up) of the grains as filled circles, written
/// as a PNG of def.width_px x ceil((z_max - z_min) * scale) pixels, scale =
/// width_px / (x_max - x_min) px per d; a grain at (x, z) is centred at pixel
/// coordinates ((x - x_min) scale, (z_max - z) scale). Seen from y = -inf:
/// grains are drawn in decreasing y, so the nearest (smallest y) is on top.
/// `frozen` (empty = none) marks wall grains (drawn grey). Throws InputError
/// for mismatched sizes, no grains (with no view given), non-finite values, a
/// bad view or width, or an unwritable path.
void render_silo_png(const std::string& path, std::span<const Vec3> position, std::span<const double> radius,
                     std::span<const int> color, std::span<const std::uint8_t> frozen, const SiloRenderDef& def = {});
/// From a snapshot: type 2 grains are frozen; without a colour column every
/// mobile grain is drawn uncoloured.
void render_silo_png(const std::string& path, const dem::Snapshot& snap, const SiloRenderDef& def = {});

/// A scalar field on a regular grid of the x-z plane (a flow field, say).
struct FieldMap {
  std::string title;
  std::string value_label;            ///< the colour bar's label
  double x_lo = 0, z_lo = 0;          ///< [d] lower corner of cell (0, 0)
  double cell = 1.0;                  ///< [d] side of the square cells
  int nx = 0, nz = 0;                 ///< cells along x and z
  std::vector<double> value;          ///< nx * nz, row by row from the bottom; NaN: no value (drawn in `empty`)
  double value_lo = 0, value_hi = 1;  ///< ends of the colour scale; values beyond them take the end's colour
  int scale_px = 6;                   ///< [px] per d: a cell is scale_px x cell pixels wide and high
  Rgb empty{255, 255, 255};
};

/// The sequential colour scale of field maps at u in [0, 1] (clamped): the
/// viridis map (dark purple, blue, teal, green, yellow), linear between 9
/// of its colours, readable in grey and by colour-blind readers.
Rgb sequential_color(double u);

/// [px] Where a field map's cells begin in its PNG: L from the left, T from the top.
inline constexpr int kFieldMapMarginLeft = 60, kFieldMapMarginTop = 40;

/// The PNG of a field map: the cells as filled squares, x to the right and z
/// up, with axes in d, the title, and a colour bar with ticks on the right.
/// Cell (ix, iz) covers pixels [L + ix c, L + (ix + 1) c) x
/// [T + (nz - 1 - iz) c, T + (nz - iz) c), c = round(cell x scale_px).
/// Throws InputError for an empty grid, a value count other than nx x nz, a
/// scale with value_lo >= value_hi, or an unwritable path.
void write_field_png(const std::string& path, const FieldMap& map);

}  // namespace jamix::study
