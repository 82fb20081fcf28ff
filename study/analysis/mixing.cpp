#include "jamix/study/analysis/mixing.hpp"

#include <fmt/format.h>

#include <cmath>
#include <utility>

#include "jamix/dem/errors.hpp"

namespace jamix::study {

namespace {

void check_orifices(int orifices) {
  if (orifices < 2)
    throw InputError(fmt::format(
        "mixing: silo.orifices = {}: the mixing index M = (1 - <phi>) / (1 - 1/n_o) needs at least 2 orifices",
        orifices));
}

void check_grains(std::span<const Vec3> position, std::span<const int> color, std::span<const std::uint8_t> mobile) {
  if (color.size() != position.size())
    throw InputError(fmt::format("mixing: {} positions but {} colours; one colour per grain is needed",
                                 position.size(), color.size()));
  if (!mobile.empty() && mobile.size() != position.size())
    throw InputError(fmt::format("mixing: {} positions but a mobile mask of {} entries (empty = all mobile)",
                                 position.size(), mobile.size()));
}

std::vector<std::uint8_t> mobile_mask(const dem::Snapshot& snap) {
  if (!snap.has_color)
    throw InputError("mixing: the snapshot has no `color` column; the mixing meter needs each grain's band");
  if (snap.type.size() != snap.size() || snap.position.size() != snap.size() || snap.color.size() != snap.size())
    throw InputError(fmt::format("mixing: snapshot columns differ in length (id {}, type {}, position {}, color {})",
                                 snap.size(), snap.type.size(), snap.position.size(), snap.color.size()));
  std::vector<std::uint8_t> mobile(snap.size());
  for (std::size_t j = 0; j < snap.size(); ++j) mobile[j] = snap.is_frozen(j) ? 0 : 1;
  return mobile;
}

}  // namespace

void MixingMeterDef::validate() const {
  if (heights.empty()) throw InputError("mixing.heights = []: give at least one box height (paper: 4 d)");
  for (std::size_t h = 0; h < heights.size(); ++h)
    if (!std::isfinite(heights[h]) || !(heights[h] > 0.0))
      throw InputError(fmt::format("mixing.heights[{}] = {}: a box centre must be a finite height > 0 d above the "
                                   "floor",
                                   h, heights[h]));
  if (!std::isfinite(box_height) || !(box_height > 0.0))
    throw InputError(fmt::format("mixing.box_height = {}: must be a finite size > 0 d (paper: 4)", box_height));
  if (!std::isfinite(box_width) || !(box_width > 0.0))
    throw InputError(fmt::format("mixing.box_width = {}: must be a finite size > 0 d (paper: 18)", box_width));
}

std::vector<MixingBox> mixing_boxes(const MixingMeterDef& def, const dem::SiloGeometry& geometry) {
  def.validate();
  check_orifices(geometry.orifices);
  std::vector<MixingBox> boxes;
  for (double z : def.heights)
    for (int k = 1; k <= geometry.orifices; ++k) {
      const double x = geometry.orifice_center(k);
      boxes.push_back(MixingBox{k, z, x - 0.5 * def.box_width, x + 0.5 * def.box_width, z - 0.5 * def.box_height,
                                z + 0.5 * def.box_height});
    }
  return boxes;
}

double mixing_index(double mean_phi, int orifices) {
  check_orifices(orifices);
  return (1.0 - mean_phi) / (1.0 - 1.0 / orifices);
}

MixingMeter::MixingMeter(MixingMeterDef def, const dem::SiloGeometry& geometry, std::span<const Vec3> position,
                         std::span<const int> color, std::span<const std::uint8_t> mobile)
    : def_(std::move(def)), orifices_(geometry.orifices), boxes_(mixing_boxes(def_, geometry)) {
  check_grains(position, color, mobile);
  initial_ = count(position, color, mobile);
  for (std::size_t h = 0; h < initial_.size(); ++h)
    for (int i = 0; i < orifices_; ++i)
      if (initial_[h][static_cast<std::size_t>(i)] == 0) {
        const MixingBox& b = boxes_[h * static_cast<std::size_t>(orifices_) + static_cast<std::size_t>(i)];
        throw InputError(fmt::format(
            "mixing: the box over orifice {} at z = {} d (x in [{}, {}), z in [{}, {})) holds no mobile grain of its "
            "own colour {} at the start, so phi = N(t)/N(0) is undefined; lower the box or check the colouring",
            b.orifice, b.height, b.x_min, b.x_max, b.z_min, b.z_max, i));
      }
}

MixingMeter::MixingMeter(MixingMeterDef def, const dem::SiloGeometry& geometry, const dem::Snapshot& initial)
    : MixingMeter(std::move(def), geometry, initial.position, initial.color, mobile_mask(initial)) {}

std::vector<std::vector<int>> MixingMeter::count(std::span<const Vec3> position, std::span<const int> color,
                                                 std::span<const std::uint8_t> mobile) const {
  const std::size_t n_o = static_cast<std::size_t>(orifices_);
  std::vector<std::vector<int>> n(def_.heights.size(), std::vector<int>(n_o, 0));
  for (std::size_t j = 0; j < position.size(); ++j) {
    if (!mobile.empty() && mobile[j] == 0) continue;
    const int c = color[j];
    if (c < 0 || c >= orifices_) continue;
    // A grain can only count in the boxes of its own colour: box c at each height.
    for (std::size_t h = 0; h < n.size(); ++h)
      if (boxes_[h * n_o + static_cast<std::size_t>(c)].contains(position[j])) ++n[h][static_cast<std::size_t>(c)];
  }
  return n;
}

MixingMeasurement MixingMeter::measure_detail(std::span<const Vec3> position, std::span<const int> color,
                                              std::span<const std::uint8_t> mobile) const {
  check_grains(position, color, mobile);
  MixingMeasurement m;
  m.count = count(position, color, mobile);
  for (std::size_t h = 0; h < m.count.size(); ++h) {
    std::vector<double> phi(m.count[h].size());
    double sum = 0.0;
    for (std::size_t i = 0; i < phi.size(); ++i) {
      phi[i] = static_cast<double>(m.count[h][i]) / initial_[h][i];
      sum += phi[i];
    }
    m.M.push_back(mixing_index(sum / static_cast<double>(phi.size()), orifices_));
    m.phi.push_back(std::move(phi));
  }
  return m;
}

MixingMeasurement MixingMeter::measure_detail(const dem::Snapshot& snap) const {
  const auto mobile = mobile_mask(snap);
  return measure_detail(snap.position, snap.color, mobile);
}

std::vector<double> MixingMeter::measure(std::span<const Vec3> position, std::span<const int> color,
                                         std::span<const std::uint8_t> mobile) const {
  return measure_detail(position, color, mobile).M;
}

std::vector<double> MixingMeter::measure(const dem::Snapshot& snap) const { return measure_detail(snap).M; }

}  // namespace jamix::study
