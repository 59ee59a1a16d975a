// Reflectance-map grids (paper 3.3, eq. 6; docs/CONVENTIONS.md "Reflectance maps"):
// E(n) stored as an S x S RGB image in the `normal` or `reflection` layout, with a per-texel
// confidence (how much the texel was observed), bilinear lookup at any visible normal and
// exact layout conversion (to within interpolation error).
#pragma once

#include "reflpose/core/image.h"
#include "reflpose/core/rm_layout.h"
#include "reflpose/core/types.h"

namespace reflpose {

struct RmGrid {
  RmLayout layout = RmLayout::kReflection;  // which disk mapping the texels use
  Image rgb;         // S x S x 3 radiance (0 outside the disk)
  Image confidence;  // S x S x 1 in [0, 1]: 0 = never observed (hole-filled), 1 = well observed

  int size() const { return rgb.width; }
  bool empty() const { return rgb.empty(); }
  // True when texel (i = row, j = column) lies on the disk (centre radius <= 1).
  bool InDisk(int i, int j) const;
  // Bilinear lookup of E at a camera-frame normal (normalised internally; n_z >= 0 is
  // clamped to the rim). Texels off the disk are never used.
  Vec3 Lookup(const Vec3& n) const;
  float LookupConfidence(const Vec3& n) const;
  // Both at once (one disk mapping, one pass over the four texels; equal to the two calls).
  Vec3 LookupWithConfidence(const Vec3& n, float* confidence) const;
};

// An empty grid of the given layout and size (rgb and confidence 0).
RmGrid MakeRmGrid(RmLayout layout, int size);

// Resamples into another layout / size: each target texel looks its normal up in src.
RmGrid ConvertLayout(const RmGrid& src, RmLayout to, int size);

// The map seen through a GBR distortion: E'(n) = E(Norm(G^T n)) (paper eq. 9). If `rm`
// was estimated from true normals, the result is what one estimates from normals
// distorted by g; UndoGbr is the inverse.
RmGrid ResampleGbr(const RmGrid& rm, const Gbr& g);
RmGrid UndoGbr(const RmGrid& rm, const Gbr& g);

// The map after rotating the environment by R (camera frame): in the reflection domain
// E'(l) = E(R^T l). Exact for a mirror BRDF and for rotations about the view axis; an
// approximation for glossy BRDFs otherwise. Directions that come from the unobserved rim
// keep confidence 0.
RmGrid RotateEnvironment(const RmGrid& rm, const Mat3& R);

}  // namespace reflpose
