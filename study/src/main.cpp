// The jamix command. Subcommands are thin: parse options, call the function
// in jamix/study/commands.hpp, turn InputError into a message and status 2.
#include <CLI/CLI.hpp>
#include <fmt/format.h>

#include <iostream>

#include "jamix/dem/errors.hpp"
#include "jamix/study/commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"jamix: jamming and mixing of granular matter in silos with several exit orifices"};
  app.require_subcommand(1);
  app.set_version_flag("--version", "jamix 0.1.0");

  jamix::study::RunOptions run;
  CLI::App* run_cmd = app.add_subcommand("run", "Run a scene (default: the built-in quickstart scene)");
  run_cmd->add_option("scene", run.scene, "Scene file (TOML)");
  run_cmd->add_option("--out", run.out, "Output directory")->required();
  run_cmd->add_option("--threads", run.threads, "Worker threads")->check(CLI::Range(1, 256));
  run_cmd->add_flag("--resume", run.resume, "Continue from the last checkpoint in --out");
  run_cmd->add_option("--fill-cache", run.fill_cache, "Folder of saved fills: reuse a matching one, save new ones");
  run_cmd->add_flag("--quiet", run.quiet, "No progress lines");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e);
  }
  try {
    if (*run_cmd) return jamix::study::run_command(run, std::cerr);
  } catch (const jamix::InputError& e) {
    std::cerr << "jamix: error: " << e.what() << "\n";
    return 2;
  } catch (const jamix::SimulationError& e) {
    std::cerr << "jamix: simulation stopped: " << e.what() << "\n";
    return 3;
  }
  return 0;
}
