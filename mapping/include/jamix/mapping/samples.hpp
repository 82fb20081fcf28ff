#pragma once
// Passes of grains through the silo and the (x, x_next) samples a per-cycle
// map is learned from.
//
// In a multipass silo a grain leaves through an orifice at x_exit and is put
// back at the free surface at the same x, so the exit x of one pass is the
// entry x of the next: the passes of one grain, in time order, are an orbit of
// the per-cycle map x -> x' on [0, L].
#include <cstdint>
#include <limits>
#include <iosfwd>
#include <span>
#include <string>
#include <vector>

namespace jamix::mapping {

/// One pass of one grain from the free surface to an orifice.
struct PassRecord {
  std::int64_t id = 0;      ///< stable grain id
  int color = 0;            ///< colour band at the fill (0-based, as in dumps)
  double x_entry = 0.0;     ///< [d] x where the grain entered at the free surface
  double x_exit = 0.0;      ///< [d] x where it left through an orifice
  double t_entry = 0.0;     ///< [tau] time of entry
  double t_exit = 0.0;      ///< [tau] time of exit
  /// Bit k-1 set when orifice k was closed by a valve at some time during the pass (passes.csv
  /// as a run writes it), or jammed (once study::pass_states_from_events has read the run's events).
  std::uint32_t state = 0;
  /// [d], [tau] Where and when the grain went under the surface layer
  /// (passes.csv's x_buried, t_buried: study's Recorder::observe_surface);
  /// NaN when it left first, or the file has no such columns.
  double x_buried = std::numeric_limits<double>::quiet_NaN();
  double t_buried = std::numeric_limits<double>::quiet_NaN();

  /// Throws InputError naming the field when a value is not finite or t_exit < t_entry.
  void validate() const;
};

/// One sample of a per-cycle map: a point x and where it went, x_next.
struct MapSample {
  double x = 0.0;           ///< [d] position before the cycle
  double x_next = 0.0;      ///< [d] position after the cycle
  std::uint32_t state = 0;  ///< jam/valve state of the cycle (PassRecord::state); 0 when unknown
};

/// Samples from passes, one per pass: (x_entry, x_exit, state), ordered by
/// grain id and then entry time, so each grain's passes form a chained orbit.
std::vector<MapSample> samples_from_passes(std::span<const PassRecord> passes);

/// Each grain's passes as indices into `passes`, in entry-time order; the
/// grains in increasing id.
std::vector<std::vector<std::size_t>> passes_by_grain(std::span<const PassRecord> passes);

/// Reads samples from CSV text: a header line naming the columns, then one
/// sample per line. Required columns `x` and `x_next`, optional `state` (a
/// non-negative integer); any order, other columns ignored; blank lines and
/// lines starting with '#' skipped. Throws InputError naming the source, the
/// line and the column for a missing column, a field that is not a finite
/// number, a wrong field count, or a file with no samples.
std::vector<MapSample> read_samples_csv(std::istream& in, const std::string& source_name = "samples");
/// Same, from a file; InputError when it cannot be opened.
std::vector<MapSample> read_samples_csv_file(const std::string& path);

/// True when `next` continues the orbit of `previous`: next.x equals
/// previous.x_next to 1e-12 relative (absolute below magnitude 1). Consecutive
/// state transitions are counted only along such links.
bool is_chained(const MapSample& previous, const MapSample& next);

/// Throws InputError when a sample is not finite or lies outside [lo, hi].
void check_samples_in_domain(std::span<const MapSample> samples, double lo, double hi);

}  // namespace jamix::mapping
