#include "reflpose/solver/two_step.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "reflpose/core/gbr.h"
#include "reflpose/core/rotation.h"

namespace reflpose {
namespace {

bool UsableNormal(const Vec3& n) { return n.allFinite() && n.norm() > 1e-9; }

std::string CheckWeights(const std::vector<double>& w, size_t n, const char* name) {
  if (w.empty()) return "";
  if (w.size() != n) {
    return std::string(name) + " has " + std::to_string(w.size()) + " entries for " +
           std::to_string(n) + " correspondences";
  }
  for (size_t i = 0; i < w.size(); ++i) {
    if (!std::isfinite(w[i]) || w[i] < 0.0) {
      return std::string(name) + "[" + std::to_string(i) + "] must be finite and >= 0";
    }
  }
  return "";
}

}  // namespace

std::string ValidateCorrespondences(const Correspondences& corrs) {
  for (size_t i = 0; i < corrs.pixel_normal.size(); ++i) {
    const PixelNormalCorr& c = corrs.pixel_normal[i];
    const std::string at = "pixel_normal row " + std::to_string(i);
    if (!c.uv1.allFinite() || !c.uv2.allFinite()) return at + ": non-finite pixel coordinate";
    if (!UsableNormal(c.n1) || !UsableNormal(c.n2)) return at + ": zero-length or non-finite normal";
  }
  for (size_t i = 0; i < corrs.reflection.size(); ++i) {
    const ReflectionCorr& c = corrs.reflection[i];
    if (!UsableNormal(c.n1) || !UsableNormal(c.n2)) {
      return "reflection row " + std::to_string(i) + ": zero-length or non-finite normal";
    }
  }
  std::string e = CheckWeights(corrs.pixel_normal_weight, corrs.pixel_normal.size(),
                               "pixel_normal_weight");
  if (!e.empty()) return e;
  return CheckWeights(corrs.reflection_weight, corrs.reflection.size(), "reflection_weight");
}

SolverReport SolveRelativePose(const Correspondences& input, const SolverOptions& opt) {
  const auto t0 = std::chrono::steady_clock::now();
  const std::string bad = opt.Check();
  if (!bad.empty()) throw std::invalid_argument("invalid solver options: " + bad);
  SolverReport rep;
  auto finish = [&]() {
    rep.time_total_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    return rep;
  };
  const std::string invalid = ValidateCorrespondences(input);
  if (!invalid.empty()) {
    rep.message = invalid;
    return finish();
  }
  // Normals are directions: work with unit vectors whatever length the caller gave.
  Correspondences corrs = input;
  for (auto& c : corrs.pixel_normal) {
    c.n1.normalize();
    c.n2.normalize();
  }
  for (auto& c : corrs.reflection) {
    c.n1.normalize();
    c.n2.normalize();
  }

  rep.step1 = RunStep1(corrs, opt.step1);
  rep.step1_ok = rep.step1.ok;
  if (!rep.step1_ok) {
    rep.message = "step 1 failed: " + rep.step1.message;
    return finish();
  }
  rep.pixel_normal_inliers = rep.step1.inliers;

  rep.step2 = RunStep2(corrs, rep.step1.model, opt.step2);
  if (!rep.step2.ok) {
    rep.message = "eta not resolved: " + rep.step2.message;
    return finish();
  }
  rep.eta_resolved = true;
  rep.R21 = rep.step2.decomposition.R21;
  rep.euler = EulerZXZ{rep.step1.model.angles.phi, rep.step2.eta, rep.step1.model.angles.theta};
  rep.g1 = rep.step2.decomposition.g1;
  rep.g2 = rep.step2.decomposition.g2;
  rep.reflection_inliers = rep.step2.inliers;

  if (opt.joint.enabled) {
    const auto tj = std::chrono::steady_clock::now();
    JointModel jm{rep.euler, rep.g1, rep.g2, rep.step1.model.offset};
    if (JointRefine(corrs, rep.pixel_normal_inliers, rep.reflection_inliers,
                    opt.step1.pixel_weight, opt.joint, &jm)) {
      const Mat3 R = EulerZXZToRotation(jm.euler);
      // Keep the refinement only if it does not lose consensus in either term.
      std::vector<char> pin, rin;
      Step1Model m1;
      m1.G21 = CombinedTransform(R, jm.g1, jm.g2);
      m1.angles = PhiTheta{jm.euler.phi, jm.euler.theta};
      m1.offset = jm.offset;
      const double s1 = ScoreStep1(corrs, m1, opt.step1.pixel_threshold_px,
                                   DegToRad(opt.step1.normal_threshold_deg), &pin);
      const double s2 = ScoreReflections(corrs, R, jm.g1, jm.g2,
                                         DegToRad(opt.step2.reflection_threshold_deg), &rin);
      const double s2_before =
          ScoreReflections(corrs, rep.R21, rep.g1, rep.g2,
                           DegToRad(opt.step2.reflection_threshold_deg), nullptr);
      if (jm.g1.lambda > 0.0 && jm.g2.lambda > 0.0 && s1 >= 0.99 * rep.step1.score &&
          s2 >= 0.99 * s2_before) {
        rep.joint_refined = true;
        rep.R21 = R;
        rep.euler = jm.euler;
        rep.g1 = jm.g1;
        rep.g2 = jm.g2;
        rep.pixel_normal_inliers = pin;
        rep.reflection_inliers = rin;
      }
    }
    rep.time_joint_s =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - tj).count();
  }
  rep.euler = RotationToEulerZXZ(rep.R21);  // canonical: eta in [0, pi]
  rep.translation =
      EstimateTranslation(corrs.pixel_normal, rep.pixel_normal_inliers, rep.R21,
                          opt.principal_u, opt.principal_v, opt.pixels_per_unit);
  return finish();
}

}  // namespace reflpose
