#include <fmt/format.h>

#include <ostream>

#include "jamix/dem/errors.hpp"
#include "jamix/study/cli/commands.hpp"
#include "jamix/study/models/fidelity.hpp"
#include "jamix/study/run/run.hpp"
#include "jamix/study/run/scene.hpp"
#include "jamix/study/run/size_estimate.hpp"

namespace jamix::study {

int run_command(const RunOptions& options, std::ostream& log) {
  Scene scene = options.scene.empty() ? quickstart_scene() : read_scene_file(options.scene, options.set);
  if (options.scene.empty() && !options.set.empty())
    scene = parse_scene(quickstart_toml(), "built-in:quickstart", options.set);
  RunConfig config;
  config.out = options.out;
  config.resume = options.resume;
  config.overwrite = options.overwrite;
  config.threads = options.threads;
  config.fill_cache = options.fill_cache;
  config.quiet = options.quiet;
  const Scene resolved = resolve_fidelity(scene, log);
  // A discharge no machine finishes (drop = 1e12 ran until it was killed) is refused before the fill; the
  // estimate is the DEM's, so a kinematic run is not held to it.
  if (resolved.fidelity != "kinematic" && !options.allow_long &&
      estimated_cpu_seconds(resolved) > kLongestPlannedCpuSeconds)
    throw InputError(fmt::format("{}: {}: more than a year; shorten it, or give --allow-long to run it anyway",
                                 resolved.source, describe_planned_discharge(resolved)));
  return run_resolved(resolved, config, log);
}

}  // namespace jamix::study
