#include "reflpose/solver/joint_refine.h"

#include <ceres/ceres.h>

#include "reflpose/solver/ceres_util.h"

#include "reflpose/core/rotation.h"
#include "reflpose/solver/cost_functions.h"

namespace reflpose {
namespace {
double WeightAt(const std::vector<double>& w, size_t i) { return w.empty() ? 1.0 : w[i]; }
}  // namespace

bool JointRefine(const Correspondences& corrs, const std::vector<char>& pixel_inliers,
                 const std::vector<char>& reflection_inliers, double pixel_weight,
                 const JointRefineOptions& opt, JointModel* m) {
  double x[kNumParams];
  x[kPhi] = m->euler.phi;
  x[kTheta] = m->euler.theta;
  x[kEta] = m->euler.eta;
  x[kOffset] = m->offset;
  x[kMu1] = m->g1.mu;
  x[kNu1] = m->g1.nu;
  x[kRho1] = LambdaToRho(m->g1.lambda);
  x[kMu2] = m->g2.mu;
  x[kNu2] = m->g2.nu;
  x[kRho2] = LambdaToRho(m->g2.lambda);

  double wp = 0.0, wr = 0.0;
  for (size_t i = 0; i < pixel_inliers.size(); ++i) {
    if (pixel_inliers[i]) wp += WeightAt(corrs.pixel_normal_weight, i);
  }
  for (size_t i = 0; i < reflection_inliers.size(); ++i) {
    if (reflection_inliers[i]) wr += WeightAt(corrs.reflection_weight, i);
  }
  if (!(wp > 0.0) || !(wr > 0.0)) return false;

  ceres::Problem::Options popt;
  popt.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(popt);
  ceres::SoftLOneLoss loss(opt.loss_scale);
  for (size_t i = 0; i < pixel_inliers.size(); ++i) {
    const double w = WeightAt(corrs.pixel_normal_weight, i);
    if (!pixel_inliers[i] || !(w > 0.0)) continue;
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<PixelNormalResidual, 7, kNumParams>(
            new PixelNormalResidual(corrs.pixel_normal[i], w / wp, pixel_weight)),
        &loss, x);
  }
  for (size_t i = 0; i < reflection_inliers.size(); ++i) {
    const double w = WeightAt(corrs.reflection_weight, i);
    if (!reflection_inliers[i] || !(w > 0.0)) continue;
    problem.AddResidualBlock(
        new ceres::AutoDiffCostFunction<ReflectionResidual, 6, kNumParams>(
            new ReflectionResidual(corrs.reflection[i], opt.reflection_weight * w / wr)),
        &loss, x);
  }
  if (!SolveSmallProblem(&problem, x, kNumParams, opt.max_iterations, 1e-14)) return false;
  m->euler = EulerZXZ{x[kPhi], x[kEta], x[kTheta]};
  m->offset = x[kOffset];
  m->g1 = Gbr{x[kMu1], x[kNu1], kLambdaFloor + std::exp(x[kRho1])};
  m->g2 = Gbr{x[kMu2], x[kNu2], kLambdaFloor + std::exp(x[kRho2])};
  return true;
}

}  // namespace reflpose
