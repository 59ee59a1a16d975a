#include "reflpose/nn/sfs_training.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>
#include <stdexcept>
#include <utility>

#include "reflpose/nn/checkpoint.h"
#include "reflpose/nn/sfs_net.h"
#include "reflpose/nn/train_util.h"

namespace reflpose {
namespace {

namespace F = torch::nn::functional;
using train_util::Mix;

struct ViewTensors {
  torch::Tensor log_image, mask, init, gt, log_rm;  // 3/1/3/3 x S x S, 3 x R x R
};

void CheckSizes(const SfsView& v, bool need_gt, int rm_size) {
  const int s = v.image.width;
  if (v.image.empty() || v.image.height != s || s % 8 != 0) {
    throw std::invalid_argument("single-view input must be square with a side divisible by 8");
  }
  auto same = [&](const Image& im, int c) { return im.width == s && im.height == s && im.channels >= c; };
  if (!same(v.mask, 1) || !same(v.init_normals, 3)) {
    throw std::invalid_argument("single-view input: image, mask and initial normals must share one size");
  }
  if (need_gt && (!same(v.normals, 3) || v.rm.width != rm_size || v.rm.height != rm_size)) {
    throw std::invalid_argument("single-view training view: missing ground-truth normals or RM (" +
                                std::to_string(rm_size) + "^2)");
  }
}

ViewTensors ToTensors(const SfsView& v, bool need_gt, int rm_size) {
  CheckSizes(v, need_gt, rm_size);
  const double scale = SfsRadianceScale(v.image, v.mask);
  ViewTensors t;
  t.mask = (ImageToTensor(v.mask, 1) > 0.5).to(torch::kFloat);
  t.log_image = torch::log1p(ImageToTensor(v.image, 3).clamp_min(0.0) / scale) * t.mask;
  t.init = ImageToTensor(v.init_normals, 3) * t.mask;
  if (need_gt) {
    t.gt = ImageToTensor(v.normals, 3) * t.mask;
    t.log_rm = torch::log1p(ImageToTensor(v.rm, 3).clamp_min(0.0) / scale) * ReflectionDiskChannels(rm_size)[0][2];
  }
  return t;
}

// Flips of a C x H x W map (columns for h, rows for vert).
torch::Tensor FlipImage(const torch::Tensor& x, bool h, bool vert) {
  torch::Tensor o = x;
  if (h) o = o.flip({2});
  if (vert) o = o.flip({1});
  return o;
}

// Flips of a 3 x H x W normal map: mirrored, and n_x (h) / n_y (vert) negated.
torch::Tensor FlipNormals(const torch::Tensor& n, bool h, bool vert) {
  torch::Tensor s = torch::ones({3, 1, 1});
  if (h) s[0] = -1.0;
  if (vert) s[1] = -1.0;
  return FlipImage(n, h, vert) * s;
}

// Flip augmentation: horizontal flips negate n_x and mirror the RM's columns (a -> -a),
// vertical flips negate n_y and mirror its rows.
ViewTensors Flip(const ViewTensors& v, bool h, bool vert) {
  ViewTensors o = v;
  o.log_image = FlipImage(o.log_image, h, vert);
  o.mask = FlipImage(o.mask, h, vert);
  o.init = FlipNormals(o.init, h, vert);
  o.gt = FlipNormals(o.gt, h, vert);
  o.log_rm = FlipImage(o.log_rm, h, vert);
  return o;
}

struct Batch {
  torch::Tensor log_image, mask, init, gt, log_rm;
};

Batch Stack(const std::vector<ViewTensors>& v) {
  Batch b;
  std::vector<torch::Tensor> a, m, i, g, r;
  for (const auto& x : v) {
    a.push_back(x.log_image);
    m.push_back(x.mask);
    i.push_back(x.init);
    g.push_back(x.gt);
    r.push_back(x.log_rm);
  }
  b.log_image = torch::stack(a);
  b.mask = torch::stack(m);
  b.init = torch::stack(i);
  b.gt = torch::stack(g);
  b.log_rm = torch::stack(r);
  return b;
}

// n normalised to unit length inside the mask, 0 outside.
torch::Tensor UnitInMask(const torch::Tensor& n, const torch::Tensor& mask) {
  return F::normalize(n, F::NormalizeFuncOptions().dim(1).eps(1e-8)) * mask;
}

// Per view (B): the angular error [deg] of n against gt summed over the mask; with_gbr: also
// the sum after the view's bounded linear GBR fit (FitGbrLinear), the better of it and the
// identity per view (else an undefined tensor).
std::pair<torch::Tensor, torch::Tensor> ViewErrorSums(const torch::Tensor& n, const torch::Tensor& gt,
                                                      const torch::Tensor& mask, bool with_gbr) {
  auto deg = [&](const torch::Tensor& x) {
    return (torch::acos((x * gt).sum(1, true).clamp(-1.0, 1.0)) * (180.0 / M_PI) * mask).sum({1, 2, 3});
  };
  const torch::Tensor raw = deg(n);
  if (!with_gbr) return {raw, torch::Tensor()};
  return {raw, torch::minimum(deg(UndistortGbr(n, FitGbrLinear(n, gt, mask))), raw)};
}

// Mean angular error [deg] of the last iteration over the views' object pixels; with
// after_gbr, also after each view's bounded linear GBR fit (ViewErrorSums).
double ValidationErrorDeg(SfsNet& net, const std::vector<ViewTensors>& val, int iterations,
                          double* after_gbr = nullptr) {
  if (val.empty()) return -1.0;
  torch::NoGradGuard ng;
  net->eval();
  double sum = 0.0, count = 0.0, sum_gbr = 0.0;
  for (size_t i = 0; i < val.size(); i += 8) {
    std::vector<ViewTensors> chunk(val.begin() + i, val.begin() + std::min(val.size(), i + 8));
    Batch b = Stack(chunk);
    SfsOutput out = net->forward(b.log_image, b.mask, b.init, iterations);
    const auto e = ViewErrorSums(out.normals.back(), b.gt, b.mask, after_gbr != nullptr);
    sum += e.first.sum().item<double>();
    count += b.mask.sum().item<double>();
    if (after_gbr) sum_gbr += e.second.sum().item<double>();
  }
  net->train();
  if (after_gbr) *after_gbr = count > 0 ? sum_gbr / count : -1.0;
  return count > 0 ? sum / count : -1.0;
}

}  // namespace

double SfsRadianceScale(const Image& image, const Image& mask) {
  std::vector<float> lum;
  for (int y = 0; y < mask.height; ++y)
    for (int x = 0; x < mask.width; ++x) {
      if (!(mask.at(x, y) > 0.5f)) continue;
      const float r = image.at(x, y, 0), g = image.at(x, y, std::min(1, image.channels - 1)),
                  b = image.at(x, y, std::min(2, image.channels - 1));
      lum.push_back(0.2126f * r + 0.7152f * g + 0.0722f * b);
    }
  if (lum.empty()) throw std::invalid_argument("empty mask");
  std::nth_element(lum.begin(), lum.begin() + lum.size() / 2, lum.end());
  return std::max(1e-6, static_cast<double>(lum[lum.size() / 2]));
}

int SfsDefaultRmSize() { return SfsNetOptions().rm_size; }

std::string SfsTrainOptions::Check() const {
  if (steps < 1 || batch < 1) return "steps >= 1 and batch >= 1";
  if (!(learning_rate > 0) || !(rm_weight >= 0)) return "learning_rate > 0 and rm_weight >= 0";
  if (!(gbr_loss_weight >= 0 && gbr_loss_weight <= 1)) return "gbr_loss_weight in [0, 1]";
  if (!(teacher_rm_prob >= 0 && teacher_rm_prob <= 1)) return "teacher_rm_prob in [0, 1]";
  if (iterations < 1) return "iterations >= 1";
  if (threads < 1) return "threads >= 1";
  if (checkpoint_every < 1 || log_every < 1 || val_every < 0) return "checkpoint_every, log_every >= 1, val_every >= 0";
  return "";
}

SfsTrainReport TrainSfsNet(const std::vector<SfsView>& train, const std::vector<SfsView>& val,
                           const SfsTrainOptions& o, const std::string& out_model,
                           const std::function<void(const std::string&)>& log) {
  const std::string bad = o.Check();
  if (!bad.empty()) throw std::runtime_error("invalid training options: " + bad);
  if (train.empty()) throw std::runtime_error("no training views");
  torch::set_num_threads(o.threads);
  torch::manual_seed(o.seed);
  SfsNetOptions no;
  no.iterations = o.iterations;
  no.residual_input = o.residual_input;
  no.refine_widths = o.refine_widths;
  const std::string held_path = o.checkpoint_dir + "/model.pt";
  if (!o.checkpoint_dir.empty() && std::filesystem::exists(held_path)) {  // a resumed model keeps its architecture
    const SfsNetOptions held = LoadSfsNet(held_path)->options();
    if (held.residual_input != no.residual_input || held.refine_widths != no.refine_widths) {
      throw std::runtime_error("checkpoint " + o.checkpoint_dir +
                               " holds a model with other --residual-input / --refine-widths; pass its own to resume it");
    }
  }
  SfsNet net(no);
  std::vector<ViewTensors> tr, va;
  for (const auto& v : train) tr.push_back(ToTensors(v, true, no.rm_size));
  for (const auto& v : val) va.push_back(ToTensors(v, true, no.rm_size));

  torch::optim::Adam opt(net->parameters(), torch::optim::AdamOptions(o.learning_rate));
  int step = checkpoint::Resume(o.checkpoint_dir, net, opt, log);
  auto save_checkpoint = [&]() {
    checkpoint::Save(o.checkpoint_dir, [&](const std::string& p) { SaveSfsNet(net, p); }, opt, step);
  };
  train_util::StopOnSignal stop;
  SfsTrainReport rep;
  const auto t0 = std::chrono::steady_clock::now();
  const int start = step;
  double window = 0.0, window_n = 0.0, window_rm = 0.0;
  net->train();
  while (step < o.steps && !stop.stopped()) {
    std::mt19937_64 rng(Mix(o.seed, step));
    torch::manual_seed(Mix(o.seed, step) & 0x7fffffff);
    std::uniform_int_distribution<size_t> pick(0, tr.size() - 1);
    std::bernoulli_distribution coin(0.5);
    std::vector<ViewTensors> items;
    for (int i = 0; i < o.batch; ++i) {
      const ViewTensors& v = tr[pick(rng)];
      const bool h = o.flips && coin(rng), vf = o.flips && coin(rng);
      items.push_back(Flip(v, h, vf));
    }
    Batch b = Stack(items);
    std::vector<torch::Tensor> teacher;
    std::bernoulli_distribution teach(o.teacher_rm_prob);
    for (int k = 0; k < o.iterations; ++k) {
      torch::Tensor t = torch::zeros({o.batch, 1, 1, 1});
      for (int i = 0; i < o.batch; ++i) t[i] = teach(rng) ? 1.0 : 0.0;
      teacher.push_back(t);
    }
    SfsOutput out = net->forward(b.log_image, b.mask, b.init, o.iterations, b.log_rm, teacher);
    torch::Tensor ln = torch::zeros({}), lr = torch::zeros({});
    for (int k = 0; k < o.iterations; ++k) {
      ln = ln + MixedNormalLoss(out.normals[k], b.gt, b.mask, o.gbr_loss_weight);
      lr = lr + (out.log_rms[k] - b.log_rm).abs().mean();
    }
    torch::Tensor loss = (ln + o.rm_weight * lr) / static_cast<double>(o.iterations);
    opt.zero_grad();
    loss.backward();
    opt.step();
    ++step;
    window += loss.item<double>();
    window_rm += lr.item<double>() / o.iterations;
    window_n += 1.0;
    if (step % o.log_every == 0 || step == o.steps) {
      const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const double rate = (step - start) / std::max(el, 1e-9);
      char line[256];
      std::snprintf(line, sizeof line, "step %6d/%d  loss %.4f (rm %.4f)  %.2f steps/s  elapsed %.0f s  ETA %.0f s",
                    step, o.steps, window / window_n, window_rm / window_n, rate, el,
                    (o.steps - step) / std::max(rate, 1e-9));
      log(line);
      rep.last_loss = window / window_n;
      window = window_rm = window_n = 0.0;
    }
    if (step % o.checkpoint_every == 0) save_checkpoint();
    if (o.val_every > 0 && step % o.val_every == 0 && !va.empty()) {
      char line[160];
      double gbr = 0.0;
      const double raw = ValidationErrorDeg(net, va, o.iterations, &gbr);
      std::snprintf(line, sizeof line, "val step %d: mean normal error %.2f deg (after the linear GBR fit %.2f deg)",
                    step, raw, gbr);
      log(line);
    }
  }
  rep.interrupted = stop.stopped();
  save_checkpoint();
  rep.steps_done = step;
  rep.val_error_deg = ValidationErrorDeg(net, va, o.iterations);
  if (!rep.interrupted) {
    net->eval();
    SaveSfsNet(net, out_model);
  }
  rep.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

std::vector<std::string> SfsLookupReport(const std::vector<SfsView>& views, const std::string& model_path, int cells,
                                         const std::vector<double>& color_sigmas,
                                         const std::vector<double>& normal_sigmas_deg, int threads) {
  torch::set_num_threads(threads);
  torch::NoGradGuard ng;
  const int rs = SfsDefaultRmSize();
  std::vector<ViewTensors> vt;
  for (const auto& v : views) vt.push_back(ToTensors(v, true, rs));
  if (vt.empty()) throw std::runtime_error("no views");
  SfsNet net{nullptr};
  if (!model_path.empty()) {
    net = LoadSfsNet(model_path);
    net->eval();
  }
  // Per figure (in first-seen order): summed degrees raw / after GBR.
  std::vector<std::string> names;
  std::vector<std::array<double, 2>> sums;
  double count = 0.0;
  for (size_t c0 = 0; c0 < vt.size(); c0 += 4) {
    std::vector<ViewTensors> chunk(vt.begin() + c0, vt.begin() + std::min(vt.size(), c0 + 4));
    Batch b = Stack(chunk);
    count += b.mask.sum().item<double>();
    auto err = [&](const std::string& name, const torch::Tensor& n) {
      const auto e = ViewErrorSums(UnitInMask(n, b.mask), b.gt, b.mask, true);
      size_t k = std::find(names.begin(), names.end(), name) - names.begin();
      if (k == names.size()) {
        names.push_back(name);
        sums.push_back({0.0, 0.0});
      }
      sums[k][0] += e.first.sum().item<double>();
      sums[k][1] += e.second.sum().item<double>();
    };
    char name[160];
    err("starting normals (silhouette)", b.init);
    for (double cs : color_sigmas) {
      std::snprintf(name, sizeof name, "global lookup in the GT RM, color sigma %.3f", cs);
      err(name, RmLookup(b.log_image, b.mask, b.init, b.log_rm, cells, cs, 90.0).narrow(1, 3, 3));
      for (double ns : normal_sigmas_deg) {
        torch::Tensor n = b.init;
        for (int it = 1; it <= 5; ++it) {
          n = RmLookup(b.log_image, b.mask, n, b.log_rm, cells, cs, ns).narrow(1, 0, 3);
          n = UnitInMask(n, b.mask);
          if (it == 1 || it == 5) {
            std::snprintf(name, sizeof name, "local lookup in the GT RM from the start, %.3f / %.0f deg, x%d", cs, ns, it);
            err(name, n);
          }
        }
      }
    }
    if (net) {
      const SfsOutput out = net->forward(b.log_image, b.mask, b.init, net->options().iterations);
      const torch::Tensor& nn = out.normals.back();
      err("network normals", nn);
      const torch::Tensor rm = net->EstimateRm(b.log_image, b.mask, nn);
      const torch::Tensor rm0 = net->EstimateRm(b.log_image, b.mask, b.init);
      for (double cs : color_sigmas)
        for (double ns : normal_sigmas_deg) {
          std::snprintf(name, sizeof name, "local lookup, network RM of the start, %.3f / %.0f deg", cs, ns);
          err(name, RmLookup(b.log_image, b.mask, b.init, rm0, cells, cs, ns).narrow(1, 0, 3));
          std::snprintf(name, sizeof name, "local lookup, network RM of its normals, %.3f / %.0f deg", cs, ns);
          err(name, RmLookup(b.log_image, b.mask, nn, rm, cells, cs, ns).narrow(1, 0, 3));
          // Alternation with a fixed normal step: the RM network's map of the current normals, then the lookup.
          torch::Tensor alt = nn;
          for (int it = 1; it <= 3; ++it) {
            const torch::Tensor r = net->EstimateRm(b.log_image, b.mask, alt);
            alt = UnitInMask(RmLookup(b.log_image, b.mask, alt, r, cells, cs, ns).narrow(1, 0, 3), b.mask);
          }
          std::snprintf(name, sizeof name, "network RM / lookup alternated x3 from its normals, %.3f / %.0f deg", cs, ns);
          err(name, alt);
          std::snprintf(name, sizeof name, "local lookup, GT RM from the network's normals, %.3f / %.0f deg", cs, ns);
          err(name, RmLookup(b.log_image, b.mask, nn, b.log_rm, cells, cs, ns).narrow(1, 0, 3));
        }
    }
  }
  std::vector<std::string> lines;
  for (size_t k = 0; k < names.size(); ++k) {
    char line[256];
    std::snprintf(line, sizeof line, "%-66s raw %6.2f  after linear GBR %6.2f", names[k].c_str(),
                  sums[k][0] / std::max(count, 1.0), sums[k][1] / std::max(count, 1.0));
    lines.push_back(line);
  }
  return lines;
}

namespace {

class TorchSfsEstimator : public SfsEstimator {
 public:
  TorchSfsEstimator(const std::string& path, int threads) : net_(LoadSfsNet(path)), threads_(threads) {}

  SfsPrediction Run(const SfsView& view, int iterations) override {
    torch::set_num_threads(threads_);
    torch::NoGradGuard ng;
    net_->eval();
    const int rs = net_->options().rm_size;
    const ViewTensors t = ToTensors(view, false, rs);
    const int it = iterations > 0 ? iterations : net_->options().iterations;
    const torch::Tensor mask = t.mask.unsqueeze(0), log_image = t.log_image.unsqueeze(0);
    std::vector<torch::Tensor> normals;  // per iteration, 1 x 3 x S x S
    if (!flip_average_) {
      normals = net_->forward(log_image, mask, t.init.unsqueeze(0), it).normals;
    } else {
      // Batch of the four flips; flip k's normals are flipped back (FlipInput is its own inverse).
      const std::array<std::pair<bool, bool>, 4> flips = {{{false, false}, {true, false}, {false, true}, {true, true}}};
      std::vector<torch::Tensor> im, ma, in;
      for (const auto& f : flips) {
        im.push_back(FlipImage(t.log_image, f.first, f.second));
        ma.push_back(FlipImage(t.mask, f.first, f.second));
        in.push_back(FlipNormals(t.init, f.first, f.second));
      }
      const SfsOutput out = net_->forward(torch::stack(im), torch::stack(ma), torch::stack(in), it);
      for (const torch::Tensor& n : out.normals) {
        torch::Tensor sum = torch::zeros_like(n[0]);
        for (size_t k = 0; k < flips.size(); ++k) sum = sum + FlipNormals(n[k], flips[k].first, flips[k].second);
        const torch::Tensor len = sum.norm(2, 0, true).clamp_min(1e-8);
        normals.push_back(((sum / len) * t.mask).unsqueeze(0));
      }
    }
    SfsPrediction p;
    for (const auto& n : normals) p.iteration_normals.push_back(TensorToImage(n[0]));
    p.normals = p.iteration_normals.back();
    const double scale = SfsRadianceScale(view.image, view.mask);
    // The RM through the final normals (the last iteration's RM saw the previous ones).
    const torch::Tensor rm = net_->EstimateRm(log_image, mask, normals.back());
    p.rm = TensorToImage(torch::expm1(rm[0]) * scale);
    return p;
  }
  void SetFlipAveraging(bool on) override { flip_average_ = on; }
  int rm_size() const override { return net_->options().rm_size; }
  int default_iterations() const override { return net_->options().iterations; }

 private:
  SfsNet net_;
  int threads_;
  bool flip_average_ = false;
};

}  // namespace

std::unique_ptr<SfsEstimator> SfsEstimator::Load(const std::string& path, int threads) {
  return std::make_unique<TorchSfsEstimator>(path, threads);
}

}  // namespace reflpose
