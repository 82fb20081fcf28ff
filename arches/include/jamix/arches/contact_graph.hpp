#pragma once
// Contact graph of the grains near one orifice (Boost.Graph adjacency_list).
//
// Window over orifice k (centre x_k, gap width D):
//   mobile grains (dump type 1) with centre x in [x_k - D/2 - h, x_k + D/2 + h]
//   (h = ArchDetectionDef::window_half_width) and centre z in
//   [-window_depth, window_height], any y;
//   support grains: frozen grains (dump type 2) with centre in the same x range
//   and centre z <= support_max_z (the floor, whose top is z = 0). A support
//   with x < x_k - D/2 is a LEFT support, one with x > x_k + D/2 a RIGHT support
//   (frozen grains inside the gap, if a dump has any, are left out). Taking the
//   supports from the dump's own frozen grains lets LAMMPS dumps work unchanged.
// Contact: two grains i, j touch when gap = |x_i - x_j| - (r_i + r_j) is below
//   contact_tolerance * (r_i + r_j). Real contacts have gap <= 0 (overlap F/k_n);
//   the tolerance only absorbs dump rounding. Frozen-frozen contacts are kept
//   (the 2D arch walk follows the floor).
// Periodic y (SiloGeometry::thickness > 0): every periodic image of j is tested
//   (not only the nearest one, so a thickness close to one diameter, where a
//   grain can touch two images of a neighbour or an image of itself, is exact);
//   each contact is one edge carrying its image shift n: the partner's image
//   sits at y + n * thickness. Parallel edges and self-loops can therefore occur.
#include <cstdint>
#include <vector>

#include <boost/graph/adjacency_list.hpp>

#include "jamix/dem/silo_geometry.hpp"
#include "jamix/dem/snapshot.hpp"

namespace jamix::arches {

/// How grains near an orifice are selected and when two of them touch.
struct ArchDetectionDef {
  double window_half_width = 3.0;   ///< [d] how far the window reaches beyond each orifice edge
  double window_height = 8.0;       ///< [d] highest mobile-grain centre z above the floor top (z = 0)
  double window_depth = 0.6;        ///< [d] lowest mobile-grain centre is at z = -window_depth (a grain in the
                                    ///<     gap mouth is kept; grains already falling out are not)
  double support_max_z = 0.0;       ///< [d] a frozen grain is a floor support when its centre z <= this
  double contact_tolerance = 0.01;  ///< [1] gap < tol * (r_i + r_j) is a contact; 0.01 d cannot let a
                                    ///<     0.85 d grain through, and is far above dump rounding

  /// Throws InputError naming the field, its value and the allowed range.
  void validate() const;
};

/// [d] The box of centres that makes the window over one orifice.
struct OrificeWindow {
  double center = 0.0;  ///< [d] x_k
  double gap_lo = 0.0;  ///< [d] x_k - D/2: left supports have x < gap_lo
  double gap_hi = 0.0;  ///< [d] x_k + D/2: right supports have x > gap_hi
  double x_lo = 0.0;    ///< [d] gap_lo - window_half_width
  double x_hi = 0.0;    ///< [d] gap_hi + window_half_width
  double z_lo = 0.0;    ///< [d] -window_depth (mobile grains)
  double z_hi = 0.0;    ///< [d] window_height (mobile grains)
};

/// Window over orifice k (1..geometry.orifices); throws InputError for a bad k.
OrificeWindow orifice_window(const dem::SiloGeometry& geometry, const ArchDetectionDef& def, int orifice);

/// What a vertex of the contact graph is.
enum class GrainRole : int { Mobile = 0, LeftSupport = 1, RightSupport = 2 };

struct ContactVertex {
  std::size_t index = 0;    ///< row in the Snapshot
  std::int64_t id = 0;      ///< grain id from the dump
  GrainRole role = GrainRole::Mobile;
  Vec3 position{0, 0, 0};   ///< [d] as in the dump (y not wrapped)
  double radius = 0.0;      ///< [d]
};

struct ContactEdge {
  std::size_t from = 0;     ///< vertex the shift is measured from
  int image_shift = 0;      ///< [periods] the other end's image is at y + image_shift * thickness
  double gap = 0.0;         ///< [d] surface gap, negative for an overlap
};

using ContactGraph =
    boost::adjacency_list<boost::vecS, boost::vecS, boost::undirectedS, ContactVertex, ContactEdge>;
using ContactGraphVertex = boost::graph_traits<ContactGraph>::vertex_descriptor;
using ContactGraphEdge = boost::graph_traits<ContactGraph>::edge_descriptor;

/// Image shift [periods] for walking edge e from vertex `at` to the other end.
inline int image_shift_from(const ContactGraph& g, ContactGraphEdge e, ContactGraphVertex at) {
  const ContactEdge& p = g[e];
  return p.from == at ? p.image_shift : -p.image_shift;
}

/// The grain at the far end of e, seen from `at` (source/target of an
/// undirected self-loop are the same vertex).
inline ContactGraphVertex other_end(const ContactGraph& g, ContactGraphEdge e, ContactGraphVertex at) {
  const auto s = boost::source(e, g), t = boost::target(e, g);
  return s == at ? t : s;
}

/// Builds the contact graph of the window over orifice k (1..geometry.orifices).
/// Validates def and k; throws InputError on a malformed snapshot (sizes that
/// disagree, NaN positions or radii, radius <= 0).
ContactGraph build_contact_graph(const dem::Snapshot& snap, const dem::SiloGeometry& geometry,
                                 const ArchDetectionDef& def, int orifice);

/// Checks the snapshot's arrays agree in size and hold finite numbers.
void validate_snapshot(const dem::Snapshot& snap);

}  // namespace jamix::arches
