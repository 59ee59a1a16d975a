// Internal (LibTorch) helpers shared by the nn training loops and model files: checkpoint
// directories (model.pt loadable as a model, optim.pt, state.json with the step) and models
// stored as weights + a JSON options sidecar (path + ".json"); Image <-> tensor copies.
#pragma once

#include <torch/torch.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <functional>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>

#include "reflpose/core/image.h"

namespace reflpose {

// Image (H x W x C) -> C' x H x W float tensor (channels beyond the image's repeat its last).
inline torch::Tensor ImageToTensor(const Image& im, int channels) {
  torch::Tensor t = torch::zeros({channels, im.height, im.width});
  auto a = t.accessor<float, 3>();
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < im.width; ++x)
      for (int c = 0; c < channels; ++c) a[c][y][x] = im.at(x, y, std::min(c, im.channels - 1));
  return t;
}

// C x H x W tensor -> Image.
inline Image TensorToImage(const torch::Tensor& t) {
  torch::Tensor c = t.contiguous();
  Image im(static_cast<int>(c.size(2)), static_cast<int>(c.size(1)), static_cast<int>(c.size(0)));
  auto a = c.accessor<float, 3>();
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < im.width; ++x)
      for (int k = 0; k < im.channels; ++k) im.at(x, y, k) = a[k][y][x];
  return im;
}

}  // namespace reflpose

namespace reflpose::checkpoint {

// Resumes net and optimiser from dir/state.json when present (creating dir otherwise);
// returns the step reached (0 without a checkpoint).
template <typename Net>
int Resume(const std::string& dir, Net& net, torch::optim::Optimizer& opt, const std::function<void(const std::string&)>& log) {
  namespace fs = std::filesystem;
  if (dir.empty()) return 0;
  const fs::path ck(dir);
  fs::create_directories(ck);
  if (!fs::exists(ck / "state.json")) return 0;
  std::ifstream in(ck / "state.json");
  const int step = nlohmann::json::parse(in).at("step").get<int>();
  torch::load(net, (ck / "model.pt").string());
  torch::load(opt, (ck / "optim.pt").string());
  log("resumed from " + (ck / "state.json").string() + " at step " + std::to_string(step));
  return step;
}

// Writes dir/model.pt through save_model (weights + sidecar), optim.pt and state.json.
inline void Save(const std::string& dir, const std::function<void(const std::string&)>& save_model,
                 torch::optim::Optimizer& opt, int step) {
  if (dir.empty()) return;
  const std::filesystem::path ck(dir);
  save_model((ck / "model.pt").string());
  torch::save(opt, (ck / "optim.pt").string());
  std::ofstream(ck / "state.json") << nlohmann::json{{"step", step}}.dump() << "\n";
}

// Loads a model saved with its options sidecar: parse maps the sidecar JSON to the net's
// options (throwing on a bad field); errors are one line naming the file.
template <typename Net, typename Options>
Net LoadWithSidecar(const std::string& path, const std::function<Options(const nlohmann::json&)>& parse) {
  if (!std::filesystem::exists(path)) throw std::runtime_error(path + ": model file not found");
  std::ifstream in(path + ".json");
  if (!in) throw std::runtime_error(path + ".json: model options file not found");
  Options o;
  try {
    o = parse(nlohmann::json::parse(in));
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ".json: malformed model options (" + std::string(e.what()) + ")");
  }
  Net net(o);
  try {
    torch::load(net, path);
  } catch (const std::exception& e) {
    throw std::runtime_error(path + ": weights do not fit the options in " + path + ".json");
  }
  net->eval();
  return net;
}

}  // namespace reflpose::checkpoint
