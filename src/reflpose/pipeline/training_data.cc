#include "reflpose/pipeline/training_data.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>

#include "reflpose/io/corrs_io.h"
#include "reflpose/io/image_io.h"
#include "reflpose/pipeline/matcher.h"

namespace reflpose {

std::vector<std::string> ListPairDirectories(const std::string& dir, const std::string& required1,
                                             const std::string& required2, int max_pairs) {
  namespace fs = std::filesystem;
  if (!fs::is_directory(dir)) throw std::runtime_error(dir + ": not a directory");
  std::vector<fs::path> dirs;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.is_directory() && fs::exists(e.path() / required1) && fs::exists(e.path() / required2)) {
      dirs.push_back(e.path());
    }
  }
  std::sort(dirs.begin(), dirs.end());
  if (max_pairs > 0 && static_cast<int>(dirs.size()) > max_pairs) dirs.resize(max_pairs);
  if (dirs.empty()) throw std::runtime_error(dir + ": no pair directory (with " + required1 + " and " + required2 + ")");
  return std::vector<std::string>(dirs.begin(), dirs.end());
}

std::vector<FeatureTrainingPair> LoadFeatureTrainingPairs(const std::string& dir, int max_pairs,
                                                          const std::function<void(int, int)>& progress,
                                                          int crop_size, bool load_images) {
  namespace fs = std::filesystem;
  const std::vector<std::string> dirs = ListPairDirectories(dir, "gt.json", "pair.corrs.json", max_pairs);
  std::vector<FeatureTrainingPair> out;
  for (size_t i = 0; i < dirs.size(); ++i) {
    const fs::path d(dirs[i]);
    FeatureTrainingPair p;
    p.normal1 = ReadExr((d / "normal1.exr").string());
    p.normal2 = ReadExr((d / "normal2.exr").string());
    p.mask1 = ReadMask((d / "mask1.png").string());
    p.mask2 = ReadMask((d / "mask2.png").string());
    p.corrs = ReadCorrespondenceFile((d / "pair.corrs.json").string()).corrs.pixel_normal;
    if (p.normal1.width != p.mask1.width || p.normal1.height != p.mask1.height ||
        p.normal2.width != p.mask2.width || p.normal2.height != p.mask2.height) {
      throw std::runtime_error(d.string() + ": normal map and mask sizes differ");
    }
    {
      std::ifstream in(d / "gt.json");
      const nlohmann::json gt = nlohmann::json::parse(in, nullptr, false);
      if (gt.is_discarded() || !gt.contains("R21")) throw std::runtime_error((d / "gt.json").string() + ": no R21");
      for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) p.R21(r, c) = gt.at("R21").at(r).at(c).get<double>();
    }
    if (load_images) {
      p.image1 = ReadExr((d / "view1.exr").string());
      p.image2 = ReadExr((d / "view2.exr").string());
    }
    if (crop_size > 0) {
      ViewInput v1{load_images ? p.image1 : p.normal1, p.mask1, p.normal1};
      ViewInput v2{load_images ? p.image2 : p.normal2, p.mask2, p.normal2};
      const MatchPipelineOptions mo;
      Crop c1, c2;
      const ViewInput a = CropView(v1, crop_size, mo.margin, &c1), b = CropView(v2, crop_size, mo.margin, &c2);
      auto to_crop = [](const Crop& c, const Vec2& uv) {
        return Vec2((uv.x() - c.x0) * c.size / c.side, (uv.y() - c.y0) * c.size / c.side);
      };
      std::vector<PixelNormalCorr> kept;
      for (PixelNormalCorr pc : p.corrs) {
        pc.uv1 = to_crop(c1, pc.uv1);
        pc.uv2 = to_crop(c2, pc.uv2);
        const int x1 = static_cast<int>(pc.uv1.x()), y1 = static_cast<int>(pc.uv1.y());
        const int x2 = static_cast<int>(pc.uv2.x()), y2 = static_cast<int>(pc.uv2.y());
        if (x1 < 0 || y1 < 0 || x2 < 0 || y2 < 0 || x1 >= crop_size || y1 >= crop_size || x2 >= crop_size ||
            y2 >= crop_size || a.mask.at(x1, y1) < 0.5f || b.mask.at(x2, y2) < 0.5f) {
          continue;
        }
        kept.push_back(pc);
      }
      p.corrs = std::move(kept);
      p.normal1 = a.normals;
      p.normal2 = b.normals;
      p.mask1 = a.mask;
      p.mask2 = b.mask;
      if (load_images) {
        p.image1 = a.image;
        p.image2 = b.image;
      }
    }
    out.push_back(std::move(p));
    if (progress) progress(static_cast<int>(i + 1), static_cast<int>(dirs.size()));
  }
  return out;
}

}  // namespace reflpose
