#include "reflpose/core/rm_layout.h"

#include <gtest/gtest.h>

#include "reflpose/core/reflection.h"
#include "reflpose/core/rotation.h"

namespace reflpose {
namespace {

TEST(RmLayout, PixelDiskRoundTrip) {
  for (int s : {8, 64, 128}) {
    for (int i = 0; i < s; i += 3) {
      for (int j = 0; j < s; j += 5) {
        const Vec2 p = PixelOfDisk(DiskOfPixel(i, j, s), s);
        EXPECT_NEAR(p.x(), j, 1e-9);
        EXPECT_NEAR(p.y(), i, 1e-9);
      }
    }
  }
}

TEST(RmLayout, BothLayoutsRoundTripNormals) {
  for (double a = -0.95; a <= 0.95; a += 0.1) {
    for (double b = -0.95; b <= 0.95; b += 0.1) {
      if (a * a + b * b > 0.98) continue;
      for (RmLayout l : {RmLayout::kNormal, RmLayout::kReflection}) {
        const Vec3 n = NormalOfDisk(Vec2(a, b), l);
        EXPECT_NEAR(n.norm(), 1.0, 1e-12);
        EXPECT_LE(n.z(), 0.0);
        EXPECT_LT((DiskOfNormal(n, l) - Vec2(a, b)).norm(), 1e-9);
      }
    }
  }
}

TEST(RmLayout, ReflectionLayoutCentreRimAndAngle) {
  EXPECT_LT((ReflectionFromDisk(0, 0) - OmegaO()).norm(), 1e-15);  // the world behind the camera
  EXPECT_LT((ReflectionFromDisk(1, 0) + OmegaO()).norm(), 1e-12);  // straight behind the object
  const double alpha = 0.4;  // a normal at alpha from omega_o reflects to r = 2 alpha / pi
  const Vec3 n(std::sin(alpha), 0, -std::cos(alpha));
  EXPECT_NEAR(DiskOfNormal(n, RmLayout::kReflection).norm(), 2 * alpha / kPi, 1e-12);
}

}  // namespace
}  // namespace reflpose
