// Loading rendered pair directories (`reflpose dataset` output) as training data.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "reflpose/nn/feature_training.h"

namespace reflpose {

// The sub-directories of `dir` that hold both required files, sorted by name, at most
// max_pairs (0 = all). Throws std::runtime_error when dir is not a directory or holds none.
std::vector<std::string> ListPairDirectories(const std::string& dir, const std::string& required1,
                                             const std::string& required2, int max_pairs);

// Every pair directory under `dir` (sorted; those with a gt.json), at most max_pairs
// (0 = all): ground-truth normals, masks and pixel correspondences (pair.corrs.json).
// Throws std::runtime_error naming the file on unreadable or inconsistent data, and if
// `dir` holds no pair.
//
// With crop_size > 0 every view is cropped to its mask (margin as `reflpose match`) and
// resampled to crop_size x crop_size, and the correspondences are mapped into the crops:
// the network then sees exactly what `reflpose match` gives it. With load_images the
// linear views (view*.exr) are loaded too (RM training). R21 comes from gt.json.
std::vector<FeatureTrainingPair> LoadFeatureTrainingPairs(
    const std::string& dir, int max_pairs, const std::function<void(int, int)>& progress = {},
    int crop_size = 128, bool load_images = false);

}  // namespace reflpose
