#include "reflpose/nn/sfs_net.h"

#include <gtest/gtest.h>

#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>

#include "reflpose/nn/checkpoint.h"
#include "reflpose/nn/sfs_training.h"

namespace reflpose {
namespace {

namespace fs = std::filesystem;

// A shaded sphere crop: image = a smooth function of the normal, ground-truth normals as
// the starting normals (nn cannot see the silhouette code of module shape).
SfsView SphereView(int s, double shift) {
  SfsView v;
  v.image = Image(s, s, 3);
  v.mask = Image(s, s, 1);
  v.normals = Image(s, s, 3);
  const double r = 0.42 * s;
  for (int y = 0; y < s; ++y)
    for (int x = 0; x < s; ++x) {
      const double a = (x + 0.5 - 0.5 * s) / r, b = (y + 0.5 - 0.5 * s) / r;
      if (a * a + b * b > 0.95) continue;
      const double z = -std::sqrt(1.0 - a * a - b * b);
      v.mask.at(x, y) = 1.0f;
      v.normals.at(x, y, 0) = a;
      v.normals.at(x, y, 1) = b;
      v.normals.at(x, y, 2) = z;
      for (int c = 0; c < 3; ++c) v.image.at(x, y, c) = static_cast<float>(0.4 + 0.3 * a * (c + 1) - shift * z);
    }
  v.init_normals = v.normals;
  const int rs = SfsDefaultRmSize();
  v.rm = Image(rs, rs, 3, 0.5f);
  return v;
}

std::string TempPath(const std::string& what) {
  return (fs::temp_directory_path() / ("reflpose_sfs_test_" + what + "_" + std::to_string(::getpid()))).string();
}

TEST(SfsNet, OutputShapesUnitNormalsFacingTheCamera) {
  torch::manual_seed(1);
  SfsNet net(SfsNetOptions{});
  net->eval();
  torch::NoGradGuard ng;
  const int64_t B = 2, S = 64;
  torch::Tensor img = torch::rand({B, 3, S, S});
  torch::Tensor mask = torch::zeros({B, 1, S, S});
  mask.narrow(2, 8, 40).narrow(3, 10, 40).fill_(1.0);
  torch::Tensor n0 = torch::zeros({B, 3, S, S});
  n0.select(1, 2).fill_(-1.0);
  n0 = n0 * mask;
  const SfsOutput out = net->forward(img, mask, n0, 2);
  ASSERT_EQ(out.normals.size(), 2u);
  ASSERT_EQ(out.log_rms.size(), 2u);
  EXPECT_EQ(out.normals[1].sizes(), (std::vector<int64_t>{B, 3, S, S}));
  EXPECT_EQ(out.log_rms[1].sizes(), (std::vector<int64_t>{B, 3, 64, 64}));
  torch::Tensor len = out.normals[1].norm(2, 1, true);
  EXPECT_LT(((len - 1.0).abs() * mask).max().item<float>(), 1e-4);
  EXPECT_EQ((out.normals[1] * (1.0 - mask)).abs().max().item<float>(), 0.0f);
  EXPECT_LT((out.normals[1].select(1, 2) * mask.select(1, 0)).max().item<float>(), 1e-6);
  EXPECT_GE(out.log_rms[1].min().item<float>(), 0.0f);
}

TEST(SfsNet, ScatterPutsTheFrontalNormalAtTheCentre) {
  torch::Tensor img = torch::zeros({1, 3, 8, 8});
  img[0][0][2][3] = 2.0;
  torch::Tensor mask = torch::zeros({1, 1, 8, 8});
  mask[0][0][2][3] = 1.0;
  torch::Tensor n = torch::zeros({1, 3, 8, 8});
  n[0][2][2][3] = -1.0;
  const torch::Tensor s = ScatterToRm(img, n, mask, 16);
  EXPECT_EQ(s.sizes(), (std::vector<int64_t>{1, 4, 16, 16}));
  EXPECT_FLOAT_EQ(s[0][0][8][8].item<float>(), 2.0f);  // (a, b) = (0, 0): texel (8, 8) of 16
  EXPECT_NEAR(s[0][3][8][8].item<float>(), std::log(2.0), 1e-6);
  EXPECT_FLOAT_EQ(s.select(1, 3).sum().item<float>(), static_cast<float>(std::log(2.0)));
}

TEST(SfsNet, SameSeedSameWeights) {
  torch::manual_seed(7);
  SfsNet a(SfsNetOptions{});
  torch::manual_seed(7);
  SfsNet b(SfsNetOptions{});
  auto pa = a->parameters(), pb = b->parameters();
  ASSERT_EQ(pa.size(), pb.size());
  for (size_t i = 0; i < pa.size(); ++i) EXPECT_TRUE(torch::equal(pa[i], pb[i]));
}

TEST(SfsNet, GbrInvariantLossIgnoresAGbrAndTheFitStaysInItsBounds) {
  const SfsView v = SphereView(32, 0.0);
  const torch::Tensor gt = ImageToTensor(v.normals, 3).unsqueeze(0);
  const torch::Tensor mask = (ImageToTensor(v.mask, 1) > 0.5).to(torch::kFloat).unsqueeze(0);
  // Distort by G (mu, nu, l): n' = Norm(G^-T n) = Norm(n_x - (mu / l) n_z, n_y - (nu / l) n_z,
  // n_z / l), i.e. UndistortGbr with the parameters (-mu / l, -nu / l, 1 / l).
  auto distort = [&](double mu, double nu, double l) {
    return UndistortGbr(gt, torch::tensor({{-mu / l, -nu / l, 1.0 / l}}, torch::kFloat)) * mask;
  };
  const torch::Tensor n = distort(0.4, -0.3, 1.5);
  const torch::Tensor g = FitGbrLinear(n, gt, mask);
  EXPECT_NEAR(g[0][0].item<double>(), 0.4, 1e-3);
  EXPECT_NEAR(g[0][1].item<double>(), -0.3, 1e-3);
  EXPECT_NEAR(g[0][2].item<double>(), 1.5, 1e-3);
  EXPECT_GT(MixedNormalLoss(n, gt, mask, 0.0).item<double>(), 0.02);
  EXPECT_LT(MixedNormalLoss(n, gt, mask, 1.0).item<double>(), 1e-5);
  EXPECT_NEAR(MixedNormalLoss(n, gt, mask, 0.0).item<double>(), NormalLoss(n, gt, mask).item<double>(), 1e-7);
  // A distortion beyond the bounds is fitted at the bound, and the loss stays above zero.
  const torch::Tensor far = distort(5.0, 0.0, 1.0);
  const torch::Tensor gf = FitGbrLinear(far, gt, mask);
  EXPECT_NEAR(gf[0][0].item<double>(), 3.0, 1e-6);
  EXPECT_GT(MixedNormalLoss(far, gt, mask, 1.0).item<double>(), 1e-3);
  // The loss's gradient flows through the prediction.
  torch::Tensor p = n.clone().requires_grad_(true);
  MixedNormalLoss(p, distort(0.0, 0.0, 1.0), mask, 0.5).backward();
  EXPECT_GT(p.grad().abs().sum().item<double>(), 0.0);
}

TEST(SfsNet, RmLookupFindsTheNormalWhoseRadianceMatches) {
  // An RM whose log radiance encodes the normal (e = (n_x + 1, n_y + 1, -n_z)), a sphere whose
  // pixels show exactly that, and starting normals tilted by about 14 deg: the local lookup
  // must bring them back to within the cell size, the global one too, and the best radiance
  // distance must be small; outside the mask everything is 0.
  const int S = 32, s = 64;
  const torch::Tensor tn = ReflectionTexelNormals(s);  // 3 x s x s
  const torch::Tensor on = ReflectionDiskChannels(s)[0][2];
  const torch::Tensor log_rm =
      (torch::stack({tn[0] + 1.0, tn[1] + 1.0, -tn[2]}) * on).unsqueeze(0);  // 1 x 3 x s x s
  torch::Tensor gt = torch::zeros({1, 3, S, S}), mask = torch::zeros({1, 1, S, S});
  const double r = 0.45 * S;
  for (int y = 0; y < S; ++y)
    for (int x = 0; x < S; ++x) {
      const double a = (x + 0.5 - 0.5 * S) / r, b = (y + 0.5 - 0.5 * S) / r;
      if (a * a + b * b > 0.8) continue;
      gt[0][0][y][x] = a;
      gt[0][1][y][x] = b;
      gt[0][2][y][x] = -std::sqrt(1.0 - a * a - b * b);
      mask[0][0][y][x] = 1.0;
    }
  const torch::Tensor log_image = torch::stack({gt[0][0] + 1.0, gt[0][1] + 1.0, -gt[0][2]}).unsqueeze(0) * mask;
  torch::Tensor start = gt.clone();
  start.select(1, 0).add_(0.25 * mask[0][0]);
  start = start / start.norm(2, 1, true).clamp_min(1e-8) * mask;
  auto mean_deg = [&](const torch::Tensor& n) {
    const torch::Tensor u = n / n.norm(2, 1, true).clamp_min(1e-8);
    const torch::Tensor c = (u * gt).sum(1, true).clamp(-1.0, 1.0);
    return ((torch::acos(c) * mask).sum() / mask.sum()).item<double>() * 180.0 / M_PI;
  };
  const torch::Tensor out = RmLookup(log_image, mask, start, log_rm, 32, 0.05, 20.0);
  ASSERT_EQ(out.sizes(), (std::vector<int64_t>{1, 7, S, S}));
  const double before = mean_deg(start), local = mean_deg(out.narrow(1, 0, 3)), global = mean_deg(out.narrow(1, 3, 3));
  std::printf("lookup: start %.2f deg, local %.2f deg, global %.2f deg\n", before, local, global);
  EXPECT_GT(before, 10.0);
  EXPECT_LT(local, 3.0);
  EXPECT_LT(global, 3.0);
  const torch::Tensor dmin = out.narrow(1, 6, 1);
  EXPECT_LT(((dmin * mask).sum() / mask.sum()).item<double>(), 0.05);
  EXPECT_EQ((out * (1.0 - mask)).abs().max().item<double>(), 0.0);
  // A radiance the map does not hold (every channel 5 above): the distance says so.
  const torch::Tensor far = RmLookup(log_image + 5.0 * mask, mask, start, log_rm, 32, 0.05, 20.0);
  EXPECT_GT(((far.narrow(1, 6, 1) * mask).sum() / mask.sum()).item<double>(), 5.0);
  EXPECT_THROW(RmLookup(log_image, mask, start, log_rm, 48, 0.05, 20.0), std::invalid_argument);
}

TEST(SfsNet, SaveLoadRoundTripAndBadFiles) {
  const std::string p = TempPath("model") + ".pt";
  torch::manual_seed(2);
  SfsNet net(SfsNetOptions{});
  SaveSfsNet(net, p);
  SfsNet back = LoadSfsNet(p);
  auto pa = net->parameters(), pb = back->parameters();
  for (size_t i = 0; i < pa.size(); ++i) EXPECT_TRUE(torch::equal(pa[i], pb[i]));
  EXPECT_THROW(LoadSfsNet(p + ".missing"), std::runtime_error);
  std::ofstream(p + ".json") << "{\"kind\": \"features\"}";
  EXPECT_THROW(LoadSfsNet(p), std::runtime_error);
  std::ofstream(p + ".json") << "{not json";
  EXPECT_THROW(LoadSfsNet(p), std::runtime_error);
  fs::remove(p);
  fs::remove(p + ".json");
}

TEST(SfsNet, ResidualInputCorrectsTheInputNormalsAndIsRecorded) {
  torch::manual_seed(3);
  SfsNetOptions o;
  o.residual_input = true;
  SfsNet net(o);
  net->eval();
  torch::NoGradGuard ng;
  // With the refinement's head at zero the normal network returns its input normals (through
  // the n_z < 0 map of its output), not the attended cell normal.
  for (auto& p : net->named_parameters())
    if (p.key().find("normal.refine.head") == 0) p.value().zero_();
  const int64_t S = 32;
  torch::Tensor mask = torch::zeros({1, 1, S, S});
  mask.narrow(2, 4, 24).narrow(3, 4, 24).fill_(1.0);
  torch::Tensor n0 = torch::stack({torch::full({S, S}, 0.6), torch::full({S, S}, -0.3), torch::full({S, S}, -0.74)}).unsqueeze(0);
  n0 = n0 / n0.norm(2, 1, true) * mask;
  const torch::Tensor out = net->forward(torch::rand({1, 3, S, S}), mask, n0, 1).normals.back();
  torch::Tensor want = torch::stack({n0.select(1, 0), n0.select(1, 1), -torch::softplus(-n0.select(1, 2)) - 1e-3}, 1);
  want = want / want.norm(2, 1, true).clamp_min(1e-8) * mask;
  EXPECT_LT((out - want).abs().max().item<float>(), 1e-5);
  SfsNetOptions plain;  // the same weights without the option: the attended cell normal instead
  SfsNet other(plain);
  other->eval();
  auto src = net->named_parameters();
  for (auto& p : other->named_parameters()) p.value().copy_(src[p.key()]);
  for (auto& b : other->named_buffers()) b.value().copy_(net->named_buffers()[b.key()]);
  EXPECT_GT((other->forward(torch::rand({1, 3, S, S}), mask, n0, 1).normals.back() - want).abs().max().item<float>(), 0.05);
  // The sidecar records it; a model without the key loads as before.
  const std::string p = TempPath("residual") + ".pt";
  SaveSfsNet(net, p);
  EXPECT_TRUE(LoadSfsNet(p)->options().residual_input);
  SaveSfsNet(other, p);
  EXPECT_FALSE(LoadSfsNet(p)->options().residual_input);
  fs::remove(p);
  fs::remove(p + ".json");
}

TEST(SfsTraining, AResumedCheckpointKeepsItsArchitecture) {
  const std::vector<SfsView> train = {SphereView(32, 0.2), SphereView(32, 0.5)};
  SfsTrainOptions o;
  o.steps = 1;
  o.batch = 2;
  o.threads = 1;
  o.val_every = 0;
  o.residual_input = true;
  const std::string ck = TempPath("ck_arch"), m = TempPath("arch") + ".pt";
  fs::remove_all(ck);
  o.checkpoint_dir = ck;
  auto quiet = [](const std::string&) {};
  TrainSfsNet(train, {}, o, m, quiet);
  EXPECT_TRUE(LoadSfsNet(m)->options().residual_input);
  o.steps = 2;
  o.residual_input = false;
  EXPECT_THROW(TrainSfsNet(train, {}, o, m, quiet), std::runtime_error);
  o.residual_input = true;
  o.refine_widths = {16, 32};
  EXPECT_THROW(TrainSfsNet(train, {}, o, m, quiet), std::runtime_error);
  o.refine_widths = SfsNetOptions().refine_widths;
  EXPECT_EQ(TrainSfsNet(train, {}, o, m, quiet).steps_done, 2);
  // A new model with narrower refinement widths records them.
  fs::remove_all(ck);
  o.refine_widths = {16, 32};
  TrainSfsNet(train, {}, o, m, quiet);
  EXPECT_EQ(LoadSfsNet(m)->options().refine_widths, (std::vector<int>{16, 32}));
  fs::remove(m);
  fs::remove(m + ".json");
  fs::remove_all(ck);
}

TEST(SfsTraining, DeterministicUnderASeedAndResumable) {
  const std::vector<SfsView> train = {SphereView(32, 0.2), SphereView(32, 0.5)}, val = {SphereView(32, 0.3)};
  SfsTrainOptions o;
  o.steps = 2;
  o.batch = 2;
  o.threads = 1;
  o.log_every = 1;
  o.val_every = 0;
  o.seed = 4;
  const std::string m1 = TempPath("det1") + ".pt", m2 = TempPath("det2") + ".pt";
  auto quiet = [](const std::string&) {};
  const SfsTrainReport r1 = TrainSfsNet(train, val, o, m1, quiet);
  const SfsTrainReport r2 = TrainSfsNet(train, val, o, m2, quiet);
  EXPECT_EQ(r1.steps_done, 2);
  EXPECT_DOUBLE_EQ(r1.last_loss, r2.last_loss);
  EXPECT_DOUBLE_EQ(r1.val_error_deg, r2.val_error_deg);
  // Resume: a checkpoint at step 2, then continue to 3.
  const std::string ck = TempPath("ck");
  fs::remove_all(ck);
  o.checkpoint_dir = ck;
  TrainSfsNet(train, val, o, m1, quiet);
  o.steps = 3;
  const SfsTrainReport r3 = TrainSfsNet(train, val, o, m1, quiet);
  EXPECT_EQ(r3.steps_done, 3);
  // The estimator runs on the written model and keeps the input size.
  auto est = SfsEstimator::Load(m1, 1);
  const SfsPrediction p = est->Run(train[0], 0);
  EXPECT_EQ(p.normals.width, 32);
  EXPECT_EQ(p.rm.width, est->rm_size());
  EXPECT_EQ(p.iteration_normals.size(), static_cast<size_t>(est->default_iterations()));
  for (const std::string& f : {m1, m1 + ".json", m2, m2 + ".json"}) fs::remove(f);
  fs::remove_all(ck);
}

// Horizontal mirror of a view: image and mask mirrored, normals mirrored with n_x negated.
SfsView MirrorX(const SfsView& v) {
  SfsView o = v;
  const int s = v.image.width;
  for (int y = 0; y < s; ++y)
    for (int x = 0; x < s; ++x) {
      for (int c = 0; c < 3; ++c) {
        o.image.at(x, y, c) = v.image.at(s - 1 - x, y, c);
        o.init_normals.at(x, y, c) = (c == 0 ? -1.0f : 1.0f) * v.init_normals.at(s - 1 - x, y, c);
      }
      o.mask.at(x, y) = v.mask.at(s - 1 - x, y);
    }
  return o;
}

// Largest difference between the normals predicted for v's mirror and the mirrored normals of v.
double MirrorDefect(SfsEstimator* est, const SfsView& v) {
  const SfsPrediction a = est->Run(v, 0), b = est->Run(MirrorX(v), 0);
  const int s = v.image.width;
  double worst = 0.0;
  for (int y = 0; y < s; ++y)
    for (int x = 0; x < s; ++x)
      for (int c = 0; c < 3; ++c) {
        const double m = (c == 0 ? -1.0 : 1.0) * a.normals.at(s - 1 - x, y, c);
        worst = std::max(worst, std::abs(m - b.normals.at(x, y, c)));
      }
  return worst;
}

TEST(SfsTraining, FlipAveragingMakesTheEstimatorMirrorEquivariant) {
  // Averaging over the four flips makes the prediction for a mirrored view the mirror of the
  // prediction (up to float rounding); a random network alone is not equivariant.
  const std::string m = TempPath("flip") + ".pt";
  torch::manual_seed(7);
  SfsNet net(SfsNetOptions{});
  SaveSfsNet(net, m);
  auto est = SfsEstimator::Load(m, 1);
  const SfsView v = SphereView(32, 0.3);  // its image is not mirror-symmetric (the a term)
  EXPECT_GT(MirrorDefect(est.get(), v), 1e-3);
  est->SetFlipAveraging(true);
  EXPECT_LT(MirrorDefect(est.get(), v), 1e-4);
  const SfsPrediction p = est->Run(v, 0);
  for (int y = 0; y < 32; ++y)
    for (int x = 0; x < 32; ++x) {
      const double len = std::sqrt(std::pow(p.normals.at(x, y, 0), 2) + std::pow(p.normals.at(x, y, 1), 2) +
                                   std::pow(p.normals.at(x, y, 2), 2));
      if (v.mask.at(x, y) > 0.5f) EXPECT_NEAR(len, 1.0, 1e-4);
      else EXPECT_EQ(len, 0.0);
    }
  EXPECT_EQ(p.rm.width, est->rm_size());
  fs::remove(m);
  fs::remove(m + ".json");
}

TEST(SfsTraining, BadInputsThrow) {
  SfsTrainOptions o;
  o.steps = 1;
  auto quiet = [](const std::string&) {};
  EXPECT_THROW(TrainSfsNet({}, {}, o, TempPath("x"), quiet), std::runtime_error);
  SfsView odd = SphereView(32, 0.2);
  odd.rm = Image();  // no ground-truth RM
  EXPECT_THROW(TrainSfsNet({odd}, {}, o, TempPath("x"), quiet), std::invalid_argument);
  o.batch = 0;
  EXPECT_THROW(TrainSfsNet({SphereView(32, 0.2)}, {}, o, TempPath("x"), quiet), std::runtime_error);
  // Inference: sizes not divisible by 8, mismatched mask.
  const std::string m = TempPath("bad") + ".pt";
  torch::manual_seed(3);
  SfsNet net(SfsNetOptions{});
  SaveSfsNet(net, m);
  auto est = SfsEstimator::Load(m, 1);
  SfsView v = SphereView(30, 0.2);
  EXPECT_THROW(est->Run(v, 1), std::invalid_argument);
  v = SphereView(32, 0.2);
  v.mask = Image(16, 16, 1);
  EXPECT_THROW(est->Run(v, 1), std::invalid_argument);
  v = SphereView(32, 0.2);
  v.mask = Image(32, 32, 1);
  EXPECT_THROW(est->Run(v, 1), std::invalid_argument);  // empty mask
  fs::remove(m);
  fs::remove(m + ".json");
}

}  // namespace
}  // namespace reflpose
