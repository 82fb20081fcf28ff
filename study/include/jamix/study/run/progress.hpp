#pragma once
// Progress of a long run: a one-line bar with the simulated time, the rate and
// the time left on a terminal; plain periodic lines when output is a file or
// pipe (CI logs, batch jobs).

#include <chrono>
#include <cstdio>
#include <string>

namespace jamix::study {

class Progress {
 public:
  /// `total` is in the caller's unit (e.g. tau of simulated time) and `unit`
  /// its name. `stream` defaults to stderr so stdout stays clean for JSON.
  Progress(std::string label, double total, std::string unit, std::FILE* stream = stderr);

  /// Reports `done` units of `total`; `extra` is appended (e.g. "KE/grain 3e-7").
  /// Cheap to call often: it prints at most every 0.2 s on a terminal and
  /// every `line_interval_s` otherwise.
  void update(double done, const std::string& extra = "");
  /// Prints the final line.
  void finish(const std::string& extra = "");

  double line_interval_s = 10.0;  ///< [s] between plain lines when not a terminal

 private:
  void print(double done, const std::string& extra, bool final);
  std::string label_, unit_;
  double total_;
  std::FILE* stream_;
  bool tty_;
  std::chrono::steady_clock::time_point start_, last_print_;
  double start_done_ = -1.0;
};

}  // namespace jamix::study
