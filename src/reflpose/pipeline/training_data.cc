#include "reflpose/pipeline/training_data.h"

#include <algorithm>
#include <filesystem>
#include <stdexcept>

#include "reflpose/io/corrs_io.h"
#include "reflpose/io/image_io.h"

namespace reflpose {

std::vector<FeatureTrainingPair> LoadFeatureTrainingPairs(const std::string& dir, int max_pairs,
                                                          const std::function<void(int, int)>& progress) {
  namespace fs = std::filesystem;
  if (!fs::is_directory(dir)) throw std::runtime_error(dir + ": not a directory");
  std::vector<fs::path> dirs;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.is_directory() && fs::exists(e.path() / "gt.json") && fs::exists(e.path() / "pair.corrs.json")) {
      dirs.push_back(e.path());
    }
  }
  std::sort(dirs.begin(), dirs.end());
  if (max_pairs > 0 && static_cast<int>(dirs.size()) > max_pairs) dirs.resize(max_pairs);
  if (dirs.empty()) throw std::runtime_error(dir + ": no pair directory (with gt.json and pair.corrs.json)");
  std::vector<FeatureTrainingPair> out;
  for (size_t i = 0; i < dirs.size(); ++i) {
    const fs::path& d = dirs[i];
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
    out.push_back(std::move(p));
    if (progress) progress(static_cast<int>(i + 1), static_cast<int>(dirs.size()));
  }
  return out;
}

}  // namespace reflpose
