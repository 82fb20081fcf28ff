#pragma once
// Jamming statistics over one or many runs (`jamix jamstats`).
//
// Input per run directory: events.jsonl (events.hpp) and efflux.csv (header
// with at least the columns t and orifice; jamix writes t,id,orifice,color,x_exit).
// Optional summary.json keys used when present: "t_start", "t_end" [tau] and
// "orifices" (or the length of the "flow_rate" array). Otherwise the run spans
// from its first to its last recorded time (an event's detected_at included)
// and has as many orifices as the highest one named.
//
// Timeline: every orifice starts flowing (valve_closed when its first event is
// a valve_open) and changes state at each event, in time order: jam
// (flowing -> jammed), unjam (jammed -> flowing), valve_close (-> valve_closed),
// valve_open (valve_closed -> flowing). An event that does not fit the state is
// an InputError naming the run, the event and the state.
//
// Avalanche: the grains (efflux rows) through orifice k in one flowing period
// [begin, end], both ends included (the exit that unjams is the first grain,
// the last exit before the jam is the last). Complete when the period ends in a
// jam; a period cut by a valve closing or the end of the run is censored and
// kept out of the size statistics.
// Jam duration: unjam time - jam time; a jam ended by valve_close or by the end
// of the run is right-censored (Kaplan-Meier and the tail fit use it as such).
// Markov rates: for orifice k in state flowing (jammed) with m adjacent
// neighbours (k - 1, k + 1) flowing, rate = transitions to jammed (flowing)
// observed in that condition / time spent in it (Poisson MLE, Garwood 95 %
// interval). The same pooled over orifices, and conditioned on the number of
// all other orifices flowing, go to markov_rates.json.
//
// Warm-up: statistics begin at t_from = t_start + warmup. Events before it
// only set each orifice's state at t_from; from there on times, transitions
// and exits count. An avalanche running at t_from begins there with cause
// "warmup" and, its start unseen, is kept out of the size statistics (as a
// censored one); a jam running at t_from is kept out of the durations (its
// start is before the window) but its time and its unjam count in the rates.
//
// Outputs in out_dir: jamstats.json (summary), markov_rates.json,
// avalanches.csv, avalanche_histogram.csv, jam_durations.csv, jam_survival.csv,
// flowing_count.csv.
#include <cstdint>
#include <iosfwd>
#include <optional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "jamix/arches/events.hpp"
#include "jamix/arches/statistics.hpp"

namespace jamix::arches {

struct EffluxRecord {
  double t = 0.0;          ///< [tau]
  std::int64_t id = -1;    ///< -1 when the file has no id column
  int orifice = 1;         ///< counted from 1
  int color = -1;          ///< -1 when absent
  double x_exit = 0.0;     ///< [d] NaN when absent
};

/// Throws InputError "<source>:<line>: ..." for an empty file, a missing t or
/// orifice column, a row with the wrong number of fields, a non-number, NaN,
/// or an orifice < 1.
std::vector<EffluxRecord> read_efflux_csv(std::istream& in, const std::string& source = "efflux.csv");

struct RunRecord {
  std::string name;                   ///< label in the outputs (the directory)
  std::vector<Event> events;          ///< any order
  std::vector<EffluxRecord> efflux;   ///< any order
  int orifices = 0;                   ///< 0: the highest orifice named
  std::optional<double> t_start, t_end;  ///< [tau] default: first / last recorded time
  double warmup = 0.0;                ///< [tau] statistics begin at t_start + warmup (summary.json's scene.jamming.warmup)
};

/// Reads dir/events.jsonl, dir/efflux.csv and (optional) dir/summary.json.
RunRecord read_run_dir(const std::string& dir);

struct JamStatsDef {
  double duration_min = -1.0;    ///< [tau] start of the jam-duration tail fit; < 0: the shortest complete jam
  long avalanche_min = -1;       ///< [grains] start of the avalanche tail fit; < 0: the smallest complete avalanche
  long avalanche_bin_width = 0;  ///< [grains] histogram bin; 0: 1 up to 100 grains, else ceil(max / 50)
  double level = 0.95;           ///< confidence level of every interval
  double warmup = -1.0;          ///< [tau] statistics begin this long after each run's start; < 0: each run's own (RunRecord::warmup)

  /// Throws InputError naming the field, its value and the allowed range.
  void validate() const;
};

struct Avalanche {
  std::string run;
  int orifice = 1;
  double t_begin = 0.0, t_end = 0.0;  ///< [tau]
  long size = 0;                      ///< [grains]
  std::string begin_cause;            ///< "start" | "unjam" | "valve_open" | "warmup"
  std::string end_cause;              ///< "jam" | "valve_close" | "run_end"
  bool complete() const { return end_cause == "jam" && begin_cause != "warmup"; }
};

struct JamSpell {
  std::string run;
  int orifice = 1;
  double t_jam = 0.0;     ///< [tau]
  double duration = 0.0;  ///< [tau]
  std::string end_cause;  ///< "unjam" | "valve_close" | "run_end"
  bool censored() const { return end_cause != "unjam"; }
};

struct FlowCountStep {
  std::string run;
  double t = 0.0;     ///< [tau] from here on ...
  int flowing = 0;    ///< ... this many orifices flow
};

struct JamStatistics {
  std::vector<Avalanche> avalanches;
  std::vector<JamSpell> jams;
  std::vector<FlowCountStep> flowing_count;
  nlohmann::json summary;  ///< contents of jamstats.json
  nlohmann::json markov;   ///< contents of markov_rates.json
  struct HistogramBin {
    long size_lo = 0, size_hi = 0;  ///< [grains] inclusive
    long count = 0;
    double probability = 0.0;       ///< count / complete avalanches
  };
  std::vector<HistogramBin> avalanche_histogram;  ///< complete avalanches only
  std::vector<SurvivalPoint> jam_survival;        ///< Kaplan-Meier over all jams (censored included)
};

/// The analysis of in-memory runs (no files touched).
JamStatistics analyze_runs(const std::vector<RunRecord>& runs, const JamStatsDef& def = {});

/// Writes the files listed above into out_dir (created if missing).
void write_jamstats(const JamStatistics& stats, const std::string& out_dir);

/// `jamix jamstats RUN_DIR... --out DIR`: reads the runs, writes the files, prints
/// jamstats.json to `out`; returns 0. Bad input throws InputError (CLI: exit 2).
int jamstats_command(const std::vector<std::string>& run_dirs, const std::string& out_dir, std::ostream& out);
int jamstats_command(const std::vector<std::string>& run_dirs, const std::string& out_dir, std::ostream& out,
                     const JamStatsDef& def);

}  // namespace jamix::arches
