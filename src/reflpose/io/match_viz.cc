#include "reflpose/io/match_viz.h"

#include "reflpose/io/display.h"

#include <algorithm>
#include <cmath>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace reflpose {
namespace {

cv::Mat ToBgr(const Image& im, bool normal_map, int height) {
  const Image d = DisplayRgb(im, normal_map);
  cv::Mat m(d.height, d.width, CV_8UC3, cv::Scalar(0, 0, 0));
  for (int y = 0; y < d.height; ++y)
    for (int x = 0; x < d.width; ++x)
      for (int c = 0; c < 3; ++c) m.at<cv::Vec3b>(y, x)[2 - c] = static_cast<unsigned char>(std::lround(255.0f * d.at(x, y, c)));
  cv::Mat out;
  cv::resize(m, out, cv::Size(std::max(1, im.width * height / std::max(1, im.height)), height), 0, 0, cv::INTER_NEAREST);
  return out;
}

}  // namespace

void WriteMatchesPng(const std::vector<MatchPanel>& panels, const std::string& path, int height, int max_lines) {
  std::vector<cv::Mat> rows;
  for (const MatchPanel& p : panels) {
    const cv::Mat l = ToBgr(p.left, p.normal_map, height), r = ToBgr(p.right, p.normal_map, height);
    constexpr int kHead = 40;  // two text lines: the title, then the counts
    cv::Mat row(height + kHead, l.cols + r.cols + 8, CV_8UC3, cv::Scalar(255, 255, 255));
    l.copyTo(row(cv::Rect(0, kHead, l.cols, height)));
    r.copyTo(row(cv::Rect(l.cols + 8, kHead, r.cols, height)));
    const double sl = static_cast<double>(height) / p.left.height, sr = static_cast<double>(height) / p.right.height;
    const size_t n = p.pl.size();
    const size_t step = std::max<size_t>(1, n / std::max(1, max_lines));
    int nin = 0;
    for (char c : p.inlier) nin += c;
    for (size_t i = 0; i < n; i += step) {
      const bool known = !p.inlier.empty();
      const cv::Scalar col = !known ? cv::Scalar(255, 200, 0) : (p.inlier[i] ? cv::Scalar(60, 200, 60) : cv::Scalar(40, 40, 230));
      const cv::Point a(static_cast<int>(p.pl[i].x() * sl), static_cast<int>(p.pl[i].y() * sl) + kHead);
      const cv::Point b(static_cast<int>(p.pr[i].x() * sr) + l.cols + 8, static_cast<int>(p.pr[i].y() * sr) + kHead);
      cv::line(row, a, b, col, 1, cv::LINE_AA);
      cv::circle(row, a, 2, col, -1);
      cv::circle(row, b, 2, col, -1);
    }
    std::string t = std::to_string(n) + " matches";
    if (!p.inlier.empty()) t += ", " + std::to_string(nin) + " inliers (green; outliers red)";
    else t += " (no solver consensus: all drawn blue)";
    if (n > 0 && step > 1) t += ", 1 in " + std::to_string(step) + " drawn";
    cv::putText(row, p.title, {4, 15}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
    cv::putText(row, t, {4, 33}, cv::FONT_HERSHEY_SIMPLEX, 0.4, {60, 60, 60}, 1, cv::LINE_AA);
    rows.push_back(row);
  }
  int w = 0, h = 0;
  for (const auto& r : rows) { w = std::max(w, r.cols); h += r.rows; }
  cv::Mat img(std::max(1, h), std::max(1, w), CV_8UC3, cv::Scalar(255, 255, 255));
  int y = 0;
  for (const auto& r : rows) { r.copyTo(img(cv::Rect(0, y, r.cols, r.rows))); y += r.rows; }
  if (!cv::imwrite(path, img)) throw std::runtime_error(path + ": cannot write PNG");
}

}  // namespace reflpose
