#include "reflpose/pipeline/shape_bench.h"

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <stdexcept>

#include "reflpose/io/display.h"
#include "reflpose/nn/sfs_training.h"
#include "reflpose/pipeline/sfs_data.h"
#include "reflpose/rmap/estimate.h"
#include "reflpose/shape/shape_metrics.h"
#include "reflpose/shape/silhouette.h"

namespace reflpose {
namespace {

double Since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

ShapeErrors Evaluate(const Image& pred, const RmGrid& rm, const SfsView& v, const RmGrid& ref) {
  ShapeErrors e;
  e.raw_deg = MeanAngularErrorDeg(pred, v.normals, v.mask);
  e.gbr = FitGbr(pred, v.normals, v.mask);
  e.gbr_deg = MeanAngularErrorDeg(pred, v.normals, v.mask, &e.gbr);
  const RmGrid same = rm.size() == ref.size() ? rm : ConvertLayout(rm, ref.layout, ref.size());
  e.rm_raw = RmRelativeError(same, ref);
  e.rm_gbr = RmRelativeError(UndoGbr(same, e.gbr), ref);
  return e;
}

}  // namespace

std::vector<ShapeViewResult> RunShapeBench(const std::string& pairs_dir, const ShapeBenchOptions& o,
                                           const std::function<void(int, int)>& progress) {
  const bool net = !o.model.empty();
  std::unique_ptr<SfsEstimator> est;
  if (net) {
    est = SfsEstimator::Load(o.model, o.threads);
    est->SetFlipAveraging(o.flip_average);
  }
  const int rm_size = net ? est->rm_size() : SfsDefaultRmSize();
  const std::vector<SfsDataView> views = LoadSfsViews(pairs_dir, o.max_pairs, o.work_size, rm_size, false);
  std::vector<ShapeViewResult> out;
  std::vector<std::vector<GridCell>> fig;
  RmEstimateOptions ro;
  ro.size = rm_size;
  RmEstimateOptions ref_o = ro;
  ref_o.fill_holes = false;
  for (size_t i = 0; i < views.size(); ++i) {
    const SfsDataView& dv = views[i];
    const SfsView& v = dv.view;
    if (v.normals.empty()) throw std::runtime_error(dv.pair_dir + ": view " + std::to_string(dv.index) + " has no ground-truth normals");
    ShapeViewResult r;
    r.pair = dv.pair_dir;
    r.view = dv.index;
    const RmGrid ref = EstimateRm(v.normals, v.image, v.mask, ref_o);
    const RmGrid base_rm = EstimateRm(v.init_normals, v.image, v.mask, ro);
    r.base = Evaluate(v.init_normals, base_rm, v, ref);
    Image net_n, fit_n;
    RmGrid net_rm;
    if (net) {
      auto t = std::chrono::steady_clock::now();
      const SfsPrediction p = est->Run(v, o.iterations);
      r.time_net_s = Since(t);
      net_n = p.normals;
      net_rm = MakeRmGrid(RmLayout::kReflection, rm_size);
      net_rm.rgb = p.rm;
      net_rm.confidence = Image(rm_size, rm_size, 1, 1.0f);
      r.net = Evaluate(net_n, net_rm, v, ref);
      r.net_splat = Evaluate(net_n, EstimateRm(net_n, v.image, v.mask, ro), v, ref);
      if (o.integrate) {
        t = std::chrono::steady_clock::now();
        fit_n = FitDepthGrid(net_n, v.mask, InflateSilhouette(v.mask).height, o.depth).normals;
        r.time_fit_s = Since(t);
        r.fit = Evaluate(fit_n, net_rm, v, ref);
        r.fit.rm_raw = r.net.rm_raw;  // the RM is the networks' (estimated with their normals)
        r.fit.rm_gbr = r.net.rm_gbr;
      }
    }
    if (!o.viz_path.empty() && static_cast<int>(fig.size()) < o.viz_count) {
      const std::string name = std::filesystem::path(dv.pair_dir).filename().string() + "/" + std::to_string(dv.index);
      std::vector<GridCell> row = {{v.image, false, name + " image"}, {v.normals, true, "GT normals"}};
      char lab[96];
      if (net) {
        std::snprintf(lab, sizeof lab, "network %.1f / %.1f deg", r.net.raw_deg, r.net.gbr_deg);
        row.push_back({net_n, true, lab});
        if (o.integrate) {
          std::snprintf(lab, sizeof lab, "integrated %.1f / %.1f", r.fit.raw_deg, r.fit.gbr_deg);
          row.push_back({fit_n, true, lab});
        }
      }
      std::snprintf(lab, sizeof lab, "silhouette %.1f / %.1f", r.base.raw_deg, r.base.gbr_deg);
      row.push_back({v.init_normals, true, lab});
      row.push_back({ref.rgb, false, "RM observed (GT normals)"});
      if (net) {
        std::snprintf(lab, sizeof lab, "network RM (err %.2f)", r.net.rm_raw);
        row.push_back({net_rm.rgb, false, lab});
      }
      if (!v.rm.empty()) row.push_back({v.rm, false, "GT RM (rendered)"});
      fig.push_back(row);
    }
    out.push_back(r);
    if (progress) progress(static_cast<int>(i + 1), static_cast<int>(views.size()));
  }
  if (!o.viz_path.empty()) WriteImageGrid(fig, o.viz_path);
  return out;
}

}  // namespace reflpose
