// Dataset generation: layout, resumability, refusal to overwrite, disjoint splits.
#include <gtest/gtest.h>
#include <stdlib.h>

#include <filesystem>
#include <fstream>
#include <set>

#include "reflpose/render/dataset.h"
#include "reflpose/render/pair_io.h"
#include "reflpose/render/test_util.h"

namespace reflpose {
namespace {

namespace fs = std::filesystem;

std::string TempDir(const std::string& tag) {
  std::string t = ::testing::TempDir() + "/dataset_test_" + tag + "_XXXXXX";
  std::vector<char> buf(t.begin(), t.end());
  buf.push_back('\0');
  if (!mkdtemp(buf.data())) throw std::runtime_error("mkdtemp failed");
  return buf.data();
}

DatasetOptions SmallOptions(const std::string& out) {
  DatasetOptions o;
  o.out_dir = out;
  o.count = 3;
  o.seed = 7;
  o.resolution = 32;
  o.render.rm.resolution = 16;
  o.render.rm.brdf_samples = o.render.rm.env_samples = 4;
  o.render.supersampling = 1;
  return o;
}

TEST(Dataset, WritesPairsResumesAndRefusesForeignDirectories) {
  const std::string out = TempDir("ds") + "/train";
  DatasetOptions o = SmallOptions(out);
  int calls = 0;
  const DatasetReport r1 = GenerateDataset(o, [&](int, int, double) { ++calls; });
  EXPECT_EQ(r1.written, 3);
  EXPECT_EQ(calls, 3);
  for (int i = 0; i < 3; ++i) {
    char name[16];
    std::snprintf(name, sizeof(name), "/%06d", i);
    EXPECT_TRUE(PairIsComplete(out + name));
    const GroundTruthPair g = ReadGroundTruthPair(out + name);
    EXPECT_TRUE(g.corrs.has_value());
  }
  EXPECT_TRUE(fs::exists(out + "/assets_train.json"));
  // Resume: nothing rewritten.
  const DatasetReport r2 = GenerateDataset(o);
  EXPECT_EQ(r2.written, 0);
  EXPECT_EQ(r2.skipped, 3);
  // Same directory, other split: refused without --force.
  DatasetOptions t = o;
  t.split = "test";
  EXPECT_THROW(GenerateDataset(t), std::runtime_error);
  // A foreign non-empty directory: refused.
  const std::string foreign = TempDir("foreign");
  std::ofstream(foreign + "/keep.txt") << "x";
  DatasetOptions f = SmallOptions(foreign);
  EXPECT_THROW(GenerateDataset(f), std::runtime_error);
  f.force = true;
  EXPECT_EQ(GenerateDataset(f).written, 3);
}

TEST(Dataset, SplitsShareNoEnvironmentOrMesh) {
  const std::string assets = test::SharedAssetsPresent() ? "/work/shared/assets" : "";
  const SplitAssets tr = FindSplitAssets(assets, "train"), te = FindSplitAssets(assets, "test");
  std::set<std::string> keys;
  for (const auto& p : tr.environments) keys.insert(AssetKey(p));
  for (const auto& p : tr.meshes) keys.insert(AssetKey(p));
  for (const auto& p : te.environments) EXPECT_EQ(keys.count(AssetKey(p)), 0u) << p;
  for (const auto& p : te.meshes) EXPECT_EQ(keys.count(AssetKey(p)), 0u) << p;
  // Random specs only use their own split's files.
  DatasetOptions o = SmallOptions("/unused");
  o.split = "test";
  o.assets_dir = assets;
  for (int i = 0; i < 50; ++i) {
    const auto spec = RandomSceneSpec(o, te, i);
    if (spec["environment"].contains("file")) {
      EXPECT_EQ(SplitOfAsset(spec["environment"]["file"].get<std::string>()), "test");
    }
    if (spec["shape"].contains("mesh")) {
      EXPECT_EQ(SplitOfAsset(spec["shape"]["mesh"].get<std::string>()), "test");
    }
  }
}

TEST(Dataset, CompoundShapesOnlyWhenAskedAndEarlierScenesUnchanged) {
  const SplitAssets none;  // no files: every scene is procedural
  DatasetOptions o = SmallOptions("/unused");
  DatasetOptions c = o;
  c.compound_probability = 1.0;
  int compounds = 0;
  for (int i = 0; i < 20; ++i) {
    const auto plain = RandomSceneSpec(o, none, i);
    EXPECT_TRUE(plain["shape"].contains("primitive")) << plain["shape"].dump();
    // The default draws nothing more: the same spec as a dataset written before the option.
    DatasetOptions z = o;
    z.compound_probability = 0.0;
    EXPECT_EQ(RandomSceneSpec(z, none, i), plain);
    const auto spec = RandomSceneSpec(c, none, i);
    if (!spec["shape"].contains("compound")) continue;
    ++compounds;
    const size_t parts = spec["shape"]["compound"].size();
    EXPECT_GE(parts, 2u);
    EXPECT_LE(parts, 5u);
    EXPECT_EQ(RandomSceneSpec(c, none, i), spec);  // seeded by (seed, split, index)
  }
  EXPECT_EQ(compounds, 20);
  c.compound_probability = 1.5;
  EXPECT_THROW(c.Check(), std::runtime_error);
}

TEST(Dataset, OpeningsOnlyWhenAskedAndTheSceneOtherwiseUnchanged) {
  const SplitAssets none;
  DatasetOptions o = SmallOptions("/unused");
  DatasetOptions p = o;
  p.open_probability = 1.0;
  for (int i = 0; i < 20; ++i) {
    const auto plain = RandomSceneSpec(o, none, i);
    EXPECT_FALSE(plain["shape"].contains("openings"));
    auto open = RandomSceneSpec(p, none, i);
    ASSERT_TRUE(open["shape"].contains("openings")) << open["shape"].dump();
    const nlohmann::json& ops = open["shape"]["openings"];
    EXPECT_GE(ops.size(), 1u);
    EXPECT_LE(ops.size(), 3u);
    for (const nlohmann::json& op : ops) {
      EXPECT_GE(op["radius"].get<double>(), 0.25);
      EXPECT_LE(op["radius"].get<double>(), 0.8);
    }
    EXPECT_EQ(RandomSceneSpec(p, none, i), open);  // seeded by (seed, split, index)
    open["shape"].erase("openings");
    EXPECT_EQ(open, plain);  // its own random stream: everything else is the same scene
  }
  p.open_probability = -0.1;
  EXPECT_THROW(p.Check(), std::runtime_error);
}

}  // namespace
}  // namespace reflpose
