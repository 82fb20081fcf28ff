// Running scenes end to end: outputs exist and agree with each other, a run
// stopped (or killed with SIGKILL) and resumed reproduces the uninterrupted
// run byte for byte, and bad input ends with a clear message and status 2.
#include <gtest/gtest.h>

#include <cmath>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "jamix/dem/checkpoint.hpp"
#include "jamix/study/run/run_state.hpp"
#include "jamix/dem/errors.hpp"
#include "jamix/study/run/run.hpp"
#include "jamix/study/run/scene.hpp"
#include "cli.hpp"
#include "scratch.hpp"

namespace {

namespace fs = std::filesystem;

// A tiny 2D silo: three orifices of 5 d (disks clog below ~5 d), ~200 grains,
// soft grains, single-pass feed, a valve schedule and mixing boxes.
std::string tiny_scene(double duration, double checkpoint_every_s, const std::string& feed = "single-pass") {
  // A chaotic run: any seed must pass (JAMIX_TEST_SEED).
  return "name = \"tiny\"\nseed = " + std::to_string(jamix::test::chaotic_seed(3)) + "\n"
         "[silo]\norifices = 3\norifice_width = 5.0\nspacing = 8.0\nedge = 5.0\nthickness = 0.0\n"
         "fill_height = 8.0\nfeed = \"" + feed + "\"\n"
         "[contact]\nkn = 2e4\n"
         "[integration]\nduration = " + std::to_string(duration) + "\n"
         "[protocol]\nkind = \"schedule\"\nschedule = [{time = 3.0, orifice = 2, action = \"close\"},"
         " {time = 6.0, orifice = 2, action = \"open\"}]\n"
         "[fill]\nke_threshold = 1e-4\n"
         "[mixing]\nheights = [3.0]\nbox_width = 8.0\n"
         "[output]\ncheckpoint_every = " + std::to_string(checkpoint_every_s) + "\npicture_width = 300\n";
}

// Long enough (about 1.5 s here) for a kill to land in the middle of the discharge.
constexpr double kDuration = 30.0;

fs::path scratch(const std::string& name) {
  return jamix::test::scratch_dir("run_" + name);
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

int run_in_process(const std::string& toml, const fs::path& out, bool resume = false, long stop_after = -1) {
  const auto scene = jamix::study::parse_scene(toml, (out / "scene.toml").string());
  jamix::study::RunConfig c;
  c.out = out.string();
  c.resume = resume;
  c.quiet = true;
  c.stop_after_samples = stop_after;
  std::ostringstream log;
  return jamix::study::run_scene(scene, c, log);
}

// The outputs whose every byte must repeat (summary.json holds wall times).
void expect_same_outputs(const fs::path& a, const fs::path& b) {
  for (const char* f : {"efflux.csv", "events.jsonl", "mixing.csv", "mixing_boxes.csv", "snapshots/silo_final.dump"}) {
    ASSERT_TRUE(fs::exists(a / f)) << a / f;
    ASSERT_TRUE(fs::exists(b / f)) << b / f;
    EXPECT_TRUE(slurp(a / f) == slurp(b / f)) << f << " differs between " << a << " and " << b;
  }
  const auto sa = nlohmann::json::parse(slurp(a / "summary.json")), sb = nlohmann::json::parse(slurp(b / "summary.json"));
  for (const char* k : {"flow_rate", "flow_rate_err", "exits", "drop", "mean_vz", "steps", "grains"})
    EXPECT_EQ(sa[k], sb[k]) << k;
}

// summary.json's discharge_time: the parts are times (>= 0), the stepping is most of a run that only steps and
// samples, and the parts add up to the counted wall time (the rest, progress lines and the loop, is small and >= 0).
// from_wall_s is where the count began: 0 unless the run was resumed from a checkpoint that did not count.
void expect_discharge_time_adds_up(const nlohmann::json& summary, double from_wall_s) {
  ASSERT_TRUE(summary.contains("discharge_time"));
  const auto& t = summary["discharge_time"];
  const double wall = t["wall_s"], stepping = t["stepping_s"], rest = t["rest_s"];
  EXPECT_NEAR(wall, summary["wall_s"].get<double>() - from_wall_s, 1e-9);
  EXPECT_GT(stepping, 0.0);
  for (const char* k : {"exit_stage_s", "sampling_s", "checkpoint_s"}) EXPECT_GE(t[k].get<double>(), 0.0) << k;
  EXPECT_GE(rest, -1e-6) << "the parts add up to more than the wall time they were measured in";
  EXPECT_LT(rest, 0.2 * wall) << "a fifth of the discharge's wall time is in none of the parts";
  EXPECT_NEAR(t["overhead"].get<double>(), 1.0 - stepping / wall, 1e-12);
}

class RunOutputs : public ::testing::Test {
 protected:
  static void SetUpTestSuite() {
    dir_ = new fs::path(scratch("uninterrupted"));
    ASSERT_EQ(run_in_process(tiny_scene(kDuration, 1e9), *dir_), 0);
  }
  static void TearDownTestSuite() {
    fs::remove_all(*dir_);
    delete dir_;
  }
  static fs::path* dir_;
};
fs::path* RunOutputs::dir_ = nullptr;

TEST_F(RunOutputs, WritesWhatUsersLookAt) {
  const fs::path& d = *dir_;
  for (const char* f : {"summary.json", "efflux.csv", "events.jsonl", "mixing.csv", "checkpoint.jck",
                        "snapshots/silo_initial.dump", "snapshots/silo_final.dump", "pictures/silo_initial.png",
                        "pictures/silo_final.png"})
    EXPECT_TRUE(fs::exists(d / f)) << f;
  const auto summary = nlohmann::json::parse(slurp(d / "summary.json"));
  for (const char* k : {"grains", "steps", "wall_s", "grain_steps_per_s", "flow_rate", "flow_rate_err", "mean_vz"})
    EXPECT_TRUE(summary.contains(k)) << k;
  expect_discharge_time_adds_up(summary, 0.0);
  // efflux.csv agrees with the summary's exit counts, row by row.
  std::ifstream efflux(d / "efflux.csv");
  std::string line;
  std::getline(efflux, line);
  EXPECT_EQ(line, "t,id,orifice,color,x_exit");
  std::vector<int> count(3, 0);
  std::vector<std::pair<double, long long>> through_2;  // t, id
  double t_prev = 0.0;
  while (std::getline(efflux, line)) {
    double t, x;
    long long id;
    int k, c;
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lld,%d,%d,%lf", &t, &id, &k, &c, &x), 5) << line;
    EXPECT_GE(t, t_prev);
    t_prev = t;
    ++count.at(k - 1);
    if (k == 2) through_2.emplace_back(t, id);
  }
  EXPECT_EQ(summary["exits"], nlohmann::json(count));
  EXPECT_GT(count[0], 20);
  // The schedule closed orifice 2 at t = 3 and opened it at t = 6: two events.
  const std::string events = slurp(d / "events.jsonl");
  EXPECT_NE(events.find("\"event\":\"valve_close\",\"grains\""), std::string::npos) << events;
  EXPECT_NE(events.find("\"event\":\"valve_open\""), std::string::npos) << events;
  // While orifice 2 was closed (3 to 6 tau) only the grains already in its throat left by it
  // (the close event lists them); the flow's other details are the realization's.
  double t_close = -1.0, t_open = -1.0;
  std::set<long long> below;
  std::istringstream event_lines(events);
  while (std::getline(event_lines, line)) {
    const auto e = nlohmann::json::parse(line);
    if (e["event"] == "valve_close" && e["orifice"] == 2) {
      t_close = e["t"];
      for (const auto& id : e["below"]) below.insert(id.get<long long>());
    }
    if (e["event"] == "valve_open" && e["orifice"] == 2) t_open = e["t"];
  }
  ASSERT_GE(t_close, 0.0);
  ASSERT_GT(t_open, t_close);
  for (const auto& [t, id] : through_2)
    if (t > t_close && t < t_open) {
      EXPECT_TRUE(below.count(id)) << "grain " << id << " left the closed orifice at " << t;
    }
  // mixing.csv starts unmixed.
  std::ifstream mixing(d / "mixing.csv");
  std::getline(mixing, line);
  EXPECT_EQ(line, "t,drop,M,M_z3");
  std::getline(mixing, line);
  EXPECT_EQ(line.substr(0, 6), "0,0,0,");
  // mixing_boxes.csv: the same rows box by box; each row's M is the paper's formula of its phi
  // (M = (1 - mean phi) / (1 - 1/3) for three orifices), to the 8 digits both files print.
  std::ifstream boxes(d / "mixing_boxes.csv");
  std::getline(boxes, line);
  EXPECT_EQ(line, "t,drop,phi_z3_o1,phi_z3_o2,phi_z3_o3");
  mixing.clear();
  mixing.seekg(0);
  std::getline(mixing, line);
  long rows = 0;
  bool mixed = false;
  for (std::string m_line, b_line; std::getline(mixing, m_line);) {
    ASSERT_TRUE(std::getline(boxes, b_line)) << "mixing_boxes.csv has fewer rows than mixing.csv";
    double t = 0, drop = 0, M = 0, Mz = 0, tb = 0, dropb = 0, p1 = 0, p2 = 0, p3 = 0;
    ASSERT_EQ(std::sscanf(m_line.c_str(), "%lf,%lf,%lf,%lf", &t, &drop, &M, &Mz), 4) << m_line;
    ASSERT_EQ(std::sscanf(b_line.c_str(), "%lf,%lf,%lf,%lf,%lf", &tb, &dropb, &p1, &p2, &p3), 5) << b_line;
    EXPECT_EQ(t, tb);
    EXPECT_EQ(drop, dropb);
    if (rows == 0) {
      EXPECT_EQ(b_line.substr(0, 10), "0,0,1,1,1") << "the boxes start with their own colour only";
    }
    EXPECT_NEAR(Mz, (1.0 - (p1 + p2 + p3) / 3.0) / (1.0 - 1.0 / 3.0), 1e-6) << "row " << rows + 2;
    mixed = mixed || std::fabs(Mz) > 0.01;
    ++rows;
  }
  EXPECT_FALSE(std::getline(boxes, line)) << "mixing_boxes.csv has more rows than mixing.csv";
  EXPECT_GT(rows, 10);
  EXPECT_TRUE(mixed) << "M never left 0: the comparison above compared nothing but zeros";
}

TEST_F(RunOutputs, StoppedAndResumedRunRepeatsTheUninterruptedOne) {
  const fs::path d = scratch("stopped");
  EXPECT_EQ(run_in_process(tiny_scene(kDuration, 1e9), d, false, 150), 4);  // "killed" after 150 samples (3 tau)
  EXPECT_FALSE(fs::exists(d / "summary.json"));
  EXPECT_EQ(run_in_process(tiny_scene(kDuration, 1e9), d, true), 0);
  expect_same_outputs(*dir_, d);
  expect_discharge_time_adds_up(nlohmann::json::parse(slurp(d / "summary.json")), 0.0);  // both segments counted
  // Resuming the finished run, twice, changes no output (each resume used to append the last
  // row of mixing.csv again).
  const std::string mixing = slurp(d / "mixing.csv"), efflux = slurp(d / "efflux.csv"),
                    events = slurp(d / "events.jsonl");
  for (int again = 0; again < 2; ++again) EXPECT_EQ(run_in_process(tiny_scene(kDuration, 1e9), d, true), 0);
  EXPECT_EQ(slurp(d / "mixing.csv"), mixing);
  EXPECT_EQ(slurp(d / "efflux.csv"), efflux);
  EXPECT_EQ(slurp(d / "events.jsonl"), events);
  expect_same_outputs(*dir_, d);
  fs::remove_all(d);
}

// mixing.csv's rows, each line a row, without the header.
std::vector<std::string> csv_rows(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::string> rows;
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line)) rows.push_back(line);
  return rows;
}

// A finished run resumed with a longer planned end goes on from its last state: its trajectory is that of the run
// planned that long from the start (the same exits, events and final state to the byte), and its mixing rows are the
// longer run's with at most the one row its first end wrote between rows. A shorter end, or another key for it, is
// refused by name; any other change to the scene is still refused.
TEST_F(RunOutputs, AFinishedRunResumedWithALongerEndRepeatsTheLongerRun) {
  const fs::path d = scratch("extended");
  const double first_end = kDuration / 2 + 0.25;  // between two mixing rows (every 0.5 tau): the end writes its own
  ASSERT_EQ(run_in_process(tiny_scene(first_end, 1e9), d), 0);
  const auto first = nlohmann::json::parse(slurp(d / "summary.json"));
  ASSERT_NEAR(first["t_end"].get<double>(), first_end, 0.05);  // the end falls on a sample (0.02 tau, rounded to steps)
  EXPECT_TRUE(first["extensions"].empty());

  ASSERT_EQ(run_in_process(tiny_scene(kDuration, 1e9), d, true), 0);
  for (const char* f : {"efflux.csv", "events.jsonl", "snapshots/silo_final.dump"})
    EXPECT_TRUE(slurp(*dir_ / f) == slurp(d / f)) << f << " differs from the run planned to " << kDuration << " tau";
  for (const char* f : {"mixing.csv", "mixing_boxes.csv"}) {
    const auto whole = csv_rows(*dir_ / f), extended = csv_rows(d / f);
    // Exactly the first end's own row more: one fewer is a nominal row skipped after it, one more a repeat.
    ASSERT_EQ(extended.size(), whole.size() + 1) << f;
    std::vector<std::string> without_end_row;
    bool removed = extended.size() == whole.size();
    for (const auto& row : extended) {
      // Rows print 8 significant digits: 1e-5 tau tells the end's row from the next (0.5 tau on).
      if (!removed && std::fabs(std::stod(row) - first["t_end"].get<double>()) < 1e-5) {
        removed = true;
        continue;
      }
      without_end_row.push_back(row);
    }
    EXPECT_EQ(without_end_row, whole) << f;
    // No two rows at one time (the end used to repeat the last sample's row).
    for (std::size_t i = 1; i < extended.size(); ++i)
      EXPECT_LT(std::stod(extended[i - 1]), std::stod(extended[i])) << f << " row " << i;
  }
  const auto summary = nlohmann::json::parse(slurp(d / "summary.json"));
  const auto uninterrupted = nlohmann::json::parse(slurp(*dir_ / "summary.json"));
  for (const char* k : {"flow_rate", "exits", "drop", "steps", "t_end"}) EXPECT_EQ(summary[k], uninterrupted[k]) << k;
  ASSERT_EQ(summary["extensions"].size(), 1u);
  EXPECT_EQ(summary["extensions"][0]["key"], "duration");
  EXPECT_DOUBLE_EQ(summary["extensions"][0]["from"].get<double>(), first_end);
  EXPECT_DOUBLE_EQ(summary["extensions"][0]["to"].get<double>(), kDuration);
  EXPECT_NEAR(summary["extensions"][0]["at_time"].get<double>(), first["t_end"].get<double>(), 1e-12);

  // Resuming the extended run as it now stands changes nothing.
  const std::string mixing = slurp(d / "mixing.csv");
  ASSERT_EQ(run_in_process(tiny_scene(kDuration, 1e9), d, true), 0);
  EXPECT_EQ(slurp(d / "mixing.csv"), mixing);

  const auto refused = [&](const std::string& toml) {
    try {
      run_in_process(toml, d, true);
    } catch (const std::exception& e) {
      return std::string(e.what());
    }
    return std::string("(not refused)");
  };
  const std::string shorter = refused(tiny_scene(first_end, 1e9));
  EXPECT_NE(shorter.find("integration.duration = 15.25 tau is shorter"), std::string::npos) << shorter;
  EXPECT_NE(shorter.find("not shorten it"), std::string::npos) << shorter;
  std::string by_drop = tiny_scene(kDuration, 1e9);
  by_drop.replace(by_drop.find("duration = "), std::string("duration").size(), "drop");
  const std::string other_key = refused(by_drop);
  EXPECT_NE(other_key.find("planned with integration.duration = 30 tau"), std::string::npos) << other_key;
  std::string stiffer = tiny_scene(2 * kDuration, 1e9);
  stiffer.replace(stiffer.find("kn = 2e4"), 8, "kn = 3e4");
  const std::string other_scene = refused(stiffer);
  EXPECT_NE(other_scene.find("the scene differs"), std::string::npos) << other_scene;
  fs::remove_all(d);
}

// An [output] interval first given on --resume starts from where the run stands: snapshots follow every
// snapshot_every tau from there on (the count used to go up by one per sample until it caught up with t,
// writing a dump at every sample).
TEST(Run, ASnapshotIntervalGivenOnResumeStartsWhereTheRunStands) {
  const fs::path d = scratch("snapshots_on_resume");
  ASSERT_EQ(run_in_process(tiny_scene(kDuration / 2, 1e9), d), 0);
  ASSERT_EQ(run_in_process(tiny_scene(kDuration, 1e9) + "snapshot_every = 5.0\n", d, true), 0);
  std::vector<double> times;
  for (const auto& e : fs::directory_iterator(d / "snapshots")) {
    const std::string name = e.path().filename().string();  // silo_t00020.01.dump
    if (name.rfind("silo_t", 0) == 0) times.push_back(std::stod(name.substr(6)));
  }
  std::sort(times.begin(), times.end());
  ASSERT_EQ(times.size(), 3u) << "expected dumps near 20, 25 and 30 tau (the first end was 15 tau)";
  for (std::size_t k = 0; k < times.size(); ++k) EXPECT_NEAR(times[k], 20.0 + 5.0 * k, 0.1) << k;
  fs::remove_all(d);
}

// Checkpoints every 10 ms of wall time: their time is counted apart from the stepping and the sampling, and the
// parts still add up to the wall time (the other runs here never checkpoint before the end).
TEST(Run, CheckpointTimeIsCountedApartInTheDischargeTime) {
  const fs::path d = scratch("checkpoint_time");
  ASSERT_EQ(run_in_process(tiny_scene(kDuration, 0.01), d), 0);
  const auto summary = nlohmann::json::parse(slurp(d / "summary.json"));
  expect_discharge_time_adds_up(summary, 0.0);
  EXPECT_GT(summary["discharge_time"]["checkpoint_s"].get<double>(), 0.0);
  fs::remove_all(d);
}

// A checkpoint written before mixing_boxes.csv existed (its meta has no
// mixing_boxes_file) resumes without that file, and so does every later
// resume of the same run: the run's other outputs are the uninterrupted run's.
TEST_F(RunOutputs, ACheckpointFromBeforeMixingBoxesResumesWithoutThem) {
  const fs::path d = scratch("before_boxes");
  EXPECT_EQ(run_in_process(tiny_scene(kDuration, 1e9), d, false, 150), 4);  // stopped after 3 tau
  double from_wall_s = 0.0;
  {
    auto c = jamix::dem::Checkpoint::read((d / "checkpoint.jck").string());
    auto meta = nlohmann::json::parse(std::string(c.at("meta").begin(), c.at("meta").end()));
    ASSERT_TRUE(meta["runner"].contains("mixing_boxes_file"));
    meta["runner"].erase("mixing_boxes_file");
    ASSERT_TRUE(meta["runner"].contains("time_split"));
    meta["runner"].erase("time_split");  // nor did such a checkpoint split the wall time
    from_wall_s = meta["runner"]["wall_s"];
    jamix::study::set_checkpoint_meta(c, meta);
    c.write_atomic((d / "checkpoint.jck").string());
  }
  fs::remove(d / "mixing_boxes.csv");
  EXPECT_EQ(run_in_process(tiny_scene(kDuration, 1e9), d, true), 0);
  EXPECT_FALSE(fs::exists(d / "mixing_boxes.csv"));
  expect_discharge_time_adds_up(nlohmann::json::parse(slurp(d / "summary.json")), from_wall_s);  // counted on resume
  EXPECT_EQ(run_in_process(tiny_scene(kDuration, 1e9), d, true), 0) << "a second resume of that run";
  for (const char* f : {"efflux.csv", "events.jsonl", "mixing.csv"})
    EXPECT_TRUE(slurp(*dir_ / f) == slurp(d / f)) << f << " differs from the uninterrupted run's";
  fs::remove_all(d);
}

#ifdef JAMIX_BINARY
// Starts `jamix run`, waits until `marker` exists in its output folder (plus
// `after`), kills it with SIGKILL and resumes it with `--resume`. It
// checkpoints every 0.05 s of wall time; the uninterrupted run never
// checkpointed, so this also shows that checkpoints do not disturb the run.
bool wait_for(const fs::path& p, pid_t pid) {
  for (int i = 0; i < 3000; ++i) {  // up to 30 s on a loaded machine
    if (fs::exists(p)) return true;
    int status;
    if (waitpid(pid, &status, WNOHANG) != 0) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  return false;
}

void kill_and_resume(const fs::path& reference, const std::string& marker, std::chrono::milliseconds after,
                     const std::string& name) {
  const fs::path d = scratch(name);
  {
    std::ofstream(d / "scene.toml") << tiny_scene(kDuration, 0.05);
  }
  const pid_t pid = fork();
  ASSERT_GE(pid, 0);
  if (pid == 0) {
    std::freopen("/dev/null", "w", stderr);
    execl(JAMIX_BINARY, JAMIX_BINARY, "run", (d / "scene.toml").c_str(), "--out", (d / "out").c_str(), "--quiet",
          static_cast<char*>(nullptr));
    _exit(127);
  }
  ASSERT_TRUE(wait_for(d / "out" / marker, pid)) << "the run never wrote " << marker;
  std::this_thread::sleep_for(after);
  int status = 0;
  ASSERT_EQ(waitpid(pid, &status, WNOHANG), 0) << "the run ended before it could be killed; lengthen it";
  kill(pid, SIGKILL);
  waitpid(pid, &status, 0);
  ASSERT_TRUE(WIFSIGNALED(status));
  ASSERT_TRUE(fs::exists(d / "out" / "checkpoint.jck")) << "killed before the first checkpoint";
  const std::string resume = std::string(JAMIX_BINARY) + " run " + (d / "scene.toml").string() + " --out " +
                             (d / "out").string() + " --resume --quiet 2>/dev/null";
  ASSERT_EQ(std::system(resume.c_str()), 0);
  expect_same_outputs(reference, d / "out");
  fs::remove_all(d);
}

// efflux.csv appears when the discharge begins; the first checkpoint.jck during the fill.
TEST_F(RunOutputs, KilledDuringTheDischargeAndResumed) {
  kill_and_resume(*dir_, "efflux.csv", std::chrono::milliseconds(400), "kill_late");
}
TEST_F(RunOutputs, KilledDuringTheFillAndResumed) {
  kill_and_resume(*dir_, "checkpoint.jck", std::chrono::milliseconds(0), "kill_early");
}

std::pair<int, std::string> jamix(const std::string& args) { return jamix::test::run_jamix(args); }

TEST(Cli, BadSceneGivesAMessageAndStatus2) {
  const fs::path d = scratch("cli");
  std::ofstream(d / "bad.toml") << "[integration]\nduration = 1\n[contact]\nkn = -5\n";
  auto [status, out] = jamix("run " + (d / "bad.toml").string() + " --out " + (d / "o").string());
  EXPECT_EQ(status, 2);
  EXPECT_NE(out.find("jamix: error: "), std::string::npos) << out;
  EXPECT_NE(out.find("contact.kn = -5"), std::string::npos) << out;
  std::ofstream(d / "typo.toml") << "[integration]\nduration = 1\n[silo]\norifice_widht = 3\n";
  std::tie(status, out) = jamix("run " + (d / "typo.toml").string() + " --out " + (d / "o").string());
  EXPECT_EQ(status, 2);
  EXPECT_NE(out.find("did you mean 'silo.orifice_width'"), std::string::npos) << out;
  std::tie(status, out) = jamix("run " + (d / "missing.toml").string() + " --out " + (d / "o").string());
  EXPECT_EQ(status, 2);
  EXPECT_NE(out.find("cannot open scene file"), std::string::npos) << out;
  std::tie(status, out) = jamix("run --out " + (d / "o").string() + " --resume");
  EXPECT_EQ(status, 2);
  EXPECT_NE(out.find("no checkpoint"), std::string::npos) << out;
  std::tie(status, out) = jamix("run");
  EXPECT_NE(status, 0);
  EXPECT_NE(out.find("--out"), std::string::npos) << out;
  fs::remove_all(d);
}
#endif

// A damaged checkpoint is named and refused (exit 2 on the command line), never
// resumed: each section carries a checksum. One flipped byte anywhere past the
// header is enough (issue 17: flipped bits used to crash or resume wrong).
TEST_F(RunOutputs, ADamagedCheckpointIsRefusedByName) {
  const fs::path d = scratch("damaged");
  for (const char* f : {"summary.json", "efflux.csv", "events.jsonl", "mixing.csv", "mixing_boxes.csv", "checkpoint.jck"})
    fs::copy_file(*dir_ / f, d / f);
  std::string bytes = slurp(d / "checkpoint.jck");
  ASSERT_GT(bytes.size(), 10000u);
  // The series: one flipped bit at 40 places spread over the sections, 200
  // flipped bits at once, a zeroed 4 KiB block and the file cut in half.
  std::vector<std::pair<std::string, std::string>> damages;
  for (int k = 1; k <= 40; ++k) {
    const std::size_t at = 64 + (bytes.size() - 65) * k / 40;
    std::string b = bytes;
    b[at] = static_cast<char>(b[at] ^ (1 << (k % 8)));
    damages.emplace_back(fmt::format("bit {} of byte {} flipped", k % 8, at), b);
  }
  std::string many = bytes;
  for (int k = 0; k < 200; ++k) many[64 + (many.size() - 65) * k / 200] ^= 0x04;
  damages.emplace_back("200 bits flipped", many);
  std::string zeroed = bytes;
  std::fill(zeroed.begin() + static_cast<long>(bytes.size() / 2), zeroed.begin() + static_cast<long>(bytes.size() / 2 + 4096), '\0');
  damages.emplace_back("a zeroed 4 KiB block", zeroed);
  damages.emplace_back("cut in half", bytes.substr(0, bytes.size() / 2));
  for (const auto& [what, damaged] : damages) {
    std::ofstream(d / "checkpoint.jck", std::ios::binary | std::ios::trunc) << damaged;
    try {
      run_in_process(tiny_scene(kDuration, 1e9), d, true);
      ADD_FAILURE() << "resumed from a checkpoint with " << what;
    } catch (const jamix::InputError& e) {
      EXPECT_NE(std::string(e.what()).find("damaged"), std::string::npos) << what << ": " << e.what();
    }
  }
  // Must pass: the undamaged bytes resume (to the finished run's outputs).
  std::ofstream(d / "checkpoint.jck", std::ios::binary) << bytes;
  EXPECT_EQ(run_in_process(tiny_scene(kDuration, 1e9), d, true), 0);
  fs::remove_all(d);
}

// Sections whose checksums hold but whose content no jamix wrote (a format 1
// file has no checksums; a writer's bug): each is named as damage, exit 2,
// never a raw JSON or allocation message (exit 5) and never a resume. A phase
// of "dischargX" used to finish the half-run with a summary saying "planned end".
TEST_F(RunOutputs, ACheckpointWhoseContentNoJamixWroteIsRefusedByName) {
  const fs::path d = scratch("damaged_content");
  for (const char* f : {"summary.json", "efflux.csv", "events.jsonl", "mixing.csv", "mixing_boxes.csv", "checkpoint.jck"})
    fs::copy_file(*dir_ / f, d / f);
  const auto good = jamix::dem::Checkpoint::read((d / "checkpoint.jck").string());
  const std::string meta(good.at("meta").begin(), good.at("meta").end());
  auto with_meta = [&](const std::string& text) {
    jamix::dem::Checkpoint c = good;
    c.sections["meta"] = std::vector<std::uint8_t>(text.begin(), text.end());
    return c;
  };
  auto meta_json = nlohmann::json::parse(meta);
  auto edited = [&](auto&& edit) {
    nlohmann::json m = meta_json;
    edit(m);
    return with_meta(m.dump());
  };
  jamix::dem::Checkpoint long_silo = good;  // the silo section's count of valve lists (after `closed`) made 2^60
  {
    auto& bytes = long_silo.sections["silo"];
    std::uint64_t n_closed = 0;
    std::memcpy(&n_closed, bytes.data(), 8);
    const std::uint64_t huge = std::uint64_t{1} << 60;
    std::memcpy(bytes.data() + 8 + n_closed, &huge, 8);
  }
  jamix::dem::Checkpoint bad_valve = good;  // orifice 1's valve state 7: neither open nor closed
  bad_valve.sections["silo"][8] = 7;
  jamix::dem::Checkpoint short_colors = good;  // one colour fewer than grains in the mixing reference
  {
    jamix::dem::ByteReader r(good.at("mixing_initial"), "mixing_initial");
    const auto position = r.get_vector<jamix::Vec3>();
    auto color = r.get_vector<std::int32_t>();
    const auto mobile = r.get_vector<std::uint8_t>();
    color.pop_back();
    jamix::dem::ByteWriter w;
    w.put_vector(position), w.put_vector(color), w.put_vector(mobile);
    short_colors.sections["mixing_initial"] = w.bytes();
  }
  const std::vector<std::pair<jamix::dem::Checkpoint, std::vector<std::string>>> cases = {
      {with_meta(meta.substr(0, meta.size() / 2)), {"damaged: section 'meta'", "not valid JSON"}},
      {edited([](nlohmann::json& m) { m["phase"] = "dischargX"; }), {"damaged: section 'meta'", "\"dischargX\""}},
      {edited([](nlohmann::json& m) { m.erase("runner"); }), {"damaged: section 'meta'", "runner"}},
      {edited([](nlohmann::json& m) { m["runner"]["drop"] = "far"; }), {"damaged: section 'meta'"}},
      {long_silo, {"damaged: section 'silo'"}},
      {bad_valve, {"damaged: section 'silo'", "valve state 7"}},
      {short_colors, {"damaged: section 'mixing_initial'"}},
      {edited([](nlohmann::json& m) { m["runner"]["recorder"]["open_since"] = nlohmann::json::array(); }),
       {"damaged: section 'meta'", "valve times"}},
      {edited([](nlohmann::json& m) { m["runner"]["recorder"]["monitor"]["orifices"][0]["state"] = "jamed"; }),
       {"damaged: section 'meta'", "\"jamed\""}},
  };
  for (const auto& [checkpoint, parts] : cases) {
    checkpoint.write_atomic((d / "checkpoint.jck").string());
    try {
      run_in_process(tiny_scene(kDuration, 1e9), d, true);
      ADD_FAILURE() << "resumed from a checkpoint that should say " << parts.front();
    } catch (const jamix::InputError& e) {
      for (const std::string& p : parts) EXPECT_NE(std::string(e.what()).find(p), std::string::npos) << e.what();
    } catch (const std::exception& e) {
      ADD_FAILURE() << "not named as damage (would be exit 5): " << e.what();
    }
  }
  // Must pass: the checkpoint as written resumes.
  good.write_atomic((d / "checkpoint.jck").string());
  EXPECT_EQ(run_in_process(tiny_scene(kDuration, 1e9), d, true), 0);
  fs::remove_all(d);
}

// A damaged saved fill is named and ignored: the silo is filled anew and the
// run gives the same outputs as one that never had a cache.
TEST_F(RunOutputs, ADamagedSavedFillIsIgnoredAndRefilled) {
  const fs::path d = scratch("damaged_fill");
  const auto scene = jamix::study::parse_scene(tiny_scene(kDuration, 1e9), (d / "scene.toml").string());
  jamix::study::RunConfig c;
  c.quiet = true;
  c.fill_cache = (d / "fills").string();
  c.out = (d / "first").string();
  std::ostringstream log;
  ASSERT_EQ(jamix::study::run_scene(scene, c, log), 0);
  ASSERT_EQ(std::distance(fs::directory_iterator(d / "fills"), fs::directory_iterator{}), 1);
  const fs::path fill = fs::directory_iterator(d / "fills")->path();
  std::string bytes = slurp(fill);
  bytes[bytes.size() / 2] = static_cast<char>(bytes[bytes.size() / 2] ^ 0x04);
  std::ofstream(fill, std::ios::binary) << bytes;
  c.out = (d / "second").string();
  std::ostringstream second;
  ASSERT_EQ(jamix::study::run_scene(scene, c, second), 0);
  EXPECT_NE(second.str().find("ignoring the saved fill"), std::string::npos) << second.str();
  EXPECT_NE(second.str().find("damaged"), std::string::npos) << second.str();
  expect_same_outputs(*dir_, d / "second");
  fs::remove_all(d);
}

// A fresh run into a folder that holds a run is refused before it touches a
// file; --resume continues it, and overwrite replaces it.
TEST_F(RunOutputs, AFolderHoldingARunIsNeverOverwrittenSilently) {
  const fs::path d = scratch("occupied");
  for (const char* f : {"summary.json", "efflux.csv", "events.jsonl", "mixing.csv", "mixing_boxes.csv", "checkpoint.jck"})
    fs::copy_file(*dir_ / f, d / f);
  const std::string efflux = slurp(d / "efflux.csv");
  try {
    run_in_process(tiny_scene(kDuration, 1e9), d);
    FAIL() << "a fresh run overwrote a finished one";
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("already holds a run"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("--overwrite"), std::string::npos) << e.what();
  }
  EXPECT_EQ(slurp(d / "efflux.csv"), efflux);  // untouched
  // overwrite: the same scene run again writes the same outputs.
  const auto scene = jamix::study::parse_scene(tiny_scene(kDuration, 1e9), (d / "scene.toml").string());
  jamix::study::RunConfig c;
  c.out = d.string();
  c.overwrite = true;
  c.quiet = true;
  std::ostringstream log;
  ASSERT_EQ(jamix::study::run_scene(scene, c, log), 0);
  expect_same_outputs(*dir_, d);
  fs::remove_all(d);
}

// --overwrite writes nothing before the new run has passed every check, and
// then leaves no file of the old run beside the new one: a new run stopped
// (or failing) part way used to leave the old summary.json and snapshots
// beside its own efflux.csv and checkpoint.
TEST_F(RunOutputs, AnOverwrittenRunIsKeptUntilTheNewOnePassesItsChecks) {
  const fs::path d = scratch("overwrite");
  for (const char* f : {"summary.json", "efflux.csv", "events.jsonl", "mixing.csv", "mixing_boxes.csv", "checkpoint.jck"})
    fs::copy_file(*dir_ / f, d / f);
  fs::create_directories(d / "snapshots");
  std::ofstream(d / "snapshots" / "silo_t00099.00.dump") << "the old run's\n";
  std::ofstream(d / "notes.txt") << "the user's own file\n";
  const std::string summary = slurp(d / "summary.json"), checkpoint = slurp(d / "checkpoint.jck");
  const auto scene = jamix::study::parse_scene(tiny_scene(kDuration, 1e9), (d / "scene.toml").string());
  jamix::study::RunConfig c;
  c.out = d.string();
  c.overwrite = true;
  c.quiet = true;
  std::ostringstream log;
  // A check that fails (the fill cache is a file): the old run stands, byte for byte.
  std::ofstream(d / "fills") << "a file\n";
  c.fill_cache = (d / "fills").string();
  EXPECT_THROW(jamix::study::run_scene(scene, c, log), jamix::InputError);
  EXPECT_EQ(slurp(d / "summary.json"), summary);
  EXPECT_EQ(slurp(d / "checkpoint.jck"), checkpoint);
  EXPECT_TRUE(fs::exists(d / "snapshots" / "silo_t00099.00.dump"));
  // The checks pass: the new run, stopped part way, is the only run in the folder, and resumes.
  c.fill_cache.clear();
  c.stop_after_samples = 50;
  ASSERT_EQ(jamix::study::run_scene(scene, c, log), 4);
  EXPECT_FALSE(fs::exists(d / "summary.json")) << "the old run's summary stands beside the new run's files";
  EXPECT_FALSE(fs::exists(d / "snapshots" / "silo_t00099.00.dump"));
  EXPECT_TRUE(fs::exists(d / "notes.txt"));  // not jamix's: never removed
  EXPECT_EQ(run_in_process(tiny_scene(kDuration, 1e9), d, true), 0);
  expect_same_outputs(*dir_, d);
  fs::remove_all(d);
}

TEST(Run, MultipassWritesOnePassPerExit) {
  const fs::path d = scratch("multipass");
  ASSERT_EQ(run_in_process(tiny_scene(8.0, 1e9, "multipass"), d), 0);
  std::ifstream passes(d / "passes.csv");
  std::string line;
  std::getline(passes, line);
  EXPECT_EQ(line, "id,color,t_entry,t_exit,x_entry,x_exit,state,first,x_buried,t_buried");
  int rows = 0, closed_during = 0;
  while (std::getline(passes, line)) {
    long long id;
    int color, state, first;
    double t0, t1, x0, x1, xb, tb;
    ASSERT_EQ(std::sscanf(line.c_str(), "%lld,%d,%lf,%lf,%lf,%lf,%d,%d,%lf,%lf", &id, &color, &t0, &t1, &x0, &x1,
                          &state, &first, &xb, &tb),
              10);
    EXPECT_LE(t0, t1);
    // A burial is recorded only for a pass from the surface, inside it, in the silo.
    if (!std::isnan(xb)) {
      EXPECT_EQ(first, 0) << line;
      EXPECT_GE(tb, t0) << line;
      EXPECT_LE(tb, t1) << line;
      EXPECT_GE(xb, 0.0) << line;
      EXPECT_LE(xb, 26.0) << line;  // L = 2 edge + 2 spacing = 26 d
    } else {
      EXPECT_TRUE(std::isnan(tb)) << line;
    }
    // Orifice 2 was closed from t = 3 to 6: bit 1 is set exactly for passes overlapping it.
    EXPECT_EQ((state & 2) != 0, t0 < 6.0 && t1 > 3.0) << line;
    closed_during += (state & 2) != 0;
    ++rows;
  }
  const auto summary = nlohmann::json::parse(slurp(d / "summary.json"));
  int exits = 0;
  for (const auto& e : summary["exits"]) exits += e.get<int>();
  EXPECT_EQ(rows, exits);
  EXPECT_GT(closed_during, 0);
  fs::remove_all(d);
}

// The surface record and the burials resume like every other output: a
// multipass run stopped part way and resumed repeats passes.csv and
// surface.csv byte for byte. Every grain is put back, so the free surface
// stays near where it started: the grains in flight below the floor at any
// moment are a few of ~200, so it cannot sink by more than about 1 d; it
// rises as the flowing column dilates and heaps over the closed valve. On
// seeds 3 to 10, with the engines of 8d53679 and of the patched list, the
// mean rose at most 2.4 d above its start (8.4 - 8.5 d): the bound is 3 d.
TEST(Run, MultipassSurfaceAndBurialsResume) {
  const fs::path a = scratch("multipass_whole"), b = scratch("multipass_stopped");
  ASSERT_EQ(run_in_process(tiny_scene(12.0, 1e9, "multipass"), a), 0);
  EXPECT_EQ(run_in_process(tiny_scene(12.0, 1e9, "multipass"), b, false, 250), 4);  // stopped at 5 tau
  EXPECT_EQ(run_in_process(tiny_scene(12.0, 1e9, "multipass"), b, true), 0);
  for (const char* f : {"passes.csv", "surface.csv", "efflux.csv"})
    EXPECT_TRUE(slurp(a / f) == slurp(b / f)) << f << " differs after the resume";
  // The resume carried burials: passes buried before the stop at 5 tau that ended after it
  // (seeds 1, 2, 3: 7, 12, 12 of them).
  int carried = 0;
  {
    std::ifstream passes(a / "passes.csv");
    std::string row;
    std::getline(passes, row);
    while (std::getline(passes, row)) {
      long long id;
      int color, state, first;
      double t0, t1, x0, x1, xb, tb;
      if (std::sscanf(row.c_str(), "%lld,%d,%lf,%lf,%lf,%lf,%d,%d,%lf,%lf", &id, &color, &t0, &t1, &x0, &x1, &state,
                      &first, &xb, &tb) == 10 &&
          tb < 5.0 && t1 > 5.0)
        ++carried;
    }
  }
  EXPECT_GT(carried, 0);
  std::ifstream surface(a / "surface.csv");
  std::string line;
  std::getline(surface, line);
  EXPECT_EQ(line, "t,height_mean,height_min,height_max,slope_rms");
  int rows = 0;
  double start = -1.0;
  while (std::getline(surface, line)) {
    double t, mean, lo, hi, slope;
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf,%lf", &t, &mean, &lo, &hi, &slope), 5) << line;
    EXPECT_LE(lo, mean);
    EXPECT_LE(mean, hi);
    if (start < 0.0) start = mean;
    EXPECT_NEAR(start, 8.0, 1.0);  // the fill's 8 d; a flat 8 d column tops out at 8 + r
    EXPECT_GE(mean, start - 1.0) << "t = " << t;
    EXPECT_LE(mean, start + 3.0) << "t = " << t;
    EXPECT_GE(slope, 0.0);
    ++rows;
  }
  EXPECT_EQ(rows, 24);  // every 0.5 tau for 12 tau
  fs::remove_all(a);
  fs::remove_all(b);
}

}  // namespace
