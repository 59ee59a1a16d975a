// Dense refinement of step 1 on two synthetic distorted depth maps related exactly by
// P1' = A P2' + t (A = G21^-T).
#include "reflpose/solver/dense_step1.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <random>

#include "reflpose/core/gbr.h"
#include "reflpose/core/rotation.h"
#include "reflpose/solver/combined_transform.h"
#include "reflpose/solver/point_transform.h"

namespace reflpose {
namespace {

constexpr int kSize = 128;
constexpr double kC = 64.0, kR = 44.0;

// View 2's distorted surface: a sphere of radius kR with two off-centre bumps, depth z(u, v) [px].
double Height(double u, double v) {
  const double a = (u - kC) / kR, b = (v - kC) / kR;
  const double s = std::max(0.0, 1.0 - a * a - b * b);
  return kR * (-std::sqrt(s) - 0.3 * std::exp(-((a - 0.35) * (a - 0.35) + (b + 0.25) * (b + 0.25)) / 0.05) -
               0.2 * std::exp(-((a + 0.3) * (a + 0.3) + (b - 0.4) * (b - 0.4)) / 0.07));
}
bool Inside2(double u, double v) { return std::hypot(u - kC, v - kC) < 0.93 * kR; }
Vec3 Normal2(double u, double v) {
  const double e = 1e-3;
  const double zu = (Height(u + e, v) - Height(u - e, v)) / (2 * e), zv = (Height(u, v + e) - Height(u, v - e)) / (2 * e);
  return Vec3(zu, zv, -1.0).normalized();
}

struct TwoViews {
  Image n1, m1, d1, n2, m2, d2;
  Mat3 G21, A;
  Vec3 t;
};

// View 1 by inverting the pixel part of P1' = A P2' + t per view-1 pixel (Newton in (u2, v2)).
TwoViews MakeViews() {
  TwoViews s;
  const Mat3 R = EulerZXZToRotation<double>(DegToRad(30.0), DegToRad(20.0), DegToRad(40.0));
  const Gbr g1{0.2, -0.15, 1.1}, g2{-0.1, 0.25, 0.9};
  s.G21 = CombinedTransform(R, g1, g2);
  s.A = PointTransformOfG21(s.G21);
  s.t = Vec3(1.5, -2.0, 3.0);
  s.n2 = Image(kSize, kSize, 3);
  s.m2 = Image(kSize, kSize, 1);
  s.d2 = Image(kSize, kSize, 1);
  s.n1 = Image(kSize, kSize, 3);
  s.m1 = Image(kSize, kSize, 1);
  s.d1 = Image(kSize, kSize, 1);
  const Mat3 AiT = s.A.inverse().transpose();
  for (int y = 0; y < kSize; ++y) {
    for (int x = 0; x < kSize; ++x) {
      const double u = x + 0.5, v = y + 0.5;
      if (Inside2(u, v)) {
        s.m2.at(x, y) = 1.0f;
        s.d2.at(x, y) = static_cast<float>(Height(u, v));
        const Vec3 n = Normal2(u, v);
        for (int c = 0; c < 3; ++c) s.n2.at(x, y, c) = static_cast<float>(n(c));
      }
      // View 1: find (u2, v2) whose point lands at (u, v).
      Vec2 q(u - s.t.x(), v - s.t.y());
      bool ok = false;
      for (int it = 0; it < 30; ++it) {
        auto f = [&](const Vec2& p) { return Vec2((s.A * Vec3(p.x(), p.y(), Height(p.x(), p.y())) + s.t).head<2>() - Vec2(u, v)); };
        const Vec2 r = f(q);
        if (r.norm() < 1e-9) {
          ok = true;
          break;
        }
        Eigen::Matrix2d J;
        const double e = 1e-4;
        J.col(0) = (f(q + Vec2(e, 0)) - f(q - Vec2(e, 0))) / (2 * e);
        J.col(1) = (f(q + Vec2(0, e)) - f(q - Vec2(0, e))) / (2 * e);
        q -= J.inverse() * r;
      }
      if (!ok || !Inside2(q.x(), q.y())) continue;
      const Vec3 P1 = s.A * Vec3(q.x(), q.y(), Height(q.x(), q.y())) + s.t;
      Vec3 n = (AiT * Normal2(q.x(), q.y())).normalized();
      if (n.z() > 0) n = -n;
      s.m1.at(x, y) = 1.0f;
      s.d1.at(x, y) = static_cast<float>(P1.z());
      for (int c = 0; c < 3; ++c) s.n1.at(x, y, c) = static_cast<float>(n(c));
    }
  }
  return s;
}

// Rows at view-2 pixels with their exact view-1 partners, view-2 positions moved by `bias`.
Correspondences Rows(const TwoViews& s, const Vec2& bias, uint64_t seed) {
  Correspondences c;
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> U(kC - kR, kC + kR);
  while (c.pixel_normal.size() < 300) {
    const double u = U(rng), v = U(rng);
    if (!Inside2(u, v)) continue;
    const Vec3 P2(u, v, Height(u, v));
    const Vec3 P1 = s.A * P2 + s.t;
    PixelNormalCorr r;
    r.uv1 = P1.head<2>();
    r.uv2 = Vec2(u, v) + bias;
    r.d1 = P1.z();
    r.d2 = Height(r.uv2.x(), r.uv2.y());
    r.n2 = Normal2(r.uv2.x(), r.uv2.y());
    r.n1 = (s.A.inverse().transpose() * Normal2(u, v)).normalized();
    if (r.n1.z() > 0) r.n1 = -r.n1;
    c.pixel_normal.push_back(r);
  }
  return c;
}

double RelError(const Mat3& G, const Mat3& truth) { return (G - truth).norm() / truth.norm(); }

TEST(DenseStep1, PullsABiasedStepOneModelTowardTheTrueTransform) {
  const TwoViews s = MakeViews();
  const DenseStep1View v1{&s.n1, &s.m1, &s.d1, 0.0, 0.0, 1.0}, v2{&s.n2, &s.m2, &s.d2, 0.0, 0.0, 1.0};
  Step1Options o1;
  o1.ransac.seed = 3;
  // Matched rows whose view-2 positions all lean 1.2 px one way (the matcher's failure mode).
  const Correspondences rows = Rows(s, Vec2(1.2, -0.8), 7);
  const Step1Result r = RunStep1(rows, o1);
  ASSERT_TRUE(r.ok) << r.message;
  const double before = RelError(r.model.G21, s.G21);
  Step1Model m = r.model;
  DenseStep1Options od;
  od.weight = 100.0;
  DenseStep1Stats st;
  ASSERT_TRUE(DenseRefineStep1(rows, r.inliers, v1, v2, o1, od, &m, &st));
  const double after = RelError(m.G21, s.G21);
  std::printf("[dense step 1] G21 relative error %.4f -> %.4f (%d rows, %d rounds; depth spread %.3f -> %.3f px)\n",
              before, after, st.rows, st.rounds, st.depth_mad_before, st.depth_mad_after);
  EXPECT_GT(before, 0.02);  // the bias matters
  EXPECT_LT(after, 0.5 * before);
  EXPECT_GT(st.rows, 300);  // every 3rd pixel of the ~5,700-pixel disk that lands inside view 1
  EXPECT_LT(st.depth_mad_after, st.depth_mad_before);

  // From the true model with unbiased rows it stays at the truth.
  const Correspondences exact = Rows(s, Vec2::Zero(), 8);
  Step1Model truth;
  truth.G21 = s.G21;
  ASSERT_TRUE(NormalizeG21(&truth.G21, &truth.angles));
  std::vector<char> all(exact.pixel_normal.size(), 1);
  double off = 0.0;
  for (const PixelNormalCorr& c : exact.pixel_normal) off += PixelResidual(c.uv1, c.uv2, truth.angles.phi, truth.angles.theta, 0.0);
  truth.offset = off / exact.pixel_normal.size();
  Step1Model m2 = truth;
  ASSERT_TRUE(DenseRefineStep1(exact, all, v1, v2, o1, od, &m2));
  EXPECT_LT(RelError(m2.G21, s.G21), 0.01);
}

TEST(DenseStep1, RejectsBadMapsAndOptions) {
  const TwoViews s = MakeViews();
  const DenseStep1View v1{&s.n1, &s.m1, &s.d1, 0.0, 0.0, 1.0};
  DenseStep1View v2{&s.n2, &s.m2, nullptr, 0.0, 0.0, 1.0};
  const Correspondences rows = Rows(s, Vec2::Zero(), 9);
  std::vector<char> all(rows.pixel_normal.size(), 1);
  Step1Model m;
  m.G21 = s.G21;
  ASSERT_TRUE(NormalizeG21(&m.G21, &m.angles));
  EXPECT_THROW(DenseRefineStep1(rows, all, v1, v2, Step1Options{}, DenseStep1Options{}, &m), std::invalid_argument);
  v2.depth = &s.d2;
  DenseStep1Options bad;
  bad.erode_px = 1;
  EXPECT_THROW(DenseRefineStep1(rows, all, v1, v2, Step1Options{}, bad, &m), std::invalid_argument);
  // No overlap: view 1's mask empty -> no round runs, the model is unchanged.
  Image empty(kSize, kSize, 1);
  const DenseStep1View none{&s.n1, &empty, &s.d1, 0.0, 0.0, 1.0};
  const Step1Model before = m;
  EXPECT_FALSE(DenseRefineStep1(rows, all, none, v2, Step1Options{}, DenseStep1Options{}, &m));
  EXPECT_EQ((m.G21 - before.G21).norm(), 0.0);
}

}  // namespace
}  // namespace reflpose
