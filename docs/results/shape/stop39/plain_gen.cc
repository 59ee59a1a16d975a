// Throwaway (stop 39): a plain UNet (log image + mask + silhouette normals -> a correction of the
// silhouette normals) trained on a split, against models/sfs on held-out views, both scored the
// same way (pixel-weighted mean angle, raw and after the bounded linear GBR fit of train sfs).
#include <torch/torch.h>
#include <chrono>
#include <cstdio>
#include <random>
#include "reflpose/nn/feature_net.h"
#include "reflpose/nn/checkpoint.h"
#include "reflpose/nn/sfs_net.h"
#include "reflpose/nn/sfs_training.h"
#include "reflpose/pipeline/sfs_data.h"
using namespace reflpose;
namespace F = torch::nn::functional;
struct Set { torch::Tensor x, g, m; };
Set Load(const std::string& dir, int pairs) {
  auto views = LoadSfsViews(dir, pairs, 128, SfsDefaultRmSize(), true);
  std::vector<torch::Tensor> X, G, M;
  for (auto& dv : views) {
    const SfsView& v = dv.view;
    const double scale = SfsRadianceScale(v.image, v.mask);
    torch::Tensor m = (ImageToTensor(v.mask, 1) > 0.5).to(torch::kFloat);
    torch::Tensor li = torch::log1p(ImageToTensor(v.image, 3).clamp_min(0.0) / scale) * m;
    X.push_back(torch::cat({li, m, ImageToTensor(v.init_normals, 3) * m}, 0));
    G.push_back(ImageToTensor(v.normals, 3) * m);
    M.push_back(m);
  }
  return {torch::stack(X), torch::stack(G), torch::stack(M)};
}
void Score(const char* name, const torch::Tensor& n, const Set& s) {
  torch::NoGradGuard ng;
  auto deg = [&](const torch::Tensor& x) {
    return (torch::acos((x * s.g).sum(1, true).clamp(-1.0, 1.0)) * (180.0 / M_PI) * s.m).sum({1, 2, 3});
  };
  torch::Tensor raw = deg(n), fit = torch::minimum(deg(UndistortGbr(n, FitGbrLinear(n, s.g, s.m))), raw);
  const double px = s.m.sum().item<double>();
  std::printf("  %-12s raw %.2f  after linear GBR %.2f deg (%ld views)\n", name, raw.sum().item<double>() / px,
              fit.sum().item<double>() / px, (long)s.x.size(0));
  std::fflush(stdout);
}
int main(int argc, char** argv) {
  const std::string train_dir = argv[1], val_dir = argv[2], test_dir = argv[3];
  const int steps = std::atoi(argv[4]), eval_every = std::atoi(argv[5]);
  torch::manual_seed(5);
  torch::set_num_threads(2);
  auto t0 = std::chrono::steady_clock::now();
  Set tr = Load(train_dir, argc > 6 ? std::atoi(argv[6]) : 0), va = Load(val_dir, 30), te = Load(test_dir, 0);
  std::printf("loaded %ld train, %ld val, %ld test views in %.0f s\n", (long)tr.x.size(0), (long)va.x.size(0),
              (long)te.x.size(0), std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
  {
    torch::NoGradGuard ng;
    SfsNet sfs = LoadSfsNet("models/sfs/model.pt");
    sfs->eval();
    for (auto* s : {&va, &te}) {
      std::vector<torch::Tensor> outs;
      for (int64_t b = 0; b < s->x.size(0); b += 16) {
        const int64_t k = std::min<int64_t>(16, s->x.size(0) - b);
        torch::Tensor x = s->x.narrow(0, b, k);
        outs.push_back(sfs->forward(x.narrow(1, 0, 3), x.narrow(1, 3, 1), x.narrow(1, 4, 3), 2).normals.back());
      }
      std::printf("%s:\n", s == &va ? "validation" : "test");
      Score("silhouette", s->x.narrow(1, 4, 3), *s);
      Score("models/sfs", torch::cat(outs), *s);
    }
  }
  UNet net(7, 3, std::vector<int>{16, 32, 64, 128});
  torch::optim::Adam opt(net->parameters(), torch::optim::AdamOptions(1e-3));
  auto out = [&](const torch::Tensor& in) {
    torch::Tensor y = net->forward(in) + in.narrow(1, 4, 3);
    torch::Tensor n = torch::stack({y.select(1, 0), y.select(1, 1), -F::softplus(-y.select(1, 2)) - 1e-3}, 1);
    return F::normalize(n, F::NormalizeFuncOptions().dim(1).eps(1e-8)) * in.narrow(1, 3, 1);
  };
  auto eval = [&](int step) {
    torch::NoGradGuard ng;
    net->eval();
    std::printf("step %d\n", step);
    for (auto* s : {&va, &te}) {
      std::vector<torch::Tensor> outs;
      for (int64_t b = 0; b < s->x.size(0); b += 32) outs.push_back(out(s->x.narrow(0, b, std::min<int64_t>(32, s->x.size(0) - b))));
      Score(s == &va ? "plain val" : "plain test", torch::cat(outs), *s);
    }
    net->train();
  };
  std::mt19937 rng(5);
  const int64_t N = tr.x.size(0);
  auto t1 = std::chrono::steady_clock::now();
  for (int s = 1; s <= steps; ++s) {
    std::vector<torch::Tensor> xs, gs;
    for (int k = 0; k < 8; ++k) {
      const int64_t i = std::uniform_int_distribution<int64_t>(0, N - 1)(rng);
      const bool h = rng() & 1, v = rng() & 1;
      torch::Tensor x = tr.x[i], g = tr.g[i];
      torch::Tensor sg = torch::ones({3, 1, 1});
      if (h) { x = x.flip({2}); g = g.flip({2}); sg[0] = -1.0; }
      if (v) { x = x.flip({1}); g = g.flip({1}); sg[1] = -1.0; }
      torch::Tensor sx = torch::cat({torch::ones({4, 1, 1}), sg}, 0);
      xs.push_back(x * sx);
      gs.push_back(g * sg);
    }
    torch::Tensor x = torch::stack(xs), g = torch::stack(gs), m = x.narrow(1, 3, 1);
    torch::Tensor n = out(x);
    torch::Tensor loss = ((1.0 - (n * g).sum(1, true)) * m).sum() / m.sum();
    opt.zero_grad();
    loss.backward();
    opt.step();
    if (s % 50 == 0) {
      std::printf("step %d loss %.4f %.2f steps/s\n", s, loss.item<double>(),
                  s / std::chrono::duration<double>(std::chrono::steady_clock::now() - t1).count());
      std::fflush(stdout);
    }
    if (s % eval_every == 0) eval(s);
  }
  torch::save(net, "/tmp/plain/plain_unet.pt");
}
