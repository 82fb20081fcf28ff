#include "jamix/study/plot/plot.hpp"

#include <cairo.h>
#include <fmt/format.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <limits>
#include <numbers>
#include <numeric>

#include "jamix/dem/errors.hpp"

namespace jamix::study {

namespace {

// RAII for the cairo objects: a throw between create and destroy must not leak.
struct SurfaceDeleter {
  void operator()(cairo_surface_t* s) const { cairo_surface_destroy(s); }
};
struct ContextDeleter {
  void operator()(cairo_t* c) const { cairo_destroy(c); }
};
using Surface = std::unique_ptr<cairo_surface_t, SurfaceDeleter>;
using Context = std::unique_ptr<cairo_t, ContextDeleter>;

void set_color(cairo_t* cr, Rgb c) { cairo_set_source_rgb(cr, c.r / 255.0, c.g / 255.0, c.b / 255.0); }

Surface make_surface(int width, int height) {
  Surface s(cairo_image_surface_create(CAIRO_FORMAT_RGB24, width, height));
  if (cairo_surface_status(s.get()) != CAIRO_STATUS_SUCCESS)
    throw InputError(fmt::format("plot: cannot create a {} x {} px image: {}", width, height,
                                 cairo_status_to_string(cairo_surface_status(s.get()))));
  return s;
}

void write_surface(cairo_surface_t* s, const std::string& path) {
  cairo_surface_flush(s);
  const cairo_status_t st = cairo_surface_write_to_png(s, path.c_str());
  if (st != CAIRO_STATUS_SUCCESS)
    throw InputError(fmt::format("plot: cannot write PNG '{}': {}", path, cairo_status_to_string(st)));
}

std::string tick_label(double v) { return fmt::format("{:.6g}", v); }

// The transform of a log axis, or identity.
double axis_u(double v, bool log) { return log ? std::log10(v) : v; }

void draw_marker(cairo_t* cr, Marker m, double x, double y, double r) {
  switch (m) {
    case Marker::None:
      return;
    case Marker::Circle:
      cairo_new_sub_path(cr);
      cairo_arc(cr, x, y, r, 0.0, 2.0 * std::numbers::pi);
      break;
    case Marker::Square:
      cairo_rectangle(cr, x - r, y - r, 2.0 * r, 2.0 * r);
      break;
    case Marker::Diamond:
      cairo_move_to(cr, x, y - r * 1.3);
      cairo_line_to(cr, x + r * 1.3, y);
      cairo_line_to(cr, x, y + r * 1.3);
      cairo_line_to(cr, x - r * 1.3, y);
      cairo_close_path(cr);
      break;
    case Marker::TriangleUp:
    case Marker::TriangleDown:
    case Marker::TriangleLeft: {
      // An equilateral triangle around (x, y), tip pointing the named way.
      const double a = m == Marker::TriangleUp ? -std::numbers::pi / 2 : m == Marker::TriangleDown ? std::numbers::pi / 2 : std::numbers::pi;
      const double R = 1.3 * r;
      for (int k = 0; k < 3; ++k) {
        const double t = a + k * 2.0 * std::numbers::pi / 3.0;
        if (k == 0)
          cairo_move_to(cr, x + R * std::cos(t), y + R * std::sin(t));
        else
          cairo_line_to(cr, x + R * std::cos(t), y + R * std::sin(t));
      }
      cairo_close_path(cr);
      break;
    }
  }
  cairo_fill(cr);
}

// Text with its reference point placed by (ax, ay) in [0, 1] of its extents: (0.5, 0.5) centres it.
void draw_text(cairo_t* cr, const std::string& s, double x, double y, double ax, double ay, double angle = 0.0) {
  cairo_text_extents_t e;
  cairo_text_extents(cr, s.c_str(), &e);
  cairo_save(cr);
  cairo_translate(cr, x, y);
  cairo_rotate(cr, angle);
  cairo_move_to(cr, -e.x_bearing - ax * e.width, -e.y_bearing - ay * e.height);
  cairo_show_text(cr, s.c_str());
  cairo_restore(cr);
}

void apply_line_style(cairo_t* cr, const Series& s) {
  cairo_set_line_width(cr, s.line_width);
  if (s.dashed) {
    const double dash[2] = {8.0, 5.0};
    cairo_set_dash(cr, dash, 2, 0.0);
  } else {
    cairo_set_dash(cr, nullptr, 0, 0.0);
  }
}

}  // namespace

std::vector<Tick> axis_ticks(double lo, double hi, bool log, int target) {
  if (!std::isfinite(lo) || !std::isfinite(hi) || !(lo < hi))
    throw InputError(fmt::format("plot: axis range [{}, {}] must be finite with lo < hi", lo, hi));
  if (target < 1) throw InputError(fmt::format("plot: tick target = {}: must be >= 1", target));
  std::vector<Tick> ticks;
  if (log) {
    if (!(lo > 0.0)) throw InputError(fmt::format("plot: log axis range [{}, {}] must be > 0", lo, hi));
    const double l0 = std::log10(lo), l1 = std::log10(hi);
    const bool fine = l1 - l0 < 3.0;
    for (int k = static_cast<int>(std::floor(l0)) - 1; k <= static_cast<int>(std::ceil(l1)); ++k)
      for (double m : {1.0, 2.0, 5.0}) {
        if (m != 1.0 && !fine) continue;
        const double v = m * std::pow(10.0, k);
        // 1e-9 relative slack: a range ending exactly on a decade keeps its end tick.
        if (v >= lo * (1 - 1e-9) && v <= hi * (1 + 1e-9)) ticks.push_back({v, tick_label(v)});
      }
    return ticks;
  }
  const double raw = (hi - lo) / target;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  double step = 10.0 * p;
  for (double m : {1.0, 2.0, 5.0})
    if (m * p >= raw * (1 - 1e-9)) {
      step = m * p;
      break;
    }
  const double eps = 1e-9 * step;
  for (auto k = static_cast<long long>(std::ceil((lo - eps) / step)); k * step <= hi + eps; ++k) {
    double v = static_cast<double>(k) * step;  // k * step, not a running sum: no drift
    if (std::abs(v) < eps) v = 0.0;             // no "-0" or "1e-17"
    ticks.push_back({v, tick_label(v)});
  }
  return ticks;
}

LinePlot& LinePlot::add(Series s) {
  const std::string name = s.label.empty() ? fmt::format("series {}", series_.size()) : "'" + s.label + "'";
  if (s.x.size() != s.y.size())
    throw InputError(fmt::format("plot: {} has {} x values but {} y values; they must pair up", name, s.x.size(),
                                 s.y.size()));
  if (s.x.empty()) throw InputError(fmt::format("plot: {} has no points", name));
  for (std::size_t j = 0; j < s.x.size(); ++j)
    if (!std::isfinite(s.x[j]) || !std::isfinite(s.y[j]))
      throw InputError(fmt::format("plot: {} point {} = ({}, {}) is not finite", name, j, s.x[j], s.y[j]));
  if (!s.y_err.empty() && s.y_err.size() != s.y.size())
    throw InputError(fmt::format("plot: {} has {} y values but {} y_err values; give none or one per point", name,
                                 s.y.size(), s.y_err.size()));
  for (std::size_t j = 0; j < s.y_err.size(); ++j)
    if (!(s.y_err[j] >= 0.0) || !std::isfinite(s.y_err[j]))
      throw InputError(fmt::format("plot: {} y_err {} = {}: must be >= 0 and finite", name, j, s.y_err[j]));
  if (!s.point_labels.empty() && s.point_labels.size() != s.x.size())
    throw InputError(fmt::format("plot: {} has {} points but {} point labels; give none or one per point", name,
                                 s.x.size(), s.point_labels.size()));
  if (!(s.line_width > 0.0) || !(s.marker_size >= 0.0))
    throw InputError(fmt::format("plot: {} line_width = {}, marker_size = {}: need line_width > 0, marker_size >= 0",
                                 name, s.line_width, s.marker_size));
  series_.push_back(std::move(s));
  return *this;
}

std::pair<double, double> LinePlot::range(const Axis& axis, bool is_x) const {
  const char* which = is_x ? "x" : "y";
  if (series_.empty()) throw InputError(fmt::format("plot '{}': no series to draw", title));
  double lo = std::numeric_limits<double>::infinity(), hi = -lo;
  for (const Series& s : series_)
    for (double v : is_x ? s.x : s.y) {
      if (axis.log && !(v > 0.0))
        throw InputError(fmt::format("plot '{}': {} value {} of '{}' cannot go on a log axis (must be > 0)", title,
                                     which, v, s.label));
      lo = std::min(lo, v);
      hi = std::max(hi, v);
    }
  if (!is_x)  // error bars widen the y range (a lower end <= 0 on a log axis is cut at the edge instead)
    for (const Series& s : series_)
      for (std::size_t j = 0; j < s.y_err.size(); ++j) {
        hi = std::max(hi, s.y[j] + s.y_err[j]);
        if (!axis.log || s.y[j] - s.y_err[j] > 0.0) lo = std::min(lo, s.y[j] - s.y_err[j]);
      }
  if (axis.log) {
    for (const auto& end : {axis.min, axis.max})
      if (end && !(*end > 0.0))
        throw InputError(fmt::format("plot '{}': {} axis end {} on a log axis: must be > 0", title, which, *end));
    double l0 = std::log10(lo), l1 = std::log10(hi);
    if (l0 == l1) {
      l0 -= std::log10(2.0);
      l1 += std::log10(2.0);
    } else {
      const double pad = 0.05 * (l1 - l0);
      l0 -= pad;
      l1 += pad;
    }
    lo = std::pow(10.0, l0);
    hi = std::pow(10.0, l1);
  } else if (lo == hi) {
    const double pad = std::max(std::abs(lo) / 10.0, 1.0);
    lo -= pad;
    hi += pad;
  } else {
    const double pad = 0.05 * (hi - lo);
    lo -= pad;
    hi += pad;
  }
  if (axis.min) lo = *axis.min;
  if (axis.max) hi = *axis.max;
  if (!std::isfinite(lo) || !std::isfinite(hi) || !(lo < hi))
    throw InputError(fmt::format("plot '{}': {} axis range [{}, {}]: need finite ends with min < max", title, which,
                                 lo, hi));
  return {lo, hi};
}

std::pair<double, double> LinePlot::x_range() const { return range(x_axis, true); }
std::pair<double, double> LinePlot::y_range() const { return range(y_axis, false); }

void LinePlot::write_png(const std::string& path) const {
  const PlotLayout& L = layout;
  const int area_w = L.width - L.margin_left - L.margin_right, area_h = L.height - L.margin_top - L.margin_bottom;
  if (L.margin_left < 0 || L.margin_right < 0 || L.margin_top < 0 || L.margin_bottom < 0 || area_w < 10 ||
      area_h < 10)
    throw InputError(fmt::format(
        "plot: layout {} x {} px with margins l {} r {} t {} b {} leaves a {} x {} px plot area; need margins >= 0 "
        "and at least 10 x 10 px",
        L.width, L.height, L.margin_left, L.margin_right, L.margin_top, L.margin_bottom, area_w, area_h));
  if (!(L.font_size > 0.0)) throw InputError(fmt::format("plot: font_size = {}: must be > 0", L.font_size));
  const auto [x0, x1] = x_range();
  const auto [y0, y1] = y_range();
  const double left = L.margin_left, right = L.width - L.margin_right;
  const double top = L.margin_top, bottom = L.height - L.margin_bottom;
  const double ux0 = axis_u(x0, x_axis.log), ux1 = axis_u(x1, x_axis.log);
  const double uy0 = axis_u(y0, y_axis.log), uy1 = axis_u(y1, y_axis.log);
  auto px = [&](double x) { return left + (axis_u(x, x_axis.log) - ux0) / (ux1 - ux0) * area_w; };
  auto py = [&](double y) { return bottom - (axis_u(y, y_axis.log) - uy0) / (uy1 - uy0) * area_h; };

  Surface surface = make_surface(L.width, L.height);
  Context ctx(cairo_create(surface.get()));
  cairo_t* cr = ctx.get();
  set_color(cr, Rgb{255, 255, 255});
  cairo_paint(cr);
  cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, L.font_size);

  const auto xticks = axis_ticks(x0, x1, x_axis.log), yticks = axis_ticks(y0, y1, y_axis.log);
  // Grid, then the series clipped to the plot area, then the frame, ticks and text over them.
  if (grid) {
    set_color(cr, Rgb{225, 225, 225});
    cairo_set_line_width(cr, 1.0);
    for (const Tick& t : xticks) {
      const double x = std::round(px(t.value)) + 0.5;  // +0.5: a 1 px line on a pixel centre stays sharp
      cairo_move_to(cr, x, top);
      cairo_line_to(cr, x, bottom);
    }
    for (const Tick& t : yticks) {
      const double y = std::round(py(t.value)) + 0.5;
      cairo_move_to(cr, left, y);
      cairo_line_to(cr, right, y);
    }
    cairo_stroke(cr);
  }
  cairo_save(cr);
  cairo_rectangle(cr, left, top, area_w, area_h);
  cairo_clip(cr);
  cairo_set_line_join(cr, CAIRO_LINE_JOIN_ROUND);
  for (const Series& s : series_) {
    set_color(cr, s.color);
    if (s.line && s.x.size() > 1) {
      apply_line_style(cr, s);
      cairo_move_to(cr, px(s.x[0]), py(s.y[0]));
      for (std::size_t j = 1; j < s.x.size(); ++j) cairo_line_to(cr, px(s.x[j]), py(s.y[j]));
      cairo_stroke(cr);
    }
    for (std::size_t j = 0; j < s.x.size(); ++j) draw_marker(cr, s.marker, px(s.x[j]), py(s.y[j]), s.marker_size);
    if (!s.y_err.empty()) {
      // A bar whose lower end is at or below 0 on a log axis runs to the bottom edge.
      cairo_set_dash(cr, nullptr, 0, 0.0);
      cairo_set_line_width(cr, 2.0);
      for (std::size_t j = 0; j < s.x.size(); ++j) {
        const double lo = s.y[j] - s.y_err[j], hi = s.y[j] + s.y_err[j];
        const double ylo = y_axis.log && !(lo > 0.0) ? bottom : py(lo), x = px(s.x[j]);
        cairo_move_to(cr, x, ylo);
        cairo_line_to(cr, x, py(hi));
        cairo_move_to(cr, x - 4.0, py(hi));
        cairo_line_to(cr, x + 4.0, py(hi));
        if (ylo < bottom) cairo_move_to(cr, x - 4.0, ylo), cairo_line_to(cr, x + 4.0, ylo);
      }
      cairo_stroke(cr);
    }
    if (!s.point_labels.empty()) {
      cairo_set_font_size(cr, 0.85 * L.font_size);
      for (std::size_t j = 0; j < s.x.size(); ++j) {
        if (s.point_labels[j].empty()) continue;
        cairo_move_to(cr, px(s.x[j]) + s.marker_size + 4.0, py(s.y[j]) + 0.3 * L.font_size);
        cairo_show_text(cr, s.point_labels[j].c_str());
      }
      cairo_set_font_size(cr, L.font_size);
    }
  }
  cairo_restore(cr);

  set_color(cr, Rgb{0, 0, 0});
  cairo_set_dash(cr, nullptr, 0, 0.0);
  cairo_set_line_width(cr, 1.0);
  cairo_rectangle(cr, left + 0.5, top + 0.5, area_w - 1.0, area_h - 1.0);
  cairo_stroke(cr);
  const double tick_len = 6.0, gap = 4.0;
  for (const Tick& t : xticks) {
    const double x = std::round(px(t.value)) + 0.5;
    cairo_move_to(cr, x, bottom);
    cairo_line_to(cr, x, bottom - tick_len);
    cairo_stroke(cr);
    draw_text(cr, t.label, x, bottom + gap, 0.5, 0.0);
  }
  for (const Tick& t : yticks) {
    const double y = std::round(py(t.value)) + 0.5;
    cairo_move_to(cr, left, y);
    cairo_line_to(cr, left + tick_len, y);
    cairo_stroke(cr);
    draw_text(cr, t.label, left - gap, y, 1.0, 0.5);
  }
  cairo_set_font_size(cr, 1.15 * L.font_size);
  if (!title.empty()) draw_text(cr, title, 0.5 * (left + right), 0.5 * top, 0.5, 0.5);
  if (!x_axis.label.empty())
    draw_text(cr, x_axis.label, 0.5 * (left + right), L.height - 0.3 * L.margin_bottom, 0.5, 0.5);
  if (!y_axis.label.empty())  // rotated a quarter turn, reading bottom to top
    draw_text(cr, y_axis.label, 0.3 * L.margin_left, 0.5 * (top + bottom), 0.5, 0.5, -std::numbers::pi / 2);

  std::vector<const Series*> entries;
  for (const Series& s : series_)
    if (!s.label.empty()) entries.push_back(&s);
  if (legend && !entries.empty()) {
    cairo_set_font_size(cr, L.font_size);
    const double row = 1.5 * L.font_size, sample = 30.0, pad = 8.0;
    double text_w = 0.0;
    for (const Series* s : entries) {
      cairo_text_extents_t e;
      cairo_text_extents(cr, s->label.c_str(), &e);
      text_w = std::max(text_w, e.x_advance);
    }
    const double box_w = pad + sample + pad + text_w + pad, box_h = pad + row * static_cast<double>(entries.size()) + pad;
    const bool at_right = legend_corner == LegendCorner::TopRight || legend_corner == LegendCorner::BottomRight;
    const bool at_top = legend_corner == LegendCorner::TopRight || legend_corner == LegendCorner::TopLeft;
    const double bx = at_right ? right - 10.0 - box_w : left + 10.0;
    const double by = at_top ? top + 10.0 : bottom - 10.0 - box_h;
    set_color(cr, Rgb{255, 255, 255});
    cairo_rectangle(cr, bx, by, box_w, box_h);
    cairo_fill_preserve(cr);
    set_color(cr, Rgb{160, 160, 160});
    cairo_set_line_width(cr, 1.0);
    cairo_stroke(cr);
    for (std::size_t k = 0; k < entries.size(); ++k) {
      const Series& s = *entries[k];
      const double cy = by + pad + row * (k + 0.5);
      set_color(cr, s.color);
      if (s.line) {
        apply_line_style(cr, s);
        cairo_move_to(cr, bx + pad, cy);
        cairo_line_to(cr, bx + pad + sample, cy);
        cairo_stroke(cr);
      }
      draw_marker(cr, s.marker, bx + pad + 0.5 * sample, cy, s.marker_size);
      set_color(cr, Rgb{0, 0, 0});
      draw_text(cr, s.label, bx + pad + sample + pad, cy, 0.0, 0.5);
    }
  }
  write_surface(surface.get(), path);
}

std::vector<OverlayRect> overlays_for(std::span<const MixingBox> boxes, Rgb color) {
  std::vector<OverlayRect> out;
  for (const MixingBox& b : boxes) out.push_back(OverlayRect{b.x_min, b.x_max, b.z_min, b.z_max, color, 2.0});
  return out;
}

void render_silo_png(const std::string& path, std::span<const Vec3> position, std::span<const double> radius,
                     std::span<const int> color, std::span<const std::uint8_t> frozen, const SiloRenderDef& def) {
  const std::size_t n = position.size();
  if (radius.size() != n || color.size() != n || (!frozen.empty() && frozen.size() != n))
    throw InputError(fmt::format(
        "render_silo_png: {} positions, {} radii, {} colours, {} frozen flags: all must match (frozen may be empty)",
        n, radius.size(), color.size(), frozen.size()));
  if (def.width_px < 1 || def.width_px > 20000)
    throw InputError(fmt::format("render_silo_png: width_px = {}: must be in 1..20000", def.width_px));
  if (def.band_colors.empty()) throw InputError("render_silo_png: band_colors is empty; give at least one colour");
  for (std::size_t j = 0; j < n; ++j)
    if (!position[j].allFinite() || !std::isfinite(radius[j]) || !(radius[j] > 0.0))
      throw InputError(fmt::format("render_silo_png: grain {} at ({}, {}, {}) radius {}: need finite values, r > 0",
                                   j, position[j].x(), position[j].y(), position[j].z(), radius[j]));
  std::array<double, 4> v{};
  if (def.view) {
    v = *def.view;
  } else {
    if (n == 0) throw InputError("render_silo_png: no grains to draw and no view given");
    if (!(def.margin >= 0.0) || !std::isfinite(def.margin))
      throw InputError(fmt::format("render_silo_png: margin = {}: must be a finite size >= 0 d", def.margin));
    v = {std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity(),
         std::numeric_limits<double>::infinity(), -std::numeric_limits<double>::infinity()};
    for (std::size_t j = 0; j < n; ++j) {
      v[0] = std::min(v[0], position[j].x() - radius[j]);
      v[1] = std::max(v[1], position[j].x() + radius[j]);
      v[2] = std::min(v[2], position[j].z() - radius[j]);
      v[3] = std::max(v[3], position[j].z() + radius[j]);
    }
    v[0] -= def.margin;
    v[1] += def.margin;
    v[2] -= def.margin;
    v[3] += def.margin;
  }
  if (!std::all_of(v.begin(), v.end(), [](double a) { return std::isfinite(a); }) || !(v[0] < v[1]) ||
      !(v[2] < v[3]))
    throw InputError(fmt::format("render_silo_png: view x [{}, {}], z [{}, {}]: need finite ranges with min < max",
                                 v[0], v[1], v[2], v[3]));
  const double scale = def.width_px / (v[1] - v[0]);
  const double height_exact = (v[3] - v[2]) * scale;
  if (height_exact > 20000.0)
    throw InputError(fmt::format("render_silo_png: the view is {} px tall at width {} px; at most 20000",
                                 height_exact, def.width_px));
  const int height_px = std::max(1, static_cast<int>(std::ceil(height_exact - 1e-9)));

  Surface surface = make_surface(def.width_px, height_px);
  Context ctx(cairo_create(surface.get()));
  cairo_t* cr = ctx.get();
  set_color(cr, def.background);
  cairo_paint(cr);

  std::vector<std::size_t> order(n);
  std::iota(order.begin(), order.end(), std::size_t{0});
  // Far to near: the largest y first, so the nearest grain ends on top; ties keep input order.
  std::stable_sort(order.begin(), order.end(),
                   [&](std::size_t a, std::size_t b) { return position[a].y() > position[b].y(); });
  cairo_set_line_width(cr, 0.75);
  for (std::size_t j : order) {
    const double cx = (position[j].x() - v[0]) * scale, cy = (v[3] - position[j].z()) * scale;
    const double r = radius[j] * scale;
    if (cx + r < 0 || cx - r > def.width_px || cy + r < 0 || cy - r > height_px) continue;
    const bool is_frozen = !frozen.empty() && frozen[j] != 0;
    const int c = color[j];
    const Rgb fill = is_frozen ? def.frozen_color
                     : c < 0   ? def.uncoloured_color
                               : def.band_colors[static_cast<std::size_t>(c) % def.band_colors.size()];
    cairo_new_sub_path(cr);
    cairo_arc(cr, cx, cy, r, 0.0, 2.0 * std::numbers::pi);
    set_color(cr, fill);
    if (r >= 2.0) {
      cairo_fill_preserve(cr);
      set_color(cr, def.outline_color);
      cairo_stroke(cr);
    } else {
      cairo_fill(cr);
    }
  }
  for (const OverlayRect& o : def.overlays) {
    set_color(cr, o.color);
    cairo_set_line_width(cr, o.line_width);
    const double x0 = (o.x_min - v[0]) * scale, x1 = (o.x_max - v[0]) * scale;
    const double y0 = (v[3] - o.z_max) * scale, y1 = (v[3] - o.z_min) * scale;
    cairo_rectangle(cr, x0, y0, x1 - x0, y1 - y0);
    cairo_stroke(cr);
  }
  write_surface(surface.get(), path);
}

void render_silo_png(const std::string& path, const dem::Snapshot& snap, const SiloRenderDef& def) {
  const std::size_t n = snap.size();
  if (snap.position.size() != n || snap.radius.size() != n || snap.type.size() != n)
    throw InputError(fmt::format("render_silo_png: snapshot columns differ in length (id {}, position {}, radius {}, "
                                 "type {})",
                                 n, snap.position.size(), snap.radius.size(), snap.type.size()));
  std::vector<std::uint8_t> frozen(n);
  for (std::size_t j = 0; j < n; ++j) frozen[j] = snap.is_frozen(j) ? 1 : 0;
  if (snap.has_color && snap.color.size() != n)
    throw InputError(fmt::format("render_silo_png: snapshot has {} grains but {} colours", n, snap.color.size()));
  const std::vector<int> color = snap.has_color ? snap.color : std::vector<int>(n, -1);
  render_silo_png(path, snap.position, snap.radius, color, frozen, def);
}

Rgb sequential_color(double u) {
  // viridis at u = 0, 1/8, ..., 1 (matplotlib's table, rounded to 8 bits).
  static constexpr std::array<Rgb, 9> stops = {Rgb{68, 1, 84},    Rgb{71, 44, 122},  Rgb{59, 81, 139},
                                               Rgb{44, 113, 142}, Rgb{33, 144, 141}, Rgb{39, 173, 129},
                                               Rgb{92, 200, 99},  Rgb{170, 220, 50}, Rgb{253, 231, 37}};
  if (!std::isfinite(u)) u = 0.0;
  u = std::clamp(u, 0.0, 1.0) * (stops.size() - 1);
  const std::size_t k = std::min<std::size_t>(static_cast<std::size_t>(u), stops.size() - 2);
  const double w = u - static_cast<double>(k);
  const auto mix = [&](std::uint8_t a, std::uint8_t b) {
    return static_cast<std::uint8_t>(std::lround(a + w * (static_cast<double>(b) - a)));
  };
  return Rgb{mix(stops[k].r, stops[k + 1].r), mix(stops[k].g, stops[k + 1].g), mix(stops[k].b, stops[k + 1].b)};
}

void write_field_png(const std::string& path, const FieldMap& m) {
  if (m.nx <= 0 || m.nz <= 0)
    throw InputError(fmt::format("plot: field map of {} x {} cells: need at least one", m.nx, m.nz));
  if (m.value.size() != static_cast<std::size_t>(m.nx) * m.nz)
    throw InputError(fmt::format("plot: field map has {} values for {} x {} cells", m.value.size(), m.nx, m.nz));
  if (!(m.value_hi > m.value_lo) || !std::isfinite(m.value_lo) || !std::isfinite(m.value_hi))
    throw InputError(fmt::format("plot: field map scale [{}, {}]: need finite ends, lo < hi", m.value_lo, m.value_hi));
  if (!(m.cell > 0.0) || m.scale_px <= 0)
    throw InputError(fmt::format("plot: field map cell = {} d at {} px/d: both must be > 0", m.cell, m.scale_px));
  const int c = std::max(1, static_cast<int>(std::lround(m.cell * m.scale_px)));
  const int L = kFieldMapMarginLeft, T = kFieldMapMarginTop, area_w = m.nx * c, area_h = m.nz * c;
  const int bar_gap = 20, bar_w = 18, bar_labels = 70, bottom = 50;
  const int width = L + area_w + bar_gap + bar_w + bar_labels, height = T + area_h + bottom;
  Surface surface = make_surface(width, height);
  Context ctx(cairo_create(surface.get()));
  cairo_t* cr = ctx.get();
  set_color(cr, Rgb{255, 255, 255});
  cairo_paint(cr);
  cairo_select_font_face(cr, "sans-serif", CAIRO_FONT_SLANT_NORMAL, CAIRO_FONT_WEIGHT_NORMAL);
  cairo_set_font_size(cr, 13.0);
  const auto u_of = [&](double v) { return (v - m.value_lo) / (m.value_hi - m.value_lo); };
  for (int iz = 0; iz < m.nz; ++iz)
    for (int ix = 0; ix < m.nx; ++ix) {
      const double v = m.value[static_cast<std::size_t>(iz) * m.nx + ix];
      set_color(cr, std::isfinite(v) ? sequential_color(u_of(v)) : m.empty);
      cairo_rectangle(cr, L + ix * c, T + (m.nz - 1 - iz) * c, c, c);
      cairo_fill(cr);
    }
  // Frame and axes in d.
  set_color(cr, Rgb{0, 0, 0});
  cairo_set_line_width(cr, 1.0);
  cairo_rectangle(cr, L - 0.5, T - 0.5, area_w + 1, area_h + 1);
  cairo_stroke(cr);
  const double x_hi = m.x_lo + m.nx * m.cell, z_hi = m.z_lo + m.nz * m.cell;
  for (const Tick& t : axis_ticks(m.x_lo, x_hi, false, 8)) {
    const double px = L + (t.value - m.x_lo) / m.cell * c;
    cairo_move_to(cr, px, T + area_h);
    cairo_line_to(cr, px, T + area_h + 5);
    cairo_stroke(cr);
    draw_text(cr, t.label, px, T + area_h + 8, 0.5, 0.0);
  }
  for (const Tick& t : axis_ticks(m.z_lo, z_hi, false, std::max(3, m.nz * c / 60))) {
    const double py = T + area_h - (t.value - m.z_lo) / m.cell * c;
    cairo_move_to(cr, L - 5, py);
    cairo_line_to(cr, L, py);
    cairo_stroke(cr);
    draw_text(cr, t.label, L - 8, py, 1.0, 0.5);
  }
  draw_text(cr, "x [d]", L + area_w / 2.0, T + area_h + 28, 0.5, 0.0);
  draw_text(cr, "z [d]", 14, T + area_h / 2.0, 0.5, 0.5, -std::numbers::pi / 2);
  cairo_set_font_size(cr, 15.0);
  draw_text(cr, m.title, L, T / 2.0, 0.0, 0.5);
  cairo_set_font_size(cr, 13.0);
  // The colour bar: value_lo at the bottom, value_hi at the top.
  const int bx = L + area_w + bar_gap;
  for (int j = 0; j < area_h; ++j) {
    set_color(cr, sequential_color(1.0 - (j + 0.5) / area_h));
    cairo_rectangle(cr, bx, T + j, bar_w, 1);
    cairo_fill(cr);
  }
  set_color(cr, Rgb{0, 0, 0});
  cairo_rectangle(cr, bx - 0.5, T - 0.5, bar_w + 1, area_h + 1);
  cairo_stroke(cr);
  for (const Tick& t : axis_ticks(m.value_lo, m.value_hi, false, 6)) {
    const double py = T + area_h * (1.0 - u_of(t.value));
    cairo_move_to(cr, bx + bar_w, py);
    cairo_line_to(cr, bx + bar_w + 4, py);
    cairo_stroke(cr);
    draw_text(cr, t.label, bx + bar_w + 7, py, 0.0, 0.5);
  }
  draw_text(cr, m.value_label, bx + bar_w + 52, T + area_h / 2.0, 0.5, 0.5, -std::numbers::pi / 2);
  write_surface(surface.get(), path);
}

}  // namespace jamix::study
