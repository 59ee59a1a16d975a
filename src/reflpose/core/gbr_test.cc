#include "reflpose/core/gbr.h"

#include <gtest/gtest.h>

#include <cmath>
#include <random>

#include "reflpose/core/rotation.h"

namespace reflpose {
namespace {

TEST(Gbr, InverseTransposeClosedForm) {
  const Gbr g{0.3, -0.7, 1.6};
  const Mat3 expected = GbrMatrix(g).inverse().transpose();
  EXPECT_LT((GbrInverseTranspose(g) - expected).norm(), 1e-14);
}

TEST(Gbr, DistortUndistortRoundTripAndFacesCamera) {
  std::mt19937 rng(7);
  std::normal_distribution<double> nd(0.0, 1.0);
  for (int i = 0; i < 500; ++i) {
    const Gbr g{0.5 * nd(rng), 0.5 * nd(rng), std::exp(0.5 * nd(rng))};
    Vec3 n(nd(rng), nd(rng), -std::abs(nd(rng)) - 0.05);
    n.normalize();
    const Vec3 d = GbrDistort(n, g);
    EXPECT_NEAR(d.norm(), 1.0, 1e-12);
    EXPECT_LT(d.z(), 0.0);  // lambda > 0 keeps visible normals visible
    EXPECT_LT((GbrUndistort(d, g) - n).norm(), 1e-12);
  }
}

TEST(Gbr, DistortionMatchesDepthTransform) {
  // A plane d = a u + b v has normal ~ (a, b, -1); under GBR the depth becomes
  // lambda d + mu u + nu v, whose normal must be Norm(G^-T n).
  const double a = 0.4, b = -0.2;
  const Gbr g{0.25, 0.6, 0.8};
  const Vec3 n = Vec3(a, b, -1.0).normalized();
  const Vec3 n_depth = Vec3(g.lambda * a + g.mu, g.lambda * b + g.nu, -1.0).normalized();
  EXPECT_LT((GbrDistort(n, g) - n_depth).norm(), 1e-12);
  EXPECT_NEAR(GbrDistortDepth(2.0, 1.0, 3.0, g), 0.8 * 2.0 + 0.25 + 1.8, 1e-15);
}

TEST(Gbr, CombinedTransformMapsDistortedNormals) {
  const Mat3 R21 = EulerZXZToRotation<double>(0.2, 0.6, -0.4);
  const Gbr g1{0.3, -0.1, 1.3}, g2{-0.5, 0.2, 0.7};
  const Mat3 G21 = CombinedTransform(R21, g1, g2);
  const Vec3 n2 = Vec3(0.2, -0.3, -0.9).normalized();
  const Vec3 n1 = R21 * n2;
  const Vec3 n1d = GbrDistort(n1, g1), n2d = GbrDistort(n2, g2);
  EXPECT_LT(((G21 * n2d).normalized() - n1d).norm(), 1e-12);
  EXPECT_NEAR(G21.determinant(), g2.lambda / g1.lambda, 1e-12);
  const Mat3 G12 = CombinedTransformInverse<double>(R21, g1.mu, g1.nu, g1.lambda, g2.mu,
                                                    g2.nu, g2.lambda);
  EXPECT_LT((G12 * G21 - Mat3::Identity()).norm(), 1e-12);
}

TEST(Gbr, RandomGbrIsSeededAndHasTheAugmentationSpread) {
  std::mt19937_64 a(7), b(7);
  const Gbr x = RandomGbr(a), y = RandomGbr(b);
  EXPECT_EQ(x.mu, y.mu);
  EXPECT_EQ(x.nu, y.nu);
  EXPECT_EQ(x.lambda, y.lambda);
  // mu, nu ~ sigma N(0,1), log lambda ~ log_lambda_sigma N(0,1): sample moments of 20000 draws.
  const int n = 20000;
  double s_mu = 0, s_mu2 = 0, s_nu2 = 0, s_ll = 0, s_ll2 = 0;
  for (int i = 0; i < n; ++i) {
    const Gbr g = RandomGbr(a, 0.5, 0.25);
    ASSERT_GT(g.lambda, 0.0);
    s_mu += g.mu;
    s_mu2 += g.mu * g.mu;
    s_nu2 += g.nu * g.nu;
    s_ll += std::log(g.lambda);
    s_ll2 += std::log(g.lambda) * std::log(g.lambda);
  }
  EXPECT_NEAR(s_mu / n, 0.0, 0.02);
  EXPECT_NEAR(std::sqrt(s_mu2 / n), 0.5, 0.02);
  EXPECT_NEAR(std::sqrt(s_nu2 / n), 0.5, 0.02);
  EXPECT_NEAR(s_ll / n, 0.0, 0.01);
  EXPECT_NEAR(std::sqrt(s_ll2 / n), 0.25, 0.01);
}

// A hemisphere-like bump of normals (n_z < 0 faces the camera) inside a disc mask.
void BumpNormals(int size, Image* normals, Image* mask) {
  *normals = Image(size, size, 3);
  *mask = Image(size, size, 1);
  const double c = 0.5 * size, r = 0.45 * size;
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const double u = (x + 0.5 - c) / r, v = (y + 0.5 - c) / r;
      if (u * u + v * v >= 0.95) continue;
      // depth z = 0.6 * (u^2 + v^2) + 0.3 u v; n ~ (dz/du, dz/dv, -1) with the camera at -z.
      const Vec3 n = Vec3(1.2 * u + 0.3 * v, 1.2 * v + 0.3 * u, -1.0).normalized();
      mask->at(x, y) = 1.0f;
      for (int k = 0; k < 3; ++k) normals->at(x, y, k) = static_cast<float>(n[k]);
    }
}

TEST(Gbr, CanonicalGbrGivesTheSameNormalMapForEveryGbrOfIt) {
  Image n, m;
  BumpNormals(64, &n, &m);
  const Image canon = DistortNormalMap(n, m, CanonicalGbr(n, m));
  std::mt19937_64 rng(3);
  for (int trial = 0; trial < 5; ++trial) {
    const Gbr g = RandomGbr(rng);
    const Image d = DistortNormalMap(n, m, g);
    double moved = 0.0, worst = 0.0;
    const Image dc = DistortNormalMap(d, m, CanonicalGbr(d, m));
    for (size_t i = 0; i < n.data.size(); ++i) {
      moved = std::max(moved, std::abs(double(d.data[i]) - n.data[i]));
      worst = std::max(worst, std::abs(double(dc.data[i]) - canon.data[i]));
    }
    EXPECT_GT(moved, 0.05) << "trial " << trial;  // the GBR did change the map
    EXPECT_LT(worst, 1e-4) << "trial " << trial;
  }
  // The canonical map has zero median slopes and the requested mean MAD: canonical again is the identity.
  const Gbr id = CanonicalGbr(canon, m);
  EXPECT_NEAR(id.lambda, 1.0, 1e-4);
  EXPECT_NEAR(id.mu, 0.0, 1e-4);
  EXPECT_NEAR(id.nu, 0.0, 1e-4);
  // Background pixels stay zero.
  EXPECT_EQ(canon.at(0, 0, 2), 0.0f);
}

TEST(Gbr, CanonicalGbrRefusesMapsWithoutCameraFacingNormalsOrSlopes) {
  Image n, m;
  BumpNormals(32, &n, &m);
  Image flipped = n;
  for (size_t i = 2; i < flipped.data.size(); i += 3) flipped.data[i] = -flipped.data[i];  // n_z > 0
  EXPECT_THROW(CanonicalGbr(flipped, m), std::invalid_argument);
  Image plane = n;
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x)
      if (m.at(x, y) > 0.5f) {
        plane.at(x, y, 0) = 0.0f;
        plane.at(x, y, 1) = 0.0f;
        plane.at(x, y, 2) = -1.0f;
      }
  EXPECT_THROW(CanonicalGbr(plane, m), std::invalid_argument);
  EXPECT_THROW(CanonicalGbr(n, Image(16, 16, 1)), std::invalid_argument);  // size mismatch
}

}  // namespace
}  // namespace reflpose
