// Physics acceptance tests (issue 3): white furnace, mirror sphere, cosine law, RM vs
// brute-force integration, environment sampling.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "reflpose/core/reflection.h"
#include "reflpose/render/brdf.h"
#include "reflpose/render/reflectance_map.h"
#include "reflpose/render/renderer.h"
#include "reflpose/render/test_util.h"

namespace reflpose {
namespace {

using test::MakeScene;
using test::RandomRotation;
using test::UnitSphere;

double Percentile(std::vector<double> v, double p) {
  std::sort(v.begin(), v.end());
  return v[size_t(p * (v.size() - 1))];
}

TEST(Physics, WhiteFurnaceLambertIsOne) {
  auto env = std::make_shared<EnvironmentMap>(UniformEnvironment(64, 32, Vec3::Ones()), RandomRotation(1));
  auto brdf = std::make_shared<LambertBrdf>(Vec3::Ones());
  Scene s = MakeScene(UnitSphere(96), env, brdf, RandomRotation(2), RandomRotation(3), 64);
  s.options.rm.resolution = 32;
  const PairRender pr = RenderPair(s);
  double max_err = 0.0;
  int n = 0;
  for (const ViewImages* v : {&pr.view1, &pr.view2})
    for (int y = 0; y < 64; ++y)
      for (int x = 0; x < 64; ++x) {
        if (v->coverage.at(x, y) < 1.0f) continue;
        for (int k = 0; k < 3; ++k) max_err = std::max(max_err, std::abs(v->radiance.at(x, y, k) - 1.0));
        ++n;
      }
  std::printf("[ furnace ] %d pixels, max |radiance - 1| = %.2e\n", n, max_err);
  EXPECT_GT(n, 2000);
  EXPECT_LT(max_err, 0.01);
}

TEST(Physics, MirrorSphereReproducesEnvironment) {
  auto env = std::make_shared<EnvironmentMap>(test::SmoothEnvironment(512, 256), RandomRotation(5));
  auto brdf = std::make_shared<ConductorBrdf>(Vec3::Ones(), 0.0);  // F = 1, alpha = 1e-4
  const Mat3 R = RandomRotation(6);
  Scene s = MakeScene(UnitSphere(256), env, brdf, R, RandomRotation(7), 128);
  s.options.rm.resolution = 256;
  s.options.supersampling = 1;  // compare at the exact pixel normal
  const PairRender pr = RenderPair(s);
  std::vector<double> errs;
  for (int y = 0; y < 128; ++y)
    for (int x = 0; x < 128; ++x) {
      if (pr.view1.coverage.at(x, y) < 1.0f) continue;
      const Vec3 n(pr.view1.normal.at(x, y, 0), pr.view1.normal.at(x, y, 1), pr.view1.normal.at(x, y, 2));
      if (AngleBetween(-n, -OmegaO()) > DegToRad(70.0)) continue;  // away from the rim
      const Vec3 expect = env->Radiance(R.transpose() * Reflect(n));
      for (int k = 0; k < 3; ++k) {
        errs.push_back(std::abs(pr.view1.radiance.at(x, y, k) - expect[k]) / expect[k]);
      }
    }
  const double p50 = Percentile(errs, 0.5), p100 = Percentile(errs, 1.0);
  std::printf("[ mirror ] %zu samples, rel. error median %.2e max %.2e\n", errs.size(), p50, p100);
  EXPECT_LT(p100, 0.02);
}

TEST(Physics, LambertCosineLawUnderSmallSource) {
  // Black sky with one small bright disk (about 2 deg) in direction s.
  const int w = 512, h = 256;
  Image img(w, h, 3);
  const Vec3 s_env = Vec3(0.3, -0.5, 0.8).normalized();
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x)
      if (std::acos(EquirectToDirection((x + 0.5) / w, (y + 0.5) / h).dot(s_env)) < DegToRad(2.0))
        for (int k = 0; k < 3; ++k) img.at(x, y, k) = 5000.0f;
  const Mat3 env_from_world = RandomRotation(8);
  auto env = std::make_shared<EnvironmentMap>(img, env_from_world);
  // Exact irradiance scale: sum of texel radiance * solid angle.
  double power = 0.0;
  for (int y = 0; y < h; ++y) {
    const double dw = (2 * kPi / w) * (std::cos(kPi * y / h) - std::cos(kPi * (y + 1) / h));
    for (int x = 0; x < w; ++x) power += img.at(x, y, 0) * dw;
  }
  const Vec3 s_world = env_from_world.transpose() * s_env;
  auto brdf = std::make_shared<LambertBrdf>(Vec3::Constant(0.7));
  const Mat3 R = RandomRotation(9);
  Scene sc = MakeScene(UnitSphere(192), env, brdf, R, RandomRotation(10), 96);
  sc.options.supersampling = 1;
  sc.options.rm.resolution = 64;
  const PairRender pr = RenderPair(sc);
  const Vec3 s_cam = R * s_world;
  double max_rel = 0.0, max_dark = 0.0;
  int lit = 0;
  for (int y = 0; y < 96; ++y)
    for (int x = 0; x < 96; ++x) {
      if (pr.view1.coverage.at(x, y) < 1.0f) continue;
      const Vec3 n(pr.view1.normal.at(x, y, 0), pr.view1.normal.at(x, y, 1), pr.view1.normal.at(x, y, 2));
      const double c = n.dot(s_cam);
      const double expect = 0.7 / kPi * power * std::max(0.0, c);
      const double got = pr.view1.radiance.at(x, y, 1);
      if (c > 0.1) {
        max_rel = std::max(max_rel, std::abs(got - expect) / expect);
        ++lit;
      } else if (c < -0.1) {
        max_dark = std::max(max_dark, got / (0.7 / kPi * power));
      }
    }
  std::printf("[ cosine ] %d lit pixels, max rel. error %.2e, max dark-side %.2e\n", lit, max_rel, max_dark);
  EXPECT_GT(lit, 500);
  EXPECT_LT(max_rel, 0.02);
  EXPECT_LT(max_dark, 1e-3);
}

// Brute force: sum over every environment texel (no sampling, no irradiance table).
Vec3 BruteForce(const EnvironmentMap& env, const Brdf& brdf, const Mat3& R, const Vec3& n) {
  const Image& img = env.image();
  const Frame frame(n);
  const Vec3 wo = frame.ToLocal(OmegaO());
  Vec3 sum = Vec3::Zero();
  for (int y = 0; y < img.height; ++y) {
    const double dw = (2 * kPi / img.width) * (std::cos(kPi * y / img.height) - std::cos(kPi * (y + 1) / img.height));
    for (int x = 0; x < img.width; ++x) {
      const Vec3 d_env = EquirectToDirection((x + 0.5) / img.width, (y + 0.5) / img.height);
      const Vec3 wi = frame.ToLocal(R * env.env_from_world().transpose() * d_env);
      if (wi.z() <= 0) continue;
      const Vec3 L(img.at(x, y, 0), img.at(x, y, 1), img.at(x, y, 2));
      sum += brdf.Eval(wi, wo).cwiseProduct(L) * (wi.z() * dw);
    }
  }
  return sum;
}

void CheckRmAgainstBruteForce(const Brdf& brdf, const char* name, double tol_p95, double tol_max, int samples = 64,
                              int resolution = 128) {
  ProceduralEnvOptions eo;
  eo.kind = ProceduralKind::kMixed;
  eo.width = 256;
  eo.min_stops = eo.max_stops = 12.0;
  eo.seed = 4;
  auto env = MakeProceduralEnvironmentMap(eo, RandomRotation(11));
  const Mat3 R = RandomRotation(12);
  ReflectanceMapOptions o;
  o.resolution = resolution;
  o.brdf_samples = samples;
  o.env_samples = samples;
  const ReflectanceMap rm = ReflectanceMap::Compute(*env, brdf, R, o);
  const ReflectanceMapOptions eff = EffectiveRmOptions(brdf, o);
  std::printf("[ rm grid %d, %d+%d ]\n", eff.resolution, eff.brdf_samples, eff.env_samples);
  Rng rng(13);
  std::vector<double> errs;
  for (int i = 0; i < 60; ++i) {
    const double r = std::sqrt(rng.Uniform()) * std::sin(DegToRad(75.0)), p = rng.Uniform(0, 2 * kPi);
    const Vec3 n = NormalFromDisk(r * std::cos(p), r * std::sin(p));
    const Vec3 ref = BruteForce(*env, brdf, R, n), got = rm.Lookup(n);
    errs.push_back((got - ref).norm() / ref.norm());
  }
  const double p50 = Percentile(errs, 0.5), p95 = Percentile(errs, 0.95), pmax = Percentile(errs, 1.0);
  std::printf("[ rm-vs-brute %s ] rel. error median %.2e p95 %.2e max %.2e\n", name, p50, p95, pmax);
  EXPECT_LT(p95, tol_p95);
  EXPECT_LT(pmax, tol_max);
}

TEST(Physics, RmLookupMatchesBruteForceLambert) {
  CheckRmAgainstBruteForce(LambertBrdf(Vec3(0.8, 0.5, 0.3)), "lambert", 0.02, 0.02, 16);
}

TEST(Physics, RmLookupMatchesBruteForceRoughConductor) {
  // Noise-limited: at a nominal 128^2 grid with 256+256 samples the adaptive budget uses a
  // 50^2 grid with 1678+1678 samples (p95 ~0.2%). At the dataset's 96^2, 32+32 it is
  // 50^2, 118+118: p95 ~1%, max ~2.2% (docs/render.md). Lobes with alpha < 0.01 are
  // covered by the mirror test: the texel-sum reference is too coarse for them.
  CheckRmAgainstBruteForce(ConductorBrdf(Vec3(0.95, 0.64, 0.54), 0.4), "conductor r=0.4", 0.02, 0.02, 256);
}

TEST(Physics, RmLookupMatchesBruteForceGlossyConductor) {
  // alpha = 0.04 (lobe ~3 deg): resolution-limited; passes thanks to bicubic lookups.
  CheckRmAgainstBruteForce(ConductorBrdf(Vec3(0.95, 0.64, 0.54), 0.2), "conductor r=0.2", 0.02, 0.02, 256);
}

TEST(Physics, RmLookupMatchesBruteForceAtDatasetSettings) {
  // The dataset's default RM settings (96^2, 32+32, adaptive budget -> 32^2 grid, 288+288
  // samples for this rough lobe), not test-only sample counts.
  CheckRmAgainstBruteForce(ConductorBrdf(Vec3(0.95, 0.64, 0.54), 0.6), "conductor r=0.6 dataset settings", 0.02,
                           0.02, 32, 96);
}

TEST(Physics, RmLookupMatchesBruteForceDielectric) {
  DielectricOptions d;
  d.color = Vec3(0.6, 0.1, 0.1);
  d.roughness = 0.3;
  CheckRmAgainstBruteForce(DielectricBrdf(d), "dielectric r=0.3", 0.02, 0.02);
}

TEST(Physics, EnvironmentImportanceSamplingIsUnbiased) {
  ProceduralEnvOptions eo;
  eo.kind = ProceduralKind::kSky;
  eo.seed = 3;
  auto env = MakeProceduralEnvironmentMap(eo, RandomRotation(14));
  const double stops = env->DynamicRangeStops();
  EXPECT_GE(stops, 7.5);
  EXPECT_LE(stops, 26.0);
  Rng rng(15);
  Vec3 sum = Vec3::Zero();
  const int n = 200000;
  for (int i = 0; i < n; ++i) {
    double pdf;
    const Vec3 w = env->Sample(rng.Uniform(), rng.Uniform(), &pdf);
    ASSERT_NEAR(pdf, env->Pdf(w), 1e-6 * pdf + 1e-12);
    sum += env->Radiance(w) / pdf;
  }
  const Vec3 est = sum / n, ref = env->MeanRadiance() * 4 * kPi;
  std::printf("[ env-is ] %.1f stops, integral rel. error %.2e\n", stops, (est - ref).norm() / ref.norm());
  EXPECT_LT((est - ref).norm() / ref.norm(), 0.01);
}

TEST(Physics, ProceduralEnvironmentsSpanRequestedStops) {
  for (int kind = 0; kind < 4; ++kind)
    for (uint64_t seed = 0; seed < 3; ++seed) {
      ProceduralEnvOptions eo;
      eo.kind = ProceduralKind(kind);
      eo.seed = seed;
      const EnvironmentMap env(MakeProceduralEnvironment(eo));
      EXPECT_GE(env.DynamicRangeStops(), 7.5) << kind << " " << seed;
      EXPECT_LE(env.DynamicRangeStops(), 25.5) << kind << " " << seed;
    }
}

TEST(Physics, ConductorAlbedoAtMostOneAndComplexIorFresnel) {
  for (double r : {0.01, 0.2, 0.6}) {
    const ConductorBrdf c(Vec3::Ones(), r);
    for (double t : {0.0, 45.0, 80.0}) {
      const Vec3 wo(std::sin(DegToRad(t)), 0, std::cos(DegToRad(t)));
      const Vec3 a = DirectionalAlbedo(c, wo, 20000, 3);
      EXPECT_LE(a.maxCoeff(), 1.01) << r << " " << t;
      if (r <= 0.2 && t <= 45.0) {
        EXPECT_GT(a.minCoeff(), 0.9) << r << " " << t;
      }
    }
  }
  // Gold-like complex IOR at normal incidence: F = ((n-1)^2 + k^2) / ((n+1)^2 + k^2).
  const Vec3 eta(0.18, 0.42, 1.37), k(3.42, 2.35, 1.77);
  const Vec3 f = FresnelConductor(1.0, eta, k);
  for (int i = 0; i < 3; ++i)
    EXPECT_NEAR(f[i], (std::pow(eta[i] - 1, 2) + k[i] * k[i]) / (std::pow(eta[i] + 1, 2) + k[i] * k[i]), 1e-9);
  EXPECT_NEAR(FresnelDielectric(1.0, 1.5), 0.04, 1e-9);
  EXPECT_NEAR(FresnelConductor(0.0, eta, k).minCoeff(), 1.0, 1e-9);
}

}  // namespace
}  // namespace reflpose
