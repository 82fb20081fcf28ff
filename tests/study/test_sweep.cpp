// `jamix sweep` (study/sweeps/sweep.hpp): grids and seeds parsed with clear errors;
// a tiny two-orifice silo swept over its orifice width in two shards, every
// variant an ordinary run folder, the table's counts equal to what the run
// folders hold (counted here independently from events.jsonl), a second call
// skipping finished variants, and a bad key refused before any run.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>

#include "jamix/dem/errors.hpp"
#include "jamix/study/sweeps/sweep.hpp"
#include "scratch.hpp"

namespace {

namespace fs = std::filesystem;
using namespace jamix::study;

std::string fmt_name(const char* width, int seed) { return sweep_variant_name({{"silo.orifice_width", width}}, seed); }

TEST(SweepGrid, ListsRangesAndErrors) {
  EXPECT_EQ(parse_sweep_grid("silo.orifice_width=2.0:3.0:0.2").values,
            (std::vector<std::string>{"2.0", "2.2", "2.4", "2.6", "2.8", "3.0"}));
  EXPECT_EQ(parse_sweep_grid("silo.orifice_width=2.0:2.1:0.05").values,
            (std::vector<std::string>{"2.00", "2.05", "2.10"}));
  const SweepGrid g = parse_sweep_grid("protocol.switch_orifices=[1, 3],[2, 4]");
  EXPECT_EQ(g.key, "protocol.switch_orifices");
  EXPECT_EQ(g.values, (std::vector<std::string>{"[1, 3]", "[2, 4]"}));
  EXPECT_EQ(parse_sweep_grid("silo.floor=\"lattice\",\"clear-gap\"").values.size(), 2u);
  for (const char* bad : {"silo.orifice_width", "=2", "silo.orifice_width=3:2:0.1", "silo.orifice_width=2:3:0",
                          "silo.orifice_width=2:3", "silo.orifice_width=1,,2"}) {
    try {
      parse_sweep_grid(bad);
      ADD_FAILURE() << bad << " accepted";
    } catch (const jamix::InputError& e) {
      EXPECT_NE(std::string(e.what()).find("--grid"), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(parse_sweep_seeds("1:4"), (std::vector<int>{1, 2, 3, 4}));
  EXPECT_EQ(parse_sweep_seeds("3,7"), (std::vector<int>{3, 7}));
  EXPECT_THROW(parse_sweep_seeds("4:1"), jamix::InputError);
  EXPECT_THROW(parse_sweep_seeds("x"), jamix::InputError);
  EXPECT_EQ(sweep_variant_name({{"silo.orifice_width", "2.2"}, {"silo.floor", "\"lattice\""}}, 3),
            "silo.orifice_width=2.2__silo.floor=lattice__seed=3");
}

const char* kTiny = R"(name = "tiny_jam"
seed = 2
[silo]
orifices = 2
orifice_width = 1.8
spacing = 8.0
edge = 5.0
thickness = 3.0
fill_height = 6.0
[contact]
kn = 2e4
[integration]
duration = 15.0
[protocol]
kind = "random"
[fill]
ke_threshold = 1e-4
[observe]
mixing = false
snapshots = false
[jamming]
warmup = 3.0
)";

TEST(Sweep, RunsShardsAndTablesWhatTheRunsHold) {
  const fs::path dir = jamix::test::scratch_dir("sweep");
  std::ofstream(dir / "tiny.toml") << kTiny;
  SweepDef def;
  def.scene = (dir / "tiny.toml").string();
  def.grids = {parse_sweep_grid("silo.orifice_width=1.8,3.0")};
  def.seeds = {1, 2};
  def.out = (dir / "out").string();
  def.run.quiet = true;
  def.run.fill_cache = jamix::test::fill_cache_dir();
  std::ostringstream log;
  def.shard_count = 2;
  for (int shard : {0, 1}) {
    def.shard_index = shard;
    ASSERT_EQ(sweep(def, log), 0) << log.str();
  }
  for (const char* w : {"1.8", "3.0"})
    for (int seed : {1, 2})
      EXPECT_TRUE(fs::exists(dir / "out" / fmt_name(w, seed) / "summary.json")) << w << " " << seed;
  for (const char* f : {"sweep.csv", "sweep.json", "sweep.md", "sweep_jam_rate.png", "sweep_p_flowing_ge2.png"})
    EXPECT_TRUE(fs::exists(dir / "out" / f)) << f;
  nlohmann::json table;
  std::ifstream(dir / "out" / "sweep.json") >> table;
  ASSERT_EQ(table["points"].size(), 2u);
  for (const auto& p : table["points"]) {
    const std::string w = p["point"]["silo.orifice_width"];
    const auto& o = p["observables"];
    EXPECT_EQ(o["runs"], 2);
    // Jams and unjams after the 3 tau warm-up, and the run time after it, counted from the folders.
    long jams = 0, unjams = 0;
    double time = 0.0;
    for (int seed : {1, 2}) {
      const fs::path run = dir / "out" / fmt_name(w.c_str(), seed);
      nlohmann::json s;
      std::ifstream(run / "summary.json") >> s;
      EXPECT_EQ(s["scene"]["seed"], seed);
      EXPECT_DOUBLE_EQ(s["scene"]["silo"]["orifice_width"].get<double>(), std::stod(w));
      time += s["t_end"].get<double>() - 3.0;
      std::ifstream ev(run / "events.jsonl");
      for (std::string line; std::getline(ev, line);) {
        const auto e = nlohmann::json::parse(line);
        if (e["t"].get<double>() < 3.0) continue;
        jams += e["event"] == "jam";
        unjams += e["event"] == "unjam";
      }
    }
    EXPECT_EQ(o["jams"].get<long>(), jams) << w;
    EXPECT_EQ(o["unjams"].get<long>(), unjams) << w;
    EXPECT_NEAR(o["time"].get<double>(), time, 1e-6) << w;
    EXPECT_GE(o["p_flowing_ge2"].get<double>(), 0.0);
    EXPECT_LE(o["p_flowing_ge2"].get<double>(), 1.0);
    EXPECT_GE(o["p_exits_ge2"].get<double>(), 0.0);
    EXPECT_LE(o["p_exits_ge2"].get<double>(), 1.0);
    EXPECT_GT(o["flow_rate"]["mean"].get<double>(), 0.0);
    // Each seed's regime check, per run: these runs are far shorter than the
    // regime's 300 tau, so none can meet it, and its jams are the seed's.
    EXPECT_EQ(o["regime_runs"].get<int>(), 0) << w;
    long seed_jams = 0;
    for (const auto& s : o["seeds"]) {
      EXPECT_FALSE(s["regime"]["met"].get<bool>());
      seed_jams += s["regime"]["jams"].get<long>();
    }
    EXPECT_EQ(seed_jams, jams) << w;
    // The jam survival curve starts at 1 and never rises.
    const auto& km = o["jam_survival"];
    ASSERT_GE(km.size(), 1u);
    EXPECT_EQ(km[0][1].get<double>(), 1.0);
    for (std::size_t k = 1; k < km.size(); ++k) {
      EXPECT_LE(km[k][1].get<double>(), km[k - 1][1].get<double>());
      EXPECT_GE(km[k][0].get<double>(), km[k - 1][0].get<double>());
    }
  }
  // A second call finds every variant finished and only rewrites the report.
  const auto stamp = fs::last_write_time(dir / "out" / fmt_name("1.8", 1) / "summary.json");
  def.shard_count = 1, def.shard_index = 0;
  std::ostringstream again;
  ASSERT_EQ(sweep(def, again), 0);
  EXPECT_EQ(fs::last_write_time(dir / "out" / fmt_name("1.8", 1) / "summary.json"), stamp);
  EXPECT_NE(again.str().find("is finished; skipped"), std::string::npos) << again.str();
}

TEST(Sweep, ABadKeyOrValueIsRefusedBeforeAnyRun) {
  const fs::path dir = jamix::test::scratch_dir("sweep_bad");
  std::ofstream(dir / "tiny.toml") << kTiny;
  SweepDef def;
  def.scene = (dir / "tiny.toml").string();
  def.out = (dir / "out").string();
  def.run.quiet = true;
  std::ostringstream log;
  def.grids = {parse_sweep_grid("silo.orifice_widht=2.0,3.0")};
  try {
    sweep(def, log);
    FAIL() << "a misspelt key was swept";
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("orifice_width"), std::string::npos) << e.what();  // did you mean
  }
  // The second value is out of range: refused before the first (valid) variant runs.
  def.grids = {parse_sweep_grid("silo.orifice_width=3.0,0.5")};
  EXPECT_THROW(sweep(def, log), jamix::InputError);
  EXPECT_FALSE(fs::exists(dir / "out" / "silo.orifice_width=3.0__seed=1"));
  def.grids = {parse_sweep_grid("silo.orifice_width=3.0"), parse_sweep_grid("silo.orifice_width=2.0")};
  EXPECT_THROW(sweep(def, log), jamix::InputError);  // the same key twice
}

TEST(SweepReference, ReadsPointsAndRefusesWhatIsNotOne) {
  const fs::path dir = jamix::test::scratch_dir("sweep_reference");
  std::ofstream(dir / "paper.csv") << "observable,x,y,label\n"
                                      "# the paper's statements, read as clear gaps\n"
                                      "p_flowing_ge2,2.0,1.0,paper: D = 2, >= 2 always flowing\n"
                                      "mean_flowing, 2.2 , 5 ,paper: D = 2.2 hardly jams\n";
  const auto refs = read_sweep_references((dir / "paper.csv").string());
  ASSERT_EQ(refs.size(), 2u);
  EXPECT_EQ(refs[0].observable, "p_flowing_ge2");
  EXPECT_DOUBLE_EQ(refs[0].x, 2.0);
  EXPECT_EQ(refs[0].label, "paper: D = 2, >= 2 always flowing");  // the comma stays in the label
  EXPECT_EQ(refs[1].observable, "mean_flowing");
  EXPECT_DOUBLE_EQ(refs[1].y, 5.0);

  std::ofstream(dir / "bad_observable.csv") << "jam_rte,2.0,0.01,typo\n";
  try {
    read_sweep_references((dir / "bad_observable.csv").string());
    FAIL() << "an unknown observable was accepted";
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("jam_rte"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("allowed are jam_rate"), std::string::npos) << e.what();
  }
  std::ofstream(dir / "bad_number.csv") << "jam_rate,two,0.01,word\n";
  EXPECT_THROW(read_sweep_references((dir / "bad_number.csv").string()), jamix::InputError);
  // A sweep with a bad reference file fails before any run.
  std::ofstream(dir / "tiny.toml") << kTiny;
  SweepDef def;
  def.scene = (dir / "tiny.toml").string();
  def.out = (dir / "out").string();
  def.run.quiet = true;
  def.grids = {parse_sweep_grid("silo.orifice_width=3.0")};
  def.reference = (dir / "bad_number.csv").string();
  std::ostringstream log;
  EXPECT_THROW(sweep(def, log), jamix::InputError);
  EXPECT_FALSE(fs::exists(dir / "out" / "silo.orifice_width=3.0__seed=1"));
}

}  // namespace
