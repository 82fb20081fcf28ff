#pragma once
// A LAMMPS run of an exported deck (lammps_export.hpp) back into an ordinary
// jamix run folder. Nothing is measured a second way: the deck's exits,
// pours and valve actions become the silo's events (dem::EffluxEvent,
// InsertEvent, ValveEvent) fed to run's Recorder, which writes efflux.csv,
// passes.csv and events.jsonl as a jamix run does; the frames go through
// arches' detector and JamMonitor (jams, unjams) and through the mixing
// meter (mixing.csv) at the scene's intervals; the flow rates are
// flow_summary's (analysis/flow.hpp).

#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include "jamix/dem/snapshot.hpp"
#include "jamix/study/run/scene.hpp"

namespace jamix::study {

/// Every frame of a LAMMPS text dump (one file may hold many, as write_dump
/// ... modify append yes writes them), each read by dem::read_lammps_dump.
/// The deck's colour column, i_color (a custom property), is read as jamix's
/// `color`. With need_color, a dump without either column is refused, naming
/// the file and the column.
std::vector<dem::Snapshot> read_lammps_frames(const std::string& path, bool need_color);

/// What ingest_lammps found, beyond the files it wrote.
struct LammpsIngestReport {
  long frames = 0;       ///< frames read (frames/)
  long exits = 0;        ///< leavers (exits.dump) = efflux.csv rows
  long inserts = 0;      ///< poured grains (inserts.dump)
  long feed_missing = 0; ///< leavers not replaced by the end, the last check's (in flight) not counted
  long owed_at_end = 0;  ///< what the deck says its pours still owed at the end (protocol.csv); = feed_missing
  long reinserts = 0;            ///< multipass, surface: poured grains linked to their leavers
  double reinsert_dx_max = 0.0;  ///< [d] multipass, surface: largest |x_entry - x_exit| of a grain put back
  double reinsert_dx_mean = 0.0; ///< [d] and its mean
  long long steps = 0;   ///< last step of the run (protocol.csv)
  double time = 0.0;     ///< [tau]
  double drop = 0.0;     ///< [d] mean drop at the end
};

/// Reads DECK_DIR (jamix_deck.json, protocol.csv, valves.csv, exits.dump,
/// inserts.dump, frames/) and writes OUT_DIR/summary.json ("source":
/// "lammps"), efflux.csv, events.jsonl, mixing.csv (observe.mixing) and
/// passes.csv (multipass, observe.passes). `scene` is the exported scene:
/// its silo must be the deck's (else InputError naming the key).
LammpsIngestReport ingest_lammps(const Scene& scene, const std::string& deck_dir, const std::string& out_dir,
                                 std::ostream& log);

/// The older export's efflux dump (frames of the grains below the floor, a
/// grain new in a frame has just left) into DIR/efflux.csv and summary.json.
/// `colors` is its colors.csv (may be empty). Kept for decks written before
/// ingest_lammps; `jamix lammps-efflux DECK_DIR` runs ingest_lammps instead.
void import_lammps_efflux(const Scene& scene, const std::string& efflux_dump, const std::string& colors_csv,
                          const std::string& out_dir, std::ostream& log);

}  // namespace jamix::study
