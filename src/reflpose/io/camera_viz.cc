#include "reflpose/io/camera_viz.h"

#include <algorithm>
#include <cmath>
#include <numeric>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>
#include <stdexcept>

namespace reflpose {
namespace {

cv::Scalar Bgr(const Vec3& rgb) {
  auto c = [](double v) { return std::clamp(255.0 * v, 0.0, 255.0); };
  return cv::Scalar(c(rgb.z()), c(rgb.y()), c(rgb.x()));
}

}  // namespace

void WriteCamerasPng(const std::vector<Vec3>& points, const std::vector<Vec3>& point_rgb,
                     const std::vector<CameraGlyph>& cameras, const std::string& title, const std::string& path, int size) {
  if (points.empty()) throw std::runtime_error(path + ": no object point to draw");
  Vec3 centroid = Vec3::Zero();
  for (const Vec3& p : points) centroid += p;
  centroid /= static_cast<double>(points.size());
  double radius = 1e-9;
  for (const Vec3& p : points) radius = std::max(radius, (p - centroid).norm());
  const double cam_dist = 2.0 * radius;

  // Virtual viewer: off the plane spanned by the optical axes, looking at the centroid.
  Vec3 axes_sum = Vec3::Zero(), normal = Vec3::Zero();
  for (const CameraGlyph& c : cameras) axes_sum += c.R_world_from_cam.col(2);
  if (cameras.size() >= 2) normal = cameras[0].R_world_from_cam.col(2).cross(cameras[1].R_world_from_cam.col(2));
  if (normal.norm() < 1e-3) normal = Vec3(0.0, -1.0, 0.0);  // identical axes: look from "above" (-y)
  normal.normalize();
  if (normal.y() > 0) normal = -normal;  // from above (image y points down)
  const Vec3 back = axes_sum.norm() > 1e-6 ? Vec3(-axes_sum.normalized()) : Vec3(0.0, 0.0, -1.0);
  const Vec3 view_from = (0.8 * normal + 0.6 * back).normalized();  // viewer direction from the centroid
  const Vec3 eye = centroid + view_from * (7.5 * radius);
  const Vec3 fwd = (centroid - eye).normalized();
  // Screen axes (x right, y down, z = fwd): right = down x fwd, down = fwd x right, with
  // camera 1's image "down" (+y) kept pointing down where possible.
  const Vec3 down_hint = std::abs(fwd.dot(Vec3(0, 1, 0))) > 0.95 ? Vec3(0, 0, 1) : Vec3(0, 1, 0);
  const Vec3 right = down_hint.cross(fwd).normalized();
  const Vec3 down = fwd.cross(right).normalized();
  const double f = 0.5 * size / std::tan(0.5 * 0.75);  // ~43 deg field of view
  auto project = [&](const Vec3& X, double* depth) {
    const Vec3 d = X - eye;
    const double z = std::max(1e-6, d.dot(fwd));
    if (depth) *depth = z;
    return cv::Point2d(0.5 * size + f * d.dot(right) / z, 0.5 * size + f * d.dot(down) / z);
  };

  cv::Mat img(size, size, CV_8UC3, cv::Scalar(255, 255, 255));
  // Points, far to near.
  std::vector<double> depth(points.size());
  std::vector<cv::Point2d> pix(points.size());
  for (size_t i = 0; i < points.size(); ++i) pix[i] = project(points[i], &depth[i]);
  std::vector<size_t> order(points.size());
  std::iota(order.begin(), order.end(), 0);
  std::sort(order.begin(), order.end(), [&](size_t a, size_t b) { return depth[a] > depth[b]; });
  const size_t step = std::max<size_t>(1, points.size() / 20000);
  for (size_t k = 0; k < order.size(); k += step) {
    const size_t i = order[k];
    const Vec3 rgb = i < point_rgb.size() ? point_rgb[i] : Vec3(0.5, 0.5, 0.5);
    cv::circle(img, pix[i], 1, Bgr(rgb), -1, cv::LINE_AA);
  }
  // Cameras.
  int legend_y = 20 + 20 * static_cast<int>(1 + std::count(title.begin(), title.end(), '\n')) + 4;
  for (const CameraGlyph& c : cameras) {
    const Vec3 ax = c.R_world_from_cam.col(0), ay = c.R_world_from_cam.col(1), az = c.R_world_from_cam.col(2);
    const Vec3 o = centroid - cam_dist * az;  // image-plane centre, on the optical axis behind the object
    const double h = 0.45 * radius;
    const Vec3 corners[4] = {o - h * ax - h * ay, o + h * ax - h * ay, o + h * ax + h * ay, o - h * ax + h * ay};
    const cv::Scalar col = Bgr(c.rgb);
    for (int k = 0; k < 4; ++k) {
      const cv::Point2d a = project(corners[k], nullptr), b = project(corners[(k + 1) % 4], nullptr);
      if (c.dashed) {
        for (int s = 0; s < 10; s += 2) cv::line(img, a + (b - a) * (s / 10.0), a + (b - a) * ((s + 1) / 10.0), col, 2, cv::LINE_AA);
      } else {
        cv::line(img, a, b, col, 2, cv::LINE_AA);
      }
    }
    // Up marker (the image's -y edge) and the optical axis toward the object.
    cv::line(img, project(o - h * ay, nullptr), project(o - 1.5 * h * ay, nullptr), col, 2, cv::LINE_AA);
    cv::arrowedLine(img, project(o, nullptr), project(o + 0.7 * cam_dist * az, nullptr), col, c.dashed ? 1 : 2, cv::LINE_AA, 0, 0.05);
    cv::rectangle(img, cv::Rect(8, legend_y - 10, 12, 12), col, -1);
    cv::putText(img, c.label + (c.dashed ? " (dashed)" : ""), {26, legend_y}, cv::FONT_HERSHEY_SIMPLEX, 0.45, {0, 0, 0}, 1, cv::LINE_AA);
    legend_y += 18;
  }
  // The title, one line per '\n'.
  int ty = 20;
  for (size_t b = 0; b <= title.size();) {
    const size_t e = std::min(title.find('\n', b), title.size());
    cv::putText(img, title.substr(b, e - b), {8, ty}, cv::FONT_HERSHEY_SIMPLEX, 0.5, {0, 0, 0}, 1, cv::LINE_AA);
    ty += 20;
    b = e + 1;
  }
  if (!cv::imwrite(path, img)) throw std::runtime_error(path + ": cannot write PNG");
}

}  // namespace reflpose
