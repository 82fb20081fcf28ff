// The single-pass study on a tiny 2D silo: variants run to the same drop, the
// report (steady.csv, table.md, figures) is written, finished variants are
// skipped on a second call, and shards split the variants.
#include <fmt/format.h>
#include <gtest/gtest.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <string>
#include <vector>

#include "jamix/dem/errors.hpp"
#include "jamix/study/sweeps/single_pass_study.hpp"
#include "scratch.hpp"

namespace {

namespace fs = std::filesystem;

const char* kBase = R"(name = "tiny"
seed = 4
[silo]
orifices = 3
orifice_width = 5.0
spacing = 8.0
edge = 5.0
thickness = 0.0
fill_height = 8.0
[contact]
kn = 2e4
[integration]
drop = 3.0
[protocol]
kind = "controlled"
T = 1.0
switch_orifices = [1, 3]
[fill]
ke_threshold = 1e-4
[mixing]
heights = [3.0]
box_width = 8.0
every = 0.2
[output]
picture_width = 300
)";

// The study of T = 0 and T = 1 on the tiny silo, in dir/study.
jamix::study::SinglePassStudyDef tiny_study(const fs::path& dir) {
  std::ofstream(dir / "base.toml") << kBase;
  jamix::study::SinglePassStudyDef def;
  def.base_scene = (dir / "base.toml").string();
  def.T = {0.0, 1.0};
  def.out = (dir / "study").string();
  def.run.quiet = true;
  return def;
}

TEST(SinglePassStudy, RunsReportsAndSkipsFinishedVariants) {
  const fs::path dir = jamix::test::scratch_dir("single_pass_study");
  jamix::study::SinglePassStudyDef def = tiny_study(dir);

  // Shard 1 of 2 runs only the second variant (T = 1).
  def.shard_index = 1, def.shard_count = 2;
  std::ostringstream log1;
  ASSERT_EQ(jamix::study::single_pass_study(def, log1), 0);
  EXPECT_FALSE(fs::exists(dir / "study/T0/summary.json"));
  ASSERT_TRUE(fs::exists(dir / "study/T1/summary.json"));
  // The rest, then everything is finished.
  def.shard_index = 0, def.shard_count = 1;
  std::ostringstream log2;
  ASSERT_EQ(jamix::study::single_pass_study(def, log2), 0);
  EXPECT_NE(log2.str().find("T1 is finished; skipped"), std::string::npos) << log2.str();
  for (const char* f : {"T0/summary.json", "steady.csv", "table.md", "fig2c_M_vs_drop.png", "fig3a_M_vs_n.png"})
    EXPECT_TRUE(fs::exists(dir / "study" / f)) << f;
  // Fig. 3b (M_s against T) exists exactly when some variant reached a steady state (a number in the table).
  std::ifstream table(dir / "study/table.md");
  std::stringstream t;
  t << table.rdbuf();
  EXPECT_NE(t.str().find("| T0 | 0 |"), std::string::npos) << t.str();
  EXPECT_NE(t.str().find("| T1 | 1 |"), std::string::npos) << t.str();
  const std::string steady_table = t.str().substr(0, t.str().find("\nEfflux"));  // the M_s table only
  EXPECT_EQ(fs::exists(dir / "study/fig3b_Ms_vs_T.png"), steady_table.find("| 0.") != std::string::npos);
  EXPECT_EQ(t.str().find(" *"), std::string::npos) << "a finished variant is marked as unfinished: " << t.str();
  // Both variants ran to the same mean drop; the controlled one switched valves, the open one did not.
  for (const char* v : {"T0", "T1"}) {
    std::ifstream in(dir / "study" / v / "summary.json");
    const auto s = nlohmann::json::parse(in);
    EXPECT_GE(s["drop"].get<double>(), 3.0) << v;
    EXPECT_LT(s["drop"].get<double>(), 3.2) << v;
  }
  std::ifstream ev0(dir / "study/T0/events.jsonl"), ev1(dir / "study/T1/events.jsonl");
  std::stringstream e0, e1;
  e0 << ev0.rdbuf(), e1 << ev1.rdbuf();
  EXPECT_EQ(e0.str().find("valve_close"), std::string::npos);
  EXPECT_NE(e1.str().find("valve_close"), std::string::npos);
  // The efflux table counts each variant's exits: the rows of its efflux.csv, counted here apart from the reader,
  // all of them to the common drop, and those up to the earliest end time (the common time) by then.
  {
    std::ifstream totals(dir / "study/efflux_totals.csv");
    std::string line;
    std::getline(totals, line);
    EXPECT_EQ(line, "variant,T,t_end,drop_end,efflux,common_t,efflux_by_common_t,final");
    int variants = 0;
    double common_t = -1.0;
    std::vector<double> t_ends;
    while (std::getline(totals, line)) {
      std::vector<std::string> f;
      std::stringstream ls(line);
      for (std::string x; std::getline(ls, x, ',');) f.push_back(x);
      ASSERT_EQ(f.size(), 8u) << line;
      // An independent count: efflux.csv's data lines, and those with t - (the first mixing row's t) <= common_t.
      std::ifstream mix(dir / "study" / f[0] / "mixing.csv");
      std::string mline;
      std::getline(mix, mline);
      std::getline(mix, mline);
      const double t0 = std::stod(mline.substr(0, mline.find(',')));
      std::ifstream ef(dir / "study" / f[0] / "efflux.csv");
      std::string eline;
      std::getline(ef, eline);
      long rows = 0, by_common = 0;
      common_t = std::stod(f[5]);
      while (std::getline(ef, eline)) {
        ++rows;
        if (std::stod(eline.substr(0, eline.find(','))) - t0 <= common_t) ++by_common;
      }
      EXPECT_GT(rows, 0) << f[0];
      EXPECT_EQ(std::stol(f[4]), rows) << f[0];
      EXPECT_EQ(std::stol(f[6]), by_common) << f[0];
      EXPECT_EQ(f[7], "1") << f[0];
      t_ends.push_back(std::stod(f[2]));
      ++variants;
    }
    EXPECT_EQ(variants, 2);
    ASSERT_FALSE(t_ends.empty());
    EXPECT_NEAR(common_t, *std::min_element(t_ends.begin(), t_ends.end()), 1e-3);  // 4 decimals written
    EXPECT_TRUE(fs::exists(dir / "study/fig4_efflux_vs_t.png"));
  }
  // A third call with nothing left to run only reports.
  std::ostringstream log3;
  ASSERT_EQ(jamix::study::single_pass_study(def, log3), 0);
  EXPECT_NE(log3.str().find("T0 is finished; skipped"), std::string::npos);

  // Other readings of the same runs (--mixing-file): each variant's M from the file named, the report's files
  // under the reading's name beside the first reading's, which stay as they were. The readings are made by hand
  // on each variant's own drops, so that every row has a steady state whatever the realization did: "plateau" is
  // P(drop) = 0.3 - 0.2 exp(-drop / 0.3) in every M column (flat to 0.1 % of 0.3 past drop 1.4 of 3), "shifted"
  // is P + 0.1. The tenth-degree fit is linear in the data and the window rule sees the same curve shape, so each
  // M_s of "shifted" must be that of "plateau" plus 0.1 (to 2e-5: steady.csv writes 5 decimals), and each M_s of
  // "plateau" lies below 0.3 and above 0.28 (the window, of absolute spread < 0.01, starts where the rise has
  // decayed to about that: the rule's bias, steady_state.hpp rule 5).
  const auto plateau = [](double drop) { return 0.3 - 0.2 * std::exp(-drop / 0.3); };
  for (const char* v : {"T0", "T1"}) {
    std::ifstream in(dir / "study" / v / "mixing.csv");
    std::ofstream out_plateau(dir / "study" / v / "mixing_plateau.csv");
    std::ofstream out_shifted(dir / "study" / v / "mixing_shifted.csv");
    std::string line;
    std::getline(in, line);
    ASSERT_EQ(line.rfind("t,drop,", 0), 0u) << line;  // the drop is field 1
    out_plateau << line << "\n";
    out_shifted << line << "\n";
    while (std::getline(in, line)) {
      std::stringstream ls(line);
      std::string field;
      double drop = 0.0;
      for (int k = 0; std::getline(ls, field, ','); ++k) {
        if (k == 1) drop = std::stod(field);
        out_plateau << (k ? "," : "") << (k < 2 ? field : fmt::format("{:.17g}", plateau(drop)));
        out_shifted << (k ? "," : "") << (k < 2 ? field : fmt::format("{:.17g}", plateau(drop) + 0.1));
      }
      out_plateau << "\n";
      out_shifted << "\n";
    }
  }
  const auto read_steady = [](const fs::path& f) {
    std::vector<std::vector<std::string>> rows;
    std::ifstream in(f);
    std::string line;
    std::getline(in, line);
    while (std::getline(in, line)) {
      std::vector<std::string> r;
      std::stringstream ls(line);
      for (std::string x; std::getline(ls, x, ',');) r.push_back(x);
      rows.push_back(r);
    }
    return rows;
  };
  const auto first_reading = read_steady(dir / "study/steady.csv");
  def.report_only = true;
  for (const char* reading : {"mixing_plateau.csv", "mixing_shifted.csv"}) {
    def.mixing_file = reading;
    std::ostringstream log4;
    ASSERT_EQ(jamix::study::single_pass_study(def, log4), 0) << log4.str();
  }
  for (const char* f : {"steady_shifted.csv", "table_shifted.md", "efflux_totals_shifted.csv", "fig2c_M_vs_drop_shifted.png",
                        "steady_plateau.csv", "fig3b_Ms_vs_T_plateau.png"})
    EXPECT_TRUE(fs::exists(dir / "study" / f)) << f;
  EXPECT_EQ(read_steady(dir / "study/steady.csv"), first_reading) << "the first reading's report was overwritten";
  const auto by_plateau = read_steady(dir / "study/steady_plateau.csv");
  const auto shifted = read_steady(dir / "study/steady_shifted.csv");
  ASSERT_EQ(shifted.size(), by_plateau.size());
  ASSERT_EQ(by_plateau.size(), first_reading.size());
  ASSERT_FALSE(by_plateau.empty());
  for (std::size_t r = 0; r < shifted.size(); ++r) {
    ASSERT_EQ(shifted[r].size(), by_plateau[r].size());
    ASSERT_GE(by_plateau[r].size(), 4u) << "row " << r;
    ASSERT_FALSE(by_plateau[r][3].empty()) << "the plateau reading has no steady state in row " << r;
    ASSERT_FALSE(shifted[r][3].empty()) << "row " << r;
    const double Ms = std::stod(by_plateau[r][3]);
    EXPECT_GT(Ms, 0.28) << "row " << r;
    EXPECT_LE(Ms, 0.3 + 1e-5) << "row " << r;
    EXPECT_NEAR(std::stod(shifted[r][3]), Ms + 0.1, 2e-5) << "row " << r;
  }
  {
    std::ifstream in(dir / "study/table_shifted.md");
    std::stringstream t;
    t << in.rdbuf();
    EXPECT_NE(t.str().find("M read from each variant's mixing_shifted.csv."), std::string::npos) << t.str();
  }
  // A reading no variant has is said per variant, and none is reported; a name with a folder in it is refused.
  def.mixing_file = "mixing_none.csv";
  std::ostringstream log5;
  ASSERT_EQ(jamix::study::single_pass_study(def, log5), 0) << log5.str();
  EXPECT_NE(log5.str().find("T0 has no mixing_none.csv"), std::string::npos) << log5.str();
  EXPECT_NE(log5.str().find("nothing to report"), std::string::npos) << log5.str();
  for (const char* bad : {"../mixing.csv", "sub/mixing.csv", "mixing.txt", "", "other.csv", "mixing_.csv"}) {
    def.mixing_file = bad;
    std::ostringstream o;
    try {
      jamix::study::single_pass_study(def, o);
      ADD_FAILURE() << "--mixing-file '" << bad << "' was accepted";
    } catch (const jamix::InputError& e) {
      EXPECT_NE(std::string(e.what()).find("--mixing-file"), std::string::npos) << e.what();
    }
  }
  EXPECT_EQ(jamix::study::reading_suffix("mixing.csv"), "");
  EXPECT_EQ(jamix::study::reading_suffix("mixing_contiguous.csv"), "_contiguous");

  // A reading made before its run ended (cut short here: its last third of rows gone) is stale: not final.
  {
    std::ifstream in(dir / "study/T0/mixing_shifted.csv");
    std::vector<std::string> lines;
    for (std::string line; std::getline(in, line);) lines.push_back(line);
    in.close();
    ASSERT_GT(lines.size(), 6u);
    std::ofstream out(dir / "study/T0/mixing_shifted.csv");
    for (std::size_t k = 0; k < lines.size() * 2 / 3; ++k) out << lines[k] << "\n";
  }
  def.mixing_file = "mixing_shifted.csv";
  std::ostringstream log_stale;
  ASSERT_EQ(jamix::study::single_pass_study(def, log_stale), 0) << log_stale.str();
  EXPECT_NE(log_stale.str().find("T0: a stale reading: its mixing_shifted.csv ends at"), std::string::npos)
      << log_stale.str();
  EXPECT_EQ(log_stale.str().find("T1: a stale reading"), std::string::npos) << log_stale.str();
  for (const auto& row : read_steady(dir / "study/steady_shifted.csv"))
    EXPECT_EQ(row.back(), row[0] == "T0" ? "0" : "1") << "final flag of " << row[0];

  // A finished run extended by --resume keeps its old summary.json (an earlier end) until it ends again: its rows
  // past that end make it unfinished in the report, not "ended early" or final.
  {
    std::ifstream in(dir / "study/T0/summary.json");
    auto summary = nlohmann::json::parse(in);
    in.close();
    summary["drop"] = 1.0;  // as after a first end at 1 d of drop; the rows go on to 3 d
    std::ofstream(dir / "study/T0/summary.json") << summary.dump(2);
  }
  def.mixing_file = "mixing.csv";
  std::ostringstream log6;
  ASSERT_EQ(jamix::study::single_pass_study(def, log6), 0) << log6.str();
  EXPECT_NE(log6.str().find("T0 has rows to 3."), std::string::npos) << log6.str();
  std::ifstream extended(dir / "study/table.md");
  std::stringstream te;
  te << extended.rdbuf();
  EXPECT_NE(te.str().find("T0 is unfinished"), std::string::npos) << te.str();
  EXPECT_EQ(te.str().find("ended early"), std::string::npos) << te.str();
  fs::remove_all(dir);
}

// --set changes the base scene before the variants are made (the study at another column, say); a misspelt key
// fails before any variant runs, naming the key.
TEST(SinglePassStudy, SetOverridesTheSceneOfEveryVariant) {
  const fs::path dir = jamix::test::scratch_dir("single_pass_study_set");
  jamix::study::SinglePassStudyDef def = tiny_study(dir);
  def.T = {0.0};
  def.set = {"silo.fill_height=6.0"};
  std::ostringstream log;
  ASSERT_EQ(jamix::study::single_pass_study(def, log), 0) << log.str();
  std::ifstream in(dir / "study/T0/summary.json");
  EXPECT_EQ(nlohmann::json::parse(in)["scene"]["silo"]["fill_height"].get<double>(), 6.0);  // the base has 8

  def.set = {"silo.fill_hieght=6.0"};
  def.out = (dir / "study_misspelt").string();
  try {
    std::ostringstream o;
    jamix::study::single_pass_study(def, o);
    FAIL() << "a misspelt key was accepted";
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("fill_hieght"), std::string::npos) << e.what();
  }
  EXPECT_FALSE(fs::exists(dir / "study_misspelt/T0")) << "a variant ran with a misspelt key";
  fs::remove_all(dir);
}

TEST(SinglePassStudy, AVariantStoppedBySignalEndsTheStudyAndResumesOnTheNextCall) {
  const fs::path dir = jamix::test::scratch_dir("single_pass_study_stop");
  jamix::study::SinglePassStudyDef def = tiny_study(dir);
  def.run.stop_after_samples = 40;  // the first variant checkpoints and returns 4 after 40 samples, as if killed

  std::ostringstream log1;
  EXPECT_EQ(jamix::study::single_pass_study(def, log1), 4) << log1.str();
  EXPECT_TRUE(fs::exists(dir / "study/T0/checkpoint.jck"));
  EXPECT_FALSE(fs::exists(dir / "study/T0/summary.json"));
  EXPECT_FALSE(fs::exists(dir / "study/T1")) << "the next variant started after a stop";
  EXPECT_FALSE(fs::exists(dir / "study/table.md")) << "a report was written after a stop";

  // A report asked for meanwhile shows the stopped variant from its rows so far, marked as not final, and leaves
  // out a variant that has just begun (its mixing.csv not flushed yet: empty).
  fs::create_directories(dir / "study/T1");
  std::ofstream(dir / "study/T1/mixing.csv").close();
  def.report_only = true;
  std::ostringstream log_report;
  ASSERT_EQ(jamix::study::single_pass_study(def, log_report), 0) << log_report.str();
  EXPECT_NE(log_report.str().find("0 finished and 1 unfinished"), std::string::npos) << log_report.str();
  std::ifstream table(dir / "study/table.md");
  std::stringstream t;
  t << table.rdbuf();
  EXPECT_NE(t.str().find("| T0 | 0 |"), std::string::npos) << t.str();
  EXPECT_NE(t.str().find("T0 is unfinished (running, or stopped with a checkpoint): at "), std::string::npos) << t.str();
  std::ifstream steady(dir / "study/steady.csv");
  std::string header, row;
  std::getline(steady, header), std::getline(steady, row);
  EXPECT_EQ(header.substr(header.rfind(',') + 1), "final");
  EXPECT_EQ(row.substr(row.rfind(',') + 1), "0") << row;
  EXPECT_NE(log_report.str().find("T1 is unfinished and its mixing.csv has no rows yet"), std::string::npos)
      << log_report.str();
  EXPECT_FALSE(fs::exists(dir / "study/T1/checkpoint.jck")) << "a report-only call ran a variant";
  fs::remove_all(dir / "study/T1");
  def.report_only = false;

  def.run.stop_after_samples = -1;
  std::ostringstream log2;
  ASSERT_EQ(jamix::study::single_pass_study(def, log2), 0) << log2.str();
  EXPECT_NE(log2.str().find("T0 (all orifices open), resuming"), std::string::npos) << log2.str();
  for (const char* f : {"T0/summary.json", "T1/summary.json", "table.md"}) EXPECT_TRUE(fs::exists(dir / "study" / f)) << f;
  std::ifstream in(dir / "study/T0/summary.json");
  EXPECT_GE(nlohmann::json::parse(in)["drop"].get<double>(), 3.0);  // the resumed variant reached the common drop
  fs::remove_all(dir);
}

}  // namespace
