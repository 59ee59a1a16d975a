#include "reflpose/rmap/rm_features.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "reflpose/core/rm_layout.h"

namespace reflpose {

double RmMedianLuminance(const RmGrid& rm, float min_confidence) {
  const int s = rm.size();
  std::vector<float> lum;
  for (int i = 0; i < s; ++i) {
    for (int j = 0; j < s; ++j) {
      if (!rm.InDisk(i, j) || rm.confidence.at(j, i) < min_confidence) continue;
      lum.push_back(0.2126f * rm.rgb.at(j, i, 0) + 0.7152f * rm.rgb.at(j, i, 1) + 0.0722f * rm.rgb.at(j, i, 2));
    }
  }
  if (lum.empty()) return -1.0;
  std::nth_element(lum.begin(), lum.begin() + lum.size() / 2, lum.end());
  return lum[lum.size() / 2];
}

Image RmFeatureInput(const RmGrid& rm, float min_confidence, Image* valid) {
  if (rm.empty()) throw std::invalid_argument("RmFeatureInput: empty reflectance map");
  const int s = rm.size();
  const double m = RmMedianLuminance(rm, min_confidence);
  const float c = m < 0.0 ? 1.0f : std::max(static_cast<float>(m), 1e-6f);
  Image out(s, s, kRmFeatureChannels);
  if (valid) *valid = Image(s, s, 1);
  for (int i = 0; i < s; ++i) {
    for (int j = 0; j < s; ++j) {
      if (!rm.InDisk(i, j)) continue;
      for (int k = 0; k < 3; ++k) out.at(j, i, k) = std::log1p(std::max(rm.rgb.at(j, i, k), 0.0f) / c);
      const Vec2 ab = DiskOfPixel(i, j, s);
      const double r = ab.norm();
      const Vec3 d = rm.layout == RmLayout::kReflection ? ReflectionFromDisk(ab.x(), ab.y()) : NormalFromDisk(ab.x(), ab.y());
      for (int k = 0; k < 3; ++k) out.at(j, i, 6 + k) = static_cast<float>(d(k));
      double w;
      if (rm.layout == RmLayout::kReflection) {
        w = r < 1e-9 ? 1.0 : std::sin(M_PI * r) / (M_PI * r);
      } else {  // normal layout: d(omega of n) / dA = 1 / |n_z|, relative, clamped at the rim
        w = std::min(1.0 / std::max(std::sqrt(std::max(1.0 - r * r, 0.0)), 1e-3), 10.0) / 10.0;
      }
      out.at(j, i, 9) = static_cast<float>(w);
      if (valid && rm.confidence.at(j, i) >= min_confidence) valid->at(j, i) = 1.0f;
    }
  }
  // Half angular resolution: 2x2 box average over disk texels, then bilinear back up.
  const int h = (s + 1) / 2;
  Image half(h, h, 3);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < h; ++x) {
      double acc[3] = {0, 0, 0};
      int n = 0;
      for (int dy = 0; dy < 2; ++dy) {
        for (int dx = 0; dx < 2; ++dx) {
          const int i = 2 * y + dy, j = 2 * x + dx;
          if (i >= s || j >= s || !rm.InDisk(i, j)) continue;
          for (int k = 0; k < 3; ++k) acc[k] += out.at(j, i, k);
          ++n;
        }
      }
      for (int k = 0; k < 3; ++k) half.at(x, y, k) = n ? static_cast<float>(acc[k] / n) : 0.0f;
    }
  }
  for (int i = 0; i < s; ++i) {
    for (int j = 0; j < s; ++j) {
      if (!rm.InDisk(i, j)) continue;
      const double fx = std::clamp((j + 0.5) / 2.0 - 0.5, 0.0, h - 1.0), fy = std::clamp((i + 0.5) / 2.0 - 0.5, 0.0, h - 1.0);
      const int x0 = static_cast<int>(fx), y0 = static_cast<int>(fy);
      const int x1 = std::min(x0 + 1, h - 1), y1 = std::min(y0 + 1, h - 1);
      const double ax = fx - x0, ay = fy - y0;
      for (int k = 0; k < 3; ++k) {
        const double v = (1 - ay) * ((1 - ax) * half.at(x0, y0, k) + ax * half.at(x1, y0, k)) +
                         ay * ((1 - ax) * half.at(x0, y1, k) + ax * half.at(x1, y1, k));
        out.at(j, i, 3 + k) = static_cast<float>(v);
      }
    }
  }
  return out;
}

}  // namespace reflpose
