// Per-pixel correspondence features (paper 3.5, supplement E; REFERENCE-NOTES
// "Correspondence features"): two UNets in series, average-pool down, bilinear up,
// BatchNorm + ReLU, a D-dimensional L2-normalised output per pixel.
//
// Size (CPU budget, 2 cores, about an hour of training): widths 16-32-64-128 over three
// poolings instead of the reference's 64-512; inputs at 128 x 128. LibTorch is included
// only in nn/ and shape/ sources (DESIGN.md).
#pragma once

#include <torch/torch.h>

#include <string>
#include <vector>

namespace reflpose {

struct FeatureNetOptions {
  int in_channels = 3;                       // normal map: 3; RM input: 10
  int out_channels = 36;                     // descriptor dimension D
  std::vector<int> widths = {16, 32, 64, 128};  // per level (levels - 1 poolings)
  int mid_channels = 32;                     // output of the first UNet
  // The normal-map input is brought to its canonical GBR (core/gbr.h CanonicalGbr) before the
  // net sees it, in training and by every user of the model (FeatureExtractor::Extract).
  bool canonical_gbr_input = false;
  // Normal-map models only: the net also sees kGeometryChannels channels computed from its
  // input normals (NormalGeometryChannels), appended before the first UNet. They are exactly
  // invariant to a GBR of the input (lambda > 0), so they carry the same values at
  // corresponding pixels of two differently distorted views.
  bool geometry_channels = false;
  std::string Check() const;
};

// Fixed (not learned) per-pixel geometry of a distorted normal map: B x 3 x H x W camera-frame
// normals (0 outside the object) -> B x kGeometryChannels x H x W, 0 where undefined.
// With p = n_x / (-n_z), q = n_y / (-n_z) (the surface gradient; a GBR maps it to
// lambda (p, q) + (mu, nu)) smoothed over the mask (Gaussian, sigma 2 px), and the symmetric
// part H = [[a, b], [b, d]] of its image Jacobian (central differences), the channels are
// (a + d) / 2s, (a - d) / 2s, b / s with s = sqrt(((a + d) / 2)^2 + ((a - d) / 2)^2 + b^2), a unit
// vector (GBR-invariant: H scales by lambda), and
// log(s / median s over the object) / 3 clamped to [-1, 1] (where the shape bends, relative to
// the whole object). The sign of det H (elliptic / hyperbolic points) is also invariant to a
// rotation of the object.
constexpr int kGeometryChannels = 4;
torch::Tensor NormalGeometryChannels(const torch::Tensor& normals);

class UNetImpl : public torch::nn::Module {
 public:
  UNetImpl(int in_channels, int out_channels, const std::vector<int>& widths);
  torch::Tensor forward(torch::Tensor x);

 private:
  torch::nn::ModuleList down_{nullptr}, up_{nullptr};
  torch::nn::Conv2d head_{nullptr};
  int levels_ = 0;
};
TORCH_MODULE(UNet);

class FeatureNetImpl : public torch::nn::Module {
 public:
  explicit FeatureNetImpl(const FeatureNetOptions& options = {});
  // x: B x in_channels x H x W (H, W divisible by 2^(levels-1)) -> B x D x H x W, unit norm.
  torch::Tensor forward(torch::Tensor x);
  const FeatureNetOptions& options() const { return options_; }

 private:
  FeatureNetOptions options_;
  UNet first_{nullptr}, second_{nullptr};
};
TORCH_MODULE(FeatureNet);

// Saves / loads weights plus an options sidecar (path + ".json"). Load throws
// std::runtime_error with a one-line message if the file is missing or does not fit.
void SaveFeatureNet(FeatureNet& net, const std::string& path);
FeatureNet LoadFeatureNet(const std::string& path);

// Copies the parameters and buffers of `from` into `to` wherever names and shapes agree; the
// first convolution may have more input channels in `to` (a net widened by geometry channels):
// its leading channels are copied and the others set to 0, so that the widened net computes the
// same features as `from` until it is trained. Throws std::runtime_error if any other parameter
// is missing or has another shape.
void InitFromNarrower(const FeatureNet& from, FeatureNet& to);

}  // namespace reflpose
