#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <random>

#include "reflpose/core/gbr.h"
#include "reflpose/core/rotation.h"
#include "reflpose/rmap/estimate.h"
#include "reflpose/rmap/rm_grid.h"

namespace reflpose {
namespace {

// A smooth analytic reflectance map.
Vec3 Analytic(const Vec3& n) {
  return Vec3(1.0 + 0.5 * n.x(), 0.8 + 0.3 * n.y() * n.y(), 0.5 - 0.4 * n.z());
}

RmGrid AnalyticGrid(RmLayout layout, int s) {
  RmGrid g = MakeRmGrid(layout, s);
  for (int i = 0; i < s; ++i) {
    for (int j = 0; j < s; ++j) {
      if (!g.InDisk(i, j)) continue;
      const Vec3 v = Analytic(NormalOfDisk(DiskOfPixel(i, j, s), layout));
      for (int k = 0; k < 3; ++k) g.rgb.at(j, i, k) = static_cast<float>(v(k));
      g.confidence.at(j, i) = 1.0f;
    }
  }
  return g;
}

// Sphere normal map of size s (orthographic), radiance from the analytic RM.
void SphereImages(int s, const Gbr* distort, Image* normals, Image* radiance, Image* mask) {
  *normals = Image(s, s, 3);
  *radiance = Image(s, s, 3);
  *mask = Image(s, s, 1);
  for (int y = 0; y < s; ++y) {
    for (int x = 0; x < s; ++x) {
      const double a = 2.0 * (x + 0.5) / s - 1.0, b = 2.0 * (y + 0.5) / s - 1.0;
      if (a * a + b * b > 0.97) continue;
      const Vec3 n(a, b, -std::sqrt(1 - a * a - b * b));
      const Vec3 nd = distort ? GbrDistort(n, *distort) : n;
      const Vec3 c = Analytic(n);
      for (int k = 0; k < 3; ++k) {
        normals->at(x, y, k) = static_cast<float>(nd(k));
        radiance->at(x, y, k) = static_cast<float>(c(k));
      }
      mask->at(x, y) = 1.0f;
    }
  }
}

double MaxRelErrorWhereConfident(const RmGrid& g, double min_conf, double max_r) {
  double worst = 0.0;
  for (int i = 0; i < g.size(); ++i) {
    for (int j = 0; j < g.size(); ++j) {
      if (!g.InDisk(i, j) || g.confidence.at(j, i) < min_conf) continue;
      const Vec2 ab = DiskOfPixel(i, j, g.size());
      if (ab.norm() > max_r) continue;
      const Vec3 t = Analytic(NormalOfDisk(ab, g.layout));
      for (int k = 0; k < 3; ++k) worst = std::max(worst, std::abs(g.rgb.at(j, i, k) - t(k)) / t(k));
    }
  }
  return worst;
}

TEST(RmGrid, LayoutRoundTripWithinInterpolationError) {
  const RmGrid r = AnalyticGrid(RmLayout::kReflection, 128);
  const RmGrid n = ConvertLayout(r, RmLayout::kNormal, 128);
  const RmGrid back = ConvertLayout(n, RmLayout::kReflection, 128);
  EXPECT_LT(MaxRelErrorWhereConfident(n, 0.99, 0.9), 5e-3);
  EXPECT_LT(MaxRelErrorWhereConfident(back, 0.99, 0.8), 5e-3);
  // Near the rim the normal layout is compressed: interpolation error grows.
  EXPECT_LT(MaxRelErrorWhereConfident(back, 0.99, 0.9), 1.5e-2);
}

TEST(RmGrid, LookupMatchesAnalytic) {
  const RmGrid r = AnalyticGrid(RmLayout::kReflection, 128);
  for (double t = 0.05; t < 1.3; t += 0.1) {
    const Vec3 n(std::sin(t) * 0.6, std::sin(t) * 0.8, -std::cos(t));
    EXPECT_LT((r.Lookup(n) - Analytic(n)).norm(), 5e-3) << t;
  }
}

TEST(RmGrid, GbrResamplingIdentityAndInverse) {
  const RmGrid r = AnalyticGrid(RmLayout::kReflection, 128);
  const RmGrid same = ResampleGbr(r, Gbr{0, 0, 1});
  double d = 0.0;
  for (size_t k = 0; k < r.rgb.data.size(); ++k) d = std::max<double>(d, std::abs(same.rgb.data[k] - r.rgb.data[k]));
  EXPECT_LT(d, 1e-5);
  const Gbr g{0.2, -0.15, 1.2};
  const RmGrid back = UndoGbr(ResampleGbr(r, g), g);
  EXPECT_LT(MaxRelErrorWhereConfident(back, 0.99, 0.7), 2e-2);
  // E'(n) = E(G^T n) pointwise.
  const RmGrid dist = ResampleGbr(r, g);
  const Vec3 n = Vec3(0.1, 0.2, -0.9).normalized();
  EXPECT_LT((dist.Lookup(n) - Analytic((GbrMatrix(g).transpose() * n).normalized())).norm(), 1e-2);
}

TEST(RmGrid, RotationAboutViewAxisRotatesTheMap) {
  const RmGrid r = AnalyticGrid(RmLayout::kReflection, 128);
  const Mat3 R = RotZ(0.5);
  const RmGrid rot = RotateEnvironment(r, R);
  const Vec3 n = Vec3(0.3, -0.2, -0.8).normalized();
  // Rotating the world about z rotates the normal sphere about z as well.
  EXPECT_LT((rot.Lookup(n) - Analytic(R.transpose() * n)).norm(), 1e-2);
}

TEST(RmEstimate, FromExactNormalsMatchesTheMapWhereObserved) {
  Image nm, rad, mask;
  SphereImages(256, nullptr, &nm, &rad, &mask);
  const RmGrid e = EstimateRm(nm, rad, mask);
  EXPECT_LT(MaxRelErrorWhereConfident(e, 0.5, 0.9), 1e-2);
}

TEST(RmEstimate, DistortedNormalsGiveTheGbrResampledMap) {
  const Gbr g{0.15, -0.1, 1.15};
  Image nm, rad, mask;
  SphereImages(256, &g, &nm, &rad, &mask);
  const RmGrid e = EstimateRm(nm, rad, mask);
  // E'(n') = E(Norm(G^T n')) at observed texels near the centre.
  int checked = 0;
  for (int i = 0; i < e.size(); i += 4) {
    for (int j = 0; j < e.size(); j += 4) {
      if (!e.InDisk(i, j) || e.confidence.at(j, i) < 0.5) continue;
      const Vec2 ab = DiskOfPixel(i, j, e.size());
      if (ab.norm() > 0.6) continue;
      const Vec3 nd = NormalOfDisk(ab, e.layout);
      const Vec3 t = Analytic((GbrMatrix(g).transpose() * nd).normalized());
      EXPECT_LT((Vec3(e.rgb.at(j, i, 0), e.rgb.at(j, i, 1), e.rgb.at(j, i, 2)) - t).norm(), 2e-2);
      ++checked;
    }
  }
  EXPECT_GT(checked, 50);
}

TEST(RmEstimate, HolesAreFilledAndMarkedUnconfident) {
  Image nm, rad, mask;
  SphereImages(128, nullptr, &nm, &rad, &mask);
  // Keep only the left half of the object: the right half of the map is unobserved.
  for (int y = 0; y < 128; ++y) for (int x = 64; x < 128; ++x) mask.at(x, y) = 0.0f;
  const RmGrid e = EstimateRm(nm, rad, mask);
  const Vec3 right = Vec3(0.4, 0.0, -0.9).normalized();
  EXPECT_LT(e.LookupConfidence(right), 0.05f);
  EXPECT_GT(e.Lookup(right).norm(), 0.1);  // filled, not black
  EXPECT_GT(e.LookupConfidence(Vec3(-0.4, 0.0, -0.9).normalized()), 0.5f);
}

TEST(RmEstimate, NormalSmoothingTakesOutPerPixelNoise) {
  Image nm, rad, mask;
  SphereImages(128, nullptr, &nm, &rad, &mask);
  // 3 deg of per-pixel noise per tangent axis (the acceptance protocol's noise).
  Image noisy = nm;
  std::mt19937_64 rng(7);
  std::normal_distribution<double> nd(0.0, 1.0);
  const double s = 3.0 * kPi / 180.0;
  for (int y = 0; y < 128; ++y) {
    for (int x = 0; x < 128; ++x) {
      if (!(mask.at(x, y) > 0.5f)) continue;
      const Vec3 v(nm.at(x, y, 0), nm.at(x, y, 1), nm.at(x, y, 2));
      const Vec3 t1 = v.unitOrthogonal(), t2 = v.cross(t1);
      const Vec3 w = (v + s * nd(rng) * t1 + s * nd(rng) * t2).normalized();
      for (int k = 0; k < 3; ++k) noisy.at(x, y, k) = static_cast<float>(w(k));
    }
  }
  auto mean_error_deg = [&](const Image& a) {
    double sum = 0.0;
    int n = 0;
    for (int y = 8; y < 120; ++y) {
      for (int x = 8; x < 120; ++x) {
        const double r2 = std::pow(2.0 * (x + 0.5) / 128 - 1.0, 2) + std::pow(2.0 * (y + 0.5) / 128 - 1.0, 2);
        if (r2 > 0.6) continue;  // away from the rim, where the sphere's curvature is small
        const Vec3 u(a.at(x, y, 0), a.at(x, y, 1), a.at(x, y, 2)), v(nm.at(x, y, 0), nm.at(x, y, 1), nm.at(x, y, 2));
        sum += std::acos(std::clamp(u.normalized().dot(v), -1.0, 1.0)) * 180.0 / kPi;
        ++n;
      }
    }
    return sum / n;
  };
  const Image smoothed = SmoothNormalsInMask(noisy, mask, 1.0, 0.5f);
  const double before = mean_error_deg(noisy), after = mean_error_deg(smoothed);
  EXPECT_GT(before, 3.0);
  EXPECT_LT(after, 0.5 * before);
  // Unit length inside the mask, untouched outside.
  const Vec3 c(smoothed.at(64, 64, 0), smoothed.at(64, 64, 1), smoothed.at(64, 64, 2));
  EXPECT_NEAR(c.norm(), 1.0, 1e-5);
  EXPECT_EQ(smoothed.at(0, 0, 0), noisy.at(0, 0, 0));
  // sigma 0: the normals as given.
  EXPECT_EQ(SmoothNormalsInMask(noisy, mask, 0.0, 0.5f).data, noisy.data);
  // The option smooths the normals before splatting: the map gets closer to the analytic one.
  RmEstimateOptions o;
  o.normal_smooth_sigma = 1.0;
  const double raw_err = MaxRelErrorWhereConfident(EstimateRm(noisy, rad, mask), 0.5, 0.7);
  const double smooth_err = MaxRelErrorWhereConfident(EstimateRm(noisy, rad, mask, o), 0.5, 0.7);
  EXPECT_LT(smooth_err, raw_err);
  o.normal_smooth_sigma = -1.0;
  EXPECT_THROW(EstimateRm(noisy, rad, mask, o), std::invalid_argument);
}

TEST(RmEstimate, BadInputs) {
  Image nm, rad, mask;
  SphereImages(32, nullptr, &nm, &rad, &mask);
  EXPECT_THROW(EstimateRm(nm, Image(31, 32, 3), mask), std::invalid_argument);
  EXPECT_THROW(EstimateRm(nm, rad, Image(32, 32, 1, 0.0f)), std::invalid_argument);
  Image zero = nm;
  zero.at(16, 16, 0) = zero.at(16, 16, 1) = zero.at(16, 16, 2) = 0.0f;
  try {
    EstimateRm(zero, rad, mask);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("zero-length"), std::string::npos);
  }
  Image nan = rad;
  nan.at(16, 16, 1) = std::nanf("");
  EXPECT_THROW(EstimateRm(nm, nan, mask), std::invalid_argument);
  RmEstimateOptions o;
  o.size = 2;
  EXPECT_THROW(EstimateRm(nm, rad, mask, o), std::invalid_argument);
}

}  // namespace
}  // namespace reflpose
