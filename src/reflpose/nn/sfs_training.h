// Supervised training of the single-view networks (nn/sfs_net.h; paper supplement D,
// REFERENCE-NOTES "Single-view shape"): the RM / normal alternation is unrolled from the
// silhouette's normals and every iteration is supervised, normals by 1 - cos against the
// ground truth (optionally in part after each view's best GBR fit, gbr_loss_weight), RMs by
// L1 in log1p units against the rendered ground-truth RM.
// Augmentation: horizontal / vertical flips (image, normals and RM flipped together: a
// mirrored environment); teacher forcing of the RM seen by the normal network. Checkpoints, resume, SIGINT-safe, progress, a validation metric.
// This header is LibTorch-free (the CLI and pipeline drive training and inference).
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "reflpose/core/image.h"

namespace reflpose {

// One view at the working size (a crop around the mask; S x S, S divisible by 8).
struct SfsView {
  Image image;         // S x S x 3 linear radiance
  Image mask;          // S x S x 1, object where > 0.5
  Image init_normals;  // S x S x 3 starting normals (the silhouette's), 0 outside
  Image normals;       // S x S x 3 ground-truth normals (training / evaluation), may be empty
  Image rm;            // R x R x 3 ground-truth RM, reflection layout, radiance units (training), may be empty
};

// Radiance scale of a view: the median luminance of its object pixels (inputs and RMs are
// log1p(radiance / scale)). Throws std::invalid_argument on an empty mask.
double SfsRadianceScale(const Image& image, const Image& mask);

// RM side [texels] of the networks trained by TrainSfsNet (ground-truth RMs are resampled to it).
int SfsDefaultRmSize();

struct SfsTrainOptions {
  int steps = 3000;              // optimiser steps in total (resume continues to this)
  int batch = 8;                 // views per step
  double learning_rate = 1e-3;   // Adam
  double rm_weight = 0.5;        // weight of the RM L1 (log1p units) against the normal 1 - cos
  double gbr_loss_weight = 0.0;  // weight w of the GBR-invariant normal loss: (1 - w) (1 - cos) +
                                 // w (1 - cos after the view's best linear GBR fit); 0 = plain
  int iterations = 2;            // unrolled RM / normal alternations
  bool residual_input = false;   // SfsNetOptions::residual_input of a new model
  std::vector<int> refine_widths = {32, 64};  // SfsNetOptions::refine_widths of a new model
  bool flips = true;             // flip augmentation
  double teacher_rm_prob = 0.0;  // per view and iteration: the normal network sees the ground-truth RM
                                 // instead of the RM network's (teacher forcing of the RM lookup)
  int threads = 2;               // torch intra-op threads
  uint64_t seed = 1;             // every random choice derives from (seed, step)
  std::string checkpoint_dir;    // model.pt, optim.pt, state.json; resumed if present
  int checkpoint_every = 100;    // [steps]
  int log_every = 10;            // [steps]
  int val_every = 250;           // [steps]; 0 = only at the end
  std::string Check() const;
};

struct SfsTrainReport {
  int steps_done = 0;           // total steps including resumed ones
  double last_loss = 0.0;       // mean loss of the last logged window
  double val_error_deg = 0.0;   // mean angular error of the last iteration's normals on val [deg]
  double wall_s = 0.0;          // this run's wall time [s]
  bool interrupted = false;     // stopped by SIGINT/SIGTERM (a checkpoint was written)
};

// Trains and writes the final model to out_model (+ .json). Throws std::runtime_error on
// bad data (no views, mismatched sizes, missing ground truth).
SfsTrainReport TrainSfsNet(const std::vector<SfsView>& train, const std::vector<SfsView>& val,
                           const SfsTrainOptions& options, const std::string& out_model,
                           const std::function<void(const std::string&)>& log);

struct SfsPrediction {
  Image normals;               // S x S x 3 unit normals of the last iteration, 0 outside the mask
  Image rm;                    // R x R x 3 RM through the final normals, reflection layout, radiance units
  std::vector<Image> iteration_normals;  // every iteration's normals (the last = normals)
};

// LibTorch-free inference interface to a trained single-view model.
class SfsEstimator {
 public:
  virtual ~SfsEstimator() = default;
  // Loads a model written by SaveSfsNet (path + ".json"). Throws std::runtime_error with a
  // one-line message when missing or malformed.
  static std::unique_ptr<SfsEstimator> Load(const std::string& path, int threads = 2);
  // Runs `iterations` alternations (<= 0: the model's default) under NoGradGuard / eval().
  // view.image, view.mask, view.init_normals are used. Throws std::invalid_argument on
  // sizes that differ or are not divisible by 8.
  virtual SfsPrediction Run(const SfsView& view, int iterations) = 0;
  // Test-time flip averaging: Run evaluates the view and its horizontal, vertical and double
  // flips in one batch (the flips of training), flips the normals back, averages and
  // renormalises them; the RM is then estimated through the averaged normals. Off by default.
  virtual void SetFlipAveraging(bool on) = 0;
  virtual int rm_size() const = 0;
  virtual int default_iterations() const = 0;
};

// Diagnosis of the explicit RM lookup (nn/sfs_net.h RmLookup) on views with ground truth
// (normals and RM): pixel-weighted mean angular errors [deg], raw and after each view's bounded
// linear GBR fit, of the starting normals, of the local lookup's normals (renormalised) in
// the ground-truth RM from the starting normals (once and iterated), of the global lookup,
// and, with a model, of its normals and of the local lookup in its own RMs. One line per
// figure. Throws std::runtime_error on views without ground truth.
std::vector<std::string> SfsLookupReport(const std::vector<SfsView>& views, const std::string& model_path, int cells,
                                         const std::vector<double>& color_sigmas,
                                         const std::vector<double>& normal_sigmas_deg, int threads);

}  // namespace reflpose
