// Test support: a mirror sphere seen by an orthographic camera (header-only, for tests).
#pragma once

#include <cmath>
#include <functional>

#include "reflpose/core/image.h"
#include "reflpose/core/reflection.h"
#include "reflpose/core/types.h"

namespace reflpose::testing {

struct SphereView {
  Image normals;  // camera-frame unit normals (0 outside)
  Image mask;     // 1 on the sphere
  Image image;    // env(world direction of the reflected ray), channel k scaled by 1 + tint k
};

// An s x s view of a sphere of radius radius_fraction * s centred in the image; the pixel's
// radiance is env(R_view_from_world^T Reflect(n)) (a perfect mirror).
inline SphereView MirrorSphereView(int s, double radius_fraction, const Mat3& R_view_from_world,
                                   const std::function<double(const Vec3&)>& env, double tint) {
  SphereView v{Image(s, s, 3), Image(s, s, 1), Image(s, s, 3)};
  for (int y = 0; y < s; ++y) {
    for (int x = 0; x < s; ++x) {
      const double a = (x + 0.5 - 0.5 * s) / (radius_fraction * s), b = (y + 0.5 - 0.5 * s) / (radius_fraction * s);
      if (a * a + b * b > 0.999) continue;
      const Vec3 n(a, b, -std::sqrt(1 - a * a - b * b));
      const double e = env(R_view_from_world.transpose() * Reflect<double>(n));
      v.mask.at(x, y) = 1;
      for (int k = 0; k < 3; ++k) {
        v.normals.at(x, y, k) = static_cast<float>(n(k));
        v.image.at(x, y, k) = static_cast<float>(e * (1.0 + tint * k));
      }
    }
  }
  return v;
}

}  // namespace reflpose::testing
