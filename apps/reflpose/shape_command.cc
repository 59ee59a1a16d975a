// `reflpose shape --image I --mask M --out DIR`: single-view shape (issue 5): normal map,
// reflectance map (both layouts), depth and a point cloud from one image and its mask, in
// the input image's pixel frame and size.
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>

#include "commands.h"
#include "reflpose/io/image_io.h"
#include "reflpose/pipeline/single_view.h"
#include "reflpose/pipeline/training_data.h"


namespace reflpose::cli {
namespace {

struct ShapeArgs {
  std::string image, mask, out, split;
  std::string model = CommittedModel("sfs");
  bool force = false, silhouette = false, no_integrate = false;
  SingleViewOptions o;
};

// --split SRC --out DST: a copy of a rendered split whose normal{1,2}.exr are the networks'
// predictions (input frame, 0 outside the mask); every other file is a symbolic link to the
// source pair, gt.json last (a pair is complete once it has one: reruns resume).
void RunShapeSplit(const ShapeArgs& a, const SingleViewOptions& o) {
  namespace fs = std::filesystem;
  if (o.model.empty()) throw CommandError("--split needs a model (not --silhouette)");
  if (!fs::exists(o.model)) throw CommandError(o.model + ": model file not found");
  std::vector<std::string> pairs;
  try {
    pairs = ListPairDirectories(a.split, "gt.json", "view2.exr", 0);
  } catch (const std::runtime_error& e) {
    throw CommandError(e.what());
  }
  if (fs::exists(a.out) && !fs::is_empty(a.out) && !fs::exists(a.out + "/predicted_normals.json") && !a.force) {
    throw CommandError("output directory " + a.out + " is not empty and not a predicted-normals split; pass --force");
  }
  fs::create_directories(a.out);
  std::ofstream(a.out + "/predicted_normals.json") << nlohmann::json{{"source", fs::absolute(a.split).string()}, {"model", o.model}}.dump(1) << "\n";
  const auto t0 = std::chrono::steady_clock::now();
  int done = 0, skipped = 0;
  for (size_t i = 0; i < pairs.size(); ++i) {
    const fs::path src = fs::absolute(pairs[i]);
    const fs::path dst = fs::path(a.out) / src.filename();
    if (fs::exists(dst / "gt.json")) { ++skipped; continue; }
    fs::create_directories(dst);
    for (int k = 1; k <= 2; ++k) {
      const std::string v = std::to_string(k);
      const Image image = ReadImageLinear((src / ("view" + v + ".exr")).string());
      const Image mask = ReadMask((src / ("mask" + v + ".png")).string());
      SingleViewResult r;
      try {
        r = EstimateSingleView(image, mask, o);
      } catch (const std::invalid_argument& e) {
        throw CommandError(src.string() + " view " + v + ": " + e.what());
      }
      WriteExr((dst / ("normal" + v + ".exr")).string(), r.normals_full);
    }
    for (const auto& e : fs::directory_iterator(src)) {
      const std::string n = e.path().filename().string();
      if (n == "normal1.exr" || n == "normal2.exr" || n == "gt.json") continue;
      fs::remove(dst / n);
      fs::create_symlink(e.path(), dst / n);
    }
    fs::remove(dst / "gt.json");
    fs::create_symlink(src / "gt.json", dst / "gt.json");
    ++done;
    const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::fprintf(stderr, "\r[shape --split] %zu/%zu pairs (%.1f s per pair)", i + 1, pairs.size(), el / done);
  }
  std::fprintf(stderr, "\n");
  std::printf("wrote %d pairs with predicted normals to %s (%d already there)\n", done, a.out.c_str(), skipped);
}

void RunShape(const ShapeArgs& a) {
  SingleViewOptions o = a.o;
  o.model = a.silhouette ? "" : a.model;
  o.integrate = !a.no_integrate;
  const std::string bad = o.Check();
  if (!bad.empty()) throw CommandError("invalid option: " + bad);
  if (!a.split.empty()) {
    o.integrate = false;
    return RunShapeSplit(a, o);
  }
  if (a.image.empty() || a.mask.empty()) throw CommandError("give --image and --mask (or --split)");
  const Image image = ReadImageLinear(a.image);
  const Image mask = ReadMask(a.mask);
  // Everything checkable is checked before the output directory is created.
  try {
    ValidateViewInput(ViewInput{image, mask, Image()}, "input", o.min_mask_pixels, /*require_normals=*/false);
  } catch (const std::invalid_argument& e) {
    throw CommandError(e.what());
  }
  if (!o.model.empty() && !std::filesystem::exists(o.model)) throw CommandError(o.model + ": model file not found");
  PrepareOutputDir(a.out, a.force);
  std::fprintf(stderr, "single view: %dx%d input, %s\n", image.width, image.height,
               o.model.empty() ? "silhouette baseline" : ("model " + o.model).c_str());
  SingleViewResult r;
  try {
    r = EstimateSingleView(image, mask, o);
  } catch (const std::invalid_argument& e) {
    throw CommandError(e.what());
  }
  std::fprintf(stderr, "networks %.2f s, depth fit %.2f s\n", r.time_net_s, r.time_depth_s);
  std::vector<std::string> files = WriteSingleViewOutputs(r, mask, a.out);
  nlohmann::json j = {{"image", a.image},
                      {"mask", a.mask},
                      {"model", o.model.empty() ? "silhouette" : o.model},
                      {"work_size", o.work_size},
                      {"crop", {{"x0", r.crop.x0}, {"y0", r.crop.y0}, {"side", r.crop.side}}},
                      {"integrated", o.integrate},
                      {"normals", o.integrate && o.integrated_normals ? "depth surface" : (o.model.empty() ? "silhouette" : "networks")},
                      {"time_s", {{"networks", r.time_net_s}, {"depth_fit", r.time_depth_s}, {"total", r.time_total_s}}},
                      {"files", files},
                      {"note", "normals: camera frame (x right, y down, z away from the camera), up to a GBR; "
                               "depth in input pixels, relative; RM texels in radiance units of the input"}};
  std::ofstream(a.out + "/shape.json") << j.dump(1) << "\n";
  std::printf("wrote %zu files to %s (shape.json lists them)\n", files.size() + 1, a.out.c_str());
}

}  // namespace

void RegisterShapeCommand(CLI::App& app) {
  auto a = std::make_shared<ShapeArgs>();
  CLI::App* sub = app.add_subcommand("shape", "Single-view normals, reflectance map and depth from one image");
  sub->add_option("--image", a->image, "input image: linear EXR/HDR or sRGB PNG/JPEG");
  sub->add_option("--mask", a->mask, "object mask (PNG, object > 0.5), same size as the image");
  sub->add_option("--split", a->split, "instead of --image/--mask: a rendered split; --out gets a copy whose normal maps are the networks' (training data)");
  sub->add_option("--out", a->out, "output directory (must be empty unless --force)")->required();
  sub->add_option("--model", a->model, "single-view model (.pt with .json sidecar)")->capture_default_str();
  sub->add_option("--iterations", a->o.iterations, "RM / normal alternations (0 = the model's)")->capture_default_str();
  sub->add_flag("--flip-average", a->o.flip_average, "test-time averaging of the networks over the four image flips");
  sub->add_option("--work-size", a->o.work_size, "working resolution [px]")->check(CLI::Range(32, 512))->capture_default_str();
  sub->add_option("--threads", a->o.threads, "torch threads")->check(CLI::Range(1, 256))->capture_default_str();
  sub->add_flag("--silhouette", a->silhouette, "no networks: the silhouette-inflation baseline");
  sub->add_flag("--no-integrate", a->no_integrate, "no depth-grid fit (no depth / PLY)");
  sub->add_flag("--integrated-normals", a->o.integrated_normals, "write the depth surface's normals instead of the networks'");
  sub->add_flag("--force", a->force, "write into a non-empty output directory");
  sub->callback([a]() { RunShape(*a); });
}

}  // namespace reflpose::cli
