// The estimate pipeline's pieces: GBR composition, normal consolidation, two-view RMs.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>

#include "reflpose/core/gbr.h"
#include "reflpose/core/reflection.h"
#include "reflpose/core/rotation.h"
#include "reflpose/pipeline/estimate.h"

namespace reflpose {
namespace {

TEST(Estimate, ComposedGbrIsTheMatrixProduct) {
  const Gbr a{0.3, -0.2, 1.4}, b{-0.5, 0.1, 0.7};
  const Mat3 M = GbrMatrix(a) * GbrMatrix(b);
  const Gbr c = ComposeGbr(a, b);
  EXPECT_LT((GbrMatrix(c) - M).norm(), 1e-12);
  // Distorting by G_a G_b = distorting by G_b, then by G_a (n' = Norm(G^-T n)).
  const Vec3 n = Vec3(0.3, -0.4, -0.8).normalized();
  EXPECT_LT((GbrDistort(n, c) - GbrDistort(GbrDistort(n, b), a)).norm(), 1e-12);
}

// Two sphere-like normal maps related by R21, view 2's perturbed by a smooth 8 deg tilt:
// consolidating at matched pixels brings the matched normals into agreement (n1 = R21 n2)
// and leaves pixels far from every match untouched.
TEST(Estimate, ConsolidationMakesMatchedNormalsAgree) {
  const int S = 64;
  const Mat3 R21 = EulerZXZToRotation(DegToRad(10.0), DegToRad(25.0), DegToRad(-5.0));
  const Mat3 tilt = EulerZXZToRotation(DegToRad(0.0), DegToRad(8.0), DegToRad(0.0));
  Image n1(S, S, 3), n2(S, S, 3), m(S, S, 1, 1.0f);
  std::vector<Vec2> px1, px2;
  std::vector<char> inl;
  for (int y = 0; y < S; ++y)
    for (int x = 0; x < S; ++x) {
      const Vec3 a = Vec3((x - 31.5) / 48.0, (y - 31.5) / 48.0, -1.0).normalized();
      const Vec3 b = tilt * (R21.transpose() * a);
      for (int c = 0; c < 3; ++c) {
        n1.at(x, y, c) = static_cast<float>(a(c));
        n2.at(x, y, c) = static_cast<float>(b(c));
      }
      if (x < 40 && x % 3 == 0 && y % 3 == 0) {  // matches only in the left part
        px1.push_back(Vec2(x + 0.5, y + 0.5));
        px2.push_back(Vec2(x + 0.5, y + 0.5));
        inl.push_back(1);
      }
    }
  auto disagreement = [&](const Image& a, const Image& b, int x, int y) {
    const Vec3 u(a.at(x, y, 0), a.at(x, y, 1), a.at(x, y, 2)), v(b.at(x, y, 0), b.at(x, y, 1), b.at(x, y, 2));
    return RadToDeg(AngleBetween(u, R21 * v));
  };
  const double before = disagreement(n1, n2, 20, 30);
  const Image far1 = n1;
  const double mean = ConsolidateNormals(&n1, m, &n2, m, px1, px2, inl, R21, 3.0);
  EXPECT_NEAR(before, 8.0, 1.0);
  EXPECT_NEAR(mean, 4.0, 0.6);  // each side moves half way
  EXPECT_LT(disagreement(n1, n2, 20, 30), 1.0);
  for (int c = 0; c < 3; ++c) EXPECT_FLOAT_EQ(n1.at(63, 30, c), far1.at(63, 30, c));  // > 3 sigma from every match
}

// An RM built from both views' samples: with view 2's normals generated so that their
// reflections are view 1's rotated by R21, view 2's samples land on view 1's texels, and
// view 1's RM from both views equals the RM of view 1 alone where view 1 observed it.
TEST(Estimate, TwoViewRmAgreesWithEachViewWhereObserved) {
  const int S = 48;
  const Mat3 R21 = EulerZXZToRotation(DegToRad(30.0), DegToRad(20.0), DegToRad(0.0));
  auto radiance = [](const Vec3& l) { return Vec3(0.5 + 0.5 * l.x(), 0.5 + 0.3 * l.y(), 0.7 + 0.2 * l.z()); };
  Image n1(S, S, 3), n2(S, S, 3), i1(S, S, 3), i2(S, S, 3), m(S, S, 1, 1.0f);
  for (int y = 0; y < S; ++y)
    for (int x = 0; x < S; ++x) {
      const Vec3 a = Vec3((x - 23.5) / 30.0, (y - 23.5) / 30.0, -1.0).normalized();
      const Vec3 l1 = Reflect(a);          // view-1 reflection direction
      const Vec3 b = ReflectInverse<double>(R21.transpose() * l1);  // the view-2 normal seeing l1
      const Vec3 c = radiance(l1);
      for (int k = 0; k < 3; ++k) {
        n1.at(x, y, k) = static_cast<float>(a(k));
        n2.at(x, y, k) = static_cast<float>(b(k));
        i1.at(x, y, k) = i2.at(x, y, k) = static_cast<float>(c(k));
      }
    }
  RmEstimateOptions o;
  o.size = 32;
  RmGrid rm1, rm2;
  EstimateTwoViewRms(n1, i1, m, n2, i2, m, R21, o, &rm1, &rm2);
  const RmGrid one = EstimateRm(n1, i1, m, o);
  int compared = 0;
  for (int i = 0; i < o.size; ++i)
    for (int j = 0; j < o.size; ++j) {
      if (!one.InDisk(i, j) || one.confidence.at(j, i) < 0.5f) continue;
      for (int k = 0; k < 3; ++k) EXPECT_NEAR(rm1.rgb.at(j, i, k), one.rgb.at(j, i, k), 0.03) << i << " " << j;
      ++compared;
    }
  EXPECT_GT(compared, 50);
}

TEST(Estimate, BadOptionsAndInputsThrow) {
  EstimateOptions o;
  o.rounds = -1;
  Image im(64, 64, 3, 0.5f), mask(64, 64, 1, 1.0f);
  EXPECT_THROW(EstimatePose(im, mask, im, mask, o), std::invalid_argument);
  o = EstimateOptions();
  EXPECT_THROW(EstimatePose(im, Image(32, 32, 1, 1.0f), im, mask, o), std::invalid_argument);
  EXPECT_THROW(EstimatePose(im, mask, im, Image(64, 64, 1), o), std::invalid_argument);
}

// Given normal maps stand in for the networks': each is cropped like its image, the rounds run
// on it, and a missing, partial or wrongly sized pair of maps is refused with a reason.
TEST(Estimate, GivenNormalsStandInForTheNetworks) {
  const int W = 150, H = 140;
  Image im(W, H, 3), mask(W, H, 1), n(W, H, 3);
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      const double a = (x + 0.5 - 70.0) / 45.0, b = (y + 0.5 - 66.0) / 45.0;
      if (a * a + b * b > 0.95) continue;
      // A sphere with two off-centre bumps (no symmetry): depth d(a, b), normal Norm(d_a, d_b, -1).
      auto d = [](double u, double w) {
        return -std::sqrt(std::max(0.0, 1 - u * u - w * w)) - 0.35 * std::exp(-((u - 0.35) * (u - 0.35) + (w + 0.25) * (w + 0.25)) / 0.04) -
               0.25 * std::exp(-((u + 0.3) * (u + 0.3) + (w - 0.4) * (w - 0.4)) / 0.06);
      };
      const double e = 1e-4;
      const Vec3 v = Vec3((d(a + e, b) - d(a - e, b)) / (2 * e), (d(a, b + e) - d(a, b - e)) / (2 * e), -1.0).normalized();
      mask.at(x, y) = 1.0f;
      for (int c = 0; c < 3; ++c) {
        n.at(x, y, c) = static_cast<float>(v(c));
        im.at(x, y, c) = static_cast<float>(0.2 + 0.6 * std::pow(std::max(0.0, -v(2) * 0.8 + v(0) * 0.6), 8.0));
      }
    }
  EstimateOptions o;
  o.matcher.normal_model = std::string(REFLPOSE_SOURCE_DIR) + "/models/feature_normal_gbr/model.pt";
  o.single_view.model = "/nonexistent/sfs.pt";  // the networks must not run
  o.threads = 1;
  o.rounds = 1;
  o.normals1 = o.normals2 = n;
  const EstimateResult r = EstimatePose(im, mask, im, mask, o);
  Crop c;
  const ViewInput cropped = CropView(ViewInput{im, mask, n}, o.matcher.work_size, o.matcher.margin, &c);
  ASSERT_EQ(r.view1.normals.width, cropped.normals.width);
  EXPECT_EQ(r.view1.normals.data, cropped.normals.data);
  EXPECT_EQ(r.view1.crop.side, c.side);
  ASSERT_GE(r.rounds.size(), 1u);  // identical views (R21 = I) may not resolve eta: the rounds stop
  EXPECT_GT(r.rounds[0].pixel_matches, 50);
  EXPECT_EQ(r.view1.normals_full.width, W);
  std::printf("[given normals] identical views: %d matches; %s\n", r.rounds[0].pixel_matches,
              r.ok ? ("rotation " + std::to_string(RotationErrorDeg(r.R21, Mat3::Identity())) + " deg from I").c_str() : r.message.c_str());
  EstimateOptions one = o;
  one.normals2 = Image();
  EXPECT_THROW(EstimatePose(im, mask, im, mask, one), std::invalid_argument);
  EstimateOptions small = o;
  small.normals2 = Image(W - 1, H, 3);
  EXPECT_THROW(EstimatePose(im, mask, im, mask, small), std::invalid_argument);
}

}  // namespace
}  // namespace reflpose
