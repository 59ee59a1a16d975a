#include "reflpose/io/display.h"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace reflpose {

Image DisplayRgb(const Image& im, bool normal_map) {
  Image out(im.width, im.height, 3);
  std::vector<float> lum;
  if (!normal_map) {
    for (int y = 0; y < im.height; ++y)
      for (int x = 0; x < im.width; ++x) {
        float s = 0.0f;
        for (int c = 0; c < 3; ++c) s += im.at(x, y, std::min(c, im.channels - 1));
        lum.push_back(s);
      }
    std::sort(lum.begin(), lum.end());
  }
  const float white = lum.empty() ? 1.0f : std::max(1e-6f, lum[static_cast<size_t>(0.99 * (lum.size() - 1))] / 3.0f);
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < im.width; ++x) {
      const bool zero = im.at(x, y, 0) == 0.0f && im.at(x, y, std::min(1, im.channels - 1)) == 0.0f &&
                        im.at(x, y, std::min(2, im.channels - 1)) == 0.0f;
      for (int c = 0; c < 3; ++c) {
        const float v = im.at(x, y, std::min(c, im.channels - 1));
        const float t = normal_map ? (zero ? 0.0f : 0.5f * (v + 1.0f)) : std::pow(std::clamp(v / white, 0.0f, 1.0f), 1.0f / 2.2f);
        out.at(x, y, c) = std::clamp(t, 0.0f, 1.0f);
      }
    }
  return out;
}

Image DisplayDepth(const Image& depth, const Image& mask) {
  std::vector<float> v;
  for (int y = 0; y < depth.height; ++y)
    for (int x = 0; x < depth.width; ++x)
      if (mask.at(x, y) > 0.5f) v.push_back(depth.at(x, y));
  Image out(depth.width, depth.height, 3);
  if (v.empty()) return out;
  std::sort(v.begin(), v.end());
  const float lo = v[static_cast<size_t>(0.01 * (v.size() - 1))], hi = v[static_cast<size_t>(0.99 * (v.size() - 1))];
  for (int y = 0; y < depth.height; ++y)
    for (int x = 0; x < depth.width; ++x) {
      if (!(mask.at(x, y) > 0.5f)) continue;
      const float t = 1.0f - std::clamp((depth.at(x, y) - lo) / std::max(1e-6f, hi - lo), 0.0f, 1.0f);
      for (int c = 0; c < 3; ++c) out.at(x, y, c) = 0.15f + 0.85f * t;
    }
  return out;
}

void WriteImageGrid(const std::vector<std::vector<GridCell>>& rows, const std::string& path, int height) {
  std::vector<cv::Mat> mats;
  int width = 0;
  for (const auto& row : rows) {
    std::vector<cv::Mat> cells;
    int w = 0;
    for (const GridCell& c : row) {
      const Image d = DisplayRgb(c.image, c.normal_map);
      cv::Mat m(d.height, d.width, CV_8UC3);
      for (int y = 0; y < d.height; ++y)
        for (int x = 0; x < d.width; ++x)
          for (int k = 0; k < 3; ++k) m.at<cv::Vec3b>(y, x)[2 - k] = static_cast<unsigned char>(std::lround(255.0f * d.at(x, y, k)));
      cv::Mat s;
      cv::resize(m, s, cv::Size(std::max(1, d.width * height / std::max(1, d.height)), height), 0, 0, cv::INTER_AREA);
      cv::Mat cell(height + 18, s.cols + 4, CV_8UC3, cv::Scalar(255, 255, 255));
      s.copyTo(cell(cv::Rect(2, 18, s.cols, height)));
      cv::putText(cell, c.label, {3, 13}, cv::FONT_HERSHEY_SIMPLEX, 0.38, {0, 0, 0}, 1, cv::LINE_AA);
      w += cell.cols;
      cells.push_back(cell);
    }
    cv::Mat r;
    if (!cells.empty()) cv::hconcat(cells, r);
    width = std::max(width, w);
    mats.push_back(r);
  }
  int total_h = 0;
  for (const auto& m : mats) total_h += m.rows;
  cv::Mat canvas(std::max(1, total_h), std::max(1, width), CV_8UC3, cv::Scalar(255, 255, 255));
  int y = 0;
  for (const auto& m : mats) {
    if (m.empty()) continue;
    m.copyTo(canvas(cv::Rect(0, y, m.cols, m.rows)));
    y += m.rows;
  }
  if (!cv::imwrite(path, canvas)) throw std::runtime_error(path + ": cannot write PNG");
}

void WritePly(const std::string& path, const std::vector<float>& xyz, const std::vector<float>& normals) {
  if (xyz.size() % 3 != 0 || normals.size() != xyz.size()) throw std::runtime_error(path + ": point / normal count mismatch");
  std::ofstream f(path, std::ios::binary);
  if (!f) throw std::runtime_error(path + ": cannot write");
  const size_t n = xyz.size() / 3;
  f << "ply\nformat binary_little_endian 1.0\ncomment reflpose single-view shape (x, y in input pixels, z depth [px])\n"
    << "element vertex " << n << "\nproperty float x\nproperty float y\nproperty float z\n"
    << "property float nx\nproperty float ny\nproperty float nz\nend_header\n";
  for (size_t i = 0; i < n; ++i) {
    f.write(reinterpret_cast<const char*>(&xyz[3 * i]), 3 * sizeof(float));
    f.write(reinterpret_cast<const char*>(&normals[3 * i]), 3 * sizeof(float));
  }
  if (!f) throw std::runtime_error(path + ": write failed");
}

}  // namespace reflpose
