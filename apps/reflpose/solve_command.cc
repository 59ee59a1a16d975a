// `reflpose solve --corrs FILE.corrs.json --out pose.json`
#include <cstdio>
#include <memory>

#include "commands.h"
#include "reflpose/core/rotation.h"
#include "reflpose/io/corrs_io.h"
#include "reflpose/io/json_util.h"
#include "reflpose/io/pose_io.h"
#include "reflpose/solver/no_rm.h"
#include "reflpose/solver/two_step.h"

namespace reflpose::cli {
namespace {

struct SolveArgs {
  std::string corrs, out, method = "full";
  bool force = false, no_joint = false, quiet = false, rerun_step1 = false;
  uint64_t seed = 0;
  int iterations = 1000;
  double t_pixel = 5.0, t_normal = 20.0, t_reflection = 10.0, t_depth = 4.0;
  std::vector<double> principal;
  double pixels_per_unit = 0.0;
};

void RunSolve(const SolveArgs& a) {
  CheckOutputFile(a.out, a.force);
  const CorrespondenceFile f = ReadCorrespondenceFile(a.corrs);
  const std::string bad = ValidateCorrespondences(f.corrs);
  if (!bad.empty()) throw CommandError(a.corrs + ": " + bad);
  if (f.corrs.pixel_normal.size() < 4) {
    throw CommandError(a.corrs + ": " + std::to_string(f.corrs.pixel_normal.size()) +
                       " pixel_normal rows; the solver needs at least 4");
  }
  SolverOptions opt;
  opt.step1.ransac.seed = a.seed;
  opt.step1.ransac.max_iterations = a.iterations;
  opt.step1.ransac.min_iterations = std::min(opt.step1.ransac.min_iterations, a.iterations);
  opt.step1.pixel_threshold_px = a.t_pixel;
  opt.step1.normal_threshold_deg = a.t_normal;
  opt.step1.depth_threshold_px = a.t_depth;
  opt.step2.reflection_threshold_deg = a.t_reflection;
  opt.joint.enabled = !a.no_joint;
  if (f.principal_point) {
    opt.principal_u = f.principal_point->x();
    opt.principal_v = f.principal_point->y();
  }
  if (a.principal.size() == 2) {
    opt.principal_u = a.principal[0];
    opt.principal_v = a.principal[1];
  }
  if (f.pixels_per_unit) opt.pixels_per_unit = *f.pixels_per_unit;
  if (a.pixels_per_unit > 0.0) opt.pixels_per_unit = a.pixels_per_unit;
  const std::string bad_opt = opt.Check();
  if (!bad_opt.empty()) throw CommandError("invalid option: " + bad_opt);

  if (a.method == "no-rm") {
    const NoRmResult r = SolveNoRm(f.corrs, opt.step1);
    if (!r.ok) throw CommandError("no-rm baseline failed: too few inliers", 3);
    nlohmann::json j;
    j["method"] = "no-rm";
    j["R21"] = MatToJson(r.R21);
    const EulerZXZ e = RotationToEulerZXZ(r.R21);
    j["euler_zxz_deg"] = {RadToDeg(e.phi), RadToDeg(e.eta), RadToDeg(e.theta)};
    j["gbr1"] = {0.0, 0.0, 1.0};
    j["gbr2"] = {0.0, 0.0, 1.0};
    j["t21"] = {nullptr, nullptr, nullptr};
    j["eta_resolved"] = true;
    j["inliers"] = {{"pixel_normal", r.num_inliers}};
    j["timing_s"] = {{"total", r.time_s}};
    WriteJsonFile(j, a.out);
    if (!a.quiet) std::printf("no-rm: R21 euler zxz [deg] = %.4f %.4f %.4f\n", RadToDeg(e.phi), RadToDeg(e.eta), RadToDeg(e.theta));
    return;
  }

  // A file written by `reflpose match` carries the step-1 model the matcher ended with (refined
  // by the dense step and the RM alignment): continue from it, so that match -> solve gives what
  // the matcher measured, unless asked to run step 1 afresh on the rows.
  const bool from_file = f.step1 && !a.rerun_step1;
  const SolverReport r = from_file ? SolveFromStep1(f.corrs, *f.step1, opt) : SolveRelativePose(f.corrs, opt);
  if (!r.step1_ok) throw CommandError(a.corrs + ": " + r.message, 3);
  nlohmann::json j = PoseReportToJson(r, opt);
  j["method"] = "full";
  WriteJsonFile(j, a.out);
  if (!a.quiet) {
    if (from_file) {
      std::printf("step 1: the file's model (%d of %zu rows its inliers; --rerun-step1 runs RANSAC instead), "
                  "%d/%zu pixel+3D inliers after the solve\n",
                  f.step1->num_inliers, f.corrs.pixel_normal.size(), static_cast<int>(j["inliers"]["pixel_normal"]),
                  f.corrs.pixel_normal.size());
    } else {
      std::printf("step 1: %d/%zu pixel+3D inliers, g1 = %.4f, %d RANSAC samples, %.1f ms\n",
                  static_cast<int>(j["inliers"]["pixel_normal"]), f.corrs.pixel_normal.size(),
                  r.step1.score, r.step1.iterations, 1e3 * r.step1.time_s);
    }
  }
  if (!r.eta_resolved) {
    std::printf("eta NOT resolved (%s). Wrote the step-1 result (G21, phi, theta) to %s "
                "with \"eta_resolved\": false.\n", r.message.c_str(), a.out.c_str());
    if (!f.corrs.reflection.empty()) throw CommandError("could not resolve eta from the reflection correspondences", 3);
    return;
  }
  if (!a.quiet) {
    std::printf("step 2: eta = %.4f deg, %d/%zu reflection inliers, g2 = %.4f, %.1f ms\n",
                RadToDeg(r.step2.eta), static_cast<int>(j["inliers"]["reflection"]),
                f.corrs.reflection.size(), r.step2.score, 1e3 * r.step2.time_s);
    std::printf("R21 euler zxz [deg] = %.4f %.4f %.4f   gbr1 = %.4f %.4f %.4f   gbr2 = %.4f %.4f %.4f\n",
                RadToDeg(r.euler.phi), RadToDeg(r.euler.eta), RadToDeg(r.euler.theta), r.g1.mu,
                r.g1.nu, r.g1.lambda, r.g2.mu, r.g2.nu, r.g2.lambda);
    std::printf("wrote %s (%.1f ms total)\n", a.out.c_str(), 1e3 * r.time_total_s);
  }
}

}  // namespace

void RegisterSolveCommand(CLI::App& app) {
  auto a = std::make_shared<SolveArgs>();
  CLI::App* sub = app.add_subcommand(
      "solve", "Two-step relative pose from a correspondence file (pixel+3D and reflection rows)");
  sub->add_option("--corrs", a->corrs, "input correspondence file (*.corrs.json)")->required();
  sub->add_option("--out", a->out, "output pose file (pose.json)")->required();
  sub->add_flag("--force", a->force, "overwrite --out if it exists");
  sub->add_option("--method", a->method, "full (two-step + joint refinement) or no-rm (ignore GBR, eq. 3)")
      ->check(CLI::IsMember({"full", "no-rm"}))->capture_default_str();
  sub->add_option("--seed", a->seed, "RANSAC seed")->capture_default_str();
  sub->add_option("--iterations", a->iterations, "max step-1 RANSAC samples")->check(kPositive)->capture_default_str();
  sub->add_option("--pixel-threshold", a->t_pixel, "T_I [px]")->check(kPositive)->capture_default_str();
  sub->add_option("--normal-threshold", a->t_normal, "T_N [deg]")->check(kPositive)->capture_default_str();
  sub->add_option("--reflection-threshold", a->t_reflection, "T_R [deg]")->check(kPositive)->capture_default_str();
  sub->add_option("--depth-threshold", a->t_depth, "T_D [px] of the rows' depths (\"pixel_normal_depth\"); 0 ignores them")
      ->check(kNonNegative)->capture_default_str();
  sub->add_flag("--no-joint", a->no_joint, "skip the final joint refinement (paper's plain two-step)");
  sub->add_option("--principal-point", a->principal, "cu cv [px] for the translation (default: file's, else 0 0)")->expected(2);
  sub->add_option("--pixels-per-unit", a->pixels_per_unit, "orthographic scale for t21 (default: file's, else 1 = pixels)")->check(kPositive);
  sub->add_flag("--quiet", a->quiet, "print nothing on success");
  sub->add_flag("--rerun-step1", a->rerun_step1, "run step 1 (RANSAC) on the rows even when the file carries a step-1 model (\"step1\", written by `reflpose match`)");
  sub->callback([a]() { RunSolve(*a); });
}

}  // namespace reflpose::cli
