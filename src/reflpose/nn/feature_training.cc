#include "reflpose/nn/feature_training.h"

#include "reflpose/nn/contrastive.h"
#include "reflpose/core/gbr.h"

#include <atomic>
#include <chrono>
#include <csignal>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <algorithm>
#include <random>
#include <stdexcept>

#include "reflpose/core/gbr.h"
#include "reflpose/nn/checkpoint.h"
#include "reflpose/nn/feature_net.h"
#include "reflpose/nn/train_util.h"

namespace reflpose {
namespace {

namespace F = torch::nn::functional;
using train_util::Mix;

struct PairTensors {
  torch::Tensor n1, n2, m1, m2;  // 3xHxW, 1xHxW
  torch::Tensor uv;              // N x 4 (u1, v1, u2, v2) [px]
};

PairTensors ToTensors(const FeatureTrainingPair& p) {
  if (p.normal1.width != p.normal2.width || p.normal1.height != p.normal2.height ||
      p.mask1.width != p.normal1.width || p.mask2.width != p.normal2.width) {
    throw std::runtime_error("training pair: normal maps and masks must share one size");
  }
  if (p.normal1.width % 8 != 0 || p.normal1.height % 8 != 0) {
    throw std::runtime_error("training pair: image size must be divisible by 8");
  }
  PairTensors t;
  t.n1 = ImageToTensor(p.normal1, 3);
  t.n2 = ImageToTensor(p.normal2, 3);
  t.m1 = ImageToTensor(p.mask1, 1);
  t.m2 = ImageToTensor(p.mask2, 1);
  t.uv = torch::zeros({static_cast<int64_t>(p.corrs.size()), 4});
  auto a = t.uv.accessor<float, 2>();
  for (size_t i = 0; i < p.corrs.size(); ++i) {
    a[i][0] = p.corrs[i].uv1.x();
    a[i][1] = p.corrs[i].uv1.y();
    a[i][2] = p.corrs[i].uv2.x();
    a[i][3] = p.corrs[i].uv2.y();
  }
  return t;
}

// Random GBR distortion n' = Norm(G^-T n) and Gaussian tangent noise, masked.
torch::Tensor Distort(const torch::Tensor& n, const torch::Tensor& m, std::mt19937_64& rng,
                      const FeatureTrainOptions& o, bool gbr) {
  torch::Tensor x = n.clone();
  if (gbr) {  // G^-T n (core/gbr.h), row by row on the 3 x H x W tensor
    const Mat3 M = GbrInverseTranspose(RandomGbr(rng, o.gbr_sigma, o.log_lambda_sigma));
    x = torch::stack({M(0, 0) * x[0] + M(0, 2) * x[2], M(1, 1) * x[1] + M(1, 2) * x[2], M(2, 2) * x[2]});
  }
  if (o.normal_noise_deg > 0.0) {
    x = F::normalize(x, F::NormalizeFuncOptions().dim(0).eps(1e-8));
    x = x + (o.normal_noise_deg * M_PI / 180.0) * torch::randn_like(x);
  }
  x = F::normalize(x, F::NormalizeFuncOptions().dim(0).eps(1e-8));
  return x * (m > 0.5).to(torch::kFloat);
}

// In-plane rotation by alpha and scale s about the image centre: output pixel
// p = c + s R(alpha) (p_in - c); normals rotate by Rz(alpha).
struct Warp {
  double alpha = 0.0, scale = 1.0;
};

void ApplyWarp(const Warp& w, torch::Tensor* n, torch::Tensor* m) {
  const double c = std::cos(w.alpha), s = std::sin(w.alpha);
  const int64_t H = n->size(1), W = n->size(2);
  torch::Tensor theta = torch::tensor({{c / w.scale, s / w.scale, 0.0}, {-s / w.scale, c / w.scale, 0.0}},
                                      torch::kFloat).unsqueeze(0);
  torch::Tensor grid = F::affine_grid(theta, {1, 1, H, W}, false);
  auto gs = F::GridSampleFuncOptions().mode(torch::kBilinear).padding_mode(torch::kZeros).align_corners(false);
  torch::Tensor nn = F::grid_sample(n->unsqueeze(0), grid, gs).squeeze(0);
  torch::Tensor mm = F::grid_sample(m->unsqueeze(0), grid, gs).squeeze(0);
  // Rotate the normals' x-y by alpha (same rotation as the image plane).
  torch::Tensor rx = c * nn[0] - s * nn[1], ry = s * nn[0] + c * nn[1];
  nn = F::normalize(torch::stack({rx, ry, nn[2]}), F::NormalizeFuncOptions().dim(0).eps(1e-8));
  *m = (mm > 0.5).to(torch::kFloat);
  *n = nn * *m;
}

torch::Tensor WarpPoints(const Warp& w, const torch::Tensor& uv, double cx, double cy) {
  const double c = std::cos(w.alpha), s = std::sin(w.alpha);
  torch::Tensor x = uv.select(1, 0) - cx, y = uv.select(1, 1) - cy;
  return torch::stack({cx + w.scale * (c * x - s * y), cy + w.scale * (s * x + c * y)}, 1);
}

// Bilinear features at pixel positions (N x 2, [px], centres at +0.5) -> N x D.
torch::Tensor SampleFeatures(const torch::Tensor& f, const torch::Tensor& uv) {
  const int64_t H = f.size(1), W = f.size(2);
  torch::Tensor g = torch::stack({uv.select(1, 0) * (2.0 / W) - 1.0, uv.select(1, 1) * (2.0 / H) - 1.0}, 1);
  g = g.view({1, 1, -1, 2});
  auto gs = F::GridSampleFuncOptions().mode(torch::kBilinear).padding_mode(torch::kBorder).align_corners(false);
  return F::grid_sample(f.unsqueeze(0), g, gs).view({f.size(0), -1}).t();
}

torch::Tensor MaskAt(const torch::Tensor& m, const torch::Tensor& uv) {
  const int64_t H = m.size(1), W = m.size(2);
  torch::Tensor x = uv.select(1, 0).floor().to(torch::kLong), y = uv.select(1, 1).floor().to(torch::kLong);
  torch::Tensor inside = (x >= 0) & (x < W) & (y >= 0) & (y < H);
  x = x.clamp(0, W - 1);
  y = y.clamp(0, H - 1);
  return inside & (m[0].index({y, x}) > 0.5);
}

// The network input at its canonical GBR (core/gbr.h CanonicalGbr); undefined when too few
// masked normals face the camera.
torch::Tensor CanonicalInput(const torch::Tensor& n, const torch::Tensor& m) {
  const Image ni = TensorToImage(n), mi = TensorToImage(m);
  try {
    return ImageToTensor(DistortNormalMap(ni, mi, CanonicalGbr(ni, mi)), 3);
  } catch (const std::invalid_argument&) {
    return torch::Tensor();
  }
}

struct Sample {
  torch::Tensor in1, in2;    // 3xHxW network inputs
  torch::Tensor uv1, uv2;    // K x 2
};

// One augmented training sample; empty tensors when too few correspondences survive.
Sample MakeSample(const PairTensors& p, std::mt19937_64& rng, const FeatureTrainOptions& o, bool augment, int k) {
  Sample s;
  torch::Tensor n1 = p.n1, n2 = p.n2, m1 = p.m1, m2 = p.m2;
  n1 = Distort(n1, m1, rng, o, augment && o.gbr_augmentation);
  n2 = Distort(n2, m2, rng, o, augment && o.gbr_augmentation);
  torch::Tensor uv1 = p.uv.narrow(1, 0, 2), uv2 = p.uv.narrow(1, 2, 2);
  const double cx = 0.5 * n1.size(2), cy = 0.5 * n1.size(1);
  if (augment && o.rotation_scale_augmentation) {
    const double amax = o.rotation_max_deg * M_PI / 180.0;
    std::uniform_real_distribution<double> ua(-amax, amax), us(o.scale_min, o.scale_max);
    const Warp w1{ua(rng), us(rng)}, w2{ua(rng), us(rng)};
    ApplyWarp(w1, &n1, &m1);
    ApplyWarp(w2, &n2, &m2);
    uv1 = WarpPoints(w1, uv1, cx, cy);
    uv2 = WarpPoints(w2, uv2, cx, cy);
  }
  if (o.canonical_gbr_input) {
    n1 = CanonicalInput(n1, m1);
    n2 = CanonicalInput(n2, m2);
    if (!n1.defined() || !n2.defined()) return s;
  }
  torch::Tensor ok = (MaskAt(m1, uv1) & MaskAt(m2, uv2)).nonzero().view(-1);
  if (ok.numel() < 16) return s;
  std::vector<int64_t> idx(ok.data_ptr<int64_t>(), ok.data_ptr<int64_t>() + ok.numel());
  std::shuffle(idx.begin(), idx.end(), rng);
  if (static_cast<int>(idx.size()) > k) idx.resize(k);
  torch::Tensor sel = torch::tensor(idx, torch::kLong);
  s.in1 = n1;
  s.in2 = n2;
  s.uv1 = uv1.index_select(0, sel);
  s.uv2 = uv2.index_select(0, sel);
  return s;
}

torch::Tensor InfoNce(const torch::Tensor& f1, const torch::Tensor& f2, double temperature) {
  torch::Tensor logits = torch::matmul(f1, f2.t()) / temperature;
  torch::Tensor target = torch::arange(f1.size(0), torch::kLong);
  return 0.5 * (F::cross_entropy(logits, target) + F::cross_entropy(logits.t(), target));
}

// Nearest-neighbour precision of one sample: view-1 query features at uv1 against every
// view-2 pixel with m2 > 0.5; counts hits within radius of uv2.
void CountNearestHits(FeatureNet& net, const torch::Tensor& in1, const torch::Tensor& in2, const torch::Tensor& m2,
                      const torch::Tensor& uv1, const torch::Tensor& uv2, double radius, int64_t* good, int64_t* total) {
  torch::Tensor f = net->forward(torch::stack({in1, in2}));
  torch::Tensor q = SampleFeatures(f[0], uv1);
  torch::Tensor mm = m2[0] > 0.5;
  torch::Tensor pix = mm.nonzero();
  if (pix.size(0) == 0) return;
  torch::Tensor f2 = f[1].view({f.size(1), -1}).t().index_select(0, pix.select(1, 0) * mm.size(1) + pix.select(1, 1));
  torch::Tensor best = torch::matmul(q, f2.t()).argmax(1);
  torch::Tensor xy = pix.index_select(0, best).to(torch::kFloat).flip(1) + 0.5;
  torch::Tensor d = (xy - uv2).norm(2, 1);
  *good += (d <= radius).sum().item<int64_t>();
  *total += d.size(0);
}

torch::Tensor PointsToTensor(const std::vector<Vec2>& p) {
  torch::Tensor t = torch::zeros({static_cast<int64_t>(p.size()), 2});
  auto a = t.accessor<float, 2>();
  for (size_t i = 0; i < p.size(); ++i) {
    a[i][0] = static_cast<float>(p[i].x());
    a[i][1] = static_cast<float>(p[i].y());
  }
  return t;
}

// A sampler-made sample as tensors (K correspondences kept at most, shuffled by rng).
Sample FromFeatureSample(const FeatureSample& fs, int channels, int k, std::mt19937_64& rng) {
  Sample s;
  if (fs.uv1.size() < 16 || fs.uv1.size() != fs.uv2.size()) return s;
  std::vector<size_t> idx(fs.uv1.size());
  for (size_t i = 0; i < idx.size(); ++i) idx[i] = i;
  std::shuffle(idx.begin(), idx.end(), rng);
  if (static_cast<int>(idx.size()) > k) idx.resize(k);
  std::vector<Vec2> a, b;
  for (size_t i : idx) {
    a.push_back(fs.uv1[i]);
    b.push_back(fs.uv2[i]);
  }
  s.in1 = ImageToTensor(fs.in1, channels);
  s.in2 = ImageToTensor(fs.in2, channels);
  s.uv1 = PointsToTensor(a);
  s.uv2 = PointsToTensor(b);
  return s;
}

double SamplerPrecision(FeatureNet& net, size_t count, const FeatureSampleFn& fn, int channels, double radius,
                        uint64_t seed) {
  torch::NoGradGuard ng;
  net->eval();
  int64_t good = 0, total = 0;
  for (size_t i = 0; i < count; ++i) {
    FeatureSample fs;
    if (!fn(i, Mix(seed, i), false, &fs)) continue;
    std::mt19937_64 rng(Mix(seed, i + 7));
    Sample s = FromFeatureSample(fs, channels, 200, rng);
    if (!s.in1.defined()) continue;
    CountNearestHits(net, s.in1, s.in2, ImageToTensor(fs.mask2, 1), s.uv1, s.uv2, radius, &good, &total);
  }
  net->train();
  return total ? static_cast<double>(good) / total : 0.0;
}

double PrecisionAt3px(FeatureNet& net, const std::vector<PairTensors>& pairs, const FeatureTrainOptions& o,
                      bool distort, uint64_t seed) {
  torch::NoGradGuard ng;
  net->eval();
  int64_t good = 0, total = 0;
  for (size_t i = 0; i < pairs.size(); ++i) {
    std::mt19937_64 rng(Mix(seed, i));
    FeatureTrainOptions vo = o;
    vo.normal_noise_deg = distort ? 3.0 : 0.0;
    const bool canonical = net->options().canonical_gbr_input;
    vo.canonical_gbr_input = canonical && !distort;  // distorted inputs are made (and canonicalised) below
    Sample s = MakeSample(pairs[i], rng, vo, /*augment=*/false, 200);
    if (!s.in1.defined()) continue;
    if (distort) {  // the acceptance condition: random GBR on both views, 3 deg noise
      s.in1 = Distort(pairs[i].n1, pairs[i].m1, rng, vo, true);
      s.in2 = Distort(pairs[i].n2, pairs[i].m2, rng, vo, true);
      if (canonical) {
        s.in1 = CanonicalInput(s.in1, pairs[i].m1);
        s.in2 = CanonicalInput(s.in2, pairs[i].m2);
        if (!s.in1.defined() || !s.in2.defined()) continue;
      }
    }
    CountNearestHits(net, s.in1, s.in2, pairs[i].m2, s.uv1, s.uv2, 3.0, &good, &total);
  }
  net->train();
  return total ? static_cast<double>(good) / total : 0.0;
}

}  // namespace

std::string FeatureTrainOptions::Check() const {
  if (steps < 1 || batch_pairs < 1 || corrs_per_pair < 16) return "steps >= 1, batch_pairs >= 1, corrs_per_pair >= 16";
  if (!(learning_rate > 0) || !(temperature > 0)) return "learning_rate and temperature must be > 0";
  if (!(local_negative_weight >= 0.0)) return "local_negative_weight must be >= 0";
  if (local_negative_radius < 1) return "local_negative_radius must be >= 1";
  if (!(negative_exclusion_px >= 0.0)) return "negative_exclusion_px must be >= 0";
  if (!(hard_negative_weight >= 0.0)) return "hard_negative_weight must be >= 0";
  if (hard_negative_count < 1) return "hard_negative_count must be >= 1";
  if (!(hard_negative_min_px >= 0.0)) return "hard_negative_min_px must be >= 0";
  if (!(scale_min > 0 && scale_min <= scale_max)) return "need 0 < scale_min <= scale_max";
  if (threads < 1) return "threads must be >= 1";
  if (init_step < 0) return "init_step must be >= 0";
  if (init_step > 0 && init_model.empty()) return "init_step needs init_model";
  return "";
}

double FeaturePrecisionAt3px(const std::string& model_path, const std::vector<FeatureTrainingPair>& pairs,
                             bool distort, uint64_t seed, int threads) {
  torch::set_num_threads(threads);
  FeatureNet net = LoadFeatureNet(model_path);
  std::vector<PairTensors> t;
  for (const auto& p : pairs) t.push_back(ToTensors(p));
  return PrecisionAt3px(net, t, FeatureTrainOptions{}, distort, seed);
}

namespace {

// The training loop shared by both extractors: make_item draws one augmented sample (an
// undefined in1 when the drawn pair has too few correspondences), precision validates.
FeatureTrainReport TrainLoop(int in_channels, const std::function<Sample(std::mt19937_64&)>& make_item,
                             const std::function<double(FeatureNet&)>& precision, const FeatureTrainOptions& o,
                             const std::string& out_model, const std::function<void(const std::string&)>& log) {
  namespace fs = std::filesystem;
  FeatureNetOptions no;
  no.in_channels = in_channels;
  no.canonical_gbr_input = o.canonical_gbr_input;
  no.geometry_channels = o.geometry_channels;
  FeatureNet net(no);
  torch::optim::Adam opt(net->parameters(), torch::optim::AdamOptions(o.learning_rate));
  int step = checkpoint::Resume(o.checkpoint_dir, net, opt, log);
  if (step == 0 && !o.init_model.empty()) {
    FeatureNet from = LoadFeatureNet(o.init_model);
    if (from->options().in_channels != in_channels || from->options().canonical_gbr_input != o.canonical_gbr_input ||
        (from->options().geometry_channels && !o.geometry_channels))
      throw std::runtime_error(o.init_model + ": its inputs differ from this training's (channels, canonical GBR, geometry channels)");
    InitFromNarrower(from, net);
    step = o.init_step;
    log("initialised from " + o.init_model + " at step " + std::to_string(step) + " (optimiser afresh)");
  }
  const fs::path ck(o.checkpoint_dir);
  auto save_checkpoint = [&]() {
    checkpoint::Save(o.checkpoint_dir, [&](const std::string& p) { SaveFeatureNet(net, p); }, opt, step);
  };
  train_util::StopOnSignal stop;

  FeatureTrainReport rep;
  const auto t0 = std::chrono::steady_clock::now();
  const int start = step;
  double window = 0.0;
  int window_n = 0;
  net->train();
  while (step < o.steps && !stop.stopped()) {
    std::mt19937_64 rng(Mix(o.seed, step));
    torch::manual_seed(Mix(o.seed, step) & 0x7fffffff);
    std::vector<Sample> batch;
    for (int tries = 0; static_cast<int>(batch.size()) < o.batch_pairs && tries < 4 * o.batch_pairs; ++tries) {
      Sample s = make_item(rng);
      if (s.in1.defined()) batch.push_back(std::move(s));
    }
    if (batch.empty()) throw std::runtime_error("no training pair has >= 16 usable correspondences");
    std::vector<torch::Tensor> ins;
    for (auto& s : batch) ins.push_back(s.in1);
    for (auto& s : batch) ins.push_back(s.in2);
    torch::Tensor f = net->forward(torch::stack(ins));
    torch::Tensor loss = torch::zeros({});
    const int64_t b = static_cast<int64_t>(batch.size());
    for (int64_t i = 0; i < b; ++i) {
      const torch::Tensor q1 = SampleFeatures(f[i], batch[i].uv1), q2 = SampleFeatures(f[b + i], batch[i].uv2);
      loss = loss + InfoNceLoss(q1, q2, batch[i].uv1, batch[i].uv2, o.temperature, o.negative_exclusion_px);
      if (o.local_negative_weight > 0.0) {
        loss = loss + o.local_negative_weight * 0.5 *
                          (LocalNegativeLoss(q1, f[b + i], batch[i].uv2, o.local_negative_radius, o.temperature) +
                           LocalNegativeLoss(q2, f[i], batch[i].uv1, o.local_negative_radius, o.temperature));
      }
      if (o.hard_negative_weight > 0.0 && in_channels == 3) {
        const torch::Tensor n1 = SampleFeatures(batch[i].in1, batch[i].uv1).detach();
        const torch::Tensor n2 = SampleFeatures(batch[i].in2, batch[i].uv2).detach();
        loss = loss + o.hard_negative_weight * 0.5 *
                          (NormalHardNegativeLoss(q1, f[b + i], n1, batch[i].in2, batch[i].uv2, o.hard_negative_count,
                                                  o.hard_negative_min_px, o.temperature) +
                           NormalHardNegativeLoss(q2, f[i], n2, batch[i].in1, batch[i].uv1, o.hard_negative_count,
                                                  o.hard_negative_min_px, o.temperature));
      }
    }
    loss = loss / static_cast<double>(b);
    opt.zero_grad();
    loss.backward();
    opt.step();
    ++step;
    window += loss.item<double>();
    ++window_n;
    if (step % o.log_every == 0 || step == o.steps) {
      const double el = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      const double rate = (step - start) / std::max(el, 1e-9);
      char line[256];
      std::snprintf(line, sizeof line, "step %6d/%d  loss %.4f  %.2f steps/s  elapsed %.0f s  ETA %.0f s", step,
                    o.steps, window / window_n, rate, el, (o.steps - step) / std::max(rate, 1e-9));
      log(line);
      rep.last_loss = window / window_n;
      window = 0.0;
      window_n = 0;
    }
    if (step % o.checkpoint_every == 0) save_checkpoint();
    if (!o.checkpoint_dir.empty() && std::find(o.save_at.begin(), o.save_at.end(), step) != o.save_at.end()) {
      SaveFeatureNet(net, (ck / ("model_step" + std::to_string(step) + ".pt")).string());
      log("wrote snapshot " + (ck / ("model_step" + std::to_string(step) + ".pt")).string());
    }
    if (o.val_every > 0 && step % o.val_every == 0) {
      const double p = precision(net);
      if (p >= 0.0) {
        char line[128];
        std::snprintf(line, sizeof line, "val step %d: nearest-neighbour precision %.4f", step, p);
        log(line);
      }
    }
  }
  rep.interrupted = stop.stopped();
  save_checkpoint();
  rep.steps_done = step;
  rep.val_precision = precision(net);
  if (!rep.interrupted) {
    net->eval();
    SaveFeatureNet(net, out_model);
  }
  rep.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

}  // namespace

FeatureTrainReport TrainFeatureNet(const std::vector<FeatureTrainingPair>& train,
                                   const std::vector<FeatureTrainingPair>& val,
                                   const FeatureTrainOptions& o, const std::string& out_model,
                                   const std::function<void(const std::string&)>& log) {
  const std::string bad = o.Check();
  if (!bad.empty()) throw std::runtime_error("invalid training options: " + bad);
  if (train.empty()) throw std::runtime_error("no training pairs");
  torch::set_num_threads(o.threads);
  torch::manual_seed(o.seed);
  std::vector<PairTensors> tr, va;
  for (const auto& p : train) tr.push_back(ToTensors(p));
  for (const auto& p : val) va.push_back(ToTensors(p));
  auto make_item = [&](std::mt19937_64& rng) {
    std::uniform_int_distribution<size_t> pick(0, tr.size() - 1);
    return MakeSample(tr[pick(rng)], rng, o, /*augment=*/true, o.corrs_per_pair);
  };
  auto precision = [&](FeatureNet& net) { return va.empty() ? -1.0 : PrecisionAt3px(net, va, o, true, 99); };
  return TrainLoop(3, make_item, precision, o, out_model, log);
}

FeatureTrainReport TrainFeatureNetFromSampler(size_t train_count, const FeatureSampleFn& train_sample,
                                              size_t val_count, const FeatureSampleFn& val_sample,
                                              int in_channels, double val_radius_px,
                                              const FeatureTrainOptions& o, const std::string& out_model,
                                              const std::function<void(const std::string&)>& log) {
  const std::string bad = o.Check();
  if (!bad.empty()) throw std::runtime_error("invalid training options: " + bad);
  if (train_count == 0) throw std::runtime_error("no training pairs");
  torch::set_num_threads(o.threads);
  torch::manual_seed(o.seed);
  auto make_item = [&](std::mt19937_64& rng) {
    std::uniform_int_distribution<size_t> pick(0, train_count - 1);
    FeatureSample fs;
    const size_t i = pick(rng);
    if (!train_sample(i, rng(), true, &fs)) return Sample{};
    return FromFeatureSample(fs, in_channels, o.corrs_per_pair, rng);
  };
  auto precision = [&](FeatureNet& net) {
    return val_count == 0 ? -1.0 : SamplerPrecision(net, val_count, val_sample, in_channels, val_radius_px, 99);
  };
  return TrainLoop(in_channels, make_item, precision, o, out_model, log);
}

double FeaturePrecisionFromSampler(const std::string& model_path, size_t count, const FeatureSampleFn& sample,
                                   double radius_px, uint64_t seed, int threads) {
  torch::set_num_threads(threads);
  FeatureNet net = LoadFeatureNet(model_path);
  return SamplerPrecision(net, count, sample, net->options().in_channels, radius_px, seed);
}

torch::Tensor SampleFeatureMap(const torch::Tensor& f, const torch::Tensor& uv) { return SampleFeatures(f, uv); }

torch::Tensor InfoNceLoss(const torch::Tensor& f1, const torch::Tensor& f2, const torch::Tensor& uv1,
                          const torch::Tensor& uv2, double temperature, double exclusion_px) {
  if (!(exclusion_px > 0.0)) return InfoNce(f1, f2, temperature);
  torch::Tensor logits = torch::matmul(f1, f2.t()) / temperature;
  const int64_t n = f1.size(0);
  const torch::Tensor near = (torch::cdist(uv1, uv1) < exclusion_px) | (torch::cdist(uv2, uv2) < exclusion_px);
  const torch::Tensor drop = near & ~torch::eye(n, torch::kBool);  // symmetric: one mask serves both directions
  logits = logits.masked_fill(drop, -1e9);
  const torch::Tensor target = torch::arange(n, torch::kLong);
  return 0.5 * (F::cross_entropy(logits, target) + F::cross_entropy(logits.t(), target));
}

torch::Tensor NormalHardNegativeLoss(const torch::Tensor& q, const torch::Tensor& f, const torch::Tensor& n_query,
                                     const torch::Tensor& in_other, const torch::Tensor& uv, int k, double min_dist_px,
                                     double temperature) {
  const int64_t H = in_other.size(1), W = in_other.size(2), n = uv.size(0);
  torch::Tensor pos;
  {
    torch::NoGradGuard no_grad;
    const torch::Tensor nn = in_other.reshape({3, -1});                               // 3 x HW
    const torch::Tensor valid = nn.norm(2, 0) > 0.5;                                   // HW
    torch::Tensor cos = torch::matmul(F::normalize(n_query, F::NormalizeFuncOptions().dim(1)),
                                      F::normalize(nn, F::NormalizeFuncOptions().dim(0)));  // N x HW
    const torch::Tensor ys = torch::arange(H, torch::kFloat) + 0.5, xs = torch::arange(W, torch::kFloat) + 0.5;
    const torch::Tensor gx = xs.repeat({H}), gy = ys.repeat_interleave(W);            // HW
    const torch::Tensor d2 = (gx.unsqueeze(0) - uv.select(1, 0).unsqueeze(1)).pow(2) +
                             (gy.unsqueeze(0) - uv.select(1, 1).unsqueeze(1)).pow(2);  // N x HW
    cos = cos.masked_fill(~valid.unsqueeze(0) | (d2 < min_dist_px * min_dist_px), -3.0);
    const int64_t kk = std::min<int64_t>(k, H * W);
    const torch::Tensor idx = std::get<1>(cos.topk(kk, 1)).reshape({-1});            // N kk
    pos = torch::cat({uv.unsqueeze(1), torch::stack({gx.index_select(0, idx), gy.index_select(0, idx)}, 1).view({n, kk, 2})},
                     1)
              .view({-1, 2});                                                          // N (kk + 1) x 2
  }
  const int64_t kk = pos.size(0) / n - 1;
  const torch::Tensor fs = SampleFeatureMap(f, pos).view({n, kk + 1, -1});            // N x (kk + 1) x D
  const torch::Tensor logits = (fs * q.unsqueeze(1)).sum(2) / temperature;            // N x (kk + 1)
  return F::cross_entropy(logits, torch::zeros({n}, torch::kLong));
}

torch::Tensor LocalNegativeLoss(const torch::Tensor& q, const torch::Tensor& f, const torch::Tensor& uv, int radius,
                                double temperature) {
  std::vector<float> off;
  for (int dy = -radius; dy <= radius; ++dy)
    for (int dx = -radius; dx <= radius; ++dx)
      if ((dx || dy) && dx * dx + dy * dy <= radius * radius) { off.push_back(dx); off.push_back(dy); }
  const int64_t k = static_cast<int64_t>(off.size() / 2), n = uv.size(0);
  const torch::Tensor o = torch::tensor(off).view({1, k, 2});
  const torch::Tensor pos = torch::cat({uv.unsqueeze(1), uv.unsqueeze(1) + o}, 1).view({-1, 2});  // N (k + 1) x 2
  const torch::Tensor fs = SampleFeatureMap(f, pos).view({n, k + 1, -1});                            // N x (k + 1) x D
  const torch::Tensor logits = (fs * q.unsqueeze(1)).sum(2) / temperature;                          // N x (k + 1)
  return F::cross_entropy(logits, torch::zeros({n}, torch::kLong));
}

}  // namespace reflpose
