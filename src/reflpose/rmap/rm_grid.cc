#include "reflpose/rmap/rm_grid.h"

#include <algorithm>
#include <cmath>
#include <vector>

#include "reflpose/core/gbr.h"
#include "reflpose/core/reflection.h"

namespace reflpose {
namespace {

// The on-disk texels of a bilinear sample at continuous pixel coordinates (x, y) and their
// weights (renormalised when applied), or the nearest on-disk texel when the point is on the
// rim between texels. False when no on-disk texel is near.
struct DiskTaps {
  int n = 0, x[4], y[4];
  double w[4], wsum = 0.0;
  bool nearest = false;
};

bool Taps(const RmGrid& g, const Vec2& p, DiskTaps* t) {
  const int s = g.size();
  const int x0 = static_cast<int>(std::floor(p.x())), y0 = static_cast<int>(std::floor(p.y()));
  const double fx = p.x() - x0, fy = p.y() - y0;
  for (int dy = 0; dy <= 1; ++dy) {
    for (int dx = 0; dx <= 1; ++dx) {
      const int x = x0 + dx, y = y0 + dy;
      if (x < 0 || y < 0 || x >= s || y >= s || !g.InDisk(y, x)) continue;
      const double w = (dx ? fx : 1.0 - fx) * (dy ? fy : 1.0 - fy);
      if (w <= 0.0) continue;
      t->x[t->n] = x;
      t->y[t->n] = y;
      t->w[t->n++] = w;
      t->wsum += w;
    }
  }
  if (t->wsum <= 1e-12) {
    t->nearest = true;
    t->n = 1;
    t->x[0] = std::clamp(static_cast<int>(std::lround(p.x())), 0, s - 1);
    t->y[0] = std::clamp(static_cast<int>(std::lround(p.y())), 0, s - 1);
    return g.InDisk(t->y[0], t->x[0]);
  }
  return true;
}

void ApplyTaps(const DiskTaps& t, const Image& img, float* out) {
  const int c = img.channels;
  if (t.nearest) {
    for (int k = 0; k < c; ++k) out[k] = img.at(t.x[0], t.y[0], k);
    return;
  }
  double acc[4] = {0, 0, 0, 0};
  for (int q = 0; q < t.n; ++q) {
    for (int k = 0; k < c; ++k) acc[k] += t.w[q] * img.at(t.x[q], t.y[q], k);
  }
  for (int k = 0; k < c; ++k) out[k] = static_cast<float>(acc[k] / t.wsum);
}

// Bilinear sample of one of the grid's S x S x C images (rgb or confidence), using only on-disk
// texels. Returns false if no on-disk texel is near.
bool SampleDisk(const RmGrid& g, const Image& img, const Vec2& p, float* out) {
  DiskTaps t;
  if (!Taps(g, p, &t)) return false;
  ApplyTaps(t, img, out);
  return true;
}

Vec2 GridPoint(const RmGrid& g, const Vec3& n) {
  Vec3 m = n.normalized();
  if (m.z() > 0.0) m.z() = 0.0;  // the far side is clamped to the rim
  if (m.squaredNorm() < 1e-24) m = -Vec3::UnitZ();
  m.normalize();
  Vec2 ab = DiskOfNormal(m, g.layout);
  const double r = ab.norm();
  if (r > 1.0) ab /= r;
  return PixelOfDisk(ab, g.size());
}

// Resamples `src` through a map from target-texel normals to source normals.
template <typename F>
RmGrid Resample(const RmGrid& src, RmLayout layout, int size, F source_normal) {
  RmGrid out = MakeRmGrid(layout, size);
  for (int i = 0; i < size; ++i) {
    for (int j = 0; j < size; ++j) {
      if (!out.InDisk(i, j)) continue;
      const Vec3 n = NormalOfDisk(DiskOfPixel(i, j, size), layout);
      Vec3 m;
      float conf_scale = 1.0f;
      if (!source_normal(n, &m, &conf_scale)) continue;
      const Vec2 p = GridPoint(src, m);
      float rgb[3], conf[1];
      if (!SampleDisk(src, src.rgb, p, rgb)) continue;
      SampleDisk(src, src.confidence, p, conf);
      for (int k = 0; k < 3; ++k) out.rgb.at(j, i, k) = rgb[k];
      out.confidence.at(j, i) = conf[0] * conf_scale;
    }
  }
  return out;
}

}  // namespace

bool RmGrid::InDisk(int i, int j) const {
  const int s = size();
  if (i < 0 || j < 0 || i >= s || j >= s) return DiskOfPixel(i, j, s).squaredNorm() <= 1.0;
  // The same test, tabulated per size (the lookups of the RM alignment ask it four times each).
  thread_local int table_size = -1;
  thread_local std::vector<char> table;
  if (table_size != s) {
    table.assign(static_cast<size_t>(s) * s, 0);
    for (int a = 0; a < s; ++a) {
      for (int b = 0; b < s; ++b) table[static_cast<size_t>(a) * s + b] = DiskOfPixel(a, b, s).squaredNorm() <= 1.0;
    }
    table_size = s;
  }
  return table[static_cast<size_t>(i) * s + j] != 0;
}

Vec3 RmGrid::Lookup(const Vec3& n) const {
  float v[3] = {0, 0, 0};
  SampleDisk(*this, rgb, GridPoint(*this, n), v);
  return Vec3(v[0], v[1], v[2]);
}

float RmGrid::LookupConfidence(const Vec3& n) const {
  float v[1] = {0};
  SampleDisk(*this, confidence, GridPoint(*this, n), v);
  return v[0];
}

Vec3 RmGrid::LookupWithConfidence(const Vec3& n, float* confidence) const {
  float v[3] = {0, 0, 0}, c[1] = {0};
  DiskTaps t;
  if (Taps(*this, GridPoint(*this, n), &t)) {
    ApplyTaps(t, rgb, v);
    ApplyTaps(t, this->confidence, c);
  }
  *confidence = c[0];
  return Vec3(v[0], v[1], v[2]);
}

RmGrid MakeRmGrid(RmLayout layout, int size) {
  RmGrid g;
  g.layout = layout;
  g.rgb = Image(size, size, 3, 0.0f);
  g.confidence = Image(size, size, 1, 0.0f);
  return g;
}

RmGrid ConvertLayout(const RmGrid& src, RmLayout to, int size) {
  return Resample(src, to, size, [](const Vec3& n, Vec3* m, float*) {
    *m = n;
    return true;
  });
}

RmGrid ResampleGbr(const RmGrid& rm, const Gbr& g) {
  const Mat3 GT = GbrMatrix(g).transpose();
  return Resample(rm, rm.layout, rm.size(), [&](const Vec3& n, Vec3* m, float*) {
    *m = (GT * n).normalized();
    return true;
  });
}

RmGrid UndoGbr(const RmGrid& rm, const Gbr& g) {
  const Mat3 GiT = GbrInverseTranspose(g);
  return Resample(rm, rm.layout, rm.size(), [&](const Vec3& n, Vec3* m, float*) {
    *m = (GiT * n).normalized();
    return true;
  });
}

RmGrid RotateEnvironment(const RmGrid& rm, const Mat3& R) {
  const Mat3 Rt = R.transpose();
  return Resample(rm, rm.layout, rm.size(), [&](const Vec3& n, Vec3* m, float* conf) {
    const Vec3 l = Rt * Reflect<double>(n);
    if ((l + OmegaO()).norm() < 1e-9) {
      *conf = 0.0f;
      *m = Vec3(1, 0, 0);
      return true;
    }
    *m = ReflectInverse<double>(l);
    return true;
  });
}

}  // namespace reflpose
