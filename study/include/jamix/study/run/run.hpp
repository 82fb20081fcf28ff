#pragma once
// Running a scene: fill (or reuse a saved fill), open the orifices, discharge
// under the scene's protocol, and write what users look at:
//   summary.json   scene echo, grains, flow rate per orifice with its error,
//                  mean downward velocity, simulated and wall time, speed
//   efflux.csv     t,id,orifice,color,x_exit: one row per grain that left
//   events.jsonl   one JSON object per valve (and jam/unjam) event
//   mixing.csv     t,drop,M and M_z<h> per height (when mixing is observed)
//   passes.csv     multipass: one row per completed pass (with where the grain went under the surface)
//   surface.csv    multipass: the free surface's mean, range and rms slope every 0.5 tau
//   snapshots/     LAMMPS-style text dumps (OVITO, ParaView)
//   pictures/      PNG front views coloured by band, mixing boxes outlined
//   checkpoint.jck the state to resume from (--resume)
// The mean drop is the time integral of <-v_z>, the mean downward velocity of
// all non-wall grains inside the silo (z > 0), sampled every output.sample_every.

#include <iosfwd>
#include <string>

#include "jamix/dem/silo.hpp"
#include "jamix/study/run/scene.hpp"

namespace jamix::study {

struct RunConfig {
  std::string out;         ///< output directory
  bool resume = false;     ///< continue from out/checkpoint.jck
  bool overwrite = false;  ///< start afresh in an out folder that already holds a run (else refused)
  int threads = 1;         ///< engine threads
  std::string fill_cache;  ///< folder of saved fills keyed by Scene::fill_hash(); empty = none
  bool quiet = false;      ///< no progress lines
  long stop_after_samples = -1;  ///< tests: checkpoint and return 4 after this many discharge samples, as if killed
};

/// Returns 0 on success. Throws InputError for bad input, SimulationError for a blow-up.
int run_scene(const Scene& scene, const RunConfig& config, std::ostream& log);

/// The silo after the fill, plugs still in: from config.fill_cache when a
/// matching fill is saved there, else filled now (and saved there if set).
dem::Silo filled_silo(const Scene& scene, const RunConfig& config, std::ostream& log);

/// The silo as built from the scene, walls and grains in place but not yet
/// settled: what a saved state of the same scene is restored into
/// (dem::restore_world replaces every grain). bench_silo uses it to step a
/// cached flowing state without a fill, so that two engine builds (whose
/// fills are cached apart) step the very same state.
dem::Silo built_silo(const Scene& scene, const RunConfig& config, std::ostream& log);

}  // namespace jamix::study
