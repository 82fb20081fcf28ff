#include "jamix/study/run/stop_request.hpp"

#include <csignal>
#include <ctime>

namespace jamix::study {

namespace {

volatile std::sig_atomic_t g_stop_signal = 0;
volatile std::sig_atomic_t g_first_signal_s = 0;  // [s] CLOCK_MONOTONIC of the first request

std::sig_atomic_t monotonic_seconds() {
  timespec now{};
  clock_gettime(CLOCK_MONOTONIC, &now);  // async-signal-safe
  return static_cast<std::sig_atomic_t>(now.tv_sec);
}

// Only async-signal-safe calls here. A second signal within a second of the
// first is the same request delivered twice (`timeout` signals the child and
// then its own process group; Ctrl-C reaches every process of the group):
// only a later one kills.
extern "C" void on_stop_signal(int signal) {
  if (g_stop_signal == 0) {
    g_stop_signal = signal;
    g_first_signal_s = monotonic_seconds();
    return;
  }
  if (monotonic_seconds() - g_first_signal_s < 2) return;
  std::signal(signal, SIG_DFL);
  std::raise(signal);
}

}  // namespace

void install_stop_on_signal() {
  std::signal(SIGINT, on_stop_signal);
  std::signal(SIGTERM, on_stop_signal);
}

int stop_requested() { return g_stop_signal; }

}  // namespace jamix::study
