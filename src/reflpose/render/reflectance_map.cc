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

Vec3 NormalFromDisk(double a, double b) {
  return Vec3(a, b, -std::sqrt(std::max(0.0, 1.0 - a * a - b * b)));
}

Vec3 ReflectionFromDisk(double a, double b) {
  const double r = std::hypot(a, b);
  if (r < 1e-12) return Vec3(0, 0, -1);
  const double s = std::sin(kPi * r) / r;
  return Vec3(s * a, s * b, -std::cos(kPi * r));
}

Vec2 DiskFromReflection(const Vec3& l) {
  const double r = std::acos(std::clamp(-l.z(), -1.0, 1.0)) / kPi;  // angle from omega_o / pi
  const double h = std::hypot(l.x(), l.y());
  if (h < 1e-15) return Vec2(r > 0.5 ? r : 0.0, 0.0);
  return Vec2(r * l.x() / h, r * l.y() / h);
}

void ReflectanceMapOptions::Check() const {
  if (resolution < 8 || resolution > 4096)
    throw std::runtime_error("reflectance-map resolution must be in [8, 4096], got " + std::to_string(resolution));
  if (brdf_samples < 0 || env_samples < 0 || brdf_samples + env_samples == 0)
    throw std::runtime_error("reflectance-map sample counts must be >= 0 and not both 0");
}

namespace {

// Glossy part of eq. (6) at camera-frame normal n, by MIS over the BRDF lobe and the
// environment (power heuristic); u-patterns: Hammersley with a per-texel random shift.
Vec3 IntegrateGlossy(const EnvironmentMap& env, const Brdf& brdf, const Mat3& R, const Vec3& n, int nb, int ne,
                     Rng& rng) {
  const Frame frame(n);
  const Vec3 wo = frame.ToLocal(OmegaO());
  if (wo.z() <= 1e-6) return Vec3::Zero();
  const Mat3 Rt = R.transpose();
  if (brdf.SharpGlossy() && nb > 0) ne = 0;  // lobe sampling only (see Brdf::SharpGlossy)
  Vec3 sum = Vec3::Zero();
  const double sx = rng.Uniform(), sy = rng.Uniform(), sz = rng.Uniform();
  for (int i = 0; i < nb; ++i) {
    const Vec3 u(std::fmod((i + 0.5) / nb + sx, 1.0), std::fmod(RadicalInverse2(i) + sy, 1.0),
                 std::fmod(RadicalInverse2(i * 7 + 3) + sz, 1.0));
    Vec3 wi;
    double pb;
    if (!brdf.SampleGlossy(wo, u, &wi, &pb)) continue;
    const Vec3 w_world = Rt * frame.FromLocal(wi);
    const double pe = ne > 0 ? env.Pdf(w_world) : 0.0;
    const double b2 = (nb * pb) * (nb * pb), e2 = (ne * pe) * (ne * pe);
    const double weight = b2 / (b2 + e2);
    sum += brdf.EvalGlossy(wi, wo).cwiseProduct(env.Radiance(w_world)) * (wi.z() * weight / (nb * pb));
  }
  const double tx = rng.Uniform(), ty = rng.Uniform();
  for (int i = 0; i < ne; ++i) {
    double pe;
    const Vec3 w_world =
        env.Sample(std::fmod((i + 0.5) / ne + tx, 1.0), std::fmod(RadicalInverse2(i) + ty, 1.0), &pe);
    if (pe <= 0.0) continue;
    const Vec3 wi = frame.ToLocal(R * w_world);
    if (wi.z() <= 0.0) continue;
    const double pb = nb > 0 ? brdf.PdfGlossy(wo, wi) : 0.0;
    const double b2 = (nb * pb) * (nb * pb), e2 = (ne * pe) * (ne * pe);
    const double weight = e2 / (b2 + e2);
    sum += brdf.EvalGlossy(wi, wo).cwiseProduct(env.Radiance(w_world)) * (wi.z() * weight / (ne * pe));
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
                                       const ReflectanceMapOptions& options) {
  options.Check();
  if (!IsRotation(R, 1e-6)) throw std::runtime_error("camera rotation for the reflectance map is not a rotation");
  const int s = options.resolution;
  ReflectanceMap rm;
  rm.grid_ = Image(s, s, 3);
  rm.layout_ = options.grid_layout;
  const bool refl = options.grid_layout == RmLayout::kReflection;
  env.Irradiance(Vec3(0, 0, 1));  // build the irradiance table before going parallel
  const double r_max = 1.0 + 3.0 / s;  // fill one ring of texels beyond the rim for bilinear
  tbb::parallel_for(tbb::blocked_range<int>(0, s), [&](const tbb::blocked_range<int>& rows) {
    for (int i = rows.begin(); i < rows.end(); ++i) {
      Rng rng(MixSeed(options.seed, uint64_t(i)));
      for (int j = 0; j < s; ++j) {
        Vec2 ab = DiskOfPixel(i, j, s);
        const double r = ab.norm();
        if (r > r_max) continue;
        if (r > 0.9999) ab *= 0.9999 / r;  // beyond the rim: the rim's value
        const Vec3 n = refl ? ReflectInverse(ReflectionFromDisk(ab.x(), ab.y())) : NormalFromDisk(ab.x(), ab.y());
        const Vec3 e = IntegrateAt(env, brdf, R, n, options.brdf_samples, options.env_samples, rng);
        for (int k = 0; k < 3; ++k) rm.grid_.at(j, i, k) = float(e[k]);
      }
    }
  });
  return rm;
}

Vec3 ReflectanceMap::Lookup(const Vec3& n_in) const {
  const int s = grid_.width;
  const double len = n_in.norm();
  if (!(len > 0)) return Vec3::Zero();
  double a = n_in.x() / len, b = n_in.y() / len;
  const double r = std::hypot(a, b);
  if (r > 1.0 || n_in.z() > 0) {  // back-facing: clamp to the rim
    a /= std::max(r, 1e-12);
    b /= std::max(r, 1e-12);
  }
  if (layout_ == RmLayout::kReflection) {
    // Normal at angle alpha from omega_o -> radius 2 alpha / pi, same azimuth.
    const double rr = std::hypot(a, b);
    const double alpha = std::atan2(rr, std::max(0.0, -n_in.z() / len));
    const double scale = rr > 1e-12 ? (2.0 * alpha / kPi) / rr : 2.0 / kPi;
    a *= scale;
    b *= scale;
  }
  const double x = (a + 1.0) * 0.5 * s - 0.5, y = (b + 1.0) * 0.5 * s - 0.5;
  const int x0 = std::clamp(int(std::floor(x)), 0, s - 2), y0 = std::clamp(int(std::floor(y)), 0, s - 2);
  const double fx = std::clamp(x - x0, 0.0, 1.0), fy = std::clamp(y - y0, 0.0, 1.0);
  const float* p00 = &grid_.data[(size_t(y0) * s + x0) * 3];
  const float* p10 = p00 + 3;
  const float* p01 = p00 + size_t(s) * 3;
  const float* p11 = p01 + 3;
  Vec3 out;
  for (int k = 0; k < 3; ++k)
    out[k] = (1 - fy) * ((1 - fx) * p00[k] + fx * p10[k]) + fy * ((1 - fx) * p01[k] + fx * p11[k]);
  return out;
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
  key << env.name() << "|" << &env.image() << "|" << env.env_from_world().reshaped().transpose() << "|"
      << brdf.Key() << "|" << R.reshaped().transpose() << "|" << o.resolution << "," << o.brdf_samples << ","
      << o.env_samples << "," << o.seed;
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
