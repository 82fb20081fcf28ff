#include "jamix/study/run/progress.hpp"

#include <fmt/format.h>
#include <unistd.h>

#include <algorithm>

namespace jamix::study {

Progress::Progress(std::string label, double total, std::string unit, std::FILE* stream)
    : label_(std::move(label)), unit_(std::move(unit)), total_(total), stream_(stream),
      tty_(isatty(fileno(stream)) != 0), start_(std::chrono::steady_clock::now()), last_print_(start_) {}

namespace {
std::string clock_text(double seconds) {
  if (!(seconds >= 0.0) || seconds > 1e7) return "--:--";
  const long s = static_cast<long>(seconds + 0.5);
  if (s >= 3600) return fmt::format("{}:{:02}:{:02}", s / 3600, (s / 60) % 60, s % 60);
  return fmt::format("{:02}:{:02}", s / 60, s % 60);
}
}  // namespace

void Progress::update(double done, const std::string& extra) {
  if (start_done_ < 0.0) start_done_ = done;  // a resumed run measures its own rate
  const auto now = std::chrono::steady_clock::now();
  const double since = std::chrono::duration<double>(now - last_print_).count();
  if (since < (tty_ ? 0.2 : line_interval_s)) return;
  last_print_ = now;
  print(done, extra, false);
}

void Progress::finish(const std::string& extra) { print(total_, extra, true); }

void Progress::print(double done, const std::string& extra, bool final) {
  const double elapsed = std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const double fraction = total_ > 0.0 ? std::clamp(done / total_, 0.0, 1.0) : 1.0;
  const double progressed = done - std::max(0.0, start_done_);
  const double rate = elapsed > 0.0 ? progressed / elapsed : 0.0;
  const double left = rate > 0.0 ? (total_ - done) / rate : -1.0;
  // Without a unit only the fraction is meaningful (e.g. a log-scale settling measure).
  const std::string amount = unit_.empty() ? std::string()
                                           : fmt::format(" {:.4g}/{:.4g} {} | {:.3g} {}/s |", done, total_, unit_, rate, unit_);
  std::string line;
  if (tty_) {
    constexpr int kWidth = 28;
    const int filled = static_cast<int>(fraction * kWidth);
    line = fmt::format("\r{} [{}{}] {:5.1f}%{} left {} {}", label_, std::string(filled, '#'),
                       std::string(kWidth - filled, '.'), 100.0 * fraction, amount, clock_text(left), extra);
    line += "\x1b[K";  // clear the rest of the line
    if (final) line += "\n";
  } else {
    line = fmt::format("{}: {:5.1f}%{} elapsed {} left {} {}\n", label_, 100.0 * fraction, amount,
                       clock_text(elapsed), final ? "00:00" : clock_text(left), extra);
  }
  std::fputs(line.c_str(), stream_);
  std::fflush(stream_);
}

}  // namespace jamix::study
