// Random-scene dataset generation (`reflpose dataset`, docs/render.md "Datasets").
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <nlohmann/json.hpp>

#include "reflpose/render/renderer.h"

namespace reflpose {

// Assets available to one split. Files are split deterministically by a hash of their
// AssetKey (about 1 in 4 goes to test), so train and test share no environment map and
// no mesh; procedural environments and primitives are seeded per split, so never shared.
struct SplitAssets {
  std::vector<std::string> environments;  // equirect .hdr/.exr paths
  std::vector<std::string> meshes;        // .obj/.ply paths
  std::vector<std::string> neural_brdfs;  // .f32 paths (materials may be shared: not an issue)
  std::string ior_dir;                    // brdf/ior if present, else empty
};
// Scans assets_dir/{hdri,meshes,brdf} (if assets_dir is non-empty) and the Debian
// blender-data HDRIs / glmark2-data bunny (always, if installed).
SplitAssets FindSplitAssets(const std::string& assets_dir, const std::string& split);
// Which split a file belongs to ("train" or "test"), by a hash of AssetKey: the base name
// without extension and without source prefixes/suffixes (blender-, polyhaven-, probe-,
// stanford-, -watertight), so copies and variants of one asset land in the same split.
std::string SplitOfAsset(const std::string& path);
std::string AssetKey(const std::string& path);

struct DatasetOptions {
  std::string out_dir;           // output root; pairs in out_dir/NNNNNN/
  int count = 100;               // number of pairs
  uint64_t seed = 0;             // base seed; pair i uses MixSeed(seed, i) and the split
  std::string split = "train";   // "train" or "test"
  int resolution = 128;          // image side [px]
  std::string assets_dir;        // optional ../shared/assets-like directory
  bool force = false;            // allow a non-empty out_dir that is not a dataset of ours
  double mesh_probability = 0.5;         // P(mesh) when meshes exist, else primitives
  // P(a compound of 2-5 primitives, RandomCompound) when no mesh is drawn. 0 (the default) draws
  // nothing more, so the scenes of earlier datasets stay the same.
  double compound_probability = 0.0;
  // P(1-3 openings, radius 0.25-0.8, cut into the shape: an open shell whose inside shows), for
  // any shape. Drawn from its own stream: 0 (the default) leaves earlier datasets' scenes as they
  // were, and a dataset with openings has the same scenes otherwise.
  double open_probability = 0.0;
  double file_env_probability = 0.6;     // P(environment file) when files exist, else procedural
  double min_relative_deg = 15.0;        // relative rotation angle range [deg]
  double max_relative_deg = 60.0;
  RenderOptions render;          // RM grid, samples, supersampling (seed set per pair)
  void Check() const;
};

// A random scene spec (JSON, the `render --spec` format) for pair `index`.
nlohmann::json RandomSceneSpec(const DatasetOptions& options, const SplitAssets& assets, int index);

struct DatasetReport {
  int written = 0, skipped = 0;  // skipped = already complete (resumed)
  double seconds = 0.0;
};
// Writes out_dir/dataset.json (options), out_dir/assets_<split>.json (the split's asset
// lists) and the pairs; skips finished pairs (gt.json present). progress(done, total,
// elapsed_s) is called after each pair. Throws if out_dir is non-empty and neither a
// dataset of the same split nor --force.
DatasetReport GenerateDataset(const DatasetOptions& options,
                              const std::function<void(int, int, double)>& progress = {});

}  // namespace reflpose
