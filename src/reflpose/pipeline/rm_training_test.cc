// The RM training sampler's ground-truth correspondences, on an analytic pair: a mirror
// sphere under a smooth environment seen from two cameras related by R21. Corresponding
// texels must then hold the same radiance (up to RM estimation error), random texel pairs
// must not.
#include "reflpose/pipeline/rm_training.h"

#include <gtest/gtest.h>

#include "reflpose/testing/mirror_sphere.h"

#include <cmath>

#include "reflpose/core/reflection.h"
#include "reflpose/core/rotation.h"

namespace reflpose {
namespace {

// Radiance of world (= camera-1) direction l: smooth and without symmetry.
double Env(const Vec3& l) { return 1.0 + 0.6 * l.x() + 0.3 * l.y() * l.y() - 0.4 * l.z() + 0.2 * l.x() * l.z(); }

void MirrorSphere(const Mat3& R_view_from_world, int s, Image* n, Image* m, Image* img) {
  testing::SphereView v = testing::MirrorSphereView(s, 0.45, R_view_from_world, Env, 0.1);
  *n = std::move(v.normals);
  *m = std::move(v.mask);
  *img = std::move(v.image);
}

TEST(RmSampler, CorrespondencesJoinEqualRadiance) {
  const Mat3 R21 = RotationFromAxisAngle(Vec3(0.3, -0.5, 0.4).normalized() * DegToRad(35.0));
  std::vector<FeatureTrainingPair> pairs(1);
  FeatureTrainingPair& p = pairs[0];
  p.R21 = R21;
  MirrorSphere(Mat3::Identity(), 128, &p.normal1, &p.mask1, &p.image1);
  MirrorSphere(R21.transpose(), 128, &p.normal2, &p.mask2, &p.image2);  // view 2 from world: R21^T
  RmSamplerOptions o;
  o.noise_deg = 0.0;
  const FeatureSampleFn fn = MakeRmSampler(pairs, o);
  for (bool train : {true, false}) {  // with rotation + GBR, and with GBR only
    FeatureSample s;
    ASSERT_TRUE(fn(0, 7, train, &s));
    ASSERT_GT(s.uv1.size(), 500u);
    double err = 0.0, rnd = 0.0;
    for (size_t i = 0; i < s.uv1.size(); ++i) {
      const int x1 = static_cast<int>(s.uv1[i].x()), y1 = static_cast<int>(s.uv1[i].y());
      const int x2 = static_cast<int>(s.uv2[i].x()), y2 = static_cast<int>(s.uv2[i].y());
      const size_t k = (i * 7919) % s.uv2.size();
      const int xr = static_cast<int>(s.uv2[k].x()), yr = static_cast<int>(s.uv2[k].y());
      EXPECT_GT(s.mask1.at(x1, y1), 0.5f);
      EXPECT_GT(s.mask2.at(x2, y2), 0.5f);
      err += std::abs(s.in1.at(x1, y1, 0) - s.in2.at(x2, y2, 0));  // log(1 + E/c): c is per map
      rnd += std::abs(s.in1.at(x1, y1, 0) - s.in2.at(xr, yr, 0));
    }
    err /= s.uv1.size();
    rnd /= s.uv1.size();
    EXPECT_LT(err, 0.2 * rnd) << "train " << train << ": matched " << err << " random " << rnd;
  }
}

TEST(RmSampler, RejectsPairsWithoutImages) {
  std::vector<FeatureTrainingPair> pairs(1);
  EXPECT_THROW(MakeRmSampler(pairs, RmSamplerOptions{}), std::invalid_argument);
}

}  // namespace
}  // namespace reflpose
