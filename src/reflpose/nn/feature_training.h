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
  Image image1, image2;    // H x W x 3 linear radiance (RM training; may be empty otherwise)
  Mat3 R21 = Mat3::Identity();         // ground-truth relative rotation (n1 = R21 n2)
  std::vector<PixelNormalCorr> corrs;  // ground-truth pixel correspondences (uv used)
};

// One training sample built outside LibTorch (the RM extractor's inputs are made by
// module rmap): two network inputs with masks and K ground-truth correspondences in
// pixel coordinates (centres at +0.5).
struct FeatureSample {
  Image in1, in2;        // H x W x C
  Image mask1, mask2;    // H x W x 1: where the inputs are valid (matching candidates)
  std::vector<Vec2> uv1, uv2;
};
// Fills *out for pair `index` from `seed`; `train` selects training augmentation (false:
// the validation distortion). Returns false when the pair gives too few correspondences.
using FeatureSampleFn = std::function<bool(size_t index, uint64_t seed, bool train, FeatureSample* out)>;

struct FeatureTrainOptions {
  int steps = 4000;                  // optimiser steps in total (resume continues to this)
  int batch_pairs = 4;               // pairs per step
  int corrs_per_pair = 256;          // correspondences per pair in the InfoNCE matrix
  double learning_rate = 1e-3;       // Adam (REFERENCE: 1e-3)
  double temperature = 0.1;          // InfoNCE temperature (REFERENCE: 0.1)
  // Localisation term: for each correspondence the features at the integer offsets within
  // local_negative_radius px of its true position in the other view (both directions) join its
  // positive as negatives (cross-entropy, target the true position), weighted by
  // local_negative_weight. The plain InfoNCE's negatives are the other correspondences, far away
  // on the object: it never asks for a peak at the right pixel (docs/matching.md). 0 = off.
  double local_negative_weight = 0.0;
  int local_negative_radius = 2;     // [px]
  // InfoNCE negatives whose position lies within this distance [px] of the query's true
  // position (in either view) are left out of its softmax: with many correspondences per pair
  // the plain loss pushes apart neighbours a pixel away, finer than the 3 px the matcher is
  // judged by. 0 = every other correspondence is a negative (the plain InfoNCE).
  double negative_exclusion_px = 0.0;
  // Normal-similarity hard negatives (normal kind only): for each correspondence the
  // hard_negative_count pixels of the other view whose *input* normal (distorted, as the network
  // sees it) is most similar to the query's own input normal, at least hard_negative_min_px from
  // its true position, join its positive as negatives (cross-entropy, target the true position),
  // weighted by hard_negative_weight. The matcher's correct matches lean toward pixels whose raw
  // normals look alike (docs/matching.md, "Normal-similarity hard negatives"); these are those
  // pixels. 0 = off.
  double hard_negative_weight = 0.0;
  int hard_negative_count = 16;
  double hard_negative_min_px = 4.0;
  bool gbr_augmentation = true;      // distort each view's normals by a random GBR
  // Normal kind: every network input (after augmentation) is brought to its canonical GBR
  // (core/gbr.h CanonicalGbr), and the saved model says so (FeatureNetOptions).
  bool canonical_gbr_input = false;
  // Normal kind: the net also sees the GBR-invariant geometry channels of its input
  // (nn/feature_net.h NormalGeometryChannels), and the saved model says so.
  bool geometry_channels = false;
  // Without a checkpoint to resume: start from this model's weights (a net without geometry
  // channels may seed one with them: their first-layer weights start at 0, so training starts
  // from the given model's features) and at step init_step (the per-step draws depend on
  // (seed, step), so a run seeded at a checkpoint's step sees the draws a resumed run would).
  // The optimiser starts afresh.
  std::string init_model;
  int init_step = 0;
  double gbr_sigma = 0.5;            // mu, nu ~ gbr_sigma N(0, 1)
  double log_lambda_sigma = 0.5;     // lambda = exp(log_lambda_sigma N(0, 1))
  bool rotation_scale_augmentation = true;  // random in-plane rotation and scale per view
  double rotation_max_deg = 30.0;   // in-plane rotation per view, uniform in +-this [deg]
  double scale_min = 0.8, scale_max = 1.25;  // image scale range
  double normal_noise_deg = 3.0;     // Gaussian tangent noise on input normals [deg]
  int threads = 2;                   // torch intra-op threads
  uint64_t seed = 1;                 // every random choice derives from (seed, step)
  std::string checkpoint_dir;        // model.pt, optim.pt, state.json; resumed if present
  int checkpoint_every = 200;        // [steps]
  int log_every = 20;                // [steps]
  int val_every = 500;               // [steps]; 0 = only at the end
  std::vector<int> save_at;          // also write <checkpoint_dir>/model_step<N>.pt at these steps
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

// Nearest-neighbour precision within radius_px of a trained extractor on sampler-made
// validation samples (samples with train = false, seeds seed + index).
double FeaturePrecisionFromSampler(const std::string& model_path, size_t count, const FeatureSampleFn& sample,
                                   double radius_px, uint64_t seed, int threads);

// Trains on sampler-made samples (the RM extractor): same loop, checkpoints and logging as
// TrainFeatureNet; validation precision within val_radius_px.
FeatureTrainReport TrainFeatureNetFromSampler(size_t train_count, const FeatureSampleFn& train_sample,
                                              size_t val_count, const FeatureSampleFn& val_sample,
                                              int in_channels, double val_radius_px,
                                              const FeatureTrainOptions& options, const std::string& out_model,
                                              const std::function<void(const std::string&)>& log);

// Trains and writes the final model to out_model (+ .json). Throws std::runtime_error on
// bad data (no pairs, sizes not divisible by 8, ...).
FeatureTrainReport TrainFeatureNet(const std::vector<FeatureTrainingPair>& train,
                                   const std::vector<FeatureTrainingPair>& val,
                                   const FeatureTrainOptions& options, const std::string& out_model,
                                   const std::function<void(const std::string&)>& log);

}  // namespace reflpose
