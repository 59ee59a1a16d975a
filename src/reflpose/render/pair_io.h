// Pair directories with ground truth (docs/CONVENTIONS.md "Pair directory" plus the
// extra files documented in docs/render.md): writer for rendered pairs and a reader of
// the ground truth (ours and ../shared/pairs' Blender pairs).
#pragma once

#include <optional>
#include <string>

#include <nlohmann/json.hpp>

#include "reflpose/core/types.h"
#include "reflpose/io/image_io.h"
#include "reflpose/render/renderer.h"

namespace reflpose {

struct PairWriteOptions {
  int rm_image_size = 128;  // side of rm{1,2}_{normal,reflection}.exr [px]
  bool half_float = false;  // EXR pixel type for views / normals / depth
};

// Writes view{1,2}.exr/.png, mask{1,2}.png (soft coverage as 8 bit), normal{1,2}.exr,
// depth{1,2}.exr, rm{1,2}_normal.exr, rm{1,2}_reflection.exr, corr12.exr, corr21.exr
// (dense pixel correspondences, float), rm_corr12.exr (reflection-layout RM
// correspondences, float), pair.corrs.json and, last (it marks the pair finished),
// gt.json. The directory must exist. docs/render.md "Pair directory" describes each file.
void WritePairDirectory(const std::string& dir, const Scene& scene, const PairRender& pair,
                        const PairWriteOptions& options = {});

// Ground truth of a pair directory: gt.json's rotations (required), and whatever of the
// other files exists (an absent file leaves its member empty; Blender pairs of
// ../shared/pairs have views, masks, normals and gt.json only).
struct GroundTruthPair {
  Mat3 R1 = Mat3::Identity(), R2 = Mat3::Identity(), R21 = Mat3::Identity();
  std::optional<double> pixels_per_unit;  // gt.json "pixels_per_unit" / "pixels_per_world_unit"
  Image view1, view2;                     // view*.exr, linear RGB
  Image normal1, normal2;                 // normal*.exr, camera-frame unit normals (RGB = xyz), 0 outside
  Image mask1, mask2;                     // mask*.png, binary (> 127), 1 channel
  Image depth1, depth2;                   // depth*.exr, camera-frame z [world units], 1 channel, 0 outside
  Image rm1_reflection, rm2_reflection;   // rm*_reflection.exr, RMs in the `reflection` layout
  Image rm1_normal, rm2_normal;           // rm*_normal.exr, RMs in the `normal` layout
  Image dense12, dense21;                 // corr12.exr / corr21.exr: (u, v, valid) in the other view
  Image rm_corr12;                        // rm_corr12.exr: (x, y, valid) in rm2_reflection
  std::optional<Correspondences> corrs;   // from pair.corrs.json if present
  nlohmann::json gt;                      // the whole gt.json
};
// Throws with the path if gt.json is missing/malformed or R21 != R1 R2^T (1e-4).
GroundTruthPair ReadGroundTruthPair(const std::string& dir);

// True if dir/gt.json exists (a finished pair; the dataset writer resumes on this).
bool PairIsComplete(const std::string& dir);

}  // namespace reflpose
