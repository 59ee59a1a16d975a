#include "reflpose/solver/step1.h"

#include <ceres/ceres.h>

#include "reflpose/solver/ceres_util.h"

#include <algorithm>
#include <chrono>
#include <memory>

#include "reflpose/core/gbr.h"
#include "reflpose/core/rotation.h"
#include "reflpose/solver/decomposition.h"
#include "reflpose/solver/point_transform.h"
#include "reflpose/solver/ransac.h"

namespace reflpose {
namespace {

double NowS() {
  using C = std::chrono::steady_clock;
  return std::chrono::duration<double>(C::now().time_since_epoch()).count();
}

class Step1Estimator {
 public:
  using Model = Step1Model;
  Step1Estimator(const Correspondences& c, const Step1Options& o) : c_(c), o_(o) {}
  int NumData() const { return static_cast<int>(c_.pixel_normal.size()); }
  int SampleSize() const { return o_.sample_size; }
  void Estimate(const std::vector<int>& sample, std::vector<Model>* models) const {
    EstimateStep1Models(c_, sample, models, o_.depth_threshold_px > 0.0);
  }
  double Score(const Model& m, std::vector<char>* inliers) const {
    return ScoreStep1(c_, m, o_.pixel_threshold_px, DegToRad(o_.normal_threshold_deg), inliers, o_.depth_threshold_px);
  }

 private:
  const Correspondences& c_;
  const Step1Options& o_;
};

}  // namespace

void EstimateStep1Models(const Correspondences& corrs, const std::vector<int>& sample,
                         std::vector<Step1Model>* models, bool use_depth) {
  std::vector<Vec2> uv1, uv2;
  std::vector<Vec3> n1, n2;
  for (int i : sample) {
    const PixelNormalCorr& c = corrs.pixel_normal[i];
    uv1.push_back(c.uv1);
    uv2.push_back(c.uv2);
    n1.push_back(c.n1);
    n2.push_back(c.n2);
  }
  const std::optional<PhiTheta> seed = SeedPhiThetaFromPixels(uv1, uv2);
  auto add = [&](std::optional<Mat3> G) {
    if (!G) return;
    Step1Model m;
    m.G21 = *G;
    if (!NormalizeG21(&m.G21, &m.angles)) return;
    double off = 0.0;
    for (size_t k = 0; k < uv1.size(); ++k) {
      off += PixelResidual(uv1[k], uv2[k], m.angles.phi, m.angles.theta, 0.0);
    }
    m.offset = off / static_cast<double>(uv1.size());
    models->push_back(m);
  };
  add(EstimateG21Linear(n1, n2));
  if (seed) add(EstimateG21Linear(n1, n2, seed));
  if (use_depth) {
    std::vector<Vec3> P1, P2;
    for (int i : sample) {
      const PixelNormalCorr& c = corrs.pixel_normal[i];
      if (!c.HasDepth()) return;
      P1.push_back(Point1(c));
      P2.push_back(Point2(c));
    }
    Mat3 A;
    Vec3 t;
    if (FitPointTransform(P1, P2, {}, &A, &t) && A.determinant() > 0.0) add(Mat3(A.inverse().transpose()));
  }
}

bool Step1ModelToParams(const Step1Model& m, double gauge_eta, double* x) {
  const std::optional<Decomposition> d =
      DecomposeG21(m.G21, m.angles.phi, gauge_eta, m.angles.theta, 1e6);
  if (!d) return false;
  x[kPhi] = m.angles.phi;
  x[kTheta] = m.angles.theta;
  x[kOffset] = m.offset;
  x[kMu1] = d->g1.mu;
  x[kNu1] = d->g1.nu;
  x[kRho1] = LambdaToRho(d->g1.lambda);
  x[kMu2] = d->g2.mu;
  x[kNu2] = d->g2.nu;
  x[kRho2] = LambdaToRho(d->g2.lambda);
  x[kEta] = gauge_eta;
  return true;
}

bool ParamsToStep1Model(const double* x, Step1Model* m) {
  const ModelMatrices<double> mm = MakeModelMatrices(x);
  Step1Model out;
  out.G21 = mm.G1iT * mm.R21 * mm.G2T;
  if (!NormalizeG21(&out.G21, &out.angles)) return false;
  // NormalizeG21 may return (phi + pi, theta + pi) (eta < 0 branch); the offset flips sign.
  const double dphi = WrapAngle(out.angles.phi - x[kPhi]);
  out.offset = std::abs(dphi) < kPi / 2 ? x[kOffset] : -x[kOffset];
  *m = out;
  return true;
}

bool RefineStep1(const Correspondences& corrs, const std::vector<char>& mask,
                 const Step1Options& opt, Step1Model* m, const Step1ExtraTerms& extra, Vec3* t_out) {
  double x[kNumParams];
  if (!Step1ModelToParams(*m, DegToRad(opt.gauge_eta_deg), x)) return false;
  ceres::Problem::Options popt;
  popt.loss_function_ownership = ceres::DO_NOT_TAKE_OWNERSHIP;
  ceres::Problem problem(popt);
  ceres::SoftLOneLoss loss(opt.loss_scale);
  double wsum = 0.0;
  for (size_t i = 0; i < corrs.pixel_normal.size(); ++i) {
    if (mask[i]) wsum += corrs.pixel_normal_weight.empty() ? 1.0 : corrs.pixel_normal_weight[i];
  }
  if (!(wsum > 0.0)) return false;
  int blocks = 0;
  for (size_t i = 0; i < corrs.pixel_normal.size(); ++i) {
    if (!mask[i]) continue;
    const double w = (corrs.pixel_normal_weight.empty() ? 1.0 : corrs.pixel_normal_weight[i]);
    if (!(w > 0.0)) continue;
    auto* cost = new ceres::AutoDiffCostFunction<PixelNormalResidual, 7, kNumParams>(
        new PixelNormalResidual(corrs.pixel_normal[i], w / wsum, opt.pixel_weight));
    problem.AddResidualBlock(cost, &loss, x);
    ++blocks;
  }
  if (blocks < 4) return false;
  double t[3] = {0.0, 0.0, 0.0};
  std::vector<std::unique_ptr<ceres::LossFunction>> depth_losses;  // the problem does not own losses
  if (opt.depth_threshold_px > 0.0 && opt.depth_weight > 0.0) {
    std::vector<PixelNormalCorr> rows;
    for (size_t i = 0; i < corrs.pixel_normal.size(); ++i) {
      if (mask[i] && corrs.pixel_normal[i].HasDepth()) rows.push_back(corrs.pixel_normal[i]);
    }
    Vec3 t0;
    if (rows.size() >= 4 && MedianPointOffset(rows, PointTransformOfG21(m->G21), &t0)) {
      for (int k = 0; k < 3; ++k) t[k] = t0[k];
      for (size_t i = 0; i < corrs.pixel_normal.size(); ++i) {
        if (!mask[i] || !corrs.pixel_normal[i].HasDepth()) continue;
        const double w = (corrs.pixel_normal_weight.empty() ? 1.0 : corrs.pixel_normal_weight[i]);
        if (!(w > 0.0)) continue;
        auto* cost = new ceres::AutoDiffCostFunction<DepthResidual, 3, kNumParams, 3>(
            new DepthResidual(corrs.pixel_normal[i], w / wsum, opt.depth_weight));
        // Robust beyond T_D / 2 of 3D distance (in the block's residual units).
        depth_losses.push_back(std::make_unique<ceres::SoftLOneLoss>(std::sqrt(w / wsum) * opt.depth_weight * 0.5 * opt.depth_threshold_px));
        problem.AddResidualBlock(cost, depth_losses.back().get(), x, t);
      }
    }
  }
  if (extra) extra(&problem, x, t);
  problem.SetManifold(x, new ceres::SubsetManifold(kNumParams, {kEta}));
  if (!SolveSmallProblem(&problem, x, kNumParams, opt.refine_max_iterations, 1e-12)) return false;
  if (t_out) *t_out = Vec3(t[0], t[1], t[2]);
  return ParamsToStep1Model(x, m);
}

Step1Result RunStep1(const Correspondences& corrs, const Step1Options& opt) {
  const double t0 = NowS();
  Step1Result res;
  const int n = static_cast<int>(corrs.pixel_normal.size());
  if (n < opt.sample_size) {
    res.message = "need at least " + std::to_string(opt.sample_size) +
                  " pixel_normal correspondences, got " + std::to_string(n);
    res.time_s = NowS() - t0;
    return res;
  }
  const Step1Estimator est(corrs, opt);
  RansacOptions ransac = opt.ransac;
  ransac.threads = opt.threads;
  const RansacResult<Step1Model> r = Ransac(est, ransac);
  res.iterations = r.iterations;
  res.num_models = r.num_models;
  if (!r.model) {
    res.message = "no valid G21 hypothesis (degenerate correspondences)";
    res.time_s = NowS() - t0;
    return res;
  }
  res.ransac_score = r.score;
  Step1Model best = *r.model;
  double best_score = r.score;
  std::vector<char> best_inliers = r.inliers;
  for (int round = 0; round < opt.refine_rounds; ++round) {
    if (std::count(best_inliers.begin(), best_inliers.end(), 1) < 4) break;
    Step1Model m = best;
    if (!RefineStep1(corrs, best_inliers, opt, &m)) break;
    std::vector<char> inl;
    const double s = est.Score(m, &inl);
    if (s < best_score) break;  // the refit must not make the consensus worse
    best = m;
    best_score = s;
    best_inliers = inl;
  }
  res.model = best;
  res.score = best_score;
  res.inliers = best_inliers;
  res.num_inliers = static_cast<int>(std::count(best_inliers.begin(), best_inliers.end(), 1));
  res.ok = res.num_inliers >= opt.min_inliers;
  if (!res.ok) {
    res.message = "only " + std::to_string(res.num_inliers) + " step-1 inliers (need " +
                  std::to_string(opt.min_inliers) + ")";
  }
  res.time_s = NowS() - t0;
  return res;
}

}  // namespace reflpose
