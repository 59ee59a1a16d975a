#include "reflpose/nn/feature_net.h"

#include "reflpose/nn/checkpoint.h"

#include <cmath>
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
  if (geometry_channels && in_channels != 3) return "geometry_channels needs a 3-channel (normal-map) input";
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
  const int first_in = o.in_channels + (o.geometry_channels ? kGeometryChannels : 0);
  first_ = register_module("first", UNet(first_in, o.mid_channels, o.widths));
  second_ = register_module("second", UNet(o.mid_channels, o.out_channels, o.widths));
}

torch::Tensor NormalGeometryChannels(const torch::Tensor& normals) {
  namespace F = torch::nn::functional;
  torch::NoGradGuard ng;  // a fixed function of the input: nothing to learn through it
  if (normals.dim() != 4 || normals.size(1) != 3) throw std::invalid_argument("NormalGeometryChannels: need B x 3 x H x W");
  const torch::Tensor n = normals.to(torch::kFloat);
  const torch::Tensor inside = (n.norm(2, 1, true) > 0.5).to(torch::kFloat);
  // Gaussian, sigma 2 px, normalised over the mask (separable, 9 taps).
  const double sigma = 2.0;
  std::vector<float> k;
  float ksum = 0.0f;
  for (int i = -4; i <= 4; ++i) {
    k.push_back(static_cast<float>(std::exp(-0.5 * i * i / (sigma * sigma))));
    ksum += k.back();
  }
  for (float& v : k) v /= ksum;
  const torch::Tensor kt = torch::tensor(k);
  auto blur = [&](const torch::Tensor& x) {  // B x C x H x W, per channel
    const int64_t c = x.size(1);
    const torch::Tensor kx = kt.view({1, 1, 1, 9}).repeat({c, 1, 1, 1}), ky = kt.view({1, 1, 9, 1}).repeat({c, 1, 1, 1});
    torch::Tensor y = F::conv2d(x, kx, F::Conv2dFuncOptions().padding({0, 4}).groups(c));
    return F::conv2d(y, ky, F::Conv2dFuncOptions().padding({4, 0}).groups(c));
  };
  // The gradient where the normal faces the camera (|(p, q)| < 6.6), smoothed over those
  // pixels: a GBR maps (p, q) affinely, so the normalised blur commutes with it.
  const torch::Tensor nz = -n.select(1, 2).unsqueeze(1);  // > 0 facing the camera
  const torch::Tensor facing = (nz > 0.15).to(torch::kFloat) * inside;
  const torch::Tensor denom = nz.clamp_min(0.15);
  const torch::Tensor wsum = blur(facing).clamp_min(1e-3);
  const torch::Tensor p = blur(n.select(1, 0).unsqueeze(1) / denom * facing) / wsum;
  const torch::Tensor q = blur(n.select(1, 1).unsqueeze(1) / denom * facing) / wsum;
  // Central differences; defined where the pixel and its four neighbours face the camera.
  auto dx = [](const torch::Tensor& x) { return 0.5 * (F::pad(x, F::PadFuncOptions({0, 2, 0, 0})).narrow(3, 2, x.size(3)) - F::pad(x, F::PadFuncOptions({2, 0, 0, 0})).narrow(3, 0, x.size(3))); };
  auto dy = [](const torch::Tensor& x) { return 0.5 * (F::pad(x, F::PadFuncOptions({0, 0, 0, 2})).narrow(2, 2, x.size(2)) - F::pad(x, F::PadFuncOptions({0, 0, 2, 0})).narrow(2, 0, x.size(2))); };
  const torch::Tensor valid = -F::max_pool2d(-facing, F::MaxPool2dFuncOptions(3).stride(1).padding(1));  // 3x3 erosion
  const torch::Tensor a = dx(p), d = dy(q), b = 0.5 * (dy(p) + dx(q));
  const torch::Tensor s = (0.25 * (a + d) * (a + d) + 0.25 * (a - d) * (a - d) + b * b).sqrt();
  const torch::Tensor inv = 1.0 / (s + 1e-6);
  torch::Tensor out = torch::zeros({n.size(0), kGeometryChannels, n.size(2), n.size(3)});
  out.select(1, 0).copy_((0.5 * (a + d) * inv).squeeze(1));
  out.select(1, 1).copy_((0.5 * (a - d) * inv).squeeze(1));
  out.select(1, 2).copy_((b * inv).squeeze(1));
  for (int64_t i = 0; i < n.size(0); ++i) {
    const torch::Tensor vi = valid[i][0] > 0.5;
    if (vi.sum().item<int64_t>() == 0) continue;
    const double med = s[i][0].masked_select(vi).median().item<double>();
    out[i][3].copy_(((s[i][0] / std::max(med, 1e-9) + 1e-6).log() / 3.0).clamp(-1.0, 1.0));
  }
  return out * valid;
}

void InitFromNarrower(const FeatureNet& from, FeatureNet& to) {
  torch::NoGradGuard ng;
  auto src = from->named_parameters(true);
  auto copy = [&](const std::string& name, torch::Tensor& dst, const torch::Tensor* s) {
    if (s == nullptr) throw std::runtime_error("InitFromNarrower: '" + name + "' missing in the source net");
    if (s->sizes() == dst.sizes()) {
      dst.copy_(*s);
      return;
    }
    // the widened first convolution: out x in x k x k with more input channels
    if (dst.dim() == 4 && s->dim() == 4 && dst.size(0) == s->size(0) && dst.size(1) > s->size(1) &&
        dst.size(2) == s->size(2) && dst.size(3) == s->size(3) && name == "first.down.0.0.weight") {
      dst.zero_();
      dst.narrow(1, 0, s->size(1)).copy_(*s);
      return;
    }
    throw std::runtime_error("InitFromNarrower: '" + name + "' has another shape in the source net");
  };
  for (auto& kv : to->named_parameters(true)) copy(kv.key(), kv.value(), src.find(kv.key()));
  auto bsrc = from->named_buffers(true);
  for (auto& kv : to->named_buffers(true)) copy(kv.key(), kv.value(), bsrc.find(kv.key()));
}

torch::Tensor FeatureNetImpl::forward(torch::Tensor x) {
  namespace F = torch::nn::functional;
  if (options_.geometry_channels) x = torch::cat({x, NormalGeometryChannels(x)}, 1);
  x = torch::relu(first_->forward(x));
  return F::normalize(second_->forward(x), F::NormalizeFuncOptions().dim(1).eps(1e-8));
}

void SaveFeatureNet(FeatureNet& net, const std::string& path) {
  torch::save(net, path);
  const FeatureNetOptions& o = net->options();
  nlohmann::json j = {{"in_channels", o.in_channels}, {"out_channels", o.out_channels},
                      {"widths", o.widths}, {"mid_channels", o.mid_channels}};
  if (o.canonical_gbr_input) j["canonical_gbr_input"] = true;  // absent = false (older models)
  if (o.geometry_channels) j["geometry_channels"] = true;      // absent = false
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
    o.geometry_channels = j.value("geometry_channels", false);
    if ((o.canonical_gbr_input || o.geometry_channels) && o.in_channels != 3)
      throw std::runtime_error("canonical_gbr_input and geometry_channels need a 3-channel (normal-map) model");
    return o;
  });
}

}  // namespace reflpose
