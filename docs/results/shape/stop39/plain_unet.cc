// Throwaway: can a plain UNet (image + mask + silhouette normals -> normals) overfit the views
// the sfs overfit run trains on? Prints the mean angular error [deg] over all views (eval mode).
#include <torch/torch.h>
#include <cstdio>
#include <random>
#include "reflpose/nn/feature_net.h"
#include "reflpose/nn/checkpoint.h"
#include "reflpose/nn/sfs_training.h"
#include "reflpose/pipeline/sfs_data.h"
using namespace reflpose;
namespace F = torch::nn::functional;
int main(int argc, char** argv) {
  const std::string dir = argv[1];
  const int pairs = std::atoi(argv[2]), steps = std::atoi(argv[3]);
  const bool use_image = argc > 4 ? std::atoi(argv[4]) != 0 : true;
  torch::manual_seed(5);
  torch::set_num_threads(2);
  auto views = LoadSfsViews(dir, pairs, 128, SfsDefaultRmSize(), true);
  std::vector<torch::Tensor> X, G, M;
  for (auto& dv : views) {
    const SfsView& v = dv.view;
    const double scale = SfsRadianceScale(v.image, v.mask);
    torch::Tensor m = (ImageToTensor(v.mask, 1) > 0.5).to(torch::kFloat);
    torch::Tensor li = torch::log1p(ImageToTensor(v.image, 3).clamp_min(0.0) / scale) * m;
    if (!use_image) li = li * 0.0;
    torch::Tensor init = ImageToTensor(v.init_normals, 3) * m;
    X.push_back(torch::cat({li, m, init}, 0));
    G.push_back(ImageToTensor(v.normals, 3) * m);
    M.push_back(m);
  }
  torch::Tensor x = torch::stack(X), g = torch::stack(G), m = torch::stack(M);
  const int64_t N = x.size(0);
  UNet net(7, 3, std::vector<int>{16, 32, 64, 128});
  torch::optim::Adam opt(net->parameters(), torch::optim::AdamOptions(1e-3));
  auto out = [&](const torch::Tensor& in) {
    torch::Tensor y = net->forward(in) + in.narrow(1, 4, 3);
    torch::Tensor n = torch::stack({y.select(1, 0), y.select(1, 1), -F::softplus(-y.select(1, 2)) - 1e-3}, 1);
    return F::normalize(n, F::NormalizeFuncOptions().dim(1).eps(1e-8));
  };
  auto err = [&]() {
    torch::NoGradGuard ng;
    net->eval();
    torch::Tensor n = out(x);
    torch::Tensor d = torch::acos((n * g).sum(1, true).clamp(-1, 1)) * (180.0 / M_PI);
    torch::Tensor di = torch::acos((x.narrow(1, 4, 3) * g).sum(1, true).clamp(-1, 1)) * (180.0 / M_PI);
    net->train();
    return std::make_pair((d * m).sum().item<double>() / m.sum().item<double>(), (di * m).sum().item<double>() / m.sum().item<double>());
  };
  std::mt19937 rng(5);
  auto e0 = err();
  std::printf("views %ld, silhouette %.2f deg, start %.2f deg\n", (long)N, e0.second, e0.first);
  for (int s = 1; s <= steps; ++s) {
    std::vector<int64_t> idx;
    for (int k = 0; k < 8; ++k) idx.push_back(std::uniform_int_distribution<int64_t>(0, N - 1)(rng));
    torch::Tensor ii = torch::tensor(idx);
    torch::Tensor n = out(x.index_select(0, ii));
    torch::Tensor gg = g.index_select(0, ii), mm = m.index_select(0, ii);
    torch::Tensor loss = ((1.0 - (n * gg).sum(1, true)) * mm).sum() / mm.sum();
    opt.zero_grad();
    loss.backward();
    opt.step();
    if (s % 25 == 0) {
      auto e = err();
      std::printf("step %d loss %.4f eval error %.2f deg\n", s, loss.item<double>(), e.first);
      std::fflush(stdout);
    }
  }
}
