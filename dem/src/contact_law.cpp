#include "jamix/dem/contact_law.hpp"

#include <fmt/format.h>

#include <cmath>
#include <numbers>

#include "jamix/dem/errors.hpp"

namespace jamix::dem {

ContactParams ContactParams::from_collision(double t_c, double e, double meff) {
  if (!(t_c > 0.0) || !std::isfinite(t_c))
    throw InputError(fmt::format("collision time t_c = {} tau: must be a positive number", t_c));
  if (!(e > 0.0 && e <= 1.0))
    throw InputError(fmt::format("restitution e = {}: must lie in (0, 1]", e));
  if (!(meff > 0.0)) throw InputError(fmt::format("effective mass = {} m: must be positive", meff));
  ContactParams p;
  // e = exp(-gamma_n t_c / 2)  =>  gamma_n = -2 ln(e) / t_c
  p.gamma_n = -2.0 * std::log(e) / t_c;
  // t_c = pi / sqrt(k_n/m_eff - gamma_n^2/4)  =>  k_n = m_eff (pi^2 / t_c^2 + gamma_n^2 / 4)
  p.kn = meff * (std::numbers::pi * std::numbers::pi / (t_c * t_c) + 0.25 * p.gamma_n * p.gamma_n);
  return p;
}

void ContactParams::validate() const {
  auto positive = [](const char* key, double v, const char* what) {
    if (!(v > 0.0) || !std::isfinite(v))
      throw InputError(fmt::format("contact.{} = {}: must be a positive finite number ({})", key, v, what));
  };
  auto non_negative = [](const char* key, double v, const char* what) {
    if (!(v >= 0.0) || !std::isfinite(v))
      throw InputError(fmt::format("contact.{} = {}: must be >= 0 ({})", key, v, what));
  };
  positive("kn", kn, "normal stiffness in m g / d; the paper uses 2e6");
  positive("kt_over_kn", kt_over_kn, "tangential over normal stiffness; 2/7 is the usual choice; use mu = 0 for "
           "frictionless grains");
  non_negative("gamma_n", gamma_n, "normal damping rate in 1/tau; the paper uses 50");
  non_negative("gamma_t", gamma_t, "tangential damping rate in 1/tau; the paper uses 0");
  non_negative("mu", mu, "Coulomb friction coefficient; the paper uses 0.5");
}

}  // namespace jamix::dem
