// A live jam: a small quasi-3D silo with orifices of 1.8 d jams; the run
// detects each jam with an arch, and the arch's grains are really in contact
// with each other and really span the gap from floor to floor. Once every
// orifice is jammed the run ends by itself with a clear report.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <queue>
#include <set>
#include <sstream>

#include "jamix/arches/events.hpp"
#include "jamix/dem/snapshot.hpp"
#include "jamix/study/run/run.hpp"
#include "jamix/study/run/scene.hpp"
#include "scratch.hpp"

namespace {

namespace fs = std::filesystem;

const char* kScene = R"(name = "jam_live"
seed = 2
[silo]
orifices = 2
orifice_width = 1.8
spacing = 8.0
edge = 5.0
thickness = 3.0
fill_height = 7.0
feed = "single-pass"
[contact]
kn = 2e4
[integration]
duration = 200.0
[protocol]
kind = "random"
[fill]
ke_threshold = 1e-5
[observe]
mixing = false
)";

TEST(JamLive, NarrowOrificesJamWithRealArchesAndTheRunStops) {
  const fs::path out = jamix::test::scratch_dir("jam_live");
  // A chaotic run: any seed must pass (JAMIX_TEST_SEED); two 1.8 d orifices jam within 200 tau.
  const auto scene = jamix::study::parse_scene(kScene, "jam_live.toml",
                                               {"seed=" + std::to_string(jamix::test::chaotic_seed(2))});
  jamix::study::RunConfig config;
  config.out = out.string();
  config.quiet = true;
  std::ostringstream log;
  ASSERT_EQ(jamix::study::run_scene(scene, config, log), 0);

  std::ifstream sin(out / "summary.json");
  const auto summary = nlohmann::json::parse(sin);
  EXPECT_NE(summary["ended_because"].get<std::string>().find("every orifice jammed"), std::string::npos)
      << summary["ended_because"];
  EXPECT_LT(summary["t_end"].get<double>(), 200.0);  // it stopped by itself, long before the planned end
  const auto events = jamix::arches::read_events_file((out / "events.jsonl").string());
  std::map<int, std::vector<std::int64_t>> last_arch;  // per orifice, the arch of its last jam
  for (const auto& e : events)
    if (e.kind == jamix::arches::EventKind::Jam) last_arch[e.orifice] = e.extra["arch"].get<std::vector<std::int64_t>>();
  ASSERT_EQ(last_arch.size(), 2u);

  // Check each final arch against the final snapshot, independently of the detector.
  const auto snap = jamix::dem::read_lammps_dump_file((out / "snapshots/silo_final.dump").string());
  std::map<std::int64_t, std::size_t> row;
  for (std::size_t i = 0; i < snap.size(); ++i) row[snap.id[i]] = i;
  const double T = 3.0;
  auto gap = [&](std::size_t a, std::size_t b) {
    jamix::Vec3 d = snap.position[a] - snap.position[b];
    d[1] -= T * std::round(d[1] / T);
    return d.norm() - snap.radius[a] - snap.radius[b];
  };
  for (const auto& [k, arch] : last_arch) {
    SCOPED_TRACE("orifice " + std::to_string(k));
    ASSERT_GE(arch.size(), 3u);
    const double xc = scene.silo.geometry.orifice_center(k), half = 0.5 * scene.silo.geometry.orifice_width;
    // Contacts: gaps below 1 % of the radii sum (the detector's tolerance) count.
    std::set<std::int64_t> ids(arch.begin(), arch.end());
    std::queue<std::int64_t> todo;
    std::set<std::int64_t> reached{arch.front()};
    todo.push(arch.front());
    bool left = false, right = false;
    while (!todo.empty()) {
      const auto a = row.at(todo.front());
      todo.pop();
      for (std::size_t j = 0; j < snap.size(); ++j) {
        if (j == a || gap(a, j) > 0.01 * (snap.radius[a] + snap.radius[j])) continue;
        if (snap.is_frozen(j) && snap.position[j][2] < 0.0) {  // a floor grain
          left = left || snap.position[j][0] < xc - half;
          right = right || snap.position[j][0] > xc + half;
        } else if (ids.count(snap.id[j]) && reached.insert(snap.id[j]).second) {
          todo.push(snap.id[j]);
        }
      }
    }
    EXPECT_EQ(reached.size(), ids.size()) << "the arch's grains are not all connected by contacts";
    EXPECT_TRUE(left && right) << "the arch does not rest on the floor on both sides of the gap";
    for (auto id : arch) {  // and they lie over the gap region
      EXPECT_LT(std::fabs(snap.position[row.at(id)][0] - xc), half + 3.0);
      EXPECT_LT(snap.position[row.at(id)][2], 4.0);
    }
  }
  fs::remove_all(out);
}

}  // namespace
