// `reflpose demo`: renders a two-view pair of a shiny bunny from registry-installed assets
// (glmark2-data's bunny, a blender-data HDRI; scripts/setup.sh installs both), runs the
// full `reflpose estimate` pipeline on the two images and masks only, and prints the error
// against the rendered ground truth and where the outputs are. `--synthetic` runs the
// older solver-only demo (seeded synthetic correspondences).
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>

#include <nlohmann/json.hpp>

#include "commands.h"
#include "estimate_args.h"
#include "reflpose/core/rotation.h"
#include "reflpose/pipeline/estimate_output.h"
#include "reflpose/render/pair_io.h"
#include "reflpose/render/scene_spec.h"
#include "reflpose/solver/synthetic.h"
#include "reflpose/solver/two_step.h"

#ifndef REFLPOSE_SOURCE_DIR
#define REFLPOSE_SOURCE_DIR "."
#endif

namespace reflpose::cli {
namespace {

struct DemoArgs {
  uint64_t seed = 2024;
  std::string out = "reflpose_demo";
  std::string mesh = "/usr/share/glmark2/models/bunny.obj";
  std::string hdri = "/usr/share/blender/datafiles/studiolights/world/forest.exr";
  int resolution = 256;
  EstimateCliArgs common;  // the estimate's options (its seed is --seed)
  bool synthetic = false, force = false;
};

void PrintPose(const char* label, const Mat3& R, const Gbr& g1, const Gbr& g2) {
  const EulerZXZ e = RotationToEulerZXZ(R);
  std::printf("%-10s euler zxz [deg] = (%8.3f, %8.3f, %8.3f)  gbr1 = (%6.3f, %6.3f, %6.3f)  gbr2 = (%6.3f, %6.3f, %6.3f)\n",
              label, RadToDeg(e.phi), RadToDeg(e.eta), RadToDeg(e.theta), g1.mu, g1.nu, g1.lambda,
              g2.mu, g2.nu, g2.lambda);
}

void RunSyntheticDemo(uint64_t seed) {
  const SyntheticOptions o = RealisticSyntheticOptions();
  std::printf("reflpose demo --synthetic: the solver alone on synthetic correspondences\n");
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

void RunDemo(const DemoArgs& a) {
  if (a.synthetic) return RunSyntheticDemo(a.seed);
  namespace fs = std::filesystem;
  for (const std::string& f : {a.mesh, a.hdri}) {
    if (!fs::exists(f)) throw CommandError(f + " not found: install Debian's glmark2-data and blender-data (scripts/setup.sh does)");
  }
  EstimateCliArgs common = a.common;
  common.seed = a.seed;
  const EstimateOptions o = MakeEstimateOptions(common);
  // A directory of an earlier demo run (demo.json inside) is ours to overwrite.
  PrepareOutputDir(a.out, a.force || fs::exists(a.out + "/demo.json"));
  fs::create_directories(a.out + "/pair");

  // The scene: a copper bunny under the forest HDRI, 35 deg between the views.
  nlohmann::json spec = {
      {"resolution", a.resolution},
      {"R1", MatrixToJson(EulerZXZToRotation(DegToRad(0.0), DegToRad(100.0), DegToRad(20.0)))},
      {"euler_zxz_deg", {25.0, 35.0, -10.0}},
      {"shape", {{"mesh", a.mesh}, {"up_axis", "y"}}},
      {"environment", {{"file", a.hdri}, {"rotation_z_rad", 0.1 * static_cast<double>(a.seed % 63)}}},
      {"material", {{"type", "conductor"}, {"color", {0.95, 0.64, 0.54}}, {"roughness", 0.15}}},
      {"options", {{"supersampling", 2}, {"rm_resolution", 128}, {"seed", a.seed}}}};
  std::printf("reflpose demo: rendering a %dx%d pair (%s, %s)...\n", a.resolution, a.resolution, a.mesh.c_str(), a.hdri.c_str());
  std::fflush(stdout);
  const Scene scene = SceneFromSpec(spec, SpecContext{});
  const PairRender pr = RenderPair(scene);
  WritePairDirectory(a.out + "/pair", scene, pr);
  std::ofstream(a.out + "/pair/scene.json") << spec.dump(1) << "\n";

  // Estimate from the images and masks only (as `reflpose estimate` reads them).
  const Image im1 = ReadImageLinear(a.out + "/pair/view1.exr"), m1 = ReadMask(a.out + "/pair/mask1.png");
  const Image im2 = ReadImageLinear(a.out + "/pair/view2.exr"), m2 = ReadMask(a.out + "/pair/mask2.png");
  std::printf("estimating from the two images and masks:\n");
  const EstimateResult r = EstimatePose(im1, m1, im2, m2, o, [](const std::string& s) { std::printf("  [estimate] %s\n", s.c_str()); std::fflush(stdout); });
  const std::string est = a.out + "/estimate";
  fs::create_directories(est);
  EstimateOutputOptions out;
  out.gt_R21 = pr.R21;
  const std::vector<std::string> files = WriteEstimateOutputs(r, im1, m1, im2, m2, o, out, est);
  nlohmann::json demo = {{"seed", a.seed}, {"spec", "pair/scene.json"}, {"ok", r.ok}};
  const EulerZXZ gt = RotationToEulerZXZ(pr.R21);
  std::printf("truth      euler zxz [deg] = (%8.3f, %8.3f, %8.3f)\n", RadToDeg(gt.phi), RadToDeg(gt.eta), RadToDeg(gt.theta));
  if (r.ok) {
    const EulerZXZ e = RotationToEulerZXZ(r.R21);
    const double err = RotationErrorDeg(r.R21, pr.R21);
    std::printf("estimate   euler zxz [deg] = (%8.3f, %8.3f, %8.3f)\n", RadToDeg(e.phi), RadToDeg(e.eta), RadToDeg(e.theta));
    std::printf("rotation error: %.2f deg (per round:", err);
    for (const EstimateRound& rr : r.rounds) {
      if (rr.ok) std::printf(" %.2f", RotationErrorDeg(rr.R21, pr.R21));
    }
    std::printf("); %.1f s end to end\n", r.time_total_s);
    demo["rotation_error_deg"] = err;
  } else {
    std::printf("pose not estimated: %s\n", r.message.c_str());
  }
  std::ofstream(a.out + "/demo.json") << demo.dump(1) << "\n";
  std::printf("outputs: %s/estimate (pose.json, matches.png, cameras.png, shape.ply, view*_normal/rm/depth); rendered pair with ground truth: %s/pair\n",
              a.out.c_str(), a.out.c_str());
  if (!r.ok) throw CommandError("demo: pose not estimated", 3);
}

}  // namespace

void RegisterDemoCommand(CLI::App& app) {
  auto a = std::make_shared<DemoArgs>();
  CLI::App* sub = app.add_subcommand("demo", "Render a shiny bunny pair from installed assets, estimate its pose, report the error");
  sub->add_option("--seed", a->seed, "scene and RANSAC seed")->capture_default_str();
  sub->add_option("--out", a->out, "output directory (an earlier demo's is overwritten)")->capture_default_str();
  sub->add_option("--resolution", a->resolution, "image side [px]")->check(CLI::Range(64, 1024))->capture_default_str();
  sub->add_option("--mesh", a->mesh, "mesh (OBJ)")->capture_default_str();
  sub->add_option("--hdri", a->hdri, "environment map (EXR/HDR)")->capture_default_str();
  sub->add_option("--threads", a->common.threads, "torch threads")->check(CLI::Range(1, 256))->capture_default_str();
  sub->add_option("--rounds", a->common.rounds, "joint refinement rounds of the estimate")->check(kNonNegative)->capture_default_str();
  sub->add_flag("--synthetic", a->synthetic, "solver-only demo on synthetic correspondences");
  sub->add_flag("--force", a->force, "write into a non-empty output directory");
  sub->callback([a]() { RunDemo(*a); });
}

}  // namespace reflpose::cli
