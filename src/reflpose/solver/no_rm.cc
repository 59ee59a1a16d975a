#include "reflpose/solver/no_rm.h"

#include <ceres/ceres.h>

#include "reflpose/solver/ceres_util.h"

#include <Eigen/SVD>
#include <algorithm>
#include <chrono>
#include <optional>

#include "reflpose/core/reflection.h"
#include "reflpose/core/rotation.h"
#include "reflpose/solver/combined_transform.h"
#include "reflpose/solver/ransac.h"

namespace reflpose {
namespace {

struct NoRmModel {
  Mat3 R21;
  EulerZXZ e;
  double offset;
};

// Residuals [pixel_weight * p, n1 - R n2, n2 - R^T n1] over x = (phi, eta, theta, offset).
struct NoRmResidual {
  NoRmResidual(const PixelNormalCorr& c, double w, double pw) : c(c), sw(std::sqrt(w)), pw(pw) {}
  template <typename T>
  bool operator()(const T* x, T* r) const {
    using std::cos;
    using std::sin;
    const Eigen::Matrix<T, 3, 3> R = EulerZXZToRotation<T>(x[0], x[1], x[2]);
    r[0] = T(sw * pw) * (T(c.uv1.x()) * cos(x[0]) + T(c.uv1.y()) * sin(x[0]) -
                         T(c.uv2.x()) * cos(x[2]) - T(c.uv2.y()) * sin(x[2]) - x[3]);
    const Eigen::Matrix<T, 3, 1> a = R * c.n2.cast<T>();
    const Eigen::Matrix<T, 3, 1> b = R.transpose() * c.n1.cast<T>();
    for (int k = 0; k < 3; ++k) {
      r[1 + k] = T(sw) * (T(c.n1(k)) - a(k));
      r[4 + k] = T(sw) * (T(c.n2(k)) - b(k));
    }
    return true;
  }
  PixelNormalCorr c;
  double sw, pw;
};

class NoRmEstimator {
 public:
  using Model = NoRmModel;
  NoRmEstimator(const Correspondences& c, const Step1Options& o) : c_(c), o_(o) {}
  int NumData() const { return static_cast<int>(c_.pixel_normal.size()); }
  int SampleSize() const { return 2; }
  void Estimate(const std::vector<int>& s, std::vector<Model>* models) const {
    std::vector<Vec3> a, b;
    for (int i : s) {
      a.push_back(c_.pixel_normal[i].n1);
      b.push_back(c_.pixel_normal[i].n2);
    }
    const std::optional<Mat3> R = KabschRotation(a, b);
    if (!R) return;
    Model m{*R, RotationToEulerZXZ(*R), 0.0};
    for (int i : s) {
      m.offset += PixelResidual(c_.pixel_normal[i].uv1, c_.pixel_normal[i].uv2, m.e.phi,
                                m.e.theta, 0.0) / s.size();
    }
    models->push_back(m);
  }
  double Score(const Model& m, std::vector<char>* inliers) const {
    const size_t n = c_.pixel_normal.size();
    inliers->assign(n, 0);
    const double tn = DegToRad(o_.normal_threshold_deg), tp = o_.pixel_threshold_px;
    double s = 0.0, ws = 0.0;
    for (size_t i = 0; i < n; ++i) {
      const PixelNormalCorr& c = c_.pixel_normal[i];
      const double w = c_.pixel_normal_weight.empty() ? 1.0 : c_.pixel_normal_weight[i];
      ws += w;
      const double p = std::abs(PixelResidual(c.uv1, c.uv2, m.e.phi, m.e.theta, m.offset));
      const double q = AngleBetween(c.n1, m.R21 * c.n2);
      s += w * std::exp(-p * p / (tp * tp) - 2.0 * q * q / (tn * tn));
      (*inliers)[i] = p < tp && q < tn;
    }
    return ws > 0.0 ? s / ws : 0.0;
  }

 private:
  const Correspondences& c_;
  const Step1Options& o_;
};

}  // namespace

std::optional<Mat3> KabschRotation(const std::vector<Vec3>& a, const std::vector<Vec3>& b) {
  Mat3 H = Mat3::Zero();
  for (size_t i = 0; i < a.size(); ++i) H += a[i] * b[i].transpose();
  Eigen::JacobiSVD<Mat3> svd(H, Eigen::ComputeFullU | Eigen::ComputeFullV);
  if (svd.singularValues()(1) < 1e-12) return std::nullopt;
  Mat3 D = Mat3::Identity();
  D(2, 2) = (svd.matrixU() * svd.matrixV().transpose()).determinant() < 0 ? -1.0 : 1.0;
  return svd.matrixU() * D * svd.matrixV().transpose();
}

NoRmResult SolveNoRm(const Correspondences& corrs, const Step1Options& opt) {
  const auto t0 = std::chrono::steady_clock::now();
  NoRmResult res;
  const NoRmEstimator est(corrs, opt);
  const RansacResult<NoRmModel> r = Ransac(est, opt.ransac);
  if (r.model && r.num_inliers >= 2) {
    double x[4] = {r.model->e.phi, r.model->e.eta, r.model->e.theta, r.model->offset};
    ceres::Problem::Options popt;
    popt.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
    ceres::Problem problem(popt);
    ceres::SoftLOneLoss loss(opt.loss_scale);
    for (size_t i = 0; i < corrs.pixel_normal.size(); ++i) {
      if (!r.inliers[i]) continue;
      problem.AddResidualBlock(new ceres::AutoDiffCostFunction<NoRmResidual, 7, 4>(
                                   new NoRmResidual(corrs.pixel_normal[i],
                                                    1.0 / r.num_inliers, opt.pixel_weight)),
                               &loss, x);
    }
    const bool solved = SolveSmallProblem(&problem, x, 4, opt.refine_max_iterations, 1e-10);
    NoRmModel m = *r.model;
    if (solved) {
      m.e = EulerZXZ{x[0], x[1], x[2]};
      m.R21 = EulerZXZToRotation(m.e);
      m.offset = x[3];
    }
    res.score = est.Score(m, &res.inliers);
    res.R21 = m.R21;
    res.num_inliers = static_cast<int>(std::count(res.inliers.begin(), res.inliers.end(), 1));
    res.ok = res.num_inliers >= opt.min_inliers;
  }
  res.time_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return res;
}

}  // namespace reflpose
