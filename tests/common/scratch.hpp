#pragma once
// Where tests write files. Nothing a test writes may outlive the test run,
// or a later run (another commit, another build) could read it back: a fill
// cached by an older engine once made CI pass on one machine and fail on a
// fresh one. Under CTest every test process gets JAMIX_TEST_SCRATCH, a folder
// in the build tree that the `scratch` fixture empties before the run and
// removes after it (tests/CMakeLists.txt). A test binary run by hand gets a
// folder of its own process under the system temporary folder instead,
// removed when the process exits.

#include <unistd.h>

#include <cstdlib>
#include <filesystem>
#include <string>

namespace jamix::test {

namespace detail {
struct HandRunRoot {
  std::filesystem::path path;
  HandRunRoot() : path(std::filesystem::temp_directory_path() / ("jamix_test_" + std::to_string(::getpid()))) {
    std::filesystem::remove_all(path);
  }
  ~HandRunRoot() {
    std::error_code ignored;
    std::filesystem::remove_all(path, ignored);
  }
};
}  // namespace detail

/// This test run's scratch root (shared by the run's test processes); it
/// exists once this returns.
inline std::filesystem::path scratch_root() {
  static const std::filesystem::path root = [] {
    std::filesystem::path p;
    if (const char* env = std::getenv("JAMIX_TEST_SCRATCH"); env && *env) {
      p = env;
    } else {
      static detail::HandRunRoot hand;
      p = hand.path;
    }
    std::filesystem::create_directories(p);
    return p;
  }();
  return root;
}

/// A fresh, empty folder for one test's files: <root>/<name>-<pid>, so two
/// test processes of one run never share it.
inline std::filesystem::path scratch_dir(const std::string& name) {
  const std::filesystem::path dir = scratch_root() / (name + "-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  std::filesystem::create_directories(dir);
  return dir;
}

/// A fill cache shared by the test processes of this run only (fills are
/// written atomically, so concurrent writers are safe).
inline std::string fill_cache_dir() { return (scratch_root() / "fills").string(); }

/// The seed of a test of a chaotic run: the test's own, or JAMIX_TEST_SEED
/// when set, so the suite can be rerun on other realizations
/// (`JAMIX_TEST_SEED=7 ctest ...`). Such a test must pass for any seed.
inline bool seed_overridden() {
  const char* env = std::getenv("JAMIX_TEST_SEED");
  return env && *env;
}
inline int chaotic_seed(int fallback) { return seed_overridden() ? std::atoi(std::getenv("JAMIX_TEST_SEED")) : fallback; }

}  // namespace jamix::test
