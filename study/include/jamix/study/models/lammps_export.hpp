#pragma once
// The same scene for LAMMPS (the engine the paper used, MPI-parallel): a data
// file of the filled silo and an input deck that runs the scene's protocol and
// feed in LAMMPS itself, with the same grains, walls, contact law, gravity,
// time step and skin. Its dumps come back as an ordinary run folder through
// ingest_lammps (lammps_ingest.hpp).
//
// The deck is a loop of `run K` chunks (K steps = the check interval,
// jamix's output.sample_every by default); after each chunk it does what
// jamix's run loop does at a sample, in jamix's order:
//   1. the grains poured at the last check get their colour (inserts.dump);
//   2. the mean drop grows by <-v_z> (grains above the floor) times the
//      interval, as study/run/run.cpp's sample() (a replacement still
//      falling from its pour onto the pile is left out of the mean);
//   3. the protocol (Controller, study/run/protocol.hpp): controlled switches
//      on floor(drop / T), schedule entries on their time or drop; a valve
//      closes by moving the free grains in its region into the frozen group
//      (`fix freeze`, which pair gran also reads as infinite mass) and opens
//      by moving them back (valves.csv);
//   4. exits (dem::Silo::stage_exits): grains whose centre is exit_depth
//      below the floor top have left (exits.dump);
//   5. the feed: single pass makes each leaver's replacement at rest on the
//      pile by jamix's rule (reinsert.py, below: a new grain of the leaver's
//      size in its column's colour, feed_color leaver, orifice or lowest) and
//      deletes the leavers, or, with surface_reinsert = pour, deletes them and
//      pours (`fix pour`, which never overlaps a grain) as many per colour on
//      the free surface of that colour's band (or the band over the orifice);
//      multipass with reinsert = "surface" puts each leaver itself back at rest
//      on the pile by jamix's rule (dem::Silo::insert_at_surface: the lowest of
//      nine spots within settle_search of its exit x, its own size), in a
//      Python function the deck runs (reinsert.py: LAMMPS's PYTHON package and
//      the `lammps` Python module), or, with surface_reinsert = pour, deletes it
//      and pours as many per (orifice, colour) on the surface above where they
//      left; reinsert = "fall" makes z periodic and leaves them to fall back
//      in from the top; none deletes them;
//   6. protocol.csv (step, drop, grains, period) and, every frame interval,
//      a frame of every grain (frames/silo.<step>.dump).
// README.txt in the deck lists what this cannot express and how it is
// approximated. Colour is the custom per-atom property i_color; types are
// 1 mobile, 2 wall, 3 + c a grain of colour c in the data file (type 1 once
// read), 3 + cell a grain just poured by a pour cell, and the highest type
// one poured that has not yet touched anything.

#include <iosfwd>
#include <string>

#include "jamix/dem/silo.hpp"
#include "jamix/study/run/scene.hpp"

namespace jamix::study {

/// The surface feed (single pass, and multipass with reinsert = "surface"): how the deck puts a
/// grain on the pile for each leaver.
enum class LammpsSurfaceReinsert {
  Rest,  ///< at rest on the pile by jamix's rule (reinsert.py; needs LAMMPS's PYTHON package): multipass the
         ///< leaver itself, single pass a new grain of its size in its column's colour
  Pour,  ///< deleted, and a grain of its colour and a random size poured (fix pour) above its band (single
         ///< pass) or where it left (multipass)
};
/// Option spelling: "rest", "pour".
const char* surface_reinsert_name(LammpsSurfaceReinsert r);

struct LammpsExportDef {
  double check_every = 0.0;  ///< [tau] the deck's check interval (protocol, exits, feed); 0 = output.sample_every
  double frame_every = 0.0;  ///< [tau] interval of the frames; 0 = the smallest of mixing.every and jamming.check_every that the scene observes (0.5 if neither)
  double pour_height = 2.0;  ///< [d] height of the slab above the free surface that a replacement is poured into
  bool open_orifices = true; ///< remove the fill's plugs (false: the silo is exported as it is)
  LammpsSurfaceReinsert surface_reinsert = LammpsSurfaceReinsert::Rest;  ///< the surface feed: how a grain joins the pile for each leaver
  /// A timing deck (bench/bench_silo): one plain `run` of the scene's
  /// duration, with no checks, protocol, feed or dumps (-var steps N overrides it).
  bool steps_only = false;

  /// Throws InputError naming the option, its value and what is allowed.
  void validate() const;
};

/// The deck's own parameters, which ingest_lammps reads back (DIR/jamix_deck.json).
struct LammpsDeckPlan {
  double dt = 0.0;           ///< [tau]
  long long check_steps = 0; ///< K
  long long frame_checks = 0;///< a frame every this many checks
  double period_z = 0.0;     ///< [d] reinsert = fall: the periodic height; 0 otherwise
};

/// Where the deck pours replacements (surface_reinsert = pour): single pass,
/// one cell per colour band (orifice 0); multipass with reinsert = "surface",
/// one per (orifice, colour). None with surface_reinsert = rest.
/// A grain poured by a cell has the cell's atom type until the next check.
struct LammpsPourCell {
  std::string name;  ///< its fix and region: pour_<b> or pour_<k>_<b>
  int color = 0;     ///< the colour its grains get
  int orifice = 0;   ///< multipass: the orifice whose leavers it puts back; 0 in single pass
  int type = 3;      ///< LAMMPS atom type of its grains until the next check
  int surface = 0;   ///< index of its free-surface estimate (c_surf[surface + 1])
};
std::vector<LammpsPourCell> lammps_pour_cells(const Scene& scene, const LammpsExportDef& def);
/// The atom type of a poured grain (its colour set) until it first touches something: it
/// is left out of the mean drop meanwhile. The highest type of the deck.
int lammps_falling_type(const Scene& scene, const LammpsExportDef& def);
/// surface_reinsert = rest with a surface feed (single pass, or multipass with reinsert = "surface"):
/// the deck places the grains itself (reinsert.py) instead of pouring.
bool lammps_reinserts_at_rest(const Scene& scene, const LammpsExportDef& def);

/// Writes DIR/silo.data, DIR/in.silo (and the files it includes), DIR/jamix_deck.json,
/// DIR/colors.csv (id,color) and DIR/README.txt. `silo` is the filled silo with its plugs in.
LammpsDeckPlan export_lammps(const Scene& scene, dem::Silo silo, const std::string& dir,
                             const LammpsExportDef& def = {});

/// The text of the deck's files, by name (in.silo and its includes), for a
/// scene and a plan; export_lammps writes them. Exposed for tests.
std::vector<std::pair<std::string, std::string>> lammps_deck_files(const Scene& scene, const LammpsDeckPlan& plan,
                                                                   const LammpsExportDef& def);

/// The plan export_lammps uses for `scene` and `def` (check and frame intervals in steps).
LammpsDeckPlan lammps_deck_plan(const Scene& scene, const LammpsExportDef& def);

}  // namespace jamix::study
