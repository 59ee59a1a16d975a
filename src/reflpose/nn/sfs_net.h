// Single-view shape networks (paper 3.5 and supplement D; REFERENCE-NOTES "Single-view
// shape", after DeepShaRM): an RM network that decodes a full reflectance map from the
// (normal, radiance) samples scattered onto the hemisphere grid, and a normal network in
// which every pixel's features attend over coarse RM cells (a radiance lookup in the RM)
// to infer its normal. The two alternate (SfsNet::forward).
//
// Size (CPU budget, 2 cores, about an hour of training): images at 128 x 128, RMs at
// 64 x 64 in the reflection layout, UNet widths 16-32-64-128, attention over the 8 x 8 = 64
// cells of the RM grid (the reference also uses 64 cells). LibTorch is included only in
// nn/ and shape/ sources.
#pragma once

#include <torch/torch.h>

#include <string>
#include <vector>

#include "reflpose/nn/feature_net.h"

namespace reflpose {

struct SfsNetOptions {
  int rm_size = 64;                          // RM grid side, reflection layout [texels]
  int cells = 8;                             // attention grid side (cells x cells RM cells)
  std::vector<int> widths = {16, 32, 64, 128};  // UNet widths per level
  int key_dim = 32;                          // attention key / query dimension
  int value_dim = 16;                        // attention value features (plus the cell normal)
  int context_dim = 16;                      // per-pixel context features beside the query
  int iterations = 2;                        // RM / normal alternations (training and default inference)
  std::vector<int> refine_widths = {32, 64};  // widths of the normal network's refinement UNet
  bool residual_input = false;               // the normal network corrects its input normals (true) or
                                             // the attended cell normal (false, the committed models)
  std::string Check() const;
};

// Explicit radiance lookup in an RM: for every object pixel, the RM cells (the RM
// average-pooled to cells x cells, cells whose centre is on the disk) weighted by
// exp(-|x - e_k|^2 / (2 color_sigma^2)) with x the pixel's and e_k the cell's log1p
// radiance; "local" also multiplies by exp(-(1 - n . n_k) / (1 - cos normal_sigma)) with n
// the pixel's current normal. Returns B x 7 x H x W (0 outside the mask, no gradient): the
// weighted mean cell normal of the local lookup (3; not renormalised, its length shows the
// spread), of the global one (3), and the smallest radiance distance min_k |x - e_k| (1).
// log_image B x 3 x H x W, mask B x 1 x H x W, normals B x 3 x H x W, log_rm B x 3 x s x s.
torch::Tensor RmLookup(const torch::Tensor& log_image, const torch::Tensor& mask, const torch::Tensor& normals,
                       const torch::Tensor& log_rm, int cells, double color_sigma, double normal_sigma_deg);

// Texel grid helpers of the reflection layout at side s: B x 3 x s x s channels (a, b,
// on-disk) and the 3 x s x s texel normals.
torch::Tensor ReflectionDiskChannels(int s);
torch::Tensor ReflectionTexelNormals(int s);

// Scatters pixels (log radiance, normal) of B views onto the s x s reflection-layout grid
// (nearest texel): returns B x 4 x s x s = mean log radiance (3) and log1p(count) (1).
// `log_image` B x 3 x H x W, `normals` B x 3 x H x W, `mask` B x 1 x H x W.
torch::Tensor ScatterToRm(const torch::Tensor& log_image, const torch::Tensor& normals, const torch::Tensor& mask,
                          int s);

class RmNetImpl : public torch::nn::Module {
 public:
  explicit RmNetImpl(const SfsNetOptions& o);
  // scatter: B x 4 x s x s (ScatterToRm) -> B x 3 x s x s log1p radiance (0 off the disk).
  torch::Tensor forward(const torch::Tensor& scatter);

 private:
  UNet unet_{nullptr};
  torch::Tensor disk_;
};
TORCH_MODULE(RmNet);

class NormalNetImpl : public torch::nn::Module {
 public:
  explicit NormalNetImpl(const SfsNetOptions& o);
  // log_image B x 3 x H x W, mask B x 1 x H x W, normals (current) B x 3 x H x W,
  // log_rm B x 3 x s x s -> B x 3 x H x W unit normals with n_z < 0 (0 outside the mask).
  torch::Tensor forward(const torch::Tensor& log_image, const torch::Tensor& mask, const torch::Tensor& normals,
                        const torch::Tensor& log_rm);

 private:
  SfsNetOptions o_;
  UNet pixel_{nullptr}, refine_{nullptr};
  torch::nn::Sequential rm_enc_{nullptr};
  torch::nn::Conv2d key_{nullptr}, value_{nullptr};
  torch::Tensor disk_, cell_normals_, cell_valid_;
};
TORCH_MODULE(NormalNet);

struct SfsOutput {
  std::vector<torch::Tensor> normals;  // per iteration, B x 3 x H x W
  std::vector<torch::Tensor> log_rms;  // per iteration, B x 3 x s x s
};

class SfsNetImpl : public torch::nn::Module {
 public:
  explicit SfsNetImpl(const SfsNetOptions& o = {});
  // Alternates `iterations` times from the initial normals (e.g. the silhouette's):
  // RM <- RmNet(scatter(image, normals)), normals <- NormalNet(image, mask, normals, RM).
  // Training only: where teacher (B x 1 x 1 x 1 per iteration, 0/1) is 1, the normal network
  // sees teacher_rm (the ground truth) instead of the RM network's output (teacher forcing).
  SfsOutput forward(const torch::Tensor& log_image, const torch::Tensor& mask, const torch::Tensor& init_normals,
                    int iterations, const torch::Tensor& teacher_rm = {},
                    const std::vector<torch::Tensor>& teacher = {});
  // The RM network alone: the RM seen through the given normals.
  torch::Tensor EstimateRm(const torch::Tensor& log_image, const torch::Tensor& mask, const torch::Tensor& normals);
  const SfsNetOptions& options() const { return o_; }

 private:
  SfsNetOptions o_;
  RmNet rm_{nullptr};
  NormalNet normal_{nullptr};
};
TORCH_MODULE(SfsNet);

// Training losses of the normals (B x 3 x S x S unit normals, B x 1 x S x S mask).
// NormalLoss: mean(1 - cos(n, gt)) over the object pixels of the batch.
torch::Tensor NormalLoss(const torch::Tensor& n, const torch::Tensor& gt, const torch::Tensor& mask);
// Per view, the GBR (mu, nu, lambda) that best undistorts n towards gt: the linear least
// squares cross(gt, G^T n) = 0 with G^T n = (n_x + mu n_z, n_y + nu n_z, lambda n_z) (as
// shape/shape_metrics' FitGbr starts), projected onto the solver's bounds (|mu|, |nu| <= 3,
// |log lambda| <= 2); a view whose solution has lambda <= 0 keeps the identity. B x 3, no
// gradient (the fit is a constant of the loss).
torch::Tensor FitGbrLinear(const torch::Tensor& n, const torch::Tensor& gt, const torch::Tensor& mask);
// Norm(G^T n) for per-view GBRs (B x 3: mu, nu, lambda); gradients flow through n.
torch::Tensor UndistortGbr(const torch::Tensor& n, const torch::Tensor& gbr);
// (1 - w) mean(1 - cos(n, gt)) + w mean(1 - cos(Norm(G^T n), gt)), G fitted per view by
// FitGbrLinear (per view the better of the fit and the identity, as the metric takes);
// pixel-weighted over the batch. w = 0 is NormalLoss.
torch::Tensor MixedNormalLoss(const torch::Tensor& n, const torch::Tensor& gt, const torch::Tensor& mask, double w);

// Weights + options sidecar (path + ".json"); Load throws std::runtime_error with a
// one-line message when the file is missing or does not fit.
void SaveSfsNet(SfsNet& net, const std::string& path);
SfsNet LoadSfsNet(const std::string& path);

}  // namespace reflpose
