#include "jamix/dem/silo_geometry.hpp"

#include <fmt/format.h>

#include "jamix/dem/errors.hpp"

namespace jamix::dem {

const char* band_layout_name(BandLayout b) { return b == BandLayout::Centered ? "centered" : "contiguous"; }

std::optional<BandLayout> band_layout_from_name(std::string_view name) {
  for (BandLayout b : {BandLayout::Contiguous, BandLayout::Centered})
    if (name == band_layout_name(b)) return b;
  return std::nullopt;
}

const char* band_layout_names() { return "\"contiguous\" or \"centered\""; }

double SiloGeometry::uncolored_strip() const {
  if (band_layout != BandLayout::Centered) return 0.0;
  const double strip = edge - 0.5 * spacing;
  return strip >= kMinUncoloredStrip ? strip : 0.0;
}

void SiloGeometry::validate(double largest_diameter) const {
  if (orifices < 1)
    throw InputError(fmt::format("silo.orifices = {}: need at least 1 orifice", orifices));
  if (!(orifice_width > largest_diameter))
    throw InputError(fmt::format(
        "silo.orifice_width = {} d: an orifice must be wider than the largest grain ({} d), or nothing flows",
        orifice_width, largest_diameter));
  if (orifices > 1 && !(spacing > orifice_width + largest_diameter))
    throw InputError(fmt::format(
        "silo.spacing = {} d: neighbouring orifices of width {} d overlap or leave no floor grain between them; "
        "need spacing > orifice_width + largest diameter = {} d",
        spacing, orifice_width, orifice_width + largest_diameter));
  if (!(edge >= 0.5 * orifice_width + largest_diameter))
    throw InputError(fmt::format(
        "silo.edge = {} d: the extreme orifices (width {} d) reach the side wall; need edge >= orifice_width/2 + "
        "largest diameter = {} d",
        edge, orifice_width, 0.5 * orifice_width + largest_diameter));
  if (thickness != 0.0 && !(thickness >= largest_diameter))
    throw InputError(fmt::format(
        "silo.thickness = {} d: must be 0 (2D disks) or at least the largest grain diameter ({} d)", thickness,
        largest_diameter));
}

}  // namespace jamix::dem
