#pragma once
// An append-only text output (efflux.csv, events.jsonl, mixing.csv, ...) that
// cooperates with checkpoints: flush() returns the byte size that a
// checkpoint records, and reopening with that size truncates whatever was
// written after the checkpoint, so a resumed run neither loses nor repeats rows.

#include <cstdint>
#include <fstream>
#include <string>

namespace jamix::study {

class RecordFile {
 public:
  RecordFile() = default;
  /// Creates (truncates) the file and writes `header` (may be empty).
  void create(const std::string& path, const std::string& header);
  /// Reopens an existing file for appending after cutting it to `size` bytes.
  void reopen(const std::string& path, std::uint64_t size);

  void write(const std::string& line) { out_ << line; }
  /// Flushes to the OS and returns the file size in bytes.
  std::uint64_t flush();
  bool is_open() const { return out_.is_open(); }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  std::ofstream out_;
};

}  // namespace jamix::study
