// Helpers shared by the render tests (not part of the library).
#pragma once

#include <sys/stat.h>

#include <cmath>
#include <memory>
#include <string>

#include "reflpose/core/rotation.h"
#include "reflpose/render/environment.h"
#include "reflpose/render/renderer.h"
#include "reflpose/render/sampling.h"
#include "reflpose/render/shape.h"

namespace reflpose::test {

inline bool SharedAssetsPresent() {
  struct stat st;
  return stat("/work/shared/assets/brdf/FORMAT.md", &st) == 0;
}

// Smooth, colourful, strictly positive environment (env frame), for mirror tests.
inline Image SmoothEnvironment(int w, int h) {
  Image img(w, h, 3);
  for (int y = 0; y < h; ++y)
    for (int x = 0; x < w; ++x) {
      const Vec3 d = EquirectToDirection((x + 0.5) / w, (y + 0.5) / h);
      const Vec3 c(1.0 + 0.6 * d.x() + 0.2 * d.z() * d.z(), 1.0 + 0.5 * d.y() * d.x() + 0.4 * d.z(),
                   1.2 - 0.5 * d.z() + 0.3 * d.y());
      for (int k = 0; k < 3; ++k) img.at(x, y, k) = float(c[k]);
    }
  return img;
}

// Random rotation from a seed.
inline Mat3 RandomRotation(uint64_t seed) {
  Rng rng(seed, 21);
  return RotationFromAxisAngle(rng.UnitVector() * rng.Uniform(0.0, kPi));
}

inline std::shared_ptr<TriangleMesh> UnitSphere(int resolution = 192) {
  PrimitiveOptions o;
  o.type = PrimitiveType::kEllipsoid;
  o.size = Vec3::Ones();
  o.resolution = resolution;
  return std::make_shared<TriangleMesh>(MakePrimitive(o));
}

inline Scene MakeScene(std::shared_ptr<TriangleMesh> mesh, std::shared_ptr<EnvironmentMap> env,
                       std::shared_ptr<Brdf> brdf, const Mat3& R1, const Mat3& R2, int res) {
  Scene s;
  s.mesh = std::move(mesh);
  s.env = std::move(env);
  s.brdf = std::move(brdf);
  s.camera1 = OrthoCamera::Centered(R1, res, res, res / 2.2);
  s.camera2 = OrthoCamera::Centered(R2, res, res, res / 2.2);
  return s;
}

}  // namespace reflpose::test
