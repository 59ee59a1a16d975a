#include "reflpose/pipeline/view_warp.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <vector>

namespace reflpose {

namespace {

Vec3 BilinearNormal(const Image& n, const Image& m, double x, double y) {
  // Pixel centres at +0.5; mask pixels only (weights renormalised), then unit length.
  const double fx = x - 0.5, fy = y - 0.5;
  const int x0 = static_cast<int>(std::floor(fx)), y0 = static_cast<int>(std::floor(fy));
  const double ax = fx - x0, ay = fy - y0;
  Vec3 s = Vec3::Zero();
  for (int dy = 0; dy < 2; ++dy)
    for (int dx = 0; dx < 2; ++dx) {
      const int xx = x0 + dx, yy = y0 + dy;
      if (xx < 0 || yy < 0 || xx >= n.width || yy >= n.height || m.at(xx, yy) <= 0.5f) continue;
      const double w = (dx ? ax : 1 - ax) * (dy ? ay : 1 - ay);
      s += w * Vec3(n.at(xx, yy, 0), n.at(xx, yy, 1), n.at(xx, yy, 2));
    }
  const double l = s.norm();
  return l > 1e-12 ? Vec3(s / l) : Vec3(0, 0, -1);
}

}  // namespace

WarpedView WarpViewLinear(const Image& normals, const Image& mask, const Image& depth, const Mat3& A, int out_size,
                          double margin) {
  const int W = normals.width, H = normals.height;
  if (normals.channels != 3 || mask.width != W || mask.height != H || depth.width != W || depth.height != H)
    throw std::invalid_argument("WarpViewLinear: normals, mask and depth must be the same size");
  if (out_size < 8 || !(margin >= 0.0 && margin < 0.5)) throw std::invalid_argument("WarpViewLinear: bad output size");
  if (!(std::abs(A.determinant()) > 1e-9)) throw std::invalid_argument("WarpViewLinear: singular point map");
  const Mat3 Ainv_t = A.inverse().transpose();

  // Points of the mask pixels, centred on their centroid, moved by A.
  std::vector<Vec3> q(size_t(W) * H);
  std::vector<char> in(size_t(W) * H, 0);
  Vec3 c = Vec3::Zero();
  int n_in = 0;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      if (mask.at(x, y) > 0.5f) {
        in[size_t(y) * W + x] = 1;
        c += Vec3(x + 0.5, y + 0.5, depth.at(x, y));
        ++n_in;
      }
  WarpedView out;
  out.normals = Image(out_size, out_size, 3);
  out.mask = Image(out_size, out_size, 1);
  out.source = Image(out_size, out_size, 2);
  if (n_in < 3) return out;
  c /= n_in;
  double lo_x = 1e300, hi_x = -1e300, lo_y = 1e300, hi_y = -1e300;
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x)
      if (in[size_t(y) * W + x]) {
        const Vec3 p = A * (Vec3(x + 0.5, y + 0.5, depth.at(x, y)) - c);
        q[size_t(y) * W + x] = p;
        lo_x = std::min(lo_x, p.x()), hi_x = std::max(hi_x, p.x());
        lo_y = std::min(lo_y, p.y()), hi_y = std::max(hi_y, p.y());
      }
  // Fit the moved points' bounding box into the output crop (as CropView fits the mask).
  const double extent = std::max({hi_x - lo_x, hi_y - lo_y, 1e-9});
  const double s = out_size * (1.0 - 2.0 * margin) / extent;
  const double ox = 0.5 * out_size - s * 0.5 * (lo_x + hi_x), oy = 0.5 * out_size - s * 0.5 * (lo_y + hi_y);
  for (size_t k = 0; k < q.size(); ++k)
    if (in[k]) q[k] = Vec3(s * q[k].x() + ox, s * q[k].y() + oy, q[k].z());

  std::vector<double> zbuf(size_t(out_size) * out_size, std::numeric_limits<double>::infinity());
  // The sign of a source triangle's area in image coordinates; the map keeps it for the
  // front-facing part of the surface (det of the projected Jacobian > 0).
  auto raster = [&](int ia, int ib, int ic, const Vec2& sa, const Vec2& sb, const Vec2& sc) {
    const Vec3 &a = q[ia], &b = q[ib], &cc = q[ic];
    const double area = (b.x() - a.x()) * (cc.y() - a.y()) - (b.y() - a.y()) * (cc.x() - a.x());
    const double src_area = (sb.x() - sa.x()) * (sc.y() - sa.y()) - (sb.y() - sa.y()) * (sc.x() - sa.x());
    if (!(area * src_area > 1e-12)) return;  // turned away (or degenerate)
    const int x0 = std::max(0, static_cast<int>(std::floor(std::min({a.x(), b.x(), cc.x()}) - 0.5)));
    const int x1 = std::min(out_size - 1, static_cast<int>(std::ceil(std::max({a.x(), b.x(), cc.x()}) - 0.5)));
    const int y0 = std::max(0, static_cast<int>(std::floor(std::min({a.y(), b.y(), cc.y()}) - 0.5)));
    const int y1 = std::min(out_size - 1, static_cast<int>(std::ceil(std::max({a.y(), b.y(), cc.y()}) - 0.5)));
    for (int y = y0; y <= y1; ++y)
      for (int x = x0; x <= x1; ++x) {
        const double px = x + 0.5, py = y + 0.5;
        const double w0 = ((b.x() - px) * (cc.y() - py) - (b.y() - py) * (cc.x() - px)) / area;
        const double w1 = ((cc.x() - px) * (a.y() - py) - (cc.y() - py) * (a.x() - px)) / area;
        const double w2 = 1.0 - w0 - w1;
        if (w0 < -1e-9 || w1 < -1e-9 || w2 < -1e-9) continue;
        const double z = w0 * a.z() + w1 * b.z() + w2 * cc.z();
        const size_t k = size_t(y) * out_size + x;
        if (!(z < zbuf[k])) continue;
        zbuf[k] = z;
        const Vec2 src = w0 * sa + w1 * sb + w2 * sc;
        out.source.at(x, y, 0) = static_cast<float>(src.x());
        out.source.at(x, y, 1) = static_cast<float>(src.y());
        out.mask.at(x, y) = 1.0f;
      }
  };
  for (int y = 0; y + 1 < H; ++y)
    for (int x = 0; x + 1 < W; ++x) {
      const int i00 = y * W + x, i10 = i00 + 1, i01 = i00 + W, i11 = i01 + 1;
      const Vec2 s00(x + 0.5, y + 0.5), s10(x + 1.5, y + 0.5), s01(x + 0.5, y + 1.5), s11(x + 1.5, y + 1.5);
      if (in[i00] && in[i10] && in[i01]) raster(i00, i10, i01, s00, s10, s01);
      if (in[i10] && in[i11] && in[i01]) raster(i10, i11, i01, s10, s11, s01);
      if (in[i00] && in[i10] && in[i11] && !in[i01]) raster(i00, i10, i11, s00, s10, s11);
      if (in[i00] && in[i11] && in[i01] && !in[i10]) raster(i00, i11, i01, s00, s11, s01);
    }
  for (int y = 0; y < out_size; ++y)
    for (int x = 0; x < out_size; ++x) {
      if (out.mask.at(x, y) <= 0.5f) continue;
      const Vec3 n = (Ainv_t * BilinearNormal(normals, mask, out.source.at(x, y, 0), out.source.at(x, y, 1))).normalized();
      for (int ch = 0; ch < 3; ++ch) out.normals.at(x, y, ch) = static_cast<float>(n(ch));
      ++out.covered;
    }
  return out;
}

std::vector<Mat3> TiltWarpCandidates(const std::vector<double>& tilts_deg, int axes) {
  std::vector<Mat3> out;
  for (double t : tilts_deg)
    for (int k = 0; k < axes; ++k) {
      const double a = 2.0 * M_PI * k / axes;
      const Mat3 Rz = Eigen::AngleAxisd(a, Vec3::UnitZ()).toRotationMatrix();
      out.push_back(Rz * Eigen::AngleAxisd(t * M_PI / 180.0, Vec3::UnitX()).toRotationMatrix() * Rz.transpose());
    }
  return out;
}

}  // namespace reflpose
