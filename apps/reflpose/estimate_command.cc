// `reflpose estimate --image1 I1 --mask1 M1 --image2 I2 --mask2 M2 --out DIR`: relative
// camera pose and shape from two images of a shiny object (issue 6): single view, matching,
// the two-step solver and joint refinement rounds; pose.json, maps, matches.png,
// cameras.png and shape.ply in DIR.
#include <cstdio>
#include <filesystem>
#include <memory>

#include "commands.h"
#include "estimate_args.h"
#include "reflpose/core/rotation.h"
#include "reflpose/io/image_io.h"
#include "reflpose/pipeline/estimate_output.h"

#ifndef REFLPOSE_SOURCE_DIR
#define REFLPOSE_SOURCE_DIR "."
#endif

namespace reflpose::cli {
namespace {

struct EstimateArgs {
  std::string image1, mask1, image2, mask2, out;
  EstimateCliArgs common;
  std::string rm_matcher = "align";
  int work_size = 128;
  bool force = false, no_rm = false, no_depth = false;
};

void RunEstimate(const EstimateArgs& a) {
  EstimateOptions o = MakeEstimateOptions(a.common);
  o.matcher.rm_matcher = a.rm_matcher;
  o.single_view.work_size = o.matcher.work_size = a.work_size;
  o.use_rm = !a.no_rm;
  const std::string bad = o.Check();
  if (!bad.empty()) throw CommandError("invalid option: " + bad);
  const Image image1 = ReadImageLinear(a.image1), mask1 = ReadMask(a.mask1);
  const Image image2 = ReadImageLinear(a.image2), mask2 = ReadMask(a.mask2);
  // Everything checkable is checked before the output directory is touched.
  try {
    ValidateViewInput(ViewInput{image1, mask1, Image()}, "view 1 (" + a.image1 + ")", o.single_view.min_mask_pixels, false);
    ValidateViewInput(ViewInput{image2, mask2, Image()}, "view 2 (" + a.image2 + ")", o.single_view.min_mask_pixels, false);
  } catch (const std::invalid_argument& e) {
    throw CommandError(e.what());
  }
  PrepareOutputDir(a.out, a.force);
  std::fprintf(stderr, "estimate: view 1 %dx%d, view 2 %dx%d, working size %d, %d joint round(s)%s\n", image1.width, image1.height,
               image2.width, image2.height, a.work_size, a.common.rounds, a.no_rm ? ", w/o RM" : "");
  EstimateResult r;
  try {
    r = EstimatePose(image1, mask1, image2, mask2, o, [](const std::string& s) { std::fprintf(stderr, "[estimate] %s\n", s.c_str()); });
  } catch (const std::invalid_argument& e) {
    throw CommandError(e.what());
  }
  EstimateOutputOptions out;
  out.integrate = !a.no_depth;
  std::fprintf(stderr, "[estimate] writing outputs%s\n", out.integrate ? " (depth-grid fits of both views)" : "");
  const std::vector<std::string> files = WriteEstimateOutputs(r, image1, mask1, image2, mask2, o, out, a.out);
  if (r.ok) {
    const EulerZXZ e = RotationToEulerZXZ(r.R21);
    std::printf("R21 euler zxz = (%.2f, %.2f, %.2f) deg", RadToDeg(e.phi), RadToDeg(e.eta), RadToDeg(e.theta));
    if (o.use_rm) std::printf(", gbr1 = (%.3f, %.3f, %.3f), gbr2 = (%.3f, %.3f, %.3f)", r.g1.mu, r.g1.nu, r.g1.lambda, r.g2.mu, r.g2.nu, r.g2.lambda);
    std::printf("; %.1f s total (single view %.1f, match %.1f, solve %.1f, joint %.1f)\n", r.time_total_s, r.time_single_view_s,
                r.time_match_s, r.time_solve_s, r.time_joint_s);
    if (!r.message.empty()) std::printf("note: %s\n", r.message.c_str());
  }
  std::printf("wrote %zu files to %s (pose.json, matches.png, cameras.png, shape.ply, view*_normal/rm/depth)\n", files.size(),
              a.out.c_str());
  if (!r.ok) throw CommandError("pose not estimated: " + r.message + " (maps written to " + a.out + ")", 3);
}

}  // namespace

void RegisterEstimateCommand(CLI::App& app) {
  auto a = std::make_shared<EstimateArgs>();
  CLI::App* sub = app.add_subcommand("estimate", "Relative camera pose and shape from two images of a shiny object");
  sub->add_option("--image1", a->image1, "view-1 image: linear EXR/HDR or sRGB PNG/JPEG, any size")->required();
  sub->add_option("--mask1", a->mask1, "view-1 object mask (PNG, same size)")->required();
  sub->add_option("--image2", a->image2, "view-2 image")->required();
  sub->add_option("--mask2", a->mask2, "view-2 object mask")->required();
  sub->add_option("--out", a->out, "output directory (must be empty unless --force)")->required();
  AddEstimateCliOptions(sub, &a->common);
  sub->add_flag("--no-rm", a->no_rm, "ablation: no reflection correspondences, N1 = R21 N2 ignoring the GBR");
  sub->add_option("--rm-matcher", a->rm_matcher, "reflection matches: align, sift or none")
      ->check(CLI::IsMember({"align", "sift", "none"}))->capture_default_str();
  sub->add_option("--work-size", a->work_size, "working resolution [px]")->check(CLI::Range(32, 512))->capture_default_str();
  sub->add_flag("--no-depth", a->no_depth, "skip the depth-grid fits (no depth maps, shape.ply or cameras.png)");
  sub->add_flag("--force", a->force, "write into a non-empty output directory");
  sub->callback([a]() { RunEstimate(*a); });
}

}  // namespace reflpose::cli
