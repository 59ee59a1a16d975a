#include "reflpose/pipeline/matcher.h"

#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <fstream>

#include "reflpose/core/rotation.h"
#include "reflpose/io/image_io.h"
#include "reflpose/pipeline/estimate.h"
#include "reflpose/pipeline/match_bench.h"
#include "reflpose/nn/feature_net.h"
#include "reflpose/shape/silhouette.h"
#include "reflpose/solver/scores.h"
#include <nlohmann/json.hpp>
#ifdef REFLPOSE_HAVE_RENDER
#include "reflpose/render/pair_io.h"
#include "reflpose/render/renderer.h"
#include "reflpose/render/scene_spec.h"
#endif

namespace reflpose {
namespace {

ViewInput Sphere(int w, int h, double cx, double cy, double r) {
  ViewInput v;
  v.image = Image(w, h, 3);
  v.mask = Image(w, h, 1);
  v.normals = Image(w, h, 3);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      const double a = (x + 0.5 - cx) / r, b = (y + 0.5 - cy) / r;
      if (a * a + b * b > 0.95) continue;
      const double z = -std::sqrt(1 - a * a - b * b);
      v.mask.at(x, y) = 1;
      v.normals.at(x, y, 0) = a;
      v.normals.at(x, y, 1) = b;
      v.normals.at(x, y, 2) = z;
      for (int c = 0; c < 3; ++c) v.image.at(x, y, c) = 0.5 + 0.3 * a - 0.2 * z;
    }
  }
  return v;
}

// A sphere with two off-centre bumps (no rotational symmetry), depth d(a, b) and normals
// Norm(dd/da, dd/db, -1) in the camera frame.
ViewInput Blob(int w, int h, double cx, double cy, double r) {
  auto depth = [](double a, double b) {
    return -std::sqrt(std::max(0.0, 1 - a * a - b * b)) - 0.35 * std::exp(-((a - 0.35) * (a - 0.35) + (b + 0.25) * (b + 0.25)) / 0.04) -
           0.25 * std::exp(-((a + 0.3) * (a + 0.3) + (b - 0.4) * (b - 0.4)) / 0.06);
  };
  ViewInput v = Sphere(w, h, cx, cy, r);
  for (int y = 0; y < h; ++y) {
    for (int x = 0; x < w; ++x) {
      if (!(v.mask.at(x, y) > 0.5f)) continue;
      const double a = (x + 0.5 - cx) / r, b = (y + 0.5 - cy) / r, e = 1e-4;
      const Vec3 n = Vec3((depth(a + e, b) - depth(a - e, b)) / (2 * e), (depth(a, b + e) - depth(a, b - e)) / (2 * e), -1.0).normalized();
      for (int c = 0; c < 3; ++c) v.normals.at(x, y, c) = static_cast<float>(n(c));
    }
  }
  return v;
}

class Matcher : public ::testing::Test {
 protected:
  void SetUp() override {
    // One file per test and process: ctest runs the tests of this fixture in parallel.
    const std::string name = ::testing::UnitTest::GetInstance()->current_test_info()->name();
    model_ = (std::filesystem::temp_directory_path() /
              ("reflpose_matcher_test_" + name + "_" + std::to_string(::getpid()) + ".pt")).string();
    torch::manual_seed(1);
    FeatureNet net(FeatureNetOptions{});
    SaveFeatureNet(net, model_);
  }
  void TearDown() override {
    std::filesystem::remove(model_);
    std::filesystem::remove(model_ + ".json");
  }
  std::string model_;
};

TEST_F(Matcher, CropMapsBackToInputPixels) {
  const ViewInput v = Sphere(300, 200, 170.0, 90.0, 60.0);
  Crop c;
  const ViewInput cv = CropView(v, 128, 0.05, &c);
  EXPECT_NEAR(c.side, 2 * 60 * std::sqrt(0.95) * 1.1, 3.0);
  // The crop centre lands on the sphere centre, and normals are preserved.
  const Vec2 centre = c.ToInput(Vec2(64, 64));
  EXPECT_NEAR(centre.x(), 170.0, 1.0);
  EXPECT_NEAR(centre.y(), 90.0, 1.0);
  EXPECT_NEAR(cv.normals.at(64, 64, 2), -1.0, 1e-3);
}

TEST_F(Matcher, RunsEndToEndOnIdenticalViews) {
  const ViewInput v = Sphere(160, 160, 80, 80, 60);
  MatchPipelineOptions o;
  o.normal_model = model_;
  o.threads = 1;
  o.rm_matcher = "none";
  const MatchResult r = MatchViews(v, v, o);
  EXPECT_EQ(r.rm1.size(), 128);
  EXPECT_TRUE(r.corrs.reflection.empty());
  EXPECT_FALSE(r.note.empty());
  // Identical inputs: every match that survives is at the same place in both views.
  for (const auto& c : r.corrs.pixel_normal) EXPECT_LT((c.uv1 - c.uv2).norm(), 6.0);
}

TEST_F(Matcher, RowsCarryTheIntegratedDepth) {
  // The same bumpy sphere shifted by (10, -2) px: the correct rows' depths agree up to one
  // offset (each view integrated on its own), in input pixels.
  const ViewInput v1 = Blob(160, 160, 80, 80, 60), v2 = Blob(170, 160, 90, 78, 60);
  MatchPipelineOptions o;
  o.normal_model = std::string(REFLPOSE_SOURCE_DIR) + "/models/feature_normal_gbr/model.pt";
  o.threads = 1;
  o.rm_matcher = "none";
  const MatchResult r = MatchViews(v1, v2, o);
  ASSERT_GT(r.corrs.pixel_normal.size(), 20u);
  std::vector<double> off;
  double lo = 1e9, hi = -1e9;
  for (const auto& c : r.corrs.pixel_normal) {
    ASSERT_TRUE(c.HasDepth());
    off.push_back(c.d1 - c.d2);
    lo = std::min(lo, c.d1);
    hi = std::max(hi, c.d1);
  }
  EXPECT_GT(hi - lo, 10.0);  // a sphere of radius 60 px
  std::vector<double> sorted = off;
  std::sort(sorted.begin(), sorted.end());
  const double med = sorted[sorted.size() / 2];
  int close = 0, right = 0;
  for (size_t i = 0; i < off.size(); ++i) {
    const PixelNormalCorr& c = r.corrs.pixel_normal[i];
    if ((c.uv2 - c.uv1 - Vec2(10, -2)).norm() > 2.0) continue;  // a wrong match
    ++right;
    close += std::abs(off[i] - med) < 2.0;
  }
  ASSERT_GT(right, 10);
  EXPECT_GT(close, 0.9 * right);
  o.integrate_depth = false;
  for (const auto& c : MatchViews(v1, v2, o).corrs.pixel_normal) EXPECT_FALSE(c.HasDepth());
}

TEST_F(Matcher, GuidedRowsPassTheStepOneGate) {
  // Two views of a bumpy sphere, the second shifted (the committed normal-feature model): after guided re-matching every row is a hard
  // inlier (ScoreStep1's test) of the step-1 model that gated it, and step 1 was re-run on
  // the guided rows.
  const ViewInput v1 = Blob(160, 160, 80, 80, 60), v2 = Blob(170, 160, 90, 78, 60);
  MatchPipelineOptions o;
  o.normal_model = std::string(REFLPOSE_SOURCE_DIR) + "/models/feature_normal_gbr/model.pt";  // trained: a random net finds no match
  o.threads = 1;
  o.rm_matcher = "none";
  o.guided = true;
  const MatchResult r = MatchViews(v1, v2, o);
  ASSERT_TRUE(r.guided) << r.note;
  EXPECT_NE(r.note.find("guided re-matching"), std::string::npos);
  ASSERT_FALSE(r.corrs.pixel_normal.empty());
  EXPECT_TRUE(r.step1.ok);
  EXPECT_EQ(r.step1.inliers.size(), r.corrs.pixel_normal.size());
  const Mat3 G12 = r.guided_gate.G21.inverse();
  const double tn = DegToRad(o.align_solver.step1.normal_threshold_deg);
  for (const auto& c : r.corrs.pixel_normal) {
    PixelNormalCorr u = c;
    u.n1.normalize();
    u.n2.normalize();
    const PixelNormalError e = EvaluatePixelNormal(u, r.guided_gate, G12);
    EXPECT_TRUE(e.facing);
    EXPECT_LT(e.pixel_px, o.align_solver.step1.pixel_threshold_px + 1e-3);
    EXPECT_LT(e.q12_rad, tn + 1e-4);
    EXPECT_LT(e.q21_rad, tn + 1e-4);
  }
  // Off: the first rows are kept and no step 1 is run without the align matcher.
  o.guided = false;
  const MatchResult plain = MatchViews(v1, v2, o);
  EXPECT_FALSE(plain.guided);
  EXPECT_FALSE(plain.step1.ok);
  EXPECT_EQ(static_cast<int>(plain.corrs.pixel_normal.size()), r.unguided_rows);
}

// A pair directory of `reflpose dataset`'s layout: two views of the bumpy sphere, the second
// shifted by (dx, dy) px (R21 = I). corr12.exr holds the shifted pixel centres on the right
// half and, to give the bench wrong matches to count, centres 10 px further right on the left half.
void WriteShiftedPair(const std::filesystem::path& d, int dx, int dy) {
  std::filesystem::create_directories(d);
  const ViewInput v1 = Blob(160, 160, 80, 80, 60), v2 = Blob(160, 160, 80 + dx, 80 + dy, 60);
  Image corr(160, 160, 3);
  for (int y = 0; y < 160; ++y)
    for (int x = 0; x < 160; ++x) {
      if (!(v1.mask.at(x, y) > 0.5f)) continue;
      corr.at(x, y, 0) = static_cast<float>(x + 0.5 + dx + (x < 80 ? 10 : 0));
      corr.at(x, y, 1) = static_cast<float>(y + 0.5 + dy);
      corr.at(x, y, 2) = 1.0f;
    }
  WriteExr((d / "view1.exr").string(), v1.image);
  WriteExr((d / "view2.exr").string(), v2.image);
  WriteMask((d / "mask1.png").string(), v1.mask);
  WriteMask((d / "mask2.png").string(), v2.mask);
  WriteExr((d / "normal1.exr").string(), v1.normals);
  WriteExr((d / "normal2.exr").string(), v2.normals);
  WriteExr((d / "corr12.exr").string(), corr);
  std::ofstream((d / "gt.json").string()) << R"({"R21": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]})";
}

TEST(MatchBench, PairMaterialComesFromSceneJsonElseFromGtJsonsMetallic) {
  const std::filesystem::path d = std::filesystem::temp_directory_path() /
                                  ("reflpose_material_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(d);
  EXPECT_EQ(ReadPairMaterial(d), "");  // neither file
  std::ofstream((d / "gt.json").string()) << R"({"R21": [[1, 0, 0], [0, 1, 0], [0, 0, 1]], "material": {"metallic": 1.0}})";
  EXPECT_EQ(ReadPairMaterial(d), "conductor");
  std::ofstream((d / "gt.json").string()) << R"({"material": {"name": "paint", "metallic": 0.0}})";
  EXPECT_EQ(ReadPairMaterial(d), "dielectric");
  std::ofstream((d / "scene.json").string()) << R"({"material": {"type": "neural", "file": "x"}})";
  EXPECT_EQ(ReadPairMaterial(d), "neural");  // scene.json first
  std::ofstream((d / "scene.json").string()) << "{ not json";
  EXPECT_EQ(ReadPairMaterial(d), "dielectric");  // malformed scene.json: gt.json decides
  std::ofstream((d / "gt.json").string()) << R"({"material": {"metallic": "yes"}})";
  EXPECT_EQ(ReadPairMaterial(d), "");
  std::filesystem::remove_all(d);
}

// The committed feature model on one thread, the sweep alone, no GBR and no noise.
MatchBenchOptions PlainBenchOptions() {
  MatchBenchOptions o;
  o.matcher.normal_model = std::string(REFLPOSE_SOURCE_DIR) + "/models/feature_normal_gbr/model.pt";
  o.matcher.threads = 1;
  o.matcher.rm_align.refine = false;
  o.distort = false;
  o.noise_deg = 0.0;
  return o;
}

TEST(MatchBench, StepOneInliersAreASubsetOfTheMatchesAndCountedAgainstTheTruth) {
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("reflpose_match_bench_test_" + std::to_string(::getpid()));
  WriteShiftedPair(dir / "000000", 6, -3);
  MatchBenchOptions o = PlainBenchOptions();
  const std::vector<MatchBenchPair> res = RunMatchBench(dir.string(), o);
  ASSERT_EQ(res.size(), 1u);
  const MatchBenchPair& p = res[0];
  ASSERT_GT(p.matches, 50);
  EXPECT_GT(p.precision, 0.2);  // about the right half of the matches agree with corr12
  EXPECT_LT(p.precision, 0.8);
  ASSERT_GE(p.verified, 4);     // step 1 ran (align matcher) and found a model
  EXPECT_LE(p.verified, p.matches);
  EXPECT_LE(p.verified_correct, p.verified);
  EXPECT_LE(p.verified_correct, p.correct);
  EXPECT_LT(p.verified_correct, p.verified);  // counted against the truth, not copied
  EXPECT_GE(static_cast<double>(p.verified_correct) / p.verified, p.precision - 0.05);
  // The top_k most distinctive matches are a subset too, counted the same way.
  EXPECT_EQ(p.top, std::min(p.matches, o.top_k));
  EXPECT_GE(p.top_correct, 0);
  EXPECT_LE(p.top_correct, std::min(p.top, p.correct));
  EXPECT_EQ(p.top_verified, std::min(p.verified, o.top_k));
  EXPECT_LE(p.top_verified_correct, std::min(p.top_verified, p.verified_correct));
  MatchBenchOptions few = o;
  few.top_k = 10;
  const MatchBenchPair q = RunMatchBench(dir.string(), few)[0];
  EXPECT_EQ(q.top, 10);
  EXPECT_EQ(q.top_verified, 10);
  EXPECT_EQ(q.correct, p.correct);  // top_k changes nothing else
  EXPECT_EQ(q.top_similar, 10);
  EXPECT_LE(q.top_similar_correct, 10);
  EXPECT_EQ(p.top_similar, p.top);
  EXPECT_LE(p.top_similar_correct, p.correct);
  // Without the align matcher step 1 does not run: no verified count.
  o.matcher.rm_matcher = "none";
  EXPECT_EQ(RunMatchBench(dir.string(), o)[0].verified, -1);
  std::filesystem::remove_all(dir);
}

TEST(MatchBench, ViewVariantsMapTheRotationAndMirrorTheViews) {
  // n1 = R21 n2 for every surface normal; mirrored (n -> F n) it holds with F R21 F, swapped
  // (n2 = R12 n1) with R21^T; the map is its own inverse and gives a rotation.
  const Mat3 R21 = EulerZXZToRotation<double>(0.4, 0.7, -0.3);
  const Mat3 F = Vec3(-1.0, 1.0, 1.0).asDiagonal();
  const Vec3 n2 = Vec3(0.3, -0.2, -0.9).normalized(), n1 = R21 * n2;
  EXPECT_LT((ViewVariantRotation(R21, false, true) * (F * n2) - F * n1).norm(), 1e-12);
  EXPECT_LT((ViewVariantRotation(R21, true, false) * n1 - n2).norm(), 1e-12);
  EXPECT_LT((ViewVariantRotation(R21, true, true) * (F * n1) - F * n2).norm(), 1e-12);
  for (const bool swap : {false, true})
    for (const bool mirror : {false, true}) {
      const Mat3 v = ViewVariantRotation(R21, swap, mirror);
      EXPECT_NEAR(v.determinant(), 1.0, 1e-12);
      EXPECT_LT((ViewVariantRotation(v, swap, mirror) - R21).norm(), 1e-12);
    }
  // A mirrored view: pixel x -> width - 1 - x in every map, n_x negated.
  ViewInput v = Blob(40, 30, 15, 14, 10), m = v;
  MirrorView(&m);
  for (int y = 0; y < 30; ++y)
    for (int x = 0; x < 40; ++x) {
      EXPECT_EQ(m.mask.at(39 - x, y), v.mask.at(x, y));
      EXPECT_EQ(m.image.at(39 - x, y, 1), v.image.at(x, y, 1));
      EXPECT_EQ(m.normals.at(39 - x, y, 0), -v.normals.at(x, y, 0));
      EXPECT_EQ(m.normals.at(39 - x, y, 2), v.normals.at(x, y, 2));
    }
  // In the bench: a variant still matches and solves, and its pixel precision is not measured.
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("reflpose_match_bench_variant_test_" + std::to_string(::getpid()));
  WriteShiftedPair(dir / "000000", 6, -3);
  MatchBenchOptions o = PlainBenchOptions();
  o.swap_views = o.mirror_views = true;
  const MatchBenchPair p = RunMatchBench(dir.string(), o)[0];
  EXPECT_GT(p.matches, 50);
  EXPECT_EQ(p.correct, -1);
  o.diagnose = true;
  EXPECT_THROW(RunMatchBench(dir.string(), o), std::invalid_argument);
  std::filesystem::remove_all(dir);
}

TEST(MatchBench, UndistortedNoiselessNormalsGoInAsRead) {
  // Without GBR and noise the bench must give the matcher the normals exactly as the files hold
  // them, as `reflpose match` does (it used to renormalise them: the two paths then differed in
  // the last bits and could end in different optima). Normals 5% longer or shorter than unit in
  // a checkerboard (within the validation's tolerance) make a renormalisation before the crop's
  // bilinear resampling visible: the interpolated directions then differ.
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("reflpose_match_bench_asread_test_" + std::to_string(::getpid()));
  WriteShiftedPair(dir / "000000", 6, -3);
  for (const char* f : {"normal1.exr", "normal2.exr"}) {
    Image n = ReadExr((dir / "000000" / f).string());
    for (int y = 0; y < n.height; ++y)
      for (int x = 0; x < n.width; ++x)
        for (int c = 0; c < 3; ++c) n.at(x, y, c) *= (x + y) % 2 ? 1.05f : 0.95f;
    WriteExr((dir / "000000" / f).string(), n);
  }
  MatchBenchOptions o = PlainBenchOptions();
  const std::vector<MatchBenchPair> res = RunMatchBench(dir.string(), o);
  ASSERT_EQ(res.size(), 1u);
  ViewInput v1, v2;
  v1.image = ReadExr((dir / "000000" / "view1.exr").string());
  v2.image = ReadExr((dir / "000000" / "view2.exr").string());
  v1.mask = ReadMask((dir / "000000" / "mask1.png").string());
  v2.mask = ReadMask((dir / "000000" / "mask2.png").string());
  v1.normals = ReadExr((dir / "000000" / "normal1.exr").string());
  v2.normals = ReadExr((dir / "000000" / "normal2.exr").string());
  std::filesystem::remove_all(dir);
  MatchPipelineOptions m = o.matcher;
  m.align_solver = o.solver;
  const MatchResult r = MatchViews(v1, v2, m);
  ASSERT_TRUE(r.step1.ok) << r.note;
  EXPECT_EQ(res[0].matches, static_cast<int>(r.corrs.pixel_normal.size()));
  EXPECT_EQ(res[0].verified, static_cast<int>(std::count(r.step1.inliers.begin(), r.step1.inliers.end(), 1)));
  EXPECT_EQ(res[0].step1_score, r.step1.score);  // bit for bit
}

#ifdef REFLPOSE_HAVE_RENDER
// A bumpy torus seen by two orthographic cameras 20 / 25 / -10 deg (z-x-z) apart, out-of-plane
// so that G21 is not degenerate; a glossy conductor under a procedural sky.
nlohmann::json TorusPairSpec() {
  return {
      {"resolution", 128},
      {"R1", {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}},
      {"euler_zxz_deg", {20, 25, -10}},
      {"shape", {{"primitive", "torus"}, {"size", {1.0, 0.86, 0.75}}, {"minor_radius", 0.43}, {"resolution", 64}, {"seed", 7},
                 {"rotation", {{0.4964524, 0.6767553, 0.5436335}, {-0.8666600, 0.3508119, 0.3547272}, {0.0493504, -0.6472506, 0.7606782}}},
                 {"bumps", {{"count", 5}, {"amplitude", 0.08}, {"width", 0.16}}}}},
      {"environment", {{"procedural", "sky"}, {"seed", 3}, {"width", 128}}},
      {"material", {{"type", "conductor"}, {"color", {0.9, 0.7, 0.5}}, {"roughness", 0.2}}},
      {"options", {{"supersampling", 1}, {"rm_resolution", 32}, {"rm_brdf_samples", 8}, {"rm_env_samples", 8}}}};
}

TEST(MatchBench, DiagnosisFitsStepOneOnOracleRowsFromTheTruth) {
  // A rendered pair (a bumpy torus, out-of-plane rotation so that G21 is not degenerate), random
  // GBRs on both views and no noise: step 1 on the dense ground-truth rows must recover the true
  // G21 closely (it reads the distorted normals at the true positions), and the oracle rows are
  // counted from the truth (the matches here are few and mostly wrong: a synthetic scene).
  const std::filesystem::path dir = std::filesystem::temp_directory_path() /
                                    ("reflpose_match_bench_diag_test_" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir / "000000");
  const nlohmann::json spec = TorusPairSpec();
  const Scene scene = SceneFromSpec(spec, SpecContext{});
  WritePairDirectory((dir / "000000").string(), scene, RenderPair(scene));
  MatchBenchOptions o;
  o.matcher.normal_model = std::string(REFLPOSE_SOURCE_DIR) + "/models/feature_normal_gbr/model.pt";
  o.matcher.threads = 1;
  o.matcher.rm_align.refine = false;
  o.noise_deg = 0.0;
  o.diagnose = true;
  const std::vector<MatchBenchPair> res = RunMatchBench(dir.string(), o);
  std::filesystem::remove_all(dir);
  ASSERT_EQ(res.size(), 1u);
  const MatchAlignDiagnostics& d = res[0].diag;
  ASSERT_TRUE(d.valid) << res[0].matches << " matches: " << res[0].match_note;
  EXPECT_GE(d.step1_g21_rel_error, 0.0);
  EXPECT_EQ(d.oracle_rows[0], d.oracle_rows[3]);     // the correct matches, read two ways
  EXPECT_LE(d.oracle_rows[0], res[0].correct);
  EXPECT_LE(d.oracle_rows[1], d.oracle_rows[0]);     // of those, with a normal at the truth
  EXPECT_GT(d.oracle_rows[2], 200);                  // every 3rd co-visible pixel
  ASSERT_GE(d.oracle_g21_rel_error[2], 0.0);
  EXPECT_LT(d.oracle_g21_rel_error[2], 0.02);        // exact normals at exact positions
  EXPECT_LT(d.oracle_angle_error_deg[2], 0.5);
  EXPECT_GT(d.step1_g21_rel_error, 5.0 * d.oracle_g21_rel_error[2]);  // the wrong matches' model is far worse
  // The same dense rows lifted to 3D by the integrated distorted normals: the point transform
  // gives G21 too (integration error on a self-occluding torus makes it looser than [2]).
  EXPECT_EQ(d.oracle_rows[7], d.oracle_rows[2]);
  ASSERT_GE(d.oracle_g21_rel_error[7], 0.0);
  EXPECT_LT(d.oracle_g21_rel_error[7], 0.1);
  EXPECT_LE(d.closer_raw_fraction, 1.0);
  EXPECT_TRUE(std::isfinite(d.lean_toward_identity));
  std::printf("[diagnose] step 1 G21 rel error %.3f; dense oracle %.4f (%.2f deg); true positions %.4f; correct as read %.4f;"
              " dense with depth %.4f\n",
              d.step1_g21_rel_error, d.oracle_g21_rel_error[2], d.oracle_angle_error_deg[2], d.oracle_g21_rel_error[1],
              d.oracle_g21_rel_error[0], d.oracle_g21_rel_error[7]);
}

TEST(MatcherRendered, SilhouetteWidthsOfARenderedPairAndTheRetry) {
  // A rendered pair (the torus above, no GBR): at the true (phi, theta) the two masks' widths
  // agree (the orthographic constraint the check uses); every align answer reports its mismatch;
  // with a threshold no answer meets, every retry runs and the smallest mismatch is kept; with a
  // threshold every answer meets, nothing is retried.
  const nlohmann::json spec = TorusPairSpec();
  const PairRender pr = RenderPair(SceneFromSpec(spec, SpecContext{}));
  auto view = [](const ViewImages& im) {
    ViewInput v;
    v.image = im.radiance;
    v.normals = im.normal;
    v.mask = Image(im.coverage.width, im.coverage.height, 1);
    for (int y = 0; y < v.mask.height; ++y)
      for (int x = 0; x < v.mask.width; ++x) {
        const bool in = im.coverage.at(x, y) > 0.5f && Vec3(im.normal.at(x, y, 0), im.normal.at(x, y, 1), im.normal.at(x, y, 2)).norm() > 0.5;
        v.mask.at(x, y) = in ? 1.0f : 0.0f;
        if (!in)
          for (int c = 0; c < 3; ++c) v.normals.at(x, y, c) = 0.0f;
      }
    return v;
  };
  const ViewInput v1 = view(pr.view1), v2 = view(pr.view2);
  const EulerZXZ truth = RotationToEulerZXZ(pr.R21, false);
  const double true_mismatch = WidthMismatch(MaskWidths(v1.mask), MaskWidths(v2.mask), truth.phi, truth.theta);
  EXPECT_LT(true_mismatch, 0.01);
  MatchPipelineOptions o;
  o.normal_model = std::string(REFLPOSE_SOURCE_DIR) + "/models/feature_normal_gbr/model.pt";
  o.threads = 1;
  const MatchResult plain = MatchViews(v1, v2, o);
  ASSERT_TRUE(plain.align.ok) << plain.note;
  ASSERT_GE(plain.silhouette_mismatch, 0.0) << plain.note;
  EXPECT_NE(plain.note.find("silhouette width mismatch"), std::string::npos) << plain.note;
  o.silhouette_retry = true;
  o.silhouette_retry_warp_rounds = 0;  // the warped retry below
  o.silhouette_retry_threshold = 10.0;  // every answer passes
  const MatchResult passed = MatchViews(v1, v2, o);
  EXPECT_EQ(passed.silhouette_retries, 0);
  EXPECT_TRUE(passed.align.R21 == plain.align.R21);
  o.silhouette_retry_threshold = 1e-12;  // none does
  const MatchResult retried = MatchViews(v1, v2, o);
  std::printf("[silhouette retry] true mismatch %.4f, first %.4f, kept %.4f (answer %d)\n", true_mismatch,
              plain.silhouette_mismatch, retried.silhouette_mismatch, retried.silhouette_candidate);
  EXPECT_EQ(retried.silhouette_retries, 1 + o.silhouette_retry_seeds);
  EXPECT_NE(retried.note.find("silhouette check"), std::string::npos) << retried.note;
  EXPECT_LE(retried.silhouette_mismatch, plain.silhouette_mismatch);
  ASSERT_EQ(retried.silhouette_answers.size(), static_cast<size_t>(retried.silhouette_retries + 1));
  EXPECT_EQ(retried.silhouette_answers[0].mismatch, plain.silhouette_mismatch);  // the first answer is the plain one
  EXPECT_EQ(retried.silhouette_answers[retried.silhouette_candidate].mismatch, retried.silhouette_mismatch);
  for (const MatchResult::SilhouetteAnswer& a : retried.silhouette_answers) {
    if (a.refined && a.mismatch >= 0.0) {
      EXPECT_GE(a.mismatch, retried.silhouette_mismatch);  // the smallest was kept
    }
  }
  EXPECT_TRUE(passed.silhouette_answers.empty());
  EXPECT_GE(retried.time_match_s, plain.time_match_s);  // the retries' times are counted
  // The answers share the features, the rows and step 1 per seed: the same answers as when each is
  // formed from scratch, warped matching included.
  o.silhouette_retry_warp_rounds = 2;
  const MatchResult cached = MatchViews(v1, v2, o);
  o.silhouette_retry_cache = false;
  const MatchResult fresh = MatchViews(v1, v2, o);
  ASSERT_EQ(cached.silhouette_answers.size(), fresh.silhouette_answers.size());
  EXPECT_EQ(cached.silhouette_retries, 2 + o.silhouette_retry_seeds);
  for (size_t k = 0; k < fresh.silhouette_answers.size(); ++k) {
    EXPECT_EQ(cached.silhouette_answers[k].refined, fresh.silhouette_answers[k].refined) << k;
    EXPECT_TRUE(cached.silhouette_answers[k].R21 == fresh.silhouette_answers[k].R21) << k;
    EXPECT_EQ(cached.silhouette_answers[k].objective, fresh.silhouette_answers[k].objective) << k;
    EXPECT_EQ(cached.silhouette_answers[k].mismatch, fresh.silhouette_answers[k].mismatch) << k;
  }
  EXPECT_EQ(cached.silhouette_candidate, fresh.silhouette_candidate);
  EXPECT_TRUE(cached.step1.model.G21 == fresh.step1.model.G21);
  EXPECT_EQ(cached.corrs.pixel_normal.size(), fresh.corrs.pixel_normal.size());
  EXPECT_EQ(cached.align.corrs.size(), fresh.align.corrs.size());
  EXPECT_LT(cached.time_features_s, fresh.time_features_s);  // formed once, not once per answer
}

TEST(MatcherRendered, EstimateKeepsTheRoundThatScoresBestOnRoundZerosRms) {
  // The rendered torus pair with its own normals given to estimate: every solved round reports
  // its pose's score on round 0's RMs; "best-rm" answers with the round of the largest score,
  // "last" with the last round that solved.
  const PairRender pr = RenderPair(SceneFromSpec(TorusPairSpec(), SpecContext{}));
  Image m1(pr.view1.coverage.width, pr.view1.coverage.height, 1), m2 = m1;
  for (int y = 0; y < m1.height; ++y)
    for (int x = 0; x < m1.width; ++x) {
      m1.at(x, y) = pr.view1.coverage.at(x, y) > 0.5f && std::abs(pr.view1.normal.at(x, y, 2)) > 1e-3f ? 1.0f : 0.0f;
      m2.at(x, y) = pr.view2.coverage.at(x, y) > 0.5f && std::abs(pr.view2.normal.at(x, y, 2)) > 1e-3f ? 1.0f : 0.0f;
    }
  auto masked = [](Image n, const Image& m) {
    for (int y = 0; y < m.height; ++y)
      for (int x = 0; x < m.width; ++x)
        if (!(m.at(x, y) > 0.5f)) for (int c = 0; c < 3; ++c) n.at(x, y, c) = 0.0f;
    return n;
  };
  EstimateOptions o;
  o.matcher = MatchPipelineOptions();
  o.matcher.normal_model = std::string(REFLPOSE_SOURCE_DIR) + "/models/feature_normal_gbr/model.pt";
  o.solver = SolverOptions();
  o.threads = 1;
  o.rounds = 2;
  o.normals1 = masked(pr.view1.normal, m1);
  o.normals2 = masked(pr.view2.normal, m2);
  EXPECT_EQ(o.keep_round, "best-rm");  // the default
  o.keep_round = "last";
  const EstimateResult last = EstimatePose(pr.view1.radiance, m1, pr.view2.radiance, m2, o);
  ASSERT_TRUE(last.ok) << last.message;
  int last_ok = -1, best = -1;
  double best_score = -2.0;
  for (const EstimateRound& rr : last.rounds) {
    if (!rr.ok) continue;
    last_ok = rr.round;
    EXPECT_GT(rr.round0_rm_score, -1.0);
    if (rr.round0_rm_score > best_score) best_score = rr.round0_rm_score, best = rr.round;
  }
  EXPECT_EQ(last.kept_round, last_ok);
  o.keep_round = "best-rm";
  const EstimateResult kept = EstimatePose(pr.view1.radiance, m1, pr.view2.radiance, m2, o);
  ASSERT_TRUE(kept.ok) << kept.message;
  EXPECT_EQ(kept.kept_round, best);
  EXPECT_LT(RotationErrorDeg(kept.R21, last.rounds[best].R21), 1e-9);
  std::printf("[keep round] rounds' errors:");
  for (const EstimateRound& rr : last.rounds) std::printf(" %.2f (score %.4f)", rr.ok ? RotationErrorDeg(rr.R21, pr.R21) : -1.0, rr.round0_rm_score);
  std::printf("; kept round %d\n", kept.kept_round);
  o.keep_round = "first";
  EXPECT_THROW(EstimatePose(pr.view1.radiance, m1, pr.view2.radiance, m2, o), std::invalid_argument);
  // The RM search as a candidate: scored like the rounds on round 0's RMs (G1 = G2 = I); the answer
  // is the candidate's pose exactly when it scores higher than the best round's.
  o.keep_round = "best-rm";
  o.rounds = 0;
  o.rm_search_candidate = true;
  const EstimateResult cand = EstimatePose(pr.view1.radiance, m1, pr.view2.radiance, m2, o);
  ASSERT_TRUE(cand.ok) << cand.message;
  ASSERT_TRUE(cand.rm_search.ran);
  ASSERT_TRUE(cand.rm_search.ok) << cand.rm_search.message;
  ASSERT_EQ(cand.rounds.size(), 1u);
  ASSERT_TRUE(cand.rounds[0].ok);
  EXPECT_GE(cand.rm_search.silhouette_mismatch, 0.0);  // the masks' widths were used
  EXPECT_EQ(cand.rm_search.kept, cand.rm_search.round0_rm_score > cand.rounds[0].round0_rm_score);
  if (cand.rm_search.kept) {
    EXPECT_EQ(cand.kept_round, -1);
    EXPECT_LT(RotationErrorDeg(cand.R21, cand.rm_search.R21), 1e-9);
    EXPECT_LT((GbrMatrix(cand.g1) - Mat3::Identity()).norm() + (GbrMatrix(cand.g2) - Mat3::Identity()).norm(), 1e-12);
  } else {
    EXPECT_EQ(cand.kept_round, 0);
    EXPECT_LT(RotationErrorDeg(cand.R21, cand.rounds[0].R21), 1e-9);
  }
  std::printf("[rm search candidate] round 0 %.2f deg (score %.4f), search %.2f deg (score %.4f, mismatch %.4f), kept: %s\n",
              RotationErrorDeg(cand.rounds[0].R21, pr.R21), cand.rounds[0].round0_rm_score, RotationErrorDeg(cand.rm_search.R21, pr.R21),
              cand.rm_search.round0_rm_score, cand.rm_search.silhouette_mismatch, cand.rm_search.kept ? "search" : "round 0");
  o.keep_round = "last";  // the candidate competes on the best-rm score only
  EXPECT_THROW(EstimatePose(pr.view1.radiance, m1, pr.view2.radiance, m2, o), std::invalid_argument);
}
#endif  // REFLPOSE_HAVE_RENDER

// A blob and the same blob shifted by (kShiftX, kShiftY) (R21 = I, no GBR), and matcher options
// with the committed feature model, one thread, the sweep alone.
constexpr double kShiftX = 6.4, kShiftY = -2.7;
struct ShiftedBlobs {
  ViewInput v1 = Blob(160, 160, 80, 80, 60), v2 = Blob(170, 160, 80 + kShiftX, 80 + kShiftY, 60);
  MatchPipelineOptions o;
  ShiftedBlobs() {
    o.normal_model = std::string(REFLPOSE_SOURCE_DIR) + "/models/feature_normal_gbr/model.pt";
    o.threads = 1;
    o.rm_align.refine = false;
  }
};

TEST_F(Matcher, PositionRefinementMovesInliersTowardTheTruth) {
  // The second view shifted by a fraction of a pixel (R21 = I): matches land on crop pixel
  // centres, up to half a pixel off. Moving each inlier to where its normal fits step 1's model
  // (here G21 = I: where n2 = n1) brings the view-2 positions closer to the truth x1 + shift.
  ShiftedBlobs b;
  const double dx = kShiftX, dy = kShiftY;
  const ViewInput &v1 = b.v1, &v2 = b.v2;
  MatchPipelineOptions& o = b.o;
  auto mean_error = [&](const MatchResult& r) {
    double e = 0.0;
    int n = 0;
    for (size_t i = 0; i < r.corrs.pixel_normal.size(); ++i) {
      if (!r.step1.inliers[i]) continue;
      const PixelNormalCorr& c = r.corrs.pixel_normal[i];
      e += (c.uv2 - c.uv1 - Vec2(dx, dy)).norm();
      ++n;
    }
    return n ? e / n : 1e9;
  };
  const MatchResult plain = MatchViews(v1, v2, o);
  ASSERT_TRUE(plain.step1.ok);
  o.position_rounds = 2;
  const MatchResult moved = MatchViews(v1, v2, o);
  ASSERT_TRUE(moved.step1.ok);
  EXPECT_GT(moved.positions_moved, 50);
  EXPECT_GT(moved.position_shift_px, 0.05);
  EXPECT_LE(moved.position_shift_px, 2.0 * std::sqrt(2.0) * o.position_window);  // two rounds within the window
  const double before = mean_error(plain), after = mean_error(moved);
  EXPECT_LT(after, 0.95 * before) << "mean view-2 position error of the inliers " << before << " -> " << after << " px";
  // The moved rows take view 2's depth at their new positions: the inliers' depth offsets
  // d1 - d2 (one constant for this shift, each view integrated on its own) tighten with them.
  auto depth_spread = [](const MatchResult& r) {
    std::vector<double> off;
    for (size_t i = 0; i < r.corrs.pixel_normal.size(); ++i) {
      const PixelNormalCorr& c = r.corrs.pixel_normal[i];
      if (r.step1.inliers[i] && c.HasDepth()) off.push_back(c.d1 - c.d2);
    }
    if (off.size() < 20) return 1e9;
    std::sort(off.begin(), off.end());
    const double med = off[off.size() / 2];
    double s = 0.0;
    for (double v : off) s += std::abs(v - med);
    return s / off.size();
  };
  const double spread_before = depth_spread(plain), spread_after = depth_spread(moved);
  EXPECT_LT(spread_before, 1e8);
  EXPECT_LT(spread_after, 0.95 * spread_before) << "mean |d1 - d2 - median| " << spread_before << " -> " << spread_after << " px";
}

TEST_F(Matcher, DenseStepOneKeepsTheTrueModelAndGivesDenseRows) {
  // The second view shifted (R21 = I, no GBR: the true G21 is the identity). The dense
  // refinement must run, give rows that the refined model carries onto the shift, and keep
  // G21 at least as close to the truth as step 1 on the matches alone.
  ShiftedBlobs b;
  const double dx = kShiftX, dy = kShiftY;
  const ViewInput &v1 = b.v1, &v2 = b.v2;
  MatchPipelineOptions& o = b.o;
  o.dense_step1 = false;
  const MatchResult plain = MatchViews(v1, v2, o);
  ASSERT_TRUE(plain.step1.ok);
  EXPECT_FALSE(plain.dense_applied);
  o.dense_step1 = true;
  const MatchResult dense = MatchViews(v1, v2, o);
  ASSERT_TRUE(dense.step1.ok);
  ASSERT_TRUE(dense.dense_applied);
  EXPECT_GT(dense.dense_stats.rows, 300);
  ASSERT_EQ(dense.dense_rows.size(), static_cast<size_t>(dense.dense_stats.rows));
  double shift_error = 0.0;
  for (const PixelNormalCorr& c : dense.dense_rows) shift_error += (c.uv2 - c.uv1 - Vec2(dx, dy)).norm();
  shift_error /= dense.dense_rows.size();
  const double e_plain = (plain.step1.model.G21 - Mat3::Identity()).norm();
  const double e_dense = (dense.step1.model.G21 - Mat3::Identity()).norm();
  std::printf("[dense step 1] G21 error %.4f -> %.4f, dense rows' mean shift error %.3f px\n", e_plain, e_dense, shift_error);
  EXPECT_LT(shift_error, 1.0);
  EXPECT_LT(e_dense, e_plain + 0.01);
  EXPECT_LT(e_dense, 0.05);
}

TEST_F(Matcher, GivenStepOneModelIsUsedAndASecondCandidateIsScored) {
  // step1_override replaces RANSAC: the first inliers are that model's on the rows.
  ShiftedBlobs b;
  MatchPipelineOptions& o = b.o;
  const MatchResult plain = MatchViews(b.v1, b.v2, o);
  ASSERT_TRUE(plain.step1.ok);
  ASSERT_EQ(plain.first_step1_inliers.size(), plain.corrs.pixel_normal.size());
  Step1Model m = plain.step1.model;
  m.offset += 5.0;  // a wrong model, 5 px off along the pixel constraint: about half the rows stay inliers
  o.step1_override = m;
  const MatchResult given = MatchViews(b.v1, b.v2, o);
  ASSERT_EQ(given.corrs.pixel_normal.size(), plain.corrs.pixel_normal.size());
  Correspondences rows = given.corrs;
  for (PixelNormalCorr& c : rows.pixel_normal) {
    c.n1.normalize();
    c.n2.normalize();
  }
  const Step1Options& so = o.align_solver.step1;
  std::vector<char> expected;
  ScoreStep1(rows, m, so.pixel_threshold_px, DegToRad(so.normal_threshold_deg), &expected, so.depth_threshold_px);
  EXPECT_EQ(given.first_step1_inliers, expected);
  EXPECT_NE(given.first_step1_inliers, plain.first_step1_inliers);
  // second_step1 from that wrong first model: step 1 again on the rows outside its inliers finds
  // a second model and runs the whole alignment from it. R21 = I aligns no RM (no eta decomposes
  // the identity), so neither answer has an objective and the first is kept, said in the note.
  o.second_step1 = true;
  const MatchResult two = MatchViews(b.v1, b.v2, o);
  std::printf("[second step 1] %s\n", two.note.c_str());
  ASSERT_NE(two.note.find("second step-1 candidate"), std::string::npos) << two.note;
  EXPECT_NE(two.note.find("first kept"), std::string::npos) << two.note;
  EXPECT_EQ(two.step1_candidate, 0);
  EXPECT_EQ(two.first_step1_inliers, expected);
  // Without the given model the first candidate takes every row: no rows are left for a second.
  o.step1_override.reset();
  const MatchResult all = MatchViews(b.v1, b.v2, o);
  EXPECT_EQ(all.note.find("second step-1 candidate"), std::string::npos) << all.note;
}

TEST_F(Matcher, WarpedMatchingKeepsViewTwosOwnPixels) {
  // R21 = I, view 2 shifted: step 1's G21 is near the identity, so each round warps view 2's
  // surface by nearly nothing (and refits it into the crop). The rows must still be view 2's
  // own input pixels and normals, the inliers within a pixel of the true shift.
  ShiftedBlobs b;
  const MatchResult plain = MatchViews(b.v1, b.v2, b.o);
  ASSERT_TRUE(plain.step1.ok);
  b.o.warp2_step1_rounds = 2;
  const MatchResult w = MatchViews(b.v1, b.v2, b.o);
  ASSERT_TRUE(w.step1.ok);
  ASSERT_EQ(w.warp2_inliers.size(), 3u);  // the unwarped rows, then each round
  EXPECT_EQ(w.warp2_chosen, 1);           // both rounds kept (their step 1 succeeded)
  double e = 0.0;
  int n = 0;
  for (size_t i = 0; i < w.corrs.pixel_normal.size(); ++i) {
    const PixelNormalCorr& c = w.corrs.pixel_normal[i];
    const int x = static_cast<int>(std::floor(c.uv2.x())), y = static_cast<int>(std::floor(c.uv2.y()));
    ASSERT_TRUE(x >= 0 && y >= 0 && x < b.v2.mask.width && y < b.v2.mask.height);
    EXPECT_GT(b.v2.mask.at(x, y), 0.5f);
    const Vec3 n2(b.v2.normals.at(x, y, 0), b.v2.normals.at(x, y, 1), b.v2.normals.at(x, y, 2));
    EXPECT_GT(n2.dot(c.n2.normalized()), std::cos(DegToRad(15.0)));
    if (!w.step1.inliers[i]) continue;
    e += (c.uv2 - c.uv1 - Vec2(kShiftX, kShiftY)).norm();
    ++n;
  }
  ASSERT_GT(n, 0);
  EXPECT_LT(e / n, 1.0);
  const int plain_inliers = static_cast<int>(std::count(plain.step1.inliers.begin(), plain.step1.inliers.end(), 1));
  EXPECT_GT(n, plain_inliers / 2);
  std::printf("[warped matching] inliers %d (unwarped %d), mean |uv2 - uv1 - shift| %.3f px\n", n, plain_inliers, e / n);
}

TEST_F(Matcher, ShapeChannelSimilarityKeepsTheTrueShift) {
  // normal_shape_weight appends each pixel's GBR-invariant shape channel to its descriptor; on
  // two shifted views of the same surface the channel agrees at the true correspondences, so
  // the inliers must stay within a pixel of the true shift.
  ShiftedBlobs b;
  b.o.normal_shape_weight = 0.5;
  const MatchResult r = MatchViews(b.v1, b.v2, b.o);
  ASSERT_TRUE(r.step1.ok);
  double e = 0.0;
  int n = 0;
  for (size_t i = 0; i < r.corrs.pixel_normal.size(); ++i) {
    if (!r.step1.inliers[i]) continue;
    const PixelNormalCorr& c = r.corrs.pixel_normal[i];
    e += (c.uv2 - c.uv1 - Vec2(kShiftX, kShiftY)).norm();
    ++n;
  }
  ASSERT_GT(n, 20);
  EXPECT_LT(e / n, 1.0);
  std::printf("[shape channel] inliers %d, mean |uv2 - uv1 - shift| %.3f px\n", n, e / n);
}

TEST_F(Matcher, DistinctiveMatchesWeighMoreWhenAsked) {
  // Every row carries its ratio second / best (below the spread fraction: the filter kept it);
  // with distinct_weight_power the rows get ((f - ratio) / f)^p as weights, else none.
  ShiftedBlobs b;
  const MatchResult plain = MatchViews(b.v1, b.v2, b.o);
  ASSERT_GT(plain.corrs.pixel_normal.size(), 20u);
  ASSERT_EQ(plain.px_ratio.size(), plain.corrs.pixel_normal.size());
  ASSERT_EQ(plain.px_similarity.size(), plain.corrs.pixel_normal.size());
  EXPECT_TRUE(plain.corrs.pixel_normal_weight.empty());
  const double f = b.o.normal_match.spread_fraction;
  float lo = 1.0f, hi = 0.0f;
  for (const float q : plain.px_ratio) {
    EXPECT_GE(q, 0.0f);
    EXPECT_LT(q, f + 1e-6);
    lo = std::min(lo, q);
    hi = std::max(hi, q);
  }
  EXPECT_LT(lo + 0.05f, hi);  // the ratios differ between rows: they rank them
  b.o.distinct_weight_power = 2.0;
  const MatchResult w = MatchViews(b.v1, b.v2, b.o);
  ASSERT_EQ(w.corrs.pixel_normal.size(), plain.corrs.pixel_normal.size());  // the same rows
  ASSERT_EQ(w.corrs.pixel_normal_weight.size(), w.corrs.pixel_normal.size());
  for (size_t i = 0; i < w.px_ratio.size(); ++i) {
    EXPECT_NEAR(w.corrs.pixel_normal_weight[i], std::pow((f - w.px_ratio[i]) / f, 2.0), 1e-6);
  }
  EXPECT_TRUE(w.step1.ok);
}

TEST_F(Matcher, WarpedAndUnwarpedAnswersAreComparedWhenAsked) {
  // warp2_keep_unwarped runs the pipeline with and without the warp; R21 = I aligns no RM, so
  // neither answer has an objective and the unwarped one is kept, said in the note.
  ShiftedBlobs b;
  b.o.warp2_step1_rounds = 1;
  b.o.warp2_keep_unwarped = true;
  const MatchResult r = MatchViews(b.v1, b.v2, b.o);
  std::printf("[keep unwarped] %s\n", r.note.c_str());
  ASSERT_NE(r.note.find("unwarped and warped matching"), std::string::npos) << r.note;
  EXPECT_NE(r.note.find("unwarped kept"), std::string::npos) << r.note;
  EXPECT_EQ(r.step1_candidate, 0);
  EXPECT_TRUE(r.warp2_inliers.empty());  // the kept answer is the unwarped run's
}

TEST_F(Matcher, BadInputs) {
  const ViewInput good = Sphere(100, 100, 50, 50, 40);
  MatchPipelineOptions o;
  o.normal_model = model_;
  ViewInput bad = good;
  bad.mask = Image(99, 100, 1);
  EXPECT_THROW(MatchViews(bad, good, o), std::invalid_argument);
  bad = good;
  for (float& m : bad.mask.data) m = 0.0f;
  EXPECT_THROW(MatchViews(good, bad, o), std::invalid_argument);
  bad = good;
  bad.normals.at(50, 50, 0) = bad.normals.at(50, 50, 1) = bad.normals.at(50, 50, 2) = 0.0f;
  try {
    MatchViews(bad, good, o);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("zero normal"), std::string::npos) << e.what();
  }
  bad = good;
  bad.normals.at(50, 50, 2) = -3.0f;
  EXPECT_THROW(MatchViews(bad, good, o), std::invalid_argument);
  bad = good;
  bad.image.at(3, 3, 1) = std::nanf("");
  EXPECT_THROW(MatchViews(bad, good, o), std::invalid_argument);
  o.rm_matcher = "bogus";
  EXPECT_THROW(MatchViews(good, good, o), std::invalid_argument);
  o.rm_matcher = "learned";
  o.rmap_model = model_;  // a 3-channel (normal-map) model is not an RM model
  EXPECT_THROW(MatchViews(good, good, o), std::invalid_argument);
  o.rm_matcher = "none";
  o.normal_model = "/nonexistent.pt";
  EXPECT_THROW(MatchViews(good, good, o), std::runtime_error);
}

}  // namespace
}  // namespace reflpose
