#include "reflpose/io/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace reflpose {
namespace {

const cv::Scalar kColors[] = {{200, 90, 30}, {30, 120, 230}, {60, 170, 60},
                              {40, 40, 200}, {160, 60, 160}, {20, 160, 200}};

std::string Fmt(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.3g", v);
  return b;
}

// A "nice" tick step (1, 2 or 5 times a power of ten) giving about five intervals.
double NiceStep(double range) {
  const double raw = range / 5.0;
  const double p = std::pow(10.0, std::floor(std::log10(raw)));
  for (double m : {1.0, 2.0, 5.0, 10.0}) {
    if (m * p >= raw) return m * p;
  }
  return 10.0 * p;
}

void DrawPanel(cv::Mat& img, const cv::Rect& area, const PlotPanel& p) {
  const int l = area.x + 70, r = area.x + area.width - 20, t = area.y + 40,
            b = area.y + area.height - 55;
  double x0 = INFINITY, x1 = -INFINITY, y0 = INFINITY, y1 = -INFINITY;
  for (const auto& s : p.series) {
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i]) || !std::isfinite(s.y[i])) continue;
      x0 = std::min(x0, s.x[i]);
      x1 = std::max(x1, s.x[i]);
      y0 = std::min(y0, s.y[i]);
      y1 = std::max(y1, s.y[i]);
    }
  }
  if (!(x1 > x0)) { x0 -= 1; x1 += 1; }
  y0 = std::min(y0, 0.0);
  if (!(y1 > y0)) y1 = y0 + 1;
  y1 += 0.05 * (y1 - y0);
  auto X = [&](double x) { return static_cast<int>(l + (x - x0) / (x1 - x0) * (r - l)); };
  auto Y = [&](double y) { return static_cast<int>(b - (y - y0) / (y1 - y0) * (b - t)); };
  const cv::Scalar black(0, 0, 0), grey(215, 215, 215);
  const double ys = NiceStep(y1 - y0), xs = NiceStep(x1 - x0);
  for (double yv = std::ceil(y0 / ys) * ys; yv <= y1 + 1e-9 * ys; yv += ys) {
    cv::line(img, {l, Y(yv)}, {r, Y(yv)}, grey, 1);
    cv::putText(img, Fmt(yv), {area.x + 5, Y(yv) + 4}, cv::FONT_HERSHEY_SIMPLEX, 0.4, black, 1, cv::LINE_AA);
  }
  for (double xv = std::ceil(x0 / xs) * xs; xv <= x1 + 1e-9 * xs; xv += xs) {
    cv::putText(img, Fmt(xv), {X(xv) - 8, b + 18}, cv::FONT_HERSHEY_SIMPLEX, 0.4, black, 1, cv::LINE_AA);
  }
  cv::rectangle(img, {l, t}, {r, b}, black, 1);
  cv::putText(img, p.title, {l, t - 14}, cv::FONT_HERSHEY_SIMPLEX, 0.5, black, 1, cv::LINE_AA);
  cv::putText(img, p.xlabel, {(l + r) / 2 - 60, b + 42}, cv::FONT_HERSHEY_SIMPLEX, 0.45, black, 1, cv::LINE_AA);
  for (size_t si = 0; si < p.series.size(); ++si) {
    const auto& s = p.series[si];
    const cv::Scalar c = kColors[si % 6];
    for (size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.y[i])) continue;
      cv::circle(img, {X(s.x[i]), Y(s.y[i])}, 3, c, -1, cv::LINE_AA);
      if (i > 0 && std::isfinite(s.y[i - 1])) {
        cv::line(img, {X(s.x[i - 1]), Y(s.y[i - 1])}, {X(s.x[i]), Y(s.y[i])}, c, 2, cv::LINE_AA);
      }
    }
    const int ly = t + 16 + 18 * static_cast<int>(si);
    cv::line(img, {r - 190, ly - 4}, {r - 170, ly - 4}, c, 2);
    cv::putText(img, s.name, {r - 165, ly}, cv::FONT_HERSHEY_SIMPLEX, 0.42, black, 1, cv::LINE_AA);
  }
  cv::putText(img, p.ylabel, {l + 5, b - 8}, cv::FONT_HERSHEY_SIMPLEX, 0.42, {90, 90, 90}, 1, cv::LINE_AA);
}

}  // namespace

void WritePlotPng(const std::vector<PlotPanel>& panels, const std::string& path) {
  const int w = 480, h = 360;
  cv::Mat img(h, w * std::max<int>(1, panels.size()), CV_8UC3, cv::Scalar(255, 255, 255));
  for (size_t i = 0; i < panels.size(); ++i) DrawPanel(img, cv::Rect(w * i, 0, w, h), panels[i]);
  if (!cv::imwrite(path, img)) throw std::runtime_error(path + ": cannot write PNG");
}

}  // namespace reflpose
