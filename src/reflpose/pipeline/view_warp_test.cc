#include "reflpose/pipeline/view_warp.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <stdexcept>

namespace reflpose {
namespace {

// A sphere of radius r about the crop centre: normals (n_z < 0), mask and depth (+z away).
void Sphere(int size, double r, Image* n, Image* m, Image* d) {
  *n = Image(size, size, 3);
  *m = Image(size, size, 1);
  *d = Image(size, size, 1);
  const double c = 0.5 * size;
  for (int y = 0; y < size; ++y)
    for (int x = 0; x < size; ++x) {
      const double u = (x + 0.5 - c) / r, v = (y + 0.5 - c) / r, q = 1.0 - u * u - v * v;
      if (q <= 0.02) continue;
      const double w = std::sqrt(q);
      n->at(x, y, 0) = static_cast<float>(u);
      n->at(x, y, 1) = static_cast<float>(v);
      n->at(x, y, 2) = static_cast<float>(-w);
      m->at(x, y) = 1.0f;
      d->at(x, y) = static_cast<float>(-r * w);
    }
}

TEST(ViewWarp, IdentityKeepsTheView) {
  Image n, m, d;
  Sphere(64, 29.0, &n, &m, &d);
  // The sphere's mask spans about 57 px of 64: with that margin the refit is nearly the identity.
  const WarpedView w = WarpViewLinear(n, m, d, Mat3::Identity(), 64, 0.5 * (64 - 57.0) / 64);
  int both = 0, either = 0;
  double worst_px = 0.0, worst_n = 0.0;
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      const bool a = m.at(x, y) > 0.5f, b = w.mask.at(x, y) > 0.5f;
      either += a || b;
      both += a && b;
      if (!(a && b)) continue;
      worst_px = std::max(worst_px, std::hypot(w.source.at(x, y, 0) - (x + 0.5), w.source.at(x, y, 1) - (y + 0.5)));
      const Vec3 nw(w.normals.at(x, y, 0), w.normals.at(x, y, 1), w.normals.at(x, y, 2));
      const Vec3 ns(n.at(x, y, 0), n.at(x, y, 1), n.at(x, y, 2));
      worst_n = std::max(worst_n, (nw - ns).norm());
    }
  EXPECT_GT(both, 0.95 * either);
  EXPECT_LT(worst_px, 1.0);
  EXPECT_LT(worst_n, 0.1);
  EXPECT_EQ(w.covered, static_cast<int>(w.mask.data.size()) - std::count(w.mask.data.begin(), w.mask.data.end(), 0.0f));
}

TEST(ViewWarp, ARotatedSphereStaysASphere) {
  // A sphere turned about its centre is the same sphere: in the warped view the normal's x, y
  // must be a linear function of the pixel, (x, y) = c + s n_xy, wherever something is seen.
  Image n, m, d;
  Sphere(96, 40.0, &n, &m, &d);
  const Mat3 R = Eigen::AngleAxisd(0.7, Vec3(1, 2, 0).normalized()).toRotationMatrix();
  const WarpedView w = WarpViewLinear(n, m, d, R, 96);
  ASSERT_GT(w.covered, 1500);
  Eigen::MatrixXd A(2 * w.covered, 3);
  Eigen::VectorXd b(2 * w.covered);
  int k = 0;
  for (int y = 0; y < 96; ++y)
    for (int x = 0; x < 96; ++x) {
      if (w.mask.at(x, y) <= 0.5f) continue;
      EXPECT_LT(w.normals.at(x, y, 2), 0.05f);  // only front-facing surface is drawn
      A.row(2 * k) << 1, 0, w.normals.at(x, y, 0);
      A.row(2 * k + 1) << 0, 1, w.normals.at(x, y, 1);
      b(2 * k) = x + 0.5;
      b(2 * k + 1) = y + 0.5;
      ++k;
    }
  const Eigen::Vector3d p = A.colPivHouseholderQr().solve(b);
  const double rms = std::sqrt((A * p - b).squaredNorm() / b.size());
  EXPECT_GT(p(2), 20.0);  // the sphere's radius after the refit [px]
  EXPECT_LT(rms, 1.0);    // [px]
}

TEST(ViewWarp, BadInputs) {
  Image n, m, d;
  Sphere(32, 14.0, &n, &m, &d);
  EXPECT_THROW(WarpViewLinear(n, Image(16, 16, 1), d, Mat3::Identity(), 32), std::invalid_argument);
  EXPECT_THROW(WarpViewLinear(n, m, d, Mat3::Zero(), 32), std::invalid_argument);
  EXPECT_THROW(WarpViewLinear(n, m, d, Mat3::Identity(), 4), std::invalid_argument);
  // An empty mask gives an empty view, not an error.
  EXPECT_EQ(WarpViewLinear(n, Image(32, 32, 1), d, Mat3::Identity(), 32).covered, 0);
}

TEST(ViewWarp, TiltCandidatesAreRotationsOfTheGivenTilt) {
  const auto c = TiltWarpCandidates({20.0, 40.0}, 6);
  ASSERT_EQ(c.size(), 12u);
  for (size_t i = 0; i < c.size(); ++i) {
    EXPECT_NEAR((c[i].transpose() * c[i] - Mat3::Identity()).norm(), 0.0, 1e-12);
    EXPECT_NEAR(std::acos(c[i](2, 2)) * 180.0 / M_PI, i < 6 ? 20.0 : 40.0, 1e-9);
  }
}

}  // namespace
}  // namespace reflpose
