#pragma once
// Errors shared by every jamix module.
#include <stdexcept>
#include <string>

namespace jamix {

/// Bad input from a user: a scene key, a command-line value, a parameter
/// struct field. The message names the key, the value and what is allowed,
/// so the CLI can print it as is and exit with status 2.
class InputError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// A checkpoint this build cannot continue: another format version, or a
/// scene that differs from the one it was made with. Still bad input (the
/// CLI exits with status 2), but a batch driver may choose to start the run
/// again, which it must not do for any other InputError.
class CheckpointIncompatible : public InputError {
 public:
  using InputError::InputError;
};

/// The simulation reached a state it cannot continue from (NaN, a blow-up):
/// the message names the step, the grain and the likely cause.
class SimulationError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

}  // namespace jamix
