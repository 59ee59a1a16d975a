#include "reflpose/render/scene_spec.h"

#include <sys/stat.h>

#include <fstream>
#include <limits>
#include <stdexcept>

#include "reflpose/core/rotation.h"

namespace reflpose {

using nlohmann::json;

namespace {

bool FileExists(const std::string& p) {
  struct stat st;
  return stat(p.c_str(), &st) == 0 && S_ISREG(st.st_mode);
}

[[noreturn]] void Fail(const std::string& msg) { throw std::runtime_error("scene spec: " + msg); }

double Num(const json& j, const char* key, double def, const std::string& where) {
  if (!j.contains(key)) return def;
  if (!j[key].is_number()) Fail(where + "." + key + " must be a number");
  return j[key].get<double>();
}

int Int(const json& j, const char* key, int def, const std::string& where) {
  if (!j.contains(key)) return def;
  if (!j[key].is_number_integer()) Fail(where + "." + key + " must be an integer");
  if (j[key].is_number_unsigned() ? j[key].get<uint64_t>() > uint64_t(std::numeric_limits<int>::max())
                                  : (j[key].get<int64_t>() > std::numeric_limits<int>::max() ||
                                     j[key].get<int64_t>() < std::numeric_limits<int>::min()))
    Fail(where + "." + key + " is out of the integer range");
  return j[key].get<int>();
}

Vec3 Vec(const json& j, const char* key, const Vec3& def, const std::string& where) {
  if (!j.contains(key)) return def;
  const json& a = j[key];
  if (a.is_number()) return Vec3::Constant(a.get<double>());
  if (!a.is_array() || a.size() != 3 || !a[0].is_number() || !a[1].is_number() || !a[2].is_number())
    Fail(where + "." + key + " must be [x, y, z] (or one number)");
  return Vec3(a[0].get<double>(), a[1].get<double>(), a[2].get<double>());
}

std::string Str(const json& j, const char* key, const std::string& def, const std::string& where) {
  if (!j.contains(key)) return def;
  if (!j[key].is_string()) Fail(where + "." + key + " must be a string");
  return j[key].get<std::string>();
}

void CheckRange(double v, double lo, double hi, const std::string& what) {
  if (!(v >= lo && v <= hi)) Fail(what + " must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
}

}  // namespace

json MatrixToJson(const Mat3& M) {
  json j = json::array();
  for (int r = 0; r < 3; ++r) j.push_back({M(r, 0), M(r, 1), M(r, 2)});
  return j;
}

Mat3 RotationFromJson(const json& j, const std::string& what) {
  if (!j.is_array() || j.size() != 3) Fail(what + " must be a 3x3 matrix as nested rows");
  Mat3 M;
  for (int r = 0; r < 3; ++r) {
    if (!j[r].is_array() || j[r].size() != 3) Fail(what + " must be a 3x3 matrix as nested rows");
    for (int c = 0; c < 3; ++c) {
      if (!j[r][c].is_number()) Fail(what + " has a non-numeric entry");
      M(r, c) = j[r][c].get<double>();
    }
  }
  if (!M.allFinite() || !IsRotation(M, 1e-4))
    Fail(what + " is not a rotation matrix (needs orthonormal rows and det +1)");
  return ProjectToRotation(M);
}

std::string ResolveAssetPath(const std::string& path, const SpecContext& ctx, const std::string& what) {
  if (path.empty()) Fail(what + " path is empty");
  if (path[0] == '/') {
    if (FileExists(path)) return path;
    Fail("unknown " + what + " path '" + path + "' (file does not exist)");
  }
  std::string tried;
  for (const std::string& dir : {ctx.base_dir, ctx.assets_dir}) {
    if (dir.empty() && !tried.empty()) continue;
    const std::string p = dir.empty() ? path : dir + "/" + path;
    if (FileExists(p)) return p;
    tried += (tried.empty() ? "" : ", ") + p;
  }
  Fail("unknown " + what + " path '" + path + "' (tried " + tried + "; pass --assets DIR for asset-relative paths)");
}

std::shared_ptr<Brdf> MaterialFromSpec(const json& m, const SpecContext& ctx) {
  if (!m.is_object()) Fail("material must be an object");
  const std::string type = Str(m, "type", "", "material");
  const Vec3 color = Vec(m, "color", Vec3(0.8, 0.8, 0.8), "material");
  if (color.minCoeff() < 0 || color.maxCoeff() > 1) Fail("material.color must be in [0, 1]");
  const double roughness = Num(m, "roughness", 0.2, "material");
  CheckRange(roughness, 0.0, 1.0, "material.roughness");
  if (type == "lambert") return std::make_shared<LambertBrdf>(color);
  if (type == "conductor") {
    if (m.contains("metal")) {
      const std::string dir = m.contains("ior_dir") ? Str(m, "ior_dir", "", "material")
                                                    : (ctx.assets_dir.empty() ? "brdf/ior" : ctx.assets_dir + "/brdf/ior");
      const std::string metal = Str(m, "metal", "", "material");
      return std::make_shared<ConductorBrdf>(LoadComplexIor(dir, metal), roughness, metal);
    }
    return std::make_shared<ConductorBrdf>(color, roughness);
  }
  if (type == "dielectric" || type == "principled") {
    const double metallic = Num(m, "metallic", 0.0, "material");
    if (type == "principled" && metallic >= 0.5) return std::make_shared<ConductorBrdf>(color, roughness);
    DielectricOptions o;
    o.color = color;
    o.roughness = roughness;
    o.ior = Num(m, "ior", 1.5, "material");
    // Blender's "specular" 0.5 == F0 of 0.04 (ior 1.5); scale the coat by specular / 0.5.
    o.specular_scale = type == "principled" ? Num(m, "specular", 0.5, "material") / 0.5
                                            : Num(m, "specular_scale", 1.0, "material");
    o.clearcoat = Num(m, "clearcoat", 0.0, "material");
    // Cycles 3.x weights the clearcoat lobe by 0.25 * clearcoat.
    if (type == "principled") o.clearcoat *= 0.25;
    o.clearcoat_roughness = Num(m, "clearcoat_roughness", 0.03, "material");
    CheckRange(o.clearcoat, 0.0, 1.0, "material.clearcoat");
    return std::make_shared<DielectricBrdf>(o);
  }
  if (type == "neural") {
    const std::string path = ResolveAssetPath(Str(m, "file", "", "material"), ctx, "neural BRDF");
    const bool clamp = m.value("clamp_albedo", true);
    const std::string key = "neural:" + path + (clamp ? "|clamp" : "|raw");
    if (ctx.cache) {
      std::lock_guard<std::mutex> lock(ctx.cache->mutex);
      auto it = ctx.cache->brdfs.find(key);
      if (it != ctx.cache->brdfs.end()) return it->second;
    }
    auto brdf = std::make_shared<NeuralBrdf>(path, clamp);  // estimates the albedo: once per file
    if (ctx.cache) {
      std::lock_guard<std::mutex> lock(ctx.cache->mutex);
      ctx.cache->brdfs.emplace(key, brdf);
    }
    return brdf;
  }
  Fail("unknown material.type '" + type + "' (use lambert, conductor, dielectric, principled or neural)");
}

std::shared_ptr<EnvironmentMap> EnvironmentFromSpec(const json& e, const SpecContext& ctx) {
  if (!e.is_object()) Fail("environment must be an object");
  Mat3 env_from_world = Mat3::Identity();
  if (e.contains("rotation")) env_from_world = RotationFromJson(e["rotation"], "environment.rotation");
  if (e.contains("rotation_z_rad")) env_from_world = RotZ(Num(e, "rotation_z_rad", 0, "environment")) * env_from_world;
  const double intensity = Num(e, "intensity", 1.0, "environment");
  if (!(intensity > 0)) Fail("environment.intensity must be > 0");
  Image img;
  std::string name;
  if (e.contains("file")) {
    name = ResolveAssetPath(Str(e, "file", "", "environment"), ctx, "environment map");
    const std::string key = name + "*" + std::to_string(intensity);
    if (ctx.cache) {
      std::lock_guard<std::mutex> lock(ctx.cache->mutex);
      auto it = ctx.cache->environments.find(key);
      if (it != ctx.cache->environments.end()) return std::make_shared<EnvironmentMap>(it->second, env_from_world);
    }
    try {
      img = ReadImageLinear(name);
    } catch (const std::exception& ex) {
      Fail(std::string("unreadable environment map: ") + ex.what());
    }
    if (img.channels == 4) {
      Image rgb(img.width, img.height, 3);
      for (size_t i = 0; i < size_t(img.width) * img.height; ++i)
        for (int k = 0; k < 3; ++k) rgb.data[i * 3 + k] = img.data[i * 4 + k];
      img = std::move(rgb);
    }
    if (img.channels != 3) Fail("environment map '" + name + "' must be an RGB image");
    if (intensity != 1.0)
      for (float& v : img.data) v *= float(intensity);
    auto data = std::make_shared<const EnvironmentData>(std::move(img), key);
    if (ctx.cache) {
      std::lock_guard<std::mutex> lock(ctx.cache->mutex);
      data = ctx.cache->environments.emplace(key, data).first->second;  // first writer wins
    }
    return std::make_shared<EnvironmentMap>(data, env_from_world);
  } else if (e.contains("procedural")) {
    ProceduralEnvOptions o;
    o.kind = ParseProceduralKind(Str(e, "procedural", "", "environment"));
    o.seed = uint64_t(Int(e, "seed", 0, "environment"));
    o.width = Int(e, "width", 256, "environment");
    if (e.contains("stops")) {
      if (!e["stops"].is_array() || e["stops"].size() != 2) Fail("environment.stops must be [min, max]");
      o.min_stops = e["stops"][0].get<double>();
      o.max_stops = e["stops"][1].get<double>();
    }
    img = MakeProceduralEnvironment(o);
    name = "procedural:" + ProceduralKindName(o.kind) + ":" + std::to_string(o.seed) + ":" + std::to_string(o.width);
  } else if (e.contains("uniform")) {
    const Vec3 c = Vec(e, "uniform", Vec3::Ones(), "environment");
    img = UniformEnvironment(64, 32, c);
    name = "uniform";
  } else {
    Fail("environment needs \"file\", \"procedural\" or \"uniform\"");
  }
  if (intensity != 1.0)
    for (float& v : img.data) v *= float(intensity);
  return std::make_shared<EnvironmentMap>(std::move(img), env_from_world, name + "*" + std::to_string(intensity));
}

namespace {

// A primitive's fields ("primitive", "size", "roundness", "minor_radius", "resolution", "seed",
// "bumps") from a shape or compound-part object.
PrimitiveOptions PrimitiveFromSpec(const json& s, const std::string& what) {
  PrimitiveOptions o;
  o.type = ParsePrimitiveType(Str(s, "primitive", "", what));
  o.size = Vec(s, "size", o.size, what);
  o.roundness = Num(s, "roundness", o.roundness, what);
  o.minor_radius = Num(s, "minor_radius", o.minor_radius, what);
  o.resolution = Int(s, "resolution", o.resolution, what);
  o.seed = uint64_t(Int(s, "seed", 0, what));
  if (s.contains("bumps")) {
    const json& b = s["bumps"];
    if (!b.is_object()) Fail(what + ".bumps must be an object ({\"count\", \"amplitude\", \"width\"})");
    o.bumps.count = Int(b, "count", 0, what + ".bumps");
    o.bumps.amplitude = Num(b, "amplitude", o.bumps.amplitude, what + ".bumps");
    o.bumps.width = Num(b, "width", o.bumps.width, what + ".bumps");
  }
  return o;
}

std::shared_ptr<TriangleMesh> ShapeFromSpec(const json& s, const SpecContext& ctx) {
  if (!s.is_object()) Fail("shape must be an object");
  auto mesh = std::make_shared<TriangleMesh>();
  if (s.contains("mesh")) {
    const std::string up = Str(s, "up_axis", "y", "shape");
    if (up != "y" && up != "z") Fail("shape.up_axis must be \"y\" or \"z\"");
    const std::string path = ResolveAssetPath(Str(s, "mesh", "", "shape"), ctx, "mesh");
    const std::string key = path + "|" + up;
    std::shared_ptr<const TriangleMesh> cached;
    if (ctx.cache) {
      std::lock_guard<std::mutex> lock(ctx.cache->mutex);
      auto it = ctx.cache->meshes.find(key);
      if (it != ctx.cache->meshes.end()) cached = it->second;
    }
    if (cached) {
      *mesh = *cached;
    } else {
      *mesh = LoadMesh(path, up == "y" ? MeshUpAxis::kYUp : MeshUpAxis::kZUp);
      if (ctx.cache) {
        std::lock_guard<std::mutex> lock(ctx.cache->mutex);
        ctx.cache->meshes[key] = std::make_shared<const TriangleMesh>(*mesh);
      }
    }
  } else if (s.contains("primitive")) {
    *mesh = MakePrimitive(PrimitiveFromSpec(s, "shape"));
  } else if (s.contains("compound")) {
    const json& c = s["compound"];
    if (!c.is_array() || c.empty()) Fail("shape.compound must be a non-empty array of parts");
    std::vector<CompoundPart> parts;
    for (size_t k = 0; k < c.size(); ++k) {
      const std::string what = "shape.compound[" + std::to_string(k) + "]";
      if (!c[k].is_object()) Fail(what + " must be an object");
      CompoundPart part;
      part.primitive = PrimitiveFromSpec(c[k], what);
      part.scale = Num(c[k], "scale", part.scale, what);
      if (!(part.scale > 0.0)) Fail(what + ".scale must be > 0");
      if (c[k].contains("part_rotation")) part.rotation = RotationFromJson(c[k]["part_rotation"], what + ".part_rotation");
      part.offset = Vec(c[k], "offset", part.offset, what);
      parts.push_back(part);
    }
    *mesh = MakeCompound(parts);
  } else {
    Fail("shape needs \"mesh\" (path), \"primitive\" (ellipsoid, rounded_box, cylinder, torus) or \"compound\" (parts)");
  }
  if (s.contains("openings")) {  // windows cut into the shape (in its own frame, before rotation)
    const json& ops = s["openings"];
    if (!ops.is_array()) Fail("shape.openings must be an array of {\"direction\": [x, y, z], \"radius\": r}");
    std::vector<Opening> cuts;
    for (size_t k = 0; k < ops.size(); ++k) {
      const std::string what = "shape.openings[" + std::to_string(k) + "]";
      if (!ops[k].is_object()) Fail(what + " must be an object");
      Opening o;
      o.direction = Vec(ops[k], "direction", o.direction, what);
      o.radius = Num(ops[k], "radius", o.radius, what);
      if (!(o.direction.norm() > 0)) Fail(what + ".direction must be non-zero");
      if (!(o.radius > 0)) Fail(what + ".radius must be > 0");
      cuts.push_back(o);
    }
    try {
      CutOpenings(mesh.get(), cuts);
    } catch (const std::exception& e) {
      Fail(std::string("shape.openings: ") + e.what());
    }
  }
  if (s.contains("rotation")) mesh->ApplyLinear(RotationFromJson(s["rotation"], "shape.rotation"));
  if (s.contains("stretch")) {  // GBR-like stretched variants: per-axis scale in world axes
    const Vec3 st = Vec(s, "stretch", Vec3::Ones(), "shape");
    if (!(st.minCoeff() > 0)) Fail("shape.stretch must be > 0");
    mesh->ApplyLinear(st.asDiagonal());
  }
  return mesh;
}

RenderOptions OptionsFromSpec(const json& o) {
  RenderOptions r;
  if (!o.is_object()) Fail("options must be an object");
  r.supersampling = Int(o, "supersampling", r.supersampling, "options");
  r.rm.resolution = Int(o, "rm_resolution", r.rm.resolution, "options");
  r.rm.brdf_samples = Int(o, "rm_brdf_samples", r.rm.brdf_samples, "options");
  r.rm.env_samples = Int(o, "rm_env_samples", r.rm.env_samples, "options");
  if (o.contains("rm_adaptive")) {
    if (!o["rm_adaptive"].is_boolean()) Fail("options.rm_adaptive must be true or false");
    r.rm.adaptive = o["rm_adaptive"].get<bool>();
  }
  const std::string shading = Str(o, "shading", "rm", "options");
  if (shading == "rm") r.shading = ShadingMode::kReflectanceMap;
  else if (shading == "occlusion") r.shading = ShadingMode::kOcclusion;
  else Fail("options.shading must be \"rm\" or \"occlusion\"");
  r.occlusion_samples = Int(o, "occlusion_samples", r.occlusion_samples, "options");
  if (o.contains("interreflection")) {
    if (!o["interreflection"].is_boolean()) Fail("options.interreflection must be true or false");
    r.interreflection = o["interreflection"].get<bool>();
  }
  r.interreflection_samples = Int(o, "interreflection_samples", r.interreflection_samples, "options");
  r.exposure_stops = Num(o, "exposure_stops", r.exposure_stops, "options");
  r.noise_sigma = Num(o, "noise_sigma", r.noise_sigma, "options");
  // Beyond these the radiance overflows to Inf / NaN pixels.
  CheckRange(r.exposure_stops, -60.0, 60.0, "options.exposure_stops");
  CheckRange(r.noise_sigma, 0.0, 1e3, "options.noise_sigma");
  r.png_white = Num(o, "png_white", r.png_white, "options");
  r.max_pixel_corrs = Int(o, "max_pixel_corrs", r.max_pixel_corrs, "options");
  r.reflection_corr_grid = Int(o, "reflection_corr_grid", r.reflection_corr_grid, "options");
  r.seed = uint64_t(Int(o, "seed", 0, "options"));
  r.rm.seed = r.seed;
  try {
    r.Check();
  } catch (const std::exception& e) {
    Fail(std::string("options: ") + e.what());
  }
  return r;
}

}  // namespace

Scene SceneFromSpec(const json& spec, const SpecContext& ctx) {
  if (!spec.is_object()) Fail("top level must be a JSON object");
  Scene scene;
  // Resolution first: cheapest to check.
  int w = 128, h = 128;
  if (spec.contains("resolution")) {
    const json& r = spec["resolution"];
    // Read wide, so that a huge value is refused instead of wrapping around.
    auto side = [](const json& v) {
      return v.is_number_unsigned() ? int64_t(std::min<uint64_t>(v.get<uint64_t>(), uint64_t(1) << 40)) : v.get<int64_t>();
    };
    int64_t w64 = 0, h64 = 0;
    if (r.is_number_integer()) {
      w64 = h64 = side(r);
    } else if (r.is_array() && r.size() == 2 && r[0].is_number_integer() && r[1].is_number_integer()) {
      w64 = side(r[0]);
      h64 = side(r[1]);
    } else {
      Fail("resolution must be an integer or [width, height]");
    }
    if (w64 <= 0 || h64 <= 0 || w64 > 8192 || h64 > 8192)
      Fail("resolution must be in [1, 8192], got " + std::to_string(w64) + "x" + std::to_string(h64));
    w = int(w64);
    h = int(h64);
  }
  if (w <= 0 || h <= 0 || w > 8192 || h > 8192)
    Fail("resolution must be in [1, 8192], got " + std::to_string(w) + "x" + std::to_string(h));
  const double ppu = Num(spec, "pixels_per_unit", std::min(w, h) / 2.2, "spec");
  // Far outside this range the camera rays' origins overflow the ray tracer's precision.
  if (!(ppu >= 1e-6 && ppu <= 1e9)) Fail("pixels_per_unit must be in [1e-6, 1e9]");
  if (!spec.contains("R1")) Fail("missing R1 (3x3 world-to-camera-1 rotation)");
  const Mat3 R1 = RotationFromJson(spec["R1"], "R1");
  Mat3 R2;
  if (spec.contains("R2")) {
    R2 = RotationFromJson(spec["R2"], "R2");
  } else if (spec.contains("R21")) {
    R2 = RotationFromJson(spec["R21"], "R21").transpose() * R1;
  } else if (spec.contains("euler_zxz_deg")) {
    const json& e = spec["euler_zxz_deg"];
    if (!e.is_array() || e.size() != 3 || !e[0].is_number() || !e[1].is_number() || !e[2].is_number())
      Fail("euler_zxz_deg must be [phi, eta, theta] (three numbers, degrees)");
    const Mat3 R21 = EulerZXZToRotation<double>(DegToRad(e[0].get<double>()), DegToRad(e[1].get<double>()),
                                                DegToRad(e[2].get<double>()));
    R2 = R21.transpose() * R1;
  } else {
    Fail("missing R2 (or R21, or euler_zxz_deg)");
  }
  scene.camera1 = OrthoCamera::Centered(R1, w, h, ppu);
  scene.camera2 = OrthoCamera::Centered(R2, w, h, ppu);
  scene.options = OptionsFromSpec(spec.value("options", json::object()));
  if (!spec.contains("shape")) Fail("missing shape");
  if (!spec.contains("environment")) Fail("missing environment");
  if (!spec.contains("material")) Fail("missing material");
  scene.mesh = ShapeFromSpec(spec["shape"], ctx);
  const double depth_scale = Num(spec, "depth_scale_along_view1", 1.0, "spec");
  if (!(depth_scale > 0)) Fail("depth_scale_along_view1 must be > 0");
  if (depth_scale != 1.0) {  // scale along view 1's optical axis (world direction R1^T e_z)
    const Vec3 a = R1.transpose().col(2);
    scene.mesh->ApplyLinear(Mat3::Identity() + (depth_scale - 1.0) * a * a.transpose());
  }
  scene.env = EnvironmentFromSpec(spec["environment"], ctx);
  scene.brdf = MaterialFromSpec(spec["material"], ctx);
  scene.description_json = spec.dump();
  scene.Check();
  return scene;
}

Scene LoadSceneSpec(const std::string& path, const std::string& assets_dir) {
  if (!FileExists(path)) throw std::runtime_error("cannot read scene spec '" + path + "': not an existing regular file");
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read scene spec '" + path + "': file does not exist or is unreadable");
  json spec;
  try {
    in >> spec;
  } catch (const std::exception& e) {
    throw std::runtime_error("scene spec '" + path + "' is not valid JSON: " + e.what());
  }
  SpecContext ctx;
  const size_t slash = path.find_last_of('/');
  ctx.base_dir = slash == std::string::npos ? "." : path.substr(0, slash);
  ctx.assets_dir = assets_dir;
  return SceneFromSpec(spec, ctx);
}

json SpecFromBlenderGroundTruth(const json& gt) {
  json s;
  const json& size = gt.at("image_size");
  s["resolution"] = {size[0], size[1]};
  s["pixels_per_unit"] = gt.at("pixels_per_world_unit");
  s["R1"] = gt.at("R1");
  s["R2"] = gt.at("R2");
  s["shape"] = {{"mesh", gt.at("mesh")}, {"up_axis", "y"}};
  s["depth_scale_along_view1"] = gt.value("depth_scale_along_view1", 1.0);
  s["environment"] = {{"file", gt.at("hdri")}, {"rotation_z_rad", gt.value("env_rotation_z_rad", 0.0)}};
  json m = gt.at("material");
  json mat = {{"type", "principled"}};
  for (const char* k : {"color", "metallic", "roughness", "specular", "clearcoat", "clearcoat_roughness"})
    if (m.contains(k)) mat[k] = m[k];
  s["material"] = mat;
  return s;
}

}  // namespace reflpose
