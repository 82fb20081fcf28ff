// The fidelity ladder: what each level changes in a scene, the observables
// read from a run folder, the automatic choice against a table, [observe]
// switching work off, and `jamix fidelity` end to end on a tiny silo.
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "jamix/dem/errors.hpp"
#include "jamix/dem/time_step.hpp"
#include "jamix/study/models/fidelity.hpp"
#include "jamix/study/analysis/map_compare.hpp"
#include "jamix/study/run/run.hpp"
#include "jamix/study/run/scene.hpp"
#include "jamix/study/run/size_estimate.hpp"
#include "scratch.hpp"

namespace {

namespace fs = std::filesystem;
using namespace jamix::study;

const std::string kBase = R"(name = "ladder"
[silo]
orifices = 3
orifice_width = 3.0
spacing = 10.0
edge = 5.0
thickness = 3.0
fill_height = 40.0
[contact]
kn = 2e6
gamma_n = 50.0
[integration]
drop = 10.0
[mixing]
heights = [4.0, 30.0]
box_width = 8.0
)";

TEST(FidelityLadder, EachLevelChangesWhatItSays) {
  const Scene base = parse_scene(kBase, "ladder.toml");
  const double e_paper = jamix::dem::restitution(base.contact, 0.5);
  LadderDef ladder;
  ladder.short_column = 30.0;
  const Scene soft = scene_at_level(base, "soft_2e5", ladder);
  EXPECT_EQ(soft.contact.kn, 2e5);
  // gamma_n scaled by sqrt(k_n): the restitution of the paper's grains, to rounding.
  EXPECT_NEAR(jamix::dem::restitution(soft.contact, 0.5), e_paper, 1e-3);
  EXPECT_GT(soft.time_step(), 3.0 * base.time_step());  // sqrt(10) = 3.16 x larger step
  EXPECT_EQ(soft.silo.fill_height, 40.0);
  // The box at 30 d does not fit in a 30 d column: the short levels refuse, naming it.
  EXPECT_NE(level_not_applicable(base, "short_column", ladder).find("mixing box at 30 d"), std::string::npos);
  Scene low = base;
  low.mixing.heights = {4.0};
  const Scene shortc = scene_at_level(low, "short_column", ladder);
  EXPECT_EQ(shortc.silo.fill_height, 30.0);
  EXPECT_EQ(shortc.contact.kn, 2e4);
  EXPECT_EQ(shortc.silo.geometry.thickness, 3.0);
  const Scene disks = scene_at_level(low, "disks_2d", ladder);
  EXPECT_TRUE(disks.silo.geometry.is_2d());
  EXPECT_EQ(disks.silo.fill_height, 30.0);
  EXPECT_EQ(disks.fidelity, "disks_2d");
  // The step's rungs: the paper's grains, only the step coarser.
  const Scene step25 = scene_at_level(base, "paper_step25", ladder);
  const Scene paper = scene_at_level(base, "paper", ladder);
  EXPECT_EQ(step25.contact.kn, 2e6);
  EXPECT_EQ(step25.contact.gamma_n, paper.contact.gamma_n);
  EXPECT_DOUBLE_EQ(step25.time_step(), 2.0 * paper.time_step());  // t_c/25 against t_c/50
  EXPECT_EQ(step25.silo.fill_height, base.silo.fill_height);
  EXPECT_EQ(step25.silo.geometry.thickness, base.silo.geometry.thickness);
  // The map is for multipass mixing only.
  EXPECT_NE(level_not_applicable(base, "map").find("multipass"), std::string::npos);
  EXPECT_THROW(scene_at_level(base, "map"), jamix::InputError);
  EXPECT_NE(level_not_applicable(base, "papr").find("not a fidelity level"), std::string::npos);
}

TEST(FidelityLadder, SceneKeysAreChecked) {
  auto error_of = [](const std::string& text) {
    try {
      parse_scene(text, "s.toml");
    } catch (const jamix::InputError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(error_of(kBase + "[observe]\ntolerance = {flow = 0.1}\n").find("observe.tolerance.flow"), std::string::npos);
  EXPECT_NE(error_of(kBase + "[observe]\ntolerance = {flow_rate = -1}\n").find("must be >= 0"), std::string::npos);
  EXPECT_NE(error_of("fidelity = \"fast\"\n" + kBase).find("fidelity = \"fast\""), std::string::npos);
  // One switch per observable, in [observe]: the old key says where it went.
  EXPECT_NE(error_of(kBase + "enabled = false\n").find("observe.mixing"), std::string::npos);
  const Scene s = parse_scene("fidelity = \"auto\"\nfidelity_table = \"t/fidelity.json\"\n" + kBase +
                                  "[observe]\nevents = false\ntolerance = {flow_rate = 0.05, M_end = 0.02}\n",
                              "dir/s.toml");
  EXPECT_EQ(s.fidelity, "auto");
  EXPECT_EQ(s.fidelity_table, "dir/t/fidelity.json");  // relative to the scene file
  EXPECT_FALSE(s.observe.events);
  ASSERT_EQ(s.observe.tolerance.size(), 2u);
}

/// A table as jamix fidelity writes it: levels with cost and errors.
nlohmann::json table_with(double soft_error, double soft_error_err, double kin_error, nlohmann::json kin_error_err) {
  auto level = [](const std::string& name, double cost, double err, nlohmann::json err_err) {
    return nlohmann::json{{"name", name},
                          {"status", "ran"},
                          {"runs", 3},
                          {"cost_per_drop", {{"value", cost}, {"err", 0.1 * cost}}},
                          {"observables", {{"flow_rate", {{"value", 1.0}, {"error", err}, {"error_err", err_err}}},
                                           {"M_end", {{"value", 0.2}, {"error", err / 2}, {"error_err", err_err}}}}}};
  };
  nlohmann::json t = {{"model", "jamix.fidelity"}, {"reference", "paper"}, {"short_column", 30.0}};
  t["levels"] = {level("paper", 100.0, 0.0, 0.0), level("soft_2e5", 30.0, soft_error, soft_error_err),
                 level("kinematic", 0.01, kin_error, kin_error_err),
                 {{"name", "disks_2d"}, {"status", "skipped"}, {"why", "estimated 1e5 s per run > --budget 3600 s"}}};
  return t;
}

TEST(FidelityChoice, CheapestLevelWithinToleranceAtTwoSigma) {
  Scene s = parse_scene(kBase + "[observe]\nevents = false\ntolerance = {flow_rate = 0.05}\n", "s.toml");
  // Kinematic: |0.01| + 2 x 0.01 = 0.03 <= 0.05: chosen.
  auto c = choose_fidelity(s, table_with(0.02, 0.005, 0.01, 0.01));
  EXPECT_EQ(c.level, "kinematic") << c.why;
  // Kinematic: |0.03| + 2 x 0.02 = 0.07 > 0.05 (within at 1 sigma only): soft_2e5 instead.
  c = choose_fidelity(s, table_with(0.02, 0.005, 0.03, 0.02));
  EXPECT_EQ(c.level, "soft_2e5") << c.why;
  EXPECT_NE(c.why.find("kinematic: flow_rate"), std::string::npos) << c.why;
  // One seed (no uncertainty) is not evidence: rejected.
  c = choose_fidelity(s, table_with(0.02, 0.005, 0.0, nullptr));
  EXPECT_EQ(c.level, "soft_2e5") << c.why;
  // Nothing cheaper is good enough: the reference.
  c = choose_fidelity(s, table_with(0.2, 0.005, 0.3, 0.01));
  EXPECT_EQ(c.level, "paper") << c.why;
  // A tolerance on M_end only counts when mixing is observed; no tolerance at all: the reference.
  Scene none = parse_scene(kBase, "s.toml");
  EXPECT_EQ(choose_fidelity(none, table_with(0.0, 0.0, 0.0, 0.0)).level, "paper");
  Scene m = parse_scene(kBase + "[observe]\nmixing = false\ntolerance = {M_end = 0.001}\n", "s.toml");
  EXPECT_EQ(choose_fidelity(m, table_with(0.0, 0.0, 0.0, 0.0)).level, "paper");
}

TEST(FidelityChoice, AutoResolvesThroughTheTableFile) {
  const fs::path dir = jamix::test::scratch_dir("fidelity_auto");
  fs::create_directories(dir);
  std::ofstream(dir / "fidelity.json") << table_with(0.02, 0.005, 0.01, 0.01).dump();
  const std::string text = "fidelity = \"auto\"\nfidelity_table = \"fidelity.json\"\n" + kBase +
                           "[observe]\nevents = false\ntolerance = {flow_rate = 0.05}\n";
  const Scene s = parse_scene(text, (dir / "s.toml").string());
  std::ostringstream log;
  const Scene r = resolve_fidelity(s, log);
  EXPECT_EQ(r.fidelity, "kinematic");
  EXPECT_NE(log.str().find("chose kinematic"), std::string::npos) << log.str();
  std::ostringstream plan;
  plan_command(s, plan);
  EXPECT_NE(plan.str().find("level kinematic"), std::string::npos) << plan.str();
  EXPECT_NE(plan.str().find("jam/unjam events: no"), std::string::npos) << plan.str();
  // Without a table, auto cannot choose: a clear error.
  const Scene no_table = parse_scene("fidelity = \"auto\"\n" + kBase, "s.toml");
  EXPECT_THROW(resolve_fidelity(no_table, log), jamix::InputError);
}

TEST(FidelityMeasure, ObservablesOfARunFolder) {
  const fs::path dir = jamix::test::scratch_dir("fidelity_measure");
  fs::remove_all(dir);
  fs::create_directories(dir);
  // 600 grains in a 30 d x 10 d column (2 per d^2), 12 grains/tau in all,
  // M(drop) = drop / 10 over a 10 d window, 4 jams and 40 exits.
  nlohmann::json summary = {{"scene", {{"silo", {{"width", 30.0}}}}}, {"grains", 600}, {"fill", {{"surface_height", 10.0}, {"wall_s", 5.0}}},
                            {"flow_rate", {4.0, 5.0, 3.0}}, {"t_end", 50.0}, {"orifices", 3}, {"jams", 4},
                            {"drop", 10.0}, {"wall_s", 20.0}, {"threads", 2}};
  std::ofstream(dir / "summary.json") << summary.dump();
  std::ofstream mix(dir / "mixing.csv");
  mix << "t,drop,M,M_z4\n";
  for (int i = 0; i <= 100; ++i) mix << i * 0.5 << "," << i * 0.1 << "," << i * 0.01 << "," << i * 0.01 << "\n";
  mix.close();
  std::ofstream ef(dir / "efflux.csv");
  ef << "t,id,orifice,color,x_exit\n";
  for (int i = 0; i < 40; ++i) ef << i << "," << i << ",1,0,5\n";
  ef.close();
  const auto m = measure_run(dir.string(), 10.0);
  EXPECT_NEAR(m["flow_rate"].get<double>(), 6.0, 1e-12);        // 12 / 2 d^2/tau
  EXPECT_NEAR(m["M_mean"].get<double>(), 0.5, 1e-6);            // mean of drop/10 over [0, 10]
  EXPECT_NEAR(m["M_end"].get<double>(), 0.9, 1e-6);             // over [8, 10]
  EXPECT_NEAR(m["jam_rate"].get<double>(), 4.0 / (3 * 50), 1e-12);
  EXPECT_NEAR(m["avalanche"].get<double>(), 10.0, 1e-12);
  EXPECT_NEAR(m["cost_per_drop"].get<double>(), 4.0, 1e-12);     // 20 s x 2 threads / 10 d
  // A run that stopped short of the window has no M values, rather than wrong ones.
  EXPECT_FALSE(measure_run(dir.string(), 20.0).contains("M_mean"));
  // A straight ramp has no steady state by the paper's rule: no M_s.
  EXPECT_FALSE(m.contains("M_s"));
  // M = 0.2 (1 - exp(-drop)) levels off by drop ~ 4 of 10: M_s is its plateau, within the rule's
  // bias (the window starts where the rise has decayed to 1 %: M_s sits ~0.5 % below 0.2).
  std::ofstream flat(dir / "mixing.csv");
  flat << "t,drop,M,M_z4\n";
  for (int i = 0; i <= 100; ++i) {
    const double M = 0.2 * (1.0 - std::exp(-i * 0.1));
    flat << i * 0.5 << "," << i * 0.1 << "," << M << "," << M << "\n";
  }
  flat.close();
  const auto f = measure_run(dir.string(), 10.0);
  ASSERT_TRUE(f.contains("M_s")) << f.dump();
  EXPECT_NEAR(f["M_s"].get<double>(), 0.2, 0.01 * 0.2);
}

// A silo small enough for CI: two orifices, ~200 grains, soft.
const std::string kTiny = R"(name = "tiny_ladder"
[silo]
orifices = 2
orifice_width = 3.0
spacing = 6.0
edge = 3.0
thickness = 3.0
fill_height = 8.0
[contact]
kn = 2e4
[integration]
duration = 8.0
[mixing]
heights = [3.0]
box_width = 6.0
[fill]
ke_threshold = 1e-4
[observe]
snapshots = false
)";

TEST(Observe, OnlyWhatIsObservedIsComputed) {
  const fs::path dir = jamix::test::scratch_dir("observe");
  fs::remove_all(dir);
  RunConfig c;
  c.quiet = true;
  std::ostringstream log;
  auto run = [&](const std::string& name, const std::vector<std::string>& set) {
    c.out = (dir / name).string();
    EXPECT_EQ(run_scene(parse_scene(kTiny, "tiny.toml", set), c, log), 0);
    std::ifstream in(dir / name / "summary.json");
    nlohmann::json j;
    in >> j;
    return j;
  };
  const auto none = run("none", {"observe.events=false", "observe.mixing=false", "silo.feed=\"multipass\"",
                                 "observe.passes=false"});
  EXPECT_EQ(none["jam_checks"].get<int>(), 0);  // no arch graphs at all
  EXPECT_FALSE(fs::exists(dir / "none" / "mixing.csv"));
  EXPECT_FALSE(fs::exists(dir / "none" / "passes.csv"));
  EXPECT_FALSE(fs::exists(dir / "none" / "snapshots"));
  EXPECT_FALSE(fs::exists(dir / "none" / "pictures"));
  EXPECT_TRUE(fs::exists(dir / "none" / "efflux.csv"));
  const auto all = run("all", {"silo.feed=\"multipass\"", "observe.snapshots=true"});
  EXPECT_GT(all["jam_checks"].get<int>(), 0);
  EXPECT_TRUE(fs::exists(dir / "all" / "mixing.csv"));
  EXPECT_TRUE(fs::exists(dir / "all" / "passes.csv"));
  EXPECT_TRUE(fs::exists(dir / "all" / "snapshots"));
}

TEST(FidelityStudy, RunsTheLadderAndWritesTheTable) {
  const fs::path dir = jamix::test::scratch_dir("fidelity_study");
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "tiny.toml") << kTiny;
  FidelityDef def;
  def.scene = (dir / "tiny.toml").string();
  def.out = (dir / "out").string();
  def.seeds = {1, 2};
  def.levels = {"paper", "soft_2e4", "kinematic", "map"};
  // The paper's stiffness is estimated above this budget (skipped, with the reason) and soft_2e4 below it: the
  // 20 s that split them at the old planning speed of 3e6 grain-steps/s, scaled to the present one.
  def.budget_s = 20.0 * 3e6 / jamix::study::kPlanningSpeed;
  def.run.quiet = true;
  std::ostringstream log;
  ASSERT_EQ(fidelity_study(def, log), 0) << log.str();
  std::ifstream in(dir / "out" / "fidelity.json");
  nlohmann::json t;
  in >> t;
  EXPECT_EQ(t["reference"], "soft_2e4");
  std::map<std::string, nlohmann::json> by;
  for (const auto& l : t["levels"]) by[l["name"]] = l;
  EXPECT_EQ(by["paper"]["status"], "skipped");
  EXPECT_NE(by["paper"]["why"].get<std::string>().find("--budget"), std::string::npos);
  EXPECT_EQ(by["map"]["status"], "skipped");
  ASSERT_EQ(by["kinematic"]["status"], "ran") << by["kinematic"].dump();
  EXPECT_EQ(by["kinematic"]["runs"], 2);
  const auto& kf = by["kinematic"]["observables"]["flow_rate"];
  // The kinematic model is fitted to the reference's flow rate, so its error is small; it has an uncertainty.
  // Bound: 4 of its own uncertainties (2 runs of 8 tau each: about 5-7 % of sampling noise), or
  // 0.15 where that is larger.
  EXPECT_LT(std::fabs(kf["error"].get<double>()), std::max(0.15, 4.0 * kf["error_err"].get<double>())) << kf.dump();
  EXPECT_TRUE(kf["error_err"].is_number());
  // M is compared over 95 % of the reference's least drop (the scene runs for a duration).
  EXPECT_TRUE(by["kinematic"]["observables"]["M_mean"]["error"].is_number()) << by["kinematic"].dump();
  for (const char* level : {"soft_2e4", "kinematic"})  // measured; compared in the table, not here
    EXPECT_GT(by[level]["cost_per_drop"]["value"].get<double>(), 0.0) << level;
  EXPECT_TRUE(fs::exists(dir / "out" / "fidelity.md"));
  EXPECT_TRUE(fs::exists(dir / "out" / "fidelity.png"));
  // A second call finds every run finished and only rewrites the table.
  const auto stamp = fs::last_write_time(dir / "out" / "soft_2e4" / "seed1" / "summary.json");
  ASSERT_EQ(fidelity_study(def, log), 0);
  EXPECT_EQ(fs::last_write_time(dir / "out" / "soft_2e4" / "seed1" / "summary.json"), stamp);
}

// The smallest multipass silo the map learns from (scenes/tiny_multipass.toml,
// docs/mapping.md), shortened to 70 tau: about seven passes per grain.
const std::string kTinyMultipass = R"(name = "tiny_multipass"
[silo]
orifices = 3
orifice_width = 5.0
spacing = 8.0
edge = 5.0
thickness = 0.0
fill_height = 8.0
feed = "multipass"
[contact]
kn = 2e4
[integration]
duration = 70.0
[fill]
ke_threshold = 1e-4
[mixing]
heights = [3.0]
box_width = 8.0
[output]
picture_width = 200
)";

TEST(FidelityStudy, MapLevelOnAMultipassScene) {
  const fs::path dir = jamix::test::scratch_dir("fidelity_multipass");
  fs::remove_all(dir);
  fs::create_directories(dir);
  std::ofstream(dir / "tiny.toml") << kTinyMultipass;
  FidelityDef def;
  def.scene = (dir / "tiny.toml").string();
  def.out = (dir / "out").string();
  def.seeds = {1, 2};
  def.levels = {"soft_2e4", "kinematic", "map"};
  def.run.quiet = true;
  std::ostringstream log;
  ASSERT_EQ(fidelity_study(def, log), 0) << log.str();
  nlohmann::json t;
  std::ifstream(dir / "out" / "fidelity.json") >> t;
  ASSERT_EQ(t["reference"], "soft_2e4");
  const int N = t["window_cycles"].get<int>();
  // N is the last cycle both reference runs resolve, and the map needs one after its learning passes 2..3.
  ASSERT_GT(N, kMapLearnPasses + 1) << t.dump();
  std::map<std::string, nlohmann::json> by;
  for (const auto& l : t["levels"]) by[l["name"]] = l;
  ASSERT_EQ(by["map"]["status"], "ran") << by["map"].dump();
  EXPECT_EQ(by["map"]["runs"], 2);
  // The reference's M_cycle is M after pass N of each of its runs, as mixing_per_cycle measures it.
  const auto& ref = by["soft_2e4"]["observables"]["M_cycle"];
  const double M1 = mixing_per_cycle((dir / "out" / "soft_2e4" / "seed1").string(), N).M.at(N);
  const double M2 = mixing_per_cycle((dir / "out" / "soft_2e4" / "seed2").string(), N).M.at(N);
  EXPECT_NEAR(ref["value"].get<double>(), 0.5 * (M1 + M2), 1e-12);
  // After N >= 3 cycles the grains have mixed: M rose from 0 (unmixed; mapping::mixing_index).
  EXPECT_GT(ref["value"].get<double>(), 0.05);
  // The map predicts the reference's M after N cycles within 3 of its uncertainties plus 0.05
  // (docs/mapping.md: within 2.4 standard errors per cycle on this silo).
  const auto& mc = by["map"]["observables"]["M_cycle"];
  ASSERT_TRUE(mc["error"].is_number() && mc["error_err"].is_number()) << mc.dump();
  EXPECT_LT(std::fabs(mc["error"].get<double>()), 3.0 * mc["error_err"].get<double>() + 0.05) << mc.dump();
  // The prediction starts from the DEM's state after pass 3, the last it learned from (so every
  // predicted cycle is out of sample), and a map that moved nothing would keep M at the DEM's M(3).
  nlohmann::json m1;
  std::ifstream(dir / "out" / "map" / "seed1" / "map_level.json") >> m1;
  const auto M_ref_run = m1["M_reference_run"].get<std::vector<double>>();
  EXPECT_EQ(m1["start_cycle"].get<int>(), kMapLearnPasses + 1);
  EXPECT_TRUE(m1["M_per_cycle"].at(kMapLearnPasses).is_null());
  EXPECT_GT(m1["M_cycle"].get<double>(), M_ref_run.at(kMapLearnPasses + 1) + 0.02) << m1.dump();
  // The kinematic model writes passes too, so it has an M_cycle; every level has a cost per cycle
  // (how the costs compare is the table's figure, docs/fidelity.md, never a test's).
  EXPECT_TRUE(by["kinematic"]["observables"]["M_cycle"]["value"].is_number()) << by["kinematic"].dump();
  for (const char* level : {"soft_2e4", "kinematic", "map"})
    EXPECT_GT(by[level]["cost_per_cycle"]["value"].get<double>(), 0.0) << level;
  // The map is measured but never chosen to run a scene (it predicts from a DEM run's passes).
  // (With the kinematic level out of the table, the map is the only cheaper level and within this tolerance.)
  Scene s = parse_scene(kTinyMultipass + "[observe]\ntolerance = {M_cycle = 1.0}\n", "s.toml");
  nlohmann::json without_kinematic = t;
  without_kinematic["levels"] = nlohmann::json::array();
  for (const auto& l : t["levels"])
    if (l["name"] != "kinematic") without_kinematic["levels"].push_back(l);
  const FidelityChoice c = choose_fidelity(s, without_kinematic);
  EXPECT_EQ(c.level, "soft_2e4") << c.why;
  EXPECT_NE(c.why.find("map: measured, but it cannot run a scene alone"), std::string::npos) << c.why;
  EXPECT_THROW(scene_at_level(s, "map"), jamix::InputError);
  const std::string md = [&] {
    std::ifstream in(dir / "out" / "fidelity.md");
    return std::string(std::istreambuf_iterator<char>(in), {});
  }();
  EXPECT_NE(md.find("cost [s/cycle]"), std::string::npos);
}

}  // namespace
