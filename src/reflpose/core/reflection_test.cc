#include "reflpose/core/reflection.h"

#include <gtest/gtest.h>

#include <random>

#include "reflpose/core/gbr.h"
#include "reflpose/core/rotation.h"

namespace reflpose {
namespace {

TEST(Reflection, FacingNormalReflectsTowardCamera) {
  const Vec3 n(0, 0, -1);
  EXPECT_LT((Reflect(n) - OmegaO()).norm(), 1e-15);
  EXPECT_LT((ReflectInverse(OmegaO()) - n).norm(), 1e-15);
}

TEST(Reflection, RoundTripAndMirrorLaw) {
  std::mt19937 rng(3);
  std::normal_distribution<double> nd(0.0, 1.0);
  for (int i = 0; i < 500; ++i) {
    Vec3 n(nd(rng), nd(rng), -std::abs(nd(rng)) - 0.01);
    n.normalize();
    const Vec3 l = Reflect(n);
    EXPECT_NEAR(l.norm(), 1.0, 1e-12);
    // Equal angles to the normal, coplanar with it and omega_o.
    EXPECT_NEAR(l.dot(n), OmegaO().dot(n), 1e-12);
    EXPECT_NEAR(l.cross(OmegaO()).dot(n), 0.0, 1e-12);
    EXPECT_LT((ReflectInverse(l) - n).norm(), 1e-9);
    // refl is scale invariant in n.
    EXPECT_LT((Reflect<double>(3.0 * n) - l).norm(), 1e-12);
  }
}

TEST(Reflection, AngleAlphaMapsToTwoAlpha) {
  const double alpha = 0.3;
  const Vec3 n(std::sin(alpha), 0.0, -std::cos(alpha));
  EXPECT_NEAR(AngleBetween(Reflect(n), OmegaO()), 2 * alpha, 1e-12);
  EXPECT_NEAR(AngleBetween(Vec3(1, 0, 0), Vec3(-1, 1e-9, 0)), kPi, 1e-8);
}

}  // namespace
}  // namespace reflpose
