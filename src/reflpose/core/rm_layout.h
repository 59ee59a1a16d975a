// Reflectance-map image layouts (docs/CONVENTIONS.md, "Reflectance maps"): an S x S image
// over the disk (a, b), a = 2 (j + 0.5) / S - 1, b = 2 (i + 0.5) / S - 1.
//   `normal` layout:     n = (a, b, -sqrt(1 - a^2 - b^2))
//   `reflection` layout: l = refl(n) = (sin(pi r) a/r, sin(pi r) b/r, -cos(pi r)), r = |(a,b)|
#pragma once

#include "reflpose/core/types.h"

namespace reflpose {

enum class RmLayout { kNormal, kReflection };

// Disk coordinates of the centre of pixel (i = row, j = column) of an S x S layout image.
inline Vec2 DiskOfPixel(int i, int j, int s) {
  return Vec2(2.0 * (j + 0.5) / s - 1.0, 2.0 * (i + 0.5) / s - 1.0);
}
// Continuous pixel coordinates (x = column, y = row, pixel centres at +0.5 minus 0.5, so
// that pixel (i, j) is at (j, i)) of disk point (a, b): the inverse of DiskOfPixel.
inline Vec2 PixelOfDisk(const Vec2& ab, int s) {
  return Vec2(0.5 * (ab.x() + 1.0) * s - 0.5, 0.5 * (ab.y() + 1.0) * s - 0.5);
}

// `normal` layout: (a, b) -> n (|(a, b)| > 1 is clamped to the rim).
Vec3 NormalFromDisk(double a, double b);
// Inverse: a visible normal (normalised internally) -> (a, b) = (n_x, n_y).
Vec2 DiskFromNormal(const Vec3& n);
// `reflection` layout: (a, b) -> l.
Vec3 ReflectionFromDisk(double a, double b);
// Inverse: unit direction l -> (a, b), r = angle(l, omega_o) / pi.
Vec2 DiskFromReflection(const Vec3& l);
// Normal of disk point (a, b) in either layout (the reflection layout via refl^-1).
Vec3 NormalOfDisk(const Vec2& ab, RmLayout layout);
// Disk point of a visible normal in either layout.
Vec2 DiskOfNormal(const Vec3& n, RmLayout layout);

}  // namespace reflpose
