// The point transform P1' = G21^-T P2' + t on distorted depths, and step 1 with depth.
#include "reflpose/solver/point_transform.h"

#include <gtest/gtest.h>

#include <cstdio>

#include "reflpose/core/gbr.h"
#include "reflpose/solver/combined_transform.h"
#include "reflpose/solver/step1.h"
#include "reflpose/solver/synthetic.h"

namespace reflpose {
namespace {

void Points(const SyntheticSet& s, std::vector<Vec3>* P1, std::vector<Vec3>* P2) {
  for (const PixelNormalCorr& c : s.corrs.pixel_normal) {
    P1->push_back(Point1(c));
    P2->push_back(Point2(c));
  }
}

TEST(PointTransform, ExactDepthsGiveTheCombinedTransform) {
  SyntheticOptions o;
  o.num_pixel_normal = 50;
  o.with_depth = true;
  for (uint64_t seed = 1; seed <= 20; ++seed) {
    const SyntheticSet s = GenerateSynthetic(o, seed);
    std::vector<Vec3> P1, P2;
    Points(s, &P1, &P2);
    Mat3 A;
    Vec3 t;
    ASSERT_TRUE(FitPointTransform(P1, P2, {}, &A, &t));
    const Mat3 truth = CombinedTransform(s.R21, s.g1, s.g2);  // at NormalizeG21's scale already
    EXPECT_LT((PointTransformOfG21(truth) - A).norm(), 1e-8 * A.norm()) << "seed " << seed;
    Mat3 G = A.inverse().transpose();
    PhiTheta pt;
    ASSERT_TRUE(NormalizeG21(&G, &pt));
    EXPECT_LT((G - truth).norm(), 1e-8) << "seed " << seed;
  }
}

TEST(PointTransform, RansacRejectsWrongRows) {
  SyntheticOptions o;
  o.num_pixel_normal = 400;
  o.with_depth = true;
  o.pixel_noise_px = 0.5;
  o.depth_noise_px = 0.5;
  o.pixel_outlier_ratio = 0.4;
  const SyntheticSet s = GenerateSynthetic(o, 5);
  std::vector<Vec3> P1, P2;
  Points(s, &P1, &P2);
  const PointTransformResult r = RobustPointTransform(P1, P2);
  ASSERT_TRUE(r.ok);
  int right = 0, wrong = 0;
  for (size_t i = 0; i < P1.size(); ++i) (s.pixel_outlier[i] ? wrong : right) += r.inliers[i];
  EXPECT_GT(right, 0.9 * 400 * 0.6 * 0.9);  // most true rows within 3 px of the fit
  EXPECT_LT(wrong, 0.1 * right);
  const Mat3 truth = CombinedTransform(s.R21, s.g1, s.g2);
  Mat3 G = r.A.inverse().transpose();
  PhiTheta pt;
  ASSERT_TRUE(NormalizeG21(&G, &pt));
  EXPECT_LT((G - truth).norm() / truth.norm(), 0.02);
  // Fewer than four rows: no fit.
  EXPECT_FALSE(RobustPointTransform({P1[0], P1[1], P1[2]}, {P2[0], P2[1], P2[2]}).ok);
}

// The rows' normals are noisy (8 deg); their depths are good to 1 px. Step 1 with depth must fit
// G21 better than step 1 without it, on every seed.
TEST(Step1Depth, DepthSharpensTheCombinedTransform) {
  SyntheticOptions o;
  o.num_pixel_normal = 300;
  o.num_reflection = 0;
  o.with_depth = true;
  o.normal_noise_deg = 8.0;
  o.pixel_noise_px = 0.7;
  o.depth_noise_px = 1.0;
  o.pixel_outlier_ratio = 0.3;
  for (uint64_t seed = 11; seed <= 15; ++seed) {
    const SyntheticSet s = GenerateSynthetic(o, seed);
    const Mat3 truth = CombinedTransform(s.R21, s.g1, s.g2);
    Step1Options with, without;
    with.ransac.seed = without.ransac.seed = seed;
    without.depth_threshold_px = 0.0;
    const Step1Result a = RunStep1(s.corrs, with), b = RunStep1(s.corrs, without);
    ASSERT_TRUE(a.ok && b.ok) << "seed " << seed;
    const double ea = (a.model.G21 - truth).norm() / truth.norm(), eb = (b.model.G21 - truth).norm() / truth.norm();
    std::printf("[step1 depth] seed %llu: G21 relative error %.4f with depth, %.4f without\n",
                static_cast<unsigned long long>(seed), ea, eb);
    EXPECT_LT(ea, eb) << "seed " << seed;
    EXPECT_LT(ea, 0.05) << "seed " << seed;
  }
}

}  // namespace
}  // namespace reflpose
