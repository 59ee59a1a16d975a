// The `reflpose render` binary on bad scene specs: each gets a one-line error naming the
// problem and a non-zero exit, and --out is left untouched; a good spec renders a pair.
// REFLPOSE_CLI (compile definition) is the path of the built binary.
#include <gtest/gtest.h>

#include "reflpose/testing/cli_exec.h"
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <array>
#include <cstdio>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

namespace reflpose {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;

using testing::ExecResult;
ExecResult Exec(const std::string& args) { return testing::ExecCli(REFLPOSE_CLI, args); }

json GoodSpec() {
  return json{{"resolution", 32},
              {"R1", {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}},
              {"euler_zxz_deg", {10, 30, -20}},
              {"shape", {{"primitive", "ellipsoid"}, {"resolution", 24}}},
              {"environment", {{"procedural", "sky"}, {"seed", 1}, {"width", 64}}},
              {"material", {{"type", "conductor"}, {"color", {0.9, 0.8, 0.7}}, {"roughness", 0.2}}},
              {"options", {{"rm_resolution", 16}, {"rm_brdf_samples", 4}, {"rm_env_samples", 4}, {"supersampling", 1}}}};
}

class RenderCli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("reflpose_render_cli_" + std::to_string(::getpid()) + "_" +
                                        ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  std::string P(const std::string& name) const { return (dir_ / name).string(); }
  std::string WriteSpec(const json& spec) {
    const std::string p = P("scene.json");
    std::ofstream(p) << spec.dump(1);
    return p;
  }
  // Runs `render` on spec; expects exit != 0, exactly one output line containing needle,
  // and no output directory.
  void ExpectOneLineError(const json& spec, const std::string& needle) {
    const std::string out = P("out");
    const ExecResult r = Exec("render --spec " + WriteSpec(spec) + " --out " + out);
    EXPECT_NE(r.code, 0) << r.out;
    EXPECT_NE(r.out.find(needle), std::string::npos) << r.out;
    EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
    EXPECT_FALSE(fs::exists(out)) << "a failed spec must not create --out";
  }
  fs::path dir_;
};

TEST_F(RenderCli, UnknownMeshPath) {
  json s = GoodSpec();
  s["shape"] = {{"mesh", "meshes/does-not-exist.obj"}};
  ExpectOneLineError(s, "unknown mesh path");
}

TEST_F(RenderCli, PlyHeaderClaimingTooManyVertices) {
  // Used to keep assimp reading for minutes; now refused from the header and the file size.
  std::ofstream(P("huge.ply")) << "ply\nformat ascii 1.0\nelement vertex 1000000000\nproperty float x\n"
                                  "property float y\nproperty float z\nend_header\n0 0 0\n";
  json s = GoodSpec();
  s["shape"] = {{"mesh", "huge.ply"}};
  ExpectOneLineError(s, "claims 1000000000 vertices");
}

TEST_F(RenderCli, UnreadableHdr) {
  std::ofstream(P("broken.hdr")) << "this is not a Radiance file\n";
  json s = GoodSpec();
  s["environment"] = {{"file", "broken.hdr"}};  // relative to the spec's directory
  ExpectOneLineError(s, "unreadable environment map");
}

TEST_F(RenderCli, MissingHdr) {
  json s = GoodSpec();
  s["environment"] = {{"file", "hdri/nowhere.hdr"}};
  ExpectOneLineError(s, "unknown environment map path");
}

TEST_F(RenderCli, InvalidRotationMatrix) {
  json s = GoodSpec();
  s["R1"] = {{1, 0, 0}, {0, 2, 0}, {0, 0, 1}};
  ExpectOneLineError(s, "not a rotation matrix");
  s = GoodSpec();
  s["R1"] = {{1, 0, 0}, {0, 1, 0}};  // malformed
  ExpectOneLineError(s, "3x3");
}

TEST_F(RenderCli, ResolutionZero) {
  json s = GoodSpec();
  s["resolution"] = 0;
  ExpectOneLineError(s, "resolution");
}

TEST_F(RenderCli, UnknownMaterialAndBadOptions) {
  json s = GoodSpec();
  s["material"] = {{"type", "velvet"}};
  ExpectOneLineError(s, "unknown material.type");
  s = GoodSpec();
  s["options"]["interreflection"] = "yes";
  ExpectOneLineError(s, "options.interreflection");
  s = GoodSpec();
  s["options"] = 5;  // used to be replaced by the defaults
  ExpectOneLineError(s, "\"options\" must be an object");
  ExpectOneLineError(json::array({1, 2}), "top level must be a JSON object");
}

TEST_F(RenderCli, MissingOrInvalidSpecFile) {
  ExecResult r = Exec("render --spec " + P("absent.json") + " --out " + P("out"));
  EXPECT_NE(r.code, 0);
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
  std::ofstream(P("bad.json")) << "{ not json";
  r = Exec("render --spec " + P("bad.json") + " --out " + P("out"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("not valid JSON"), std::string::npos) << r.out;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
  r = Exec("render --spec " + dir_.string() + " --out " + P("out"));  // a directory
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("is a directory"), std::string::npos) << r.out;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
}

TEST_F(RenderCli, GoodSpecRendersAndRefusesToOverwrite) {
  const std::string spec = WriteSpec(GoodSpec());
  ExecResult r = Exec("render --spec " + spec + " --out " + P("out"));
  ASSERT_EQ(r.code, 0) << r.out;
  for (const char* f : {"view1.exr", "view2.png", "mask1.png", "normal2.exr", "depth1.exr", "rm1_reflection.exr",
                        "corr12.exr", "rm_corr12.exr", "pair.corrs.json", "scene.json", "gt.json"})
    EXPECT_TRUE(fs::exists(P("out") + "/" + f)) << f;
  r = Exec("render --spec " + spec + " --out " + P("out"));
  EXPECT_NE(r.code, 0);
  EXPECT_NE(r.out.find("--force"), std::string::npos) << r.out;
  EXPECT_EQ(std::count(r.out.begin(), r.out.end(), '\n'), 1) << r.out;
}

}  // namespace
}  // namespace reflpose
