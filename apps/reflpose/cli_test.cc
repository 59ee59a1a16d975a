// End-to-end checks of the CLI binary: bad inputs get one-line errors and non-zero exits;
// good inputs are solved through `reflpose solve` exactly as a user would run it.
#include <gtest/gtest.h>

#include "reflpose/testing/cli_exec.h"

#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>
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
  for (const char* sub : {"solve", "synth", "bench", "bench solver", "demo"}) {
    const ExecResult r = Exec(std::string(sub) + " --help");
    EXPECT_EQ(r.code, 0) << sub;
    EXPECT_NE(r.out.find("Usage"), std::string::npos) << sub;
  }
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

TEST_F(Cli, ShapeSilhouetteBaselineWritesOutputs) {
  Image img(64, 48, 3, 0.5f), mask(64, 48, 1);
  for (int y = 4; y < 44; ++y)
    for (int x = 10; x < 54; ++x) mask.at(x, y) = 1.0f;
  WritePng(P("img.png"), img);
  WriteMask(P("mask.png"), mask);
  const ExecResult r = Exec("shape --silhouette --image " + P("img.png") + " --mask " + P("mask.png") + " --out " + P("o"));
  EXPECT_EQ(r.code, 0) << r.out;
  for (const char* f : {"normal.exr", "normal.png", "rm_reflection.exr", "rm_normal.exr", "depth.exr", "shape.ply", "shape.json"}) {
    EXPECT_TRUE(fs::exists(P(std::string("o/") + f))) << f;
  }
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

}  // namespace
}  // namespace reflpose
