// `reflpose match --image1 I1 --mask1 M1 --normal1 N1 --image2 ... --out corrs.json
// [--viz matches.png]`: correspondences from given normal maps (ground truth or any
// external estimator), written as the corrs.json that `reflpose solve` reads.
#include <cstdio>
#include <memory>

#include "commands.h"
#include "estimate_args.h"
#include "reflpose/io/corrs_io.h"
#include "reflpose/io/image_io.h"
#include "reflpose/io/match_viz.h"
#include "reflpose/pipeline/matcher.h"
#include "reflpose/solver/two_step.h"


namespace reflpose::cli {
namespace {

struct MatchArgs {
  std::string image1, mask1, normal1, image2, mask2, normal2, out, viz;
  std::string model_normal = CommittedModel("feature_normal_gbr");
  std::string model_rmap = CommittedModel("feature_rmap_gbr");
  std::string rm_matcher = "align";
  int work_size = 128, threads = 2;
  bool force = false, no_rmap = false, no_step1_depth = false;
  MatcherCliArgs matcher;
};

ViewInput ReadView(const std::string& image, const std::string& mask, const std::string& normal) {
  ViewInput v;
  v.image = ReadImageLinear(image);
  v.mask = ReadMask(mask);
  v.normals = ReadExr(normal);
  return v;
}

void RunMatch(const MatchArgs& a) {
  CheckOutputFile(a.out, a.force);
  if (!a.viz.empty()) CheckOutputFile(a.viz, a.force);
  const ViewInput v1 = ReadView(a.image1, a.mask1, a.normal1);
  const ViewInput v2 = ReadView(a.image2, a.mask2, a.normal2);
  MatchPipelineOptions o;
  o.work_size = a.work_size;
  o.normal_model = a.model_normal;
  o.rmap_model = a.model_rmap;
  o.rm_matcher = a.no_rmap ? "none" : a.rm_matcher;
  o.threads = a.threads;
  ApplyMatcherCliArgs(a.matcher, &o);
  o.integrate_depth = !a.no_step1_depth;
  if (a.no_step1_depth) o.align_solver.step1.depth_threshold_px = 0.0;
  MatchResult r;
  try {
    r = MatchViews(v1, v2, o);
  } catch (const std::invalid_argument& e) {
    throw CommandError(e.what());
  }
  CorrespondenceFile f;
  // The rows and step-1 model the solver starts from (SolverStart: as `bench match --solve`).
  Step1Result start;
  SolverStart(r, o, &f.corrs, &start);
  if (start.ok) f.step1 = start;
  f.principal_point = Vec2(0.5 * v1.image.width, 0.5 * v1.image.height);
  WriteCorrespondenceFile(f, a.out);
  std::printf("crop %.0f ms, RMs %.0f ms, features %.0f ms, matching %.0f ms (step 1 %.0f, RM sweep %.0f, RM refinement %.0f): "
              "%zu pixel+3D, %zu reflection correspondences\n",
              1e3 * r.time_crop_s, 1e3 * r.time_rm_s, 1e3 * r.time_features_s, 1e3 * r.time_match_s, 1e3 * r.time_step1_s,
              1e3 * r.time_sweep_s, 1e3 * r.time_refine_s, f.corrs.pixel_normal.size(), f.corrs.reflection.size());
  if (!r.note.empty()) std::printf("note: %s\n", r.note.c_str());
  if (!a.viz.empty()) {
    // Colour by the solver's consensus: pixel + 3D inliers of the final model (step 1 when
    // eta is not resolved), reflection inliers of step 2. The matcher's step 1 (same default
    // solver options) is reused when it ran.
    std::vector<char> inl, rinl;
    if (r.corrs.pixel_normal.size() >= 4) {
      const SolverReport s = r.step1.ok ? SolveFromStep1(r.corrs, r.step1, o.align_solver) : SolveRelativePose(r.corrs, o.align_solver);
      if (s.step1_ok) inl = s.pixel_normal_inliers;
      if (s.eta_resolved) rinl = s.reflection_inliers;
    }
    MatchPanel pn{r.crop_normals1, r.crop_normals2, true, r.px1, r.px2, inl, "normal maps: pixel + 3D matches"};
    MatchPanel rm{r.rm1.rgb, r.rm2.rgb, false, r.rm_px1, r.rm_px2, rinl, "reflectance maps (reflection layout): reflection matches"};
    WriteMatchesPng({pn, rm}, a.viz);
    std::printf("wrote %s\n", a.viz.c_str());
  }
  std::printf("wrote %s\n", a.out.c_str());
}

}  // namespace

void RegisterMatchCommand(CLI::App& app) {
  auto a = std::make_shared<MatchArgs>();
  CLI::App* sub = app.add_subcommand("match", "Correspondences from two views' images, masks and normal maps");
  sub->add_option("--image1", a->image1, "view-1 image (EXR/HDR linear, PNG/JPEG sRGB)")->required();
  sub->add_option("--mask1", a->mask1, "view-1 mask (PNG, object > 127)")->required();
  sub->add_option("--normal1", a->normal1, "view-1 normal map (EXR, xyz as RGB, camera frame)")->required();
  sub->add_option("--image2", a->image2, "view-2 image")->required();
  sub->add_option("--mask2", a->mask2, "view-2 mask")->required();
  sub->add_option("--normal2", a->normal2, "view-2 normal map")->required();
  sub->add_option("--out", a->out, "output correspondence file")->required();
  sub->add_option("--viz", a->viz, "optional matches.png");
  sub->add_option("--model-normal", a->model_normal, "normal-map feature extractor")->capture_default_str();
  sub->add_option("--rm-matcher", a->rm_matcher, "reflection matches: align (photometric eta sweep after step 1), sift or learned (--model-rmap)")
      ->check(CLI::IsMember({"align", "sift", "learned"}))->capture_default_str();
  sub->add_option("--model-rmap", a->model_rmap, "RM feature extractor (--rm-matcher learned)")->capture_default_str();
  sub->add_flag("--no-rmap", a->no_rmap, "no reflection correspondences (eta stays unresolved)");
  AddMatcherCliOptions(sub, &a->matcher);
  sub->add_flag("--no-step1-depth", a->no_step1_depth,
                "write no depths: rows without the depth integrated from each view's normals (step 1 then uses pixels and normals alone)");
  sub->add_option("--work-size", a->work_size, "working resolution")->check(CLI::Range(32, 512))->capture_default_str();
  sub->add_option("--threads", a->threads, "torch threads")->check(CLI::Range(1, 256))->capture_default_str();
  sub->add_flag("--force", a->force, "overwrite outputs");
  sub->callback([a]() { RunMatch(*a); });
}

}  // namespace reflpose::cli
