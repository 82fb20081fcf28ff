// The kinematic reduced model: the velocity field solves the kinematic
// equations exactly (continuity, flux, walls), the tabulated field matches
// the formula, a run lets out the flow rate it was given, the Markov chain
// jams at the rate it was given (seen through the same jam monitor as the
// DEM), multipass passes chain, and runs repeat by seed.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <sstream>

#include "jamix/dem/errors.hpp"
#include "jamix/study/models/kinematic.hpp"
#include "jamix/study/run/scene.hpp"
#include "scratch.hpp"

namespace {

namespace fs = std::filesystem;
using namespace jamix::study;

jamix::dem::SiloGeometry three_orifices() {
  jamix::dem::SiloGeometry g;
  g.orifices = 3;
  g.orifice_width = 3.0;
  g.spacing = 10.0;
  g.edge = 5.0;
  g.thickness = 3.0;
  return g;
}

TEST(KinematicField, SolvesContinuityAndConservesTheFlux) {
  KinematicField f(three_orifices(), 16.0, 2.0, 0.25);
  f.set_fluxes({1.0, 2.5, 0.0});
  // du/dx - dv/dz = 0 (v is the downward speed): central differences with
  // h = 1e-4 d; truncation ~ h^2 f''' ~ 1e-8 against |du/dx| ~ 0.1.
  const double h = 1e-4;
  for (double x : {1.0, 7.3, 15.0, 22.2, 29.0})
    for (double z : {0.3, 2.0, 9.0, 15.0}) {
      const double dudx = (f.velocity_exact(x + h, z).first - f.velocity_exact(x - h, z).first) / (2 * h);
      const double dvdz = (f.velocity_exact(x, z + h).second - f.velocity_exact(x, z - h).second) / (2 * h);
      EXPECT_NEAR(dudx - dvdz, 0.0, 1e-6) << "x " << x << " z " << z;
    }
  // The flux through every height is sum q = 3.5 d^2/tau (Simpson, 3000
  // intervals: error << 1e-6 for a Gaussian of width >= 0.9 d).
  for (double z : {0.0, 1.0, 5.0, 15.9}) {
    const int n = 3000;
    const double L = 30.0, dx = L / n;
    double sum = 0.0;
    for (int i = 0; i <= n; ++i) {
      const double w = (i == 0 || i == n) ? 1 : (i % 2 ? 4 : 2);
      sum += w * f.velocity_exact(i * dx, z).second;
    }
    EXPECT_NEAR(sum * dx / 3.0, 3.5, 1e-6) << "z " << z;
  }
  // The walls are mirrors: no horizontal velocity on them (images exact to 1e-12).
  for (double z : {0.5, 8.0, 15.0}) {
    EXPECT_NEAR(f.velocity_exact(0.0, z).first, 0.0, 1e-12);
    EXPECT_NEAR(f.velocity_exact(30.0, z).first, 0.0, 1e-12);
  }
  // Grains drift towards the flowing orifice: u > 0 left of orifice 2, < 0 right of it, low down.
  EXPECT_GT(f.velocity_exact(14.0, 1.0).first, 0.0);
  EXPECT_LT(f.velocity_exact(16.0, 1.0).first, 0.0);
}

TEST(KinematicField, TableMatchesTheFormula) {
  KinematicField f(three_orifices(), 16.0, 2.0, 0.25);
  f.set_fluxes({2.0, 2.0, 2.0});
  const double vmax = f.velocity_exact(5.0, 0.0).second;
  double worst = 0.0;
  for (double x = 0.05; x < 30.0; x += 0.37)
    for (double z = 1.0; z < 16.0; z += 0.41) {
      const auto a = f.velocity(x, z), b = f.velocity_exact(x, z);
      worst = std::max({worst, std::fabs(a.first - b.first), std::fabs(a.second - b.second)});
    }
  // Bilinear interpolation on a 0.25 d grid: error ~ cell^2 / 8 |v''| ~ 1 % of v_max above z = 1 d.
  EXPECT_LT(worst, 0.01 * vmax) << "worst " << worst << " of v_max " << vmax;
}

TEST(KinematicField, RefusesABadDiffusionLength) {
  try {
    KinematicField f(three_orifices(), 16.0, -1.0, 0.25);
    FAIL() << "no error";
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("kinematic.diffusion_length = -1"), std::string::npos) << e.what();
  }
}

const std::string kScene = R"(name = "kin"
seed = 5
fidelity = "kinematic"
[silo]
orifices = 3
orifice_width = 3.0
spacing = 10.0
edge = 5.0
thickness = 3.0
fill_height = 16.0
feed = "single-pass"
[integration]
duration = 200.0
[protocol]
kind = "open"
[mixing]
heights = [4.0]
box_width = 8.0
)";

nlohmann::json run_kin(const std::string& text, const std::string& dir, const std::vector<std::string>& set = {}) {
  Scene s = parse_scene(text, "kin.toml", set);
  RunConfig c;
  c.out = dir;
  c.quiet = true;
  std::ostringstream log;
  EXPECT_EQ(run_kinematic(s, c, log), 0);
  std::ifstream in(fs::path(dir) / "summary.json");
  nlohmann::json j;
  in >> j;
  return j;
}

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(KinematicRun, StrongDiffusionKeepsTheFlowRate) {
  // b_p = 1 d against B = 0.7 d: a walk without its noise-induced drift
  // (kinematic.hpp) crowds the points between the orifices and lets out a third
  // less than it is told (12.3 of 18 grains/tau, measured with the drift removed); with the
  // drift the orifices let out what they were told.
  const fs::path dir = jamix::test::scratch_dir("kin_diffusive");
  fs::remove_all(dir);
  const auto j = run_kin(kScene, dir.string(),
                         {"kinematic.flow_rate=[6.0, 6.0, 6.0]", "kinematic.grain_diffusion=1.0",
                          "kinematic.diffusion_length=0.7"});
  double total = 0.0, var = 0.0;
  for (int k = 0; k < 3; ++k) {
    total += j["flow_rate"][k].get<double>();
    var += std::pow(j["flow_rate_err"][k].get<double>(), 2);
  }
  EXPECT_NEAR(total, 18.0, 4.0 * std::sqrt(var));
  EXPECT_GT(total, 0.95 * 18.0);
}

TEST(KinematicRun, LetsOutTheFlowRateItWasGiven) {
  const fs::path dir = jamix::test::scratch_dir("kin_flow");
  fs::remove_all(dir);
  const auto j = run_kin(kScene, dir.string(), {"kinematic.flow_rate=[5.0, 10.0, 7.0]"});
  const double given[] = {5.0, 10.0, 7.0};
  for (int k = 0; k < 3; ++k) {
    const double w = j["flow_rate"][k], err = j["flow_rate_err"][k];
    // Within 4 block-mean standard errors of what the orifice was told (about 1e4 exits).
    EXPECT_NEAR(w, given[k], 4.0 * err) << "orifice " << k + 1;
  }
  // The case that must fail: orifice 1 was told 5, so it is not near 10.
  const double w1 = j["flow_rate"][0], e1 = j["flow_rate_err"][0];
  EXPECT_GT(std::fabs(w1 - 10.0), 4.0 * e1);
  // The column stays full (single pass): as many points at the end as at the start.
  // (grains per d^2 x L x H, within the lattice's rounding at the edges: 3 %).
  EXPECT_NEAR(j["grains"].get<double>(), j["kinematic"]["grains_per_area"].get<double>() * 30.0 * 16.0,
              0.03 * j["grains"].get<double>());
  EXPECT_GT(j["drop"].get<double>(), 10.0);
  // Mixing rises from 0 as the column drains through three orifices.
  std::ifstream mix(dir / "mixing.csv");
  std::string line, last;
  while (std::getline(mix, line)) last = line;
  double t, drop, M;
  ASSERT_EQ(std::sscanf(last.c_str(), "%lf,%lf,%lf", &t, &drop, &M), 3);
  EXPECT_GT(M, 0.1);
}

// band_layout = "centered" in the kinematic model: the points in the 3 d strips by the
// walls are uncoloured, some of them leave (colour -1 in efflux.csv) and come back
// uncoloured; feed_color = "lowest" needs a free surface, which the model has not.
TEST(KinematicRun, CenteredBandsLeaveUncolouredStripsAndTheLowestFeedIsRefused) {
  const fs::path dir = jamix::test::scratch_dir("kin_centered");
  fs::remove_all(dir);
  run_kin(kScene, dir.string(), {"silo.edge=8", "silo.band_layout=\"centered\"", "integration.duration=40"});
  std::ifstream efflux(dir / "efflux.csv");
  std::string line;
  std::getline(efflux, line);
  long uncoloured = 0, rows = 0;
  while (std::getline(efflux, line)) {
    double t, x;
    long long id;
    int orifice, color;
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lld,%d,%d,%lf", &t, &id, &orifice, &color, &x), 5) << line;
    EXPECT_GE(color, -1);
    EXPECT_LE(color, 2);
    uncoloured += color == -1;
    ++rows;
  }
  EXPECT_GT(rows, 100);
  EXPECT_GT(uncoloured, 0) << "no point of the wall strips left in 40 tau";
  Scene lowest = parse_scene(kScene, "kin.toml", {"silo.feed_color=\"lowest\""});
  RunConfig c;
  c.out = jamix::test::scratch_dir("kin_lowest").string();
  c.quiet = true;
  std::ostringstream log;
  try {
    run_kinematic(lowest, c, log);
    FAIL() << "the kinematic model ran the lowest-column feed";
  } catch (const jamix::InputError& e) {
    EXPECT_NE(std::string(e.what()).find("feed_color = \"lowest\""), std::string::npos) << e.what();
  }
}

TEST(KinematicRun, RepeatsBySeed) {
  const fs::path a = jamix::test::scratch_dir("kin_a"), b = jamix::test::scratch_dir("kin_b"),
                 c = jamix::test::scratch_dir("kin_c");
  for (const auto& d : {a, b, c}) fs::remove_all(d);
  run_kin(kScene, a.string(), {"integration.duration=20"});
  run_kin(kScene, b.string(), {"integration.duration=20"});
  run_kin(kScene, c.string(), {"integration.duration=20", "seed=6"});
  EXPECT_EQ(slurp(a / "efflux.csv"), slurp(b / "efflux.csv"));
  EXPECT_EQ(slurp(a / "mixing.csv"), slurp(b / "mixing.csv"));
  EXPECT_NE(slurp(a / "efflux.csv"), slurp(c / "efflux.csv"));
}

TEST(KinematicRun, JamsAtTheMarkovRateSeenThroughTheJamMonitor) {
  const fs::path dir = jamix::test::scratch_dir("kin_markov");
  fs::remove_all(dir);
  fs::create_directories(dir);
  // Jam rate 0.02 / tau and unjam rate 0.1 / tau whatever the neighbours do.
  const double rj = 0.02, ru = 0.1;
  nlohmann::json rates = {{"model", "jamix.markov_jamming"}, {"pooled", {{"jam", nlohmann::json::array()}, {"unjam", nlohmann::json::array()}}}};
  for (int m = 0; m < 3; ++m) {
    rates["pooled"]["jam"].push_back({{"neighbours_flowing", m}, {"rate", rj}, {"events", 1}, {"exposure", 1 / rj}});
    rates["pooled"]["unjam"].push_back({{"neighbours_flowing", m}, {"rate", ru}, {"events", 1}, {"exposure", 1 / ru}});
  }
  std::ofstream(dir / "rates.json") << rates.dump();
  const auto j = run_kin(kScene, (dir / "run").string(),
                         {"integration.duration=4000", "kinematic.markov_rates=\"" + (dir / "rates.json").string() + "\"",
                          "jamming.stop_when_all_jammed=false", "observe.mixing=false", "silo.fill_height=5.0",
                          "kinematic.dt=0.05", "output.sample_every=0.1"});
  // Every jam lasts jam_time = 5 tau at least and 1 / ru = 10 tau on average
  // (kinematic.hpp), so the chain flows a fraction ru / (rj + ru) of the time
  // and the monitor sees every jam: expected jams = 3 orifices x T x that
  // fraction x rj = 200.
  const double T = 4000.0;
  const double expected = 3 * T * ru / (rj + ru) * rj;
  const double jams = j["jams"].get<double>();
  // The count of an alternating renewal process (flowing ~ Exp(rj), jammed of mean mu_j and at
  // most variance mu_j^2) over T: variance T (sigma_f^2 + sigma_j^2) / mu^3 per orifice, mu the
  // mean cycle. 4 of those standard deviations, or Poisson's where that is wider.
  const double mu_f = 1 / rj, mu_j = 1 / ru, mu = mu_f + mu_j;
  const double sd = std::sqrt(3 * T * (mu_f * mu_f + mu_j * mu_j) / (mu * mu * mu));
  const double band = 4.0 * std::max(sd, std::sqrt(expected));
  EXPECT_NEAR(jams, expected, band) << "expected " << expected;
  // Must fail: the count is nearer the expected than twice the rate or the plain chain's count
  // (jams shorter than 5 tau unseen: x exp(-5 ru)); a monitor that missed short jams fails here.
  const double plain = expected * std::exp(-5.0 * ru);
  EXPECT_LT(std::fabs(jams - expected), std::fabs(jams - 2 * expected));
  EXPECT_LT(std::fabs(jams - expected), std::fabs(jams - plain)) << "plain chain's count " << plain;
  // The jams last 10 tau on average, as 1 / ru says: the time spent jammed is T x 3 x rj / (rj + ru).
  // (Jams still on at the end are left out: at most 3 of ~200.)
  double jammed = 0.0;
  std::ifstream ev(dir / "run" / "events.jsonl");
  for (std::string line; std::getline(ev, line);) {
    const auto e = nlohmann::json::parse(line);
    if (e["event"] == "unjam") jammed += e["duration"].get<double>();
  }
  const double jammed_expected = T * 3 * rj / (rj + ru);
  // The jammed time of the same renewal process: variance T (mu_f^2 sigma_j^2 + mu_j^2 sigma_f^2) / mu^3
  // per orifice (sigma_j^2 <= mu_j^2, sigma_f = mu_f); 4 standard deviations.
  const double sd_jammed = std::sqrt(3 * T * (mu_f * mu_f * mu_j * mu_j + mu_j * mu_j * mu_f * mu_f) / (mu * mu * mu));
  EXPECT_NEAR(jammed, jammed_expected, 4.0 * sd_jammed);
}

TEST(KinematicRun, MultipassPassesChain) {
  const fs::path dir = jamix::test::scratch_dir("kin_multipass");
  fs::remove_all(dir);
  run_kin(kScene, dir.string(), {"silo.feed=\"multipass\"", "integration.duration=150"});
  std::ifstream in(dir / "passes.csv");
  std::string line;
  std::getline(in, line);
  ASSERT_EQ(line, "id,color,t_entry,t_exit,x_entry,x_exit,state,first,x_buried,t_buried");  // no surface: NaN burials
  std::map<long, double> last_exit;
  int chained = 0, rows = 0;
  while (std::getline(in, line)) {
    long id, color, state, first;
    double t0, t1, x0, x1;
    ASSERT_EQ(std::sscanf(line.c_str(), "%ld,%ld,%lf,%lf,%lf,%lf,%ld,%ld", &id, &color, &t0, &t1, &x0, &x1, &state, &first), 8);
    ++rows;
    if (auto it = last_exit.find(id); it != last_exit.end()) {
      EXPECT_NEAR(x0, it->second, 1e-9) << "grain " << id << " re-entered away from where it left";
      ++chained;
    }
    last_exit[id] = x1;
  }
  EXPECT_GT(rows, 500);
  EXPECT_GT(chained, 100);
}

TEST(KinematicRun, StoppedAndResumedRepeatsTheUninterruptedRun) {
  // Multipass, controlled valves and mixing: every piece of state a checkpoint carries
  // (points, random streams, valves, controller, open passes, files) is exercised.
  // Jam chains too (rates high enough that several jam and unjam within the run).
  const fs::path rates_file = jamix::test::scratch_root() / "kin_resume_rates.json";
  nlohmann::json rates = {{"model", "jamix.markov_jamming"},
                          {"pooled", {{"jam", nlohmann::json::array()}, {"unjam", nlohmann::json::array()}}}};
  for (int m = 0; m < 3; ++m) {
    // 0.3 per tau: ~20 jams expected in the 40 tau (at 0.05 none at all was a few per cent likely).
    rates["pooled"]["jam"].push_back({{"neighbours_flowing", m}, {"rate", 0.3}, {"events", 1}, {"exposure", 20}});
    rates["pooled"]["unjam"].push_back({{"neighbours_flowing", m}, {"rate", 0.1}, {"events", 1}, {"exposure", 10}});
  }
  std::ofstream(rates_file) << rates.dump();
  const std::vector<std::string> scene_set = {"silo.feed=\"multipass\"", "integration.duration=40",
                                              "protocol.kind=\"controlled\"", "protocol.T=2.0",
                                              "protocol.switch_orifices=[1, 3]",
                                              "kinematic.markov_rates=\"" + rates_file.string() + "\""};
  const fs::path a = jamix::test::scratch_dir("kin_whole"), b = jamix::test::scratch_dir("kin_stopped");
  fs::remove_all(a);
  fs::remove_all(b);
  const auto whole = run_kin(kScene, a.string(), scene_set);
  // The same run stopped twice on the way (as a kill would leave it) and resumed each time.
  Scene s = parse_scene(kScene, "kin.toml", scene_set);
  RunConfig c;
  c.out = b.string();
  c.quiet = true;
  c.stop_after_samples = 150;
  std::ostringstream log;
  ASSERT_EQ(run_kinematic(s, c, log), 4) << log.str();
  c.resume = true;
  ASSERT_EQ(run_kinematic(s, c, log), 4) << log.str();
  c.stop_after_samples = -1;
  ASSERT_EQ(run_kinematic(s, c, log), 0) << log.str();
  EXPECT_GT(whole["jams"].get<int>(), 0) << "no jam: the chains' state was not exercised";
  for (const char* f : {"efflux.csv", "events.jsonl", "passes.csv", "mixing.csv", "mixing_boxes.csv"}) {
    ASSERT_FALSE(slurp(a / f).empty()) << f;
    EXPECT_EQ(slurp(a / f), slurp(b / f)) << f << " differs after stop and resume";
  }
  nlohmann::json resumed;
  std::ifstream(b / "summary.json") >> resumed;
  EXPECT_EQ(resumed["flow_rate"], whole["flow_rate"]);
  EXPECT_EQ(resumed["drop"], whole["drop"]);
  EXPECT_EQ(resumed["steps"], whole["steps"]);
  // A resume of the finished run changes nothing; a resume without a checkpoint is refused.
  const std::string before = slurp(b / "summary.json");
  ASSERT_EQ(run_kinematic(s, c, log), 0);
  EXPECT_EQ(slurp(b / "summary.json"), before);
  RunConfig none = c;
  none.out = (jamix::test::scratch_dir("kin_nothing")).string();
  fs::remove_all(none.out);
  EXPECT_THROW(run_kinematic(s, none, log), jamix::InputError);
}

// Grain moves made by the model's own field at a known B (the exact formula,
// RK4 with a fixed 0.01 tau step: not the fit's integrator), drifting at
// u (1 + b_p / B) as the model's points do on average, with Gaussian scatter
// <dx^2> = 2 b_p dz at arrival.
std::vector<TransportSample> moves_at(double B, double b_p, std::uint64_t seed) {
  const auto g = three_orifices();
  KinematicField f(g, 17.0, B, 0.25);
  f.set_fluxes({2.4, 2.4, 2.4});
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> ux(0.5, 29.5), uz(3.0, 16.0);
  std::normal_distribution<double> normal;
  std::vector<TransportSample> out;
  while (out.size() < 400) {
    const double x0 = ux(rng), z0 = uz(rng), z1 = 1.0;
    double x = x0, z = z0, t = 0.0;
    const double h = 0.01;
    auto vel = [&](double a, double b) {
      const auto [u, v] = f.velocity_exact(std::clamp(a, 0.0, 30.0), std::max(b, 0.0));
      return std::pair{u * (1.0 + b_p / B), -v};
    };
    while (z > z1 && t < 400.0) {
      const auto [k1x, k1z] = vel(x, z);
      const auto [k2x, k2z] = vel(x + 0.5 * h * k1x, z + 0.5 * h * k1z);
      const auto [k3x, k3z] = vel(x + 0.5 * h * k2x, z + 0.5 * h * k2z);
      const auto [k4x, k4z] = vel(x + h * k3x, z + h * k3z);
      const double xn = x + h / 6 * (k1x + 2 * k2x + 2 * k3x + k4x), zn = z + h / 6 * (k1z + 2 * k2z + 2 * k3z + k4z);
      if (zn <= z1) {
        const double a = (z - z1) / (z - zn);
        t += a * h, x += a * (xn - x), z = z1;
        break;
      }
      x = xn, z = zn, t += h;
    }
    if (z > z1) continue;  // a grain on a wall that never came down: not a move
    out.push_back({x0, z0, x + std::sqrt(2.0 * b_p * (z0 - z1)) * normal(rng), z1, t});
  }
  return out;
}

TEST(KinematicFit, RecoversTheTransportConstantsOfItsOwnField) {
  const auto g = three_orifices();
  const std::vector<double> q{2.4, 2.4, 2.4};
  // B = 1.2 d, b_p = 0.3 d: the fit finds B within 3 % (grid step 19 %, refined by the parabola;
  // the two integrators and the table differ by far less) and b_p within 20 % (400 draws of a
  // variance: 7 % standard error, plus what the clamped paths near the walls do).
  const TransportFit a = fit_transport(g, 17.0, q, moves_at(1.2, 0.3, 1));
  EXPECT_NEAR(a.diffusion_length, 1.2, 0.03 * 1.2);
  EXPECT_NEAR(a.grain_diffusion, 0.3, 0.2 * 0.3);
  EXPECT_LT(a.rms_log_time, 0.02);
  EXPECT_GT(a.rms_log_time_at_default, 5.0 * a.rms_log_time);  // B = 2 d is measurably wrong for these moves
  // Moves made at B = 4 d are not fitted with 1.2 (the comparison can fail).
  const TransportFit b = fit_transport(g, 17.0, q, moves_at(4.0, 0.3, 2));
  EXPECT_NEAR(b.diffusion_length, 4.0, 0.03 * 4.0);
  EXPECT_GT(std::fabs(b.diffusion_length - a.diffusion_length), 2.0);
  // Too few moves, or no flow: refused with the reason.
  EXPECT_THROW(fit_transport(g, 17.0, q, std::vector<TransportSample>(5, {5, 10, 5, 1, 10})), jamix::InputError);
  EXPECT_THROW(fit_transport(g, 17.0, {0, 0, 0}, moves_at(1.2, 0.3, 1)), jamix::InputError);
}

}  // namespace
