// LibTorch-free interface to a trained feature extractor (for pipeline and CLI code).
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "reflpose/core/image.h"
#include "reflpose/core/types.h"

namespace reflpose {

class FeatureExtractor {
 public:
  virtual ~FeatureExtractor() = default;
  // Loads a model written by SaveFeatureNet (path + ".json" sidecar). Throws
  // std::runtime_error with a one-line message when missing or malformed.
  static std::unique_ptr<FeatureExtractor> Load(const std::string& path, int threads = 2);
  // Per-pixel unit descriptors of an H x W x C input (C = the model's input channels, H and
  // W divisible by 8), under NoGradGuard with eval(). Returns one row per pixel where
  // mask > 0.5, in row-major pixel order; `pixels` gets their (x + 0.5, y + 0.5) centres.
  virtual FeatureMatrix Extract(const Image& input, const Image& mask, FeatureMatrix* pixels) = 0;
  // Test-time scale averaging (REFERENCE: three scales for normal maps): the input is
  // resampled by each factor (bilinear; inputs multiplied by the resampled mask), features
  // are resampled back, averaged and renormalised. Default {1}.
  virtual void SetScales(const std::vector<double>& scales) = 0;
  virtual int input_channels() const = 0;
  virtual int dimension() const = 0;
};

// The GBR-invariant geometry channels of an H x W x 3 camera-frame normal map (0 outside the
// object; nn/feature_net.h NormalGeometryChannels) as an H x W x 4 image, 0 where undefined.
Image NormalGeometryImage(const Image& normals);

}  // namespace reflpose
