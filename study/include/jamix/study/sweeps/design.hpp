#pragma once
// `jamix design`: the valve schedule that mixes a multipass silo best,
// searched on learned maps and checked in the DEM (docs/design.md).
//
//   jamix design SCENE.toml --closed 1,2,3,1+3 --phase-drop 2,4,8 --phases 2
//     --cycles 10 --objective M --out DIR [--verify-seeds 1:4]
//
// 1. Training: one short multipass DEM run per valve state of the family
//    (and all open, and the controlled baseline's two states), each held for
//    its whole discharge, in DIR/train/closed=<state>/ (finished runs are
//    reused, stopped ones resumed).
// 2. The schedule model from them (study/analysis/schedule_model.hpp,
//    mapping/schedule.hpp), and `bootstrap` resamples of it.
// 3. The search: every periodic schedule of the family (mapping::family_schedules),
//    ranked by the objective; the best `top` and the baselines (all open, the
//    paper's controlled protocol) with their predicted M per cycle and its
//    bootstrap error, and how often each of the top stays best over the resamples.
// 4. With verify seeds: the best verify_top schedules and the baselines (and, with
//    random_scene, the random mechanism on its own scene) run in the DEM, in
//    DIR/verify/<name>__seed=<s>/, for the same cycles; prediction beside
//    measurement.
// Writes DIR/design.json, design.csv (every schedule ranked), design.md,
// design_M.png (and design_verify.png with verification).
#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include "jamix/mapping/schedule.hpp"
#include "jamix/study/run/run.hpp"

namespace jamix::study {

/// Parses "open" or orifices joined by '+' ("1+3") into a state bitmask (bit
/// k-1 for orifice k). Throws InputError naming the text and what is allowed.
std::uint32_t parse_closed_state(const std::string& text, int orifices);

/// The schedule protocol's entries that play `schedule` (states as
/// bitmasks, phases by index into `states`) from drop 0 to `drop`:
/// at each phase boundary the orifices the new state opens, then those it
/// closes, as the TOML array a scene's protocol.schedule takes.
std::string schedule_protocol_toml(const std::vector<std::uint32_t>& states, const mapping::ValveSchedule& schedule,
                                   double drop);

struct DesignDef {
  std::string scene;             ///< a multipass scene
  std::vector<std::string> set;  ///< --set overrides, before everything design sets
  std::vector<std::string> closed{"open"};  ///< the family's states: "open", "2", "1+3"
  std::vector<double> phase_drops;          ///< [d] how long a phase may last
  int max_phases = 2;                       ///< [-] phases per period
  std::size_t max_schedules = 100000;       ///< [-] exhaustive up to this, random search beyond
  mapping::DesignObjective objective{};
  double train_cycles = 10.0;     ///< [-] each training run: this many column heights of drop after its warm-up
  double warmup_cycles = 1.0;     ///< [-] passes ending in the first this many pass drops are left out
  int cells = 40;                 ///< [-] kernel cells over the width
  int bootstrap = 30;             ///< [-] resamples of the model (0: no errors)
  int top = 5;                    ///< [-] schedules reported (and resampled)
  double controlled_T = 0.0;      ///< [d] the controlled baseline's period; 0: the scene's protocol.T, else 0.24 x fill height (the paper's 38.4 d at 160 d)
  std::vector<int> switch_orifices;  ///< the controlled baseline's two orifices; empty: the scene's if it has them, else 1 and the last
  std::vector<int> verify_seeds;  ///< DEM checks of the best schedules and the baselines; empty: none
  int verify_top = 1;             ///< [-] how many of the best schedules the DEM checks (1..top)
  std::string random_scene;       ///< with verify seeds: the random mechanism's own multipass scene, measured beside
  std::string out;                ///< design folder
  RunConfig run{};                ///< threads, fill cache, quiet

  void validate() const;
};

/// Returns 0; 4 when a run was stopped (everything so far is kept: run it again).
int design(const DesignDef& def, std::ostream& log);

}  // namespace jamix::study
