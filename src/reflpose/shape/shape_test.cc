#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <utility>
#include <vector>

#include <Eigen/Dense>

#include "reflpose/core/gbr.h"
#include "reflpose/shape/depth_fit.h"
#include "reflpose/shape/integrate.h"
#include "reflpose/shape/shape_metrics.h"
#include "reflpose/shape/silhouette.h"

namespace reflpose {
namespace {

Image DiskMask(int s, double radius) {
  Image m(s, s, 1);
  for (int y = 0; y < s; ++y)
    for (int x = 0; x < s; ++x)
      if (std::hypot(x + 0.5 - 0.5 * s, y + 0.5 - 0.5 * s) < radius) m.at(x, y) = 1.0f;
  return m;
}

TEST(Silhouette, DiskInflatesToASphere) {
  const int s = 96;
  const double R = 40.0;
  const SilhouetteShape sh = InflateSilhouette(DiskMask(s, R));
  double err = 0.0;
  int n = 0;
  for (int y = 0; y < s; ++y)
    for (int x = 0; x < s; ++x) {
      const double u = x + 0.5 - 0.5 * s, v = y + 0.5 - 0.5 * s;
      if (std::hypot(u, v) > 0.8 * R) continue;
      const Vec3 truth = Vec3(u / R, v / R, -std::sqrt(std::max(0.0, 1.0 - (u * u + v * v) / (R * R))));
      const Vec3 got(sh.normals.at(x, y, 0), sh.normals.at(x, y, 1), sh.normals.at(x, y, 2));
      err += std::acos(std::clamp(truth.dot(got), -1.0, 1.0));
      ++n;
    }
  EXPECT_LT(err / n * 180.0 / M_PI, 3.0);
}

TEST(Silhouette, EmptyMaskThrows) { EXPECT_THROW(InflateSilhouette(Image(16, 16, 1)), std::invalid_argument); }

// The orthographic mask of a union of spheres (centres in the camera frame, pixels per unit s,
// principal point at the image centre).
Image SpheresMask(int size, double s, const std::vector<Vec3>& centres, const std::vector<double>& radii) {
  Image m(size, size, 1);
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x)
      for (size_t i = 0; i < centres.size(); ++i)
        if (std::hypot(x + 0.5 - (s * centres[i].x() + 0.5 * size), y + 0.5 - (s * centres[i].y() + 0.5 * size)) <= s * radii[i])
          m.at(x, y) = 1.0f;
  return m;
}

TEST(Silhouette, MaskWidthsOfARectangleAndBadInputs) {
  Image m(64, 64, 1);
  for (int y = 20; y < 30; ++y)
    for (int x = 10; x < 50; ++x) m.at(x, y) = 1.0f;  // 40 x 10 px
  const std::vector<double> w = MaskWidths(m, 360);
  EXPECT_NEAR(WidthAt(w, 0.0), 40.0, 1e-9);
  EXPECT_NEAR(WidthAt(w, 0.5 * M_PI), 10.0, 1e-9);
  EXPECT_NEAR(WidthAt(w, M_PI), 40.0, 1e-9);   // period pi
  EXPECT_NEAR(WidthAt(w, -0.5 * M_PI), 10.0, 1e-9);
  EXPECT_NEAR(WidthAt(w, 0.25 * M_PI), 50.0 / std::sqrt(2.0), 1e-9);  // (40 + 10) / sqrt(2)
  EXPECT_THROW(MaskWidths(Image(8, 8, 1)), std::invalid_argument);
  EXPECT_THROW(MaskWidths(Image(8, 8, 3)), std::invalid_argument);
  EXPECT_THROW(MaskWidths(m, 0), std::invalid_argument);
}

// The property the RM refinement's silhouette term uses: for R21 = Rz(phi) Rx(eta) Rz(-theta),
// view 1's width at phi equals view 2's at theta, and not at other angles.
TEST(Silhouette, WidthsAlongTheRotationAxisAgreeBetweenViews) {
  const std::vector<Vec3> c1 = {Vec3(0.0, 0.0, 0.0), Vec3(0.55, 0.2, 0.1), Vec3(-0.3, 0.45, -0.2)};
  const std::vector<double> radii = {0.5, 0.3, 0.25};
  const double phi = 0.7, eta = 0.6, theta = -1.1;
  const Mat3 R21 = (Eigen::AngleAxisd(phi, Vec3::UnitZ()) * Eigen::AngleAxisd(eta, Vec3::UnitX()) *
                    Eigen::AngleAxisd(-theta, Vec3::UnitZ())).toRotationMatrix();
  std::vector<Vec3> c2;
  for (const Vec3& c : c1) c2.push_back(R21.transpose() * c);  // x_1 = R21 x_2
  const std::vector<double> w1 = MaskWidths(SpheresMask(128, 40.0, c1, radii));
  const std::vector<double> w2 = MaskWidths(SpheresMask(128, 40.0, c2, radii));
  EXPECT_NEAR(WidthAt(w1, phi), WidthAt(w2, theta), 1.5);
  EXPECT_NEAR(WidthAt(w1, phi + M_PI), WidthAt(w2, theta), 1.5);  // the other Euler branch: the same widths
  double worst = 0.0;
  for (double d : {0.35, -0.35}) worst = std::max(worst, std::abs(WidthAt(w1, phi + d) - WidthAt(w2, theta)));
  EXPECT_GT(worst, 3.0);  // 20 deg off: twice the tolerance above
}

Image SphereNormals(int s, double R, const Image& mask) {
  Image n(s, s, 3);
  for (int y = 0; y < s; ++y)
    for (int x = 0; x < s; ++x) {
      if (!(mask.at(x, y) > 0.5f)) continue;
      const double u = (x + 0.5 - 0.5 * s) / R, v = (y + 0.5 - 0.5 * s) / R;
      const double z = -std::sqrt(std::max(1e-4, 1.0 - u * u - v * v));
      const Vec3 nn = Vec3(u, v, z).normalized();
      for (int c = 0; c < 3; ++c) n.at(x, y, c) = static_cast<float>(nn(c));
    }
  return n;
}

TEST(ShapeMetrics, FitGbrRecoversAppliedDistortion) {
  const int s = 64;
  const Image mask = DiskMask(s, 28.0);
  const Image gt = SphereNormals(s, 28.0, mask);
  const Gbr applied{0.3, -0.2, 1.4};
  Image pred = gt;
  for (int y = 0; y < s; ++y)
    for (int x = 0; x < s; ++x) {
      if (!(mask.at(x, y) > 0.5f)) continue;
      const Vec3 d = GbrDistort(Vec3(gt.at(x, y, 0), gt.at(x, y, 1), gt.at(x, y, 2)), applied);
      for (int c = 0; c < 3; ++c) pred.at(x, y, c) = static_cast<float>(d(c));
    }
  const Gbr g = FitGbr(pred, gt, mask);
  EXPECT_NEAR(g.mu, applied.mu, 1e-3);
  EXPECT_NEAR(g.nu, applied.nu, 1e-3);
  EXPECT_NEAR(g.lambda, applied.lambda, 1e-3);
  EXPECT_GT(MeanAngularErrorDeg(pred, gt, mask), 5.0);
  EXPECT_LT(MeanAngularErrorDeg(pred, gt, mask, &g), 0.05);
}

TEST(ShapeMetrics, FitGbrStaysWithinTheBoundsOnAnUnrelatedPrediction) {
  // A prediction unrelated to the truth (the sphere's tangent components negated, shrunk and
  // shifted along x by its depth component): the unbounded least-squares fit runs off towards
  // mu, nu, lambda -> infinity, where Norm(G^T pred) is one constant normal; the fit must stay
  // within the solver's bounds.
  const int s = 64;
  const Image mask = DiskMask(s, 28.0);
  const Image gt = SphereNormals(s, 28.0, mask);
  Image pred = gt;
  for (int y = 0; y < s; ++y)
    for (int x = 0; x < s; ++x) {
      pred.at(x, y, 0) = -gt.at(x, y, 0) * 0.3f + 0.6f * gt.at(x, y, 2);
      pred.at(x, y, 1) = -gt.at(x, y, 1) * 0.3f;
    }
  const GbrFitBounds b;
  const Gbr g = FitGbr(pred, gt, mask, b);
  EXPECT_LE(std::abs(g.mu), b.max_abs_mu_nu + 1e-12);
  EXPECT_LE(std::abs(g.nu), b.max_abs_mu_nu + 1e-12);
  EXPECT_LE(std::abs(std::log(g.lambda)), b.max_abs_log_lambda + 1e-12);
  const Gbr loose = FitGbr(pred, gt, mask, GbrFitBounds{1e6, 30.0});
  std::printf("bounded fit (%.3g, %.3g, %.3g), loose fit (%.3g, %.3g, %.3g)\n", g.mu, g.nu, g.lambda, loose.mu, loose.nu, loose.lambda);
  EXPECT_GT(std::abs(loose.mu) + std::abs(loose.nu) + std::abs(std::log(loose.lambda)), 10.0);
  // The bounds matter here: the loose fit's error is lower (it scores a near-constant map).
  EXPECT_LT(MeanAngularErrorDeg(pred, gt, mask, &loose), MeanAngularErrorDeg(pred, gt, mask, &g));
}

TEST(DepthFit, IntegratesSphereNormals) {
  const int s = 64;
  const Image mask = DiskMask(s, 26.0);
  const Image gt = SphereNormals(s, 26.0, mask);
  DepthFitOptions o;
  o.grid_sizes = {16, 32, 64};
  o.reg_weight = 0.0;
  const DepthFitResult r = FitDepthGrid(gt, mask, InflateSilhouette(mask).height, o);
  EXPECT_LT(MeanAngularErrorDeg(r.normals, gt, mask), 6.0);
  // Depth increases away from the centre (the centre is closest to the camera).
  EXPECT_LT(r.depth.at(s / 2, s / 2), r.depth.at(s / 2 + 20, s / 2));
}

// A GBR-distorted sphere integrates to the distorted depth lambda d + mu u + nu v (plus a constant).
TEST(Integrate, DistortedSphereGivesTheDistortedDepth) {
  const int s = 64;
  const double R = 26.0;
  const Image mask = DiskMask(s, R);
  Image n = SphereNormals(s, R, mask);
  const Gbr g{0.3, -0.2, 1.4};
  for (int y = 0; y < s; ++y)
    for (int x = 0; x < s; ++x) {
      if (!(mask.at(x, y) > 0.5f)) continue;
      const Vec3 d = GbrDistort(Vec3(n.at(x, y, 0), n.at(x, y, 1), n.at(x, y, 2)), g);
      for (int c = 0; c < 3; ++c) n.at(x, y, c) = static_cast<float>(d(c));
    }
  const Image z = IntegrateNormals(n, mask);
  std::vector<double> got, want;
  for (int y = 0; y < s; ++y)
    for (int x = 0; x < s; ++x) {
      const double u = x + 0.5 - 0.5 * s, v = y + 0.5 - 0.5 * s;
      if (std::hypot(u, v) > 0.8 * R) continue;
      got.push_back(z.at(x, y));
      want.push_back(g.lambda * -std::sqrt(R * R - u * u - v * v) + g.mu * (x + 0.5) + g.nu * (y + 0.5));
    }
  double mg = 0.0, mw = 0.0;
  for (size_t i = 0; i < got.size(); ++i) {
    mg += got[i] / got.size();
    mw += want[i] / want.size();
  }
  double err = 0.0, range = 0.0;
  for (size_t i = 0; i < got.size(); ++i) {
    err += std::abs((got[i] - mg) - (want[i] - mw)) / got.size();
    range = std::max(range, std::abs(want[i] - mw));
  }
  std::printf("[integrate] mean |depth error| %.3f px over a range of +-%.1f px\n", err, range);
  EXPECT_GT(range, 10.0);
  EXPECT_LT(err, 0.5);
  EXPECT_EQ(z.at(0, 0), 0.0f);  // outside the mask
}

// A ramp z = 0.5 x occluding a flat background along an oblique boundary: the gradient field
// is not integrable across the boundary, so least squares bends both sides of it; the robust
// integration with Cauchy weights cuts the boundary's links and both planes stay closer to
// planar. Huber weights do not: the mismatch grows along the boundary, and an L1 cost spread
// over the planes is no dearer than one on the boundary.
TEST(Integrate, RobustIntegrationKeepsAnOcclusionStepLocal) {
  const int s = 64;
  Image mask(s, s, 1, 1.0f), n(s, s, 3);
  auto in_ramp = [](int x, int y) { return x + 0.5 < 16.0 + 0.6 * (y + 0.5); };
  const Vec3 ramp = Vec3(0.5, 0.0, -1.0).normalized(), flat(0.0, 0.0, -1.0);
  for (int y = 0; y < s; ++y)
    for (int x = 0; x < s; ++x) {
      const Vec3& v = in_ramp(x, y) ? ramp : flat;
      for (int c = 0; c < 3; ++c) n.at(x, y, c) = static_cast<float>(v(c));
    }
  // Planarity error: each side's depth against its own best plane (mean |residual| over pixels
  // at least 3 px from the boundary), plane fitted by least squares in (1, x, y).
  auto planarity = [&](const Image& z) {
    double total = 0.0;
    int count = 0;
    for (int side = 0; side < 2; ++side) {
      Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
      Eigen::Vector3d b = Eigen::Vector3d::Zero();
      std::vector<std::pair<Eigen::Vector3d, double>> pts;
      for (int y = 0; y < s; ++y)
        for (int x = 0; x < s; ++x) {
          const double dist = std::abs((x + 0.5) - 16.0 - 0.6 * (y + 0.5)) / std::sqrt(1.36);
          if (in_ramp(x, y) != (side == 0) || dist < 3.0) continue;
          const Eigen::Vector3d f(1.0, x, y);
          A += f * f.transpose();
          b += f * z.at(x, y);
          pts.push_back({f, z.at(x, y)});
        }
      const Eigen::Vector3d p = A.ldlt().solve(b);
      for (const auto& [f, v] : pts) { total += std::abs(f.dot(p) - v); ++count; }
    }
    return total / count;
  };
  const double ls = planarity(IntegrateNormals(n, mask));
  IntegrateOptions o;
  o.robust_iterations = 50;
  o.robust_scale = 0.2;
  o.robust_cauchy = true;
  const double robust = planarity(IntegrateNormals(n, mask, o));
  o.robust_cauchy = false;  // Huber weights do not cut the step: the jump grows along the boundary
  const double huber = planarity(IntegrateNormals(n, mask, o));
  std::printf("[integrate] occlusion step: planarity error least squares %.3f px, Cauchy %.3f px, Huber %.3f px\n", ls, robust, huber);
  EXPECT_GT(ls, 0.2);
  EXPECT_LT(robust, 0.5 * ls);
  EXPECT_GT(huber, 0.8 * ls);
  o.robust_iterations = -1;
  EXPECT_THROW(IntegrateNormals(n, mask, o), std::invalid_argument);
  o.robust_iterations = 2;
  o.robust_scale = 0.0;
  EXPECT_THROW(IntegrateNormals(n, mask, o), std::invalid_argument);
}

TEST(Integrate, BadInputsAndMaskedSampling) {
  const Image mask = DiskMask(32, 12.0);
  EXPECT_THROW(IntegrateNormals(Image(32, 32, 3), Image(16, 16, 1)), std::invalid_argument);
  IntegrateOptions o;
  o.max_slope = 0.0;
  EXPECT_THROW(IntegrateNormals(SphereNormals(32, 12.0, mask), mask, o), std::invalid_argument);
  // Sampling uses the mask's pixels only: next to the rim it is not pulled toward the 0 outside.
  Image d(4, 1, 1), m(4, 1, 1);
  d.at(1, 0) = d.at(2, 0) = 10.0f;
  m.at(1, 0) = m.at(2, 0) = 1.0f;
  double z = 0.0;
  ASSERT_TRUE(SampleMaskedDepth(d, m, 1.2, 0.5, &z));
  EXPECT_NEAR(z, 10.0, 1e-6);
  EXPECT_FALSE(SampleMaskedDepth(d, m, 0.2, 0.5, &z));  // pixels -1 and 0: neither in the mask
  EXPECT_FALSE(SampleMaskedDepth(Image(4, 4, 1), Image(4, 4, 1), 2.0, 2.0, &z));
}

TEST(DepthFit, BadInputsThrow) {
  const Image mask = DiskMask(32, 12.0);
  EXPECT_THROW(FitDepthGrid(Image(32, 32, 3), Image(16, 16, 1), Image()), std::invalid_argument);
  EXPECT_THROW(FitDepthGrid(Image(32, 32, 3), Image(32, 32, 1), Image()), std::invalid_argument);
  DepthFitOptions o;
  o.grid_sizes = {};
  EXPECT_THROW(FitDepthGrid(SphereNormals(32, 12.0, mask), mask, Image(), o), std::invalid_argument);
}

}  // namespace
}  // namespace reflpose
