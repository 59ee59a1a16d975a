#include "reflpose/render/pair_io.h"

#include <sys/stat.h>

#include <cstdio>
#include <fstream>
#include <iomanip>
#include <stdexcept>

#include "reflpose/core/rotation.h"
#include "reflpose/render/scene_spec.h"

namespace reflpose {

using nlohmann::json;

namespace {

bool Exists(const std::string& p) {
  struct stat st;
  return stat(p.c_str(), &st) == 0;
}

void WriteJson(const json& j, const std::string& path) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp);
    if (!out) throw std::runtime_error("cannot write '" + path + "' (check the directory is writable)");
    out << std::setprecision(17) << j.dump(1) << "\n";
    if (!out) throw std::runtime_error("cannot write '" + path + "': write failed");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) throw std::runtime_error("cannot rename '" + tmp + "'");
}

Image NormalImage(const Image& n) { return n; }

}  // namespace

void WritePairDirectory(const std::string& dir, const Scene& scene, const PairRender& pr,
                        const PairWriteOptions& o) {
  const ViewImages* views[2] = {&pr.view1, &pr.view2};
  for (int k = 0; k < 2; ++k) {
    const std::string s = std::to_string(k + 1);
    const ViewImages& v = *views[k];
    WriteExr(dir + "/view" + s + ".exr", v.radiance, o.half_float);
    WritePng(dir + "/view" + s + ".png", ToneMap(v.radiance, v.coverage, scene.options.png_white));
    WriteMask(dir + "/mask" + s + ".png", v.coverage);
    WriteExr(dir + "/normal" + s + ".exr", NormalImage(v.normal), o.half_float);
    WriteExr(dir + "/depth" + s + ".exr", v.depth, o.half_float);
    if (v.rm) {
      WriteExr(dir + "/rm" + s + "_normal.exr", v.rm->ToImage(RmLayout::kNormal, o.rm_image_size));
      WriteExr(dir + "/rm" + s + "_reflection.exr", v.rm->ToImage(RmLayout::kReflection, o.rm_image_size));
    }
  }
  // Dense correspondences: always float (half would quantise positions to ~0.06 px).
  if (!pr.corrs.dense12.empty()) WriteExr(dir + "/corr12.exr", pr.corrs.dense12);
  if (!pr.corrs.dense21.empty()) WriteExr(dir + "/corr21.exr", pr.corrs.dense21);
  WriteExr(dir + "/rm_corr12.exr", ReflectionLayoutCorrespondenceMap(pr.R21, o.rm_image_size));
  json c;
  c["pixel_normal"] = json::array();
  for (const PixelNormalCorr& p : pr.corrs.pixel_normal)
    c["pixel_normal"].push_back({p.uv1.x(), p.uv1.y(), p.uv2.x(), p.uv2.y(), p.n1.x(), p.n1.y(), p.n1.z(), p.n2.x(),
                                 p.n2.y(), p.n2.z()});
  c["reflection"] = json::array();
  for (const ReflectionCorr& r : pr.corrs.reflection)
    c["reflection"].push_back({r.n1.x(), r.n1.y(), r.n1.z(), r.n2.x(), r.n2.y(), r.n2.z()});
  c["principal_point"] = {scene.camera1.cu, scene.camera1.cv};
  c["pixels_per_unit"] = scene.camera1.scale;
  WriteJson(c, dir + "/pair.corrs.json");

  json gt;
  gt["R1"] = MatrixToJson(pr.R1);
  gt["R2"] = MatrixToJson(pr.R2);
  gt["R21"] = MatrixToJson(pr.R21);
  gt["euler_zxz_deg"] = [&] {
    const EulerZXZ e = RotationToEulerZXZ(pr.R21);
    return json{RadToDeg(e.phi), RadToDeg(e.eta), RadToDeg(e.theta)};
  }();
  gt["convention"] =
      "R_k maps world to camera k (OpenCV axes: x right, y down, z forward); R21 = R1 R2^T maps camera-2 to "
      "camera-1 coordinates; orthographic u = s x + c_u, v = s y + c_v";
  gt["image_size"] = {scene.camera1.width, scene.camera1.height};
  gt["pixels_per_unit"] = scene.camera1.scale;
  gt["principal_point"] = {scene.camera1.cu, scene.camera1.cv};
  gt["renderer"] = "reflpose render (reflectance-map shading, eq. 6; docs/render.md)";
  gt["environment"] = {{"name", scene.env->name()},
                       {"env_from_world", MatrixToJson(scene.env->env_from_world())},
                       {"dynamic_range_stops", scene.env->DynamicRangeStops()}};
  gt["material_key"] = scene.brdf->Key();
  gt["triangles"] = scene.mesh->triangles.size();
  gt["correspondence_counts"] = {{"pixel_normal", pr.corrs.pixel_normal.size()},
                                 {"reflection", pr.corrs.reflection.size()}};
  gt["rm_image_size"] = o.rm_image_size;
  gt["files"] = {"view{1,2}.exr/.png", "mask{1,2}.png", "normal{1,2}.exr", "depth{1,2}.exr",
                 "rm{1,2}_{normal,reflection}.exr", "corr12.exr", "corr21.exr", "rm_corr12.exr",
                 "pair.corrs.json", "scene.json", "gt.json"};
  try {
    gt["scene"] = json::parse(scene.description_json);
  } catch (...) {
    gt["scene"] = scene.description_json;
  }
  WriteJson(gt, dir + "/gt.json");
}

bool PairIsComplete(const std::string& dir) { return Exists(dir + "/gt.json"); }

GroundTruthPair ReadGroundTruthPair(const std::string& dir) {
  GroundTruthPair g;
  const std::string path = dir + "/gt.json";
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read ground truth '" + path + "': file does not exist");
  try {
    in >> g.gt;
    g.R1 = RotationFromJson(g.gt.at("R1"), path + " R1");
    g.R2 = RotationFromJson(g.gt.at("R2"), path + " R2");
    g.R21 = g.gt.contains("R21") ? RotationFromJson(g.gt.at("R21"), path + " R21") : Mat3(g.R1 * g.R2.transpose());
  } catch (const std::exception& e) {
    throw std::runtime_error("cannot read ground truth '" + path + "': " + e.what());
  }
  if ((g.R21 - g.R1 * g.R2.transpose()).cwiseAbs().maxCoeff() > 1e-4)
    throw std::runtime_error("ground truth '" + path + "': R21 != R1 R2^T");
  if (g.gt.contains("pixels_per_unit")) g.pixels_per_unit = g.gt["pixels_per_unit"].get<double>();
  else if (g.gt.contains("pixels_per_world_unit")) g.pixels_per_unit = g.gt["pixels_per_world_unit"].get<double>();
  auto exr = [&](const char* name, Image* out, bool grey = false) {
    const std::string p = dir + "/" + name;
    if (!Exists(p)) return;
    *out = ReadExr(p);
    if (grey && out->channels > 1) {  // Y files come back replicated to RGB
      Image g1(out->width, out->height, 1);
      for (size_t i = 0; i < g1.data.size(); ++i) g1.data[i] = out->data[i * out->channels];
      *out = std::move(g1);
    }
  };
  exr("view1.exr", &g.view1);
  exr("view2.exr", &g.view2);
  exr("normal1.exr", &g.normal1);
  exr("normal2.exr", &g.normal2);
  exr("depth1.exr", &g.depth1, true);
  exr("depth2.exr", &g.depth2, true);
  exr("rm1_reflection.exr", &g.rm1_reflection);
  exr("rm2_reflection.exr", &g.rm2_reflection);
  exr("rm1_normal.exr", &g.rm1_normal);
  exr("rm2_normal.exr", &g.rm2_normal);
  exr("corr12.exr", &g.dense12);
  exr("corr21.exr", &g.dense21);
  exr("rm_corr12.exr", &g.rm_corr12);
  if (Exists(dir + "/mask1.png")) g.mask1 = ReadMask(dir + "/mask1.png");
  if (Exists(dir + "/mask2.png")) g.mask2 = ReadMask(dir + "/mask2.png");
  const std::string cp = dir + "/pair.corrs.json";
  if (Exists(cp)) {
    std::ifstream ci(cp);
    json c;
    try {
      ci >> c;
      Correspondences corrs;
      for (const json& r : c.at("pixel_normal")) {
        if (r.size() != 10) throw std::runtime_error("pixel_normal row of length != 10");
        PixelNormalCorr p;
        p.uv1 = Vec2(r[0], r[1]);
        p.uv2 = Vec2(r[2], r[3]);
        p.n1 = Vec3(r[4], r[5], r[6]);
        p.n2 = Vec3(r[7], r[8], r[9]);
        corrs.pixel_normal.push_back(p);
      }
      for (const json& r : c.value("reflection", json::array())) {
        if (r.size() != 6) throw std::runtime_error("reflection row of length != 6");
        corrs.reflection.push_back({Vec3(r[0], r[1], r[2]), Vec3(r[3], r[4], r[5])});
      }
      g.corrs = std::move(corrs);
    } catch (const std::exception& e) {
      throw std::runtime_error("cannot read '" + cp + "': " + e.what());
    }
  }
  return g;
}

}  // namespace reflpose
