#include "jamix/study/run/folders.hpp"

#include <fcntl.h>
#include <fmt/format.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <system_error>

#include "jamix/dem/errors.hpp"

namespace jamix::study {

namespace {

namespace fs = std::filesystem;

const char* kind_of(fs::file_type t) {
  switch (t) {
    case fs::file_type::regular: return "a file";
    case fs::file_type::character:
    case fs::file_type::block: return "a device";
    case fs::file_type::fifo: return "a pipe";
    case fs::file_type::socket: return "a socket";
    default: return "something else";
  }
}

}  // namespace

void require_writable_folder(const std::string& dir, const std::string& option) {
  if (dir.empty()) throw InputError(fmt::format("{} needs a folder", option));
  std::error_code ec;
  const fs::file_status st = fs::status(dir, ec);
  if (fs::exists(st) && !fs::is_directory(st))
    throw InputError(fmt::format("{} {}: is {}, not a folder; give a folder (jamix makes it if missing)", option, dir,
                                 kind_of(st.type())));
  if (!fs::exists(st)) {
    // The nearest part of the path that exists must be a folder, or nothing can be made below it.
    for (fs::path p = fs::path(dir).parent_path(); !p.empty(); p = p.parent_path()) {
      const fs::file_status up = fs::status(p, ec);
      if (!fs::exists(up)) {
        if (p == p.parent_path()) break;
        continue;
      }
      if (!fs::is_directory(up))
        throw InputError(fmt::format("{} {}: {} is {}, so no folder can be made below it; give another folder", option,
                                     dir, p.string(), kind_of(up.type())));
      break;
    }
    fs::create_directories(dir, ec);
    if (ec) throw InputError(fmt::format("{} {}: cannot create this folder: {}", option, dir, ec.message()));
  }
  // Writing a file is the one test that holds on every file system (read-only mounts, ACLs, quotas).
  const std::string probe = (fs::path(dir) / fmt::format(".jamix-write-test-{}", ::getpid())).string();
  const int fd = ::open(probe.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0600);
  if (fd < 0)
    throw InputError(fmt::format("{} {}: cannot write in this folder ({}); give a folder you may write in", option,
                                 dir, std::strerror(errno)));
  ::close(fd);
  ::unlink(probe.c_str());
}

}  // namespace jamix::study
