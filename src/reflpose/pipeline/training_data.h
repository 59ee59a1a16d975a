// Loading rendered pair directories (`reflpose dataset` output) as training data.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "reflpose/nn/feature_training.h"

namespace reflpose {

// Every pair directory under `dir` (sorted; those with a gt.json), at most max_pairs
// (0 = all): ground-truth normals, masks and pixel correspondences (pair.corrs.json).
// Throws std::runtime_error naming the file on unreadable or inconsistent data, and if
// `dir` holds no pair.
std::vector<FeatureTrainingPair> LoadFeatureTrainingPairs(
    const std::string& dir, int max_pairs, const std::function<void(int, int)>& progress = {});

}  // namespace reflpose
