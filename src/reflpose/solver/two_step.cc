#include "reflpose/solver/two_step.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <stdexcept>

#include "reflpose/core/gbr.h"
#include "reflpose/core/rotation.h"
#include "reflpose/solver/combined_transform.h"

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

namespace {

// Checks options and input; returns false (message set) when the correspondences are unusable.
bool Prepare(const Correspondences& input, const SolverOptions& opt, SolverReport* rep, Correspondences* corrs) {
  const std::string bad = opt.Check();
  if (!bad.empty()) throw std::invalid_argument("invalid solver options: " + bad);
  const std::string invalid = ValidateCorrespondences(input);
  if (!invalid.empty()) {
    rep->message = invalid;
    return false;
  }
  // Normals are directions: work with unit vectors whatever length the caller gave.
  *corrs = input;
  for (auto& c : corrs->pixel_normal) {
    c.n1.normalize();
    c.n2.normalize();
  }
  for (auto& c : corrs->reflection) {
    c.n1.normalize();
    c.n2.normalize();
  }
  return true;
}

// Step 2, joint refinement and translation after a successful step 1 (rep.step1 set).
void SolveAfterStep1(const Correspondences& corrs, const SolverOptions& opt, SolverReport& rep);

// Validates, then runs body(unit-normal correspondences, report) and times the whole call.
template <typename Body>
SolverReport Timed(const Correspondences& input, const SolverOptions& opt, Body body) {
  const auto t0 = std::chrono::steady_clock::now();
  SolverReport rep;
  Correspondences corrs;
  if (Prepare(input, opt, &rep, &corrs)) body(corrs, rep);
  rep.time_total_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

}  // namespace

SolverReport SolveRelativePose(const Correspondences& input, const SolverOptions& opt) {
  return Timed(input, opt, [&](const Correspondences& corrs, SolverReport& rep) {
    rep.step1 = RunStep1(corrs, opt.step1);
    rep.step1_ok = rep.step1.ok;
    if (!rep.step1_ok) {
      rep.message = "step 1 failed: " + rep.step1.message;
      return;
    }
    SolveAfterStep1(corrs, opt, rep);
  });
}

SolverReport SolveFromStep1(const Correspondences& input, const Step1Result& step1, const SolverOptions& opt) {
  return Timed(input, opt, [&](const Correspondences& corrs, SolverReport& rep) {
    rep.step1 = step1;
    rep.step1_ok = step1.ok;
    if (!rep.step1_ok) {
      rep.message = "step 1 failed: " + step1.message;
      return;
    }
    SolveAfterStep1(corrs, opt, rep);
  });
}

Step1Model Step1ModelFromRotation(const Mat3& R21, const Correspondences& corrs, const std::vector<char>& inliers) {
  Step1Model m;
  m.G21 = R21;
  if (!NormalizeG21(&m.G21, &m.angles)) {  // eta = 0 or 180 deg: phi, theta undefined
    m.G21 = R21;
    const EulerZXZ e = RotationToEulerZXZ(R21);
    m.angles = PhiTheta{e.phi, e.theta};
  }
  double off = 0.0;
  int n = 0;
  for (size_t i = 0; i < corrs.pixel_normal.size(); ++i) {
    if (!inliers.empty() && !(i < inliers.size() && inliers[i])) continue;
    off += PixelResidual(corrs.pixel_normal[i].uv1, corrs.pixel_normal[i].uv2, m.angles.phi, m.angles.theta, 0.0);
    ++n;
  }
  m.offset = n > 0 ? off / n : 0.0;
  return m;
}

SolverReport SolveSeededByRotation(const Correspondences& input, const Mat3& R21_seed, const std::vector<char>& seed_inliers,
                                   const SolverOptions& opt) {
  return Timed(input, opt, [&](const Correspondences& corrs, SolverReport& rep) {
    Step1Result& s1 = rep.step1;
    s1.model = Step1ModelFromRotation(R21_seed, corrs, seed_inliers);
    s1.score = ScoreStep1(corrs, s1.model, opt.step1.pixel_threshold_px, DegToRad(opt.step1.normal_threshold_deg), &s1.inliers,
                          opt.step1.depth_threshold_px);
    s1.ransac_score = s1.score;
    for (char c : s1.inliers) s1.num_inliers += c ? 1 : 0;
    s1.ok = s1.num_inliers >= opt.step1.min_inliers;
    rep.step1_ok = s1.ok;
    if (!s1.ok) {
      s1.message = "the seed rotation has " + std::to_string(s1.num_inliers) + " pixel + 3D inliers";
      rep.message = "seeded step 1 failed: " + s1.message;
      return;
    }
    SolveAfterStep1(corrs, opt, rep);
  });
}

namespace {

void SolveAfterStep1(const Correspondences& corrs, const SolverOptions& opt, SolverReport& rep) {
  rep.pixel_normal_inliers = rep.step1.inliers;

  rep.step2 = RunStep2(corrs, rep.step1.model, opt.step2);
  if (!rep.step2.ok) {
    rep.message = "eta not resolved: " + rep.step2.message;
    return;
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
                                   DegToRad(opt.step1.normal_threshold_deg), &pin, opt.step1.depth_threshold_px);
      const double s2 = ScoreReflections(corrs, R, jm.g1, jm.g2,
                                         DegToRad(opt.step2.reflection_threshold_deg), &rin);
      const double s2_before =
          ScoreReflections(corrs, rep.R21, rep.g1, rep.g2,
                           DegToRad(opt.step2.reflection_threshold_deg), nullptr);
      // ... and stays within the plausible GBRs that step 2 searched (the refinement can
      // otherwise slide into the flat degenerate solution, lambda -> 0, eta -> 0).
      const GbrBounds bounds{opt.step2.max_abs_mu_nu, opt.step2.max_abs_log_lambda};
      if (bounds.Contains(jm.g1) && bounds.Contains(jm.g2) && s1 >= 0.99 * rep.step1.score &&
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
}

}  // namespace

}  // namespace reflpose
