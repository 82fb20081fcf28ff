// The time step's cost in accuracy at two bodies (issue 21, part 1): how far
// each collision observable moves when the step is a coarser fraction of the
// collision time than the default t_c/50. Not a timing: the table is exact
// for the engine's arithmetic and takes a second. The silo-level rung (flow,
// mixing, jamming at each step) is the fidelity ladder's; see
// docs/performance.md, "The time step".
//
//   bench_time_step [--kn 2e5] [--steps-per-collision 50,35,25,20,15,10]
//
// The step is t_c / N for the lightest pair (two 0.85 d grains, as the
// engine's "auto" step), and every collision below is of that pair (or of a
// 0.85 d grain against a frozen 1.15 d wall grain), so N is how many steps
// resolve the stiffest contact of a scene. gamma_n scales with sqrt(k_n) so
// that e = 0.96 (the paper's) at every stiffness; the relative errors then
// depend on N alone (tests/dem/test_two_body.cpp, StiffnessFrom2e3To2e8).
#include <fmt/format.h>

#include <array>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>
#include <string>
#include <vector>

#include "jamix/dem/errors.hpp"
#include "jamix/dem/particles.hpp"
#include "jamix/dem/time_step.hpp"
#include "jamix/dem/two_body.hpp"

namespace {

using jamix::dem::CollisionDef;
using jamix::dem::CollisionResult;
using jamix::dem::ContactParams;

constexpr double kLightest = 0.85;      // [d] the smallest grain of d +- 0.15 d
constexpr double kReferenceSteps = 2000; // steps per collision of the converged reference
constexpr int kPhases = 8;               // touches spread over a step: the errors are the worst of them

struct Options {
  double kn = 2e5;
  std::vector<double> steps{50, 35, 25, 20, 15, 10};
};

Options parse(int argc, char** argv) {
  Options o;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= argc) throw jamix::InputError(fmt::format("{} needs a value", a));
      return argv[++i];
    };
    if (a == "--kn") {
      o.kn = std::atof(value().c_str());
      if (!(o.kn > 0)) throw jamix::InputError(fmt::format("--kn {}: allowed: a stiffness > 0 [m g / d]", o.kn));
    } else if (a == "--steps-per-collision") {
      o.steps.clear();
      std::stringstream ss(value());
      for (std::string item; std::getline(ss, item, ',');) {
        const double n = std::atof(item.c_str());
        if (!(n >= 2)) throw jamix::InputError(fmt::format("--steps-per-collision: {} is not a number >= 2", item));
        o.steps.push_back(n);
      }
    } else {
      throw jamix::InputError(fmt::format("unknown option {}; allowed: --kn K, --steps-per-collision N1,N2,...", a));
    }
  }
  return o;
}

CollisionResult collide(ContactParams c, double dt, double angle_deg, bool wall, double phase = 0.0) {
  CollisionDef def;
  def.phase = phase;
  def.contact = c;
  def.dt = dt;
  def.diameter = kLightest;
  def.frozen_partner = wall;
  def.impact_angle_deg = angle_deg;
  return jamix::dem::collide_two_grains(def);
}

}  // namespace

int main(int argc, char** argv) try {
  const Options o = parse(argc, argv);
  ContactParams c;
  c.kn = o.kn;
  c.gamma_n = 50.0 * std::sqrt(o.kn / 2e6);  // e = 0.96 at every stiffness
  const double m = jamix::dem::grain_mass(kLightest, jamix::dem::Dimension::Three);
  const double tc = jamix::dem::collision_time(c, 0.5 * m);
  const double e = jamix::dem::restitution(c, 0.5 * m);
  const double e_wall = jamix::dem::restitution(c, m);  // a frozen partner is infinitely heavy: m_eff = m
  const double bound = jamix::dem::stability_bound(c, m, jamix::dem::inertia_factor(jamix::dem::Dimension::Three));
  ContactParams undamped = c;
  undamped.gamma_n = 0.0;

  const double dt_ref = tc / kReferenceSteps;
  const CollisionResult ref_head = collide(c, dt_ref, 0, false);
  const CollisionResult ref_45 = collide(c, dt_ref, 45, false);
  const CollisionResult ref_80 = collide(c, dt_ref, 80, false);

  std::printf("# Two-body errors against the time step (bench_time_step --kn %g)\n\n", o.kn);
  std::printf("k_n = %g, gamma_n = %.6g (e = %.5f), lightest pair 0.85 d: t_c = %.6g tau, stability bound %.6g tau "
              "(t_c / %.2f)\n\n",
              c.kn, c.gamma_n, e, tc, bound, tc / bound);
  std::printf("Relative errors against the analytic damped oscillator (e, t_c; head-on, the lightest pair and the "
              "lightest grain on a frozen wall grain), the undamped energy ratio, and differences against the "
              "converged run at t_c/%.0f (the deepest overlap; oblique impacts at 45 deg, sticking, and 80 deg, "
              "sliding: normal e and tangential beta). Each is the largest over %d touches spread evenly over a step.\n\n",
              kReferenceSteps, kPhases);
  std::printf("| t_c / dt | dt [tau] | dt / bound | e (pair) | t_c (pair) | e (wall) | energy, undamped | deepest "
              "overlap | e, 45 deg | beta, 45 deg | beta, 80 deg |\n");
  std::printf("|---|---|---|---|---|---|---|---|---|---|---|\n");
  for (double n : o.steps) {
    const double dt = tc / n;
    // Each error is the largest over where in a step the touch falls.
    std::array<double, 8> worst{};  // one per error column of the table
    for (int k = 0; k < kPhases; ++k) {
      const double phase = static_cast<double>(k) / kPhases;
      const CollisionResult head = collide(c, dt, 0, false, phase);
      const CollisionResult wall = collide(c, dt, 0, true, phase);
      const CollisionResult flat = collide(undamped, dt, 0, false, phase);
      const CollisionResult at45 = collide(c, dt, 45, false, phase);
      const CollisionResult at80 = collide(c, dt, 80, false, phase);
      const std::array<double, 8> errors = {head.restitution / e - 1,
                                head.contact_time / tc - 1,
                                wall.restitution / e_wall - 1,
                                flat.energy_ratio - 1,
                                head.max_overlap / ref_head.max_overlap - 1,
                                at45.restitution - ref_45.restitution,
                                at45.tangential_restitution - ref_45.tangential_restitution,
                                at80.tangential_restitution - ref_80.tangential_restitution};
      for (std::size_t i = 0; i < errors.size(); ++i)
        if (std::fabs(errors[i]) > std::fabs(worst[i])) worst[i] = errors[i];
    }
    std::printf("| %.0f | %.4g | %.3f |", n, dt, dt / bound);
    for (double w : worst) std::printf(" %+.1e |", w);
    std::printf("\n");
  }
  std::printf("\nConverged values (t_c/%.0f): deepest overlap %.6g d (head-on at 1 d/tau), 45 deg: e %.5f, beta "
              "%.5f; 80 deg: beta %.5f\n",
              kReferenceSteps, ref_head.max_overlap, ref_45.restitution, ref_45.tangential_restitution,
              ref_80.tangential_restitution);
  return 0;
} catch (const jamix::InputError& e) {
  std::fprintf(stderr, "bench_time_step: %s\n", e.what());
  return 2;
}
