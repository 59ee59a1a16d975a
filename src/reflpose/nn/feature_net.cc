#include "reflpose/nn/feature_net.h"

#include "reflpose/nn/checkpoint.h"

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace reflpose {
namespace {

torch::nn::Sequential ConvBlock(int in, int out) {
  namespace nn = torch::nn;
  return nn::Sequential(
      nn::Conv2d(nn::Conv2dOptions(in, out, 3).padding(1).bias(false)), nn::BatchNorm2d(out),
      nn::ReLU(), nn::Conv2d(nn::Conv2dOptions(out, out, 3).padding(1).bias(false)),
      nn::BatchNorm2d(out), nn::ReLU());
}

}  // namespace

std::string FeatureNetOptions::Check() const {
  if (in_channels < 1 || out_channels < 1 || mid_channels < 1) return "channel counts must be >= 1";
  if (widths.size() < 2) return "need at least two UNet levels";
  for (int w : widths) {
    if (w < 1) return "UNet widths must be >= 1";
  }
  return "";
}

UNetImpl::UNetImpl(int in_channels, int out_channels, const std::vector<int>& widths)
    : levels_(static_cast<int>(widths.size())) {
  down_ = register_module("down", torch::nn::ModuleList());
  up_ = register_module("up", torch::nn::ModuleList());
  int c = in_channels;
  for (int w : widths) {
    down_->push_back(ConvBlock(c, w));
    c = w;
  }
  for (int l = levels_ - 2; l >= 0; --l) {
    up_->push_back(ConvBlock(c + widths[l], widths[l]));
    c = widths[l];
  }
  head_ = register_module("head", torch::nn::Conv2d(torch::nn::Conv2dOptions(c, out_channels, 1)));
}

torch::Tensor UNetImpl::forward(torch::Tensor x) {
  namespace F = torch::nn::functional;
  std::vector<torch::Tensor> skips;
  for (int l = 0; l < levels_; ++l) {
    if (l > 0) x = F::avg_pool2d(x, F::AvgPool2dFuncOptions(2));
    x = down_[l]->as<torch::nn::Sequential>()->forward(x);
    if (l < levels_ - 1) skips.push_back(x);
  }
  for (int k = 0; k < levels_ - 1; ++k) {
    const torch::Tensor& s = skips[levels_ - 2 - k];
    x = F::interpolate(x, F::InterpolateFuncOptions()
                              .size(std::vector<int64_t>{s.size(2), s.size(3)})
                              .mode(torch::kBilinear)
                              .align_corners(false));
    x = up_[k]->as<torch::nn::Sequential>()->forward(torch::cat({x, s}, 1));
  }
  return head_->forward(x);
}

FeatureNetImpl::FeatureNetImpl(const FeatureNetOptions& o) : options_(o) {
  const std::string bad = o.Check();
  if (!bad.empty()) throw std::invalid_argument("invalid feature-net options: " + bad);
  first_ = register_module("first", UNet(o.in_channels, o.mid_channels, o.widths));
  second_ = register_module("second", UNet(o.mid_channels, o.out_channels, o.widths));
}

torch::Tensor FeatureNetImpl::forward(torch::Tensor x) {
  namespace F = torch::nn::functional;
  x = torch::relu(first_->forward(x));
  return F::normalize(second_->forward(x), F::NormalizeFuncOptions().dim(1).eps(1e-8));
}

void SaveFeatureNet(FeatureNet& net, const std::string& path) {
  torch::save(net, path);
  const FeatureNetOptions& o = net->options();
  nlohmann::json j = {{"in_channels", o.in_channels}, {"out_channels", o.out_channels},
                      {"widths", o.widths}, {"mid_channels", o.mid_channels}};
  if (o.canonical_gbr_input) j["canonical_gbr_input"] = true;  // absent = false (older models)
  std::ofstream(path + ".json") << j.dump(1) << "\n";
}

FeatureNet LoadFeatureNet(const std::string& path) {
  return checkpoint::LoadWithSidecar<FeatureNet, FeatureNetOptions>(path, [](const nlohmann::json& j) {
    FeatureNetOptions o;
    o.in_channels = j.at("in_channels");
    o.out_channels = j.at("out_channels");
    o.widths = j.at("widths").get<std::vector<int>>();
    o.mid_channels = j.at("mid_channels");
    o.canonical_gbr_input = j.value("canonical_gbr_input", false);
    if (o.canonical_gbr_input && o.in_channels != 3)
      throw std::runtime_error("canonical_gbr_input needs a 3-channel (normal-map) model");
    return o;
  });
}

}  // namespace reflpose
