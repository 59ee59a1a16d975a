#include "reflpose/shape/depth_fit.h"

#include <torch/torch.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace reflpose {
namespace {

namespace F = torch::nn::functional;

torch::Tensor ToTensor(const Image& im, int channels) {  // 1 x C x H x W
  torch::Tensor t = torch::zeros({1, channels, im.height, im.width});
  auto a = t.accessor<float, 4>();
  for (int y = 0; y < im.height; ++y)
    for (int x = 0; x < im.width; ++x)
      for (int c = 0; c < channels; ++c) a[0][c][y][x] = im.at(x, y, c);
  return t;
}

torch::Tensor Resize(const torch::Tensor& z, int64_t h, int64_t w) {
  if (z.size(2) == h && z.size(3) == w) return z;
  return F::interpolate(z, F::InterpolateFuncOptions()
                               .size(std::vector<int64_t>{h, w})
                               .mode(torch::kBicubic)
                               .align_corners(false));
}

// The bicubic upsampling g -> n along one axis as an n x g matrix (bicubic interpolation is
// separable), so that the grid -> image map is two small matrix products, whose backward
// pass is much cheaper than that of interpolate().
torch::Tensor CubicMatrix(int64_t g, int64_t n) {
  if (g == n) return torch::eye(n);
  torch::Tensor basis = torch::eye(g).view({g, 1, 1, g});
  return Resize(basis, 1, n).view({g, n}).t().contiguous();
}

// Normals of the depth surface z (1 x 1 x H x W, half-image units; pixel pitch delta):
// n ~ (z_x, z_y, -1) with central differences (replicated borders).
torch::Tensor SurfaceNormals(const torch::Tensor& z, double delta) {
  torch::Tensor p = F::pad(z, F::PadFuncOptions({1, 1, 1, 1}).mode(torch::kReplicate));
  const int64_t H = z.size(2), W = z.size(3);
  torch::Tensor zx = (p.narrow(3, 2, W).narrow(2, 1, H) - p.narrow(3, 0, W).narrow(2, 1, H)) / (2.0 * delta);
  torch::Tensor zy = (p.narrow(2, 2, H).narrow(3, 1, W) - p.narrow(2, 0, H).narrow(3, 1, W)) / (2.0 * delta);
  return F::normalize(torch::cat({zx, zy, -torch::ones_like(zx)}, 1), F::NormalizeFuncOptions().dim(1).eps(1e-8));
}

// Fitting targets at an evaluation resolution eh x ew: mask, predicted normals, occluding
// boundary (object pixels with a background 4-neighbour) and its outward 2D normals (from
// the gradient of the blurred mask).
struct Targets {
  torch::Tensor m, np, boundary, bt;
  double count = 0.0, bcount = 1.0;
};

Targets MakeTargets(const torch::Tensor& m_full, const torch::Tensor& np_full, int eh, int ew) {
  Targets t;
  const bool same = m_full.size(2) == eh && m_full.size(3) == ew;
  auto pool = [&](const torch::Tensor& x) {
    return same ? x : F::adaptive_avg_pool2d(x, F::AdaptiveAvgPool2dFuncOptions({eh, ew}));
  };
  t.m = (pool(m_full) > 0.5).to(torch::kFloat);
  t.np = F::normalize(pool(np_full), F::NormalizeFuncOptions().dim(1).eps(1e-8)) * t.m;
  t.count = std::max(1.0, t.m.sum().item<double>());
  torch::Tensor inner = -F::max_pool2d(-F::pad(t.m, F::PadFuncOptions({1, 1, 1, 1})), F::MaxPool2dFuncOptions(3).stride(1));
  t.boundary = t.m * (1.0 - inner);
  torch::Tensor blur = F::avg_pool2d(F::pad(t.m, F::PadFuncOptions({2, 2, 2, 2})), F::AvgPool2dFuncOptions(5).stride(1));
  const double d = 2.0 / std::max(eh, ew);
  torch::Tensor bn = SurfaceNormals(blur / d, d);  // n ~ (grad m, -1): outward b = -grad m
  torch::Tensor b2 = F::normalize(-bn.narrow(1, 0, 2), F::NormalizeFuncOptions().dim(1).eps(1e-8));
  t.bt = torch::cat({b2, torch::zeros_like(t.m)}, 1);
  t.bcount = std::max(1.0, t.boundary.sum().item<double>());
  return t;
}

}  // namespace

std::string DepthFitOptions::Check() const {
  if (grid_sizes.empty()) return "need at least one grid size";
  for (int g : grid_sizes)
    if (g < 2) return "grid sizes must be >= 2";
  if (iterations_per_level < 1) return "iterations_per_level must be >= 1";
  if (!(learning_rate > 0) || !(boundary_weight >= 0) || !(reg_weight >= 0)) return "bad learning rate or weights";
  if (threads < 1) return "threads must be >= 1";
  return "";
}

DepthFitResult FitDepthGrid(const Image& normals, const Image& mask, const Image& init_height,
                            const DepthFitOptions& o) {
  const std::string bad = o.Check();
  if (!bad.empty()) throw std::invalid_argument("invalid depth-fit options: " + bad);
  const int W = normals.width, H = normals.height;
  if (normals.channels < 3 || mask.width != W || mask.height != H || mask.channels != 1 ||
      (!init_height.empty() && (init_height.width != W || init_height.height != H))) {
    throw std::invalid_argument("depth fit: normals, mask and initial height must share one size");
  }
  torch::set_num_threads(o.threads);
  const double delta = 2.0 / std::max(W, H);
  torch::Tensor m = (ToTensor(mask, 1) > 0.5).to(torch::kFloat);
  const double count = m.sum().item<double>();
  if (count < 1) throw std::invalid_argument("depth fit: empty mask");
  const torch::Tensor np_full = F::normalize(ToTensor(normals, 3), F::NormalizeFuncOptions().dim(1).eps(1e-8)) * m;
  const torch::Tensor target_mean = torch::tensor({0.0f, 0.0f, static_cast<float>(o.mean_nz)}).view({1, 3});
  torch::Tensor z0 = init_height.empty() ? torch::zeros({1, 1, H, W}) : -ToTensor(init_height, 1) * delta;
  torch::Tensor grid;
  double loss_v = 0.0;
  for (size_t level = 0; level < o.grid_sizes.size(); ++level) {
    const int gh = std::min(H, o.grid_sizes[level]), gw = std::min(W, o.grid_sizes[level]);
    if (level == 0) {
      grid = F::adaptive_avg_pool2d(z0, F::AdaptiveAvgPool2dFuncOptions({gh, gw}));
    } else {
      grid = Resize(grid.detach(), gh, gw);
    }
    grid = grid.detach().clone().set_requires_grad(true);
    // Coarse levels are fitted at twice the grid's resolution (targets area-averaged).
    const double f = std::min(1.0, 2.0 * std::max(gh, gw) / std::max(H, W));
    const int eh = std::max(2, static_cast<int>(std::lround(H * f))), ew = std::max(2, static_cast<int>(std::lround(W * f)));
    const Targets t = MakeTargets(m, np_full, eh, ew);
    const double d = 2.0 / std::max(eh, ew);
    const torch::Tensor Ay = CubicMatrix(gh, eh), Ax = CubicMatrix(gw, ew);
    torch::optim::Adam opt({grid}, torch::optim::AdamOptions(o.learning_rate));
    for (int it = 0; it < o.iterations_per_level; ++it) {
      torch::Tensor n = SurfaceNormals(torch::matmul(torch::matmul(Ay, grid), Ax.t()), d);
      torch::Tensor data = ((1.0 - (n * t.np).sum(1, true)) * t.m).sum() / t.count;
      torch::Tensor bterm = ((1.0 - (n * t.bt).sum(1, true)) * t.boundary).sum() / t.bcount;
      torch::Tensor mean_n = (n * t.m).sum({2, 3}) / t.count;
      torch::Tensor reg = (mean_n - target_mean).pow(2).sum();
      torch::Tensor loss = data + o.boundary_weight * bterm + o.reg_weight * reg;
      opt.zero_grad();
      loss.backward();
      opt.step();
      loss_v = loss.item<double>();
    }
  }
  torch::NoGradGuard ng;
  torch::Tensor z = Resize(grid, H, W);
  torch::Tensor n = SurfaceNormals(z, delta);
  torch::Tensor ang = torch::acos((n * np_full).sum(1, true).clamp(-1.0, 1.0)) * (180.0 / M_PI);
  DepthFitResult r;
  r.loss = loss_v;
  r.data_error_deg = (ang * m).sum().item<double>() / count;
  r.depth = Image(W, H, 1);
  r.normals = Image(W, H, 3);
  auto za = z.accessor<float, 4>();
  auto na = n.accessor<float, 4>();
  for (int y = 0; y < H; ++y)
    for (int x = 0; x < W; ++x) {
      if (!(mask.at(x, y) > 0.5f)) continue;
      r.depth.at(x, y) = static_cast<float>(za[0][0][y][x] / delta);
      for (int c = 0; c < 3; ++c) r.normals.at(x, y, c) = na[0][c][y][x];
    }
  return r;
}

}  // namespace reflpose
