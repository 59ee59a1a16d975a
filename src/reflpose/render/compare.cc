#include "reflpose/render/compare.h"

#include <cmath>
#include <stdexcept>

namespace reflpose {
namespace {
double Lum(const Image& im, int x, int y) {
  return 0.2126 * im.at(x, y, 0) + 0.7152 * im.at(x, y, 1) + 0.0722 * im.at(x, y, 2);
}
}  // namespace

ImageComparison CompareOnObject(const Image& a, const Image& b, const Image& ma, const Image& mb) {
  if (a.width != b.width || a.height != b.height || ma.width != a.width || mb.width != b.width)
    throw std::runtime_error("compared images differ in size");
  double sa = 0, sb = 0, saa = 0, sbb = 0, sab = 0, sad = 0;
  int n = 0;
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x) {
      if (ma.at(x, y) <= 0.5f || mb.at(x, y) <= 0.5f) continue;
      const double va = Lum(a, x, y), vb = Lum(b, x, y);
      sa += va, sb += vb, saa += va * va, sbb += vb * vb, sab += va * vb, sad += std::abs(va - vb);
      ++n;
    }
  ImageComparison c;
  c.pixels = n;
  if (n < 2) return c;
  const double cov = sab / n - (sa / n) * (sb / n);
  const double va = saa / n - (sa / n) * (sa / n), vb = sbb / n - (sb / n) * (sb / n);
  c.correlation = cov / std::sqrt(std::max(1e-300, va * vb));
  c.mean_relative_error = (sad / n) / std::max(1e-300, sb / n);
  c.scale_ab = sab / std::max(1e-300, saa);
  return c;
}

Image SideBySide(const std::vector<Image>& images) {
  if (images.empty()) return Image();
  const int h = images[0].height, gap = 2;
  int w = 0;
  for (const Image& im : images) w += im.width + gap;
  Image out(w - gap, h, 3);
  int x0 = 0;
  for (const Image& im : images) {
    for (int y = 0; y < std::min(h, im.height); ++y)
      for (int x = 0; x < im.width; ++x)
        for (int k = 0; k < 3; ++k) out.at(x0 + x, y, k) = im.at(x, y, std::min(k, im.channels - 1));
    x0 += im.width + gap;
  }
  return out;
}

Image AbsDifference(const Image& a, const Image& b, float gain) {
  Image d(a.width, a.height, 3);
  for (int y = 0; y < a.height; ++y)
    for (int x = 0; x < a.width; ++x)
      for (int k = 0; k < 3; ++k) d.at(x, y, k) = gain * std::abs(a.at(x, y, k) - b.at(x, y, k));
  return d;
}

}  // namespace reflpose
