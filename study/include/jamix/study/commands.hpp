#pragma once
// The `jamix` subcommands as plain functions, so tests call them without a
// shell. Each returns the process exit status; InputError propagates to main,
// which prints it and exits with status 2.
#include <iosfwd>
#include <string>

namespace jamix::study {

struct RunOptions {
  std::string scene;      ///< scene file; empty = the built-in default scene
  std::string out;        ///< output directory (created)
  int threads = 1;        ///< worker threads for the engine
  bool resume = false;    ///< continue from the last checkpoint in `out`
  std::string fill_cache; ///< folder of saved fills to reuse
  bool quiet = false;     ///< no progress lines
};

int run_command(const RunOptions& options, std::ostream& log);

}  // namespace jamix::study
