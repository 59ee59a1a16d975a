#include "reflpose/shape/shape_metrics.h"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <stdexcept>
#include <vector>

#include "reflpose/core/gbr.h"

namespace reflpose {
namespace {

struct NormalPair {
  Vec3 p, g;
};

std::vector<NormalPair> Collect(const Image& pred, const Image& gt, const Image& mask) {
  if (pred.width != gt.width || pred.height != gt.height || mask.width != gt.width || mask.height != gt.height ||
      pred.channels < 3 || gt.channels < 3) {
    throw std::invalid_argument("normal maps and mask must share one size");
  }
  std::vector<NormalPair> v;
  for (int y = 0; y < gt.height; ++y)
    for (int x = 0; x < gt.width; ++x) {
      if (!(mask.at(x, y) > 0.5f)) continue;
      const Vec3 p(pred.at(x, y, 0), pred.at(x, y, 1), pred.at(x, y, 2));
      const Vec3 g(gt.at(x, y, 0), gt.at(x, y, 1), gt.at(x, y, 2));
      if (!(p.norm() > 1e-6) || !(g.norm() > 1e-6)) continue;
      v.push_back({p.normalized(), g.normalized()});
    }
  if (v.empty()) throw std::invalid_argument("no object pixel with both normals");
  return v;
}

double Cost(const std::vector<NormalPair>& v, const Gbr& g) {
  double c = 0.0;
  for (const auto& q : v) c += (GbrUndistort(q.p, g) - q.g).squaredNorm();
  return c;
}

}  // namespace

Gbr FitGbr(const Image& pred, const Image& gt, const Image& mask, const GbrFitBounds& b) {
  const std::vector<NormalPair> v = Collect(pred, gt, mask);
  const double lmin = std::exp(-b.max_abs_log_lambda), lmax = std::exp(b.max_abs_log_lambda);
  auto project = [&](Gbr g) {
    g.mu = std::clamp(g.mu, -b.max_abs_mu_nu, b.max_abs_mu_nu);
    g.nu = std::clamp(g.nu, -b.max_abs_mu_nu, b.max_abs_mu_nu);
    g.lambda = std::clamp(g.lambda, lmin, lmax);
    return g;
  };
  // cross(gt, G^T p) = 0 with G^T p = (px + mu pz, py + nu pz, lambda pz): linear in x.
  Eigen::Matrix3d A = Eigen::Matrix3d::Zero();
  Eigen::Vector3d rhs = Eigen::Vector3d::Zero();
  auto add = [&](const Eigen::Vector3d& row, double b) {
    A += row * row.transpose();
    rhs += row * b;
  };
  for (const auto& q : v) {
    const Vec3& p = q.p;
    const Vec3& g = q.g;
    add(Eigen::Vector3d(0.0, -g.z() * p.z(), g.y() * p.z()), g.z() * p.y());
    add(Eigen::Vector3d(g.z() * p.z(), 0.0, -g.x() * p.z()), -g.z() * p.x());
    add(Eigen::Vector3d(-g.y() * p.z(), g.x() * p.z(), 0.0), g.y() * p.x() - g.x() * p.y());
  }
  Eigen::Vector3d x = A.ldlt().solve(rhs);
  Gbr best{0.0, 0.0, 1.0};
  if (x.allFinite() && x.z() > 0.0) best = project(Gbr{x.x(), x.y(), x.z()});
  if (Cost(v, Gbr{0.0, 0.0, 1.0}) < Cost(v, best)) best = Gbr{0.0, 0.0, 1.0};
  // Damped Gauss-Newton on the 3 parameters with numeric derivatives.
  double cost = Cost(v, best), damping = 1e-3;
  for (int it = 0; it < 30; ++it) {
    Eigen::Matrix3d JtJ = Eigen::Matrix3d::Zero();
    Eigen::Vector3d Jtr = Eigen::Vector3d::Zero();
    const double h = 1e-6;
    for (const auto& q : v) {
      const Vec3 r0 = GbrUndistort(q.p, best) - q.g;
      Eigen::Matrix3d J;
      for (int k = 0; k < 3; ++k) {
        Gbr g = best;
        (k == 0 ? g.mu : k == 1 ? g.nu : g.lambda) += h;
        J.col(k) = (GbrUndistort(q.p, g) - q.g - r0) / h;
      }
      JtJ += J.transpose() * J;
      Jtr += J.transpose() * r0;
    }
    bool improved = false;
    for (int tries = 0; tries < 8 && !improved; ++tries) {
      const Eigen::Vector3d d = -(JtJ + damping * Eigen::Matrix3d(JtJ.diagonal().asDiagonal())).ldlt().solve(Jtr);
      const Gbr g = project(Gbr{best.mu + d.x(), best.nu + d.y(), best.lambda + d.z()});
      const double c = Cost(v, g);
      if (c < cost) {
        improved = std::abs(cost - c) > 1e-12 * std::max(1.0, cost);
        best = g;
        cost = c;
        damping = std::max(1e-9, damping * 0.3);
        if (!improved) return best;
        break;
      }
      damping *= 10.0;
    }
    if (!improved) break;
  }
  return best;
}

double MeanAngularErrorDeg(const Image& pred, const Image& gt, const Image& mask, const Gbr* undistort) {
  const std::vector<NormalPair> v = Collect(pred, gt, mask);
  double sum = 0.0;
  for (const auto& q : v) {
    const Vec3 p = undistort ? GbrUndistort(q.p, *undistort) : q.p;
    sum += std::acos(std::clamp(p.dot(q.g), -1.0, 1.0));
  }
  return sum / v.size() * 180.0 / M_PI;
}

double RmRelativeError(const RmGrid& pred, const RmGrid& ref, float min_confidence) {
  if (pred.layout != ref.layout || pred.size() != ref.size()) {
    throw std::invalid_argument("RM error: grids must share layout and size");
  }
  double num = 0.0, den = 0.0;
  const int s = ref.size();
  for (int i = 0; i < s; ++i)
    for (int j = 0; j < s; ++j) {
      if (!ref.InDisk(i, j) || ref.confidence.at(j, i) < min_confidence) continue;
      for (int c = 0; c < 3; ++c) {
        num += std::abs(pred.rgb.at(j, i, c) - ref.rgb.at(j, i, c));
        den += std::abs(ref.rgb.at(j, i, c));
      }
    }
  return den > 0 ? num / den : -1.0;
}

}  // namespace reflpose
