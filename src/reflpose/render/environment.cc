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
  // Row: 0.5 - elevation / pi = polar angle / pi (one acos is cheaper than
  // atan2(z, hypot(x, y)) in the sampling loops).
  const double z = d.z() / std::sqrt(d.squaredNorm());
  return Vec2(s, std::clamp(std::acos(std::clamp(z, -1.0, 1.0)) / kPi, 0.0, 1.0));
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

EnvironmentData::EnvironmentData(Image image, std::string name) : image_(std::move(image)), name_(std::move(name)) {
  if (image_.empty() || image_.width < 2 || image_.height < 2 || image_.channels != 3) {
    throw std::runtime_error("environment map '" + name_ + "' must be a non-empty RGB image (W, H >= 2)");
  }
  double mean = 0.0;
  for (float& v : image_.data) {
    if (!std::isfinite(v)) throw std::runtime_error("environment map '" + name_ + "' has non-finite values");
    if (v < 0.0f) v = 0.0f;  // negative radiance from lossy encoders
    mean += v;
  }
  mean /= image_.data.size();
  const int w = image_.width, h = image_.height;
  auto texel = [&](int x, int y) {
    const float* p = &image_.data[(size_t(y) * w + x) * 3];
    return Vec3(p[0], p[1], p[2]);
  };
  // Sampling weight per texel: the maximum luminance over its 3x3 neighbourhood (the
  // texels a bilinear lookup inside it can blend), so that Radiance / Pdf stays bounded
  // next to a tiny bright source; a small floor keeps every direction reachable.
  std::vector<double> lum(size_t(w) * h), f(size_t(w) * h);
  Vec3 sum = Vec3::Zero();
  for (int y = 0; y < h; ++y) {
    const double dw = TexelSolidAngle(y, w, h);
    for (int x = 0; x < w; ++x) {
      const Vec3 c = texel(x, y);
      lum[size_t(y) * w + x] = Luminance(c);
      sum += dw * c;
    }
  }
  mean_radiance_ = sum / (4.0 * kPi);
  std::vector<double> rowmax(size_t(w) * h);  // max over x-1..x+1, then over y-1..y+1
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const double* row = &lum[size_t(y) * w];
      rowmax[size_t(y) * w + x] = std::max({row[(x + w - 1) % w], row[x], row[(x + 1) % w]});
    }
  for (int y = 0; y < h; ++y) {
    const double sin_theta = std::sin(kPi * (y + 0.5) / h);
    const double* r0 = &rowmax[size_t(std::max(0, y - 1)) * w];
    const double* r1 = &rowmax[size_t(y) * w];
    const double* r2 = &rowmax[size_t(std::min(h - 1, y + 1)) * w];
    for (int x = 0; x < w; ++x) f[size_t(y) * w + x] = (std::max({r0[x], r1[x], r2[x]}) + 1e-3 * mean + 1e-12) * sin_theta;
  }
  distribution_ = Distribution2D(f, w, h);
  // Dynamic range: log2(max / 1st percentile) over positive texels.
  std::vector<double> pos;
  pos.reserve(lum.size());
  for (double l : lum)
    if (l > 0) pos.push_back(l);
  if (!pos.empty()) {
    const size_t k = pos.size() / 100;
    std::nth_element(pos.begin(), pos.begin() + k, pos.end());
    const double lo = pos[k], hi = *std::max_element(pos.begin(), pos.end());
    stops_ = std::log2(hi / lo);
  }
}

const Image& EnvironmentData::irradiance() const {
  std::call_once(irradiance_once_, [this] { BuildIrradiance(); });
  return irradiance_;
}

void EnvironmentData::BuildIrradiance() const {
  // Box-filter into blocks of at most 64x32 (solid-angle weighted), each block a point
  // light at its power-weighted centroid direction (exact for one bright texel), then
  // brute-force cosine convolution onto a 128x64 equirect grid of environment-frame
  // normals (E is rotation-covariant: E_world(n) = E_env(env_from_world n)).
  const int W = image_.width, H = image_.height;
  // 64x32 blocks (5.6 deg): the cosine kernel is smooth at that scale (lumping error
  // ~1e-4 relative away from the terminator), and it keeps per-map setup at a few ms.
  const int lw = std::min(64, W), lh = std::min(32, H), iw = 128, ih = 64;
  std::vector<Vec3> power(size_t(lw) * lh, Vec3::Zero()), centroid(size_t(lw) * lh, Vec3::Zero());
  std::vector<double> cos_phi(W), sin_phi(W);
  for (int x = 0; x < W; ++x) {
    const double phi = (0.5 - (x + 0.5) / W) * 2.0 * kPi;
    cos_phi[x] = std::cos(phi);
    sin_phi[x] = std::sin(phi);
  }
  for (int y = 0; y < H; ++y) {
    const double dw = TexelSolidAngle(y, W, H);
    const int ly = std::min(lh - 1, y * lh / H);
    const double e = (0.5 - (y + 0.5) / H) * kPi, ce = std::cos(e), se = std::sin(e);
    for (int x = 0; x < W; ++x) {
      const int lx = std::min(lw - 1, x * lw / W);
      const float* p = &image_.data[(size_t(y) * W + x) * 3];
      const Vec3 L(p[0], p[1], p[2]);
      const Vec3 d(ce * cos_phi[x], ce * sin_phi[x], se);
      power[size_t(ly) * lw + lx] += dw * L;
      centroid[size_t(ly) * lw + lx] += (dw * (Luminance(L) + 1e-30)) * d;
    }
  }
  // Structure of arrays so that the inner loop vectorises.
  std::vector<double> dx, dy, dz, pr, pg, pb;
  for (size_t i = 0; i < power.size(); ++i) {
    if (power[i].maxCoeff() <= 0.0) continue;
    const Vec3 d = centroid[i].normalized();
    dx.push_back(d.x());
    dy.push_back(d.y());
    dz.push_back(d.z());
    pr.push_back(power[i].x());
    pg.push_back(power[i].y());
    pb.push_back(power[i].z());
  }
  const size_t m = dx.size();
  irradiance_ = Image(iw, ih, 3);
  tbb::parallel_for(0, ih, [&](int y) {
    for (int x = 0; x < iw; ++x) {
      const Vec3 n = EquirectToDirection((x + 0.5) / iw, (y + 0.5) / ih);  // environment frame
      const double nx = n.x(), ny = n.y(), nz = n.z();
      double er = 0, eg = 0, eb = 0;
      for (size_t i = 0; i < m; ++i) {
        const double c = std::max(0.0, nx * dx[i] + ny * dy[i] + nz * dz[i]);
        er += c * pr[i];
        eg += c * pg[i];
        eb += c * pb[i];
      }
      irradiance_.at(x, y, 0) = float(er);
      irradiance_.at(x, y, 1) = float(eg);
      irradiance_.at(x, y, 2) = float(eb);
    }
  });
}

EnvironmentMap::EnvironmentMap(Image image, const Mat3& env_from_world, std::string name)
    : EnvironmentMap(std::make_shared<const EnvironmentData>(std::move(image), std::move(name)), env_from_world) {}

EnvironmentMap::EnvironmentMap(std::shared_ptr<const EnvironmentData> data, const Mat3& env_from_world)
    : data_(std::move(data)), env_from_world_(env_from_world) {
  if (!data_) throw std::runtime_error("environment map without data");
  if (!IsRotation(env_from_world_, 1e-5)) {
    throw std::runtime_error("environment rotation of '" + data_->name() +
                             "' is not a rotation matrix (orthonormal, det +1)");
  }
}

Vec3 EnvironmentMap::Radiance(const Vec3& w_world) const {
  const Vec2 st = DirectionToEquirect(env_from_world_ * w_world);
  return BilinearEquirect(data_->image(), st.x(), st.y());
}

Vec3 EnvironmentMap::RadianceAndPdf(const Vec3& w_world, double* pdf) const {
  const Vec2 st = DirectionToEquirect(env_from_world_ * w_world);
  const double sin_theta = std::sin(kPi * st.y());
  *pdf = sin_theta <= 1e-12 ? 0.0 : data_->distribution().Pdf(st.x(), st.y()) / (2.0 * kPi * kPi * sin_theta);
  return BilinearEquirect(data_->image(), st.x(), st.y());
}

Vec3 EnvironmentMap::Sample(double u0, double u1, double* pdf, Vec3* radiance) const {
  double pdf_st;
  const Vec2 st = data_->distribution().Sample(u0, u1, &pdf_st);
  const double sin_theta = std::sin(kPi * st.y());
  *pdf = sin_theta > 1e-12 ? pdf_st / (2.0 * kPi * kPi * sin_theta) : 0.0;
  if (radiance) *radiance = BilinearEquirect(data_->image(), st.x(), st.y());
  return env_from_world_.transpose() * EquirectToDirection(st.x(), st.y());
}

double EnvironmentMap::Pdf(const Vec3& w_world) const {
  const Vec2 st = DirectionToEquirect(env_from_world_ * w_world);
  const double sin_theta = std::sin(kPi * st.y());
  if (sin_theta <= 1e-12) return 0.0;
  return data_->distribution().Pdf(st.x(), st.y()) / (2.0 * kPi * kPi * sin_theta);
}

Vec3 EnvironmentMap::Irradiance(const Vec3& n_world) const {
  const Vec2 st = DirectionToEquirect(env_from_world_ * n_world);
  return BilinearEquirect(data_->irradiance(), st.x(), st.y());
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
