#include "jamix/dem/time_step.hpp"

#include <fmt/format.h>

#include <algorithm>
#include <cmath>
#include <numbers>

#include "jamix/dem/errors.hpp"

namespace jamix::dem {

double collision_time(const ContactParams& c, double meff) {
  const double omega0_sq = c.kn / meff;
  const double damped_sq = omega0_sq - 0.25 * c.gamma_n * c.gamma_n;
  if (!(damped_sq > 0.0))
    throw InputError(fmt::format(
        "contact.gamma_n = {} is overdamped for k_n = {} and m_eff = {} (gamma_n^2/4 >= k_n/m_eff): grains never "
        "bounce and the collision time is undefined; lower gamma_n below {} or give integration.dt explicitly",
        c.gamma_n, c.kn, meff, 2.0 * std::sqrt(omega0_sq)));
  return std::numbers::pi / std::sqrt(damped_sq);
}

double restitution(const ContactParams& c, double meff) {
  return std::exp(-0.5 * c.gamma_n * collision_time(c, meff));
}

double oscillator_stability_bound(double omega, double gamma) {
  if (omega <= 0.0) return std::numeric_limits<double>::infinity();
  return (std::sqrt(gamma * gamma + 4.0 * omega * omega) - gamma) / (omega * omega);
}

double stability_bound(const ContactParams& c, double lightest_mass, double inertia_factor) {
  const double m = lightest_mass;
  const double omega_n = std::sqrt(c.kn / (0.5 * m));
  // Tangential compliance of one grain at its contact point: translation 1/m
  // plus rotation R^2/I = 1/(inertia_factor m).
  const double per_grain = 1.0 / m + 1.0 / (inertia_factor * m);
  const double omega_t = std::sqrt(c.kt() * 2.0 * per_grain);
  return std::min(oscillator_stability_bound(omega_n, c.gamma_n),
                  oscillator_stability_bound(omega_t, c.effective_gamma_t()));
}

}  // namespace jamix::dem
