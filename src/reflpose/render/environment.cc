#include "reflpose/render/environment.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include <tbb/parallel_for.h>

#include "reflpose/core/rotation.h"

namespace reflpose {

Vec2 DirectionToEquirect(const Vec3& d) {
  double s = 0.5 - std::atan2(d.y(), d.x()) / (2.0 * kPi);
  if (s >= 1.0) s -= 1.0;
  if (s < 0.0) s += 1.0;
  const double e = std::atan2(d.z(), std::hypot(d.x(), d.y()));
  return Vec2(s, std::clamp(0.5 - e / kPi, 0.0, 1.0));
}

Vec3 EquirectToDirection(double s, double t) {
  const double phi = (0.5 - s) * 2.0 * kPi, e = (0.5 - t) * kPi;
  return Vec3(std::cos(e) * std::cos(phi), std::cos(e) * std::sin(phi), std::sin(e));
}

namespace {

// Bilinear lookup in an equirect RGB image at unit-square coords (wrap in s, clamp in t).
Vec3 BilinearEquirect(const Image& img, double s, double t) {
  const int w = img.width, h = img.height;
  const double x = s * w - 0.5, y = t * h - 0.5;
  const int x0 = int(std::floor(x)), y0 = int(std::floor(y));
  const double fx = x - x0, fy = y - y0;
  auto texel = [&](int xi, int yi) {
    xi = ((xi % w) + w) % w;
    yi = std::clamp(yi, 0, h - 1);
    const float* p = &img.data[(size_t(yi) * w + xi) * 3];
    return Vec3(p[0], p[1], p[2]);
  };
  return (1 - fy) * ((1 - fx) * texel(x0, y0) + fx * texel(x0 + 1, y0)) +
         fy * ((1 - fx) * texel(x0, y0 + 1) + fx * texel(x0 + 1, y0 + 1));
}

// Exact solid angle of an equirect row y of an h-row map, per texel of a w-column map.
double TexelSolidAngle(int y, int w, int h) {
  const double e0 = (0.5 - double(y) / h) * kPi, e1 = (0.5 - double(y + 1) / h) * kPi;
  return (2.0 * kPi / w) * (std::sin(e0) - std::sin(e1));
}

}  // namespace

EnvironmentMap::EnvironmentMap(Image image, const Mat3& env_from_world, std::string name)
    : image_(std::move(image)), env_from_world_(env_from_world), name_(std::move(name)) {
  if (image_.empty() || image_.width < 2 || image_.height < 2 || image_.channels != 3) {
    throw std::runtime_error("environment map '" + name_ + "' must be a non-empty RGB image (W, H >= 2)");
  }
  if (!IsRotation(env_from_world_, 1e-5)) {
    throw std::runtime_error("environment rotation of '" + name_ +
                             "' is not a rotation matrix (orthonormal, det +1)");
  }
  double mean = 0.0;
  for (float& v : image_.data) {
    if (!std::isfinite(v)) throw std::runtime_error("environment map '" + name_ + "' has non-finite values");
    if (v < 0.0f) v = 0.0f;  // negative radiance from lossy encoders
    mean += v;
  }
  mean /= image_.data.size();
  const int w = image_.width, h = image_.height;
  // Sampling weight per texel: the maximum luminance over its 3x3 neighbourhood (the
  // texels a bilinear lookup inside it can blend), so that Radiance / Pdf stays bounded
  // next to a tiny bright source; a small floor keeps every direction reachable.
  std::vector<double> lum(size_t(w) * h), f(size_t(w) * h);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) lum[size_t(y) * w + x] = Luminance(Texel(x, y));
  for (int y = 0; y < h; ++y) {
    const double sin_theta = std::sin(kPi * (y + 0.5) / h);
    for (int x = 0; x < w; ++x) {
      double m = 0.0;
      for (int dy = -1; dy <= 1; ++dy)
        for (int dx = -1; dx <= 1; ++dx) {
          const int yy = std::clamp(y + dy, 0, h - 1), xx = ((x + dx) % w + w) % w;
          m = std::max(m, lum[size_t(yy) * w + xx]);
        }
      f[size_t(y) * w + x] = (m + 1e-3 * mean + 1e-12) * sin_theta;
    }
  }
  distribution_ = Distribution2D(f, w, h);
}

Vec3 EnvironmentMap::Texel(int x, int y) const {
  const float* p = &image_.data[(size_t(y) * image_.width + x) * 3];
  return Vec3(p[0], p[1], p[2]);
}

Vec3 EnvironmentMap::Radiance(const Vec3& w_world) const {
  const Vec2 st = DirectionToEquirect(env_from_world_ * w_world);
  return BilinearEquirect(image_, st.x(), st.y());
}

Vec3 EnvironmentMap::Sample(double u0, double u1, double* pdf) const {
  double pdf_st;
  const Vec2 st = distribution_.Sample(u0, u1, &pdf_st);
  const double sin_theta = std::sin(kPi * st.y());
  *pdf = sin_theta > 1e-12 ? pdf_st / (2.0 * kPi * kPi * sin_theta) : 0.0;
  return env_from_world_.transpose() * EquirectToDirection(st.x(), st.y());
}

double EnvironmentMap::Pdf(const Vec3& w_world) const {
  const Vec2 st = DirectionToEquirect(env_from_world_ * w_world);
  const double sin_theta = std::sin(kPi * st.y());
  if (sin_theta <= 1e-12) return 0.0;
  return distribution_.Pdf(st.x(), st.y()) / (2.0 * kPi * kPi * sin_theta);
}

void EnvironmentMap::BuildIrradiance() const {
  // Box-filter into blocks of at most 128x64 (solid-angle weighted), each block a point
  // light at its power-weighted centroid direction (exact for one bright texel), then
  // brute-force cosine convolution onto a 128x64 equirect grid of world normals.
  const int W = image_.width, H = image_.height;
  const int lw = std::min(128, W), lh = std::min(64, H), iw = 128, ih = 64;
  std::vector<Vec3> power(size_t(lw) * lh, Vec3::Zero()), centroid(size_t(lw) * lh, Vec3::Zero());
  for (int y = 0; y < H; ++y) {
    const double dw = TexelSolidAngle(y, W, H);
    const int ly = std::min(lh - 1, y * lh / H);
    for (int x = 0; x < W; ++x) {
      const int lx = std::min(lw - 1, x * lw / W);
      const Vec3 L = Texel(x, y);
      const Vec3 d = env_from_world_.transpose() * EquirectToDirection((x + 0.5) / W, (y + 0.5) / H);
      power[size_t(ly) * lw + lx] += dw * L;
      centroid[size_t(ly) * lw + lx] += (dw * (Luminance(L) + 1e-30)) * d;
    }
  }
  std::vector<Vec3> dir, pw;
  for (size_t i = 0; i < power.size(); ++i) {
    if (power[i].maxCoeff() <= 0.0) continue;
    dir.push_back(centroid[i].normalized());
    pw.push_back(power[i]);
  }
  irradiance_ = Image(iw, ih, 3);
  tbb::parallel_for(0, ih, [&](int y) {
    for (int x = 0; x < iw; ++x) {
      const Vec3 n = EquirectToDirection((x + 0.5) / iw, (y + 0.5) / ih);  // world frame
      Vec3 e = Vec3::Zero();
      for (size_t i = 0; i < dir.size(); ++i) {
        const double c = n.dot(dir[i]);
        if (c > 0) e += c * pw[i];
      }
      for (int k = 0; k < 3; ++k) irradiance_.at(x, y, k) = float(e[k]);
    }
  });
}

Vec3 EnvironmentMap::Irradiance(const Vec3& n_world) const {
  std::call_once(irradiance_once_, [this] { BuildIrradiance(); });
  const Vec2 st = DirectionToEquirect(n_world);
  return BilinearEquirect(irradiance_, st.x(), st.y());
}

Vec3 EnvironmentMap::MeanRadiance() const {
  Vec3 sum = Vec3::Zero();
  for (int y = 0; y < image_.height; ++y) {
    const double dw = TexelSolidAngle(y, image_.width, image_.height);
    for (int x = 0; x < image_.width; ++x) sum += dw * Texel(x, y);
  }
  return sum / (4.0 * kPi);
}

double EnvironmentMap::DynamicRangeStops() const {
  std::vector<double> lum;
  lum.reserve(size_t(image_.width) * image_.height);
  for (int y = 0; y < image_.height; ++y)
    for (int x = 0; x < image_.width; ++x) {
      const double l = Luminance(Texel(x, y));
      if (l > 0) lum.push_back(l);
    }
  if (lum.empty()) return 0.0;
  std::sort(lum.begin(), lum.end());
  const double lo = lum[lum.size() / 100];
  return std::log2(lum.back() / lo);
}

Image EnvironmentMap::ToWorldEquirect(int w, int h) const {
  Image out(w, h, 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const Vec3 c = Radiance(EquirectToDirection((x + 0.5) / w, (y + 0.5) / h));
      for (int k = 0; k < 3; ++k) out.at(x, y, k) = float(c[k]);
    }
  return out;
}

std::shared_ptr<EnvironmentMap> LoadEnvironmentMap(const std::string& path, const Mat3& env_from_world) {
  Image img = ReadImageLinear(path);
  if (img.channels == 4) {  // drop alpha
    Image rgb(img.width, img.height, 3);
    for (size_t i = 0; i < size_t(img.width) * img.height; ++i)
      for (int k = 0; k < 3; ++k) rgb.data[i * 3 + k] = img.data[i * 4 + k];
    img = std::move(rgb);
  }
  return std::make_shared<EnvironmentMap>(std::move(img), env_from_world, path);
}

}  // namespace reflpose
