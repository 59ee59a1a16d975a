#include "reflpose/shape/integrate.h"

#include <Eigen/Sparse>
#include <Eigen/SparseCholesky>

#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

namespace reflpose {

std::string IntegrateOptions::Check() const {
  if (!(max_slope > 0.0) || !std::isfinite(max_slope)) return "max_slope must be positive";
  if (robust_iterations < 0 || robust_iterations > 100) return "robust_iterations must be in [0, 100]";
  if (!(robust_scale > 0.0) || !std::isfinite(robust_scale)) return "robust_scale must be positive";
  return "";
}

Image IntegrateNormals(const Image& normals, const Image& mask, const IntegrateOptions& o) {
  if (const std::string e = o.Check(); !e.empty()) throw std::invalid_argument("IntegrateNormals: " + e);
  if (normals.channels != 3 || mask.channels != 1 || normals.width != mask.width || normals.height != mask.height) {
    throw std::invalid_argument("IntegrateNormals: need an H x W x 3 normal map and an H x W x 1 mask of the same size");
  }
  const int W = normals.width, H = normals.height;
  auto inside = [&](int x, int y) { return mask.at(x, y) > 0.5f && normals.at(x, y, 2) < -1e-6f; };
  // Connected regions (4-neighbours) by flood fill.
  std::vector<int> region(size_t(W) * H, -1);
  std::vector<std::vector<int>> members;
  for (int y = 0; y < H; ++y) {
    for (int x = 0; x < W; ++x) {
      if (!inside(x, y) || region[size_t(y) * W + x] >= 0) continue;
      const int id = static_cast<int>(members.size());
      members.emplace_back();
      std::vector<int> stack = {y * W + x};
      region[size_t(y) * W + x] = id;
      while (!stack.empty()) {
        const int p = stack.back();
        stack.pop_back();
        members[id].push_back(p);
        const int px = p % W, py = p / W;
        const int nx[4] = {px - 1, px + 1, px, px}, ny[4] = {py, py, py - 1, py + 1};
        for (int k = 0; k < 4; ++k) {
          if (nx[k] < 0 || ny[k] < 0 || nx[k] >= W || ny[k] >= H) continue;
          const size_t q = size_t(ny[k]) * W + nx[k];
          if (region[q] < 0 && inside(nx[k], ny[k])) {
            region[q] = id;
            stack.push_back(static_cast<int>(q));
          }
        }
      }
    }
  }
  auto slope = [&](int x, int y, int c) {
    const double g = -normals.at(x, y, c) / normals.at(x, y, 2);
    return std::clamp(g, -o.max_slope, o.max_slope);
  };
  Image depth(W, H, 1, 0.0f);
  for (const std::vector<int>& pix : members) {
    const int n = static_cast<int>(pix.size());
    if (n == 1) continue;
    // One difference row per 4-neighbour pair inside the region: z_j - z_i = g, weight w.
    struct Row { int i, j; double g, w; };
    std::vector<Row> rows;
    std::vector<int> sorted = pix;
    std::sort(sorted.begin(), sorted.end());
    const std::vector<int>& sp = sorted;
    auto lidx = [&](int x, int y) {
      return static_cast<int>(std::lower_bound(sp.begin(), sp.end(), y * W + x) - sp.begin());
    };
    for (int i = 0; i < n; ++i) {
      const int x = sp[i] % W, y = sp[i] / W;
      for (int dir = 0; dir < 2; ++dir) {
        const int qx = x + (dir == 0), qy = y + (dir == 1);
        if (qx >= W || qy >= H || !inside(qx, qy)) continue;
        rows.push_back({i, lidx(qx, qy), 0.5 * (slope(x, y, dir) + slope(qx, qy, dir)),
                        std::min(-normals.at(x, y, 2), -normals.at(qx, qy, 2))});
      }
    }
    std::vector<double> robust(rows.size(), 1.0);
    Eigen::VectorXd z;
    Eigen::SimplicialLDLT<Eigen::SparseMatrix<double>> solver;
    bool ok = true;
    for (int it = 0; it <= o.robust_iterations; ++it) {
      if (it > 0) {
        for (size_t k = 0; k < rows.size(); ++k) {
          const double r = std::abs(z[rows[k].j] - z[rows[k].i] - rows[k].g);
          robust[k] = o.robust_cauchy ? 1.0 / (1.0 + (r / o.robust_scale) * (r / o.robust_scale)) : (r > o.robust_scale ? o.robust_scale / r : 1.0);
        }
      }
      std::vector<Eigen::Triplet<double>> trip;
      trip.reserve(4 * rows.size() + n);
      Eigen::VectorXd rhs = Eigen::VectorXd::Zero(n);
      for (size_t k = 0; k < rows.size(); ++k) {
        const Row& r = rows[k];
        const double w = r.w * robust[k];
        // w (z_j - z_i - g)^2: normal equations of one difference row.
        trip.emplace_back(r.i, r.i, w);
        trip.emplace_back(r.j, r.j, w);
        trip.emplace_back(r.i, r.j, -w);
        trip.emplace_back(r.j, r.i, -w);
        rhs[r.i] -= w * r.g;
        rhs[r.j] += w * r.g;
      }
      // Gauge: a tiny pull of every pixel toward 0 (the region's mean ends near 0).
      for (int i = 0; i < n; ++i) trip.emplace_back(i, i, 1e-8);
      Eigen::SparseMatrix<double> A(n, n);
      A.setFromTriplets(trip.begin(), trip.end());
      // The sparsity pattern is the same every iteration: analyse once.
      if (it == 0) solver.analyzePattern(A);
      solver.factorize(A);
      if (solver.info() != Eigen::Success) { ok = false; break; }
      Eigen::VectorXd zn = solver.solve(rhs);
      if (solver.info() != Eigen::Success) { ok = false; break; }
      z = std::move(zn);
    }
    if (!ok && z.size() != n) continue;
    z.array() -= z.mean();
    for (int i = 0; i < n; ++i) depth.at(sp[i] % W, sp[i] / W) = static_cast<float>(z[i]);
  }
  return depth;
}

bool SampleMaskedDepth(const Image& depth, const Image& mask, double x, double y, double* z) {
  const int x0 = static_cast<int>(std::floor(x - 0.5)), y0 = static_cast<int>(std::floor(y - 0.5));
  const double fx = x - 0.5 - x0, fy = y - 0.5 - y0;
  double sw = 0.0, sz = 0.0;
  for (int dy = 0; dy <= 1; ++dy) {
    for (int dx = 0; dx <= 1; ++dx) {
      const int xx = x0 + dx, yy = y0 + dy;
      if (xx < 0 || yy < 0 || xx >= depth.width || yy >= depth.height || !(mask.at(xx, yy) > 0.5f)) continue;
      const double w = (dx ? fx : 1 - fx) * (dy ? fy : 1 - fy) + 1e-9;
      sw += w;
      sz += w * depth.at(xx, yy);
    }
  }
  if (sw <= 0.0) return false;
  *z = sz / sw;
  return true;
}

}  // namespace reflpose
