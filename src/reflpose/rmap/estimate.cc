#include "reflpose/rmap/estimate.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <string>
#include <vector>

namespace reflpose {
namespace {

[[noreturn]] void Bad(const std::string& what) { throw std::invalid_argument(what); }

struct Level {
  int size;
  std::vector<double> a;  // premultiplied rgb, size*size*3
  std::vector<double> w;  // weight in [0, 1], size*size
};

}  // namespace

std::string RmEstimateOptions::Check() const {
  if (size < 4 || size > 4096) return "RM size must be in [4, 4096]";
  if (!(confidence_weight > 0.0)) return "confidence_weight must be > 0";
  if (!(normal_smooth_sigma >= 0.0 && normal_smooth_sigma <= 50.0)) return "normal_smooth_sigma must be in [0, 50]";
  return "";
}

void PushPullFill(const RmGrid& shape, Image* rgb, Image* weight) {
  const int s = shape.size();
  std::vector<Level> levels;
  Level base{s, std::vector<double>(size_t(s) * s * 3), std::vector<double>(size_t(s) * s)};
  for (int i = 0; i < s; ++i) {
    for (int j = 0; j < s; ++j) {
      const size_t k = size_t(i) * s + j;
      const double w = shape.InDisk(i, j) ? weight->at(j, i) : 0.0;
      const double c = std::min(1.0, w);
      for (int ch = 0; ch < 3; ++ch) {
        base.a[3 * k + ch] = w > 0.0 ? rgb->at(j, i, ch) / w * c : 0.0;
      }
      base.w[k] = c;
    }
  }
  levels.push_back(std::move(base));
  // Push: 2x2 sums, weights clamped to 1 (Gortler et al. 1996).
  while (levels.back().size > 1) {
    const Level& f = levels.back();
    const int cs = (f.size + 1) / 2;
    Level c{cs, std::vector<double>(size_t(cs) * cs * 3, 0.0), std::vector<double>(size_t(cs) * cs, 0.0)};
    for (int i = 0; i < f.size; ++i) {
      for (int j = 0; j < f.size; ++j) {
        const size_t fk = size_t(i) * f.size + j, ck = size_t(i / 2) * cs + j / 2;
        c.w[ck] += f.w[fk];
        for (int ch = 0; ch < 3; ++ch) c.a[3 * ck + ch] += f.a[3 * fk + ch];
      }
    }
    for (size_t k = 0; k < c.w.size(); ++k) {
      if (c.w[k] > 1.0) {
        for (int ch = 0; ch < 3; ++ch) c.a[3 * k + ch] /= c.w[k];
        c.w[k] = 1.0;
      }
    }
    levels.push_back(std::move(c));
  }
  // Pull: fill each level's missing weight from its parent, bilinearly interpolated
  // (nearest-parent filling leaves visible blocks).
  for (int l = static_cast<int>(levels.size()) - 2; l >= 0; --l) {
    Level& f = levels[l];
    const Level& c = levels[l + 1];
    for (int i = 0; i < f.size; ++i) {
      for (int j = 0; j < f.size; ++j) {
        const size_t fk = size_t(i) * f.size + j;
        const double miss = 1.0 - f.w[fk];
        if (miss <= 0.0) continue;
        // Parent-grid coordinates of this texel's centre.
        const double py = (i + 0.5) / 2.0 - 0.5, px = (j + 0.5) / 2.0 - 0.5;
        const int y0 = static_cast<int>(std::floor(py)), x0 = static_cast<int>(std::floor(px));
        double acc[3] = {0, 0, 0}, ws = 0.0;
        for (int dy = 0; dy <= 1; ++dy) {
          for (int dx = 0; dx <= 1; ++dx) {
            const int yy = std::clamp(y0 + dy, 0, c.size - 1), xx = std::clamp(x0 + dx, 0, c.size - 1);
            const size_t ck = size_t(yy) * c.size + xx;
            if (c.w[ck] <= 0.0) continue;
            const double w = (dy ? py - y0 : 1.0 - (py - y0)) * (dx ? px - x0 : 1.0 - (px - x0));
            if (w <= 0.0) continue;
            for (int ch = 0; ch < 3; ++ch) acc[ch] += w * c.a[3 * ck + ch] / c.w[ck];
            ws += w;
          }
        }
        if (ws <= 0.0) continue;
        for (int ch = 0; ch < 3; ++ch) f.a[3 * fk + ch] += miss * acc[ch] / ws;
        f.w[fk] = 1.0;
      }
    }
  }
  const Level& f = levels.front();
  for (int i = 0; i < s; ++i) {
    for (int j = 0; j < s; ++j) {
      const size_t k = size_t(i) * s + j;
      const bool on = shape.InDisk(i, j) && f.w[k] > 0.0;
      for (int ch = 0; ch < 3; ++ch) rgb->at(j, i, ch) = on ? static_cast<float>(f.a[3 * k + ch] / f.w[k]) : 0.0f;
      weight->at(j, i) = on ? 1.0f : 0.0f;
    }
  }
}

Image SmoothNormalsInMask(const Image& normals, const Image& mask, double sigma, float min_coverage) {
  Image out = normals;
  if (!(sigma > 0.0)) return out;
  const int w = normals.width, h = normals.height;
  const int rad = std::max(1, static_cast<int>(std::ceil(3.0 * sigma)));
  std::vector<double> g(2 * rad + 1);
  for (int k = -rad; k <= rad; ++k) g[k + rad] = std::exp(-0.5 * k * k / (sigma * sigma));
  // Unit normals (zero where not used), blurred separably; the weight is implicit in the sum's length.
  std::vector<Vec3> a(size_t(w) * h, Vec3::Zero()), b(size_t(w) * h, Vec3::Zero());
  std::vector<char> use(size_t(w) * h, 0);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const Vec3 n(normals.at(x, y, 0), normals.at(x, y, 1), normals.at(x, y, 2));
      if (!(mask.at(x, y) >= min_coverage) || !n.allFinite() || n.norm() < 1e-6) continue;
      a[size_t(y) * w + x] = n.normalized();
      use[size_t(y) * w + x] = 1;
    }
  }
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      Vec3 acc = Vec3::Zero();
      for (int k = -rad; k <= rad; ++k) {
        const int xx = x + k;
        if (xx >= 0 && xx < w) acc += g[k + rad] * a[size_t(y) * w + xx];
      }
      b[size_t(y) * w + x] = acc;
    }
  }
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      if (!use[size_t(y) * w + x]) continue;
      Vec3 acc = Vec3::Zero();
      for (int k = -rad; k <= rad; ++k) {
        const int yy = y + k;
        if (yy >= 0 && yy < h) acc += g[k + rad] * b[size_t(yy) * w + x];
      }
      if (acc.norm() < 1e-9) continue;
      acc.normalize();
      for (int c = 0; c < 3; ++c) out.at(x, y, c) = static_cast<float>(acc(c));
    }
  }
  return out;
}

RmGrid EstimateRm(const Image& normals, const Image& radiance, const Image& mask,
                  const RmEstimateOptions& o) {
  const std::string bad = o.Check();
  if (!bad.empty()) Bad("invalid RM options: " + bad);
  if (normals.empty() || radiance.empty() || mask.empty()) Bad("empty normal map, image or mask");
  if (normals.width != radiance.width || normals.height != radiance.height ||
      mask.width != normals.width || mask.height != normals.height) {
    Bad("size mismatch: normal map " + std::to_string(normals.width) + "x" + std::to_string(normals.height) +
        ", image " + std::to_string(radiance.width) + "x" + std::to_string(radiance.height) + ", mask " +
        std::to_string(mask.width) + "x" + std::to_string(mask.height));
  }
  if (normals.channels < 3 || radiance.channels < 3 || mask.channels < 1) {
    Bad("normal map and image need 3 channels, the mask 1");
  }
  RmGrid out = MakeRmGrid(o.layout, o.size);
  Image acc(o.size, o.size, 3, 0.0f), wacc(o.size, o.size, 1, 0.0f);
  Image smoothed_image;
  const Image* smoothed = nullptr;
  if (o.normal_smooth_sigma > 0.0) {
    smoothed_image = SmoothNormalsInMask(normals, mask, o.normal_smooth_sigma, o.min_coverage);
    smoothed = &smoothed_image;
  }
  int used = 0;
  for (int y = 0; y < normals.height; ++y) {
    for (int x = 0; x < normals.width; ++x) {
      const float m = mask.at(x, y);
      if (!(m >= o.min_coverage)) continue;
      const Vec3 n(normals.at(x, y, 0), normals.at(x, y, 1), normals.at(x, y, 2));
      const Vec3 c(radiance.at(x, y, 0), radiance.at(x, y, 1), radiance.at(x, y, 2));
      if (!n.allFinite() || n.norm() < 1e-6 || !c.allFinite()) {
        const std::string at = " at pixel (" + std::to_string(x) + ", " + std::to_string(y) + ")";
        if (!n.allFinite() || n.norm() < 1e-6) Bad("zero-length or non-finite normal inside the mask" + at);
        Bad("non-finite radiance inside the mask" + at);
      }
      Vec3 u = smoothed ? Vec3(smoothed->at(x, y, 0), smoothed->at(x, y, 1), smoothed->at(x, y, 2)).normalized()
                        : n.normalized();
      if (u.z() > 0.0) u.z() = 0.0;  // a back-facing estimate counts as a rim normal
      if (u.squaredNorm() < 1e-12) continue;
      u.normalize();
      Vec2 ab = DiskOfNormal(u, o.layout);
      if (ab.norm() > 1.0) ab.normalize();
      const Vec2 p = PixelOfDisk(ab, o.size);
      const int x0 = static_cast<int>(std::floor(p.x())), y0 = static_cast<int>(std::floor(p.y()));
      const double fx = p.x() - x0, fy = p.y() - y0;
      for (int dy = 0; dy <= 1; ++dy) {
        for (int dx = 0; dx <= 1; ++dx) {
          const int tx = std::clamp(x0 + dx, 0, o.size - 1), ty = std::clamp(y0 + dy, 0, o.size - 1);
          const double w = m * (dx ? fx : 1.0 - fx) * (dy ? fy : 1.0 - fy);
          if (w <= 0.0 || !out.InDisk(ty, tx)) continue;
          for (int k = 0; k < 3; ++k) acc.at(tx, ty, k) += static_cast<float>(w * c(k));
          wacc.at(tx, ty) += static_cast<float>(w);
        }
      }
      ++used;
    }
  }
  if (used == 0) Bad("empty mask: no pixel has coverage >= " + std::to_string(o.min_coverage));
  for (int i = 0; i < o.size; ++i) {
    for (int j = 0; j < o.size; ++j) {
      const float w = wacc.at(j, i);
      out.confidence.at(j, i) = out.InDisk(i, j) ? static_cast<float>(1.0 - std::exp(-w / o.confidence_weight)) : 0.0f;
      for (int k = 0; k < 3; ++k) out.rgb.at(j, i, k) = w > 0.0f ? acc.at(j, i, k) / w : 0.0f;
    }
  }
  if (o.fill_holes) {
    Image pre = acc;
    Image w = wacc;
    PushPullFill(out, &pre, &w);
    out.rgb = pre;
  }
  return out;
}

}  // namespace reflpose
