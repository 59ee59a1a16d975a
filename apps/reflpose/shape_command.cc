// `reflpose shape --image I --mask M --out DIR`: single-view shape (issue 5): normal map,
// reflectance map (both layouts), depth and a point cloud from one image and its mask, in
// the input image's pixel frame and size.
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <memory>
#include <nlohmann/json.hpp>

#include "commands.h"
#include "reflpose/io/image_io.h"
#include "reflpose/pipeline/single_view.h"

#ifndef REFLPOSE_SOURCE_DIR
#define REFLPOSE_SOURCE_DIR "."
#endif

namespace reflpose::cli {
namespace {

struct ShapeArgs {
  std::string image, mask, out;
  std::string model = std::string(REFLPOSE_SOURCE_DIR) + "/models/sfs/model.pt";
  bool force = false, silhouette = false, no_integrate = false;
  SingleViewOptions o;
};

void RunShape(const ShapeArgs& a) {
  SingleViewOptions o = a.o;
  o.model = a.silhouette ? "" : a.model;
  o.integrate = !a.no_integrate;
  const std::string bad = o.Check();
  if (!bad.empty()) throw CommandError("invalid option: " + bad);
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
  sub->add_option("--image", a->image, "input image: linear EXR/HDR or sRGB PNG/JPEG")->required();
  sub->add_option("--mask", a->mask, "object mask (PNG, object > 0.5), same size as the image")->required();
  sub->add_option("--out", a->out, "output directory (must be empty unless --force)")->required();
  sub->add_option("--model", a->model, "single-view model (.pt with .json sidecar)")->capture_default_str();
  sub->add_option("--iterations", a->o.iterations, "RM / normal alternations (0 = the model's)")->capture_default_str();
  sub->add_option("--work-size", a->o.work_size, "working resolution [px]")->capture_default_str();
  sub->add_option("--threads", a->o.threads, "torch threads")->capture_default_str();
  sub->add_flag("--silhouette", a->silhouette, "no networks: the silhouette-inflation baseline");
  sub->add_flag("--no-integrate", a->no_integrate, "no depth-grid fit (no depth / PLY)");
  sub->add_flag("--integrated-normals", a->o.integrated_normals, "write the depth surface's normals instead of the networks'");
  sub->add_flag("--force", a->force, "write into a non-empty output directory");
  sub->callback([a]() { RunShape(*a); });
}

}  // namespace reflpose::cli
