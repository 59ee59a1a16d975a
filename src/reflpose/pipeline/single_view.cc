#include "reflpose/pipeline/single_view.h"

#include <chrono>
#include <cmath>
#include <stdexcept>

#include "reflpose/io/display.h"
#include "reflpose/io/image_io.h"
#include "reflpose/pipeline/sfs_data.h"
#include "reflpose/rmap/estimate.h"
#include "reflpose/shape/silhouette.h"

namespace reflpose {
namespace {

double Since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

}  // namespace

std::string SingleViewOptions::Check() const {
  if (work_size < 32 || work_size % 8 != 0) return "work_size must be >= 32 and divisible by 8";
  if (!(margin >= 0.0 && margin < 1.0)) return "margin must be in [0, 1)";
  if (iterations < 0) return "iterations must be >= 0";
  if (threads < 1) return "threads must be >= 1";
  return depth.Check();
}

Image UncropToInput(const Image& crop_image, const Image& crop_mask, const Crop& crop, const Image& input_mask,
                    bool renormalize) {
  const int C = crop_image.channels, S = crop_image.width;
  Image out(input_mask.width, input_mask.height, C);
  for (int y = 0; y < input_mask.height; ++y)
    for (int x = 0; x < input_mask.width; ++x) {
      if (!(input_mask.at(x, y) > 0.5f)) continue;
      // Input pixel centre -> continuous crop pixel coordinates (centres at integers).
      const double cx = (x + 0.5 - crop.x0) * crop.size / crop.side - 0.5;
      const double cy = (y + 0.5 - crop.y0) * crop.size / crop.side - 0.5;
      const int x0 = static_cast<int>(std::floor(cx)), y0 = static_cast<int>(std::floor(cy));
      const double fx = cx - x0, fy = cy - y0;
      double acc[4] = {0, 0, 0, 0}, wsum = 0.0;
      for (int dy = 0; dy <= 1; ++dy)
        for (int dx = 0; dx <= 1; ++dx) {
          const int xx = x0 + dx, yy = y0 + dy;
          if (xx < 0 || yy < 0 || xx >= S || yy >= S || !(crop_mask.at(xx, yy) > 0.5f)) continue;
          const double w = (dx ? fx : 1.0 - fx) * (dy ? fy : 1.0 - fy) + 1e-6;
          for (int c = 0; c < C; ++c) acc[c] += w * crop_image.at(xx, yy, c);
          wsum += w;
        }
      if (wsum <= 0.0) {  // no object pixel around: nearest object pixel of the crop
        const int nx = std::clamp(static_cast<int>(std::lround(cx)), 0, S - 1);
        const int ny = std::clamp(static_cast<int>(std::lround(cy)), 0, S - 1);
        double best = 1e30;
        for (int r = 1; r < S && best > 1e29; ++r)
          for (int yy = std::max(0, ny - r); yy <= std::min(S - 1, ny + r); ++yy)
            for (int xx = std::max(0, nx - r); xx <= std::min(S - 1, nx + r); ++xx) {
              if (!(crop_mask.at(xx, yy) > 0.5f)) continue;
              const double d = std::hypot(xx - cx, yy - cy);
              if (d < best) {
                best = d;
                for (int c = 0; c < C; ++c) acc[c] = crop_image.at(xx, yy, c);
                wsum = 1.0;
              }
            }
        if (wsum <= 0.0) continue;
      }
      double len = 0.0;
      for (int c = 0; c < C; ++c) len += acc[c] * acc[c] / (wsum * wsum);
      len = std::sqrt(len);
      for (int c = 0; c < C; ++c) {
        const double v = acc[c] / wsum;
        out.at(x, y, c) = static_cast<float>(renormalize ? (len > 1e-12 ? v / len : 0.0) : v);
      }
    }
  return out;
}

SingleViewResult EstimateSingleView(const Image& image, const Image& mask, const SingleViewOptions& o) {
  const std::string bad = o.Check();
  if (!bad.empty()) throw std::invalid_argument("invalid single-view options: " + bad);
  const auto t_all = std::chrono::steady_clock::now();
  ValidateViewInput(ViewInput{image, mask, Image()}, "input", o.min_mask_pixels, /*require_normals=*/false);
  SingleViewResult r;
  SilhouetteShape silhouette;
  r.input = MakeSfsInput(image, mask, o.work_size, o.margin, &r.crop, kSilhouetteSmoothing, &silhouette);

  auto t = std::chrono::steady_clock::now();
  RmEstimateOptions ro;
  if (!o.model.empty()) {
    auto est = SfsEstimator::Load(o.model, o.threads);
    est->SetFlipAveraging(o.flip_average);
    const SfsPrediction p = est->Run(r.input, o.iterations);
    r.net_normals = p.normals;
    ro.size = est->rm_size();
    r.rm = MakeRmGrid(RmLayout::kReflection, ro.size);
    r.rm.rgb = p.rm;
  } else {
    r.net_normals = r.input.init_normals;
  }
  r.time_net_s = Since(t);

  t = std::chrono::steady_clock::now();
  r.normals = r.net_normals;
  if (o.integrate) {
    const DepthFitResult d =
        FitDepthGrid(r.net_normals, r.input.mask, silhouette.height, o.depth);
    if (o.integrated_normals) r.normals = d.normals;
    r.depth = d.depth;
    const double px = r.crop.side / r.crop.size;  // input pixels per crop pixel
    for (float& v : r.depth.data) v = static_cast<float>(v * px);
  }
  r.time_depth_s = Since(t);

  // Confidence (how well each texel is observed) from the output normals; without a model
  // the RM itself is the splat + push-pull estimate from the silhouette's normals.
  const RmGrid splat = EstimateRm(r.normals, r.input.image, r.input.mask, ro);
  if (r.rm.empty()) {
    r.rm = splat;
  } else {
    r.rm.confidence = splat.confidence;
  }
  r.normals_full = UncropToInput(r.normals, r.input.mask, r.crop, mask, true);
  if (!r.depth.empty()) r.depth_full = UncropToInput(r.depth, r.input.mask, r.crop, mask, false);
  r.time_total_s = Since(t_all);
  return r;
}

std::vector<std::string> WriteSingleViewOutputs(const SingleViewResult& r, const Image& input_mask,
                                                const std::string& dir, const std::string& prefix) {
  std::vector<std::string> files;
  auto path = [&](const std::string& name) {
    files.push_back(dir + "/" + prefix + name);
    return files.back();
  };
  WriteExr(path("normal.exr"), r.normals_full);
  WritePng(path("normal.png"), DisplayRgb(r.normals_full, true), false);
  const RmGrid normal_layout = ConvertLayout(r.rm, RmLayout::kNormal, r.rm.size());
  WriteExr(path("rm_reflection.exr"), r.rm.rgb);
  WritePng(path("rm_reflection.png"), DisplayRgb(r.rm.rgb, false), false);
  WriteExr(path("rm_normal.exr"), normal_layout.rgb);
  WritePng(path("rm_normal.png"), DisplayRgb(normal_layout.rgb, false), false);
  if (!r.depth_full.empty()) {
    WriteExr(path("depth.exr"), r.depth_full);
    WritePng(path("depth.png"), DisplayDepth(r.depth_full, input_mask), false);
    std::vector<float> xyz, nrm;
    for (int y = 0; y < input_mask.height; ++y)
      for (int x = 0; x < input_mask.width; ++x) {
        if (!(input_mask.at(x, y) > 0.5f)) continue;
        xyz.insert(xyz.end(), {x + 0.5f, y + 0.5f, r.depth_full.at(x, y)});
        for (int c = 0; c < 3; ++c) nrm.push_back(r.normals_full.at(x, y, c));
      }
    WritePly(path("shape.ply"), xyz, nrm);
  }
  return files;
}

}  // namespace reflpose
