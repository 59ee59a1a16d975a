#include "reflpose/render/dataset.h"

#include <tbb/parallel_for.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iomanip>
#include <mutex>
#include <stdexcept>

#include "reflpose/core/rotation.h"
#include "reflpose/render/pair_io.h"
#include "reflpose/render/sampling.h"
#include "reflpose/render/scene_spec.h"

namespace reflpose {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

uint64_t Fnv1a(const std::string& s) {
  uint64_t h = 1469598103934665603ULL;
  for (unsigned char c : s) h = (h ^ c) * 1099511628211ULL;
  return h;
}

std::vector<std::string> ListFiles(const std::string& dir, const std::vector<std::string>& exts) {
  std::vector<std::string> out;
  std::error_code ec;
  if (dir.empty() || !fs::is_directory(dir, ec)) return out;
  for (const auto& e : fs::directory_iterator(dir, ec)) {
    if (!e.is_regular_file()) continue;
    std::string ext = e.path().extension().string();
    std::transform(ext.begin(), ext.end(), ext.begin(), ::tolower);
    if (std::find(exts.begin(), exts.end(), ext) != exts.end()) out.push_back(e.path().string());
  }
  std::sort(out.begin(), out.end());
  return out;
}

int Seed31(uint64_t s) { return int(s & 0x7fffffff); }

// A primitive's scene-spec fields (scene_spec.cc reads them back).
json PrimitiveJson(const PrimitiveOptions& p) {
  return {{"primitive", PrimitiveTypeName(p.type)},
          {"size", {p.size.x(), p.size.y(), p.size.z()}},
          {"roundness", p.roundness},
          {"minor_radius", p.minor_radius},
          {"resolution", p.resolution},
          {"seed", Seed31(p.seed)},
          {"bumps", {{"count", p.bumps.count}, {"amplitude", p.bumps.amplitude}, {"width", p.bumps.width}}}};
}

}  // namespace

std::string AssetKey(const std::string& path) {
  std::string k = fs::path(path).stem().string();
  std::transform(k.begin(), k.end(), k.begin(), ::tolower);
  for (const char* prefix : {"blender-", "polyhaven-", "probe-", "stanford-"})
    if (k.rfind(prefix, 0) == 0) k = k.substr(std::string(prefix).size());
  const std::string suffix = "-watertight";
  if (k.size() > suffix.size() && k.compare(k.size() - suffix.size(), suffix.size(), suffix) == 0)
    k = k.substr(0, k.size() - suffix.size());
  return k;
}

std::string SplitOfAsset(const std::string& path) { return Fnv1a(AssetKey(path)) % 4 == 0 ? "test" : "train"; }

SplitAssets FindSplitAssets(const std::string& assets_dir, const std::string& split) {
  SplitAssets a;
  std::vector<std::string> envs = ListFiles(assets_dir.empty() ? "" : assets_dir + "/hdri", {".hdr", ".exr"});
  std::vector<std::string> meshes = ListFiles(assets_dir.empty() ? "" : assets_dir + "/meshes", {".obj", ".ply"});
  // Registry-installed assets (Debian blender-data / glmark2-data), skipped if the assets
  // directory already holds files of the same name (../shared/assets copies them).
  auto has_key = [](const std::vector<std::string>& v, const std::string& path) {
    for (const auto& p : v)
      if (AssetKey(p) == AssetKey(path)) return true;
    return false;
  };
  for (const auto& p : ListFiles("/usr/share/blender/datafiles/studiolights/world", {".exr"}))
    if (!has_key(envs, p)) envs.push_back(p);
  const std::string bunny = "/usr/share/glmark2/models/bunny.obj";
  if (fs::exists(bunny) && !has_key(meshes, bunny)) meshes.push_back(bunny);
  for (const auto& p : envs)
    if (SplitOfAsset(p) == split) a.environments.push_back(p);
  for (const auto& p : meshes)
    if (SplitOfAsset(p) == split) a.meshes.push_back(p);
  if (!assets_dir.empty()) {
    for (const char* sub : {"merl_nbrdf", "rgl_nbrdf", "nielsen_nbrdf"}) {
      for (const auto& p : ListFiles(assets_dir + "/brdf/" + sub, {".f32"})) a.neural_brdfs.push_back(p);
    }
    if (fs::is_directory(assets_dir + "/brdf/ior")) a.ior_dir = assets_dir + "/brdf/ior";
  }
  return a;
}

void DatasetOptions::Check() const {
  if (out_dir.empty()) throw std::runtime_error("dataset needs an output directory (--out)");
  if (count < 0) throw std::runtime_error("dataset --count must be >= 0");
  if (split != "train" && split != "test") throw std::runtime_error("dataset --split must be train or test");
  if (resolution <= 0 || resolution > 4096) throw std::runtime_error("dataset --res must be in [1, 4096]");
  if (!(min_relative_deg >= 0 && max_relative_deg >= min_relative_deg && max_relative_deg <= 180))
    throw std::runtime_error("dataset relative rotation range must satisfy 0 <= min <= max <= 180");
  if (!(mesh_probability >= 0.0 && mesh_probability <= 1.0)) throw std::runtime_error("dataset mesh probability must be in [0, 1]");
  if (!(compound_probability >= 0.0 && compound_probability <= 1.0)) throw std::runtime_error("dataset compound probability must be in [0, 1]");
  if (!(open_probability >= 0.0 && open_probability <= 1.0)) throw std::runtime_error("dataset open probability must be in [0, 1]");
  render.Check();
}

json RandomSceneSpec(const DatasetOptions& o, const SplitAssets& a, int index) {
  const uint64_t ps = MixSeed(MixSeed(o.seed, Fnv1a(o.split)), uint64_t(index));
  Rng rng(ps, 17);
  json spec;
  spec["resolution"] = o.resolution;
  // Cameras: uniform R1, relative rotation of a random axis and an angle in the range.
  const Mat3 R1 = rng.Rotation();
  const double angle = DegToRad(rng.Uniform(o.min_relative_deg, o.max_relative_deg));
  const Mat3 R21 = RotationFromAxisAngle(rng.UnitVector() * angle);
  spec["R1"] = MatrixToJson(R1);
  spec["R2"] = MatrixToJson(R21.transpose() * R1);
  // Shape.
  json shape;
  if (!a.meshes.empty() && rng.Uniform() < o.mesh_probability) {
    shape["mesh"] = a.meshes[rng.UniformInt(int(a.meshes.size()))];
  } else if (o.compound_probability > 0.0 && rng.Uniform() < o.compound_probability) {
    json parts = json::array();
    for (const CompoundPart& c : RandomCompound(MixSeed(ps, 4), o.resolution >= 192 ? 96 : 64)) {
      json part = PrimitiveJson(c.primitive);
      part["scale"] = c.scale;
      part["part_rotation"] = MatrixToJson(c.rotation);
      part["offset"] = {c.offset.x(), c.offset.y(), c.offset.z()};
      parts.push_back(part);
    }
    shape["compound"] = parts;
  } else {
    shape = PrimitiveJson(RandomPrimitive(MixSeed(ps, 1), o.resolution >= 192 ? 128 : 96));
  }
  if (o.open_probability > 0.0) {
    Rng orng(MixSeed(ps, 6), 19);
    if (orng.Uniform() < o.open_probability) {
      json ops = json::array();
      const int n = 1 + orng.UniformInt(3);
      for (int k = 0; k < n; ++k) {
        const Vec3 d = orng.UnitVector();
        ops.push_back({{"direction", {d.x(), d.y(), d.z()}}, {"radius", orng.Uniform(0.25, 0.8)}});
      }
      shape["openings"] = ops;
    }
  }
  shape["rotation"] = MatrixToJson(rng.Rotation());
  if (rng.Uniform() < 0.25) {  // stretched variant (stays inside the unit sphere)
    shape["stretch"] = {rng.Uniform(0.6, 1.0), rng.Uniform(0.6, 1.0), rng.Uniform(0.6, 1.0)};
  }
  spec["shape"] = shape;
  if (rng.Uniform() < 0.2) spec["depth_scale_along_view1"] = rng.Uniform(0.5, 0.9);  // GBR-flattened
  // Environment.
  json env;
  if (!a.environments.empty() && rng.Uniform() < o.file_env_probability) {
    env["file"] = a.environments[rng.UniformInt(int(a.environments.size()))];
  } else {
    const char* kinds[4] = {"sky", "studio", "blobs", "mixed"};
    env["procedural"] = kinds[rng.UniformInt(4)];
    env["seed"] = Seed31(MixSeed(ps, 2));
    env["width"] = 256;
  }
  env["rotation_z_rad"] = rng.Uniform(0.0, 2 * kPi);
  spec["environment"] = env;
  // Material: roughness log-uniform in [0.01, 0.6].
  const double roughness = std::exp(rng.Uniform(std::log(0.01), std::log(0.6)));
  const Vec3 colour(rng.Uniform(0.2, 1.0), rng.Uniform(0.2, 1.0), rng.Uniform(0.2, 1.0));
  const double m = rng.Uniform();
  const bool neural = !a.neural_brdfs.empty();
  json mat;
  if (neural && m < 0.2) {
    mat = {{"type", "neural"}, {"file", a.neural_brdfs[rng.UniformInt(int(a.neural_brdfs.size()))]}};
  } else if (m < 0.6) {
    if (!a.ior_dir.empty() && rng.Uniform() < 0.5) {
      const char* metals[7] = {"Ag", "Al", "Au", "Cr", "Cu", "Hg", "W"};
      mat = {{"type", "conductor"}, {"metal", metals[rng.UniformInt(7)]}, {"ior_dir", a.ior_dir}};
    } else {
      mat = {{"type", "conductor"}, {"color", {0.5 + 0.5 * colour.x(), 0.5 + 0.5 * colour.y(), 0.5 + 0.5 * colour.z()}}};
    }
    mat["roughness"] = roughness;
  } else if (m < 0.9) {
    mat = {{"type", "dielectric"}, {"color", {colour.x(), colour.y(), colour.z()}}, {"roughness", roughness}};
    if (rng.Uniform() < 0.3) mat["clearcoat"] = rng.Uniform(0.1, 0.5);
  } else {
    mat = {{"type", "lambert"}, {"color", {colour.x(), colour.y(), colour.z()}}};
  }
  spec["material"] = mat;
  const RenderOptions& r = o.render;
  spec["options"] = {{"supersampling", r.supersampling},
                     {"rm_resolution", r.rm.resolution},
                     {"rm_brdf_samples", r.rm.brdf_samples},
                     {"rm_env_samples", r.rm.env_samples},
                     {"rm_adaptive", r.rm.adaptive},
                     {"max_pixel_corrs", r.max_pixel_corrs},
                     {"reflection_corr_grid", r.reflection_corr_grid},
                     {"noise_sigma", r.noise_sigma},
                     {"seed", Seed31(MixSeed(ps, 3))}};
  return spec;
}

DatasetReport GenerateDataset(const DatasetOptions& o, const std::function<void(int, int, double)>& progress) {
  o.Check();
  const auto t0 = std::chrono::steady_clock::now();
  std::error_code ec;
  const std::string meta_path = o.out_dir + "/dataset.json";
  if (fs::exists(o.out_dir) && !fs::is_empty(o.out_dir, ec) && !o.force) {
    bool ours = false;
    std::ifstream in(meta_path);
    if (in) {
      try {
        json meta;
        in >> meta;
        ours = meta.value("split", "") == o.split && meta.value("seed", uint64_t(0)) == o.seed &&
               meta.value("resolution", 0) == o.resolution && meta.value("mesh_probability", 0.5) == o.mesh_probability &&
               meta.value("compound_probability", 0.0) == o.compound_probability &&
               meta.value("open_probability", 0.0) == o.open_probability;
      } catch (...) {
      }
    }
    if (!ours)
      throw std::runtime_error("output directory '" + o.out_dir +
                               "' is not empty and is not this dataset (same split, seed, res, mesh, compound and open probabilities); use --force to write into it");
  }
  fs::create_directories(o.out_dir, ec);
  if (ec) throw std::runtime_error("cannot create output directory '" + o.out_dir + "': " + ec.message());
  const SplitAssets assets = FindSplitAssets(o.assets_dir, o.split);
  {
    json lists = {{"split", o.split},
                  {"environments", assets.environments},
                  {"meshes", assets.meshes},
                  {"neural_brdfs", assets.neural_brdfs},
                  {"ior_dir", assets.ior_dir},
                  {"note", "files split by hash of their base name; procedural environments and primitives are "
                           "seeded per split"}};
    std::ofstream(o.out_dir + "/assets_" + o.split + ".json") << lists.dump(1) << "\n";
    json meta = {{"split", o.split},     {"seed", o.seed},       {"count", o.count},
                 {"resolution", o.resolution}, {"assets_dir", o.assets_dir},
                 {"mesh_probability", o.mesh_probability}, {"compound_probability", o.compound_probability},
                 {"open_probability", o.open_probability}};
    std::ofstream(meta_path) << meta.dump(1) << "\n";
  }
  AssetCache asset_cache;
  ReflectanceMapCache rm_cache(16);
  std::mutex progress_mutex;
  std::atomic<int> done{0}, written{0}, skipped{0};
  std::string first_error;
  // Pairs in parallel (each also parallel inside); every pair is seeded independently, so
  // the output does not depend on scheduling.
  tbb::parallel_for(0, o.count, [&](int i) {
    {
      std::lock_guard<std::mutex> lock(progress_mutex);
      if (!first_error.empty()) return;
    }
    char name[32];
    std::snprintf(name, sizeof(name), "%06d", i);
    const std::string dir = o.out_dir + "/" + name;
    if (PairIsComplete(dir)) {
      ++skipped;
    } else {
      try {
        const json spec = RandomSceneSpec(o, assets, i);
        SpecContext ctx;
        ctx.assets_dir = o.assets_dir;
        ctx.cache = &asset_cache;
        const Scene scene = SceneFromSpec(spec, ctx);
        const PairRender pr = RenderPair(scene, &rm_cache);
        fs::create_directories(dir);
        std::ofstream(dir + "/scene.json") << spec.dump(1) << "\n";
        WritePairDirectory(dir, scene, pr);
        ++written;
      } catch (const std::exception& e) {
        std::lock_guard<std::mutex> lock(progress_mutex);
        if (first_error.empty()) first_error = std::string("pair ") + name + ": " + e.what();
        return;
      }
    }
    const int d = ++done;
    if (progress) {
      std::lock_guard<std::mutex> lock(progress_mutex);
      progress(d, o.count, std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
    }
  });
  if (!first_error.empty()) throw std::runtime_error(first_error);
  DatasetReport rep;
  rep.written = written;
  rep.skipped = skipped;
  rep.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  return rep;
}

}  // namespace reflpose
