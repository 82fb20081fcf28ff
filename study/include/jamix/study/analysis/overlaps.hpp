#pragma once
// Contact overlaps at the floor of a silo, from a snapshot: how far the
// soft grains of a run press into each other where the column's weight is
// largest, so that a softer stiffness can be judged by what it does to the
// packing (issue 19: k_n = 2e4 under a 160 d column should keep overlaps to
// about 0.5 % of d).
#include <string>
#include <vector>

#include "jamix/dem/snapshot.hpp"

namespace jamix::study {

struct OverlapStats {
  double layer = 0.0;        ///< [d] grains with a centre below this height above the floor (z = 0) were looked at
  std::size_t grains = 0;    ///< [-] grains in the layer (frozen floor and wall grains included)
  std::size_t contacts = 0;  ///< [-] overlapping pairs with a grain in the layer and a mobile grain (frozen pairs exert no force)
  double max = 0.0;          ///< [d] largest overlap r_i + r_j - |x_i - x_j|
  double mean = 0.0;         ///< [d] mean over the contacts
  double p99 = 0.0;          ///< [d] 99th percentile over the contacts
};

/// Every overlapping pair with a grain in the layer z < layer and at least
/// one mobile grain (a grain on the floor presses on the floor's frozen
/// grains; two frozen grains exert nothing on each other), with
/// the snapshot's periodic axes wrapped. Throws InputError for layer <= 0 or
/// a periodic axis shorter than two largest diameters.
OverlapStats floor_overlaps(const dem::Snapshot& snap, double layer = 2.0);

/// `jamix overlaps DUMP [--layer L]`: prints the statistics as JSON.
int overlaps_command(const std::string& dump, double layer, std::ostream& out);

}  // namespace jamix::study
