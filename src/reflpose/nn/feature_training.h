// Contrastive training of the correspondence feature extractors (paper 3.5, eq. 16;
// REFERENCE-NOTES "Correspondence features"): InfoNCE over ground-truth correspondences of
// rendered pairs, with GBR augmentation (mu, nu ~ 0.5 N(0,1), lambda = exp(0.5 N(0,1))),
// in-plane rotation and scale, normal noise; checkpoints, resume, progress, validation.
// This header is LibTorch-free so that the CLI can drive training.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "reflpose/core/image.h"
#include "reflpose/core/types.h"

namespace reflpose {

struct FeatureTrainingPair {
  Image normal1, normal2;  // H x W x 3 ground-truth camera-frame normals, 0 outside
  Image mask1, mask2;      // H x W x 1 in [0, 1]
  std::vector<PixelNormalCorr> corrs;  // ground-truth pixel correspondences (uv used)
};

struct FeatureTrainOptions {
  int steps = 4000;                  // optimiser steps in total (resume continues to this)
  int batch_pairs = 4;               // pairs per step
  int corrs_per_pair = 256;          // correspondences per pair in the InfoNCE matrix
  double learning_rate = 1e-3;       // Adam (REFERENCE: 1e-3)
  double temperature = 0.1;          // InfoNCE temperature (REFERENCE: 0.1)
  bool gbr_augmentation = true;      // distort each view's normals by a random GBR
  double gbr_sigma = 0.5;            // mu, nu ~ gbr_sigma N(0, 1)
  double log_lambda_sigma = 0.5;     // lambda = exp(log_lambda_sigma N(0, 1))
  bool rotation_scale_augmentation = true;  // random in-plane rotation and scale per view
  double scale_min = 0.6, scale_max = 1.4;  // image scale range
  double normal_noise_deg = 3.0;     // Gaussian tangent noise on input normals [deg]
  int threads = 2;                   // torch intra-op threads
  uint64_t seed = 1;                 // every random choice derives from (seed, step)
  std::string checkpoint_dir;        // model.pt, optim.pt, state.json; resumed if present
  int checkpoint_every = 200;        // [steps]
  int log_every = 20;                // [steps]
  int val_every = 500;               // [steps]; 0 = only at the end
  std::string Check() const;
};

struct FeatureTrainReport {
  int steps_done = 0;          // total steps including resumed ones
  double last_loss = 0.0;      // mean InfoNCE of the last logged window
  double val_precision = 0.0;  // nearest-neighbour precision within 3 px (GBR + 3 deg val)
  double wall_s = 0.0;         // this run's wall time [s]
  bool interrupted = false;    // stopped by SIGINT/SIGTERM (a checkpoint was written)
};

// Nearest-neighbour precision of a trained extractor on pairs distorted like the
// acceptance test (random GBR, 3 deg noise): the share of sampled view-1 correspondences
// whose most similar view-2 object pixel lies within 3 px of the truth.
double FeaturePrecisionAt3px(const std::string& model_path, const std::vector<FeatureTrainingPair>& pairs,
                             bool distort, uint64_t seed, int threads);

// Trains and writes the final model to out_model (+ .json). Throws std::runtime_error on
// bad data (no pairs, sizes not divisible by 8, ...).
FeatureTrainReport TrainFeatureNet(const std::vector<FeatureTrainingPair>& train,
                                   const std::vector<FeatureTrainingPair>& val,
                                   const FeatureTrainOptions& options, const std::string& out_model,
                                   const std::function<void(const std::string&)>& log);

}  // namespace reflpose
