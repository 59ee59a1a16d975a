#include "reflpose/shape/silhouette.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace reflpose {

SilhouetteShape InflateSilhouette(const Image& mask, double smoothing) {
  if (mask.channels != 1) throw std::invalid_argument("mask must have one channel");
  if (!(smoothing >= 0.0)) throw std::invalid_argument("silhouette smoothing must be >= 0");
  const int W = mask.width, H = mask.height;
  // Pad by one pixel so that the image border counts as background.
  cv::Mat m(H + 2, W + 2, CV_8U, cv::Scalar(0));
  int count = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      if (mask.at(x, y) > 0.5f) {
        m.at<uint8_t>(y + 1, x + 1) = 255;
        ++count;
      }
  if (count == 0) throw std::invalid_argument("empty mask");
  cv::Mat dist;
  cv::distanceTransform(m, dist, cv::DIST_L2, cv::DIST_MASK_PRECISE);
  double dmax = 0.0;
  cv::minMaxLoc(dist, nullptr, &dmax);
  const double D = std::max(0.5, dmax - 0.5);
  SilhouetteShape s;
  s.height = Image(W, H, 1);
  s.normals = Image(W, H, 3);
  // Height, then a normalised Gaussian smoothing inside the mask (sigma = smoothing D): the
  // distance transform has ridges along the medial axis that would show as creases.
  cv::Mat h(H + 2, W + 2, CV_32F, cv::Scalar(0)), w(H + 2, W + 2, CV_32F, cv::Scalar(0));
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      if (!m.at<uint8_t>(y + 1, x + 1)) continue;
      const double d = std::clamp(static_cast<double>(dist.at<float>(y + 1, x + 1)) - 0.5, 0.0, D);
      h.at<float>(y + 1, x + 1) = static_cast<float>(std::sqrt(d * (2.0 * D - d)));
      w.at<float>(y + 1, x + 1) = 1.0f;
    }
  cv::Mat hs = h, ws = w;
  if (smoothing > 0.0) {
    const double sigma = std::max(0.7, D * smoothing);
    cv::GaussianBlur(h, hs, cv::Size(0, 0), sigma, sigma, cv::BORDER_CONSTANT);
    cv::GaussianBlur(w, ws, cv::Size(0, 0), sigma, sigma, cv::BORDER_CONSTANT);
  }
  auto h_at = [&](int x, int y) -> double {  // outside: the rim, height 0
    if (x < 0 || y < 0 || x >= W || y >= H || !(mask.at(x, y) > 0.5f)) return 0.0;
    return hs.at<float>(y + 1, x + 1) / std::max(1e-6f, ws.at<float>(y + 1, x + 1));
  };
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      if (!(mask.at(x, y) > 0.5f)) continue;
      s.height.at(x, y) = static_cast<float>(h_at(x, y));
      const double hx = 0.5 * (h_at(x + 1, y) - h_at(x - 1, y)), hy = 0.5 * (h_at(x, y + 1) - h_at(x, y - 1));
      // Depth z = z0 - h, so n ~ (z_x, z_y, -1) = (-h_x, -h_y, -1).
      const double len = std::sqrt(hx * hx + hy * hy + 1.0);
      s.normals.at(x, y, 0) = static_cast<float>(-hx / len);
      s.normals.at(x, y, 1) = static_cast<float>(-hy / len);
      s.normals.at(x, y, 2) = static_cast<float>(-1.0 / len);
    }
  return s;
}

std::vector<double> MaskWidths(const Image& mask, int bins) {
  if (mask.channels != 1) throw std::invalid_argument("mask must have one channel");
  if (bins < 1) throw std::invalid_argument("mask widths need at least one bin");
  // Only pixels with a background (or border) 4-neighbour can be extreme.
  std::vector<std::pair<double, double>> edge;
  auto in = [&](int x, int y) { return x >= 0 && y >= 0 && x < mask.width && y < mask.height && mask.at(x, y) > 0.5f; };
  for (int y = 0; y < mask.height; ++y)
    for (int x = 0; x < mask.width; ++x)
      if (in(x, y) && !(in(x - 1, y) && in(x + 1, y) && in(x, y - 1) && in(x, y + 1))) edge.emplace_back(x + 0.5, y + 0.5);
  if (edge.empty()) throw std::invalid_argument("empty mask");
  std::vector<double> w(bins);
  for (int k = 0; k < bins; ++k) {
    const double a = M_PI * k / bins, c = std::cos(a), s = std::sin(a);
    double lo = 1e300, hi = -1e300;
    for (const auto& p : edge) {
      const double d = p.first * c + p.second * s;
      lo = std::min(lo, d);
      hi = std::max(hi, d);
    }
    w[k] = hi - lo + std::abs(c) + std::abs(s);  // + the extent of one pixel's square
  }
  return w;
}

double WidthAt(const std::vector<double>& widths, double angle) {
  const int n = static_cast<int>(widths.size());
  if (n == 0) return 0.0;
  double t = std::fmod(angle / M_PI, 1.0);
  if (t < 0.0) t += 1.0;
  const double f = t * n;
  const int k = std::min(n - 1, static_cast<int>(f));
  const double r = f - k;
  return (1.0 - r) * widths[k] + r * widths[(k + 1) % n];
}

double WidthMismatch(const std::vector<double>& widths1, const std::vector<double>& widths2, double phi, double theta) {
  if (widths1.empty() || widths2.empty()) return 0.0;
  const double a = WidthAt(widths1, phi), b = WidthAt(widths2, theta);
  return a + b > 0.0 ? std::abs(a - b) / (0.5 * (a + b)) : 0.0;
}

}  // namespace reflpose
