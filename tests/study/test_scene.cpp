// Scenes: defaults, the shipped files, and errors that name the key, the value
// and what is allowed (with a suggestion for a misspelt key).
#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "jamix/dem/errors.hpp"
#include "jamix/dem/particles.hpp"
#include "jamix/dem/time_step.hpp"
#include "jamix/study/run/scene.hpp"

namespace {

using jamix::study::parse_scene;
using jamix::study::Scene;

const std::string kMinimal = "[integration]\nduration = 5.0\n";

std::string error_of(const std::string& toml) {
  try {
    parse_scene(toml, "test.toml");
  } catch (const jamix::InputError& e) {
    return e.what();
  }
  return "";
}

TEST(Scene, EveryKeyHasADefault) {
  const Scene s = parse_scene(kMinimal, "test.toml");
  EXPECT_EQ(s.silo.geometry.orifices, 5);
  EXPECT_EQ(s.silo.geometry.orifice_width, 3.0);
  EXPECT_EQ(s.silo.geometry.spacing, 15.0);
  EXPECT_EQ(s.silo.geometry.width(), 105.0);  // the paper's controlled silo
  EXPECT_EQ(s.contact.mu, 0.5);
  EXPECT_EQ(s.run.feed, jamix::dem::FeedMode::SinglePass);
  EXPECT_FALSE(s.dt.has_value());  // "auto"
  // "auto": t_c / 50 for two of the lightest grains (d = 0.85, m = 0.85^3, m_eff = m/2) at k_n = 2e5.
  const double meff = 0.5 * 0.85 * 0.85 * 0.85;
  EXPECT_NEAR(s.time_step(), M_PI / std::sqrt(2e5 / meff - 0.25 * 50.0 * 50.0) / 50.0, 1e-15);
}

// integration.duration and integration.drop are alternatives: --set of one
// replaces the other as the file gives it; both from --set is an error.
TEST(Scene, SettingDurationReplacesTheFilesDropAndTheReverse) {
  const std::string by_drop = "[integration]\ndrop = 800.0\n";
  const Scene a = parse_scene(by_drop, "test.toml", {"integration.duration=320"});
  EXPECT_EQ(a.duration, 320.0);
  EXPECT_FALSE(a.drop.has_value());
  const Scene b = parse_scene(kMinimal, "test.toml", {"integration.drop=40"});
  EXPECT_EQ(b.drop, 40.0);
  EXPECT_FALSE(b.duration.has_value());
  // Must fail: both given on the command line.
  try {
    parse_scene(by_drop, "test.toml", {"integration.duration=320", "integration.drop=40"});
    FAIL() << "duration and drop both accepted";
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("both set"), std::string::npos) << e.what();
  }
}

TEST(Scene, UnknownKeyIsNamedWithTheNearestValidOne) {
  const std::string e = error_of(kMinimal + "[contact]\nkn_ = 2e5\n");
  EXPECT_NE(e.find("test.toml:4"), std::string::npos) << e;
  EXPECT_NE(e.find("unknown key 'contact.kn_'"), std::string::npos) << e;
  EXPECT_NE(e.find("did you mean 'contact.kn'"), std::string::npos) << e;
  const std::string s = error_of(kMinimal + "[contcat]\nkn = 2e5\n");
  EXPECT_NE(s.find("unknown section [contcat] (did you mean [contact]?)"), std::string::npos) << s;
  const std::string far = error_of(kMinimal + "[silo]\nzebra = 1\n");
  EXPECT_NE(far.find("unknown key 'silo.zebra'"), std::string::npos) << far;
  EXPECT_EQ(far.find("did you mean"), std::string::npos) << far;  // nothing close: no suggestion
}

// The "auto" step is t_c / steps_per_collision of the lightest pair (two
// 0.85 d grains at the default polydispersity): exact, from time_step.hpp.
TEST(Scene, StepsPerCollisionSetsTheAutomaticStep) {
  const Scene fine = parse_scene(kMinimal, "s.toml");
  const Scene coarse = parse_scene("[integration]\nduration = 5.0\nsteps_per_collision = 20\n", "s.toml");
  const double m = jamix::dem::grain_mass(fine.silo.smallest_diameter(), jamix::dem::Dimension::Three);
  const double tc = jamix::dem::collision_time(fine.contact, 0.5 * m);
  EXPECT_DOUBLE_EQ(fine.time_step(), tc / 50.0);
  EXPECT_DOUBLE_EQ(coarse.time_step(), tc / 20.0);
  // Recorded when it is not the default (and the resolved step always).
  EXPECT_FALSE(fine.to_json()["integration"].contains("steps_per_collision"));
  EXPECT_EQ(coarse.to_json()["integration"]["steps_per_collision"], 20.0);
  EXPECT_DOUBLE_EQ(coarse.to_json()["integration"]["dt"].get<double>(), tc / 20.0);
  EXPECT_NE(fine.fill_hash(), coarse.fill_hash());  // another step fills another silo
}

TEST(Scene, WrongTypeOrValueNamesKeyValueAndAllowed) {
  std::string e = error_of(kMinimal + "[contact]\nkn = \"soft\"\n");
  EXPECT_NE(e.find("contact.kn = \"soft\": must be a number"), std::string::npos) << e;
  e = error_of(kMinimal + "[silo]\nfeed = \"multi-pass\"\n");
  EXPECT_NE(e.find("silo.feed = \"multi-pass\": must be one of \"single-pass\", \"multipass\", \"none\""),
            std::string::npos) << e;
  EXPECT_NE(e.find("did you mean \"multipass\""), std::string::npos) << e;
  e = error_of(kMinimal + "[contact]\nkn = -5\n");
  EXPECT_NE(e.find("contact.kn = -5"), std::string::npos) << e;
  e = error_of(kMinimal + "[contact]\nmu = -0.2\n");
  EXPECT_NE(e.find("contact.mu = -0.2"), std::string::npos) << e;
  e = error_of(kMinimal + "[silo]\norifices = 2.5\n");
  EXPECT_NE(e.find("silo.orifices = 2.5: must be a whole number"), std::string::npos) << e;
  e = error_of("[integration]\nduration = 5.0\ndt = 0.01\n");
  EXPECT_NE(e.find("integration.dt = 0.01 tau exceeds the stability bound"), std::string::npos) << e;
  EXPECT_NE(e.find("k_n = 200000"), std::string::npos) << e;
  e = error_of("[integration]\nduration = 5.0\ndt = 1e-4\nsteps_per_collision = 25\n");
  EXPECT_NE(e.find("integration.steps_per_collision"), std::string::npos) << e;
  EXPECT_NE(e.find("cannot be given with a numeric dt"), std::string::npos) << e;
  e = error_of("[integration]\nduration = 5.0\nsteps_per_collision = 3\n");
  EXPECT_NE(e.find("integration.steps_per_collision = 3: must lie in [5, 10000]"), std::string::npos) << e;
  e = error_of(kMinimal + "[silo]\nfeed = \"multipass\"\nfeed_color = \"orifice\"\n");
  EXPECT_NE(e.find("silo.feed_color"), std::string::npos) << e;
  EXPECT_NE(e.find("single-pass feed"), std::string::npos) << e;
  e = error_of(kMinimal + "[silo]\nband_layout = \"centred\"\n");
  EXPECT_NE(e.find("silo.band_layout"), std::string::npos) << e;
  EXPECT_NE(e.find("did you mean \"centered\""), std::string::npos) << e;
  EXPECT_EQ(parse_scene(kMinimal + "[silo]\nfeed_color = \"lowest\"\n", "l.toml").run.feed_color,
            jamix::dem::FeedColor::Lowest);
  e = error_of(kMinimal + "[silo]\nfeed_color = \"orifices\"\n");
  EXPECT_NE(e.find("did you mean \"orifice\""), std::string::npos) << e;
  e = error_of("[integration]\nduration = 5.0\ndrop = 10\n");
  EXPECT_NE(e.find("both set"), std::string::npos) << e;
  e = error_of("[silo]\nfill_height = 20\n");
  EXPECT_NE(e.find("give duration (tau) or drop (d)"), std::string::npos) << e;
  e = error_of("not = [valid");
  EXPECT_NE(e.find("not valid TOML"), std::string::npos) << e;
}

TEST(Scene, GeometryAndProtocolAreCheckedBeforeAnythingRuns) {
  std::string e = error_of(kMinimal + "[silo]\nspacing = 3.5\n");
  EXPECT_NE(e.find("silo.spacing = 3.5"), std::string::npos) << e;
  e = error_of(kMinimal + "[silo]\norifice_width = 0.9\n");
  EXPECT_NE(e.find("silo.orifice_width = 0.9"), std::string::npos) << e;
  e = error_of(kMinimal + "[silo]\nthickness = 1.0\n");
  EXPECT_NE(e.find("silo.thickness = 1"), std::string::npos) << e;
  e = error_of(kMinimal + "[silo]\nfill_height = 2.0\n[observe]\nmixing = false\n");
  EXPECT_NE(e.find("silo.fill_height = 2"), std::string::npos) << e;
  e = error_of("[silo]\norifices = 3\n[protocol]\nkind = \"controlled\"\nT = 5\n");
  EXPECT_NE(e.find("names orifice 4: the silo has orifices 1 to 3"), std::string::npos) << e;
  e = error_of(kMinimal + "[mixing]\nheights = [4, 200]\n");
  EXPECT_NE(e.find("mixing.heights contains 200 d"), std::string::npos) << e;
  // What the mixing meter refused only after the fill (hours into a paper-size run).
  e = error_of(kMinimal + "[mixing]\nbox_width = -5\n");
  EXPECT_NE(e.find("mixing.box_width = -5"), std::string::npos) << e;
  e = error_of(kMinimal + "[mixing]\nbox_height = 0\n");
  EXPECT_NE(e.find("mixing.box_height = 0"), std::string::npos) << e;
  e = error_of("[silo]\norifices = 1\n[integration]\nduration = 1\n");
  EXPECT_NE(e.find("silo.orifices = 1"), std::string::npos) << e;
  EXPECT_NE(e.find("needs at least 2 orifices"), std::string::npos) << e;
  EXPECT_EQ(error_of("[silo]\norifices = 1\n[integration]\nduration = 1\n[observe]\nmixing = false\n"), "");
  e = error_of(kMinimal + "[protocol]\nkind = \"schedule\"\nschedule = [{time = 1, orifice = 2, action = \"shut\"}]\n");
  EXPECT_NE(e.find("protocol.schedule.action = \"shut\""), std::string::npos) << e;
}

// Integers are range-checked before they are narrowed to int, and a
// fraction where a whole number is due is an error: 4294967298 orifices ran
// 2, 4294967297 switches gave 1, a picture 4294967396 px wide 100 px, and
// switch_orifices = [2.7, 1.2] became [2, 1] (issue 17, item 7).
TEST(Scene, IntegersOutOfRangeOrNotWholeAreNamedNeverWrapped) {
  const std::string controlled = kMinimal + "[protocol]\nkind = \"controlled\"\nT = 5\n";
  std::string e = error_of(kMinimal + "[silo]\norifices = 4294967298\n");
  EXPECT_NE(e.find("test.toml:4: silo.orifices = 4294967298: must be a whole number in [1, 2147483647]"),
            std::string::npos) << e;
  e = error_of(controlled + "switches = 4294967297\n");
  EXPECT_NE(e.find("test.toml:6: protocol.switches = 4294967297: must be a whole number in [1, 2147483647]"),
            std::string::npos) << e;
  e = error_of(kMinimal + "[output]\npicture_width = 4294967396\n");
  EXPECT_NE(e.find("output.picture_width = 4294967396: must be a whole number in [100, 8000]"), std::string::npos) << e;
  e = error_of(controlled + "switch_orifices = [2.7, 1.2]\n");
  EXPECT_NE(e.find("test.toml:6: protocol.switch_orifices = [2.7, 1.2]: must be an array of whole numbers"),
            std::string::npos) << e;
  e = error_of(controlled + "switch_orifices = [2, 4294967298]\n");
  EXPECT_NE(e.find("protocol.switch_orifices = [2, 4294967298]: must be an array of whole numbers in [1, 2147483647]"),
            std::string::npos) << e;
  e = error_of(kMinimal + "[protocol]\nkind = \"schedule\"\nschedule = [{time = 1, orifice = 4294967298}]\n");
  EXPECT_NE(e.find("protocol.schedule.orifice = 4294967298: must be a whole number in [1, 2147483647]"),
            std::string::npos) << e;
  // Must pass: whole numbers in range are read as given.
  const Scene s = parse_scene(controlled + "switch_orifices = [1, 3]\nswitches = 6\n[output]\npicture_width = 8000\n",
                              "test.toml");
  EXPECT_EQ(s.protocol.switch_orifices, (std::vector<int>{1, 3}));
  EXPECT_EQ(s.protocol.switches, 6);
  EXPECT_EQ(s.output.picture_width, 8000);
}

// Values that mean nothing are refused where the file gives them (issue 17, item 8).
TEST(Scene, ValuesThatMeanNothingAreRefused) {
  const std::string schedule = kMinimal + "[protocol]\nkind = \"schedule\"\n";
  std::string e = error_of(kMinimal + "[protocol]\nkind = \"controlled\"\nT = 5\nswitch_orifices = [1, 1]\n");
  EXPECT_NE(e.find("test.toml:6: protocol.switch_orifices = [1, 1]: must name two different orifices"),
            std::string::npos) << e;
  e = error_of(schedule + "schedule = [{time = -5, orifice = 2}]\n");
  EXPECT_NE(e.find("test.toml:5: protocol.schedule.time = -5: must be >= 0"), std::string::npos) << e;
  e = error_of(schedule + "schedule = [{drop = -1, orifice = 2}]\n");
  EXPECT_NE(e.find("protocol.schedule.drop = -1: must be >= 0"), std::string::npos) << e;
  for (const char* v : {"0", "-1"}) {
    e = error_of(kMinimal + "[output]\ncheckpoint_every = " + v + "\n");
    EXPECT_NE(e.find(std::string("test.toml:4: output.checkpoint_every = ") + v + ": must be > 0"),
              std::string::npos) << e;
  }
  e = error_of(kMinimal + "[output]\nsnapshot_every = -1\n");
  EXPECT_NE(e.find("output.snapshot_every = -1: must be >= 0"), std::string::npos) << e;
  e = error_of(kMinimal + "[output]\npicture_every = -1\n");
  EXPECT_NE(e.find("output.picture_every = -1: must be >= 0"), std::string::npos) << e;
  // Must pass: 0 keeps its meaning (first and last only) and a schedule at t = 0 is allowed.
  EXPECT_EQ(error_of(schedule + "schedule = [{time = 0, orifice = 2}]\n[output]\nsnapshot_every = 0\n"
                                "picture_every = 0\ncheckpoint_every = 0.5\n"),
            "");
}

TEST(Scene, ShippedScenesParse) {
  const std::filesystem::path dir = std::filesystem::path(JAMIX_SOURCE_DIR) / "scenes";
  int n = 0;
  for (const auto& f : std::filesystem::directory_iterator(dir)) {
    if (f.path().extension() != ".toml") continue;
    EXPECT_NO_THROW(jamix::study::read_scene_file(f.path().string())) << f.path();
    ++n;
  }
  EXPECT_GE(n, 4);  // quickstart, controlled, random, multipass at least
  const Scene random = jamix::study::read_scene_file((dir / "random.toml").string());
  EXPECT_DOUBLE_EQ(random.silo.geometry.width(), 74.5);  // the paper's L for the random mechanism
  // The width is a calibration (docs/jamming.md): a clear gap inside the window
  // where jamix's jam and unjam rates cross, between jamming out (2.2 d) and
  // hardly jamming (2.4 d), with the jam statistics' warm-up.
  EXPECT_GT(random.silo.geometry.orifice_width, 2.2);
  EXPECT_LT(random.silo.geometry.orifice_width, 2.4);
  EXPECT_GT(random.jamming.warmup, 0.0);
}

TEST(Scene, BuiltInQuickstartIsTheShippedFile) {
  Scene file = jamix::study::read_scene_file(std::string(JAMIX_SOURCE_DIR) + "/scenes/quickstart.toml");
  Scene builtin = jamix::study::quickstart_scene();
  auto a = file.to_json(), b = builtin.to_json();
  a.erase("source"), b.erase("source");
  EXPECT_EQ(a, b);
}

TEST(Scene, FillHashFollowsOnlyWhatDeterminesTheFill) {
  const Scene base = parse_scene(kMinimal, "a.toml");
  const Scene other_feed = parse_scene(kMinimal + "[silo]\nfeed = \"none\"\n[protocol]\nkind = \"random\"\n", "b.toml");
  const Scene other_kn = parse_scene(kMinimal + "[contact]\nkn = 2e4\n", "c.toml");
  const Scene other_seed = parse_scene("seed = 2\n" + kMinimal, "d.toml");
  EXPECT_EQ(base.fill_hash(), other_feed.fill_hash());
  EXPECT_NE(base.fill_hash(), other_kn.fill_hash());
  EXPECT_NE(base.fill_hash(), other_seed.fill_hash());
  // The band layout colours the fill's grains, so it is part of the key; the
  // default is not written, so scenes from before the key keep their fills.
  const Scene contiguous = parse_scene(kMinimal + "[silo]\nband_layout = \"contiguous\"\n", "e.toml");
  const Scene centered = parse_scene(kMinimal + "[silo]\nband_layout = \"centered\"\n", "f.toml");
  EXPECT_EQ(base.fill_hash(), contiguous.fill_hash());
  EXPECT_FALSE(base.to_json()["silo"].contains("band_layout"));
  EXPECT_NE(base.fill_hash(), centered.fill_hash());
  EXPECT_EQ(centered.to_json()["silo"]["band_layout"], "centered");
}

TEST(Scene, OverridesFromTheCommandLine) {
  const Scene s = parse_scene(kMinimal, "a.toml", {"silo.orifice_width=4", "silo.feed=\"none\"", "seed=9"});
  EXPECT_EQ(s.silo.geometry.orifice_width, 4.0);
  EXPECT_EQ(s.run.feed, jamix::dem::FeedMode::None);
  EXPECT_EQ(s.seed, 9u);
  try {
    parse_scene(kMinimal, "a.toml", {"silo.orifice_widht=4"});
    FAIL();
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("did you mean 'silo.orifice_width'"), std::string::npos) << e.what();
  }
  EXPECT_THROW(parse_scene(kMinimal, "a.toml", {"silo.feed=none"}), jamix::InputError);  // strings need quotes
  EXPECT_THROW(parse_scene(kMinimal, "a.toml", {"orifice_width"}), jamix::InputError);   // no value
}

TEST(Scene, EditDistance) {
  EXPECT_EQ(jamix::study::edit_distance("kn", "kn"), 0);
  EXPECT_EQ(jamix::study::edit_distance("kn_", "kn"), 1);
  EXPECT_EQ(jamix::study::edit_distance("contcat", "contact"), 2);
}

}  // namespace
