// The contact law alone, as a pure function (contact_law.hpp), against values
// worked out by hand from the formulas of LAMMPS gran/hooke/history.
#include <gtest/gtest.h>

#include <cmath>

#include "jamix/dem/contact_law.hpp"
#include "jamix/dem/errors.hpp"

namespace {

using jamix::Vec3;
using jamix::dem::ContactInput;
using jamix::dem::ContactParams;
using jamix::dem::hooke_history;
using jamix::dem::HookeHistoryLaw;

ContactInput resting_pair(double overlap) {
  // Grain i directly above grain j, both d = 1, touching with `overlap`.
  const double r = 1.0 - overlap;
  return {Vec3(0, 0, r), r * r, 0.5, 0.5, Vec3::Zero(), Vec3::Zero(), Vec3::Zero(), 0.5};
}

TEST(ContactLaw, StaticNormalForceIsTheSpring) {
  const auto law = HookeHistoryLaw::from(ContactParams{});
  Vec3 shear = Vec3::Zero();
  const auto out = hooke_history(law, resting_pair(1e-3), shear, 1e-4, true);
  EXPECT_NEAR(out.force[2], 2e5 * 1e-3, 1e-9);  // k_n delta, pushing i (above) up
  EXPECT_DOUBLE_EQ(out.force[0], 0.0);
  EXPECT_TRUE(out.torque_arm.isZero(0.0));
}

TEST(ContactLaw, DashpotOpposesApproachWithEffectiveMass) {
  const auto law = HookeHistoryLaw::from(ContactParams{});
  for (double meff : {0.5, 1.0}) {  // mobile pair, and a grain against a frozen partner (m_eff = m)
    ContactInput in = resting_pair(1e-3);
    in.v_rel = Vec3(0, 0, -0.2);  // i moving down onto j
    in.meff = meff;
    Vec3 shear = Vec3::Zero();
    const auto out = hooke_history(law, in, shear, 1e-4, true);
    // F_n = k_n delta - m_eff gamma_n v_n, with v_n = -0.2 along the normal.
    EXPECT_NEAR(out.force[2], 2e5 * 1e-3 + meff * 50.0 * 0.2, 1e-9);
  }
}

TEST(ContactLaw, TangentialSpringAccumulatesAndIsCapped) {
  ContactParams p;
  p.mu = 0.5;
  const auto law = HookeHistoryLaw::from(p);
  ContactInput in = resting_pair(1e-3);
  in.v_rel = Vec3(0.1, 0, 0);  // i slides along +x over j
  Vec3 shear = Vec3::Zero();
  const double dt = 1e-4;
  auto out = hooke_history(law, in, shear, dt, true);
  // One step: shear = v_t dt, F_t = -k_t shear (below the cap 0.5 * 200 = 100).
  EXPECT_NEAR(shear[0], 0.1 * dt, 1e-18);
  EXPECT_NEAR(out.force[0], -law.kt * 0.1 * dt, 1e-12);
  // The lever term is (delta x F_t) / r: torque_i = -R_i (n x F_t).
  EXPECT_NEAR(out.torque_arm[1], out.force[0], 1e-12);  // z-hat x x-hat = y-hat
  // Keep sliding until the spring would exceed mu F_n: the force stays on the cap.
  for (int s = 0; s < 100000; ++s) out = hooke_history(law, in, shear, dt, true);
  const double cap = 0.5 * 2e5 * 1e-3;
  EXPECT_NEAR(out.force[0], -cap, 1e-9);
  EXPECT_NEAR(law.kt * shear.norm(), cap, 1e-9);  // stored shear rescaled consistently (gamma_t = 0)
}

TEST(ContactLaw, HistoryIsRotatedIntoTheTangentPlane) {
  const auto law = HookeHistoryLaw::from(ContactParams{});
  ContactInput in = resting_pair(1e-3);
  Vec3 shear(1e-5, 0, 1e-5);  // has a component along the normal (z)
  hooke_history(law, in, shear, 1e-4, true);
  EXPECT_NEAR(shear[2], 0.0, 1e-20);
  EXPECT_NEAR(shear[0], 1e-5, 1e-20);
}

TEST(ContactLaw, SetupPassLeavesHistoryUntouched) {
  const auto law = HookeHistoryLaw::from(ContactParams{});
  ContactInput in = resting_pair(1e-3);
  in.v_rel = Vec3(0.1, 0, 0);
  Vec3 shear(1e-5, 0, 1e-5);
  const Vec3 before = shear;
  hooke_history(law, in, shear, 1e-4, false);
  EXPECT_EQ(shear, before);
}

TEST(ContactLaw, RotationEntersTheSlidingVelocity) {
  // Grain i above j, spinning about +y: its contact point (below its centre)
  // moves at w x (-R z) = -w R x... for w = +y: y x (-z) = -x, so v = -w R x-hat.
  const auto law = HookeHistoryLaw::from(ContactParams{});
  ContactInput in = resting_pair(1e-3);
  in.omega_i = Vec3(0, 2.0, 0);
  Vec3 shear = Vec3::Zero();
  hooke_history(law, in, shear, 1e-4, true);
  // Sliding velocity of i's contact point relative to j: -w R = -2 * 0.5 * (r / r)... LAMMPS uses
  // wr = R_i w_i / r and delta x wr, i.e. -1.0 * (R_i / r) * r = -R_i w along x.
  EXPECT_NEAR(shear[0], -2.0 * 0.5 * 1e-4, 1e-15);
}

TEST(ContactLaw, DampflagOffDisablesTangentialDamping) {
  ContactParams p;
  p.gamma_t = 25.0;
  p.dampflag = false;
  EXPECT_EQ(HookeHistoryLaw::from(p).gamma_t, 0.0);
  p.dampflag = true;
  EXPECT_EQ(HookeHistoryLaw::from(p).gamma_t, 25.0);
}

TEST(ContactParams, FromCollisionInvertsTimeAndRestitution) {
  const auto p = ContactParams::from_collision(5e-3, 0.9, 0.5);
  const double tc = M_PI / std::sqrt(p.kn / 0.5 - 0.25 * p.gamma_n * p.gamma_n);
  EXPECT_NEAR(tc, 5e-3, 1e-15);
  EXPECT_NEAR(std::exp(-0.5 * p.gamma_n * tc), 0.9, 1e-14);
}

TEST(ContactParams, BadValuesAreRefusedByName) {
  auto message = [](ContactParams p) {
    try {
      p.validate();
    } catch (const jamix::InputError& e) {
      return std::string(e.what());
    }
    return std::string();
  };
  ContactParams p;
  p.kn = -1;
  EXPECT_NE(message(p).find("contact.kn = -1"), std::string::npos) << message(p);
  p = ContactParams{};
  p.mu = -0.1;
  EXPECT_NE(message(p).find("contact.mu = -0.1"), std::string::npos) << message(p);
  p = ContactParams{};
  p.gamma_n = std::nan("");
  EXPECT_NE(message(p).find("contact.gamma_n"), std::string::npos);
  EXPECT_EQ(message(ContactParams{}), "");  // the defaults are valid
}

}  // namespace
