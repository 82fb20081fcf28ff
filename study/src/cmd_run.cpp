#include <ostream>

#include "jamix/study/commands.hpp"
#include "jamix/study/run.hpp"
#include "jamix/study/scene.hpp"

namespace jamix::study {

int run_command(const RunOptions& options, std::ostream& log) {
  const Scene scene = options.scene.empty() ? quickstart_scene() : read_scene_file(options.scene);
  RunConfig config;
  config.out = options.out;
  config.resume = options.resume;
  config.threads = options.threads;
  config.fill_cache = options.fill_cache;
  config.quiet = options.quiet;
  return run_scene(scene, config, log);
}

}  // namespace jamix::study
