#include "reflpose/core/rm_layout.h"

#include <algorithm>
#include <cmath>

#include "reflpose/core/reflection.h"
#include "reflpose/core/rotation.h"

namespace reflpose {

Vec3 NormalFromDisk(double a, double b) {
  const double r2 = a * a + b * b;
  if (r2 > 1.0) {
    const double r = std::sqrt(r2);
    return Vec3(a / r, b / r, 0.0);
  }
  return Vec3(a, b, -std::sqrt(1.0 - r2));
}

Vec2 DiskFromNormal(const Vec3& n) {
  const Vec3 u = n.normalized();
  return Vec2(u.x(), u.y());
}

Vec3 ReflectionFromDisk(double a, double b) {
  const double r = std::hypot(a, b);
  if (r < 1e-12) return Vec3(0, 0, -1);
  const double s = std::sin(kPi * r) / r;
  return Vec3(s * a, s * b, -std::cos(kPi * r));
}

Vec2 DiskFromReflection(const Vec3& l) {
  const double r = std::acos(std::clamp(-l.z(), -1.0, 1.0)) / kPi;  // angle from omega_o / pi
  // sqrt rather than std::hypot: |l| = 1, so nothing over- or underflows, and it is several times
  // cheaper in the RM alignment's lookups (the two differ by at most an ulp).
  const double h = std::sqrt(l.x() * l.x() + l.y() * l.y());
  if (h < 1e-15) return Vec2(r > 0.5 ? r : 0.0, 0.0);
  return Vec2(r * l.x() / h, r * l.y() / h);
}

Vec3 NormalOfDisk(const Vec2& ab, RmLayout layout) {
  if (layout == RmLayout::kNormal) return NormalFromDisk(ab.x(), ab.y());
  const Vec3 l = ReflectionFromDisk(ab.x(), ab.y());
  if ((l + OmegaO()).norm() < 1e-12) return Vec3(1, 0, 0);  // r = 1: the rim
  return ReflectInverse<double>(l);
}

Vec2 DiskOfNormal(const Vec3& n, RmLayout layout) {
  if (layout == RmLayout::kNormal) return DiskFromNormal(n);
  return DiskFromReflection(Reflect<double>(n));
}

}  // namespace reflpose
