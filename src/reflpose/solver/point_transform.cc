#include "reflpose/solver/point_transform.h"

#include <Eigen/Dense>

#include <algorithm>
#include <cmath>
#include <random>

namespace reflpose {

void PointResiduals(const std::vector<PixelNormalCorr>& rows, const Mat3& A, std::vector<Vec3>* res) {
  res->clear();
  for (const PixelNormalCorr& c : rows) {
    if (c.HasDepth()) res->push_back(Point1(c) - A * Point2(c));
  }
}

bool MedianOffset(const std::vector<Vec3>& res, Vec3* t, std::vector<double>* scratch) {
  if (res.size() < 4) return false;
  for (int k = 0; k < 3; ++k) {
    scratch->clear();
    for (const Vec3& r : res) scratch->push_back(r[k]);
    std::nth_element(scratch->begin(), scratch->begin() + scratch->size() / 2, scratch->end());
    (*t)[k] = (*scratch)[scratch->size() / 2];
  }
  return true;
}

bool MedianPointOffset(const std::vector<PixelNormalCorr>& rows, const Mat3& A, Vec3* t) {
  std::vector<Vec3> res;
  std::vector<double> scratch;
  PointResiduals(rows, A, &res);
  return MedianOffset(res, t, &scratch);
}

bool FitPointTransform(const std::vector<Vec3>& P1, const std::vector<Vec3>& P2, const std::vector<double>& w, Mat3* A,
                       Vec3* t) {
  // Each output coordinate is an independent 4-parameter affine fit on (P2, 1).
  Eigen::Matrix4d M = Eigen::Matrix4d::Zero();
  Eigen::Matrix<double, 4, 3> b = Eigen::Matrix<double, 4, 3>::Zero();
  int used = 0;
  for (size_t i = 0; i < P1.size(); ++i) {
    const double wi = w.empty() ? 1.0 : w[i];
    if (!(wi > 0.0)) continue;
    const Eigen::Vector4d x(P2[i].x(), P2[i].y(), P2[i].z(), 1.0);
    M += wi * x * x.transpose();
    b += wi * x * P1[i].transpose();
    ++used;
  }
  if (used < 4) return false;
  Eigen::FullPivLU<Eigen::Matrix4d> lu(M);
  if (lu.rank() < 4) return false;
  const Eigen::Matrix<double, 4, 3> X = lu.solve(b);
  *A = X.topRows<3>().transpose();
  *t = X.row(3).transpose();
  return A->allFinite() && t->allFinite() && std::abs(A->determinant()) > 1e-12;
}

PointTransformResult RobustPointTransform(const std::vector<Vec3>& P1, const std::vector<Vec3>& P2,
                                          const PointTransformOptions& o) {
  PointTransformResult r;
  const int n = static_cast<int>(P1.size());
  if (n < 4 || P2.size() != P1.size()) return r;
  auto residual = [&](const Mat3& A, const Vec3& t, int i) { return (P1[i] - A * P2[i] - t).norm(); };
  std::vector<double> w(n, 1.0);
  Mat3 A;
  Vec3 t;
  if (o.iterations > 0) {
    std::mt19937_64 rng(o.seed);
    std::uniform_int_distribution<int> pick(0, n - 1);
    int best = -1;
    std::vector<double> sw(n, 0.0);
    for (int it = 0; it < o.iterations; ++it) {
      int s[4];
      for (int k = 0; k < 4; ++k) {
        s[k] = pick(rng);
        for (int j = 0; j < k; ++j) {
          if (s[j] == s[k]) { --k; break; }
        }
      }
      std::fill(sw.begin(), sw.end(), 0.0);
      for (int k : s) sw[k] = 1.0;
      Mat3 As;
      Vec3 ts;
      if (!FitPointTransform(P1, P2, sw, &As, &ts) || As.determinant() <= 0.0) continue;
      int c = 0;
      for (int i = 0; i < n; ++i) c += residual(As, ts, i) < o.threshold_px;
      if (c > best) {
        best = c;
        A = As;
        t = ts;
      }
    }
    if (best < 4) return r;
    for (int i = 0; i < n; ++i) w[i] = residual(A, t, i) < o.threshold_px ? 1.0 : 0.0;
  }
  if (!FitPointTransform(P1, P2, w, &A, &t)) return r;
  for (int round = 0; round < o.irls_rounds; ++round) {
    for (int i = 0; i < n; ++i) {
      const double e = residual(A, t, i);
      const bool in = o.iterations <= 0 || e < 2.0 * o.threshold_px;
      w[i] = in ? (e <= o.huber_px ? 1.0 : o.huber_px / e) : 0.0;
    }
    if (!FitPointTransform(P1, P2, w, &A, &t)) return r;
  }
  r.ok = true;
  r.A = A;
  r.t = t;
  r.inliers.assign(n, 0);
  double ss = 0.0;
  for (int i = 0; i < n; ++i) {
    const double e = residual(A, t, i);
    if (e < o.threshold_px) {
      r.inliers[i] = 1;
      ++r.num_inliers;
      ss += e * e;
    }
  }
  r.rms = r.num_inliers ? std::sqrt(ss / r.num_inliers) : 0.0;
  return r;
}

}  // namespace reflpose
