// DEM throughput on the standard silo, jamix against LAMMPS on the same scene,
// measured in one run with the two engines alternating (docs/performance.md).
//
//   build/bin/bench_silo [--steps 20000] [--repeats 3] [--warmup 10] [--threads 1,2]
//                        [--lammps lmp] [--mpi 2] [--skin 0.1,0.2] [--newton on,off] [--jamix-skin 0.1,0.2] [--no-lammps] [--2d]
//                        [--state-cache FILE] [--patch off,on] [--mpi-grid auto|x]
//
// The scene (scenes/validation_flow.toml unless --scene): five orifices,
// D = 3 d, w = 15 d, L = 105 d, thickness 3 d, ~7,850 grains + 630 wall grains,
// k_n = 2e5, dt = 1e-4, multipass feed. It is filled (or the fill is reused
// from --fill-cache), opened and run for --warmup tau so grains flow; that
// flowing state is what both engines step. Throughput counts every particle,
// wall grains included, as LAMMPS's "atom-steps" do. --state-cache keeps that
// flowing state in a checkpoint file and reuses it, so A/B runs of two builds
// (docs/performance.md) skip the warm-up and step the very same state.
#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <regex>
#include <sstream>
#include <string>
#include <vector>

#include "jamix/dem/checkpoint.hpp"
#include "jamix/dem/silo.hpp"
#include "jamix/study/models/lammps_export.hpp"
#include "jamix/study/run/run.hpp"
#include "jamix/study/run/scene.hpp"

namespace {

namespace fs = std::filesystem;

struct Options {
  std::string scene = JAMIX_SOURCE_DIR "/scenes/validation_flow.toml";
  std::string fill_cache = "/tmp/jamix-bench-fills";
  std::string out = "/tmp/jamix-bench";
  std::string lammps = "lmp";
  long steps = 20000;
  int repeats = 3;
  double warmup = 10.0;
  std::vector<int> threads{1};
  int mpi = 0;
  // LAMMPS's processor grid for the MPI runs: "auto" (its own choice, which splits the longest box side: z for a
  // tall silo, where the box's empty top leaves one rank almost no atoms) or "x" (`processors * 1 1`).
  std::string mpi_grid = "auto";
  std::vector<double> skins{};
  std::vector<std::string> newton{"on"};  // LAMMPS's newton setting(s) to try
  std::vector<double> jamix_skins{0.0};  // [d] jamix's skin(s), alternated within each repeat; 0: the scene's
  std::vector<bool> patch{false};        // World::set_patch_placements, each skin with each (alternated)
  bool run_lammps = true;
  bool two_d = false;
  std::string state_cache;  // checkpoint of the flowing state; empty = warm up every time
};

std::vector<double> parse_list(const std::string& s) {
  std::vector<double> v;
  std::stringstream in(s);
  for (std::string item; std::getline(in, item, ',');) v.push_back(std::stod(item));
  return v;
}

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) throw std::runtime_error("missing value after " + a);
      return argv[++i];
    };
    if (a == "--scene") o.scene = next();
    else if (a == "--fill-cache") o.fill_cache = next();
    else if (a == "--out") o.out = next();
    else if (a == "--lammps") o.lammps = next();
    else if (a == "--steps") o.steps = std::stol(next());
    else if (a == "--repeats") o.repeats = std::stoi(next());
    else if (a == "--warmup") o.warmup = std::stod(next());
    else if (a == "--threads") {
      o.threads.clear();
      for (double t : parse_list(next())) o.threads.push_back(static_cast<int>(t));
    } else if (a == "--mpi") o.mpi = std::stoi(next());
    else if (a == "--mpi-grid") {
      o.mpi_grid = next();
      if (o.mpi_grid != "auto" && o.mpi_grid != "x")
        throw std::runtime_error("--mpi-grid " + o.mpi_grid + ": give auto (LAMMPS's own processor grid) or x (split "
                                 "along x only: `processors * 1 1`)");
    }
    else if (a == "--skin") o.skins = parse_list(next());
    else if (a == "--newton") {
      o.newton.clear();
      std::stringstream in(next());
      for (std::string item; std::getline(in, item, ',');) {
        if (item != "on" && item != "off") throw std::runtime_error("--newton: '" + item + "' is not on or off");
        o.newton.push_back(item);
      }
    } else if (a == "--jamix-skin") {
      o.jamix_skins = parse_list(next());
      if (o.jamix_skins.empty()) throw std::runtime_error("--jamix-skin needs at least one skin [d]");
    } else if (a == "--patch") {
      o.patch.clear();
      std::stringstream list(next());
      for (std::string item; std::getline(list, item, ',');) {
        if (item != "on" && item != "off") throw std::runtime_error("--patch: '" + item + "' is not on or off");
        o.patch.push_back(item == "on");
      }
      if (o.patch.empty()) throw std::runtime_error("--patch needs on, off or both");
    }
    else if (a == "--no-lammps") o.run_lammps = false;
    else if (a == "--2d") o.two_d = true;
    else if (a == "--state-cache") o.state_cache = next();
    else throw std::runtime_error("unknown option " + a + " (see the comment at the top of bench/bench_silo.cpp)");
  }
  return o;
}

struct Stats {
  std::vector<double> v;
  double median() const {
    auto s = v;
    std::sort(s.begin(), s.end());
    return s.empty() ? 0.0 : s[s.size() / 2];
  }
  double min() const { return v.empty() ? 0.0 : *std::min_element(v.begin(), v.end()); }
  double max() const { return v.empty() ? 0.0 : *std::max_element(v.begin(), v.end()); }
  std::string text() const { return fmt::format("{:.3e} (min {:.3e}, max {:.3e}, n = {})", median(), min(), max(), v.size()); }
};

// [bytes per particle] after the first timed run of each thread count: the
// list's rebuild scratch, the old list kept for the history merge and the
// threads' spill lists have grown to their working size by then.
std::vector<std::pair<int, double>> memory_after_run;

// One jamix setting of an A/B: the skin (0: the scene's) and whether placements patch the list.
struct JamixSetting {
  double skin = 0.0;
  bool patch = false;
  bool operator==(const JamixSetting&) const = default;
};

double time_jamix(const jamix::dem::Silo& flowing, long steps, int threads, JamixSetting setting) {
  const double skin = setting.skin;
  jamix::dem::Silo silo = flowing;
  silo.mutable_world().set_threads(threads);
  silo.mutable_world().set_patch_placements(setting.patch);
  if (skin > 0.0) silo.mutable_world().set_skin(skin);
  const std::uint64_t builds0 = silo.world().neighbors().builds();
  std::uint64_t exits0 = 0;  // each exit re-inserts (or removes) a grain, and that forces a full list rebuild
  for (auto e : silo.exits()) exits0 += e;
  const auto t0 = std::chrono::steady_clock::now();
  silo.run(static_cast<std::uint64_t>(steps));
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  static std::vector<std::pair<int, JamixSetting>> told;  // (thread count, setting) whose first run was reported
  if (std::find(told.begin(), told.end(), std::pair{threads, setting}) == told.end()) {
    const std::uint64_t builds = silo.world().neighbors().builds() - builds0;
    if (std::none_of(told.begin(), told.end(), [&](const auto& p) { return p.second == setting; }))
    {
      std::uint64_t exits = 0;
      for (auto e : silo.exits()) exits += e;
      std::fprintf(stderr,
                   "skin %g d, patch %s: neighbour list rebuilt %llu times in %ld steps (every %.0f steps), %.2f entries per "
                   "particle; %llu grains left and were put back meanwhile\n",
                   silo.world().neighbors().def().skin, setting.patch ? "on" : "off",
                   static_cast<unsigned long long>(builds), steps,
                   builds ? static_cast<double>(steps) / builds : 0.0,
                   static_cast<double>(silo.world().neighbors().entries()) / silo.world().size(),
                   static_cast<unsigned long long>(exits - exits0));
    }
    // The state after the timed steps, as bits: two builds of the same
    // physics must print the same checksum (an A/B that changed the
    // arithmetic shows here), and so must every thread count (the sums are
    // added in the same order on any number of threads).
    std::uint64_t sum = 0;
    for (const auto& x : silo.world().state().position)
      for (int a = 0; a < 3; ++a) {
        std::uint64_t bits;
        std::memcpy(&bits, &x[a], sizeof bits);
        sum = sum * 1099511628211ull + bits;
      }
    std::fprintf(stderr, "state checksum after %ld steps on %d thread%s, skin %g d, patch %s: %016llx\n", steps,
                 threads, threads > 1 ? "s" : "", silo.world().neighbors().def().skin, setting.patch ? "on" : "off",
                 static_cast<unsigned long long>(sum));
    if (std::none_of(told.begin(), told.end(), [&](const auto& p) { return p.first == threads; }))
      memory_after_run.emplace_back(threads, static_cast<double>(silo.world().memory_bytes()) / silo.world().size());
    told.emplace_back(threads, setting);
  }
  return static_cast<double>(flowing.world().size()) * steps / s;
}

// Runs LAMMPS on the exported deck; returns atom-steps per second from its "Loop time" line.
double time_lammps(const Options& o, const fs::path& dir, double skin, const std::string& newton, int ranks,
                   const std::string& tag) {
  const std::string log = "log." + tag;
  std::string input = "in.silo";
  if (ranks > 1 && o.mpi_grid == "x") {
    // The deck with `processors * 1 1` before its box is made (its read_data line).
    input = "in.silo.grid_x";
    std::ifstream deck(dir / "in.silo");
    std::ofstream copy(dir / input);
    for (std::string line; std::getline(deck, line);) {
      if (line.rfind("read_data", 0) == 0) copy << "processors      * 1 1\n";
      copy << line << "\n";
    }
  }
  std::string cmd = fmt::format("cd {} && {}{} -in {} -var skin {} -var newton {} -log {} -screen none",
                                dir.string(),
                                ranks > 1 ? fmt::format("mpirun --allow-run-as-root --oversubscribe -np {} ", ranks) : "",
                                o.lammps, input, skin, newton, log);
  if (std::system(cmd.c_str()) != 0) throw std::runtime_error("LAMMPS failed: " + cmd);
  std::ifstream in(dir / log);
  const std::regex loop(R"(Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps with (\d+) atoms)");
  std::string line;
  std::smatch m;
  while (std::getline(in, line))
    if (std::regex_search(line, m, loop))
      return std::stod(m[4]) * std::stod(m[3]) / std::stod(m[1]);
  throw std::runtime_error("no 'Loop time' line in " + (dir / log).string());
}

}  // namespace

int main(int argc, char** argv) try {
  const Options o = parse(argc, argv);
  jamix::study::Scene scene = jamix::study::read_scene_file(o.scene);
  scene.protocol = jamix::study::ProtocolDef{};  // all orifices open: the bench steps the engine, no controller
  jamix::study::RunConfig config;
  config.fill_cache = o.fill_cache;
  config.out = o.out;
  fs::create_directories(o.out);
  // A fill not in the cache takes minutes (the 160 d scene's, at t_c/50, over half an hour of one core): its
  // progress lines go to stderr, the results to stdout.
  // A cached flowing state replaces every grain, so it needs no fill: only the silo as built (walls, geometry).
  // That is what lets two engine builds, whose fills are cached apart, step the very same state.
  const bool from_state = !o.state_cache.empty() && fs::exists(o.state_cache);
  jamix::dem::Silo silo = from_state ? jamix::study::built_silo(scene, config, std::cerr)
                                     : jamix::study::filled_silo(scene, config, std::cerr);
  config.quiet = true;
  std::ostringstream quiet_log;
  silo.remove_plugs();
  const double dt = scene.time_step();
  if (from_state) {
    const jamix::dem::Checkpoint c = jamix::dem::Checkpoint::read(o.state_cache);
    jamix::dem::restore_world(silo.mutable_world(), c.at("world"));
    silo.restore_state(jamix::dem::restore_silo_state(c.at("silo")));
    std::printf("flowing state from %s\n", o.state_cache.c_str());
  } else {
    silo.run(static_cast<std::uint64_t>(o.warmup / dt));
    if (!o.state_cache.empty()) {
      jamix::dem::Checkpoint c;
      c.sections["world"] = jamix::dem::save_world(silo.world());
      c.sections["silo"] = jamix::dem::save_silo_state(silo.save_state());
      c.write_atomic(o.state_cache);
    }
  }
  std::uint64_t exits = 0;
  for (auto e : silo.exits()) exits += e;
  std::printf("scene %s: %zu particles (%zu grains, %zu wall), dt = %g, flowing after %.1f tau warm-up (%llu exits)\n",
              scene.name.c_str(), silo.world().size(), silo.world().mobile_count(),
              silo.world().size() - silo.world().mobile_count(), dt, o.warmup, static_cast<unsigned long long>(exits));
  {
    const auto& list = silo.world().neighbors();
    std::size_t touching = 0;
    for (std::uint8_t b : list.touch()) touching += b;
    std::printf("neighbour list: %zu entries (%.2f per particle, skin %g d), %zu touching (%.2f per particle)\n",
                list.entries(), static_cast<double>(list.entries()) / silo.world().size(), scene.skin, touching,
                static_cast<double>(touching) / silo.world().size());
  }
  std::printf("memory before stepping: %.0f bytes per particle (state, bookkeeping, neighbour list with history)\n",
              static_cast<double>(silo.world().memory_bytes()) / silo.world().size());

  const bool lammps = o.run_lammps && std::system(("command -v " + o.lammps + " > /dev/null").c_str()) == 0;
  const fs::path deck = fs::path(o.out) / "lammps";
  if (lammps) {
    jamix::study::Scene s = scene;
    s.duration = o.steps * dt;
    jamix::study::LammpsExportDef def;
    def.steps_only = true;
    def.open_orifices = false;
    jamix::study::export_lammps(s, silo, deck.string(), def);
  }
  // LAMMPS gets every combination of skin and newton asked for, and is
  // compared at its best one (chosen separately for 1 rank and for MPI).
  struct Setting {
    double skin;
    std::string newton;
    std::string text() const { return fmt::format("skin {}, newton {}", skin, newton); }
  };
  std::vector<Setting> settings;
  for (double skin : o.skins.empty() ? std::vector<double>{scene.skin} : o.skins)
    for (const std::string& newton : o.newton) settings.push_back({skin, newton});
  // ours[t * skins + k]: thread count t, jamix skin k (alternated within each repeat, as the engines are).
  std::vector<JamixSetting> jamix_settings;
  for (double skin : o.jamix_skins)
    for (bool patch : o.patch) jamix_settings.push_back({skin, patch});
  const std::size_t n_skins = jamix_settings.size();
  std::vector<Stats> ours(o.threads.size() * n_skins);
  std::vector<Stats> theirs(settings.size()), theirs_mpi(settings.size());
  for (int r = 0; r < o.repeats; ++r) {
    for (std::size_t t = 0; t < o.threads.size(); ++t)
      for (std::size_t k = 0; k < n_skins; ++k)
        ours[t * n_skins + k].v.push_back(time_jamix(silo, o.steps, o.threads[t], jamix_settings[k]));
    if (lammps)
      for (std::size_t k = 0; k < settings.size(); ++k) {
        const Setting& c = settings[k];
        theirs[k].v.push_back(time_lammps(o, deck, c.skin, c.newton, 1, fmt::format("r{}_s{}", r, k)));
        if (o.mpi > 1)
          theirs_mpi[k].v.push_back(time_lammps(o, deck, c.skin, c.newton, o.mpi, fmt::format("mpi_r{}_s{}", r, k)));
      }
    std::fprintf(stderr, "repeat %d/%d done\n", r + 1, o.repeats);
  }
  std::printf("\nparticle-steps per second, median over %d alternating repeats of %ld steps:\n", o.repeats, o.steps);
  auto skin_text = [&](std::size_t k) {
    const JamixSetting& c = jamix_settings[k];
    return (c.skin > 0.0 ? fmt::format(", skin {:g} d", c.skin) : std::string()) +
           (o.patch.size() > 1 || c.patch ? fmt::format(", patch {}", c.patch ? "on" : "off") : std::string());
  };
  for (std::size_t t = 0; t < o.threads.size(); ++t)
    for (std::size_t k = 0; k < n_skins; ++k)
      std::printf("  jamix, %d thread%s%s: %s\n", o.threads[t], o.threads[t] > 1 ? "s" : "", skin_text(k).c_str(),
                  ours[t * n_skins + k].text().c_str());
  for (std::size_t k = 0; k < settings.size() && lammps; ++k) {
    std::printf("  LAMMPS, 1 rank, %s: %s\n", settings[k].text().c_str(), theirs[k].text().c_str());
    if (o.mpi > 1)
      std::printf("  LAMMPS, %d ranks (processor grid %s), %s: %s\n", o.mpi, o.mpi_grid.c_str(),
                  settings[k].text().c_str(), theirs_mpi[k].text().c_str());
  }
  if (lammps) {
    auto best_of = [&](const std::vector<Stats>& s) {
      std::size_t best = 0;
      for (std::size_t k = 1; k < s.size(); ++k)
        if (s[k].median() > s[best].median()) best = k;
      return best;
    };
    const std::size_t best = best_of(theirs);
    std::printf("\nratio jamix (1 thread) / LAMMPS (1 rank, best: %s): %.2f\n", settings[best].text().c_str(),
                ours[0].median() / theirs[best].median());
    if (o.mpi > 1) {
      const std::size_t best_mpi = best_of(theirs_mpi);
      for (std::size_t t = 0; t < o.threads.size(); ++t)
        std::printf("ratio jamix (%d threads) / LAMMPS (%d ranks, best: %s): %.2f\n", o.threads[t], o.mpi,
                    settings[best_mpi].text().c_str(), ours[t * n_skins].median() / theirs_mpi[best_mpi].median());
    }
  }
  for (std::size_t t = 1; t < o.threads.size(); ++t)
    std::printf("ratio jamix %d threads / 1 thread: %.2f\n", o.threads[t], ours[t * n_skins].median() / ours[0].median());
  for (std::size_t t = 0; t < o.threads.size(); ++t)
    for (std::size_t k = 1; k < n_skins; ++k)
      std::printf("ratio jamix%s / the first setting, %d thread%s: %.2f\n", skin_text(k).c_str(), o.threads[t],
                  o.threads[t] > 1 ? "s" : "", ours[t * n_skins + k].median() / ours[t * n_skins].median());
  for (const auto& [threads, bytes] : memory_after_run)
    std::printf("memory after stepping on %d thread%s: %.0f bytes per particle\n", threads, threads > 1 ? "s" : "",
                bytes);

  if (o.two_d) {
    jamix::study::Scene s2 = scene;
    s2.silo.geometry.thickness = 0.0;
    s2.silo.geometry.orifice_width = 5.0;  // disks clog below ~5 d
    s2.silo.fill_height = scene.silo.fill_height * 3.0;
    jamix::dem::Silo disk = jamix::study::filled_silo(s2, config, quiet_log);
    disk.remove_plugs();
    disk.run(static_cast<std::uint64_t>(o.warmup / s2.time_step()));
    Stats two;
    for (int r = 0; r < o.repeats; ++r) two.v.push_back(time_jamix(disk, o.steps, o.threads[0], jamix_settings[0]));
    std::printf("\n2D disks (%zu particles, D = 5 d, H = %g d): %s particle-steps/s, %.2f x the quasi-3D rate\n",
                disk.world().size(), s2.silo.fill_height, two.text().c_str(), two.median() / ours[0].median());
  }
  return 0;
} catch (const std::exception& e) {
  std::fprintf(stderr, "bench_silo: %s\n", e.what());
  return 2;
}
