#include "reflpose/nn/feature_extractor.h"

#include <cmath>
#include <stdexcept>

#include "reflpose/core/gbr.h"
#include "reflpose/nn/checkpoint.h"
#include "reflpose/nn/feature_net.h"

namespace reflpose {
namespace {

class TorchFeatureExtractor : public FeatureExtractor {
 public:
  TorchFeatureExtractor(FeatureNet net, int threads) : net_(std::move(net)), threads_(threads) {}

  FeatureMatrix Extract(const Image& given, const Image& mask, FeatureMatrix* pixels) override {
    const int c = net_->options().in_channels;
    Image canonical;
    if (net_->options().canonical_gbr_input) {  // the model was trained on canonical-GBR inputs
      try {  // CanonicalGbr checks the channels and sizes
        canonical = DistortNormalMap(given, mask, CanonicalGbr(given, mask));
      } catch (const std::invalid_argument& e) {
        throw std::runtime_error(std::string("normal features: ") + e.what());
      }
    }
    const Image& input = canonical.empty() ? given : canonical;
    if (input.channels < c) throw std::runtime_error("feature input has fewer channels than the model expects");
    if (input.width % 8 || input.height % 8) throw std::runtime_error("feature input size must be divisible by 8");
    if (mask.width != input.width || mask.height != input.height) throw std::runtime_error("feature input and mask sizes differ");
    torch::set_num_threads(threads_);
    torch::NoGradGuard ng;
    net_->eval();
    torch::Tensor x = torch::zeros({1, c, input.height, input.width});
    auto a = x.accessor<float, 4>();
    for (int y = 0; y < input.height; ++y)
      for (int xx = 0; xx < input.width; ++xx)
        for (int k = 0; k < c; ++k) a[0][k][y][xx] = input.at(xx, y, k);
    namespace F = torch::nn::functional;
    torch::Tensor m = torch::zeros({1, 1, input.height, input.width});
    auto ma = m.accessor<float, 4>();
    for (int y = 0; y < input.height; ++y)
      for (int xx = 0; xx < input.width; ++xx) ma[0][0][y][xx] = mask.at(xx, y) > 0.5f ? 1.0f : 0.0f;
    torch::Tensor acc;
    for (double sc : scales_) {
      torch::Tensor f;
      if (std::abs(sc - 1.0) < 1e-9) {
        f = net_->forward(x);
      } else {
        const int64_t h = std::max<int64_t>(8, std::lround(input.height * sc / 8.0) * 8);
        const int64_t w = std::max<int64_t>(8, std::lround(input.width * sc / 8.0) * 8);
        auto io = F::InterpolateFuncOptions().size(std::vector<int64_t>{h, w}).mode(torch::kBilinear).align_corners(false);
        const torch::Tensor xs = F::interpolate(x, io) * (F::interpolate(m, io) > 0.5).to(torch::kFloat);
        f = net_->forward(xs);
        f = F::interpolate(f, F::InterpolateFuncOptions()
                                  .size(std::vector<int64_t>{input.height, input.width})
                                  .mode(torch::kBilinear)
                                  .align_corners(false));
      }
      acc = acc.defined() ? acc + f : f;
    }
    const torch::Tensor f = F::normalize(acc, F::NormalizeFuncOptions().dim(1).eps(1e-8))[0].contiguous();  // D x H x W
    const int d = static_cast<int>(f.size(0));
    auto fa = f.accessor<float, 3>();
    int n = 0;
    for (float v : mask.data) n += v > 0.5f;
    FeatureMatrix out(n, d);
    if (pixels) pixels->resize(n, 2);
    int r = 0;
    for (int y = 0; y < input.height; ++y) {
      for (int xx = 0; xx < input.width; ++xx) {
        if (!(mask.at(xx, y) > 0.5f)) continue;
        for (int k = 0; k < d; ++k) out(r, k) = fa[k][y][xx];
        if (pixels) {
          (*pixels)(r, 0) = xx + 0.5f;
          (*pixels)(r, 1) = y + 0.5f;
        }
        ++r;
      }
    }
    return out;
  }
  void SetScales(const std::vector<double>& scales) override {
    for (double s : scales) {
      if (!(s >= 0.25 && s <= 4.0)) throw std::runtime_error("feature scales must lie in [0.25, 4]");
    }
    scales_ = scales.empty() ? std::vector<double>{1.0} : scales;
  }
  int input_channels() const override { return net_->options().in_channels; }
  int dimension() const override { return net_->options().out_channels; }

 private:
  FeatureNet net_;
  int threads_;
  std::vector<double> scales_{1.0};
};

}  // namespace

Image NormalGeometryImage(const Image& normals) {
  if (normals.channels != 3) throw std::runtime_error("NormalGeometryImage: need a 3-channel normal map");
  return TensorToImage(NormalGeometryChannels(ImageToTensor(normals, 3).unsqueeze(0))[0]);
}

std::unique_ptr<FeatureExtractor> FeatureExtractor::Load(const std::string& path, int threads) {
  return std::make_unique<TorchFeatureExtractor>(LoadFeatureNet(path), threads);
}

}  // namespace reflpose
