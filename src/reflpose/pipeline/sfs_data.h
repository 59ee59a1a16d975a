// Single-view training / evaluation views from pair directories (`reflpose dataset`
// output or ../shared/pairs): each view is cropped to its mask and resampled like
// `reflpose shape` does, gets the silhouette's normals as the starting point, and (when the
// pair has one) its ground-truth RM resampled to rm_size in the reflection layout.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "reflpose/nn/sfs_training.h"
#include "reflpose/pipeline/matcher.h"
#include "reflpose/shape/silhouette.h"

namespace reflpose {

struct SfsDataView {
  SfsView view;          // working-size crop (normals / rm empty when the pair has none)
  Crop crop;             // crop in the input image
  std::string pair_dir;  // source pair directory
  int index = 1;         // view 1 or 2
};

// Builds the crop-frame single-view input (crop, silhouette normals with the given
// smoothing, shape/silhouette.h) of an image and mask; `silhouette` (optional) gets the whole
// silhouette shape (its height starts the depth fit).
SfsView MakeSfsInput(const Image& image, const Image& mask, int work_size, double margin, Crop* crop,
                     double init_smoothing = kSilhouetteSmoothing, SilhouetteShape* silhouette = nullptr);

// Loads up to max_pairs pairs (sorted by name; 0 = all) of dir. require_gt: every view
// needs normal{k}.exr and rm{k}_reflection.exr (training). Throws std::runtime_error with a
// one-line message when dir holds no pair or a file is missing or malformed.
std::vector<SfsDataView> LoadSfsViews(const std::string& dir, int max_pairs, int work_size, int rm_size,
                                      bool require_gt, const std::function<void(int, int)>& progress = {},
                                      double init_smoothing = kSilhouetteSmoothing);

}  // namespace reflpose
