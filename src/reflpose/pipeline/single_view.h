// Single-view shape from one image and its mask (issue 5; paper 3.5, supplement D): crop to
// the mask and resample at the working size, start from the silhouette's normals, alternate
// the RM and normal networks, integrate the normals on a coarse-to-fine depth grid, and map
// everything back to the input image's pixel frame and size.
#pragma once

#include <string>
#include <vector>

#include "reflpose/core/image.h"
#include "reflpose/nn/sfs_training.h"
#include "reflpose/pipeline/matcher.h"
#include "reflpose/rmap/rm_grid.h"
#include "reflpose/shape/depth_fit.h"

namespace reflpose {

struct SingleViewOptions {
  std::string model;            // single-view model (.pt + .json); empty = silhouette baseline only
  int work_size = 128;          // working resolution (divisible by 8)
  double margin = 0.05;         // crop margin around the mask's bounding box
  int iterations = 0;           // RM / normal alternations (0 = the model's default)
  bool flip_average = false;    // test-time flip averaging of the networks (SfsEstimator::SetFlipAveraging)
  bool integrate = true;        // fit the depth grid (depth map, PLY)
  bool integrated_normals = false;  // output the depth surface's normals instead of the networks'
                                    // (the networks' measured better, docs/shape.md)
  DepthFitOptions depth;        // depth-grid fit
  int min_mask_pixels = 500;    // fewer object pixels is an error
  int threads = 2;              // torch threads
  std::string Check() const;
};

struct SingleViewResult {
  Crop crop;                    // crop of the input image
  SfsView input;                // working-size crop: image, mask, silhouette normals
  Image net_normals;            // working-size network normals (silhouette normals without a model)
  Image normals;                // working-size output normals (the networks', or the surface's)
  Image depth;                  // working-size depth [input px] (empty without integration)
  RmGrid rm;                    // RM (reflection layout, network size; confidence = observed)
  Image normals_full;           // input-size normals, 0 outside the input mask
  Image depth_full;             // input-size depth [input px], 0 outside the mask (empty without integration)
  double time_net_s = 0.0, time_depth_s = 0.0, time_total_s = 0.0;  // [s]
};

// Throws std::invalid_argument with a one-line reason on bad input (image / mask size
// mismatch, NaN or Inf pixels, a mask under min_mask_pixels) and std::runtime_error when the
// model cannot be loaded.
SingleViewResult EstimateSingleView(const Image& image, const Image& mask, const SingleViewOptions& options);

// Writes prefix + normal.exr/.png (input frame and size, 0 outside the mask),
// rm_reflection.exr/.png and rm_normal.exr/.png (the RM in both layouts), depth.exr/.png and
// shape.ply (when integrated; points (u, v, depth) in input pixels with normals) into dir.
// Returns the files written. Throws std::runtime_error on a write failure.
std::vector<std::string> WriteSingleViewOutputs(const SingleViewResult& r, const Image& input_mask,
                                                const std::string& dir, const std::string& prefix = "");

// Maps a working-size crop image back to the input frame (bilinear over the crop's object
// pixels only); pixels outside input_mask stay 0. renormalize: unit-normalise (normal maps).
Image UncropToInput(const Image& crop_image, const Image& crop_mask, const Crop& crop, const Image& input_mask,
                    bool renormalize);

}  // namespace reflpose
