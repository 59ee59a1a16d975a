#include "reflpose/solver/synthetic.h"

#include <cmath>
#include <random>

#include "reflpose/core/gbr.h"
#include "reflpose/core/reflection.h"
#include "reflpose/core/rotation.h"

namespace reflpose {
namespace {

struct Blob {
  std::vector<Vec3> centers;
  std::vector<double> amp, kappa;
  Vec3 scale = Vec3::Ones();

  // Point and outward normal for direction w (unit) on x = S r(w) w.
  void Eval(const Vec3& w, Vec3* p, Vec3* n) const {
    double r = 1.0;
    Vec3 grad_r = Vec3::Zero();  // gradient of r on the sphere (ambient)
    for (size_t k = 0; k < centers.size(); ++k) {
      const double e = amp[k] * std::exp(kappa[k] * (w.dot(centers[k]) - 1.0));
      r += e;
      grad_r += e * kappa[k] * centers[k];
    }
    // F(y) = |y| - r(y/|y|), at y = r w: grad F = w - (I - w w^T) grad_r / r.
    const Vec3 tang = grad_r - w * w.dot(grad_r);
    const Vec3 gF = w - tang / r;
    *p = scale.cwiseProduct(r * w);
    *n = gF.cwiseQuotient(scale).normalized();  // normals transform by S^-T
  }
};

Vec3 RandomUnit(std::mt19937_64& rng) {
  std::normal_distribution<double> nd(0.0, 1.0);
  Vec3 v(nd(rng), nd(rng), nd(rng));
  while (v.norm() < 1e-9) v = Vec3(nd(rng), nd(rng), nd(rng));
  return v.normalized();
}

Vec3 PerturbNormal(const Vec3& n, double sigma_rad, std::mt19937_64& rng) {
  if (sigma_rad <= 0.0) return n;
  std::normal_distribution<double> nd(0.0, sigma_rad);
  Vec3 t1 = n.unitOrthogonal();
  Vec3 t2 = n.cross(t1);
  return (n + nd(rng) * t1 + nd(rng) * t2).normalized();
}

}  // namespace

std::string SyntheticOptions::Check() const {
  if (num_pixel_normal < 0 || num_reflection < 0) return "counts must be >= 0";
  if (!(eta_min_deg > 0.0 && eta_max_deg < 180.0 && eta_min_deg <= eta_max_deg)) {
    return "need 0 < eta_min_deg <= eta_max_deg < 180";
  }
  if (!(pixel_outlier_ratio >= 0.0 && pixel_outlier_ratio <= 1.0) ||
      !(reflection_outlier_ratio >= 0.0 && reflection_outlier_ratio <= 1.0)) {
    return "outlier ratios must be in [0, 1]";
  }
  if (!(pixel_noise_px >= 0.0 && normal_noise_deg >= 0.0 && reflection_noise_deg >= 0.0) ||
      !std::isfinite(pixel_noise_px) || !std::isfinite(normal_noise_deg) || !std::isfinite(reflection_noise_deg)) {
    return "noise levels must be finite and >= 0";
  }
  if (!(pixels_per_unit > 0.0) || !std::isfinite(pixels_per_unit) || !(min_facing >= 0.0 && min_facing < 0.9)) {
    return "pixels_per_unit must be > 0 and min_facing in [0, 0.9)";
  }
  return "";
}

SyntheticOptions RealisticSyntheticOptions() {
  SyntheticOptions o;
  o.num_pixel_normal = 1000;
  o.num_reflection = 300;
  o.normal_noise_deg = 2.0;
  o.pixel_noise_px = 1.0;
  o.pixel_outlier_ratio = 0.3;
  o.reflection_noise_deg = 2.0;
  o.reflection_outlier_ratio = 0.5;
  return o;
}

SyntheticSet GenerateSynthetic(const SyntheticOptions& opt, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::uniform_real_distribution<double> uni(0.0, 1.0);
  std::normal_distribution<double> nd(0.0, 1.0);
  SyntheticSet s;
  s.pixels_per_unit = opt.pixels_per_unit;
  s.principal_u = s.principal_v = 0.5 * opt.image_size_px;

  s.euler.phi = (2.0 * uni(rng) - 1.0) * kPi;
  s.euler.eta = DegToRad(opt.eta_min_deg + (opt.eta_max_deg - opt.eta_min_deg) * uni(rng));
  s.euler.theta = (2.0 * uni(rng) - 1.0) * kPi;
  s.R21 = EulerZXZToRotation(s.euler);
  s.g1 = Gbr{opt.gbr_sigma * nd(rng), opt.gbr_sigma * nd(rng), std::exp(opt.log_lambda_sigma * nd(rng))};
  s.g2 = Gbr{opt.gbr_sigma * nd(rng), opt.gbr_sigma * nd(rng), std::exp(opt.log_lambda_sigma * nd(rng))};
  s.t21 = Vec3(0.2 * nd(rng), 0.2 * nd(rng), nd(rng));
  const Mat3 R12 = s.R21.transpose();

  Blob blob;
  for (int k = 0; k < opt.num_bumps; ++k) {
    blob.centers.push_back(RandomUnit(rng));
    blob.amp.push_back(opt.bump_amplitude * (2.0 * uni(rng) - 1.0));
    blob.kappa.push_back(2.0 + 6.0 * uni(rng));
  }
  blob.scale = Vec3(0.75 + 0.5 * uni(rng), 0.75 + 0.5 * uni(rng), 0.75 + 0.5 * uni(rng));

  // Visible surface points (world = camera 1).
  struct Pt {
    Vec2 uv1, uv2;
    Vec3 n1, n2;
    double d1 = 0.0, d2 = 0.0;  // depth [px]
  };
  auto project = [&](const Vec3& x) {
    return Vec2(opt.pixels_per_unit * x.x() + s.principal_u,
                opt.pixels_per_unit * x.y() + s.principal_v);
  };
  auto sample_point = [&]() {
    for (int tries = 0; tries < 100000; ++tries) {
      Vec3 p, n;
      blob.Eval(RandomUnit(rng), &p, &n);
      const Vec3 n2 = R12 * n;
      if (n.z() < -opt.min_facing && n2.z() < -opt.min_facing) {
        const Vec3 x2 = R12 * (p - s.t21);
        return Pt{project(p), project(x2), n, n2, opt.pixels_per_unit * p.z(), opt.pixels_per_unit * x2.z()};
      }
    }
    return Pt{Vec2::Zero(), Vec2::Zero(), -Vec3::UnitZ(), -Vec3::UnitZ(), 0.0, 0.0};
  };
  const double sn = DegToRad(opt.normal_noise_deg), sr = DegToRad(opt.reflection_noise_deg);
  for (int i = 0; i < opt.num_pixel_normal; ++i) {
    Pt a = sample_point();
    const bool outlier = uni(rng) < opt.pixel_outlier_ratio;
    if (outlier) {
      const Pt b = sample_point();  // a wrong match: view 2 sees another point
      a.uv2 = b.uv2;
      a.n2 = b.n2;
      a.d2 = b.d2;
    }
    PixelNormalCorr c;
    c.uv1 = a.uv1 + opt.pixel_noise_px * Vec2(nd(rng), nd(rng));
    c.uv2 = a.uv2 + opt.pixel_noise_px * Vec2(nd(rng), nd(rng));
    c.n1 = PerturbNormal(GbrDistort(a.n1, s.g1), sn, rng);
    c.n2 = PerturbNormal(GbrDistort(a.n2, s.g2), sn, rng);
    if (opt.with_depth) {  // distorted depth lambda d + mu u + nu v at the true pixels, then noise
      c.d1 = s.g1.lambda * a.d1 + s.g1.mu * a.uv1.x() + s.g1.nu * a.uv1.y() + opt.depth_noise_px * nd(rng);
      c.d2 = s.g2.lambda * a.d2 + s.g2.mu * a.uv2.x() + s.g2.nu * a.uv2.y() + opt.depth_noise_px * nd(rng);
    }
    s.corrs.pixel_normal.push_back(c);
    s.pixel_outlier.push_back(outlier);
  }
  // Reflection correspondences: a world direction l, seen mirrored in both views.
  auto sample_reflection = [&](Vec3* n1, Vec3* n2) {
    for (int tries = 0; tries < 100000; ++tries) {
      const Vec3 l = RandomUnit(rng);
      if ((l + OmegaO()).norm() < 1e-6 || (R12 * l + OmegaO()).norm() < 1e-6) continue;
      *n1 = ReflectInverse<double>(l);
      *n2 = ReflectInverse<double>(Vec3(R12 * l));
      if (n1->z() < -opt.min_facing && n2->z() < -opt.min_facing) return;
    }
  };
  for (int i = 0; i < opt.num_reflection; ++i) {
    Vec3 n1 = -Vec3::UnitZ(), n2 = -Vec3::UnitZ();
    sample_reflection(&n1, &n2);
    const bool outlier = uni(rng) < opt.reflection_outlier_ratio;
    if (outlier) {
      Vec3 m1 = -Vec3::UnitZ(), m2 = -Vec3::UnitZ();
      sample_reflection(&m1, &m2);
      n2 = m2;
    }
    ReflectionCorr c;
    c.n1 = PerturbNormal(GbrDistort(n1, s.g1), sr, rng);
    c.n2 = PerturbNormal(GbrDistort(n2, s.g2), sr, rng);
    s.corrs.reflection.push_back(c);
    s.reflection_outlier.push_back(outlier);
  }
  return s;
}

}  // namespace reflpose
