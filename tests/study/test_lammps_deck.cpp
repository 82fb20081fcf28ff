// The scene in LAMMPS and back (study/models/lammps_export.hpp, lammps_ingest.hpp).
// Without LAMMPS: the deck's text for a controlled protocol and a schedule
// holds the valve toggles; a hand-made LAMMPS run folder ingests into the
// efflux and mixing worked out by hand; a dump without the colour column is
// refused by name. With `lmp` on PATH (else skipped, saying so): a tiny
// single-pass controlled scene and a tiny multipass one are exported, run in
// LAMMPS for 4 tau and ingested, and the physics of the deck is checked.
#include <fmt/format.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <set>
#include <sstream>

#include "jamix/arches/jamstats.hpp"
#include "jamix/dem/errors.hpp"
#include "jamix/dem/silo.hpp"
#include "jamix/dem/silo_builder.hpp"
#include "jamix/dem/snapshot.hpp"
#include "jamix/study/analysis/steady_state.hpp"
#include "jamix/study/models/lammps_export.hpp"
#include "jamix/study/models/lammps_ingest.hpp"
#include "jamix/study/run/run.hpp"
#include "jamix/study/run/scene.hpp"
#include "scratch.hpp"

namespace {

namespace fs = std::filesystem;
using jamix::study::Scene;

std::string data(const std::string& name) { return std::string(JAMIX_TEST_DATA_DIR) + "/lammps_deck/" + name; }

std::string file_text(const std::vector<std::pair<std::string, std::string>>& files, const std::string& name) {
  for (const auto& [n, text] : files)
    if (n == name) return text;
  ADD_FAILURE() << "the deck has no file " << name;
  return "";
}

bool contains(const std::string& text, const std::string& what) { return text.find(what) != std::string::npos; }

TEST(LammpsDeck, ControlledProtocolTogglesTheValvesOnTheMeanDrop) {
  const Scene scene = jamix::study::read_scene_file(data("single_pass_controlled.toml"));
  const jamix::study::LammpsExportDef def;
  const auto plan = jamix::study::lammps_deck_plan(scene, def);
  EXPECT_EQ(plan.check_steps, 100);  // output.sample_every 0.02 tau / dt 2e-4
  const auto files = jamix::study::lammps_deck_files(scene, plan, def);
  // Period 0 (Controller::start): the second switch orifice open, the first closed.
  const std::string start = file_text(files, "protocol_start.in");
  EXPECT_LT(start.find("include         open_2.in"), start.find("include         close_1.in")) << start;
  // Each check: a switch once floor(drop / T) passes the period, at most one per check, never past `switches`.
  EXPECT_TRUE(contains(file_text(files, "protocol.in"), "$(floor(v_drop/0.10000000000000001)) > ${period} && "
                                                          "$(v_period+1) < 14"))
      << file_text(files, "protocol.in");
  const std::string sw = file_text(files, "switch.in");
  EXPECT_TRUE(contains(sw, "variable        period equal $(v_period+1)")) << sw;
  EXPECT_TRUE(contains(sw, "\"include open_2.in\" \"include close_1.in\" else \"include open_1.in\" \"include close_2.in\""))
      << sw;
  // Closing freezes the free grains of the valve region, at rest; opening releases them.
  const std::string close1 = file_text(files, "close_1.in");
  EXPECT_TRUE(contains(close1, "group           vpick region valve_1")) << close1;
  EXPECT_TRUE(contains(close1, "group           v_1 intersect vpick free")) << close1;
  EXPECT_TRUE(contains(close1, "velocity        v_1 set 0 0 0 units box")) << close1;
  EXPECT_TRUE(contains(close1, "include         held.in")) << close1;
  EXPECT_TRUE(contains(file_text(files, "open_1.in"), "group           v_1 clear"));
  EXPECT_TRUE(contains(file_text(files, "held.in"), "group           held union held v_1"));
  // The mean drop grows at every check by <-v_z> times the interval; the protocol follows it.
  const std::string check = file_text(files, "check.in");
  EXPECT_LT(check.find("variable        drop equal $(v_drop+v_vzmean*v_chunk_t)"), check.find("include         protocol.in"));
  EXPECT_TRUE(contains(file_text(files, "in.silo"), "variable        chunk_t equal 0.02")) << file_text(files, "in.silo");
  // <-v_z> is a mean over the grains on the pile (type 1) above the floor, in its speeds and in
  // its count: a pour still falling is in neither (jamix has none; docs/validation.md, section 4).
  EXPECT_TRUE(contains(file_text(files, "in.silo"), "variable        mvz atom \"-vz*(z>0)*(type==1)\"\n"
                                                    "variable        above atom \"(z>0)*(type==1)\""));
}

TEST(LammpsDeck, ScheduleEntriesActOnTheirTimeOrDrop) {
  Scene scene = jamix::study::read_scene_file(data("single_pass_controlled.toml"));
  scene.protocol = {};
  scene.protocol.kind = jamix::study::ProtocolKind::Schedule;
  jamix::study::ScheduleEntry close2, open2;
  close2.time = 1.5;
  close2.orifice = 2;
  open2.drop = 0.8;
  open2.orifice = 2;
  open2.open = true;
  scene.protocol.schedule = {close2, open2};
  const jamix::study::LammpsExportDef def;
  const auto files = jamix::study::lammps_deck_files(scene, jamix::study::lammps_deck_plan(scene, def), def);
  const std::string p = file_text(files, "protocol.in");
  EXPECT_TRUE(contains(p, "\"${sdone_0} == 0 && $(time) >= 1.4999999989999999\" then \"variable sdone_0 equal 1\" \"include close_2.in\""))
      << p;
  EXPECT_TRUE(contains(p, "\"${sdone_1} == 0 && ${drop} >= 0.80000000000000004\" then \"variable sdone_1 equal 1\" "
                          "\"include open_2.in\""))
      << p;
}

TEST(LammpsDeck, ACheckIntervalLongEnoughToLoseLeaversIsRefused) {
  const Scene scene = jamix::study::read_scene_file(data("single_pass_controlled.toml"));
  jamix::study::LammpsExportDef def;
  def.check_every = 0.5;  // a leaver falls through the 3 d fall zone in less (it leaves at ~2 d/tau and accelerates)
  try {
    jamix::study::lammps_deck_plan(scene, def);
    FAIL() << "a 0.5 tau check interval was accepted";
  } catch (const jamix::InputError& e) {
    EXPECT_TRUE(contains(e.what(), "the check interval is 0.5 tau: at most 0.25 tau")) << e.what();
  }
}

// A hand-made run of a deck: the walls and floor of the scene's silo, a few
// grains placed by hand, two leavers and the frames around them.
struct HandRun {
  Scene scene;
  fs::path dir;
  jamix::dem::Snapshot walls;
};

jamix::dem::Snapshot frame(const jamix::dem::Snapshot& walls, long long step,
                           const std::vector<std::tuple<std::int64_t, double, double, int>>& grains) {
  jamix::dem::Snapshot s = walls;
  s.timestep = step;
  s.has_color = true;
  s.has_velocity = true;
  for (const auto& [id, x, z, color] : grains) {
    s.id.push_back(id);
    s.type.push_back(1);
    s.position.emplace_back(x, 1.5, z);
    s.radius.push_back(0.5);
    s.velocity.emplace_back(0.0, 0.0, 0.0);
    s.color.push_back(color);
  }
  return s;
}

// The deck's dump format: the colour is the custom property i_color.
std::string as_deck_dump(const jamix::dem::Snapshot& s, bool with_color = true) {
  std::ostringstream out;
  jamix::dem::write_lammps_dump(out, s);
  std::string text = out.str();
  const std::string from = " vx vy vz color\n";
  text.replace(text.find(from), from.size(), with_color ? " vx vy vz i_color\n" : " vx vy vz\n");
  if (!with_color) {  // drop the last column of every atom row
    std::istringstream in(text);
    std::ostringstream cut;
    bool atoms = false;
    for (std::string line; std::getline(in, line);) {
      if (atoms) line = line.substr(0, line.rfind(' '));
      if (line.rfind("ITEM: ATOMS", 0) == 0) atoms = true;
      cut << line << "\n";
    }
    text = cut.str();
  }
  return text;
}

HandRun hand_made_run(const std::string& name) {
  HandRun h{jamix::study::read_scene_file(data("single_pass_controlled.toml")), jamix::test::scratch_dir(name), {}};
  h.scene.protocol = {};  // open: no valves in this run
  auto wd = jamix::dem::silo_world_def(h.scene.silo, h.scene.run);
  wd.contact = h.scene.contact;
  wd.dt = h.scene.time_step();
  jamix::dem::World world(wd);
  std::mt19937_64 rng(1);
  const auto layout = jamix::dem::build_silo(world, h.scene.silo, rng);
  const jamix::dem::Snapshot all = world.snapshot();
  const std::set<std::int64_t> plugs(layout.plug_ids.begin(), layout.plug_ids.end());
  h.walls = all;
  h.walls.id.clear(), h.walls.type.clear(), h.walls.position.clear(), h.walls.radius.clear();
  h.walls.velocity.clear(), h.walls.color.clear();
  for (std::size_t i = 0; i < all.size(); ++i)
    if (all.is_frozen(i) && !plugs.count(all.id[i])) {
      h.walls.id.push_back(all.id[i]);
      h.walls.type.push_back(2);
      h.walls.position.push_back(all.position[i]);
      h.walls.radius.push_back(all.radius[i]);
      h.walls.velocity.emplace_back(0.0, 0.0, 0.0);
      h.walls.color.push_back(-1);
    }
  const double dt = h.scene.time_step();
  const nlohmann::json deck = {{"scene", h.scene.to_json()}, {"dt", dt}, {"check_steps", 100},
                               {"frame_checks", 1}, {"period_z", 0.0}, {"grains", 8}};
  std::ofstream(h.dir / "jamix_deck.json") << deck.dump(2);
  std::ofstream(h.dir / "protocol.csv") << "step,drop,grains,period,owed\n0,0,8,0,0\n100,0.01,7,0,0\n200,0.03,7,0,0\n";
  std::ofstream(h.dir / "valves.csv") << "step,orifice,action,grains\n";
  fs::create_directories(h.dir / "frames");
  // Mixing boxes (scene: height 3 d, box 4 d high, 8 d wide): over orifice 1 (x = 6) x in [2, 10), over
  // orifice 2 (x = 16) x in [12, 20); z in [1, 5). Four grains of each colour in its own box at the start.
  std::vector<std::tuple<std::int64_t, double, double, int>> g0 = {
      {9001, 5.0, 2.0, 0}, {9002, 7.0, 2.0, 0}, {9003, 5.0, 4.0, 0}, {9004, 7.0, 4.0, 0},
      {9011, 15.0, 2.0, 1}, {9012, 17.0, 2.0, 1}, {9013, 15.0, 4.0, 1}, {9014, 17.0, 4.0, 1}};
  std::ofstream(h.dir / "frames/silo.0.dump") << as_deck_dump(frame(h.walls, 0, g0));
  // Step 100: 9001 has left by orifice 1 (found at x = 6.3, z = -2.1) and is not replaced yet.
  auto g1 = g0;
  g1.erase(g1.begin());
  std::ofstream(h.dir / "frames/silo.100.dump") << as_deck_dump(frame(h.walls, 100, g1));
  // Step 200: its replacement 9100 (colour 0) has come at the top of band 0, above box 1; 9012
  // (colour 1) has moved up out of box 2, to z = 6.
  auto g2 = g1;
  g2.push_back({9100, 4.0, 7.5, 0});
  for (auto& gr : g2)
    if (std::get<0>(gr) == 9012) std::get<2>(gr) = 6.0;
  std::ofstream(h.dir / "frames/silo.200.dump") << as_deck_dump(frame(h.walls, 200, g2));
  std::ofstream(h.dir / "exits.dump") << "\n" << as_deck_dump(frame({}, 100, {{9001, 6.3, -2.1, 0}}));
  std::ofstream(h.dir / "inserts.dump") << "\n" << as_deck_dump(frame({}, 200, {{9100, 4.0, 7.5, 0}}));
  return h;
}

std::vector<std::string> lines_of(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::string> out;
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

TEST(LammpsDeck, IngestOfAHandMadeRunGivesTheEffluxAndMixingWorkedOutByHand) {
  const HandRun h = hand_made_run("ingest_hand");
  const fs::path out = h.dir / "run";
  std::ostringstream log;
  const auto report = jamix::study::ingest_lammps(h.scene, h.dir.string(), out.string(), log);
  EXPECT_EQ(report.frames, 3);
  EXPECT_EQ(report.exits, 1);
  EXPECT_EQ(report.inserts, 1);
  EXPECT_EQ(report.feed_missing, 0);
  // One exit, at step 100 = 0.02 tau (dt 2e-4), orifice 1 (nearest to x = 6.3), colour 0.
  const auto efflux = lines_of(out / "efflux.csv");
  ASSERT_EQ(efflux.size(), 2u);
  EXPECT_EQ(efflux[0], "t,id,orifice,color,x_exit");
  EXPECT_EQ(efflux[1], "0.02,9001,1,0,6.3");
  // mixing.csv: rows at t = 0 (the grid, mixing.every = 0.25) and at the last frame (t = 0.04).
  // t = 0: M = 0. t = 0.04: box 1 holds 3 of its 4 grains of colour 0 (9001 left; 9100 is above it),
  // box 2 holds 3 of 4 (9012 moved above it): <phi> = 3/4, M = (1 - 3/4) / (1 - 1/2) = 0.5, exact.
  const auto mixing = lines_of(out / "mixing.csv");
  ASSERT_EQ(mixing.size(), 3u);
  EXPECT_EQ(mixing[0], "t,drop,M,M_z3");
  EXPECT_EQ(mixing[1], "0,0,0,0");
  EXPECT_EQ(mixing[2], "0.04,0.03,0.5,0.5");
  std::ifstream sin(out / "summary.json");
  const auto summary = nlohmann::json::parse(sin);
  EXPECT_EQ(summary["source"], "lammps");
  EXPECT_EQ(summary["exits"][0], 1);
  EXPECT_EQ(summary["exits"][1], 0);
  EXPECT_DOUBLE_EQ(summary["drop"].get<double>(), 0.03);
  EXPECT_DOUBLE_EQ(summary["t_end"].get<double>(), 0.04);
  EXPECT_TRUE(fs::exists(out / "events.jsonl"));
}

TEST(LammpsDeck, ADumpWithoutTheColourColumnIsRefusedByName) {
  const HandRun h = hand_made_run("ingest_no_color");
  std::ofstream(h.dir / "exits.dump") << as_deck_dump(frame({}, 100, {{9001, 6.3, -2.1, 0}}), /*with_color=*/false);
  std::ostringstream log;
  try {
    jamix::study::ingest_lammps(h.scene, h.dir.string(), (h.dir / "run").string(), log);
    FAIL() << "a dump without i_color was ingested";
  } catch (const jamix::InputError& e) {
    const std::string what = e.what();
    EXPECT_TRUE(contains(what, (h.dir / "exits.dump").string())) << what;
    EXPECT_TRUE(contains(what, "no column 'i_color'")) << what;
  }
  // And a scene whose silo is not the deck's is refused, naming the key.
  Scene other = h.scene;
  other.silo.geometry.orifice_width = 5.0;
  try {
    jamix::study::ingest_lammps(other, h.dir.string(), (h.dir / "run2").string(), log);
    FAIL() << "another silo's scene was accepted";
  } catch (const jamix::InputError& e) {
    EXPECT_TRUE(contains(e.what(), "silo.orifice_width = 5.0")) << e.what();
  }
}

// Multipass, reinsert = "surface": by default the deck moves each leaver back itself
// (reinsert.py, jamix's rule), with no pour and no deletion; --surface-reinsert pour
// keeps the older pours.
TEST(LammpsDeck, MultipassLeaversGoBackAtRestUnlessPoursAreAskedFor) {
  const Scene scene = jamix::study::read_scene_file(data("multipass.toml"));
  const jamix::study::LammpsExportDef rest;
  const auto files = jamix::study::lammps_deck_files(scene, jamix::study::lammps_deck_plan(scene, rest), rest);
  const std::string feed = file_text(files, "feed.in"), in = file_text(files, "in.silo");
  EXPECT_TRUE(contains(in, "python          reinsert input 1 SELF format p file reinsert.py")) << in;
  EXPECT_TRUE(contains(feed, "python          reinsert invoke")) << feed;
  EXPECT_FALSE(contains(feed, "fix pour") || contains(feed, "delete_atoms")) << feed;
  const std::string py = file_text(files, "reinsert.py");
  EXPECT_TRUE(contains(py, "SETTLE_SEARCH = 1 ")) << py;
  EXPECT_TRUE(contains(py, "EXIT_Z = -2 ")) << py;
  EXPECT_TRUE(contains(py, "WIDTH = 22 ")) << py;  // 2 x 6 + 10 d
  jamix::study::LammpsExportDef pour;
  pour.surface_reinsert = jamix::study::LammpsSurfaceReinsert::Pour;
  const auto poured = jamix::study::lammps_deck_files(scene, jamix::study::lammps_deck_plan(scene, pour), pour);
  const std::string pour_feed = file_text(poured, "feed.in");
  EXPECT_TRUE(contains(pour_feed, "fix pour_1_0 free pour")) << pour_feed;
  EXPECT_TRUE(contains(pour_feed, "delete_atoms    group leave compress no")) << pour_feed;
  EXPECT_FALSE(contains(file_text(poured, "in.silo"), "python")) << "a pouring deck needs no Python";
  for (const auto& [name, text] : poured) EXPECT_NE(name, "reinsert.py");
  // Centred bands leave uncoloured strips (4 d here) that no pour cell refills: refused before any fill, unless
  // the leavers go back themselves.
  Scene centred = scene;
  centred.silo.geometry.edge = 9.0;
  centred.silo.geometry.band_layout = jamix::dem::BandLayout::Centered;
  EXPECT_THROW(jamix::study::lammps_deck_plan(centred, pour), jamix::InputError);
  EXPECT_NO_THROW(jamix::study::lammps_deck_plan(centred, rest));
}

// Single pass: by default the deck makes each replacement at rest itself (reinsert.py),
// deleting the leavers and pouring nothing, and so it can follow every feed_color and
// the centred bands; --surface-reinsert pour keeps the pours, which refuse both.
TEST(LammpsDeck, SinglePassReplacementsAreMadeAtRestUnlessPoursAreAskedFor) {
  const Scene scene = jamix::study::read_scene_file(data("single_pass_controlled.toml"));
  const jamix::study::LammpsExportDef rest;
  const auto files = jamix::study::lammps_deck_files(scene, jamix::study::lammps_deck_plan(scene, rest), rest);
  const std::string feed = file_text(files, "feed.in");
  EXPECT_TRUE(contains(file_text(files, "in.silo"), "python          reinsert input 1 SELF format p file reinsert.py"));
  EXPECT_LT(feed.find("python          reinsert invoke"), feed.find("delete_atoms    group leave compress no")) << feed;
  EXPECT_TRUE(contains(feed, "write_dump      fresh custom inserts.dump")) << feed;
  EXPECT_FALSE(contains(feed, "fix pour")) << feed;
  const std::string py = file_text(files, "reinsert.py");
  EXPECT_TRUE(contains(py, "SINGLE_PASS = True")) << py;
  EXPECT_TRUE(contains(py, "FEED_COLOR = \"leaver\"")) << py;
  EXPECT_TRUE(contains(py, "COLUMNS = [(0, 0, 11), (1, 11, 22), ]")) << py;  // bands meet half-way, 6 + 5 d
  jamix::study::LammpsExportDef pour;
  pour.surface_reinsert = jamix::study::LammpsSurfaceReinsert::Pour;
  const auto poured = jamix::study::lammps_deck_files(scene, jamix::study::lammps_deck_plan(scene, pour), pour);
  EXPECT_TRUE(contains(file_text(poured, "feed.in"), "fix pour_0 free pour")) << file_text(poured, "feed.in");
  for (const auto& [name, text] : poured) EXPECT_NE(name, "reinsert.py");
  Scene lowest = scene;
  lowest.run.feed_color = jamix::dem::FeedColor::Lowest;
  EXPECT_NO_THROW(jamix::study::lammps_deck_plan(lowest, rest));
  try {
    jamix::study::lammps_deck_plan(lowest, pour);
    FAIL() << "a pouring deck accepted feed_color = lowest";
  } catch (const jamix::InputError& e) {
    EXPECT_TRUE(contains(e.what(), "--surface-reinsert rest")) << e.what();
  }
  Scene centred = scene;
  centred.silo.geometry.edge = 9.0;
  centred.silo.geometry.band_layout = jamix::dem::BandLayout::Centered;
  EXPECT_NO_THROW(jamix::study::lammps_deck_plan(centred, rest));
  EXPECT_THROW(jamix::study::lammps_deck_plan(centred, pour), jamix::InputError);
  const std::string centred_py =
      file_text(jamix::study::lammps_deck_files(centred, jamix::study::lammps_deck_plan(centred, rest), rest), "reinsert.py");
  EXPECT_TRUE(contains(centred_py, "(-1, 0, 4), (-1, 24, 28), ]")) << centred_py;  // the uncoloured strips
}

// reinsert.py against jamix's own rule, without LAMMPS: the deck's Python, run
// by python3 with a stand-in `lammps` module that serves a jamix state (walls
// with no force, as under fix freeze) and records the `set atom` commands,
// must put every leaver where dem::surface_spot does, placing them one after
// the other in id order (to 1e-9 d: the Python prints 17 digits). Leavers are
// made by moving grains from the pile below the exit depth, so the spots they
// go back to are holes and slopes, and the nine-spot search matters.
// A filled silo of `scene` after 0.2 tau of discharge (grains in flight over the
// orifices) with twelve leavers: every 40th mobile grain, dropped below the exit
// depth (in flight, as a leaver is). reinsert.py is then run on that state by
// python3 with a stand-in `lammps` module, and its commands come back in order.
struct StandIn {
  jamix::dem::Silo silo;
  std::vector<std::string> commands;
};
StandIn run_reinsert_py_on_a_jamix_state(const Scene& scene, const std::string& name) {
  const fs::path dir = jamix::test::scratch_dir(name);
  jamix::study::RunConfig config;
  config.out = dir.string();
  config.fill_cache = jamix::test::fill_cache_dir();
  config.quiet = true;
  std::ostringstream log;
  StandIn out{jamix::study::filled_silo(scene, config, log), {}};
  jamix::dem::Silo& silo = out.silo;
  silo.remove_plugs();
  silo.run(1000);
  jamix::dem::World& w = silo.mutable_world();
  const auto& st = w.state();
  int moved = 0;
  for (std::uint32_t i = 0; i < w.size() && moved < 12; ++i)
    if (!w.info().wall[i] && i % 40 == 0) {
      w.place(i, jamix::Vec3(st.position[i][0], st.position[i][1], -scene.run.exit_depth - 0.5), jamix::Vec3::Zero());
      ++moved;
    }
  {
    std::ofstream f(dir / "state.txt");
    f.precision(17);
    for (std::uint32_t i = 0; i < w.size(); ++i) {
      const auto& x = st.position[i];
      const jamix::Vec3 force = st.is_frozen(i) ? jamix::Vec3::Zero() : st.force[i];
      f << w.info().id[i] << " " << (w.info().wall[i] ? 2 : 1) << " " << x[0] << " " << x[1] << " " << x[2] << " "
        << force[0] << " " << force[1] << " " << force[2] << " " << st.radius[i] << " " << st.mass[i] << " "
        << w.info().color[i] << "\n";
    }
  }
  std::ofstream(dir / "lammps.py") << R"PY(
class lammps:
    def __init__(self, ptr=None):
        rows = [line.split() for line in open("state.txt")]
        self.cols = {"id": [int(r[0]) for r in rows], "type": [int(r[1]) for r in rows],
                     "x": [float(v) for r in rows for v in r[2:5]], "f": [float(v) for r in rows for v in r[5:8]],
                     "radius": [float(r[8]) for r in rows], "rmass": [float(r[9]) for r in rows],
                     "i_color": [int(r[10]) for r in rows]}
    def gather_atoms_concat(self, name, kind, count):
        return list(self.cols[name])
    def command(self, text):
        open("commands.txt", "a").write(text + "\n")
)PY";
  const jamix::study::LammpsExportDef def;
  std::ofstream(dir / "reinsert.py") << file_text(jamix::study::lammps_deck_files(scene, jamix::study::lammps_deck_plan(scene, def), def), "reinsert.py");
  const std::string cmd = fmt::format("cd '{}' && python3 -c 'import reinsert; reinsert.reinsert(None)' > py.log 2>&1",
                                      dir.string());
  EXPECT_EQ(std::system(cmd.c_str()), 0) << cmd << ": see " << (dir / "py.log").string();
  if (fs::exists(dir / "commands.txt")) out.commands = lines_of(dir / "commands.txt");
  return out;
}

TEST(LammpsDeck, ReinsertPyPutsLeaversWhereJamixWould) {
  if (std::system("command -v python3 > /dev/null 2>&1") != 0) GTEST_SKIP() << "no python3 to run reinsert.py";
  Scene scene = jamix::study::read_scene_file(data("multipass.toml"), {"seed=" + std::to_string(jamix::test::chaotic_seed(5))});
  StandIn stand_in = run_reinsert_py_on_a_jamix_state(scene, "lammps_reinsert_py");
  jamix::dem::World& w = stand_in.silo.mutable_world();
  const auto& st = w.state();

  // jamix's rule on the same state, the leavers in id order.
  std::vector<std::uint32_t> leavers;
  for (std::uint32_t i = 0; i < w.size(); ++i)
    if (!w.info().wall[i] && st.position[i][2] < -scene.run.exit_depth) leavers.push_back(i);
  std::sort(leavers.begin(), leavers.end(), [&](auto a, auto b) { return w.info().id[a] < w.info().id[b]; });
  ASSERT_GE(leavers.size(), 12u);
  std::map<long long, jamix::Vec3> expected;
  std::map<long long, double> exit_x;
  for (std::uint32_t i : leavers) exit_x[w.info().id[i]] = st.position[i][0];
  for (std::uint32_t i : leavers) {
    const jamix::Vec3 p = jamix::dem::surface_spot(w, scene.run, i, st.position[i][0], st.position[i][1], 0.0,
                                                   scene.silo.geometry.width());
    w.place(i, p, jamix::Vec3::Zero());
    expected[w.info().id[i]] = p;
  }
  std::size_t compared = 0, searched = 0;
  for (const std::string& line : stand_in.commands) {
    long long id = 0;
    double x = 0, y = 0, z = 0;
    ASSERT_EQ(std::sscanf(line.c_str(), "set atom %lld x %lf y %lf z %lf vx 0 vy 0 vz 0 omega 0 0 0", &id, &x, &y, &z), 4)
        << line;
    ASSERT_TRUE(expected.count(id)) << "reinsert.py moved grain " << id << ", which had not left";
    const jamix::Vec3& e = expected[id];
    EXPECT_NEAR(x, e[0], 1e-9) << "grain " << id;
    EXPECT_NEAR(y, e[1], 1e-9) << "grain " << id;
    EXPECT_NEAR(z, e[2], 1e-9) << "grain " << id;
    ++compared;
  }
  EXPECT_EQ(compared, expected.size()) << "reinsert.py left some leavers where they were";
  for (const auto& [id, x] : exit_x) searched += std::fabs(x - expected[id][0]) > 1e-12;
  EXPECT_GT(searched, 0u) << "every leaver went back at its own x: the nine-spot search went untested";
  std::printf("reinsert.py: %zu leavers placed as jamix places them, %zu of them moved sideways by the search\n",
              compared, searched);
}

// The single-pass half of reinsert.py, feed_color = "lowest", without LAMMPS:
// each leaver (in id order) gets a new grain, numbered on from the highest id,
// of its size and mass, in the colour of the column whose mean resting height
// over four x (dem::resting_height, jamix's rule) is the lowest, inside that
// column, at the resting height of the spot it chose: what jamix's
// dem::resting_height gives there when the grains placed before it are in
// place (1e-9 d: the Python prints 17 digits).
TEST(LammpsDeck, ReinsertPyMakesSinglePassReplacementsOnTheLowestColumnAsJamixWould) {
  if (std::system("command -v python3 > /dev/null 2>&1") != 0) GTEST_SKIP() << "no python3 to run reinsert.py";
  Scene scene = jamix::study::read_scene_file(
      data("single_pass_controlled.toml"),
      {"seed=" + std::to_string(jamix::test::chaotic_seed(5)), "silo.feed_color=\"lowest\""});
  StandIn stand_in = run_reinsert_py_on_a_jamix_state(scene, "lammps_reinsert_py_single_pass");
  jamix::dem::World& w = stand_in.silo.mutable_world();
  const auto& st = w.state();
  const auto& g = scene.silo.geometry;
  std::vector<std::uint32_t> leavers;
  std::int64_t next_id = 0;
  for (std::uint32_t i = 0; i < w.size(); ++i) {
    next_id = std::max(next_id, w.info().id[i] + 1);
    if (!w.info().wall[i] && st.position[i][2] < -scene.run.exit_depth) leavers.push_back(i);
  }
  std::sort(leavers.begin(), leavers.end(), [&](auto a, auto b) { return w.info().id[a] < w.info().id[b]; });
  ASSERT_EQ(leavers.size(), 12u);
  std::size_t k = 0, line = 0;
  std::set<int> columns_used;
  const auto& cmds = stand_in.commands;
  for (; line < cmds.size(); ++line) {
    double x = 0, y = 0, z = 0, diameter = 0, mass = 0;
    if (std::sscanf(cmds[line].c_str(), "create_atoms 1 single %lf %lf %lf units box", &x, &y, &z) != 3) continue;
    ASSERT_LT(k, leavers.size()) << "more replacements than leavers: " << cmds[line];
    ASSERT_LT(line + 1, cmds.size());
    long long id = 0;
    int color = -2;
    ASSERT_EQ(std::sscanf(cmds[line + 1].c_str(), "set atom %lld diameter %lf mass %lf i_color %d", &id, &diameter,
                          &mass, &color),
              4)
        << cmds[line + 1];
    const std::uint32_t slot = leavers[k++];
    const double r = st.radius[slot];
    EXPECT_EQ(id, next_id++) << "replacements are numbered on from the highest id";
    EXPECT_NEAR(diameter, 2.0 * r, 1e-12);
    EXPECT_NEAR(mass, st.mass[slot], 1e-12 * st.mass[slot]);
    // The lowest column by jamix's measure, on the state with the earlier replacements in place.
    double lowest = 1e300;
    int expected = -1;
    for (int b = 0; b < g.orifices; ++b) {
      const auto span = jamix::dem::color_band_span(g, b);
      double h = 0.0;
      for (int q = 0; q < 4; ++q)
        h += jamix::dem::resting_height(
            w, scene.run, std::clamp(span.lo + (q + 0.5) * (span.hi - span.lo) / 4.0, span.lo + r, span.hi - r),
            0.5 * g.thickness, r, slot);
      if (h < lowest - 1e-9) lowest = h, expected = b;
    }
    EXPECT_EQ(color, expected) << "replacement " << id;
    columns_used.insert(color);
    const auto span = jamix::dem::color_band_span(g, std::max(color, 0));
    EXPECT_GE(x, span.lo + r - 1e-12);
    EXPECT_LE(x, span.hi - r + 1e-12);
    bool supported = false;
    const double rest = jamix::dem::resting_height(w, scene.run, x, y, r, slot, &supported);
    const double z_expected = supported ? rest : jamix::dem::resting_height(w, scene.run, x, y, r, slot, nullptr, true);
    EXPECT_NEAR(z, z_expected, 1e-9) << "replacement " << id << " at x = " << x;
    // jamix renews the leaver's slot as the replacement: put it there for the next one.
    w.place(slot, jamix::Vec3(x, y, z), jamix::Vec3::Zero());
  }
  EXPECT_EQ(k, leavers.size()) << "reinsert.py replaced " << k << " of " << leavers.size() << " leavers";
  // Twelve replacements on two columns of similar height: a rule that always picked one would go untested.
  EXPECT_EQ(columns_used.size(), 2u) << "every replacement went to one column";
  std::printf("reinsert.py, single pass: %zu replacements, each on the lowest column by jamix's measure (%zu columns "
              "used)\n",
              k, columns_used.size());
}

// ---- With LAMMPS ----

std::string lammps_binary() {
  if (const char* env = std::getenv("JAMIX_LMP"); env && *env) return env;
  return std::system("command -v lmp > /dev/null 2>&1") == 0 ? "lmp" : "";
}

// Whether this LAMMPS runs the deck's reinsert.py: its `python` command (the
// PYTHON package) with the `lammps` Python module importable inside it.
bool lammps_runs_python() {
  if (lammps_binary().empty()) return false;
  const fs::path dir = jamix::test::scratch_dir("lammps_python_probe");
  std::ofstream(dir / "probe.py") << "def probe(ptr):\n    from lammps import lammps\n    lammps(ptr=ptr).gather_atoms_concat\n";
  std::ofstream(dir / "in.probe") << "python probe input 1 SELF format p file probe.py\npython probe invoke\n";
  const std::string cmd = fmt::format("cd '{}' && {} -in in.probe -log none -screen none > /dev/null 2>&1", dir.string(),
                                      lammps_binary());
  return std::system(cmd.c_str()) == 0;
}

struct LammpsRun {
  Scene scene;
  fs::path deck, run;
  long long grains = 0;  // mobile grains at the start
  jamix::study::LammpsIngestReport report;
};

// Exports the scene (fill in this test run's cache), runs LAMMPS on one rank, ingests.
LammpsRun export_run_ingest(const std::string& scene_file, const std::string& name,
                            const jamix::study::LammpsExportDef& def = {}) {
  LammpsRun r;
  // A chaotic run: every assertion below holds for any realization (JAMIX_TEST_SEED picks another).
  r.scene = jamix::study::read_scene_file(data(scene_file), {"seed=" + std::to_string(jamix::test::chaotic_seed(5))});
  const fs::path dir = jamix::test::scratch_dir(name);
  r.deck = dir / "deck";
  r.run = dir / "run";
  jamix::study::RunConfig config;
  config.out = dir.string();
  config.fill_cache = jamix::test::fill_cache_dir();
  config.quiet = true;
  std::ostringstream log;
  jamix::study::export_lammps(r.scene, jamix::study::filled_silo(r.scene, config, log), r.deck.string(), def);
  std::ifstream pin(r.deck / "jamix_deck.json");
  r.grains = nlohmann::json::parse(pin)["grains"].get<long long>();
  const std::string cmd = fmt::format("cd '{}' && timeout 900 nice -n 5 {} -in in.silo -log log.lammps -screen none",
                                      r.deck.string(), lammps_binary());
  const int status = std::system(cmd.c_str());
  EXPECT_EQ(status, 0) << cmd << " failed; see " << (r.deck / "log.lammps").string();
  if (status == 0) r.report = jamix::study::ingest_lammps(r.scene, r.deck.string(), r.run.string(), log);
  return r;
}

// Grains in the silo are constant up to the grains in flight: at each check,
// the grains in the box plus the leavers of that check (deleted, poured at
// the next check's first step) plus those a pour could not place yet (owed,
// asked for again at the next check) are the starting count, exactly.
void expect_grains_conserved(const LammpsRun& r) {
  const auto exits = jamix::study::read_lammps_frames((r.deck / "exits.dump").string(), true);
  std::map<long long, long long> leavers;
  for (const auto& s : exits) leavers[s.timestep] += static_cast<long long>(s.size());
  const auto rows = lines_of(r.deck / "protocol.csv");
  ASSERT_GT(rows.size(), 100u);
  long checked = 0;
  long long max_owed = 0;
  for (std::size_t i = 1; i < rows.size(); ++i) {
    long long step = 0, grains = 0, owed = 0;
    double drop = 0, period = 0;
    ASSERT_EQ(std::sscanf(rows[i].c_str(), "%lld,%lf,%lld,%lf,%lld", &step, &drop, &grains, &period, &owed), 5)
        << rows[i];
    EXPECT_EQ(grains + leavers[step] + owed, r.grains) << "check at step " << step;
    max_owed = std::max(max_owed, owed);
    ++checked;
  }
  EXPECT_GT(checked, 100);
  // Pours that find no room are rare: a grain or two waits a check.
  EXPECT_LE(max_owed, 3);
}

// The single-pass deck with pours (--surface-reinsert pour: LAMMPS needs no PYTHON package).
TEST(LammpsDeck, SinglePassControlledRunsInLammpsAndComesBack) {
  if (lammps_binary().empty()) GTEST_SKIP() << "no `lmp` on PATH (nor JAMIX_LMP): the LAMMPS round trip needs LAMMPS";
  jamix::study::LammpsExportDef pour;
  pour.surface_reinsert = jamix::study::LammpsSurfaceReinsert::Pour;
  const LammpsRun r = export_run_ingest("single_pass_controlled.toml", "lammps_single_pass", pour);
  ASSERT_TRUE(fs::exists(r.run / "summary.json"));
  expect_grains_conserved(r);
  // Every leaver but the last check's and those owed at the end was replaced.
  EXPECT_EQ(r.report.feed_missing, r.report.owed_at_end);
  // Each replacement has its leaver's colour: the colours poured at a check are those that left at the one before.
  const auto exits = jamix::study::read_lammps_frames((r.deck / "exits.dump").string(), true);
  const auto inserts = jamix::study::read_lammps_frames((r.deck / "inserts.dump").string(), true);
  const long long K = 100;
  std::map<long long, std::multiset<int>> left, poured;
  for (const auto& s : exits) left[s.timestep].insert(s.color.begin(), s.color.end());
  for (const auto& s : inserts) poured[s.timestep - K].insert(s.color.begin(), s.color.end());
  ASSERT_GT(left.size(), 10u) << "hardly any grain left in 4 tau";
  for (const auto& [step, colors] : left)
    if (step < r.report.steps) {
      EXPECT_EQ(poured[step], colors) << "leavers of the check at step " << step;
    }
  // Efflux rows are the grains that really left: one per leaver, below the exit depth, by the nearest orifice.
  const auto efflux = lines_of(r.run / "efflux.csv");
  long leavers = 0;
  for (const auto& s : exits) {
    leavers += static_cast<long>(s.size());
    for (std::size_t i = 0; i < s.size(); ++i) {
      EXPECT_LT(s.position[i][2], -r.scene.run.exit_depth);
      EXPECT_EQ(s.type[i], 1);
    }
  }
  EXPECT_EQ(static_cast<long>(efflux.size()) - 1, leavers);
  EXPECT_EQ(r.report.exits, leavers);
  // The controlled protocol switched on the mean drop (T = 0.1 d): several periods, valve events logged.
  std::ifstream sin(r.run / "summary.json");
  const auto summary = nlohmann::json::parse(sin);
  EXPECT_EQ(summary["source"], "lammps");
  EXPECT_GE(summary["periods"].get<int>(), 3) << "drop " << summary["drop"];
  std::ifstream ev(r.run / "events.jsonl");
  int closes = 0, opens = 0;
  struct Closed {
    double from, to;
    std::set<long long> below;
  };
  std::map<int, std::vector<Closed>> closed;  // per orifice
  for (std::string line; std::getline(ev, line);) {
    const auto e = nlohmann::json::parse(line);
    const int k = e["orifice"].get<int>();
    if (e["event"] == "valve_close") {
      ++closes;
      closed[k].push_back({e["t"].get<double>(), 1e300, {}});
      for (const auto& id : e["below"]) closed[k].back().below.insert(id.get<long long>());
    }
    if (e["event"] == "valve_open") {
      ++opens;
      ASSERT_FALSE(closed[k].empty());
      closed[k].back().to = e["t"].get<double>();
    }
  }
  EXPECT_GE(closes, 3);
  EXPECT_GE(opens, 2);
  // While a valve is closed only the grains already below it (the close's "below") leave through it.
  long through_closed = 0;
  for (std::size_t i = 1; i < efflux.size(); ++i) {
    double t = 0, x = 0;
    long long id = 0;
    int k = 0, color = 0;
    ASSERT_EQ(std::sscanf(efflux[i].c_str(), "%lf,%lld,%d,%d,%lf", &t, &id, &k, &color, &x), 5) << efflux[i];
    for (const Closed& c : closed[k])
      if (t >= c.from && t < c.to) {
        EXPECT_TRUE(c.below.count(id)) << "grain " << id << " left by closed orifice " << k << " at t = " << t;
        ++through_closed;
      }
  }
  std::printf("single pass: %ld exits, %d valve closes, %ld exits by a closed orifice (each of a grain below it)\n",
              leavers, closes, through_closed);
  // The jamix analyses read the folder unchanged.
  std::ostringstream out;
  EXPECT_EQ(jamix::arches::jamstats_command({r.run.string()}, (r.run / "jamstats").string(), out), 0) << out.str();
  std::ostringstream steady;
  const int st = jamix::study::steady_command((r.run / "mixing.csv").string(), steady);
  EXPECT_TRUE(st == 0 || st == 1) << steady.str();  // 1: no steady window in 4 tau, said so; not a read error
  EXPECT_TRUE(contains(steady.str(), "M_s")) << steady.str();
}

TEST(LammpsDeck, MultipassPoursEachLeaverBackAboveWhereItLeft) {
  if (lammps_binary().empty()) GTEST_SKIP() << "no `lmp` on PATH (nor JAMIX_LMP): the LAMMPS round trip needs LAMMPS";
  jamix::study::LammpsExportDef pour;
  pour.surface_reinsert = jamix::study::LammpsSurfaceReinsert::Pour;
  const LammpsRun r = export_run_ingest("multipass.toml", "lammps_multipass", pour);
  ASSERT_TRUE(fs::exists(r.run / "passes.csv"));
  expect_grains_conserved(r);
  EXPECT_EQ(r.report.feed_missing, r.report.owed_at_end);
  // Every exit closes a pass of a grain that was in the silo (its entry known): one pass row per efflux row.
  const auto passes = lines_of(r.run / "passes.csv");
  const auto efflux = lines_of(r.run / "efflux.csv");
  ASSERT_GT(efflux.size(), 20u);
  EXPECT_EQ(passes.size(), efflux.size());
  // Each grain re-enters within the pour cell of its exit: settle_search (1 d) beyond the x-range of that check's
  // leavers of its orifice and colour, which spans at most the throat (clear gap + a largest diameter of 1.15 d).
  const double tolerance = r.scene.run.settle_search + r.scene.silo.orifice_gap(1).clear_width() + 1.15;
  // From the dumps themselves: every grain poured at a check has the colour of a leaver of the check before
  // (or of an earlier one, when a pour was owed) and lies within the tolerance of that leaver's exit x.
  const auto exits = jamix::study::read_lammps_frames((r.deck / "exits.dump").string(), true);
  const auto inserts = jamix::study::read_lammps_frames((r.deck / "inserts.dump").string(), true);
  std::vector<std::pair<long long, std::array<double, 2>>> waiting;  // (step, {colour, x_exit})
  std::size_t e = 0;
  long poured = 0;
  for (const auto& ins : inserts) {
    for (; e < exits.size() && exits[e].timestep < ins.timestep; ++e)
      for (std::size_t i = 0; i < exits[e].size(); ++i)
        waiting.push_back({exits[e].timestep, {double(exits[e].color[i]), exits[e].position[i][0]}});
    for (std::size_t i = 0; i < ins.size(); ++i) {
      const double x = ins.position[i][0];
      auto best = waiting.end();
      for (auto w = waiting.begin(); w != waiting.end(); ++w)
        if (w->second[0] == ins.color[i] && (best == waiting.end() || std::fabs(w->second[1] - x) < std::fabs(best->second[1] - x)))
          best = w;
      ASSERT_NE(best, waiting.end()) << "a grain of colour " << ins.color[i] << " poured at step " << ins.timestep
                                     << " with no leaver of its colour before it";
      EXPECT_LE(std::fabs(best->second[1] - x), tolerance) << "poured at step " << ins.timestep;
      waiting.erase(best);
      ++poured;
    }
  }
  ASSERT_GT(poured, 20) << "hardly any grain put back in 4 tau";
  EXPECT_EQ(r.report.reinserts, poured);
  EXPECT_LE(r.report.reinsert_dx_max, tolerance);
  std::printf("multipass: %ld grains put back, mean |x_entry - x_exit| = %.3f d, largest %.3f d (tolerance %.2f d)\n",
              r.report.reinserts, r.report.reinsert_dx_mean, r.report.reinsert_dx_max, tolerance);
  std::ostringstream out;
  EXPECT_EQ(jamix::arches::jamstats_command({r.run.string()}, (r.run / "jamstats").string(), out), 0) << out.str();
}

// A deck that deletes nothing it does not replace at the same check: the
// silo's count is the start's at every check of protocol.csv.
void expect_count_kept_at_every_check(const LammpsRun& r) {
  const auto rows = lines_of(r.deck / "protocol.csv");
  ASSERT_GT(rows.size(), 100u);
  for (std::size_t i = 1; i < rows.size(); ++i) {
    long long step = 0, grains = 0;
    ASSERT_EQ(std::sscanf(rows[i].c_str(), "%lld,%*f,%lld", &step, &grains), 2) << rows[i];
    EXPECT_EQ(grains, r.grains) << "check at step " << step;
  }
}

// Each grain placed at a check (inserted_at: step -> that check's inserts.dump
// frame) rests on the pile in the frame of that step: its gap to the nearest
// grain (floor and walls included) lies in [0, insert_clearance], to the dumps'
// precision. Returns how many placed grains a frame showed.
long expect_placed_at_rest(const LammpsRun& r, const std::map<long long, const jamix::dem::Snapshot*>& inserted_at) {
  const double dump_precision = 1e-4;  // dumps print 6 significant digits
  const double T = r.scene.silo.geometry.thickness;
  long looked = 0;
  for (const auto& entry : fs::directory_iterator(r.deck / "frames")) {
    const auto frame = jamix::study::read_lammps_frames(entry.path().string(), true).at(0);
    const auto it = inserted_at.find(frame.timestep);
    if (it == inserted_at.end()) continue;
    for (std::size_t i = 0; i < it->second->size(); ++i) {
      const std::int64_t id = it->second->id[i];
      std::size_t self = frame.size();
      for (std::size_t j = 0; j < frame.size(); ++j)
        if (frame.id[j] == id) self = j;
      EXPECT_LT(self, frame.size()) << "grain " << id << " is not in the frame of its step";
      if (self == frame.size()) continue;
      double gap = 1e9;
      for (std::size_t j = 0; j < frame.size(); ++j) {
        if (j == self) continue;
        jamix::Vec3 d = frame.position[j] - frame.position[self];
        d[1] -= T * std::round(d[1] / T);
        gap = std::min(gap, d.norm() - frame.radius[j] - frame.radius[self]);
      }
      EXPECT_GE(gap, -dump_precision) << "grain " << id << " placed overlapping another";
      EXPECT_LE(gap, r.scene.run.insert_clearance + dump_precision) << "grain " << id << " placed touching nothing";
      ++looked;
    }
  }
  return looked;
}

// surface_reinsert = rest (the default): each leaver itself goes back, at the
// check that found it, within settle_search of its exit x, at rest on the pile:
// in the frames, its gap to the nearest grain (floor and walls included) lies
// between 0 (no overlap) and silo.insert_clearance (it rests on something).
// No grain is deleted, so the silo's count is the start's at every check.
TEST(LammpsDeck, MultipassPutsEachLeaverItselfBackAtRestAsJamixDoes) {
  if (lammps_binary().empty()) GTEST_SKIP() << "no `lmp` on PATH (nor JAMIX_LMP): the LAMMPS round trip needs LAMMPS";
  if (!lammps_runs_python())
    GTEST_SKIP() << "this LAMMPS cannot run the deck's reinsert.py (no PYTHON package, or no `lammps` Python module: "
                    "Debian's python3-lammps)";
  const LammpsRun r = export_run_ingest("multipass.toml", "lammps_multipass_rest");
  expect_count_kept_at_every_check(r);
  const auto exits = jamix::study::read_lammps_frames((r.deck / "exits.dump").string(), true);
  const auto inserts = jamix::study::read_lammps_frames((r.deck / "inserts.dump").string(), true);
  std::map<long long, std::map<std::int64_t, std::pair<int, double>>> left_at;  // step -> id -> (colour, x_exit)
  for (const auto& e : exits)
    for (std::size_t i = 0; i < e.size(); ++i) left_at[e.timestep][e.id[i]] = {e.color[i], e.position[i][0]};
  const double L = r.scene.silo.geometry.width(), dump_precision = 1e-4;  // dumps print 6 significant digits
  long back = 0;
  std::map<long long, const jamix::dem::Snapshot*> inserted_at;
  for (const auto& ins : inserts) {
    inserted_at[ins.timestep] = &ins;
    ASSERT_EQ(ins.size(), left_at[ins.timestep].size()) << "step " << ins.timestep << ": not every leaver went back";
    for (std::size_t i = 0; i < ins.size(); ++i) {
      const auto it = left_at[ins.timestep].find(ins.id[i]);
      ASSERT_NE(it, left_at[ins.timestep].end()) << "grain " << ins.id[i] << " put back without leaving";
      EXPECT_EQ(ins.color[i], it->second.first);
      const double r_i = ins.radius[i], x0 = std::clamp(it->second.second, r_i, L - r_i);
      EXPECT_LE(std::fabs(ins.position[i][0] - x0), r.scene.run.settle_search + dump_precision) << "grain " << ins.id[i];
      ++back;
    }
  }
  ASSERT_GT(back, 20) << "hardly any grain put back in 4 tau";
  EXPECT_EQ(r.report.reinserts, back);
  EXPECT_EQ(r.report.feed_missing, 0);
  // At rest on the pile, in the frames written right after the moves.
  const long looked = expect_placed_at_rest(r, inserted_at);
  EXPECT_GT(looked, 0) << "no frame fell on a check with re-insertions";
  std::printf("multipass, at rest: %ld grains put back, %ld of them checked in the frames\n", back, looked);
  std::ostringstream out;
  EXPECT_EQ(jamix::arches::jamstats_command({r.run.string()}, (r.run / "jamstats").string(), out), 0) << out.str();
}

// Single pass, surface_reinsert = rest (the default): each leaver's
// replacement is made at the check that found it, as jamix makes it: a new
// grain (an id no grain had before) of the leaver's size, in the leaver's
// colour (feed_color = "leaver"), inside that colour's band, at rest on the
// pile (its gap to the nearest grain in [0, insert_clearance] in the frame of
// that step). Nothing is owed, so the silo holds the start's count at every
// check once the leavers are deleted.
TEST(LammpsDeck, SinglePassReplacementsGoOnThePileAtRestAsJamixMakesThem) {
  if (lammps_binary().empty()) GTEST_SKIP() << "no `lmp` on PATH (nor JAMIX_LMP): the LAMMPS round trip needs LAMMPS";
  if (!lammps_runs_python())
    GTEST_SKIP() << "this LAMMPS cannot run the deck's reinsert.py (no PYTHON package, or no `lammps` Python module: "
                    "Debian's python3-lammps)";
  jamix::study::LammpsExportDef every_check;  // a frame at every check, so that frames meet the replacements
  every_check.frame_every = 0.02;
  const LammpsRun r = export_run_ingest("single_pass_controlled.toml", "lammps_single_pass_rest", every_check);
  expect_count_kept_at_every_check(r);
  const auto exits = jamix::study::read_lammps_frames((r.deck / "exits.dump").string(), true);
  const auto inserts = jamix::study::read_lammps_frames((r.deck / "inserts.dump").string(), true);
  std::map<long long, std::multiset<std::pair<int, long>>> left_at;  // step -> (colour, radius in 1e-4 d)
  for (const auto& e : exits)
    for (std::size_t i = 0; i < e.size(); ++i)
      left_at[e.timestep].insert({e.color[i], std::lround(e.radius[i] * 1e4)});
  std::int64_t highest_id = 0;
  {
    const auto start = jamix::study::read_lammps_frames((r.deck / "frames" / "silo.0.dump").string(), true).at(0);
    for (const std::int64_t id : start.id) highest_id = std::max(highest_id, id);
  }
  const auto& g = r.scene.silo.geometry;
  const double dump_precision = 1e-4;  // dumps print 6 significant digits
  long made = 0;
  std::map<long long, const jamix::dem::Snapshot*> inserted_at;
  for (const auto& ins : inserts) {
    inserted_at[ins.timestep] = &ins;
    std::multiset<std::pair<int, long>> made_here;
    for (std::size_t i = 0; i < ins.size(); ++i) {
      EXPECT_GT(ins.id[i], highest_id) << "step " << ins.timestep << ": a replacement must be a new grain";
      highest_id = std::max(highest_id, ins.id[i]);
      made_here.insert({ins.color[i], std::lround(ins.radius[i] * 1e4)});
      ASSERT_GE(ins.color[i], 0);
      const auto band = jamix::dem::color_band_span(g, ins.color[i]);
      EXPECT_GE(ins.position[i][0], band.lo + ins.radius[i] - dump_precision) << "grain " << ins.id[i];
      EXPECT_LE(ins.position[i][0], band.hi - ins.radius[i] + dump_precision) << "grain " << ins.id[i];
      ++made;
    }
    EXPECT_EQ(made_here, left_at[ins.timestep]) << "step " << ins.timestep << ": colours and sizes of the replacements";
  }
  ASSERT_GT(made, 20) << "hardly any grain replaced in 4 tau";
  EXPECT_EQ(r.report.inserts, made);
  EXPECT_EQ(r.report.feed_missing, 0);
  const long looked = expect_placed_at_rest(r, inserted_at);
  EXPECT_GT(looked, 0) << "no frame fell on a check with replacements";
  std::printf("single pass, at rest: %ld replacements, %ld of them checked in the frames\n", made, looked);
}

}  // namespace
