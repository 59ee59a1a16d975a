#include "reflpose/solver/decomposition.h"

#include <gtest/gtest.h>

#include <random>

#include "reflpose/core/gbr.h"
#include "reflpose/core/rotation.h"
#include "reflpose/solver/combined_transform.h"

namespace reflpose {
namespace {

struct Case {
  Mat3 R;
  EulerZXZ e;
  Gbr g1, g2;
  Mat3 G21;
};

Case RandomCase(std::mt19937_64& rng) {
  std::uniform_real_distribution<double> u(-kPi, kPi), ue(DegToRad(10), DegToRad(80));
  std::normal_distribution<double> nd(0, 1);
  Case c;
  c.e = EulerZXZ{u(rng), ue(rng), u(rng)};
  c.R = EulerZXZToRotation(c.e);
  c.g1 = Gbr{0.5 * nd(rng), 0.5 * nd(rng), std::exp(0.5 * nd(rng))};
  c.g2 = Gbr{0.5 * nd(rng), 0.5 * nd(rng), std::exp(0.5 * nd(rng))};
  c.G21 = CombinedTransform(c.R, c.g1, c.g2);
  return c;
}

TEST(Decomposition, RoundTripAtTrueEta) {
  std::mt19937_64 rng(11);
  for (int i = 0; i < 1000; ++i) {
    const Case c = RandomCase(rng);
    const auto d = DecomposeG21(c.G21, c.e.phi, c.e.eta, c.e.theta);
    ASSERT_TRUE(d);
    EXPECT_LT(RotationErrorDeg(d->R21, c.R), 1e-9);
    EXPECT_NEAR(d->g1.mu, c.g1.mu, 1e-8);
    EXPECT_NEAR(d->g1.nu, c.g1.nu, 1e-8);
    EXPECT_NEAR(d->g1.lambda, c.g1.lambda, 1e-8);
    EXPECT_NEAR(d->g2.mu, c.g2.mu, 1e-8);
    EXPECT_NEAR(d->g2.nu, c.g2.nu, 1e-8);
    EXPECT_NEAR(d->g2.lambda, c.g2.lambda, 1e-8);
    EXPECT_LT(d->recompose_sq_error, 1e-18);
  }
}

TEST(Decomposition, EverySameSignEtaDecomposesWrongSignIsRejected) {
  // The ambiguity of supplement A: any eta of the right sign explains G21 exactly.
  std::mt19937_64 rng(12);
  for (int i = 0; i < 200; ++i) {
    const Case c = RandomCase(rng);
    for (double eta_deg : {5.0, 30.0, 90.0, 150.0}) {
      const auto d = DecomposeG21(c.G21, c.e.phi, DegToRad(eta_deg), c.e.theta);
      ASSERT_TRUE(d) << eta_deg;
      EXPECT_LT((CombinedTransform(d->R21, d->g1, d->g2) - c.G21).norm(), 1e-9);
      EXPECT_GT(d->g1.lambda, 0.0);
      EXPECT_GT(d->g2.lambda, 0.0);
      EXPECT_FALSE(DecomposeG21(c.G21, c.e.phi, DegToRad(-eta_deg), c.e.theta)) << eta_deg;
    }
  }
}

TEST(Decomposition, DegenerateEtaAndBadInputRejected) {
  std::mt19937_64 rng(13);
  const Case c = RandomCase(rng);
  EXPECT_FALSE(DecomposeG21(c.G21, c.e.phi, 0.0, c.e.theta));
  EXPECT_FALSE(DecomposeG21(c.G21, c.e.phi, kPi, c.e.theta));
  EXPECT_FALSE(DecomposeG21(-c.G21, c.e.phi, c.e.eta, c.e.theta));  // det < 0
}

}  // namespace
}  // namespace reflpose
