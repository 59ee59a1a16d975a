#include "reflpose/nn/feature_net.h"

#include <gtest/gtest.h>

#include <cmath>
#include <filesystem>

#include "reflpose/core/gbr.h"
#include "reflpose/nn/feature_extractor.h"
#include "reflpose/nn/contrastive.h"
#include "reflpose/nn/feature_training.h"

namespace reflpose {
namespace {

TEST(FeatureNet, OutputShapeAndUnitNorm) {
  torch::manual_seed(0);
  FeatureNet net(FeatureNetOptions{});
  net->eval();
  torch::NoGradGuard ng;
  const torch::Tensor y = net->forward(torch::randn({2, 3, 64, 48}));
  ASSERT_EQ(y.sizes(), (std::vector<int64_t>{2, 36, 64, 48}));
  EXPECT_NEAR(y.norm(2, 1).min().item<float>(), 1.0f, 1e-4f);
  EXPECT_NEAR(y.norm(2, 1).max().item<float>(), 1.0f, 1e-4f);
}

TEST(FeatureNet, DeterministicUnderSeedAndSaveLoadRoundTrip) {
  torch::manual_seed(7);
  FeatureNet a(FeatureNetOptions{});
  torch::manual_seed(7);
  FeatureNet b(FeatureNetOptions{});
  a->eval();
  b->eval();
  torch::NoGradGuard ng;
  const torch::Tensor x = torch::randn({1, 3, 32, 32});
  EXPECT_TRUE(torch::allclose(a->forward(x), b->forward(x)));
  const std::string path = (std::filesystem::temp_directory_path() / "reflpose_fnet_test.pt").string();
  SaveFeatureNet(a, path);
  FeatureNet c = LoadFeatureNet(path);
  EXPECT_TRUE(torch::allclose(a->forward(x), c->forward(x), 1e-5, 1e-6));
  std::filesystem::remove(path);
  std::filesystem::remove(path + ".json");
}

TEST(FeatureExtractor, ScaleAveragingKeepsShapeAndUnitNorm) {
  const std::string path = (std::filesystem::temp_directory_path() / "reflpose_extractor_scales.pt").string();
  torch::manual_seed(3);
  FeatureNetOptions o;
  o.in_channels = 10;
  FeatureNet net(o);
  SaveFeatureNet(net, path);
  auto ex = FeatureExtractor::Load(path, 1);
  EXPECT_EQ(ex->input_channels(), 10);
  Image in(64, 64, 10), mask(64, 64, 1);
  for (int y = 8; y < 56; ++y)
    for (int x = 8; x < 56; ++x) {
      mask.at(x, y) = 1.0f;
      for (int c = 0; c < 10; ++c) in.at(x, y, c) = std::sin(0.1 * x * (c + 1)) * std::cos(0.07 * y);
    }
  FeatureMatrix px;
  const FeatureMatrix f1 = ex->Extract(in, mask, &px);
  ex->SetScales({0.75, 1.0, 1.25});
  const FeatureMatrix f3 = ex->Extract(in, mask, &px);
  ASSERT_EQ(f1.rows(), 48 * 48);
  ASSERT_EQ(f3.rows(), f1.rows());
  ASSERT_EQ(f3.cols(), 36);
  for (int r = 0; r < f3.rows(); r += 97) EXPECT_NEAR(f3.row(r).norm(), 1.0, 1e-4);
  EXPECT_GT((f3 - f1).norm(), 1e-3);  // the extra scales change the features
  EXPECT_THROW(ex->SetScales({0.1}), std::runtime_error);
  EXPECT_THROW(ex->Extract(Image(64, 64, 3), mask, &px), std::runtime_error);  // too few channels
  std::filesystem::remove(path);
  std::filesystem::remove(path + ".json");
}

TEST(FeatureExtractor, CanonicalGbrModelGivesTheSameFeaturesForEveryGbrOfItsInput) {
  const std::string path = (std::filesystem::temp_directory_path() / "reflpose_extractor_canon.pt").string();
  torch::manual_seed(5);
  FeatureNetOptions o;
  o.canonical_gbr_input = true;
  FeatureNet net(o);
  // BatchNorm running statistics from random inputs, so that the untrained net's output
  // depends on its input (with the initial statistics it is nearly constant).
  auto calibrate = [](FeatureNet& f) {
    torch::NoGradGuard ng;
    f->train();
    torch::manual_seed(6);
    for (int i = 0; i < 40; ++i) f->forward(torch::randn({2, 3, 64, 64}));
    f->eval();
  };
  calibrate(net);
  SaveFeatureNet(net, path);
  FeatureNet back = LoadFeatureNet(path);
  EXPECT_TRUE(back->options().canonical_gbr_input);  // the sidecar keeps it
  auto ex = FeatureExtractor::Load(path, 1);
  Image n(64, 64, 3), mask(64, 64, 1);
  for (int y = 0; y < 64; ++y)
    for (int x = 0; x < 64; ++x) {
      const double u = (x + 0.5 - 32) / 28, v = (y + 0.5 - 32) / 28;
      if (u * u + v * v >= 0.9) continue;
      const double z = std::sqrt(1.0 - u * u - v * v);
      const double len = std::sqrt(u * u + v * v + z * z);
      mask.at(x, y) = 1.0f;
      n.at(x, y, 0) = static_cast<float>(u / len);
      n.at(x, y, 1) = static_cast<float>(v / len);
      n.at(x, y, 2) = static_cast<float>(-z / len);
    }
  FeatureMatrix px;
  const FeatureMatrix f = ex->Extract(n, mask, &px);
  Gbr g;
  g.mu = 0.4;
  g.nu = -0.3;
  g.lambda = 1.6;
  const Image d = DistortNormalMap(n, mask, g);
  const FeatureMatrix fd = ex->Extract(d, mask, &px);
  EXPECT_LT((f - fd).cwiseAbs().maxCoeff(), 1e-3);
  // The same weights without the canonical step see the distortion.
  FeatureNetOptions plain;
  torch::manual_seed(5);
  FeatureNet net2(plain);
  calibrate(net2);
  SaveFeatureNet(net2, path);
  auto ex2 = FeatureExtractor::Load(path, 1);
  EXPECT_GT((ex2->Extract(n, mask, &px) - ex2->Extract(d, mask, &px)).cwiseAbs().maxCoeff(), 1e-2);
  // A normal map whose normals all face away is refused with a one-line error.
  Image away = n;
  for (size_t i = 2; i < away.data.size(); i += 3) away.data[i] = -away.data[i];
  EXPECT_THROW(ex->Extract(away, mask, &px), std::runtime_error);
  std::filesystem::remove(path);
  std::filesystem::remove(path + ".json");
}

TEST(FeatureTraining, LocalNegativeLossRewardsAPeakAtTheTruePosition) {
  // Three queries at distinct pixel centres of a 4-channel 16 x 16 map; radius 2 has 12 offsets.
  const torch::Tensor uv = torch::tensor({3.5f, 4.5f, 10.5f, 7.5f, 6.5f, 12.5f}).view({3, 2});
  const torch::Tensor q = torch::eye(4).narrow(0, 0, 3);  // unit queries, one channel each
  // A constant map: every candidate scores the same, loss = log(13).
  const torch::Tensor flat = torch::full({4, 16, 16}, 0.5f);
  EXPECT_NEAR(LocalNegativeLoss(q, flat, uv, 2, 0.1).item<double>(), std::log(13.0), 1e-5);
  // Each query's feature only at its own true pixel: logits 10 against 0, loss log(1 + 12 e^-10).
  torch::Tensor peak = torch::zeros({4, 16, 16});
  peak.index_put_({0, 4, 3}, 1.0f);
  peak.index_put_({1, 7, 10}, 1.0f);
  peak.index_put_({2, 12, 6}, 1.0f);
  EXPECT_NEAR(LocalNegativeLoss(q, peak, uv, 2, 0.1).item<double>(), std::log1p(12.0 * std::exp(-10.0)), 1e-5);
  // The same peaks one pixel to the right of the truth: a neighbour wins, the loss is large.
  torch::Tensor off = torch::zeros({4, 16, 16});
  off.index_put_({0, 4, 4}, 1.0f);
  off.index_put_({1, 7, 11}, 1.0f);
  off.index_put_({2, 12, 7}, 1.0f);
  EXPECT_GT(LocalNegativeLoss(q, off, uv, 2, 0.1).item<double>(), 9.0);
}

TEST(FeatureTraining, NormalHardNegativesAreTheLookAlikePixelsAwayFromTheTruth) {
  // A 16 x 16 view: normal a on the left half (x < 8), b on the right half, no object in row 0.
  torch::Tensor in = torch::zeros({3, 16, 16});
  const float s = 0.6f, c = -0.8f;
  in.index_put_({0, torch::indexing::Slice(1), torch::indexing::Slice(0, 8)}, s);
  in.index_put_({2, torch::indexing::Slice(1), torch::indexing::Slice(0, 8)}, c);
  in.index_put_({1, torch::indexing::Slice(1), torch::indexing::Slice(8)}, s);
  in.index_put_({2, torch::indexing::Slice(1), torch::indexing::Slice(8)}, c);
  // Features: e0 on the left, e1 on the right (row 0 too, but it holds no object).
  torch::Tensor f = torch::zeros({2, 16, 16});
  f.index_put_({0, torch::indexing::Slice(), torch::indexing::Slice(0, 8)}, 1.0f);
  f.index_put_({1, torch::indexing::Slice(), torch::indexing::Slice(8)}, 1.0f);
  // One query whose own input normal is a, true position on the right half.
  const torch::Tensor nq = torch::tensor({s, 0.0f, c}).view({1, 3});
  const torch::Tensor uv = torch::tensor({12.5f, 8.5f}).view({1, 2});
  const int k = 8;
  // The query matches the truth's feature: the k negatives must be left-half pixels (feature e0,
  // logit 0 against 10): log(1 + k e^-10). Right-half negatives would give log(1 + k).
  const torch::Tensor q_right = torch::tensor({0.0f, 1.0f}).view({1, 2});
  EXPECT_NEAR(NormalHardNegativeLoss(q_right, f, nq, in, uv, k, 4.0, 0.1).item<double>(),
              std::log1p(k * std::exp(-10.0)), 1e-5);
  // A query that prefers the look-alike pixels is penalised: log(1 + k e^10).
  const torch::Tensor q_left = torch::tensor({1.0f, 0.0f}).view({1, 2});
  EXPECT_NEAR(NormalHardNegativeLoss(q_left, f, nq, in, uv, k, 4.0, 0.1).item<double>(),
              std::log1p(k * std::exp(10.0)), 1e-3);
  // With the query's normal b, the look-alikes are right-half pixels >= 4 px from the truth.
  const torch::Tensor nb = torch::tensor({0.0f, s, c}).view({1, 3});
  EXPECT_NEAR(NormalHardNegativeLoss(q_right, f, nb, in, uv, k, 4.0, 0.1).item<double>(), std::log1p(k), 1e-5);
  // Gradient reaches the features.
  torch::Tensor qg = q_right.clone().requires_grad_(true);
  NormalHardNegativeLoss(qg, f, nq, in, uv, k, 4.0, 0.1).backward();
  EXPECT_TRUE(qg.grad().defined());
}

// A dome with two bumps (a hill and a dent), as a B x 3 x H x W normal map; (mu, nu, lambda)
// distort its gradient like a GBR: (p, q) -> lambda (p, q) + (mu, nu).
torch::Tensor BumpyDomeNormals(int s, double mu, double nu, double lambda) {
  torch::Tensor n = torch::zeros({1, 3, s, s});
  auto a = n.accessor<float, 4>();
  for (int y = 2; y < s - 2; ++y)
    for (int x = 2; x < s - 2; ++x) {
      const double dx = x - 32.0, dy = y - 32.0;
      double p = -0.02 * dx, q = -0.02 * dy;  // z = -0.01 r^2
      const double e1 = 20.0 * std::exp(-((x - 24.0) * (x - 24.0) + (y - 28.0) * (y - 28.0)) / 200.0);
      p += e1 * -(x - 24.0) / 100.0;
      q += e1 * -(y - 28.0) / 100.0;
      const double e2 = -8.0 * std::exp(-((x - 40.0) * (x - 40.0) + (y - 40.0) * (y - 40.0)) / 50.0);
      p += e2 * -(x - 40.0) / 25.0;
      q += e2 * -(y - 40.0) / 25.0;
      p = lambda * p + mu;
      q = lambda * q + nu;
      const double l = std::sqrt(p * p + q * q + 1.0);
      a[0][0][y][x] = p / l;
      a[0][1][y][x] = q / l;
      a[0][2][y][x] = -1.0 / l;
    }
  return n;
}

TEST(FeatureNet, GeometryChannelsAreInvariantToAGbr) {
  const torch::Tensor g0 = NormalGeometryChannels(BumpyDomeNormals(64, 0.0, 0.0, 1.0));
  const torch::Tensor g1 = NormalGeometryChannels(BumpyDomeNormals(64, 0.4, -0.3, 1.6));
  const torch::Tensor g2 = NormalGeometryChannels(BumpyDomeNormals(64, -0.5, 0.2, 0.6));
  ASSERT_EQ(g0.sizes(), (std::vector<int64_t>{1, kGeometryChannels, 64, 64}));
  // Zero outside the object (the two-pixel frame and one more eroded pixel).
  EXPECT_EQ(g0.narrow(3, 0, 3).abs().max().item<float>(), 0.0f);
  const torch::Tensor in = g0.narrow(2, 8, 48).narrow(3, 8, 48);
  EXPECT_GT(in.abs().max().item<float>(), 0.3f);  // the channels do vary over the object
  EXPECT_LT((g1.narrow(2, 8, 48).narrow(3, 8, 48) - in).abs().max().item<float>(), 2e-3f);
  EXPECT_LT((g2.narrow(2, 8, 48).narrow(3, 8, 48) - in).abs().max().item<float>(), 2e-3f);
  // The dome is elliptic (det H > 0: c0^2 > c1^2 + c2^2) and the dent's centre hyperbolic or
  // concave: the first channel changes sign there.
  EXPECT_LT(g0[0][0][32][32].item<float>() * g0[0][0][40][40].item<float>(), 0.0f);
  // A raw-normal difference of the same views is large: what the channels are invariant to.
  EXPECT_GT((BumpyDomeNormals(64, 0.4, -0.3, 1.6) - BumpyDomeNormals(64, 0.0, 0.0, 1.0)).abs().max().item<float>(), 0.2f);
  EXPECT_THROW(NormalGeometryChannels(torch::zeros({1, 4, 8, 8})), std::invalid_argument);
}

TEST(FeatureNet, GeometryChannelNetSeededFromAPlainNetComputesItsFeatures) {
  torch::manual_seed(11);
  FeatureNet plain(FeatureNetOptions{});
  {  // BatchNorm statistics from inputs, so that the output depends on the input
    torch::NoGradGuard ng;
    plain->train();
    for (int i = 0; i < 20; ++i) plain->forward(torch::randn({2, 3, 64, 64}));
    plain->eval();
  }
  FeatureNetOptions go;
  go.geometry_channels = true;
  FeatureNet widened(go);
  InitFromNarrower(plain, widened);
  widened->eval();
  torch::NoGradGuard ng;
  const torch::Tensor x = BumpyDomeNormals(64, 0.3, 0.1, 1.2);
  EXPECT_TRUE(torch::allclose(plain->forward(x), widened->forward(x), 1e-5, 1e-6));
  // The sidecar keeps the option; the reverse seeding and a bad option are refused.
  const std::string path = (std::filesystem::temp_directory_path() / "reflpose_fnet_geom.pt").string();
  SaveFeatureNet(widened, path);
  FeatureNet back = LoadFeatureNet(path);
  EXPECT_TRUE(back->options().geometry_channels);
  EXPECT_TRUE(torch::allclose(back->forward(x), widened->forward(x), 1e-5, 1e-6));
  std::filesystem::remove(path);
  std::filesystem::remove(path + ".json");
  EXPECT_THROW(InitFromNarrower(widened, plain), std::runtime_error);
  FeatureNetOptions bad = go;
  bad.in_channels = 10;
  EXPECT_THROW(FeatureNet{bad}, std::invalid_argument);
}

TEST(FeatureNet, LoadErrors) {
  EXPECT_THROW(LoadFeatureNet("/nonexistent/model.pt"), std::runtime_error);
  FeatureNetOptions bad;
  bad.widths = {16};
  EXPECT_THROW(FeatureNet{bad}, std::invalid_argument);
}

// A few steps on a tiny synthetic pair: the loss is finite and a checkpoint resumes.
TEST(FeatureTraining, RunsCheckpointsAndResumes) {
  FeatureTrainingPair p;
  const int s = 32;
  p.normal1 = Image(s, s, 3);
  p.mask1 = Image(s, s, 1);
  for (int y = 0; y < s; ++y) {
    for (int x = 0; x < s; ++x) {
      const double a = 2.0 * (x + 0.5) / s - 1, b = 2.0 * (y + 0.5) / s - 1;
      if (a * a + b * b > 0.9) continue;
      p.normal1.at(x, y, 0) = a;
      p.normal1.at(x, y, 1) = b;
      p.normal1.at(x, y, 2) = -std::sqrt(1 - a * a - b * b);
      p.mask1.at(x, y) = 1;
      PixelNormalCorr c;
      c.uv1 = c.uv2 = Vec2(x + 0.5, y + 0.5);
      p.corrs.push_back(c);
    }
  }
  p.normal2 = p.normal1;
  p.mask2 = p.mask1;
  const std::string dir = (std::filesystem::temp_directory_path() / "reflpose_ft_ckpt").string();
  std::filesystem::remove_all(dir);
  FeatureTrainOptions o;
  o.steps = 3;
  o.batch_pairs = 2;
  o.corrs_per_pair = 32;
  o.checkpoint_dir = dir;
  o.checkpoint_every = 1;
  o.log_every = 1;
  o.threads = 1;
  std::vector<std::string> lines;
  const std::string out = dir + "/final.pt";
  auto rep = TrainFeatureNet({p}, {p}, o, out, [&](const std::string& l) { lines.push_back(l); });
  EXPECT_EQ(rep.steps_done, 3);
  EXPECT_TRUE(std::isfinite(rep.last_loss));
  EXPECT_TRUE(std::filesystem::exists(out));
  o.steps = 5;
  lines.clear();
  rep = TrainFeatureNet({p}, {p}, o, out, [&](const std::string& l) { lines.push_back(l); });
  EXPECT_EQ(rep.steps_done, 5);
  ASSERT_FALSE(lines.empty());
  EXPECT_NE(lines.front().find("resumed"), std::string::npos);
  EXPECT_GE(FeaturePrecisionAt3px(out, {p}, false, 1, 1), 0.0);
  // A geometry-channel run seeded from that model starts at the given step.
  const std::string dir2 = dir + "_geom";
  std::filesystem::remove_all(dir2);
  FeatureTrainOptions g = o;
  g.checkpoint_dir = dir2;
  g.geometry_channels = true;
  g.init_model = out;
  g.init_step = 5;
  g.steps = 6;
  lines.clear();
  rep = TrainFeatureNet({p}, {p}, g, dir2 + "/final.pt", [&](const std::string& l) { lines.push_back(l); });
  EXPECT_EQ(rep.steps_done, 6);
  ASSERT_FALSE(lines.empty());
  EXPECT_NE(lines.front().find("initialised from"), std::string::npos);
  EXPECT_TRUE(LoadFeatureNet(dir2 + "/final.pt")->options().geometry_channels);
  g.geometry_channels = false;  // a geometry-channel model cannot seed a plain one
  g.init_model = dir2 + "/final.pt";
  std::filesystem::remove_all(dir2 + "b");
  g.checkpoint_dir = dir2 + "b";
  EXPECT_THROW(TrainFeatureNet({p}, {p}, g, dir2 + "b/final.pt", [](const std::string&) {}), std::runtime_error);
  std::filesystem::remove_all(dir);
  std::filesystem::remove_all(dir2);
  std::filesystem::remove_all(dir2 + "b");
}


TEST(FeatureTraining, InfoNceExclusionDropsOnlyNearbyNegatives) {
  // Four correspondences with identical features (every logit equal): the plain loss is log(4).
  const torch::Tensor f = torch::ones({4, 3}) / std::sqrt(3.0f);
  // Rows 0 and 1 are 1 px apart in view 1 only, rows 2 and 3 are 1 px apart in view 2 only;
  // the two groups are 20 px apart in both views.
  const torch::Tensor uv1 = torch::tensor({5.5f, 5.5f, 6.5f, 5.5f, 30.5f, 5.5f, 50.5f, 5.5f}).view({4, 2});
  const torch::Tensor uv2 = torch::tensor({5.5f, 9.5f, 25.5f, 9.5f, 40.5f, 9.5f, 41.5f, 9.5f}).view({4, 2});
  EXPECT_NEAR(InfoNceLoss(f, f, uv1, uv2, 0.1, 0.0).item<double>(), std::log(4.0), 1e-5);
  // Exclusion 2 px: every row loses exactly one negative (its close neighbour, in either view).
  EXPECT_NEAR(InfoNceLoss(f, f, uv1, uv2, 0.1, 2.0).item<double>(), std::log(3.0), 1e-5);
  // Exclusion beyond every distance: only the positive is left, loss 0.
  EXPECT_NEAR(InfoNceLoss(f, f, uv1, uv2, 0.1, 1000.0).item<double>(), 0.0, 1e-5);
}

}  // namespace
}  // namespace reflpose
