#include "reflpose/pipeline/distortion.h"

#include <cmath>

#include "reflpose/core/gbr.h"
#include "reflpose/core/rotation.h"

namespace reflpose {

void DistortNormalImage(Image* n, const Image& mask, const Gbr& g, double alpha, double noise_deg,
                        std::mt19937_64& rng) {
  std::normal_distribution<double> nd(0.0, 1.0);
  const double s = DegToRad(noise_deg), ca = std::cos(alpha), sa = std::sin(alpha);
  for (int y = 0; y < n->height; ++y) {
    for (int x = 0; x < n->width; ++x) {
      if (!(mask.at(x, y) > 0.5f)) continue;
      Vec3 v(n->at(x, y, 0), n->at(x, y, 1), n->at(x, y, 2));
      if (v.norm() < 1e-6) continue;
      v = GbrDistort(v.normalized(), g);
      v = Vec3(ca * v.x() - sa * v.y(), sa * v.x() + ca * v.y(), v.z());
      if (s > 0.0) {
        const Vec3 t1 = v.unitOrthogonal(), t2 = v.cross(t1);
        v = (v + s * nd(rng) * t1 + s * nd(rng) * t2).normalized();
      }
      for (int k = 0; k < 3; ++k) n->at(x, y, k) = static_cast<float>(v(k));
    }
  }
}

}  // namespace reflpose
