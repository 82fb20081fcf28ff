#include <ostream>

#include "jamix/study/commands.hpp"
#include "jamix/study/fidelity.hpp"
#include "jamix/study/run.hpp"
#include "jamix/study/scene.hpp"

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
  return run_resolved(resolve_fidelity(scene, log), config, log);
}

}  // namespace jamix::study
