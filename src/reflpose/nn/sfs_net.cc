#include "reflpose/nn/sfs_net.h"

#include "reflpose/nn/checkpoint.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace reflpose {
namespace {

namespace F = torch::nn::functional;

torch::nn::Sequential ConvBnRelu(int in, int out) {
  namespace nn = torch::nn;
  return nn::Sequential(nn::Conv2d(nn::Conv2dOptions(in, out, 3).padding(1).bias(false)), nn::BatchNorm2d(out),
                        nn::ReLU());
}

// Disk coordinates (a, b) of texel centres (docs/CONVENTIONS.md: a = 2 (j + 0.5) / s - 1).
std::pair<torch::Tensor, torch::Tensor> DiskAb(int s) {
  torch::Tensor t = (torch::arange(s, torch::kFloat) + 0.5) * (2.0 / s) - 1.0;
  torch::Tensor b = t.view({s, 1}).expand({s, s});
  torch::Tensor a = t.view({1, s}).expand({s, s});
  return {a, b};
}

// Normal of reflection-layout disk point (a, b): alpha = pi r / 2 from omega_o.
torch::Tensor NormalsOfAb(const torch::Tensor& a, const torch::Tensor& b) {
  torch::Tensor r = torch::sqrt(a * a + b * b).clamp_max(1.0);
  torch::Tensor alpha = 0.5 * M_PI * r;
  torch::Tensor k = torch::where(r > 1e-8, torch::sin(alpha) / r.clamp_min(1e-8), torch::full_like(r, 0.5 * M_PI));
  return torch::stack({k * a, k * b, -torch::cos(alpha)});
}

}  // namespace

std::string SfsNetOptions::Check() const {
  if (rm_size < 16 || rm_size % 8 != 0) return "rm_size must be >= 16 and divisible by 8";
  if (cells < 2 || rm_size % cells != 0) return "cells must be >= 2 and divide rm_size";
  if (widths.size() < 2 || refine_widths.size() < 2) return "need at least two UNet levels";
  for (int w : widths)
    if (w < 1) return "UNet widths must be >= 1";
  for (int w : refine_widths)
    if (w < 1) return "UNet widths must be >= 1";
  if (key_dim < 1 || value_dim < 1 || context_dim < 1) return "attention dimensions must be >= 1";
  if (iterations < 1) return "iterations must be >= 1";
  return "";
}

torch::Tensor RmLookup(const torch::Tensor& log_image, const torch::Tensor& mask, const torch::Tensor& normals,
                       const torch::Tensor& log_rm, int cells, double color_sigma, double normal_sigma_deg) {
  torch::NoGradGuard ng;
  const int64_t B = log_image.size(0), H = log_image.size(2), W = log_image.size(3), s = log_rm.size(2);
  if (cells < 1 || s % cells != 0) throw std::invalid_argument("RmLookup: cells must divide the RM side");
  // Cells: the RM's mean over the on-disk texels of each cell; a cell is used when its centre is on the disk.
  const torch::Tensor on = ReflectionDiskChannels(static_cast<int>(s)).narrow(1, 2, 1);  // 1 x 1 x s x s
  const auto pool = F::AvgPool2dFuncOptions(s / cells);
  const torch::Tensor cov = F::avg_pool2d(on, pool).clamp_min(1e-6);
  auto [a, b] = DiskAb(cells);
  const torch::Tensor idx = ((a * a + b * b) <= 1.0).reshape({-1}).nonzero().squeeze(1);
  const torch::Tensor e = (F::avg_pool2d(log_rm.detach() * on, pool) / cov).reshape({B, 3, -1}).index_select(2, idx);
  const torch::Tensor cn = NormalsOfAb(a, b).reshape({3, -1}).index_select(1, idx);  // 3 x C
  const torch::Tensor cnt = cn.t().contiguous();                                     // C x 3
  const double tn = 1.0 - std::cos(normal_sigma_deg * M_PI / 180.0);
  const double ic = 1.0 / (2.0 * color_sigma * color_sigma);
  torch::Tensor out = torch::zeros({B, 7, H * W});
  const torch::Tensor m = mask.reshape({B, H * W}) > 0.5;
  const torch::Tensor xi = log_image.detach().reshape({B, 3, H * W}), ni = normals.detach().reshape({B, 3, H * W});
  for (int64_t v = 0; v < B; ++v) {
    const torch::Tensor pix = m[v].nonzero().squeeze(1);
    if (pix.numel() == 0) continue;
    const torch::Tensor x = xi[v].index_select(1, pix).t();  // M x 3
    const torch::Tensor n = ni[v].index_select(1, pix).t();  // M x 3
    const torch::Tensor ev = e[v];                           // 3 x C
    const torch::Tensor d2 = ((x * x).sum(1, true) + (ev * ev).sum(0, true) - 2.0 * torch::matmul(x, ev)).clamp_min(0.0);
    const torch::Tensor lg = d2 * (-ic);
    const torch::Tensor ll = lg + (torch::matmul(n, cn) - 1.0) * (1.0 / tn);
    const torch::Tensor local = torch::matmul(torch::softmax(ll, 1), cnt);   // M x 3
    const torch::Tensor global = torch::matmul(torch::softmax(lg, 1), cnt);  // M x 3
    const torch::Tensor dmin = std::get<0>(d2.min(1, true)).sqrt();          // M x 1
    out[v].index_copy_(1, pix, torch::cat({local, global, dmin}, 1).t());
  }
  return out.reshape({B, 7, H, W});
}

torch::Tensor ReflectionDiskChannels(int s) {
  auto [a, b] = DiskAb(s);
  torch::Tensor on = ((a * a + b * b) <= 1.0).to(torch::kFloat);
  return torch::stack({a, b, on}).unsqueeze(0);
}

torch::Tensor ReflectionTexelNormals(int s) {
  auto [a, b] = DiskAb(s);
  return NormalsOfAb(a, b);
}

torch::Tensor ScatterToRm(const torch::Tensor& log_image, const torch::Tensor& normals, const torch::Tensor& mask,
                          int s) {
  torch::NoGradGuard ng;
  const int64_t B = log_image.size(0), HW = log_image.size(2) * log_image.size(3);
  torch::Tensor n = normals.reshape({B, 3, HW});
  torch::Tensor nz = n.select(1, 2), nx = n.select(1, 0), ny = n.select(1, 1);
  torch::Tensor len = torch::sqrt(nx * nx + ny * ny + nz * nz).clamp_min(1e-8);
  torch::Tensor alpha = torch::acos((-nz / len).clamp(-1.0, 1.0));
  torch::Tensor rxy = torch::sqrt(nx * nx + ny * ny).clamp_min(1e-8);
  torch::Tensor r = (alpha * (2.0 / M_PI)).clamp_max(1.0);
  torch::Tensor a = r * nx / rxy, b = r * ny / rxy;
  torch::Tensor j = ((a + 1.0) * (0.5 * s)).floor().clamp(0, s - 1).to(torch::kLong);
  torch::Tensor i = ((b + 1.0) * (0.5 * s)).floor().clamp(0, s - 1).to(torch::kLong);
  torch::Tensor w = (mask.reshape({B, HW}) > 0.5).to(torch::kFloat) * (len > 0.5).to(torch::kFloat);
  torch::Tensor idx = (i * s + j) + torch::arange(B, torch::kLong).view({B, 1}) * (s * s);
  torch::Tensor cnt = torch::zeros({B * s * s}).index_add_(0, idx.view(-1), w.view(-1));
  torch::Tensor rad = log_image.reshape({B, 3, HW}) * w.unsqueeze(1);
  torch::Tensor sum = torch::zeros({3, B * s * s});
  sum.index_add_(1, idx.view(-1), rad.permute({1, 0, 2}).reshape({3, -1}));
  torch::Tensor mean = sum / cnt.clamp_min(1.0).unsqueeze(0);
  mean = mean.view({3, B, s, s}).permute({1, 0, 2, 3});
  return torch::cat({mean, torch::log1p(cnt.view({B, 1, s, s}))}, 1).contiguous();
}

RmNetImpl::RmNetImpl(const SfsNetOptions& o) {
  unet_ = register_module("unet", UNet(4 + 3, 3, o.widths));
  disk_ = register_buffer("disk", ReflectionDiskChannels(o.rm_size));
}

torch::Tensor RmNetImpl::forward(const torch::Tensor& scatter) {
  const int64_t B = scatter.size(0);
  torch::Tensor d = disk_.expand({B, 3, disk_.size(2), disk_.size(3)});
  // Residual over the observed mean: the network fills holes and denoises.
  torch::Tensor obs = (scatter.narrow(1, 3, 1) > 0).to(torch::kFloat);
  torch::Tensor out = unet_->forward(torch::cat({scatter, d}, 1)) + scatter.narrow(1, 0, 3) * obs;
  return torch::relu(out) * d.narrow(1, 2, 1);
}

NormalNetImpl::NormalNetImpl(const SfsNetOptions& o) : o_(o) {
  pixel_ = register_module("pixel", UNet(3 + 1 + 3, o.key_dim + o.context_dim, o.widths));
  rm_enc_ = register_module("rm_enc", ConvBnRelu(3 + 3, 32));
  key_ = register_module("key", torch::nn::Conv2d(torch::nn::Conv2dOptions(32, o.key_dim, 1)));
  value_ = register_module("value", torch::nn::Conv2d(torch::nn::Conv2dOptions(32, o.value_dim, 1)));
  const int in_refine = o.context_dim + o.value_dim + 3 + 3 + 1;
  refine_ = register_module("refine", UNet(in_refine, 3, o.refine_widths));
  disk_ = register_buffer("disk", ReflectionDiskChannels(o.rm_size));
  // Cell centres of the cells x cells attention grid; cells whose centre is off the disk
  // are never attended.
  auto [a, b] = DiskAb(o.cells);
  cell_normals_ = register_buffer("cell_normals", NormalsOfAb(a, b).reshape({3, -1}));
  cell_valid_ = register_buffer("cell_valid", ((a * a + b * b) <= 1.0).reshape({-1}));
}

torch::Tensor NormalNetImpl::forward(const torch::Tensor& log_image, const torch::Tensor& mask,
                                     const torch::Tensor& normals, const torch::Tensor& log_rm) {
  const int64_t B = log_image.size(0), H = log_image.size(2), W = log_image.size(3);
  torch::Tensor d = disk_.expand({B, 3, disk_.size(2), disk_.size(3)});
  torch::Tensor rf = rm_enc_->forward(torch::cat({log_rm, d}, 1));
  rf = F::adaptive_avg_pool2d(rf, F::AdaptiveAvgPool2dFuncOptions({o_.cells, o_.cells}));
  torch::Tensor keys = key_->forward(rf).reshape({B, o_.key_dim, -1});      // B x K x C
  torch::Tensor vals = value_->forward(rf).reshape({B, o_.value_dim, -1});  // B x V x C
  vals = torch::cat({vals, cell_normals_.unsqueeze(0).expand({B, 3, cell_normals_.size(1)})}, 1);

  torch::Tensor pf = pixel_->forward(torch::cat({log_image, mask, normals}, 1));
  torch::Tensor q = pf.narrow(1, 0, o_.key_dim).reshape({B, o_.key_dim, H * W});
  torch::Tensor ctx = pf.narrow(1, o_.key_dim, o_.context_dim);
  torch::Tensor logits = torch::matmul(q.transpose(1, 2), keys) / std::sqrt(static_cast<double>(o_.key_dim));
  logits = logits.masked_fill(cell_valid_.logical_not().view({1, 1, -1}), -1e9);
  torch::Tensor att = torch::softmax(logits, 2);                              // B x HW x C
  torch::Tensor looked = torch::matmul(vals, att.transpose(1, 2)).reshape({B, o_.value_dim + 3, H, W});
  torch::Tensor looked_n = looked.narrow(1, o_.value_dim, 3);
  torch::Tensor x = refine_->forward(torch::cat({ctx, looked, normals, mask}, 1)) + (o_.residual_input ? normals : looked_n);
  torch::Tensor n = torch::stack({x.select(1, 0), x.select(1, 1), -F::softplus(-x.select(1, 2)) - 1e-3}, 1);
  n = F::normalize(n, F::NormalizeFuncOptions().dim(1).eps(1e-8));
  return n * (mask > 0.5).to(torch::kFloat);
}

SfsNetImpl::SfsNetImpl(const SfsNetOptions& o) : o_(o) {
  const std::string bad = o.Check();
  if (!bad.empty()) throw std::invalid_argument("invalid sfs-net options: " + bad);
  rm_ = register_module("rm", RmNet(o));
  normal_ = register_module("normal", NormalNet(o));
}

SfsOutput SfsNetImpl::forward(const torch::Tensor& log_image, const torch::Tensor& mask,
                              const torch::Tensor& init_normals, int iterations, const torch::Tensor& teacher_rm,
                              const std::vector<torch::Tensor>& teacher) {
  SfsOutput out;
  torch::Tensor n = init_normals;
  for (int k = 0; k < iterations; ++k) {
    torch::Tensor rm = rm_->forward(ScatterToRm(log_image, n.detach(), mask, o_.rm_size));
    torch::Tensor rm_in = rm;
    if (teacher_rm.defined() && k < static_cast<int>(teacher.size())) {
      rm_in = teacher[k] * teacher_rm + (1.0 - teacher[k]) * rm;
    }
    n = normal_->forward(log_image, mask, n, rm_in);
    out.log_rms.push_back(rm);
    out.normals.push_back(n);
  }
  return out;
}

torch::Tensor SfsNetImpl::EstimateRm(const torch::Tensor& log_image, const torch::Tensor& mask,
                                     const torch::Tensor& normals) {
  return rm_->forward(ScatterToRm(log_image, normals.detach(), mask, o_.rm_size));
}

void SaveSfsNet(SfsNet& net, const std::string& path) {
  torch::save(net, path);
  const SfsNetOptions& o = net->options();
  nlohmann::json j = {{"kind", "sfs"},         {"rm_size", o.rm_size},     {"cells", o.cells},
                      {"widths", o.widths},    {"key_dim", o.key_dim},     {"value_dim", o.value_dim},
                      {"context_dim", o.context_dim}, {"iterations", o.iterations}};
  if (o.residual_input) j["residual_input"] = true;  // absent in the models trained before it
  if (o.refine_widths != SfsNetOptions().refine_widths) j["refine_widths"] = o.refine_widths;
  std::ofstream(path + ".json") << j.dump(1) << "\n";
}

SfsNet LoadSfsNet(const std::string& path) {
  return checkpoint::LoadWithSidecar<SfsNet, SfsNetOptions>(path, [](const nlohmann::json& j) {
    if (j.value("kind", std::string()) != "sfs") throw std::runtime_error("not a single-view (sfs) model");
    SfsNetOptions o;
    o.rm_size = j.at("rm_size");
    o.cells = j.at("cells");
    o.widths = j.at("widths").get<std::vector<int>>();
    o.key_dim = j.at("key_dim");
    o.value_dim = j.at("value_dim");
    o.context_dim = j.at("context_dim");
    o.iterations = j.at("iterations");
    o.residual_input = j.value("residual_input", false);
    if (j.contains("refine_widths")) o.refine_widths = j.at("refine_widths").get<std::vector<int>>();
    return o;
  });
}

torch::Tensor NormalLoss(const torch::Tensor& n, const torch::Tensor& gt, const torch::Tensor& mask) {
  torch::Tensor cos = (n * gt).sum(1, true);
  return ((1.0 - cos) * mask).sum() / mask.sum().clamp_min(1.0);
}

torch::Tensor FitGbrLinear(const torch::Tensor& n, const torch::Tensor& gt, const torch::Tensor& mask) {
  torch::NoGradGuard ng;
  const int64_t B = n.size(0);
  const torch::Tensor p = n.detach().reshape({B, 3, -1}), g = gt.reshape({B, 3, -1});
  const torch::Tensor m = mask.reshape({B, 1, -1});
  const torch::Tensor px = p.select(1, 0), py = p.select(1, 1), pz = p.select(1, 2);
  const torch::Tensor gx = g.select(1, 0), gy = g.select(1, 1), gz = g.select(1, 2);
  const torch::Tensor zero = torch::zeros_like(px);
  // Rows: equation e (3) x parameter k (3) per pixel, masked; right-hand sides per equation.
  torch::Tensor rows = torch::stack({torch::stack({zero, -gz * pz, gy * pz}, 1),
                                     torch::stack({gz * pz, zero, -gx * pz}, 1),
                                     torch::stack({-gy * pz, gx * pz, zero}, 1)},
                                    1) * m.unsqueeze(1);  // B x 3 x 3 x N
  torch::Tensor rhs = torch::stack({gz * py, -gz * px, gy * px - gx * py}, 1) * m;  // B x 3 x N
  torch::Tensor A = torch::einsum("bekn,beln->bkl", {rows, rows}) + 1e-6 * torch::eye(3).unsqueeze(0);
  torch::Tensor r = torch::einsum("bekn,ben->bk", {rows, rhs}).unsqueeze(2);
  torch::Tensor x = torch::linalg_solve(A, r, true).squeeze(2);  // B x 3
  const torch::Tensor ok = (x.select(1, 2) > 0) & torch::isfinite(x).all(1);
  torch::Tensor mu = x.select(1, 0).clamp(-3.0, 3.0), nu = x.select(1, 1).clamp(-3.0, 3.0);
  torch::Tensor lam = x.select(1, 2).clamp(std::exp(-2.0), std::exp(2.0));
  mu = torch::where(ok, mu, torch::zeros_like(mu));
  nu = torch::where(ok, nu, torch::zeros_like(nu));
  lam = torch::where(ok, lam, torch::ones_like(lam));
  return torch::stack({mu, nu, lam}, 1);
}

torch::Tensor UndistortGbr(const torch::Tensor& n, const torch::Tensor& gbr) {
  const torch::Tensor mu = gbr.select(1, 0).view({-1, 1, 1}), nu = gbr.select(1, 1).view({-1, 1, 1});
  const torch::Tensor lam = gbr.select(1, 2).view({-1, 1, 1});
  const torch::Tensor nz = n.select(1, 2);
  torch::Tensor u = torch::stack({n.select(1, 0) + mu * nz, n.select(1, 1) + nu * nz, lam * nz}, 1);
  return u / u.norm(2, 1, true).clamp_min(1e-8);
}

torch::Tensor MixedNormalLoss(const torch::Tensor& n, const torch::Tensor& gt, const torch::Tensor& mask, double w) {
  if (w <= 0.0) return NormalLoss(n, gt, mask);
  auto per_view = [&](const torch::Tensor& x) {
    return (((1.0 - (x * gt).sum(1, true)) * mask).sum({1, 2, 3}) / mask.sum({1, 2, 3}).clamp_min(1.0));
  };
  const torch::Tensor raw = per_view(n);
  const torch::Tensor fit = torch::minimum(per_view(UndistortGbr(n, FitGbrLinear(n, gt, mask))), raw);
  // Pixel-weighted over the batch like NormalLoss.
  const torch::Tensor wts = mask.sum({1, 2, 3});
  const torch::Tensor both = (1.0 - w) * raw + w * fit;
  return (both * wts).sum() / wts.sum().clamp_min(1.0);
}

}  // namespace reflpose
