// Scene specs (JSON, documented in docs/render.md "Scene spec") -> Scene: the factory
// from a description to shapes, environments, materials and cameras (pbrt-v4 style).
#pragma once

#include <map>
#include <memory>
#include <mutex>
#include <string>

#include <nlohmann/json.hpp>

#include "reflpose/render/brdf.h"
#include "reflpose/render/environment.h"
#include "reflpose/render/renderer.h"

namespace reflpose {

// Loaded assets reused across scenes (dataset generation): meshes, file environments
// (image, sampling CDF and irradiance table, shared by every rotation of the map) and
// neural BRDFs (weights and their albedo estimate). Procedural environments are not kept
// (each is seeded per pair).
struct AssetCache {
  std::mutex mutex;
  std::map<std::string, std::shared_ptr<const TriangleMesh>> meshes;       // key: path|up_axis
  std::map<std::string, std::shared_ptr<const EnvironmentData>> environments;  // key: path*intensity
  std::map<std::string, std::shared_ptr<Brdf>> brdfs;                      // key: neural:path|clamp
};

struct SpecContext {
  std::string base_dir;         // directory of the spec file: relative paths are tried here first
  std::string assets_dir;       // then here (e.g. ../shared/assets); may be empty
  AssetCache* cache = nullptr;  // optional
};

// Builds a scene from a spec. Throws std::runtime_error with a one-line message naming
// the offending field on any problem (unknown mesh path, unreadable HDR, invalid
// rotation matrix, resolution 0, unknown keys' values, ...).
Scene SceneFromSpec(const nlohmann::json& spec, const SpecContext& context);
// Reads the spec file and builds the scene (base_dir = the file's directory).
Scene LoadSceneSpec(const std::string& path, const std::string& assets_dir = "");

// A spec that re-renders a Blender pair of ../shared/pairs from its gt.json (mesh, hdri,
// env rotation, Principled material, R1, R2, image size, pixels per unit, depth scale).
nlohmann::json SpecFromBlenderGroundTruth(const nlohmann::json& gt);

// Materials and environments from their spec objects (used by the dataset generator).
std::shared_ptr<Brdf> MaterialFromSpec(const nlohmann::json& material, const SpecContext& context);
std::shared_ptr<EnvironmentMap> EnvironmentFromSpec(const nlohmann::json& environment, const SpecContext& context);

// Resolves a relative asset path against base_dir then assets_dir; throws naming `what`
// and the places searched if the file does not exist.
std::string ResolveAssetPath(const std::string& path, const SpecContext& context, const std::string& what);

// 3x3 rotation from nested rows; throws if malformed or not a rotation (tolerance 1e-4).
Mat3 RotationFromJson(const nlohmann::json& j, const std::string& what);
nlohmann::json MatrixToJson(const Mat3& M);

}  // namespace reflpose
