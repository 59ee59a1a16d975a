// Pose baselines of `reflpose bench pairs` (issue 6; paper section 4, supplement E), on the
// same images and masks as the full method:
//  - sift: OpenCV SIFT inside the masks, ratio test and mutual check, essential matrix
//    (RANSAC) and recoverPose with a pinhole guess (f = 1.2 max(width, height), principal
//    point at the centre; the images carry no intrinsics);
//  - ortho-sfm: the paper's orthographic SfM baseline (supplement E): the same SIFT
//    matches, (phi, theta) by RANSAC on the orthographic pixel constraint (inliers < 5 px),
//    then eta by minimising the perspective (Sampson) reprojection error of the inliers
//    over eta with the translation solved linearly at each eta;
//  - colmap: COLMAP 3.8's CLI (feature_extractor, exhaustive_matcher, mapper; CPU SIFT,
//    masks given) on the two tone-mapped images; R21 from the reconstruction.
// A baseline that cannot produce a rotation returns ok = false with the reason.
#pragma once

#include <cstdint>
#include <string>

#include "reflpose/core/image.h"
#include "reflpose/core/types.h"

namespace reflpose {

struct BaselineResult {
  bool ok = false;
  std::string message;        // why not, when !ok
  Mat3 R21 = Mat3::Identity();
  int matches = 0;            // putative correspondences
  int inliers = 0;            // geometric inliers
  double time_s = 0.0;
};

struct BaselineOptions {
  double ratio = 0.8;             // Lowe ratio
  double focal_factor = 1.2;      // pinhole guess f = factor * max(w, h)
  double ransac_px = 2.0;         // essential-matrix RANSAC threshold [px]
  double ortho_threshold_px = 5.0;  // orthographic pixel-constraint inlier threshold [px]
  int ortho_iterations = 2000;    // RANSAC samples for (phi, theta)
  uint64_t seed = 1;
  std::string colmap = "colmap";  // executable
  std::string work_dir;           // colmap: scratch directory (created, then removed)
};

BaselineResult SiftEssentialBaseline(const Image& image1, const Image& mask1, const Image& image2, const Image& mask2,
                                     const BaselineOptions& o);
BaselineResult OrthoSfmBaseline(const Image& image1, const Image& mask1, const Image& image2, const Image& mask2,
                                const BaselineOptions& o);
BaselineResult ColmapBaseline(const Image& image1, const Image& mask1, const Image& image2, const Image& mask2,
                              const BaselineOptions& o);

}  // namespace reflpose
