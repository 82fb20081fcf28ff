#pragma once
// Per-orifice jam state machine: pure logic fed by time, exits (efflux),
// valve switches and blocked-check results. It never touches the engine.
//
// States: flowing, jammed, valve_closed. A valve-closed orifice is never
// counted as jammed.
//   flowing -> jammed      at a check at time t when (1) no grain has left through
//                          the orifice for at least jam_time, (2) the check says an
//                          arch blocks it (arch_detection.hpp) and (3) the mean
//                          kinetic energy per grain in its window is at most
//                          settled_kinetic_energy. The jam is dated back to the
//                          last exit before it (or the start / valve opening when
//                          nothing left since): that is when the flow stopped.
//   jammed -> flowing      at the next exit through it (unjam at that exit's time).
//   any -> valve_closed    at valve_close; valve_closed -> flowing at valve_open
//                          (the quiet clock restarts at the opening).
//
// Why these thresholds (defaults of JamDetectorDef):
//   jam_time = 5 tau. While an orifice flows, grains leave every ~0.3 to 1 tau
//   (D = 2..3 d); a free grain falls through a window 3 d deep in sqrt(2*3) ~ 2.5 tau,
//   and grains still below a fresh arch are gone by then. 5 tau without an exit is
//   thus a clear stop, yet short next to the jams that matter (neighbour-driven
//   unjamming takes tens of tau). The arch test and the energy test, not the timer
//   alone, rule out false jams during slow intermittent flow. Jams shorter than
//   jam_time are not seen: recorded durations are truncated at jam_time.
//   settled_kinetic_energy = 1e-3 m g d per grain, i.e. a speed ~0.045 d/tau (over
//   20 tau to move one diameter), while a grain leaving the orifice has KE ~ g D ~ 2
//   m g d: three orders of magnitude apart, so grains still rattling onto the arch,
//   or one rolling near the gap, keep the orifice "flowing", and the slow creep that
//   flowing neighbours impose on a jammed region does not.
//
// Emitted events (events.hpp), with keys beyond t, event, orifice:
//   jam:         detected_at [tau], avalanche (grains through this orifice since the
//                previous jam, unjam or valve opening; the start counts as an opening),
//                avalanche_start ("start" | "unjam" | "valve_open"), blocked, arch (ids),
//                arch_size, span, height, max_angle_deg, kinetic_energy.
//   unjam:       jam_t (the jam's time), duration [tau] = t - jam_t, flowing_others
//                (other orifices with at least one exit during the jam), others_exits
//                ({"j": grains through orifice j during the jam}).
//   valve_close: was_jammed; when it was, jam_t and jam_duration (a duration cut short:
//                statistics treat it as right-censored).
//   valve_open:  (nothing more).
#include <functional>
#include <vector>

#include "jamix/arches/arch_detection.hpp"
#include "jamix/arches/events.hpp"

namespace jamix::arches {

struct JamDetectorDef {
  double jam_time = 5.0;                 ///< [tau] least quiet time before a jam can be declared
  double settled_kinetic_energy = 1e-3;  ///< [m g d] highest mean KE per window grain of a jammed orifice

  /// Throws InputError naming the field, its value and the allowed range.
  void validate() const;
};

enum class OrificeState { Flowing, Jammed, ValveClosed };
const char* to_string(OrificeState state);

/// What a blocked-check reports for one orifice at one time.
struct BlockCheck {
  OrificeArch arch;              ///< arch.blocked decides; arch metrics go into the jam event
  double kinetic_energy = 0.0;   ///< [m g d] mean KE per grain in the orifice window
};

class JamMonitor {
 public:
  /// `orifices` >= 1; validates def. All orifices start flowing (open) at t_start.
  JamMonitor(int orifices, const JamDetectorDef& def, double t_start = 0.0);

  /// A grain left through orifice k at time t. Times must not decrease.
  void on_efflux(double t, int orifice);
  /// The valve of orifice k opened (open = true) or closed at time t.
  void on_valve(double t, int orifice, bool open);

  /// Flowing orifices whose quiet time at t is at least jam_time: the ones worth a
  /// blocked check now.
  std::vector<int> jam_candidates(double t) const;
  /// Feeds one check result for orifice k at time t (ignored unless k is a candidate).
  /// Returns true when it declared a jam.
  bool on_check(double t, int orifice, const BlockCheck& check);
  /// Checks every candidate through `check(k)`; returns the orifices that jammed.
  std::vector<int> advance(double t, const std::function<BlockCheck(int)>& check);

  /// Events emitted since the last call, in detection order.
  std::vector<Event> take_events();

  OrificeState state(int orifice) const;
  int orifices() const { return static_cast<int>(orifice_.size()); }
  /// [tau] time of the last exit through k (or of the start / last valve opening).
  double last_exit(int orifice) const;

  /// Everything the monitor remembers, for checkpoints; restore() takes it back
  /// (same number of orifices). Pending events are not saved: take them first.
  nlohmann::json save() const;
  void restore(const nlohmann::json& state);

 private:
  struct Orifice {
    OrificeState state = OrificeState::Flowing;
    double quiet_since = 0.0;       ///< [tau] last exit, start or valve opening
    double jam_t = 0.0;             ///< [tau] time of the current jam
    long avalanche = 0;             ///< grains since the avalanche began
    const char* avalanche_start = "start";
    std::vector<double> exits;      ///< [tau] every exit time (to count exits of others during a jam)
  };
  Orifice& at(int orifice, const char* caller);
  const Orifice& at(int orifice, const char* caller) const;
  void advance_clock(double t, const char* caller);
  long exits_between(const Orifice& o, double from, double to) const;  ///< exits with from < t <= to

  JamDetectorDef def_;
  double now_;
  std::vector<Orifice> orifice_;
  std::vector<Event> pending_;
};

}  // namespace jamix::arches
