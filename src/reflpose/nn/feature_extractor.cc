#include "reflpose/nn/feature_extractor.h"

#include <stdexcept>

#include "reflpose/nn/feature_net.h"

namespace reflpose {
namespace {

class TorchFeatureExtractor : public FeatureExtractor {
 public:
  TorchFeatureExtractor(FeatureNet net, int threads) : net_(std::move(net)), threads_(threads) {}

  FeatureMatrix Extract(const Image& input, const Image& mask, FeatureMatrix* pixels) override {
    const int c = net_->options().in_channels;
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
    const torch::Tensor f = net_->forward(x)[0].contiguous();  // D x H x W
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
  int input_channels() const override { return net_->options().in_channels; }
  int dimension() const override { return net_->options().out_channels; }

 private:
  FeatureNet net_;
  int threads_;
};

}  // namespace

std::unique_ptr<FeatureExtractor> FeatureExtractor::Load(const std::string& path, int threads) {
  return std::make_unique<TorchFeatureExtractor>(LoadFeatureNet(path), threads);
}

}  // namespace reflpose
