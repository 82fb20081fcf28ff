#include "jamix/study/run/record_file.hpp"

#include <fmt/format.h>

#include <filesystem>

#include "jamix/dem/errors.hpp"

namespace jamix::study {

void RecordFile::create(const std::string& path, const std::string& header) {
  path_ = path;
  out_.open(path, std::ios::out | std::ios::trunc);
  if (!out_) throw InputError(fmt::format("cannot write '{}'", path));
  out_ << header;
}

void RecordFile::reopen(const std::string& path, std::uint64_t size) {
  path_ = path;
  if (!std::filesystem::exists(path))
    throw InputError(fmt::format("cannot resume: '{}' is missing (it was there at the checkpoint)", path));
  if (std::filesystem::file_size(path) < size)
    throw InputError(fmt::format("cannot resume: '{}' is shorter than at the checkpoint ({} < {} bytes)", path,
                                 std::filesystem::file_size(path), size));
  std::filesystem::resize_file(path, size);
  out_.open(path, std::ios::out | std::ios::app);
  if (!out_) throw InputError(fmt::format("cannot append to '{}'", path));
}

std::uint64_t RecordFile::flush() {
  out_.flush();
  if (!out_) throw InputError(fmt::format("writing '{}' failed (disk full?)", path_));
  return std::filesystem::file_size(path_);
}

}  // namespace jamix::study
