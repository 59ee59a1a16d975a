#include "reflpose/render/reflectance_map.h"

#include <tbb/blocked_range.h>
#include <tbb/parallel_for.h>

#include <cmath>
#include <sstream>
#include <stdexcept>

#include "reflpose/core/reflection.h"
#include "reflpose/core/rotation.h"
#include "reflpose/render/sampling.h"

namespace reflpose {

void ReflectanceMapOptions::Check() const {
  if (resolution < 8 || resolution > 4096)
    throw std::runtime_error("reflectance-map resolution must be in [8, 4096], got " + std::to_string(resolution));
  if (brdf_samples < 0 || env_samples < 0 || brdf_samples + env_samples == 0)
    throw std::runtime_error("reflectance-map sample counts must be >= 0 and not both 0");
  if (min_resolution < 8 || !(texels_per_alpha > 0) || !(max_sample_factor >= 1))
    throw std::runtime_error("reflectance-map adaptive settings: min_resolution >= 8, texels_per_alpha > 0, "
                             "max_sample_factor >= 1");
}

ReflectanceMapOptions EffectiveRmOptions(const Brdf& brdf, const ReflectanceMapOptions& o) {
  ReflectanceMapOptions e = o;
  const double a = brdf.HasGlossy() ? brdf.LobeAlpha() : 0.0;
  if (!o.adaptive || !(a > 0)) return e;
  const int s = std::min(o.resolution, std::max(std::min(o.min_resolution, o.resolution),
                                                int(std::ceil(o.texels_per_alpha / a))));
  if (s >= o.resolution) return e;
  const double factor = std::min(o.max_sample_factor, double(o.resolution) * o.resolution / (double(s) * s));
  e.resolution = s;
  e.brdf_samples = int(std::lround(o.brdf_samples * factor));
  e.env_samples = int(std::lround(o.env_samples * factor));
  return e;
}

namespace {

// Fractional part of x in [0, 2) (Cranley-Patterson rotation; cheaper than std::fmod).
inline double Wrap1(double x) { return x >= 1.0 ? x - 1.0 : x; }

// Glossy part of eq. (6) at camera-frame normal n, by MIS over the BRDF lobe and the
// environment (power heuristic); u-patterns: Hammersley with a per-texel random shift.
Vec3 IntegrateGlossy(const EnvironmentMap& env, const Brdf& brdf, const Mat3& R, const Vec3& n, int nb, int ne,
                     Rng& rng) {
  const Frame frame(n);
  const Vec3 wo = frame.ToLocal(OmegaO());
  if (wo.z() <= 1e-6) return Vec3::Zero();
  const Mat3 Rt = R.transpose();
  if (brdf.SharpGlossy() && nb > 0) {
    // Lobe sampling only (see Brdf::SharpGlossy). The lobe (< ~1 deg) is narrower than an
    // RM texel, so its integrand varies little: a quarter of the samples (>= 8) suffices.
    ne = 0;
    nb = std::min(nb, std::max(8, nb / 4));
  }
  Vec3 sum = Vec3::Zero();
  const double sx = rng.Uniform(), sy = rng.Uniform(), sz = rng.Uniform();
  for (int i = 0; i < nb; ++i) {
    const Vec3 u(Wrap1((i + 0.5) / nb + sx), Wrap1(RadicalInverse2(i) + sy), Wrap1(RadicalInverse2(i * 7 + 3) + sz));
    Vec3 wi;
    double pb;
    if (!brdf.SampleGlossy(wo, u, &wi, &pb)) continue;
    const Vec3 w_world = Rt * frame.FromLocal(wi);
    double pe = 0.0;
    const Vec3 L = env.RadianceAndPdf(w_world, &pe);
    if (ne == 0) pe = 0.0;
    const double b2 = (nb * pb) * (nb * pb), e2 = (ne * pe) * (ne * pe);
    const double weight = b2 / (b2 + e2);
    sum += brdf.EvalGlossy(wi, wo).cwiseProduct(L) * (wi.z() * weight / (nb * pb));
  }
  const double tx = rng.Uniform(), ty = rng.Uniform();
  for (int i = 0; i < ne; ++i) {
    double pe;
    Vec3 L;
    const Vec3 w_world =
        env.Sample(Wrap1((i + 0.5) / ne + tx), Wrap1(RadicalInverse2(i) + ty), &pe, &L);
    if (pe <= 0.0) continue;
    const Vec3 wi = frame.ToLocal(R * w_world);
    if (wi.z() <= 0.0) continue;
    const double pb = nb > 0 ? brdf.PdfGlossy(wo, wi) : 0.0;
    const double b2 = (nb * pb) * (nb * pb), e2 = (ne * pe) * (ne * pe);
    const double weight = e2 / (b2 + e2);
    sum += brdf.EvalGlossy(wi, wo).cwiseProduct(L) * (wi.z() * weight / (ne * pe));
  }
  return sum;
}

Vec3 IntegrateAt(const EnvironmentMap& env, const Brdf& brdf, const Mat3& R, const Vec3& n, int nb, int ne,
                 Rng& rng) {
  const Frame frame(n);
  const Vec3 wo = frame.ToLocal(OmegaO());
  Vec3 e = Vec3::Zero();
  const Vec3 kd = brdf.DiffuseReflectance(wo);
  if (kd.squaredNorm() > 0.0) e += kd.cwiseProduct(env.Irradiance(R.transpose() * n)) / kPi;
  if (brdf.HasGlossy()) e += IntegrateGlossy(env, brdf, R, n, nb, ne, rng);
  return e;
}

}  // namespace

Vec3 ReflectanceMap::Integrate(const EnvironmentMap& env, const Brdf& brdf, const Mat3& R, const Vec3& n,
                               int brdf_samples, int env_samples, uint64_t seed) {
  Rng rng(seed);
  return IntegrateAt(env, brdf, R, n.normalized(), brdf_samples, env_samples, rng);
}

ReflectanceMap ReflectanceMap::Compute(const EnvironmentMap& env, const Brdf& brdf, const Mat3& R,
                                       const ReflectanceMapOptions& nominal) {
  nominal.Check();
  const ReflectanceMapOptions options = EffectiveRmOptions(brdf, nominal);
  if (!IsRotation(R, 1e-6)) throw std::runtime_error("camera rotation for the reflectance map is not a rotation");
  const int s = options.resolution;
  ReflectanceMap rm;
  rm.grid_ = Image(s, s, 3);
  rm.layout_ = options.grid_layout;
  const bool refl = options.grid_layout == RmLayout::kReflection;
  env.Irradiance(Vec3(0, 0, 1));  // build the irradiance table before going parallel
  // Integrate the disk and one ring of texels beyond the rim; further rings (read by
  // bicubic lookups near the rim) copy the computed texel nearest to their rim point.
  const double r_int = 1.0 + 2.0 / s, r_max = 1.0 + 7.0 / s;
  tbb::parallel_for(tbb::blocked_range<int>(0, s), [&](const tbb::blocked_range<int>& rows) {
    for (int i = rows.begin(); i < rows.end(); ++i) {
      Rng rng(MixSeed(options.seed, uint64_t(i)));
      for (int j = 0; j < s; ++j) {
        Vec2 ab = DiskOfPixel(i, j, s);
        const double r = ab.norm();
        if (r > r_int) continue;
        if (r > 0.9999) ab *= 0.9999 / r;  // beyond the rim: the rim's value
        const Vec3 n = refl ? ReflectInverse(ReflectionFromDisk(ab.x(), ab.y())) : NormalFromDisk(ab.x(), ab.y());
        const Vec3 e = IntegrateAt(env, brdf, R, n, options.brdf_samples, options.env_samples, rng);
        for (int k = 0; k < 3; ++k) rm.grid_.at(j, i, k) = float(e[k]);
      }
    }
  });
  for (int i = 0; i < s; ++i)
    for (int j = 0; j < s; ++j) {
      const Vec2 ab = DiskOfPixel(i, j, s);
      const double r = ab.norm();
      if (r <= r_int || r > r_max) continue;
      // Nearest texel centre to the rim point ab / r: within sqrt(2) / s of it, so computed.
      const Vec2 xy = PixelOfDisk(ab / r, s);
      const int jj = std::clamp(int(std::lround(xy.x())), 0, s - 1), ii = std::clamp(int(std::lround(xy.y())), 0, s - 1);
      for (int k = 0; k < 3; ++k) rm.grid_.at(j, i, k) = rm.grid_.at(jj, ii, k);
    }
  return rm;
}

Vec3 ReflectanceMap::Lookup(const Vec3& n_in) const {
  const int s = grid_.width;
  const double len = n_in.norm();
  if (!(len > 0)) return Vec3::Zero();
  double a = n_in.x() / len, b = n_in.y() / len;
  const double r = std::sqrt(a * a + b * b);  // |a|, |b| <= 1: no overflow, cheaper than hypot
  if (r > 1.0 || n_in.z() > 0) {  // back-facing: clamp to the rim
    a /= std::max(r, 1e-12);
    b /= std::max(r, 1e-12);
  }
  if (layout_ == RmLayout::kReflection) {
    // Normal at angle alpha from omega_o -> radius 2 alpha / pi, same azimuth.
    const double rr = std::sqrt(a * a + b * b);
    const double alpha = std::atan2(rr, std::max(0.0, -n_in.z() / len));
    const double scale = rr > 1e-12 ? (2.0 * alpha / kPi) / rr : 2.0 / kPi;
    a *= scale;
    b *= scale;
  }
  const double x = (a + 1.0) * 0.5 * s - 0.5, y = (b + 1.0) * 0.5 * s - 0.5;
  const int x0 = std::clamp(int(std::floor(x)), 0, s - 2), y0 = std::clamp(int(std::floor(y)), 0, s - 2);
  const double fx = std::clamp(x - x0, 0.0, 1.0), fy = std::clamp(y - y0, 0.0, 1.0);
  // Catmull-Rom weights (interpolating, third order: the grid can be coarse for smooth
  // maps); indices clamped at the grid border.
  auto weights = [](double t, double w[4]) {
    const double t2 = t * t, t3 = t2 * t;
    w[0] = 0.5 * (-t3 + 2 * t2 - t);
    w[1] = 0.5 * (3 * t3 - 5 * t2 + 2);
    w[2] = 0.5 * (-3 * t3 + 4 * t2 + t);
    w[3] = 0.5 * (t3 - t2);
  };
  double wx[4], wy[4];
  weights(fx, wx);
  weights(fy, wy);
  double acc[3] = {0, 0, 0};
  for (int m = 0; m < 4; ++m) {
    const int yy = std::clamp(y0 - 1 + m, 0, s - 1);
    const float* row = &grid_.data[size_t(yy) * s * 3];
    double racc[3] = {0, 0, 0};
    for (int l = 0; l < 4; ++l) {
      const float* p = row + size_t(std::clamp(x0 - 1 + l, 0, s - 1)) * 3;
      for (int k = 0; k < 3; ++k) racc[k] += wx[l] * p[k];
    }
    for (int k = 0; k < 3; ++k) acc[k] += wy[m] * racc[k];
  }
  return Vec3(std::max(0.0, acc[0]), std::max(0.0, acc[1]), std::max(0.0, acc[2]));
}

Image ReflectanceMap::ToImage(RmLayout layout, int size) const {
  Image img(size, size, 3);
  for (int i = 0; i < size; ++i) {
    for (int j = 0; j < size; ++j) {
      const Vec2 ab = DiskOfPixel(i, j, size);
      const double r = ab.norm();
      if (r > 1.0) continue;
      Vec3 n;
      if (layout == RmLayout::kNormal) {
        n = NormalFromDisk(ab.x(), ab.y());
      } else {
        const Vec2 abc = r > 1.0 - 1e-6 ? Vec2(ab * (1.0 - 1e-6) / r) : ab;
        n = ReflectInverse(ReflectionFromDisk(abc.x(), abc.y()));
      }
      const Vec3 e = Lookup(n);
      for (int k = 0; k < 3; ++k) img.at(j, i, k) = float(e[k]);
    }
  }
  return img;
}

std::shared_ptr<const ReflectanceMap> ReflectanceMapCache::Get(const EnvironmentMap& env, const Brdf& brdf,
                                                               const Mat3& R, const ReflectanceMapOptions& o) {
  std::ostringstream key;
  key.precision(12);
  key << env.name() << "|" << env.data().get() << "|" << env.env_from_world().reshaped().transpose() << "|"
      << brdf.Key() << "|" << R.reshaped().transpose() << "|" << o.resolution << "," << o.brdf_samples << ","
      << o.env_samples << "," << o.seed << "," << int(o.grid_layout) << "," << o.adaptive << ","
      << o.min_resolution << "," << o.texels_per_alpha << "," << o.max_sample_factor;
  const std::string k = key.str();
  {
    std::lock_guard<std::mutex> lock(mutex_);
    auto it = index_.find(k);
    if (it != index_.end()) {
      lru_.splice(lru_.begin(), lru_, it->second);
      ++hits_;
      return it->second->second;
    }
    ++misses_;
  }
  auto rm = std::make_shared<const ReflectanceMap>(ReflectanceMap::Compute(env, brdf, R, o));
  std::lock_guard<std::mutex> lock(mutex_);
  if (index_.count(k)) return index_[k]->second;
  lru_.emplace_front(k, rm);
  index_[k] = lru_.begin();
  while (lru_.size() > capacity_) {
    index_.erase(lru_.back().first);
    lru_.pop_back();
  }
  return rm;
}

}  // namespace reflpose
