#include "reflpose/solver/options.h"

#include <cmath>

namespace reflpose {
namespace {
bool Positive(double x) { return std::isfinite(x) && x > 0.0; }
}  // namespace

std::string Step1Options::Check() const {
  if (!ransac.Check()) return "step1.ransac: need 1 <= min_iterations <= max_iterations, 0 < confidence < 1, threads >= 1";
  if (sample_size < 4) return "step1.sample_size must be >= 4";
  if (!Positive(pixel_threshold_px)) return "step1.pixel_threshold_px must be > 0";
  if (!Positive(normal_threshold_deg)) return "step1.normal_threshold_deg must be > 0";
  if (!(depth_threshold_px >= 0.0) || !std::isfinite(depth_threshold_px)) return "step1.depth_threshold_px must be >= 0";
  if (!(depth_weight >= 0.0) || !std::isfinite(depth_weight)) return "step1.depth_weight must be >= 0";
  if (!Positive(pixel_weight)) return "step1.pixel_weight must be > 0";
  if (!Positive(loss_scale)) return "step1.loss_scale must be > 0";
  if (refine_rounds < 0 || refine_max_iterations < 1) return "step1.refine_* out of range";
  if (!(gauge_eta_deg > 0.0 && gauge_eta_deg < 180.0)) return "step1.gauge_eta_deg must be in (0, 180)";
  if (min_inliers < 4) return "step1.min_inliers must be >= 4";
  if (threads < 1) return "step1.threads must be >= 1";
  return "";
}

std::string Step2Options::Check() const {
  if (!Positive(reflection_threshold_deg)) return "step2.reflection_threshold_deg must be > 0";
  if (!Positive(coarse_step_deg) || coarse_step_deg > 30.0) return "step2.coarse_step_deg must be in (0, 30]";
  if (num_candidates < 1) return "step2.num_candidates must be >= 1";
  if (!Positive(fine_step_deg) || fine_step_deg > coarse_step_deg) return "step2.fine_step_deg must be in (0, coarse_step_deg]";
  if (!Positive(polish_half_width_deg) || !Positive(polish_tolerance_deg)) return "step2.polish_* must be > 0";
  if (!(sreg_exponent >= 0.0)) return "step2.sreg_exponent must be >= 0";
  if (!Positive(max_recompose_sq_error)) return "step2.max_recompose_sq_error must be > 0";
  if (min_inliers < 1) return "step2.min_inliers must be >= 1";
  if (!Positive(max_abs_mu_nu) || !Positive(max_abs_log_lambda)) return "step2.max_abs_* must be > 0";
  return "";
}

std::string JointRefineOptions::Check() const {
  if (!Positive(loss_scale)) return "joint.loss_scale must be > 0";
  if (max_iterations < 1) return "joint.max_iterations must be >= 1";
  if (!(reflection_weight >= 0.0)) return "joint.reflection_weight must be >= 0";
  return "";
}

std::string SolverOptions::Check() const {
  for (const std::string& e : {step1.Check(), step2.Check(), joint.Check()}) {
    if (!e.empty()) return e;
  }
  if (!std::isfinite(principal_u) || !std::isfinite(principal_v)) return "principal point must be finite";
  if (!Positive(pixels_per_unit)) return "pixels_per_unit must be > 0";
  return "";
}

}  // namespace reflpose
