#pragma once
// The `jamix lyapunov --samples FILE.csv` command, as a plain function the CLI calls.
#include <iosfwd>
#include <string>

namespace jamix::mapping {

/// Reads samples (columns x,x_next, optional state) from `samples_csv`,
/// estimates the Lyapunov exponent with lyapunov_from_samples (one map per
/// state) and prints one JSON object to `out` with keys: lambda, stderr,
/// stderr_sampling, stderr_fit, samples (terms averaged), samples_read,
/// skipped, method, bandwidth (a number for one state, else one per state in
/// the order of `states`), states [{state, samples, frequency, bandwidth,
/// mean_log_slope, jumps}], orbit_links, transitions (when the samples are
/// orbits), halves [first, second], valid, warnings. Returns 0 when lambda is
/// valid, 1 otherwise (the JSON says why). InputError propagates.
int lyapunov_command(const std::string& samples_csv, std::ostream& out);

}  // namespace jamix::mapping
