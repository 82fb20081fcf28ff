#pragma once
// Stopping a long run without loss: SIGINT (Ctrl-C) or SIGTERM (kill, a job
// scheduler's time limit) asks the run to stop. The run notices at its next
// fill check or discharge sample, writes a checkpoint and exits with status 4
// ("stopped, to be resumed"), so `--resume` continues from that moment, not
// from the last periodic checkpoint. A second signal one to two seconds or
// more after the first kills at once, for a run that must die now (one
// sooner is the same request delivered twice, as `timeout` and Ctrl-C can).

namespace jamix::study {

/// Installs the handler for SIGINT and SIGTERM (the commands that run
/// simulations call it; analysis commands keep the default).
void install_stop_on_signal();
/// The signal that asked to stop, or 0.
int stop_requested();

}  // namespace jamix::study
