#pragma once
// The silo at run time: a World with the orifice geometry, exit detection,
// the feed (single-pass, multipass, none) and valves. It publishes events to
// observers and knows nothing about arches, colours' meaning or maps.
//
// Each Silo::step() is World::step() followed by the silo stages:
//   stage_exits   grains whose centre fell `exit_depth` below the floor top
//                 leave through the nearest orifice (efflux event)
//   stage_feed    single-pass: a new grain of the leaver's colour at the free
//                 surface of that colour's band; multipass: the same grain
//                 back at the free surface at its exit x; none: gone
// Valves (controllers' only handle on the engine): close_orifice(k) freezes
// the grains in a valve region just above orifice k; open_orifice(k) releases them.

#include <cstdint>
#include <random>
#include <string>
#include <vector>

#include "jamix/dem/silo_builder.hpp"
#include "jamix/dem/world.hpp"

namespace jamix::dem {

enum class FeedMode { SinglePass, Multipass, None };

/// How multipass puts a leaver back: on the free surface at its exit x (the
/// paper), or by falling back in from the top of the domain with the velocity
/// it had, as LAMMPS's periodic z boundary does (so the two engines can be
/// compared on the same feed; see lammps_export.hpp).
enum class Reinsert { Surface, Fall };

/// Scene spelling of a feed mode: "single-pass", "multipass", "none".
const char* feed_mode_name(FeedMode f);

/// Single pass: which band a leaver's replacement goes on, and so its colour
/// (band k has colour k). The paper keeps "the height of each column of
/// (colored) particles ... constant by inserting new particles of same
/// color at the free surface", and adds "the free surface remains nearly
/// flat", which reads three ways:
/// - Leaver: a grain of the leaver's colour on its colour's band (every
///   colour's count is kept);
/// - Orifice: a grain on the band above the orifice it left by, in that
///   band's colour (every column is refilled where it is drained);
/// - Lowest: a grain on the band (or, band_layout = "centered", the
///   uncoloured strip) whose free surface is lowest, in its colour (every
///   column's height is kept, so the surface stays flat). The surface of a
///   column is the mean resting height of the new grain at four evenly
///   spaced x across it (resting_height).
enum class FeedColor { Leaver, Orifice, Lowest };

/// Scene spelling: "leaver", "orifice", "lowest".
const char* feed_color_name(FeedColor f);

struct ValveDef {
  double width = 0.0;   ///< [d] width of the frozen region centred over the orifice's gap; 0 = its clear gap plus the largest grain diameter, so no grain overhangs the throat unfrozen (paper: 3 d over a 3 d orifice); see valve_width()
  double height = 5.0;  ///< [d] height of the frozen region above the floor top (paper: 5 d)
};

struct SiloRunDef {
  FeedMode feed = FeedMode::SinglePass;  ///< how leavers are replaced
  FeedColor feed_color = FeedColor::Leaver;  ///< single pass: which band (and colour) a replacement gets
  ValveDef valve{};                      ///< region frozen by a closed valve
  double exit_depth = 2.0;               ///< [d] a grain whose centre is this far below the floor top has left
  Reinsert reinsert = Reinsert::Surface; ///< multipass only
  double fall_zone = 3.0;                ///< [d] reinsert = fall: the bottom of the periodic domain is this far below the exit depth
  double insert_clearance = 0.05;        ///< [d] gap left above the pile when a grain is (re)inserted
  /// [d] a (re)inserted grain settles into the lowest resting spot within
  /// this distance of its x (9 spots tried); 0 puts it exactly at x. Without
  /// it, multipass grains leaving one orifice at ~8 per tau are stacked on
  /// each other's tops and stand as towers over the orifice.
  double settle_search = 1.0;
  double max_overlap = 0.25;             ///< [-] blow-up guard: largest overlap allowed, as a fraction of r_i + r_j
  int exit_check_every = 10;             ///< [steps] how often exits are looked for

  void validate() const;
};

/// [d] Width of the region a closed valve freezes over orifice k (centred on
/// its gap): valve.width, or by default the clear gap plus the largest grain.
double valve_width(const SiloBuildDef& build, const SiloRunDef& run, int k);

/// [d] The periodic height used by reinsert = fall and by the exported LAMMPS
/// deck: from -(exit_depth + fall_zone) up to 3 d above the top wall grain.
double recirculation_period(const SiloBuildDef& build, const SiloRunDef& run);

/// The World definition for a silo run: silo_world_def of the builder, plus a
/// periodic z (from -(exit_depth + fall_zone), one recirculation_period high)
/// for multipass with reinsert = fall. The caller sets contact, dt and skin.
WorldDef silo_world_def(const SiloBuildDef& build, const SiloRunDef& run);

/// A grain left through an orifice.
struct EffluxEvent {
  double t;            ///< [tau]
  std::int64_t id;     ///< grain id
  int orifice;         ///< counted from 1
  int color;           ///< colour band (0-based), -1 for none
  double x_exit;       ///< [d] x when it was found below the floor
};

/// A grain was put at the free surface (a new grain in single-pass, the same
/// grain again in multipass).
struct InsertEvent {
  double t;          ///< [tau]
  std::int64_t id;   ///< grain id
  int color;         ///< colour band
  Vec3 position;     ///< [d] where it was placed
  bool reinserted;   ///< true in multipass: same grain, next pass
};

struct ValveEvent {
  double t;      ///< [tau]
  int orifice;   ///< counted from 1
  bool open;     ///< true: opened; false: closed
  int grains;    ///< grains frozen (closing) or released (opening)
  /// Closing only: ids of the free grains already below the floor top in
  /// this orifice's throat. They are under the frozen region and may still
  /// leave; no other grain can while the valve stays closed.
  std::vector<std::int64_t> below;
};

/// Observers read events; they must not change the silo.
class SiloObserver {
 public:
  virtual ~SiloObserver() = default;
  virtual void on_efflux(const EffluxEvent&) {}
  virtual void on_insert(const InsertEvent&) {}
  virtual void on_valve(const ValveEvent&) {}
};

/// [d] Height at which a grain of radius r centred at (x, y) rests on the
/// pile of `world` without overlapping any grain, plus run.insert_clearance;
/// *supported (when given) says whether a grain or wall of the pile lies
/// under it. A mobile grain below the floor top (leaving) or with no force
/// but its weight (in flight) is not the pile: the grain is lifted clear of
/// it instead. With count_flying, grains in flight count as the pile too.
double resting_height(const World& world, const SiloRunDef& run, double x, double y, double r,
                      std::int64_t skip_slot, bool* supported = nullptr, bool count_flying = false);

/// [d] Where dem::Silo puts a (re)inserted grain `slot`: x clamped to
/// [lo + r, hi - r], then the lowest of nine spots within run.settle_search
/// of it (x itself first) that rests on the pile, at its resting height; if
/// none does, on the grains in flight. A pure function of the world's state,
/// so that other engines' decks can be checked against it (export-lammps's
/// reinsert.py).
Vec3 surface_spot(const World& world, const SiloRunDef& run, std::uint32_t slot, double x, double y, double lo,
                  double hi);

class Silo {
 public:
  /// Takes a World that build_silo filled (plugs still in) and the layout.
  Silo(World world, const SiloBuildDef& build, const SiloRunDef& run, SiloLayout layout, std::uint64_t seed);

  /// Removes the plug grains: the orifices open and discharge starts.
  void remove_plugs();
  bool plugged() const { return !layout_.plug_ids.empty(); }
  const std::vector<std::int64_t>& plug_ids() const { return layout_.plug_ids; }

  void step();
  void run(std::uint64_t steps);

  // Valve API.
  void close_orifice(int k);
  void open_orifice(int k);
  bool is_closed(int k) const { return closed_.at(k - 1); }

  void subscribe(SiloObserver* o) { observers_.push_back(o); }
  void unsubscribe_all() { observers_.clear(); }

  const World& world() const { return world_; }
  World& mutable_world() { return world_; }
  const SiloBuildDef& build_def() const { return build_; }
  const SiloRunDef& run_def() const { return run_; }
  const SiloGeometry& geometry() const { return build_.geometry; }
  /// Orifice (1-based) nearest to x.
  int orifice_at(double x) const;
  /// Total grains that have left, per orifice (index k-1).
  const std::vector<std::uint64_t>& exits() const { return exits_; }
  /// [s] Wall time spent in World::run by run() since this Silo was made: the
  /// bare stepping, as the benchmark times it. The rest of run() is the exit
  /// stage. Not checkpointed (a caller sums the differences over its pieces).
  double stepping_seconds() const { return stepping_s_; }

  /// Throws SimulationError naming the step, the grain, its position and the
  /// likely cause when a position or velocity is not finite or two grains
  /// overlap by more than max_overlap of their radii sum.
  void check_health() const;

  // Checkpoint support: everything beyond the World that the next step reads.
  struct State {
    std::vector<std::uint8_t> closed;                    ///< per orifice
    std::vector<std::vector<std::int64_t>> valve_grains; ///< ids frozen by each closed valve
    std::vector<std::uint64_t> exits;                    ///< per orifice
    std::string rng;                                     ///< std::mt19937_64 state, text
    std::int64_t next_id;
    std::uint64_t plugs;                                 ///< plug grains still in place
    std::vector<std::int64_t> below;                     ///< reinsert = fall: counted leavers not yet wrapped
  };
  State save_state() const;
  void restore_state(const State& s);

 private:
  void stage_exits();
  void stage_exits_periodic();
  /// Puts the grain at rest at surface_spot(x, y, lo, hi) and announces it.
  void insert_at_surface(std::uint32_t slot, double x, double y, double lo, double hi);
  /// A column of the single-pass feed: its colour (a band, or -1 for an uncoloured strip) and x-range.
  struct FeedColumn {
    int color;
    BandSpan span;
  };
  /// feed_color = lowest: the column whose surface is lowest for the grain in `slot`.
  FeedColumn lowest_column(std::uint32_t slot) const;

  World world_;
  SiloBuildDef build_;
  SiloRunDef run_;
  SiloLayout layout_;
  std::mt19937_64 rng_;
  std::vector<std::uint8_t> closed_;
  std::vector<std::vector<std::int64_t>> valve_grains_;
  std::vector<std::uint64_t> exits_;
  std::vector<std::int64_t> below_;  // reinsert = fall: leavers already counted, still below the floor
  std::vector<SiloObserver*> observers_;
  double stepping_s_ = 0.0;  // [s] see stepping_seconds()
};

}  // namespace jamix::dem
