#include "reflpose/render/renderer.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

#include "reflpose/core/reflection.h"
#include "reflpose/core/rotation.h"
#include "reflpose/render/sampling.h"

namespace reflpose {
namespace {

constexpr double kRayStartZ = -8.0;  // camera-frame depth where primary rays start [world units]

// Camera-frame shading normal, forced to face the camera (interpolated normals can turn
// slightly away at silhouettes): n_z <= -0.01.
Vec3 FacingNormal(const Vec3& n_cam) {
  if (n_cam.z() <= -0.01) return n_cam;
  Vec3 n = n_cam;
  const double xy = std::hypot(n.x(), n.y());
  const double z = -0.01, s = xy > 0 ? std::sqrt(1.0 - z * z) / xy : 0.0;
  return Vec3(n.x() * s, n.y() * s, z);
}

// Eq. (6) at one surface point with visibility (shadow rays): MIS over cosine (diffuse
// part), the glossy lobe and the environment; one-sample-per-strategy estimator.
Vec3 ShadeWithOcclusion(const RayCaster& caster, const EnvironmentMap& env, const Brdf& brdf, const Vec3& p,
                        const Vec3& n_world, const Vec3& ng_world, const Vec3& wo_world, int n, Rng& rng) {
  const Frame frame(n_world);
  const Vec3 wo = frame.ToLocal(wo_world);
  if (wo.z() <= 0) return Vec3::Zero();
  const bool diffuse = brdf.DiffuseReflectance(wo).squaredNorm() > 0, glossy = brdf.HasGlossy();
  const Vec3 origin = p + 1e-4 * (ng_world.dot(wo_world) > 0 ? ng_world : Vec3(-ng_world));
  auto pdf_all = [&](const Vec3& wi_local, const Vec3& wi_world, double* pc, double* pb, double* pe) {
    *pc = diffuse ? std::max(0.0, wi_local.z()) / kPi : 0.0;
    *pb = glossy ? brdf.PdfGlossy(wo, wi_local) : 0.0;
    *pe = env.Pdf(wi_world);
  };
  Vec3 sum = Vec3::Zero();
  for (int s = 0; s < 3; ++s) {
    if ((s == 0 && !diffuse) || (s == 1 && !glossy)) continue;
    for (int i = 0; i < n; ++i) {
      Vec3 wi_local, wi_world;
      if (s == 0) {
        wi_local = SampleCosineHemisphere(rng.Uniform(), rng.Uniform());
        wi_world = frame.FromLocal(wi_local);
      } else if (s == 1) {
        double pdf;
        if (!brdf.SampleGlossy(wo, Vec3(rng.Uniform(), rng.Uniform(), rng.Uniform()), &wi_local, &pdf)) continue;
        wi_world = frame.FromLocal(wi_local);
      } else {
        double pdf;
        wi_world = env.Sample(rng.Uniform(), rng.Uniform(), &pdf);
        wi_local = frame.ToLocal(wi_world);
      }
      if (wi_local.z() <= 0) continue;
      double pc, pb, pe;
      pdf_all(wi_local, wi_world, &pc, &pb, &pe);
      const double mine = s == 0 ? pc : s == 1 ? pb : pe;
      const double denom = pc * pc + pb * pb + pe * pe;  // power heuristic, equal counts
      if (mine <= 0 || denom <= 0) continue;
      if (caster.Occluded(origin, wi_world, 0.0, 1e30)) continue;
      sum += brdf.Eval(wi_local, wo).cwiseProduct(env.Radiance(wi_world)) * (wi_local.z() * mine / denom / n);
    }
  }
  return sum;
}

// One-bounce interreflection correction of an RM-shaded sample (docs/render.md): the RM's
// glossy part integrates the environment over the whole lobe; for lobe directions whose
// secondary ray hits the object, replace L_env(w_i) by the hit point's radiance,
// approximated by the camera's RM at the hit normal, E_k(n_q) (its radiance toward the
// camera rather than toward p: exact for Lambertian surfaces, approximate for glossy).
// Estimator: (1/K) sum_i f_g(w_i, w_o) cos / pdf (L_hit - L_env(w_i)) over K lobe
// samples; 0 where no secondary ray hits, so such pixels keep the RM value exactly.
Vec3 InterreflectionCorrection(const RayCaster& caster, const EnvironmentMap& env, const Brdf& brdf,
                               const ReflectanceMap& rm, const Mat3& R, const Vec3& p, const Vec3& n_world,
                               const Vec3& ng_world, const Vec3& wo_world, int k, Rng& rng) {
  const Frame frame(n_world);
  const Vec3 wo = frame.ToLocal(wo_world);
  if (wo.z() <= 0) return Vec3::Zero();
  const Vec3 ng_out = ng_world.dot(wo_world) > 0 ? ng_world : Vec3(-ng_world);  // facing the viewer
  const Vec3 origin = p + 1e-4 * ng_out;
  Vec3 sum = Vec3::Zero();
  const double s0 = rng.Uniform(), s1 = rng.Uniform(), s2 = rng.Uniform();
  for (int i = 0; i < k; ++i) {
    const Vec3 u(std::fmod((i + s0) / k, 1.0), std::fmod(RadicalInverse2(i) + s1, 1.0),
                 std::fmod(RadicalInverse2(i * 7 + 3) + s2, 1.0));
    Vec3 wi;
    double pdf;
    if (!brdf.SampleGlossy(wo, u, &wi, &pdf) || wi.z() <= 0 || pdf <= 0) continue;
    const Vec3 wi_world = frame.FromLocal(wi);
    // Below the facet (shading and geometric normals differ): an artefact of smooth
    // normals, not a view of the object; keep the RM's value for it.
    if (wi_world.dot(ng_out) <= 0) continue;
    const Hit h = caster.Intersect(origin, wi_world);
    if (h.prim < 0) continue;
    const Vec3 ngq = caster.GeometricNormal(h);
    const Vec3 nq = ngq.dot(wi_world) > 0 ? Vec3(-caster.Normal(h)) : caster.Normal(h);  // two-sided
    const Vec3 l_hit = rm.Lookup(FacingNormal(R * nq));
    sum += brdf.EvalGlossy(wi, wo).cwiseProduct(l_hit - env.Radiance(wi_world)) * (wi.z() / (pdf * k));
  }
  return sum;
}

}  // namespace

void RenderOptions::Check() const {
  if (supersampling < 1 || supersampling > 16) throw std::runtime_error("supersampling must be in [1, 16]");
  rm.Check();
  if (occlusion_samples < 1) throw std::runtime_error("occlusion_samples must be >= 1");
  if (interreflection_samples < 1) throw std::runtime_error("interreflection_samples must be >= 1");
  if (interreflection && shading != ShadingMode::kReflectanceMap)
    throw std::runtime_error("interreflection needs shading \"rm\"");
  if (noise_sigma < 0) throw std::runtime_error("noise_sigma must be >= 0");
  if (max_pixel_corrs < 0 || reflection_corr_grid < 0) throw std::runtime_error("correspondence counts must be >= 0");
}

void Scene::Check() const {
  if (!mesh || !env || !brdf) throw std::runtime_error("scene needs a shape, an environment and a material");
  camera1.Check();
  camera2.Check();
  options.Check();
  if (camera1.width != camera2.width || camera1.height != camera2.height)
    throw std::runtime_error("both views must share one resolution");
}

ViewImages RenderView(const RayCaster& caster, const OrthoCamera& cam, const EnvironmentMap& env, const Brdf& brdf,
                      const RenderOptions& options, std::shared_ptr<const ReflectanceMap> rm, uint64_t seed) {
  cam.Check();
  const int w = cam.width, h = cam.height, ns = options.supersampling;
  ViewImages out;
  out.radiance = Image(w, h, 3);
  out.normal = Image(w, h, 3);
  out.depth = Image(w, h, 1);
  out.coverage = Image(w, h, 1);
  out.rm = rm;
  const Mat3& R = cam.cam_from_world;
  const Vec3 wo_world = R.transpose() * OmegaO();
  const bool occl = options.shading == ShadingMode::kOcclusion;
  const bool inter = !occl && options.interreflection && brdf.HasGlossy();
  if (!occl && !rm) throw std::runtime_error("RenderView needs a reflectance map");
  tbb::parallel_for(tbb::blocked_range<int>(0, h), [&](const tbb::blocked_range<int>& rows) {
    for (int y = rows.begin(); y < rows.end(); ++y) {
      Rng rng(MixSeed(seed, uint64_t(y)));
      for (int x = 0; x < w; ++x) {
        Vec3 rad = Vec3::Zero(), nsum = Vec3::Zero();
        double zsum = 0.0;
        int hits = 0;
        for (int sy = 0; sy < ns; ++sy)
          for (int sx = 0; sx < ns; ++sx) {
            Vec3 o, d;
            cam.Ray(x + (sx + 0.5) / ns, y + (sy + 0.5) / ns, kRayStartZ, &o, &d);
            const Hit hit = caster.Intersect(o, d);
            if (hit.prim < 0) continue;
            // Two-sided: a back face (open meshes, e.g. a car body's inside) shades with the
            // flipped normal, as Cycles does.
            const Vec3 ng = caster.GeometricNormal(hit);
            const Vec3 n_world = ng.dot(d) > 0 ? Vec3(-caster.Normal(hit)) : caster.Normal(hit);
            const Vec3 n_cam = FacingNormal(R * n_world);
            if (occl) {
              rad += ShadeWithOcclusion(caster, env, brdf, caster.Position(hit), R.transpose() * n_cam, ng, wo_world,
                                      options.occlusion_samples, rng);
            } else {
              Vec3 e = rm->Lookup(n_cam);
              if (inter) {
                e += InterreflectionCorrection(caster, env, brdf, *rm, R, caster.Position(hit), R.transpose() * n_cam,
                                               ng, wo_world, options.interreflection_samples, rng);
                e = e.cwiseMax(0.0);  // the correction is an estimate: keep radiance >= 0
              }
              rad += e;
            }
            nsum += n_cam;
            zsum += kRayStartZ + hit.t;
            ++hits;
          }
        if (hits == 0) continue;
        const double inv = 1.0 / (ns * ns);
        for (int k = 0; k < 3; ++k) out.radiance.at(x, y, k) = float(rad[k] * inv);
        const Vec3 n = nsum.normalized();
        for (int k = 0; k < 3; ++k) out.normal.at(x, y, k) = float(n[k]);
        out.depth.at(x, y) = float(zsum / hits);
        out.coverage.at(x, y) = float(hits * inv);
      }
    }
  });
  return out;
}

namespace {

// Visible-in-both test from camera a's pixel centre (x + 0.5, y + 0.5) to camera b: the
// surface point X, its exact projection in b, and the (two-sided) world normal.
bool CorrespondAt(const RayCaster& caster, const OrthoCamera& ca, const OrthoCamera& cb, int x, int y, Vec3* X,
                  Vec2* uv_b, Vec3* n_world) {
  const double tol = 1e-5;  // depth consistency: same surface point within this [world units]
  Vec3 o, d;
  ca.Ray(x + 0.5, y + 0.5, kRayStartZ, &o, &d);
  const Hit ha = caster.Intersect(o, d);
  if (ha.prim < 0) return false;
  *X = caster.Position(ha);
  // Two-sided as in RenderView; the side seen in view a must be the side seen in view b.
  *n_world = caster.GeometricNormal(ha).dot(d) > 0 ? Vec3(-caster.Normal(ha)) : caster.Normal(ha);
  const Vec3 na = ca.cam_from_world * *n_world, nb = cb.cam_from_world * *n_world;
  if (na.z() > -1e-3 || nb.z() > -1e-3) return false;  // visible (front-facing) in both
  const Vec3 pb = cb.Project(*X);
  if (pb.x() < 0 || pb.y() < 0 || pb.x() >= cb.width || pb.y() >= cb.height) return false;
  Vec3 ob, db;
  cb.Ray(pb.x(), pb.y(), kRayStartZ, &ob, &db);
  const Hit hb = caster.Intersect(ob, db);
  if (hb.prim < 0 || (caster.Position(hb) - *X).norm() > tol) return false;  // occluded in view b
  *uv_b = pb.head<2>();
  return true;
}

}  // namespace

GroundTruthCorrespondences ComputeCorrespondences(const RayCaster& caster, const OrthoCamera& c1,
                                                  const OrthoCamera& c2, const RenderOptions& options) {
  const Mat3 R21 = c1.cam_from_world * c2.cam_from_world.transpose();
  const int w = c1.width, h = c1.height;
  std::vector<std::vector<std::pair<PixelNormalCorr, Vec3>>> rows(h);
  Image dense12(w, h, 3), dense21(c2.width, c2.height, 3);
  tbb::parallel_for(0, h, [&](int y) {
    for (int x = 0; x < w; ++x) {
      Vec3 X, nw;
      Vec2 uv2;
      if (!CorrespondAt(caster, c1, c2, x, y, &X, &uv2, &nw)) continue;
      PixelNormalCorr c;
      c.uv1 = Vec2(x + 0.5, y + 0.5);
      c.uv2 = uv2;
      c.n1 = c1.cam_from_world * nw;
      c.n2 = R21.transpose() * c.n1;  // = R2 nw up to rounding; exact n1 = R21 n2 by construction
      rows[y].emplace_back(c, X);
      dense12.at(x, y, 0) = float(uv2.x());
      dense12.at(x, y, 1) = float(uv2.y());
      dense12.at(x, y, 2) = 1.0f;
    }
  });
  tbb::parallel_for(0, c2.height, [&](int y) {
    for (int x = 0; x < c2.width; ++x) {
      Vec3 X, nw;
      Vec2 uv1;
      if (!CorrespondAt(caster, c2, c1, x, y, &X, &uv1, &nw)) continue;
      dense21.at(x, y, 0) = float(uv1.x());
      dense21.at(x, y, 1) = float(uv1.y());
      dense21.at(x, y, 2) = 1.0f;
    }
  });
  GroundTruthCorrespondences out;
  out.dense12 = std::move(dense12);
  out.dense21 = std::move(dense21);
  for (auto& r : rows)
    for (auto& [c, X] : r) {
      out.pixel_normal.push_back(c);
      out.points_world.push_back(X);
    }
  if (int(out.pixel_normal.size()) > options.max_pixel_corrs) {  // seeded subset, kept in scan order
    std::vector<int> idx(out.pixel_normal.size());
    std::iota(idx.begin(), idx.end(), 0);
    Rng rng(options.seed, 5);
    for (int i = int(idx.size()) - 1; i > 0; --i) std::swap(idx[i], idx[rng.UniformInt(i + 1)]);
    idx.resize(options.max_pixel_corrs);
    std::sort(idx.begin(), idx.end());
    GroundTruthCorrespondences sub;
    for (int i : idx) {
      sub.pixel_normal.push_back(out.pixel_normal[i]);
      sub.points_world.push_back(out.points_world[i]);
    }
    out.pixel_normal = std::move(sub.pixel_normal);
    out.points_world = std::move(sub.points_world);
  }
  const int g = options.reflection_corr_grid;
  for (int i = 0; i < g; ++i)
    for (int j = 0; j < g; ++j) {
      const Vec2 ab = DiskOfPixel(i, j, g);
      if (ab.norm() >= 1.0) continue;
      const Vec3 n1 = NormalFromDisk(ab.x(), ab.y());
      const Vec3 n2 = ReflectInverse(Vec3(R21.transpose() * Reflect(n1)));
      if (n1.z() > -1e-3 || n2.z() > -1e-3) continue;
      out.reflection.push_back({n1, n2});
    }
  return out;
}

Image ReflectionLayoutCorrespondenceMap(const Mat3& R21, int size) {
  Image map(size, size, 3);
  for (int i = 0; i < size; ++i)
    for (int j = 0; j < size; ++j) {
      const Vec2 ab = DiskOfPixel(i, j, size);
      if (ab.norm() >= 1.0) continue;
      const Vec3 l2 = R21.transpose() * ReflectionFromDisk(ab.x(), ab.y());
      const Vec2 xy = PixelOfDisk(DiskFromReflection(l2), size);
      map.at(j, i, 0) = float(xy.x() + 0.5);
      map.at(j, i, 1) = float(xy.y() + 0.5);
      map.at(j, i, 2) = 1.0f;
    }
  return map;
}

void ApplySensor(Image* radiance, const Image& coverage, const RenderOptions& o, uint64_t seed) {
  const float gain = float(std::exp2(o.exposure_stops));
  for (float& v : radiance->data) v *= gain;
  if (o.noise_sigma <= 0) return;
  double mean = 0;
  int n = 0;
  for (int y = 0; y < radiance->height; ++y)
    for (int x = 0; x < radiance->width; ++x)
      if (coverage.at(x, y) > 0) {
        for (int k = 0; k < 3; ++k) mean += radiance->at(x, y, k);
        n += 3;
      }
  if (n == 0) return;
  const double sigma = o.noise_sigma * mean / n;
  Rng rng(seed, 9);
  for (float& v : radiance->data) v = float(std::max(0.0, v + sigma * rng.Normal()));
}

Image ToneMap(const Image& radiance, const Image& coverage, double white) {
  if (white <= 0) {
    std::vector<float> lum;
    for (int y = 0; y < radiance.height; ++y)
      for (int x = 0; x < radiance.width; ++x)
        if (coverage.at(x, y) > 0.5f)
          lum.push_back(std::max({radiance.at(x, y, 0), radiance.at(x, y, 1), radiance.at(x, y, 2)}));
    if (lum.empty()) {
      white = 1.0;
    } else {
      std::sort(lum.begin(), lum.end());
      white = std::max(1e-12f, lum[size_t(0.99 * (lum.size() - 1))]);
    }
  }
  Image out = radiance;
  for (float& v : out.data) v = std::clamp(float(v / white), 0.0f, 1.0f);
  return out;
}

PairRender RenderPair(const Scene& scene, ReflectanceMapCache* cache) {
  scene.Check();
  const RenderOptions& o = scene.options;
  RayCaster caster(*scene.mesh);
  auto rm_for = [&](const Mat3& R) -> std::shared_ptr<const ReflectanceMap> {
    if (cache) return cache->Get(*scene.env, *scene.brdf, R, o.rm);
    return std::make_shared<const ReflectanceMap>(ReflectanceMap::Compute(*scene.env, *scene.brdf, R, o.rm));
  };
  PairRender pr;
  pr.R1 = scene.camera1.cam_from_world;
  pr.R2 = scene.camera2.cam_from_world;
  pr.R21 = pr.R1 * pr.R2.transpose();
  pr.view1 = RenderView(caster, scene.camera1, *scene.env, *scene.brdf, o, rm_for(pr.R1), MixSeed(o.seed, 1));
  pr.view2 = RenderView(caster, scene.camera2, *scene.env, *scene.brdf, o, rm_for(pr.R2), MixSeed(o.seed, 2));
  ApplySensor(&pr.view1.radiance, pr.view1.coverage, o, MixSeed(o.seed, 3));
  ApplySensor(&pr.view2.radiance, pr.view2.coverage, o, MixSeed(o.seed, 4));
  pr.corrs = ComputeCorrespondences(caster, scene.camera1, scene.camera2, o);
  return pr;
}

}  // namespace reflpose
