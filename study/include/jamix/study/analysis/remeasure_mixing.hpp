#pragma once
// M re-measured from a run's dumps, under the run's own colours or under the
// contiguous band layout: what `jamix remeasure-mixing` computes. An analyzer:
// it reads what a run wrote (snapshots/, mixing.csv) and the scene it ran.
//
// Colours do not act on the dynamics, so one trajectory can be read in both
// band layouts (silo.band_layout, dem/silo_geometry.hpp). A centred-band run
// leaves the strips between the outer bands and the walls uncoloured (-1);
// read as contiguous, every uncoloured mobile grain takes the colour of the
// outer band on its side of the silo's middle (band 0 at x below
// edge + (n_o - 1) w / 2, band n_o - 1 from there on), at its position in the
// dump. For the fill that is exactly the contiguous layout. Two things differ
// from a run made contiguous, and docs/reproduction.md says so where it uses
// this reading:
// - the feed (silo.feed_color = "leaver", the study's): a centred run puts an
//   uncoloured leaver's replacement into its wall strip, a contiguous run
//   anywhere in the outer band ("orifice" and "lowest" place them otherwise);
// - a strip grain that crossed the middle takes the other side's colour. The
//   strips drain through the outer orifices, so such a grain would have to
//   cross two boxes first; none was seen in the 160 d runs.
// The difference of the two readings on the same dumps is paired: the
// realization's own fluctuations cancel in it.
//
// The meter is the run's (analysis/mixing.hpp): the reference counts N_i(0)
// come from snapshots/silo_initial.dump read in the same layout, and each
// later dump gives one row. The mean drop of a row is read from the run's
// mixing.csv at the dump's time (linearly between its two neighbouring rows
// where no row has that time: the run writes a row at each snapshot when
// mixing.every divides output.snapshot_every). The first row is the initial
// dump's own (M = 0), as in the run's mixing.csv.
#include <iosfwd>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "jamix/dem/silo_geometry.hpp"
#include "jamix/dem/snapshot.hpp"
#include "jamix/study/analysis/mixing.hpp"
#include "jamix/study/analysis/mixing_curve.hpp"

namespace jamix::study {

/// The silo geometry and the mixing meter of a scene as Scene::to_json writes
/// it (summary.json's "scene", a checkpoint's meta "scene"). Throws InputError
/// naming `source` and the key when one is missing or of the wrong type.
struct SceneGeometry {
  dem::SiloGeometry silo;
  MixingMeterDef mixing;
};
SceneGeometry scene_geometry_from_json(const nlohmann::json& scene, const std::string& source);

/// Colour of each grain of `snap` when a run made in `as_run`'s band layout is
/// read in `layout`. The same layout: the dump's colours. Centred read as
/// contiguous: an uncoloured (-1) mobile grain takes band 0's colour below the
/// silo's middle in x and band n_o - 1's from it on; frozen grains keep theirs.
/// Throws InputError for a contiguous run read as centred (which grains were in
/// the strips is not in a dump) and for a snapshot without colours.
/// `command` begins the messages (the jamix command that asked).
std::vector<int> colours_in_layout(const dem::Snapshot& snap, const dem::SiloGeometry& as_run,
                                   dem::BandLayout layout, const std::string& command = "remeasure-mixing");

/// [tau] How close a dump's time and a mixing row's must be to be the same
/// instant: max(1e-6, 1e-7 |t|), since mixing.csv writes t to 8 significant digits.
double same_time_tolerance(double t);

/// [d] The mean drop at time `t` [tau] from a mixing curve's rows (t rising):
/// a row's drop at its own time (within same_time_tolerance), else linear
/// between the neighbouring rows. Throws InputError when `t` lies outside the
/// rows' times (by more than that tolerance).
double drop_at_time(const MixingCurve& curve, double t);

struct RemeasureMixingDef {
  dem::BandLayout layout = dem::BandLayout::Contiguous;  ///< the layout the run is read in
  std::vector<double> heights;  ///< [d] box centres; empty = the run's mixing.heights
};

/// One row per dump, in time order: the mixing.csv columns.
struct RemeasuredMixing {
  std::vector<double> heights;          ///< [d]
  std::vector<double> t;                ///< [tau] the dump's time
  std::vector<double> drop;             ///< [d] from the run's mixing.csv (drop_at_time)
  std::vector<std::vector<double>> M;   ///< [-] M[row][h]
  /// [-] fed_share[row][h]: of the mobile grains in the boxes at heights[h]
  /// (each grain once where boxes overlap), the share whose id is not in the
  /// initial dump: a single-pass feed's replacements take new ids, so this
  /// says when the initial fill has passed the boxes (0 in a multipass run,
  /// whose grains keep theirs).
  std::vector<std::vector<double>> fed_share;
  std::vector<std::string> left_out;    ///< dumps outside mixing.csv's times, with why
};

/// Reads `run_dir`/snapshots (silo_initial.dump, then every silo_t*.dump and
/// silo_final.dump, by time, one row per distinct time) and `run_dir`/mixing.csv.
/// `scene` is the run's scene JSON. Prints one line per dump to `progress`
/// when not null. A dump outside the rows' times, without a time or cut short
/// (its run still writing it) is left out and listed. Throws InputError for a
/// missing folder, initial dump or mixing.csv, a bad layout
/// (colours_in_layout), a box empty at the start, or no later dump measured.
RemeasuredMixing remeasure_mixing(const std::string& run_dir, const nlohmann::json& scene,
                                  const RemeasureMixingDef& def, std::ostream* progress = nullptr);

/// Writes `r` as a mixing.csv (t,drop,M,M_z<h>...; M is the first height's),
/// so that `jamix steady`, `jamix compare-mixing` and read_mixing_csv read it.
void write_remeasured_mixing_csv(const std::string& path, const RemeasuredMixing& r);

}  // namespace jamix::study
