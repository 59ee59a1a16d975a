#include "reflpose/pipeline/sfs_data.h"

#include "reflpose/pipeline/training_data.h"

#include <algorithm>
#include <filesystem>
#include <stdexcept>
#include <utility>

#include "reflpose/io/image_io.h"
#include "reflpose/rmap/rm_grid.h"
#include "reflpose/shape/silhouette.h"

namespace reflpose {

SfsView MakeSfsInput(const Image& image, const Image& mask, int work_size, double margin, Crop* crop,
                     double init_smoothing, SilhouetteShape* silhouette) {
  const ViewInput c = CropView(ViewInput{image, mask, Image()}, work_size, margin, crop);
  SfsView v;
  v.image = c.image;
  v.mask = c.mask;
  SilhouetteShape sil = InflateSilhouette(c.mask, init_smoothing);
  v.init_normals = sil.normals;
  if (silhouette) *silhouette = std::move(sil);
  return v;
}

std::vector<SfsDataView> LoadSfsViews(const std::string& dir, int max_pairs, int work_size, int rm_size,
                                      bool require_gt, const std::function<void(int, int)>& progress,
                                      double init_smoothing) {
  namespace fs = std::filesystem;
  const std::vector<std::string> dirs = ListPairDirectories(dir, "view1.exr", "mask1.png", max_pairs);
  std::vector<SfsDataView> out;
  for (size_t i = 0; i < dirs.size(); ++i) {
    for (int k = 1; k <= 2; ++k) {
      const fs::path d(dirs[i]);
      const std::string s = std::to_string(k);
      SfsDataView dv;
      dv.pair_dir = d.string();
      dv.index = k;
      const Image image = ReadExr((d / ("view" + s + ".exr")).string());
      const Image mask = ReadMask((d / ("mask" + s + ".png")).string());
      if (image.width != mask.width || image.height != mask.height) {
        throw std::runtime_error(d.string() + ": view" + s + " and mask" + s + " sizes differ");
      }
      const fs::path nf = d / ("normal" + s + ".exr"), rf = d / ("rm" + s + "_reflection.exr");
      if (require_gt && (!fs::exists(nf) || !fs::exists(rf))) {
        throw std::runtime_error(d.string() + ": missing " + (fs::exists(nf) ? rf : nf).filename().string());
      }
      Image normals;
      if (fs::exists(nf)) normals = ReadExr(nf.string());
      // With ground truth the crop's mask also drops pixels without a normal.
      const ViewInput c = CropView(ViewInput{image, mask, normals}, work_size, MatchPipelineOptions().margin, &dv.crop);
      dv.view.image = c.image;
      dv.view.mask = c.mask;
      dv.view.normals = c.normals;
      dv.view.init_normals = InflateSilhouette(c.mask, init_smoothing).normals;
      if (fs::exists(rf)) {
        RmGrid g = MakeRmGrid(RmLayout::kReflection, 1);
        g.rgb = ReadExr(rf.string());
        if (g.rgb.width != g.rgb.height) throw std::runtime_error(rf.string() + ": RM is not square");
        g.confidence = Image(g.rgb.width, g.rgb.height, 1, 1.0f);
        dv.view.rm = ConvertLayout(g, RmLayout::kReflection, rm_size).rgb;
      }
      out.push_back(std::move(dv));
    }
    if (progress) progress(static_cast<int>(i + 1), static_cast<int>(dirs.size()));
  }
  return out;
}

}  // namespace reflpose
