// Embree 3 ray casting (camera.h).
#include <embree3/rtcore.h>

#include <limits>
#include <mutex>
#include <stdexcept>

#include "reflpose/core/rotation.h"
#include "reflpose/render/camera.h"

namespace reflpose {

void OrthoCamera::Check() const {
  if (width <= 0 || height <= 0)
    throw std::runtime_error("image resolution must be > 0, got " + std::to_string(width) + "x" +
                             std::to_string(height));
  if (!(scale > 0)) throw std::runtime_error("camera scale (pixels per world unit) must be > 0");
  if (!IsRotation(cam_from_world, 1e-5))
    throw std::runtime_error("camera rotation is not a rotation matrix (orthonormal rows, det +1)");
}

namespace {

RTCDevice SharedDevice() {
  static RTCDevice device = [] {
    RTCDevice d = rtcNewDevice("threads=0");  // Embree's own TBB-backed pool (build only)
    if (!d) throw std::runtime_error("cannot create an Embree device (rtcNewDevice failed)");
    return d;
  }();
  return device;
}

}  // namespace

struct RayCaster::Impl {
  RTCScene scene = nullptr;
};

RayCaster::RayCaster(const TriangleMesh& mesh) : impl_(new Impl), mesh_(mesh) {
  mesh.Check("ray caster input");
  RTCDevice device = SharedDevice();
  impl_->scene = rtcNewScene(device);
  rtcSetSceneBuildQuality(impl_->scene, RTC_BUILD_QUALITY_MEDIUM);
  RTCGeometry geom = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  float* v = static_cast<float*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3,
                                                         3 * sizeof(float), mesh.positions.size()));
  for (size_t i = 0; i < mesh.positions.size(); ++i)
    for (int k = 0; k < 3; ++k) v[3 * i + k] = mesh.positions[i][k];
  unsigned* idx = static_cast<unsigned*>(rtcSetNewGeometryBuffer(geom, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3,
                                                                 3 * sizeof(unsigned), mesh.triangles.size()));
  for (size_t i = 0; i < mesh.triangles.size(); ++i)
    for (int k = 0; k < 3; ++k) idx[3 * i + k] = unsigned(mesh.triangles[i][k]);
  rtcCommitGeometry(geom);
  rtcAttachGeometry(impl_->scene, geom);
  rtcReleaseGeometry(geom);
  rtcCommitScene(impl_->scene);
  if (rtcGetDeviceError(device) != RTC_ERROR_NONE) throw std::runtime_error("Embree scene build failed");
}

RayCaster::~RayCaster() {
  if (impl_ && impl_->scene) rtcReleaseScene(impl_->scene);
}

Hit RayCaster::Intersect(const Vec3& o, const Vec3& d, double tnear, double tfar) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRayHit rh;
  rh.ray.org_x = float(o.x());
  rh.ray.org_y = float(o.y());
  rh.ray.org_z = float(o.z());
  rh.ray.dir_x = float(d.x());
  rh.ray.dir_y = float(d.y());
  rh.ray.dir_z = float(d.z());
  rh.ray.tnear = float(tnear);
  rh.ray.tfar = float(std::min(tfar, 1e30));
  rh.ray.mask = 0xFFFFFFFFu;
  rh.ray.time = 0.0f;
  rh.ray.flags = 0;
  rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
  rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
  rtcIntersect1(impl_->scene, &ctx, &rh);
  Hit h;
  if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID) return h;
  h.prim = int(rh.hit.primID);
  h.b1 = rh.hit.u;
  h.b2 = rh.hit.v;
  // Re-intersect in double for an exact t on the hit triangle (orthographic rays are
  // long; float t would limit depth-consistency checks to ~1e-6 relative).
  const Vec3i& t = mesh_.triangles[h.prim];
  const Vec3 p0 = mesh_.positions[t[0]].cast<double>(), e1 = mesh_.positions[t[1]].cast<double>() - p0,
             e2 = mesh_.positions[t[2]].cast<double>() - p0;
  const Vec3 pv = d.cross(e2);
  const double det = e1.dot(pv);
  if (std::abs(det) > 1e-300) {
    const Vec3 tv = o - p0;
    const Vec3 qv = tv.cross(e1);
    h.b1 = tv.dot(pv) / det;
    h.b2 = d.dot(qv) / det;
    h.t = e2.dot(qv) / det;
  } else {
    h.t = rh.ray.tfar;
  }
  return h;
}

bool RayCaster::Occluded(const Vec3& o, const Vec3& d, double tnear, double tfar) const {
  RTCIntersectContext ctx;
  rtcInitIntersectContext(&ctx);
  RTCRay r;
  r.org_x = float(o.x());
  r.org_y = float(o.y());
  r.org_z = float(o.z());
  r.dir_x = float(d.x());
  r.dir_y = float(d.y());
  r.dir_z = float(d.z());
  r.tnear = float(tnear);
  r.tfar = float(std::min(tfar, 1e30));
  r.mask = 0xFFFFFFFFu;
  r.time = 0.0f;
  r.flags = 0;
  rtcOccluded1(impl_->scene, &ctx, &r);
  return r.tfar < 0.0f;  // Embree sets tfar = -inf when occluded
}

Vec3 RayCaster::Normal(const Hit& h) const {
  const Vec3i& t = mesh_.triangles[h.prim];
  const Vec3f n = float(1.0 - h.b1 - h.b2) * mesh_.normals[t[0]] + float(h.b1) * mesh_.normals[t[1]] +
                  float(h.b2) * mesh_.normals[t[2]];
  return n.cast<double>().normalized();
}

Vec3 RayCaster::Position(const Hit& h) const {
  const Vec3i& t = mesh_.triangles[h.prim];
  return (1.0 - h.b1 - h.b2) * mesh_.positions[t[0]].cast<double>() + h.b1 * mesh_.positions[t[1]].cast<double>() +
         h.b2 * mesh_.positions[t[2]].cast<double>();
}

Vec3 RayCaster::GeometricNormal(const Hit& h) const {
  const Vec3i& t = mesh_.triangles[h.prim];
  const Vec3 p0 = mesh_.positions[t[0]].cast<double>();
  return (mesh_.positions[t[1]].cast<double>() - p0).cross(mesh_.positions[t[2]].cast<double>() - p0).normalized();
}

}  // namespace reflpose
