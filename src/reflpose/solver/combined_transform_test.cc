#include "reflpose/solver/combined_transform.h"

#include <gtest/gtest.h>

#include "reflpose/core/gbr.h"
#include "reflpose/core/rotation.h"
#include "reflpose/solver/synthetic.h"

namespace reflpose {
namespace {

SyntheticSet Noiseless(uint64_t seed, int n) {
  SyntheticOptions o;
  o.num_pixel_normal = n;
  o.num_reflection = 0;
  return GenerateSynthetic(o, seed);
}

TEST(CombinedTransform, PixelSeedRecoversEulerAnglesUpToPi) {
  for (uint64_t seed = 1; seed <= 50; ++seed) {
    const SyntheticSet s = Noiseless(seed, 6);
    std::vector<Vec2> a, b;
    for (const auto& c : s.corrs.pixel_normal) {
      a.push_back(c.uv1);
      b.push_back(c.uv2);
    }
    const auto pt = SeedPhiThetaFromPixels(a, b);
    ASSERT_TRUE(pt);
    const double dphi = WrapAngle(pt->phi - s.euler.phi);
    const double dth = WrapAngle(pt->theta - s.euler.theta);
    // Either (phi, theta) or (phi + pi, theta + pi).
    const bool same = std::abs(dphi) < 1e-6 && std::abs(dth) < 1e-6;
    const bool flipped = std::abs(std::abs(dphi) - kPi) < 1e-6 && std::abs(std::abs(dth) - kPi) < 1e-6;
    EXPECT_TRUE(same || flipped) << "seed " << seed << " dphi " << dphi << " dth " << dth;
  }
}

TEST(CombinedTransform, SeedRejectsDegeneratePixels) {
  std::vector<Vec2> a(4, Vec2(1, 2)), b(4, Vec2(3, 4));
  EXPECT_FALSE(SeedPhiThetaFromPixels(a, b));
  EXPECT_FALSE(SeedPhiThetaFromPixels({Vec2(0, 0)}, {Vec2(1, 1)}));
}

TEST(CombinedTransform, LinearEstimateFromFourNoiselessNormalsIsExact) {
  for (uint64_t seed = 1; seed <= 100; ++seed) {
    const SyntheticSet s = Noiseless(seed, 4);
    std::vector<Vec3> n1, n2;
    std::vector<Vec2> a, b;
    for (const auto& c : s.corrs.pixel_normal) {
      n1.push_back(c.n1);
      n2.push_back(c.n2);
      a.push_back(c.uv1);
      b.push_back(c.uv2);
    }
    Mat3 truth = CombinedTransform(s.R21, s.g1, s.g2);
    PhiTheta pt_truth;
    ASSERT_TRUE(NormalizeG21(&truth, &pt_truth));
    for (bool constrained : {false, true}) {
      auto G = constrained ? EstimateG21Linear(n1, n2, SeedPhiThetaFromPixels(a, b))
                           : EstimateG21Linear(n1, n2);
      ASSERT_TRUE(G);
      PhiTheta pt;
      ASSERT_TRUE(NormalizeG21(&*G, &pt));
      EXPECT_LT((*G - truth).norm(), 1e-7) << "seed " << seed << " constrained " << constrained;
    }
  }
}

TEST(CombinedTransform, NormalizationMatchesTruthScaleAndAngles) {
  const SyntheticSet s = Noiseless(9, 1);
  const Mat3 truth = CombinedTransform(s.R21, s.g1, s.g2);
  Mat3 G = -3.7 * truth;  // arbitrary scale and sign
  PhiTheta pt;
  ASSERT_TRUE(NormalizeG21(&G, &pt));
  EXPECT_LT((G - truth).norm(), 1e-12);
  EXPECT_NEAR(WrapAngle(pt.phi - s.euler.phi), 0.0, 1e-12);  // eta > 0 branch
  EXPECT_NEAR(WrapAngle(pt.theta - s.euler.theta), 0.0, 1e-12);
  Mat3 singular = Mat3::Zero();
  EXPECT_FALSE(NormalizeG21(&singular, &pt));
}

}  // namespace
}  // namespace reflpose
