// Breaks the CLI rule: CLI11 outside cli.
#include <CLI/CLI.hpp>
#include "jamix/study/run/scene.hpp"
