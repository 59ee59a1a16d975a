#include "reflpose/core/rotation.h"

#include <gtest/gtest.h>

#include <random>

namespace reflpose {
namespace {

TEST(Rotation, EulerMatchesConventionEntries) {
  const double phi = 0.3, eta = 0.7, theta = -1.1;
  const Mat3 R = EulerZXZToRotation<double>(phi, eta, theta);
  EXPECT_NEAR(R(0, 2), std::sin(phi) * std::sin(eta), 1e-15);
  EXPECT_NEAR(R(1, 2), -std::cos(phi) * std::sin(eta), 1e-15);
  EXPECT_NEAR(R(2, 0), -std::sin(theta) * std::sin(eta), 1e-15);
  EXPECT_NEAR(R(2, 1), std::cos(theta) * std::sin(eta), 1e-15);
  EXPECT_NEAR(R(2, 2), std::cos(eta), 1e-15);
  EXPECT_TRUE(IsRotation(R, 1e-12));
}

TEST(Rotation, EulerRoundTripBothSignsOfEta) {
  std::mt19937 rng(12345);
  std::uniform_real_distribution<double> ang(-kPi, kPi), eta_d(0.01, kPi - 0.01);
  for (int i = 0; i < 2000; ++i) {
    const EulerZXZ e{ang(rng), eta_d(rng), ang(rng)};
    const Mat3 R = EulerZXZToRotation(e);
    const EulerZXZ back = RotationToEulerZXZ(R);
    EXPECT_NEAR(WrapAngle(back.phi - e.phi), 0.0, 1e-9);
    EXPECT_NEAR(back.eta, e.eta, 1e-9);
    EXPECT_NEAR(WrapAngle(back.theta - e.theta), 0.0, 1e-9);
    // The sin(eta) < 0 branch is the same rotation.
    const EulerZXZ neg = RotationToEulerZXZ(R, /*negative_eta=*/true);
    EXPECT_LT(neg.eta, 0.0);
    EXPECT_LT(RotationErrorDeg(EulerZXZToRotation(neg), R), 1e-7);
  }
}

TEST(Rotation, EulerNegativeEtaInputRecoversSameRotation) {
  const Mat3 R = EulerZXZToRotation<double>(0.4, -0.9, 2.0);
  const EulerZXZ e = RotationToEulerZXZ(R);
  EXPECT_GT(e.eta, 0.0);
  EXPECT_NEAR(e.eta, 0.9, 1e-12);
  EXPECT_LT(RotationErrorDeg(EulerZXZToRotation(e), R), 1e-7);
}

TEST(Rotation, EulerGimbalCasesEtaNearZeroAndPi) {
  for (double eta : {0.0, 1e-12, kPi, kPi - 1e-12}) {
    const Mat3 R = EulerZXZToRotation<double>(0.8, eta, -0.3);
    const EulerZXZ e = RotationToEulerZXZ(R);
    EXPECT_EQ(e.theta, 0.0);
    EXPECT_LT(RotationErrorDeg(EulerZXZToRotation(e), R), 1e-6) << "eta=" << eta;
  }
}

TEST(Rotation, GeodesicErrorSmallAndLargeAngles) {
  const Mat3 A = EulerZXZToRotation<double>(0.1, 0.5, 0.2);
  for (double deg : {1e-6, 1e-3, 1.0, 45.0, 179.0}) {
    const Mat3 B = RotationFromAxisAngle(Vec3(1, 2, 3).normalized() * DegToRad(deg)) * A;
    EXPECT_NEAR(RotationErrorDeg(B, A), deg, 1e-7 * std::max(1.0, deg));
  }
}

TEST(Rotation, IsRotationRejectsBadMatrices) {
  EXPECT_TRUE(IsRotation(Mat3::Identity()));
  Mat3 M = Mat3::Identity();
  M(0, 0) = -1.0;  // reflection
  EXPECT_FALSE(IsRotation(M));
  M = Mat3::Identity() * 1.01;
  EXPECT_FALSE(IsRotation(M));
  M = Mat3::Identity();
  M(1, 1) = std::nan("");
  EXPECT_FALSE(IsRotation(M));
}

TEST(Rotation, WrapAngleRange) {
  EXPECT_NEAR(WrapAngle(3 * kPi), kPi, 1e-12);
  EXPECT_NEAR(WrapAngle(-kPi / 2), -kPi / 2, 1e-15);
  EXPECT_NEAR(WrapAngle(2 * kPi + 0.1), 0.1, 1e-12);
}

}  // namespace
}  // namespace reflpose
