// Orthographic camera and Embree 3 ray casting (docs/CONVENTIONS.md "Frames and cameras").
#pragma once

#include <memory>

#include "reflpose/core/types.h"
#include "reflpose/render/shape.h"

namespace reflpose {

// A camera-frame point (x, y, z) lands on u = s x + c_u, v = s y + c_v; pixel centres
// at +0.5; the camera looks along +z. cam_from_world = R_k.
struct OrthoCamera {
  Mat3 cam_from_world = Mat3::Identity();  // R_k
  int width = 128;                         // [px]
  int height = 128;                        // [px]
  double scale = 128 / 2.2;                // s [px per world unit]
  double cu = 64.0, cv = 64.0;             // principal point [px] (default: image centre)

  static OrthoCamera Centered(const Mat3& R, int width, int height, double scale) {
    OrthoCamera c;
    c.cam_from_world = R;
    c.width = width;
    c.height = height;
    c.scale = scale;
    c.cu = 0.5 * width;
    c.cv = 0.5 * height;
    return c;
  }
  // (u, v, z_cam) of a world point.
  Vec3 Project(const Vec3& x_world) const {
    const Vec3 x = cam_from_world * x_world;
    return Vec3(scale * x.x() + cu, scale * x.y() + cv, x.z());
  }
  // World-space ray through pixel coordinates (u, v), starting at camera depth z0.
  void Ray(double u, double v, double z0, Vec3* origin, Vec3* dir) const {
    const Vec3 x((u - cu) / scale, (v - cv) / scale, z0);
    *origin = cam_from_world.transpose() * x;
    *dir = cam_from_world.transpose().col(2);
  }
  void Check() const;  // throws on bad rotation / size / scale
};

struct Hit {
  double t = 0.0;      // ray parameter [world units]
  int prim = -1;       // triangle index, -1 = miss
  double b1 = 0, b2 = 0;  // barycentrics of vertices 1 and 2
};

// Embree 3 scene over one triangle mesh (kept alive by the caller). Thread-safe queries.
class RayCaster {
 public:
  explicit RayCaster(const TriangleMesh& mesh);
  ~RayCaster();
  RayCaster(const RayCaster&) = delete;
  RayCaster& operator=(const RayCaster&) = delete;
  Hit Intersect(const Vec3& origin, const Vec3& dir, double tnear = 0.0, double tfar = 1e30) const;
  bool Occluded(const Vec3& origin, const Vec3& dir, double tnear, double tfar) const;
  // Interpolated unit shading normal and position at a hit (world frame).
  Vec3 Normal(const Hit& h) const;
  Vec3 Position(const Hit& h) const;
  Vec3 GeometricNormal(const Hit& h) const;
  const TriangleMesh& mesh() const { return mesh_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  const TriangleMesh& mesh_;
};

}  // namespace reflpose
