// `reflpose render --spec scene.json --out DIR` (docs/render.md): one pair with ground truth.
// `--from-blender PAIR/gt.json --assets DIR` re-renders a Blender pair instead; `--compare
// PAIR` then reports correlation / relative error against its views and writes
// side-by-side images.
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>

#include "commands.h"
#include "reflpose/render/compare.h"
#include "reflpose/render/pair_io.h"
#include "reflpose/render/scene_spec.h"

namespace reflpose::cli {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

struct RenderArgs {
  std::string spec, from_blender, out, assets, compare, shading;
  bool force = false, quiet = false, interreflection = false;
  int rm_res = 0, rm_samples = 0, supersampling = 0;
};

void WriteCompare(const RenderArgs& a, const Scene& scene, const PairRender& pr) {
  json report;
  for (int k = 1; k <= 2; ++k) {
    const std::string s = std::to_string(k);
    const Image ref = ReadExr(a.compare + "/view" + s + ".exr");
    const Image ref_mask = ReadMask(a.compare + "/mask" + s + ".png");
    const ViewImages& v = k == 1 ? pr.view1 : pr.view2;
    const ImageComparison c = CompareOnObject(v.radiance, ref, v.coverage, ref_mask);
    // Geometry check independent of shading: angle between the two normal maps.
    const Image ref_n = ReadExr(a.compare + "/normal" + s + ".exr");
    double ang = 0;
    int na = 0;
    for (int y = 0; y < ref_n.height; ++y)
      for (int x = 0; x < ref_n.width; ++x) {
        if (v.coverage.at(x, y) < 1.0f || ref_mask.at(x, y) < 0.5f) continue;
        const Vec3 p(v.normal.at(x, y, 0), v.normal.at(x, y, 1), v.normal.at(x, y, 2));
        const Vec3 q(ref_n.at(x, y, 0), ref_n.at(x, y, 1), ref_n.at(x, y, 2));
        if (q.norm() < 0.5) continue;
        ang += std::acos(std::clamp(p.dot(q.normalized()), -1.0, 1.0));
        ++na;
      }
    const double mean_normal_deg = na ? ang / na * 180.0 / 3.14159265358979 : 0.0;
    report["view" + s] = {{"pixels", c.pixels}, {"correlation", c.correlation},
                          {"mean_relative_error", c.mean_relative_error}, {"gain_ours_to_ref", c.scale_ab},
                          {"mean_normal_angle_deg", mean_normal_deg}};
    // One exposure for both panels: the reference's 99th percentile.
    const Image ref_tm = ToneMap(ref, ref_mask, 0.0);
    double white = 0;
    for (size_t i = 0; i < ref.data.size(); ++i)
      if (ref_tm.data[i] < 1.0f && ref_tm.data[i] > 0) white = std::max(white, double(ref.data[i] / ref_tm.data[i]));
    if (!(white > 0)) white = 1.0;
    const Image ours_tm = ToneMap(v.radiance, v.coverage, white), ref_tm2 = ToneMap(ref, ref_mask, white);
    WritePng(a.out + "/compare_view" + s + ".png",
             SideBySide({ref_tm2, ours_tm, AbsDifference(ref_tm2, ours_tm, 2.0f)}));
    if (!a.quiet)
      std::printf("view%d: %d object pixels, correlation %.3f, mean relative error %.3f (gain ours->ref %.3f), "
                  "mean normal-map angle %.2f deg\n", k, c.pixels, c.correlation, c.mean_relative_error, c.scale_ab,
                  mean_normal_deg);
  }
  std::ofstream(a.out + "/compare.json") << report.dump(1) << "\n";
}

void RunRender(const RenderArgs& a) {
  if (a.spec.empty() == a.from_blender.empty()) throw CommandError("give exactly one of --spec or --from-blender");
  json spec;
  SpecContext ctx;
  ctx.assets_dir = a.assets;
  const std::string src = a.spec.empty() ? a.from_blender : a.spec;
  {
    if (fs::is_directory(src)) throw CommandError("cannot read " + src + ": is a directory, not a JSON file");
    std::ifstream in(src);
    if (!in) throw CommandError("cannot read " + src + ": file does not exist or is unreadable");
    try {
      in >> spec;
    } catch (const std::exception& e) {
      throw CommandError(src + " is not valid JSON: " + e.what());
    }
  }
  ctx.base_dir = fs::path(src).parent_path().string();
  if (ctx.base_dir.empty()) ctx.base_dir = ".";
  if (!a.from_blender.empty()) {
    try {
      spec = SpecFromBlenderGroundTruth(spec);
    } catch (const std::exception& e) {
      throw CommandError(src + " is not a Blender pair gt.json: " + e.what());
    }
    if (a.assets.empty()) throw CommandError("--from-blender needs --assets DIR (where its mesh and hdri live)");
  }
  if (!spec.is_object()) throw CommandError(src + ": the top level must be a JSON object");
  if (spec.contains("options") && !spec["options"].is_object()) throw CommandError(src + ": \"options\" must be an object");
  json& opt = spec["options"];
  if (!opt.is_object()) opt = json::object();
  if (a.rm_res > 0) opt["rm_resolution"] = a.rm_res;
  if (a.rm_samples > 0) opt["rm_brdf_samples"] = opt["rm_env_samples"] = a.rm_samples;
  if (a.supersampling > 0) opt["supersampling"] = a.supersampling;
  if (!a.shading.empty()) opt["shading"] = a.shading;
  if (a.interreflection) opt["interreflection"] = true;
  const Scene scene = SceneFromSpec(spec, ctx);  // validates everything before touching --out
  PrepareOutputDir(a.out, a.force);
  const PairRender pr = RenderPair(scene);
  WritePairDirectory(a.out, scene, pr);
  std::ofstream(a.out + "/scene.json") << spec.dump(1) << "\n";
  if (!a.quiet)
    std::printf("wrote %s: %dx%d, %zu pixel and %zu reflection correspondences\n", a.out.c_str(), scene.camera1.width,
                scene.camera1.height, pr.corrs.pixel_normal.size(), pr.corrs.reflection.size());
  if (!a.compare.empty()) WriteCompare(a, scene, pr);
}

}  // namespace

void RegisterRenderCommand(CLI::App& app) {
  auto a = std::make_shared<RenderArgs>();
  CLI::App* sub = app.add_subcommand("render", "Render one two-view pair with ground truth from a scene spec (docs/render.md)");
  sub->add_option("--spec", a->spec, "scene spec (JSON)");
  sub->add_option("--from-blender", a->from_blender, "instead of --spec: a Blender pair's gt.json (../shared/pairs)");
  sub->add_option("--out", a->out, "output pair directory")->required();
  sub->add_option("--assets", a->assets, "directory for asset-relative paths (e.g. ../shared/assets)");
  sub->add_option("--compare", a->compare, "pair directory with reference view*.exr/mask*.png to compare against");
  sub->add_option("--shading", a->shading, "override options.shading: rm or occlusion")
      ->check(CLI::IsMember({"rm", "occlusion"}));
  sub->add_option("--rm-res", a->rm_res, "override options.rm_resolution")->check(kPositive);
  sub->add_option("--rm-samples", a->rm_samples, "override RM samples per strategy")->check(kPositive);
  sub->add_option("--supersampling", a->supersampling, "override samples per pixel per axis")->check(kPositive);
  sub->add_flag("--interreflection", a->interreflection,
                "one-bounce interreflection via secondary rays (sets options.interreflection)");
  sub->add_flag("--force", a->force, "write into a non-empty --out");
  sub->add_flag("--quiet", a->quiet, "print nothing on success");
  sub->callback([a]() { RunRender(*a); });
}

}  // namespace reflpose::cli
