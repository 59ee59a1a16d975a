// End-to-end checks of the CLI binary: bad inputs get one-line errors and non-zero exits;
// good inputs are solved through `reflpose solve` exactly as a user would run it.
#include <gtest/gtest.h>

#include "reflpose/testing/cli_exec.h"

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sys/wait.h>

#include "reflpose/core/rotation.h"
#include "reflpose/io/corrs_io.h"
#include "reflpose/io/image_io.h"
#include "reflpose/io/json_util.h"
#include "reflpose/solver/synthetic.h"

namespace fs = std::filesystem;

namespace reflpose {
namespace {

using testing::ExecResult;
ExecResult Exec(const std::string& args) { return testing::ExecCli(REFLPOSE_CLI, args); }

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("reflpose_cli_" + std::to_string(::getpid()) + "_" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string Write(const std::string& name, const std::string& text) {
    const std::string p = (dir_ / name).string();
    std::ofstream(p) << text;
    return p;
  }
  std::string P(const std::string& name) { return (dir_ / name).string(); }
  // img.png (64 x 48, grey) and mask.png (a 44 x 40 rectangle) in the test directory.
  void WriteImageAndMask() {
    Image img(64, 48, 3, 0.5f), mask(64, 48, 1);
    for (int y = 4; y < 44; ++y)
      for (int x = 10; x < 54; ++x) mask.at(x, y) = 1.0f;
    WritePng(P("img.png"), img);
    WriteMask(P("mask.png"), mask);
  }
  void ExpectOneLineError(const std::string& args, const std::string& needle) {
    const ExecResult r = Exec(args);
    EXPECT_NE(r.code, 0) << args;
    EXPECT_NE(r.out.find(needle), std::string::npos) << r.out;
    EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
  }
  fs::path dir_;
};

const char* kRow = "[10, 20, 11, 21, 0.1, 0.2, -0.97, 0.0, 0.1, -0.99]";

std::string Rows(int n) {
  std::string s;
  for (int i = 0; i < n; ++i) s += std::string(i ? "," : "") + kRow;
  return s;
}

TEST_F(Cli, HelpAndVersion) {
  EXPECT_EQ(Exec("--version").code, 0);
  EXPECT_NE(Exec("--version").out.find("reflpose"), std::string::npos);
  for (const char* sub : {"solve", "synth", "bench", "bench solver", "bench pairs", "demo", "estimate"}) {
    const ExecResult r = Exec(std::string(sub) + " --help");
    EXPECT_EQ(r.code, 0) << sub;
    EXPECT_NE(r.out.find("Usage"), std::string::npos) << sub;
  }
  // bench pairs lists its study options under their own headings, after the options every run needs.
  const std::string pairs_help = Exec("bench pairs --help").out;
  const size_t study = pairs_help.find("Study: the rm-search method's search");
  ASSERT_NE(study, std::string::npos) << pairs_help;
  EXPECT_GT(pairs_help.find("--rm-search-keep"), study);
  EXPECT_LT(pairs_help.find("--out TEXT"), pairs_help.find("Study: ground-truth normals"));
  EXPECT_NE(Exec("").code, 0);
  EXPECT_NE(Exec("nosuchcommand").code, 0);
}

TEST_F(Cli, SolveBadInputs) {
  const std::string out = " --out " + P("pose.json");
  ExpectOneLineError("solve --corrs " + P("missing.json") + out, "cannot open");
  ExpectOneLineError("solve --corrs " + Write("a.json", "{\"pixel_normal\": [") + out, "malformed JSON");
  ExpectOneLineError("solve --corrs " + Write("b.json", "[1, 2]") + out, "expected a JSON object");
  ExpectOneLineError("solve --corrs " + Write("c.json", "{\"reflection\": []}") + out, "missing \"pixel_normal\"");
  ExpectOneLineError("solve --corrs " + Write("d.json", "{\"pixel_normal\": [[1,2,3]]}") + out,
                     "pixel_normal row 0 has 3 numbers, expected 10");
  ExpectOneLineError("solve --corrs " + Write("e.json", "{\"pixel_normal\": [" + Rows(4) +
                                                  ", [1,2,3,4,5,6,null,8,9,10]]}") + out,
                     "pixel_normal row 4 column 6 is not a number");
  ExpectOneLineError("solve --corrs " + Write("f.json", "{\"pixel_normal\": [[1,2,3,4,1e999,0,-1,0,0,-1]]}") + out,
                     "number overflow");
  ExpectOneLineError("solve --corrs " + Write("g.json", "{\"pixel_normal\": [" + Rows(5) +
                                                  ", [1,2,3,4,0,0,0,0,0,-1]]}") + out,
                     "zero-length");
  ExpectOneLineError("solve --corrs " + Write("h.json", "{\"pixel_normal\": [" + Rows(3) + "]}") + out,
                     "needs at least 4");
  ExpectOneLineError("solve --corrs " + Write("i.json", "{\"pixel_normal\": [" + Rows(4) +
                                                  "], \"reflection\": [[0,0,-1,0,0]]}") + out,
                     "reflection row 0 has 5 numbers, expected 6");
  ExpectOneLineError("solve --corrs " + Write("j.json", "{\"pixel_normal\": [" + Rows(4) +
                                                  "], \"reflection\": [[0,0,0,0,0,-1]]}") + out,
                     "reflection row 0: zero-length");
  EXPECT_FALSE(fs::exists(P("pose.json")));
}

TEST_F(Cli, SolveRefusesToOverwrite) {
  const std::string existing = Write("pose.json", "keep me");
  SyntheticOptions o;
  o.num_pixel_normal = 20;
  o.num_reflection = 5;
  CorrespondenceFile f;
  f.corrs = GenerateSynthetic(o, 3).corrs;
  WriteCorrespondenceFile(f, P("s.corrs.json"));
  ExpectOneLineError("solve --corrs " + P("s.corrs.json") + " --out " + existing, "--force");
  std::ifstream in(existing);
  std::string content((std::istreambuf_iterator<char>(in)), {});
  EXPECT_EQ(content, "keep me");
  EXPECT_EQ(Exec("solve --quiet --force --corrs " + P("s.corrs.json") + " --out " + existing).code, 0);
}

TEST_F(Cli, ShapeBadInputs) {
  Image img(64, 48, 3, 0.5f), mask(64, 48, 1), small(32, 32, 1, 1.0f);
  for (int y = 4; y < 44; ++y)
    for (int x = 10; x < 54; ++x) mask.at(x, y) = 1.0f;
  WritePng(P("img.png"), img);
  WriteMask(P("mask.png"), mask);
  WriteMask(P("small.png"), small);
  WriteMask(P("empty.png"), Image(64, 48, 1));
  Image nan = img;
  nan.at(20, 20, 0) = std::nanf("");
  WriteExr(P("nan.exr"), nan);
  const std::string out = " --out " + P("out");
  ExpectOneLineError("shape --image " + P("none.png") + " --mask " + P("mask.png") + out, "none.png");
  ExpectOneLineError("shape --image " + P("img.png") + " --mask " + P("small.png") + out, "mask is 32x32 but the image is 64x48");
  ExpectOneLineError("shape --image " + P("img.png") + " --mask " + P("empty.png") + out, "object pixels");
  ExpectOneLineError("shape --image " + P("nan.exr") + " --mask " + P("mask.png") + out, "NaN or Inf");
  ExpectOneLineError("shape --image " + P("img.png") + " --mask " + P("mask.png") + " --model " + P("none.pt") + out,
                     "model file not found");
  fs::create_directories(P("out"));
  Write("out/keep.txt", "user file");
  ExpectOneLineError("shape --silhouette --image " + P("img.png") + " --mask " + P("mask.png") + out, "not empty");
  EXPECT_TRUE(fs::exists(P("out/keep.txt")));
}

TEST_F(Cli, MoreBadInputsGetOneLine) {
  // Cases a bad-input audit found: each used to crash, print several lines or pass silently.
  WriteImageAndMask();
  {  // a truncated PNG: libpng's own message must not reach stderr
    std::ifstream in(P("mask.png"), std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), {});
    std::ofstream(P("trunc.png"), std::ios::binary) << bytes.substr(0, std::min<size_t>(bytes.size() / 2, 60));
  }
  const std::string out = " --out " + P("out");
  ExpectOneLineError("shape --silhouette --image " + P("img.png") + " --mask " + P("trunc.png") + out, "trunc.png");
  // Parse errors are one line too (CLI11 adds a second by default), with short numeric messages.
  ExpectOneLineError("shape --threads 0 --image " + P("img.png") + " --mask " + P("mask.png") + out, "--threads");
  ExpectOneLineError("shape --work-size 1048576 --image " + P("img.png") + " --mask " + P("mask.png") + out, "--work-size");
  ExpectOneLineError("estimate --threads 0 --image1 a --mask1 b --image2 c --mask2 d" + out, "--threads");
  ExpectOneLineError("synth --out " + P("s.json") + " --pixel-noise inf", "noise levels must be finite");
  ExpectOneLineError("synth --out " + P("s.json") + " --gt " + P("s.json"), "same file");
  EXPECT_FALSE(fs::exists(P("s.json")));
  ExpectOneLineError("solve --corrs " + dir_.string() + " --out " + P("pose.json"), "is a directory");
  ExpectOneLineError("dataset --out " + P("ds") + " --count 1 --split test --assets " + P("no-such-dir"), "not an existing directory");
  EXPECT_FALSE(fs::exists(P("ds")));
  ExpectOneLineError("train features --kind rmap --canonical-gbr --data " + P("no-data") + " --out " + P("m.pt"),
                     "--canonical-gbr applies to --kind normal only");
  ExpectOneLineError("train features --kind rmap --hard-negatives 1 --data " + P("no-data") + " --out " + P("m.pt"),
                     "--hard-negatives applies to --kind normal only");
  ExpectOneLineError("train features --kind rmap --geometry-channels --data " + P("no-data") + " --out " + P("m.pt"),
                     "--geometry-channels applies to --kind normal only");
  ExpectOneLineError("train features --init-from " + P("no-model.pt") + " --data " + P("no-data") + " --out " + P("m.pt"),
                     "no-model.pt: model file not found");
  ExpectOneLineError("train features --init-step 5 --data " + P("no-data") + " --out " + P("m.pt"), "init_step needs init_model");
  EXPECT_FALSE(fs::exists(P("m.pt")));
  ExpectOneLineError("bench shape --lookup-report --lookup-cells 48 --pairs " + dir_.string(), "--lookup-cells must divide");
  ExpectOneLineError("bench shape --lookup-report --pairs " + P("no-pairs"), "no-pairs");
  // bench match takes `match`'s normal-feature model by default (it used to require --model).
  ExpectOneLineError("bench match --pairs " + P("no-pairs"), "no-pairs: not a directory");
  ExpectOneLineError("bench match --pairs " + dir_.string(), "no pair directory");
}

TEST_F(Cli, ShapeSilhouetteBaselineWritesOutputs) {
  WriteImageAndMask();
  const ExecResult r = Exec("shape --silhouette --image " + P("img.png") + " --mask " + P("mask.png") + " --out " + P("o"));
  EXPECT_EQ(r.code, 0) << r.out;
  for (const char* f : {"normal.exr", "normal.png", "rm_reflection.exr", "rm_normal.exr", "depth.exr", "shape.ply", "shape.json"}) {
    EXPECT_TRUE(fs::exists(P(std::string("o/") + f))) << f;
  }
}

TEST_F(Cli, EstimateBadInputs) {
  Image img(64, 48, 3, 0.5f), mask(64, 48, 1), small(32, 32, 1, 1.0f), tiny(64, 48, 1);
  for (int y = 4; y < 44; ++y)
    for (int x = 10; x < 54; ++x) mask.at(x, y) = 1.0f;
  for (int y = 0; y < 10; ++y)
    for (int x = 0; x < 10; ++x) tiny.at(x, y) = 1.0f;  // 100 object pixels
  WritePng(P("img.png"), img);
  WriteMask(P("mask.png"), mask);
  WriteMask(P("small.png"), small);
  WriteMask(P("tiny.png"), tiny);
  WriteMask(P("empty.png"), Image(64, 48, 1));
  Image nan = img, inf = img;
  nan.at(20, 20, 0) = std::nanf("");
  inf.at(30, 20, 1) = std::numeric_limits<float>::infinity();
  WriteExr(P("nan.exr"), nan);
  WriteExr(P("inf.exr"), inf);
  Write("broken.png", "not a png");
  const std::string v2 = " --image2 " + P("img.png") + " --mask2 " + P("mask.png");
  const std::string out = " --out " + P("out");
  auto est = [&](const std::string& i1, const std::string& m1) {
    return "estimate --image1 " + P(i1) + " --mask1 " + P(m1) + v2 + out;
  };
  ExpectOneLineError(est("none.png", "mask.png"), "none.png");
  ExpectOneLineError(est("broken.png", "mask.png"), "broken.png");
  ExpectOneLineError(est("img.png", "small.png"), "mask is 32x32 but the image is 64x48");
  ExpectOneLineError(est("img.png", "empty.png"), "has 0 object pixels (need at least 500); object pixels are those above 127");
  // A 0 / 1 mask (a boolean array saved as is) is refused with the reason, not as an empty mask.
  Image mask01 = mask;
  for (float& v : mask01.data) v /= 255.0f;
  WritePng(P("mask01.png"), mask01, false);
  ExpectOneLineError(est("img.png", "mask01.png"), "holds only the values 0 and 1; object pixels must be above 127");
  ExpectOneLineError(est("img.png", "tiny.png"), "has 100 object pixels (need at least 500)");
  ExpectOneLineError(est("nan.exr", "mask.png"), "NaN or Inf");
  ExpectOneLineError(est("inf.exr", "mask.png"), "NaN or Inf");
  ExpectOneLineError(est("img.png", "mask.png") + " --model-sfs " + P("none.pt"), "model file not found");
  Write("corrupt.pt", "not a model");
  Write("corrupt.pt.json", "{}");
  ExpectOneLineError(est("img.png", "mask.png") + " --model-normal " + P("corrupt.pt"), "--model-normal");
  EXPECT_FALSE(fs::exists(P("out")));  // refused before --out was made
  fs::create_directories(P("out"));
  Write("out/keep.txt", "user file");
  ExpectOneLineError(est("img.png", "mask.png"), "not empty");
  EXPECT_TRUE(fs::exists(P("out/keep.txt")));
  EXPECT_FALSE(fs::exists(P("out/pose.json")));
}

// A rendered pair (procedural environment, primitive shape: no ../shared needed) through
// `reflpose estimate`: every output is written, pose.json is well formed, the exit code
// says whether a pose was estimated.
TEST_F(Cli, EstimateWritesEveryOutput) {
  Write("scene.json", R"({"resolution": 128, "R1": [[1,0,0],[0,1,0],[0,0,1]], "euler_zxz_deg": [20, 30, -10],
    "shape": {"primitive": "ellipsoid", "size": [1, 0.8, 0.7], "resolution": 64, "seed": 3,
              "bumps": {"count": 6, "amplitude": 0.06, "width": 0.3}},
    "environment": {"procedural": "mixed", "seed": 7, "width": 128},
    "material": {"type": "conductor", "color": [0.95, 0.64, 0.54], "roughness": 0.15},
    "options": {"rm_resolution": 64, "rm_brdf_samples": 8, "rm_env_samples": 8}})");
  ASSERT_EQ(Exec("render --quiet --spec " + P("scene.json") + " --out " + P("pair")).code, 0);
  const ExecResult r = Exec("estimate --image1 " + P("pair/view1.exr") + " --mask1 " + P("pair/mask1.png") + " --image2 " +
                            P("pair/view2.exr") + " --mask2 " + P("pair/mask2.png") + " --out " + P("est"));
  ASSERT_TRUE(fs::exists(P("est/pose.json"))) << r.out;
  for (const char* f : {"pose.json", "matches.png", "cameras.png", "shape.ply", "view1_normal.exr", "view1_normal.png",
                        "view2_normal.exr", "view1_rm_reflection.exr", "view1_rm_normal.png", "view2_rm_reflection.png",
                        "view1_depth.exr", "view2_depth.png"}) {
    EXPECT_TRUE(fs::exists(P(std::string("est/") + f))) << f;
  }
  nlohmann::json j;
  std::ifstream(P("est/pose.json")) >> j;
  ASSERT_TRUE(j.contains("ok") && j.contains("rounds") && j.contains("timing_s"));
  EXPECT_EQ(r.code == 0, j["ok"].get<bool>()) << r.out;
  EXPECT_GT(j["rounds"][0]["matches"]["pixel_normal"].get<int>(), 0);
  for (const char* k : {"single_view", "match", "solve", "joint_refinement", "total"}) EXPECT_TRUE(j["timing_s"].contains(k)) << k;
  if (j["ok"].get<bool>()) {
    Mat3 R;
    for (int i = 0; i < 3; ++i)
      for (int k = 0; k < 3; ++k) R(i, k) = j["R21"][i][k].get<double>();
    EXPECT_LT((R * R.transpose() - Mat3::Identity()).norm(), 1e-6);
    EXPECT_NEAR(R.determinant(), 1.0, 1e-6);
    // The silhouette check: the masks do not touch the border, so it ran, and said so.
    ASSERT_TRUE(j["silhouette_width_mismatch"].is_number()) << j.dump();
    EXPECT_GE(j["silhouette_width_mismatch"].get<double>(), 0.0);
    EXPECT_EQ(j["silhouette_check"].get<std::string>(), j["silhouette_width_mismatch"].get<double>() > 0.02 ? "fail" : "pass");
    EXPECT_NE(r.out.find("silhouette check: the masks' widths along the rotation axis differ by"), std::string::npos) << r.out;
  }
  // Normal maps come back in the input frame and size.
  const Image n1 = ReadExr(P("est/view1_normal.exr"));
  EXPECT_EQ(n1.width, 128);
  EXPECT_EQ(n1.height, 128);

  // `shape --split`: a copy of the split with the networks' normals, other files linked.
  fs::create_directories(P("split"));
  fs::rename(P("pair"), P("split/000000"));
  const ExecResult sp = Exec("shape --split " + P("split") + " --out " + P("pred"));
  ASSERT_EQ(sp.code, 0) << sp.out;
  EXPECT_TRUE(fs::is_symlink(P("pred/000000/gt.json")));
  EXPECT_TRUE(fs::is_symlink(P("pred/000000/view1.exr")));
  EXPECT_FALSE(fs::is_symlink(P("pred/000000/normal1.exr")));
  const Image pn = ReadExr(P("pred/000000/normal2.exr"));
  EXPECT_EQ(pn.width, 128);
  EXPECT_EQ(Exec("shape --split " + P("split") + " --out " + P("pred")).code, 0);  // resumes: nothing to do
  ExpectOneLineError("shape --split " + P("split") + " --out " + P("est"), "not a predicted-normals split");

  // `bench pairs` rows carry the answer's R21 and gt.json's (the identity method: R21 = I, the error
  // is the true rotation's angle).
  const ExecResult bp = Exec("bench pairs --pairs " + P("split") + " --method identity --out " + P("bp"));
  ASSERT_EQ(bp.code, 0) << bp.out;
  nlohmann::json pj, gj;
  std::ifstream(P("bp/pairs.json")) >> pj;
  std::ifstream(P("split/000000/gt.json")) >> gj;
  ASSERT_EQ(pj["rows"].size(), 1u) << pj.dump();
  const nlohmann::json& row = pj["rows"][0];
  Mat3 gt, est;
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) {
      gt(i, k) = gj["R21"][i][k].get<double>();
      est(i, k) = row["R21"][i][k].get<double>();
      EXPECT_NEAR(row["gt_R21"][i][k].get<double>(), gt(i, k), 1e-12);
    }
  EXPECT_LT((est - Mat3::Identity()).norm(), 1e-12);
  EXPECT_NEAR(row["error_deg"].get<double>(), RotationErrorDeg(Mat3::Identity(), gt), 1e-9);
  EXPECT_GT(row["error_deg"].get<double>(), 10.0);  // euler (20, 30, -10) deg
}

TEST_F(Cli, NoReflectionRowsWritesStepOneAndExitsZero) {
  SyntheticOptions o;
  o.num_pixel_normal = 30;
  o.num_reflection = 0;
  CorrespondenceFile f;
  f.corrs = GenerateSynthetic(o, 4).corrs;
  WriteCorrespondenceFile(f, P("s.corrs.json"));
  const ExecResult r = Exec("solve --corrs " + P("s.corrs.json") + " --out " + P("pose.json"));
  EXPECT_EQ(r.code, 0) << r.out;
  EXPECT_NE(r.out.find("eta NOT resolved"), std::string::npos);
  std::ifstream in(P("pose.json"));
  const nlohmann::json j = nlohmann::json::parse(in);
  EXPECT_FALSE(j["eta_resolved"].get<bool>());
  EXPECT_TRUE(j["R21"].is_null());
  EXPECT_EQ(j["step1"]["G21"].size(), 3u);
}

TEST_F(Cli, NoiselessSetsSolvedThroughTheCli) {
  // Fast form of the acceptance check (1,000 sets: bench/solve_cli_check.sh).
  for (int seed = 1; seed <= 30; ++seed) {
    const std::string c = P("s.corrs.json"), g = P("gt.json"), out = P("pose.json");
    const ExecResult w = Exec("synth --force --seed " + std::to_string(seed) +
                       " --pixel-normal 20 --reflection 5 --out " + c + " --gt " + g);
    ASSERT_EQ(w.code, 0) << w.out;
    const ExecResult r = Exec("solve --quiet --force --corrs " + c + " --out " + out);
    ASSERT_EQ(r.code, 0) << r.out;
    std::ifstream pin(out), gin(g);
    const nlohmann::json pj = nlohmann::json::parse(pin), gj = nlohmann::json::parse(gin);
    const double err = RotationErrorDeg(JsonToMat(pj["R21"], "R21"), JsonToMat(gj["R21"], "R21"));
    EXPECT_LT(err, 1e-4) << "seed " << seed;
  }
}

// A corrs.json with a "step1" block (as `reflpose match` writes) is solved from that model; a
// deliberately wrong one shows it is used, and --rerun-step1 runs step 1 on the rows instead.
TEST_F(Cli, SolveContinuesFromTheFilesStepOneModel) {
  const std::string c = P("s.corrs.json"), g = P("gt.json"), out = P("pose.json");
  ASSERT_EQ(Exec("synth --force --seed 3 --pixel-normal 20 --reflection 5 --out " + c + " --gt " + g).code, 0);
  CorrespondenceFile f = ReadCorrespondenceFile(c);
  std::ifstream gin(g);
  const nlohmann::json gj = nlohmann::json::parse(gin);
  const Mat3 R_true = JsonToMat(gj["R21"], "R21");
  auto error_of = [&](const std::string& args, std::string* printed) {
    const ExecResult r = Exec("solve --force --corrs " + c + " --out " + out + args);
    *printed = r.out;
    if (r.code != 0) return -1.0;
    std::ifstream pin(out);
    const nlohmann::json pj = nlohmann::json::parse(pin);
    if (!pj["eta_resolved"].get<bool>()) return -1.0;
    return RotationErrorDeg(JsonToMat(pj["R21"], "R21"), R_true);
  };
  std::string printed;
  Step1Result wrong;  // a step-1 model of no rotation, every row an inlier
  wrong.ok = true;
  wrong.model.G21 = Mat3::Identity() / std::sqrt(3.0);
  wrong.inliers.assign(f.corrs.pixel_normal.size(), 1);
  f.step1 = wrong;
  WriteCorrespondenceFile(f, c);
  const double from_wrong = error_of("", &printed);
  EXPECT_NE(printed.find("the file's model"), std::string::npos) << printed;
  EXPECT_TRUE(from_wrong < 0.0 || from_wrong > 1.0) << from_wrong;
  const double rerun = error_of(" --rerun-step1", &printed);
  EXPECT_EQ(printed.find("the file's model"), std::string::npos) << printed;
  EXPECT_GE(rerun, 0.0);
  EXPECT_LT(rerun, 1e-4);
}

}  // namespace
}  // namespace reflpose
