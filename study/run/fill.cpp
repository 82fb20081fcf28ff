#include "jamix/study/run/fill.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

#include "jamix/dem/errors.hpp"

namespace jamix::study {

void FillDef::validate() const {
  if (!(ke_threshold > 0.0))
    throw InputError(fmt::format("fill.ke_threshold = {} m g d: must be positive (the paper uses 1e-8)", ke_threshold));
  if (!(max_time > 0.0)) throw InputError(fmt::format("fill.max_time = {} tau: must be positive", max_time));
  if (!(check_every > 0.0)) throw InputError(fmt::format("fill.check_every = {} tau: must be positive", check_every));
}

std::vector<double> free_surface_profile(const dem::World& world, double width, double bin) {
  const int nb = std::max(1, static_cast<int>(std::floor(width / bin)));
  std::vector<double> top(nb, -INFINITY);
  const auto& s = world.state();
  for (std::size_t i = 0; i < s.size(); ++i) {
    if (world.info().wall[i] || s.position[i][2] <= 0.0 || s.velocity[i][2] < -1.0) continue;
    const int b = free_surface_bin(s.position[i][0], width, nb);
    top[b] = std::max(top[b], s.position[i][2] + s.radius[i]);
  }
  return top;
}

double free_surface_height(const dem::World& world, double width, double bin) {
  double sum = 0.0;
  int used = 0;
  for (double t : free_surface_profile(world, width, bin))
    if (std::isfinite(t)) sum += t, ++used;
  return used ? sum / used : 0.0;
}

FillResult settle(dem::World& world, const FillDef& def, Progress* progress,
                  const std::function<void(const FillResult&)>& after_check, double t_start) {
  def.validate();
  const auto start = std::chrono::steady_clock::now();
  const std::uint64_t first_step = world.step_count();
  const double t0 = t_start >= 0.0 ? t_start : world.time();
  const auto steps_per_check = static_cast<std::uint64_t>(std::max(1.0, std::round(def.check_every / world.dt())));
  const double n_mobile = static_cast<double>(std::max<std::size_t>(1, world.mobile_count()));
  FillResult r;
  double ke_first = -1.0;
  while (true) {
    world.run(steps_per_check);
    // Translational only: spin about a contact line is never damped
    // (World::translational_kinetic_energy), and it must not hold a fill up.
    r.ke_per_grain = world.translational_kinetic_energy() / n_mobile;
    if (!std::isfinite(r.ke_per_grain))
      throw SimulationError(fmt::format("fill: kinetic energy became {} at t = {} tau; the step is too large for the "
                                        "contact stiffness or grains were created overlapping",
                                        r.ke_per_grain, world.time()));
    if (ke_first < 0.0) ke_first = std::max(r.ke_per_grain, def.ke_threshold * 10.0);
    if (progress) {
      const double span = std::log(ke_first / def.ke_threshold);
      const double done = std::clamp(std::log(ke_first / std::max(r.ke_per_grain, 1e-300)) / span, 0.0, 1.0);
      progress->update(done, fmt::format("t {:.1f} tau, KE/grain {:.2e}", world.time() - t0, r.ke_per_grain));
    }
    r.time = world.time() - t0;
    r.steps = world.step_count() - first_step;
    if (r.ke_per_grain < def.ke_threshold) {
      r.settled = true;
      break;
    }
    if (world.time() - t0 >= def.max_time) break;
    if (after_check) after_check(r);
  }
  r.time = world.time() - t0;
  r.steps = world.step_count() - first_step;
  r.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  if (progress) progress->finish(fmt::format("t {:.1f} tau, KE/grain {:.2e}", r.time, r.ke_per_grain));
  return r;
}

}  // namespace jamix::study
