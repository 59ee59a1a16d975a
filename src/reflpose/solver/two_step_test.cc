// Fast forms of the acceptance studies (the full ones: `reflpose bench solver`).
#include "reflpose/solver/two_step.h"

#include <gtest/gtest.h>

#include <algorithm>

#include "reflpose/core/gbr.h"
#include "reflpose/core/rotation.h"
#include "reflpose/solver/no_rm.h"
#include "reflpose/solver/synthetic.h"

namespace reflpose {
namespace {

double Percentile(std::vector<double> v, double q) {
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(q * (v.size() - 1))];
}

TEST(TwoStep, NoiselessSetsAreSolvedExactly) {
  SyntheticOptions o;
  o.num_pixel_normal = 20;
  o.num_reflection = 5;
  for (uint64_t seed = 1000; seed < 1100; ++seed) {
    const SyntheticSet s = GenerateSynthetic(o, seed);
    SolverOptions so;
    so.step1.ransac.seed = seed;
    const SolverReport r = SolveRelativePose(s.corrs, so);
    ASSERT_TRUE(r.eta_resolved) << "seed " << seed << ": " << r.message;
    EXPECT_LT(RotationErrorDeg(r.R21, s.R21), 1e-4) << "seed " << seed;
    EXPECT_NEAR(r.g1.lambda, s.g1.lambda, 1e-4);
    EXPECT_NEAR(r.g2.mu, s.g2.mu, 1e-4);
  }
}

TEST(TwoStep, MinimalSetsFourPlusOne) {
  SyntheticOptions o;
  o.num_pixel_normal = 4;
  o.num_reflection = 1;
  int fail = 0;
  const int n = 300;
  for (int i = 0; i < n; ++i) {
    const SyntheticSet s = GenerateSynthetic(o, 5000 + i);
    SolverOptions so;
    so.step1.ransac.seed = i;
    const SolverReport r = SolveRelativePose(s.corrs, so);
    if (!r.eta_resolved || RotationErrorDeg(r.R21, s.R21) > 0.1) ++fail;
  }
  EXPECT_LE(fail, n * 5 / 100) << fail << " failures of " << n;
}

TEST(TwoStep, RealisticNoiseAndOutliers) {
  const SyntheticOptions o = RealisticSyntheticOptions();
  std::vector<double> err;
  for (int i = 0; i < 20; ++i) {
    const SyntheticSet s = GenerateSynthetic(o, 9000 + i);
    SolverOptions so;
    so.step1.ransac.seed = i;
    const SolverReport r = SolveRelativePose(s.corrs, so);
    err.push_back(r.eta_resolved ? RotationErrorDeg(r.R21, s.R21) : 180.0);
  }
  EXPECT_LE(Percentile(err, 0.5), 1.0);
  EXPECT_LE(Percentile(err, 0.95), 5.0);
}

TEST(TwoStep, WithoutReflectionsEtaIsNotResolved) {
  SyntheticOptions o;
  o.num_pixel_normal = 50;
  o.num_reflection = 0;
  const SyntheticSet s = GenerateSynthetic(o, 77);
  const SolverReport r = SolveRelativePose(s.corrs, SolverOptions{});
  EXPECT_TRUE(r.step1_ok);
  EXPECT_FALSE(r.eta_resolved);
  EXPECT_NE(r.message.find("eta"), std::string::npos);
  // Step 1 still recovers G21 exactly.
  Mat3 truth = CombinedTransform(s.R21, s.g1, s.g2);
  EXPECT_LT((r.step1.model.G21 - truth).norm(), 1e-6);
}

TEST(TwoStep, TooFewCorrespondencesFailCleanly) {
  SyntheticOptions o;
  o.num_pixel_normal = 3;
  o.num_reflection = 5;
  const SolverReport r = SolveRelativePose(GenerateSynthetic(o, 1).corrs, SolverOptions{});
  EXPECT_FALSE(r.step1_ok);
  EXPECT_FALSE(r.eta_resolved);
  EXPECT_NE(r.message.find("at least 4"), std::string::npos);
}

TEST(TwoStep, ValidationCatchesBadRows) {
  SyntheticOptions o;
  o.num_pixel_normal = 10;
  o.num_reflection = 2;
  SyntheticSet s = GenerateSynthetic(o, 2);
  EXPECT_EQ(ValidateCorrespondences(s.corrs), "");
  Correspondences c = s.corrs;
  c.pixel_normal[3].n2 = Vec3::Zero();
  EXPECT_NE(ValidateCorrespondences(c).find("row 3"), std::string::npos);
  c = s.corrs;
  c.pixel_normal[1].uv1.x() = std::nan("");
  EXPECT_NE(ValidateCorrespondences(c).find("non-finite"), std::string::npos);
  c = s.corrs;
  c.reflection[1].n1 = Vec3(INFINITY, 0, 0);
  EXPECT_NE(ValidateCorrespondences(c).find("reflection row 1"), std::string::npos);
  c = s.corrs;
  c.reflection_weight = {1.0};
  EXPECT_NE(ValidateCorrespondences(c).find("reflection_weight"), std::string::npos);
  SolverOptions bad;
  bad.step1.sample_size = 2;
  EXPECT_THROW(SolveRelativePose(s.corrs, bad), std::invalid_argument);
}

TEST(TwoStep, TranslationObservablePartIsRecovered) {
  SyntheticOptions o;
  o.num_pixel_normal = 100;
  o.num_reflection = 10;
  const SyntheticSet s = GenerateSynthetic(o, 31);
  SolverOptions so;
  so.principal_u = s.principal_u;
  so.principal_v = s.principal_v;
  so.pixels_per_unit = s.pixels_per_unit;
  const SolverReport r = SolveRelativePose(s.corrs, so);
  ASSERT_TRUE(r.eta_resolved);
  ASSERT_TRUE(r.translation.ok);
  EXPECT_NEAR(r.translation.observable_direction.dot(s.t21), r.translation.observable_value, 1e-6);
  EXPECT_NEAR(r.translation.observable_direction.dot(Vec3::UnitZ()), 0.0, 1e-12);
  EXPECT_NEAR(r.translation.observable_direction.dot(s.R21.col(2)), 0.0, 1e-9);
}

// Synthetic options without GBR distortion (G1 = G2 = I).
SyntheticOptions Undistorted(int pixel_normal, int reflection) {
  SyntheticOptions o;
  o.num_pixel_normal = pixel_normal;
  o.num_reflection = reflection;
  o.gbr_sigma = 0.0;
  o.log_lambda_sigma = 0.0;
  return o;
}

TEST(NoRm, ExactWithoutGbrDistortion) {
  const SyntheticOptions o = Undistorted(50, 0);
  const SyntheticSet s = GenerateSynthetic(o, 8);
  const NoRmResult r = SolveNoRm(s.corrs, Step1Options{});
  ASSERT_TRUE(r.ok);
  EXPECT_LT(RotationErrorDeg(r.R21, s.R21), 1e-6);
}

// Supplement E: a rotation estimated otherwise stands in for G21. With (phi, theta) right and
// eta off by 8 deg, the reflection rows move eta back to the truth (undistorted set).
TEST(TwoStep, RotationSeededStepTwoResolvesEta) {
  const SyntheticOptions o = Undistorted(300, 200);
  const SyntheticSet s = GenerateSynthetic(o, 21);
  const Mat3 seed = EulerZXZToRotation(s.euler.phi, s.euler.eta + DegToRad(8.0), s.euler.theta);
  ASSERT_GT(RotationErrorDeg(seed, s.R21), 7.0);
  const SolverReport r = SolveSeededByRotation(s.corrs, seed, {}, SolverOptions{});
  ASSERT_TRUE(r.eta_resolved) << r.message;
  EXPECT_LT(RotationErrorDeg(r.R21, s.R21), 1.0);
  // A seed no pixel + 3D row agrees with fails cleanly.
  Correspondences few = s.corrs;
  few.pixel_normal.resize(2);
  const SolverReport f = SolveSeededByRotation(few, EulerZXZToRotation(1.0, 1.0, 1.0) * seed, {}, SolverOptions{});
  EXPECT_FALSE(f.eta_resolved);
  EXPECT_FALSE(f.message.empty());
}

// Reusing an earlier step 1 gives exactly the report of a full solve.
TEST(TwoStep, SolveFromStep1MatchesTheFullSolve) {
  const SyntheticSet s = GenerateSynthetic(RealisticSyntheticOptions(), 5);
  const SolverOptions opt;
  const SolverReport full = SolveRelativePose(s.corrs, opt);
  ASSERT_TRUE(full.eta_resolved) << full.message;
  Correspondences unit = s.corrs;  // SolveRelativePose runs step 1 on unit normals
  for (PixelNormalCorr& c : unit.pixel_normal) {
    c.n1.normalize();
    c.n2.normalize();
  }
  const SolverReport reused = SolveFromStep1(s.corrs, RunStep1(unit, opt.step1), opt);
  ASSERT_TRUE(reused.eta_resolved) << reused.message;
  EXPECT_EQ(RotationErrorDeg(full.R21, reused.R21), 0.0);
  EXPECT_EQ(full.g1.mu, reused.g1.mu);
  EXPECT_EQ(full.reflection_inliers, reused.reflection_inliers);
  Step1Result failed;
  failed.message = "no model";
  const SolverReport f = SolveFromStep1(s.corrs, failed, opt);
  EXPECT_FALSE(f.step1_ok);
  EXPECT_NE(f.message.find("no model"), std::string::npos);
}

}  // namespace
}  // namespace reflpose
