// `reflpose demo`: the embedded default job. Until the image pipeline lands (issue 6) it
// generates a seeded, realistic synthetic correspondence set (noise and outliers), solves
// it, and prints the ground truth, the estimate and the error.
#include <cstdio>
#include <memory>

#include "commands.h"
#include "reflpose/core/rotation.h"
#include "reflpose/solver/synthetic.h"
#include "reflpose/solver/two_step.h"

namespace reflpose::cli {
namespace {

void PrintPose(const char* label, const Mat3& R, const Gbr& g1, const Gbr& g2) {
  const EulerZXZ e = RotationToEulerZXZ(R);
  std::printf("%-10s euler zxz [deg] = (%8.3f, %8.3f, %8.3f)  gbr1 = (%6.3f, %6.3f, %6.3f)  gbr2 = (%6.3f, %6.3f, %6.3f)\n",
              label, RadToDeg(e.phi), RadToDeg(e.eta), RadToDeg(e.theta), g1.mu, g1.nu, g1.lambda,
              g2.mu, g2.nu, g2.lambda);
}

void RunDemo(uint64_t seed) {
  const SyntheticOptions o = RealisticSyntheticOptions();
  std::printf("reflpose demo (synthetic correspondences; the image pipeline is not built yet)\n");
  std::printf("generating seed %llu: %d pixel+3D (2 deg noise, 1 px, 30%% outliers), %d reflection (2 deg, 50%% outliers)\n",
              static_cast<unsigned long long>(seed), o.num_pixel_normal, o.num_reflection);
  const SyntheticSet s = GenerateSynthetic(o, seed);
  SolverOptions opt;
  opt.step1.ransac.seed = seed;
  const SolverReport r = SolveRelativePose(s.corrs, opt);
  PrintPose("truth", s.R21, s.g1, s.g2);
  if (!r.eta_resolved) throw CommandError("demo solve failed: " + r.message, 3);
  PrintPose("estimate", r.R21, r.g1, r.g2);
  std::printf("rotation error: %.3f deg (two-step only: %.3f deg)   step 1 %.1f ms, step 2 %.1f ms, joint %.1f ms\n",
              RotationErrorDeg(r.R21, s.R21), RotationErrorDeg(r.step2.decomposition.R21, s.R21),
              1e3 * r.step1.time_s, 1e3 * r.step2.time_s, 1e3 * r.time_joint_s);
}

}  // namespace

void RegisterDemoCommand(CLI::App& app) {
  auto seed = std::make_shared<uint64_t>(2024);
  CLI::App* sub = app.add_subcommand("demo", "Run the embedded default job and report the error against ground truth");
  sub->add_option("--seed", *seed, "scene seed")->capture_default_str();
  sub->callback([seed]() { RunDemo(*seed); });
}

}  // namespace reflpose::cli
