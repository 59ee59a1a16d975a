// Procedural environment maps (environment.h): seeded, 8-25 stops of dynamic range.
#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "reflpose/core/rotation.h"
#include "reflpose/render/environment.h"
#include "reflpose/render/sampling.h"

namespace reflpose {

ProceduralKind ParseProceduralKind(const std::string& name) {
  if (name == "sky") return ProceduralKind::kSky;
  if (name == "studio") return ProceduralKind::kStudio;
  if (name == "blobs") return ProceduralKind::kBlobs;
  if (name == "mixed") return ProceduralKind::kMixed;
  throw std::runtime_error("unknown procedural environment '" + name + "' (use sky, studio, blobs or mixed)");
}

std::string ProceduralKindName(ProceduralKind k) {
  switch (k) {
    case ProceduralKind::kSky: return "sky";
    case ProceduralKind::kStudio: return "studio";
    case ProceduralKind::kBlobs: return "blobs";
    case ProceduralKind::kMixed: return "mixed";
  }
  return "?";
}

Image UniformEnvironment(int width, int height, const Vec3& c) {
  Image img(width, height, 3);
  for (size_t i = 0; i < size_t(width) * height; ++i)
    for (int k = 0; k < 3; ++k) img.data[i * 3 + k] = float(c[k]);
  return img;
}

namespace {

Vec3 RandomColour(Rng& rng, double saturation) {
  const Vec3 c(rng.Uniform(), rng.Uniform(), rng.Uniform());
  const Vec3 grey = Vec3::Constant(c.mean());
  const Vec3 mixed = grey + saturation * (c - grey);
  return (mixed / std::max(1e-6, Luminance(mixed))).cwiseMax(0.0);  // unit luminance
}

// A light shape evaluated per direction: returns its radiance weight in [0, 1].
struct Disk {  // sun / blob: angular profile around a direction
  Vec3 dir;
  double radius;  // [rad]
  bool gaussian;  // Gaussian blob (sigma = radius) vs. disk with soft 10% edge
  double Eval(const Vec3& d) const {
    const double a = std::acos(std::clamp(d.dot(dir), -1.0, 1.0));
    if (gaussian) return std::exp(-0.5 * a * a / (radius * radius));
    return std::clamp((radius * 1.1 - a) / (0.1 * radius), 0.0, 1.0);
  }
};

struct Rect {  // window / area light: box in (azimuth, elevation) with soft edges
  double az0, az1, el0, el1, soft;
  double Eval(const Vec3& d) const {
    double az = std::atan2(d.y(), d.x());
    const double mid = 0.5 * (az0 + az1);
    az = mid + std::remainder(az - mid, 2.0 * kPi);
    const double el = std::asin(std::clamp(d.z(), -1.0, 1.0));
    auto edge = [&](double x, double lo, double hi) {
      return std::clamp((x - lo) / soft + 0.5, 0.0, 1.0) * std::clamp((hi - x) / soft + 0.5, 0.0, 1.0);
    };
    return edge(az, az0, az1) * edge(el, el0, el1);
  }
};

Vec3 RandomDirection(Rng& rng, double min_el, double max_el) {
  const double el = std::asin(rng.Uniform(std::sin(min_el), std::sin(max_el))), az = rng.Uniform(-kPi, kPi);
  return Vec3(std::cos(el) * std::cos(az), std::cos(el) * std::sin(az), std::sin(el));
}

double Percentile1Luminance(const Image& img) {
  std::vector<float> lum(size_t(img.width) * img.height);
  for (size_t i = 0; i < lum.size(); ++i)
    lum[i] = float(Luminance(Vec3(img.data[i * 3], img.data[i * 3 + 1], img.data[i * 3 + 2])));
  std::nth_element(lum.begin(), lum.begin() + lum.size() / 100, lum.end());
  return std::max(1e-6f, lum[lum.size() / 100]);
}

template <typename F>
void AddLight(Image* img, const Vec3& colour, F weight) {
  for (int y = 0; y < img->height; ++y)
    for (int x = 0; x < img->width; ++x) {
      const double w = weight(EquirectToDirection((x + 0.5) / img->width, (y + 0.5) / img->height));
      if (w <= 0) continue;
      for (int k = 0; k < 3; ++k) img->at(x, y, k) += float(w * colour[k]);
    }
}

}  // namespace

Image MakeProceduralEnvironment(const ProceduralEnvOptions& o) {
  if (o.width < 16) throw std::runtime_error("procedural environment width must be >= 16");
  if (!(o.min_stops > 0 && o.max_stops >= o.min_stops))
    throw std::runtime_error("procedural environment needs 0 < min_stops <= max_stops");
  Rng rng(o.seed, 1);
  const int w = o.width, h = o.width / 2;
  const double stops = rng.Uniform(o.min_stops, o.max_stops);
  Image img(w, h, 3);
  const ProceduralKind kind = o.kind;
  // Base: a smooth gradient (sky over ground, or a dim room).
  const bool outdoor = kind == ProceduralKind::kSky || kind == ProceduralKind::kMixed;
  const Vec3 zenith = outdoor ? Vec3(0.25, 0.45, 1.0) : Vec3(0.05 * RandomColour(rng, 0.3));
  const Vec3 horizon = outdoor ? Vec3(Vec3(0.9, 0.9, 1.0) * rng.Uniform(0.6, 1.2)) : Vec3(0.12 * RandomColour(rng, 0.3));
  const Vec3 ground = Vec3((outdoor ? 0.3 : 0.04) * RandomColour(rng, 0.4) * rng.Uniform(0.3, 1.0));
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const Vec3 d = EquirectToDirection((x + 0.5) / w, (y + 0.5) / h);
      const double e = std::asin(std::clamp(d.z(), -1.0, 1.0));
      Vec3 c = e >= 0 ? Vec3(horizon + (zenith - horizon) * std::sqrt(std::sin(e)))
                      : Vec3(ground * (0.6 + 0.4 * std::exp(-8.0 * std::sin(-e))));
      for (int k = 0; k < 3; ++k) img.at(x, y, k) = float(c[k]);
    }
  // Secondary features (smooth blobs, dim windows) for structure the solver can match.
  const int blobs = kind == ProceduralKind::kBlobs ? 12 + rng.UniformInt(16) : (kind == ProceduralKind::kMixed ? 4 : 0);
  for (int b = 0; b < blobs; ++b) {
    const Disk disk{RandomDirection(rng, -0.5, 1.4), rng.Uniform(0.08, 0.5), true};
    AddLight(&img, RandomColour(rng, 0.8) * std::exp2(rng.Uniform(-3.0, 2.0)), [&](const Vec3& d) { return disk.Eval(d); });
  }
  const int windows = kind == ProceduralKind::kStudio ? 2 + rng.UniformInt(4) : (kind == ProceduralKind::kMixed ? 2 : 0);
  std::vector<Rect> rects;
  for (int r = 0; r < windows; ++r) {
    const double az = rng.Uniform(-kPi, kPi), el = rng.Uniform(-0.2, 1.1);
    const double dw = rng.Uniform(0.1, 0.6), dh = rng.Uniform(0.1, 0.5);
    rects.push_back({az - dw, az + dw, el - dh, el + dh, 0.02});
  }
  for (size_t r = 1; r < rects.size(); ++r) {  // rects[0] is the peak light for studio
    const Rect rect = rects[r];
    AddLight(&img, RandomColour(rng, 0.2) * std::exp2(rng.Uniform(0.0, 4.0)), [&](const Vec3& d) { return rect.Eval(d); });
  }
  // Peak light: sun (sky/mixed), brightest window (studio), brightest blob (blobs).
  const double p1 = Percentile1Luminance(img);
  const double peak = p1 * std::exp2(stops);
  const Vec3 colour = RandomColour(rng, 0.15) * peak;
  if (kind == ProceduralKind::kStudio) {
    const Rect rect = rects[0];
    AddLight(&img, colour, [&](const Vec3& d) { return rect.Eval(d); });
  } else {
    const bool sun = kind != ProceduralKind::kBlobs;
    const Disk disk{RandomDirection(rng, sun ? 0.08 : -0.3, sun ? 1.3 : 1.4),
                    sun ? DegToRad(rng.Uniform(1.5, 4.0)) : rng.Uniform(0.03, 0.1), !sun};
    AddLight(&img, colour, [&](const Vec3& d) { return disk.Eval(d); });
    if (sun) {  // forward-scattering glow around the sun
      AddLight(&img, colour * 2e-4 * std::exp2(-0.5 * stops + 4.0), [&](const Vec3& d) {
        return std::exp(-std::acos(std::clamp(d.dot(disk.dir), -1.0, 1.0)) / 0.15);
      });
    }
  }
  return img;
}

std::shared_ptr<EnvironmentMap> MakeProceduralEnvironmentMap(const ProceduralEnvOptions& o,
                                                             const Mat3& env_from_world) {
  return std::make_shared<EnvironmentMap>(MakeProceduralEnvironment(o), env_from_world,
                                          "procedural:" + ProceduralKindName(o.kind) + ":" + std::to_string(o.seed) +
                                              ":" + std::to_string(o.width));
}

}  // namespace reflpose
