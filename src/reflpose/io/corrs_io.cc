#include "reflpose/io/corrs_io.h"

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

namespace reflpose {
namespace {

using nlohmann::json;

[[noreturn]] void Fail(const std::string& path, const std::string& what) {
  throw std::runtime_error(path + ": " + what);
}

double Number(const std::string& path, const json& v, const std::string& where) {
  if (!v.is_number()) Fail(path, where + " is not a number");
  const double d = v.get<double>();
  if (!std::isfinite(d)) Fail(path, where + " is not finite");
  return d;
}

std::vector<double> Row(const std::string& path, const json& row, size_t expected,
                        const std::string& where) {
  if (!row.is_array()) Fail(path, where + " is not an array");
  if (row.size() != expected) {
    Fail(path, where + " has " + std::to_string(row.size()) + " numbers, expected " +
                   std::to_string(expected));
  }
  std::vector<double> out(expected);
  for (size_t k = 0; k < expected; ++k) {
    out[k] = Number(path, row[k], where + " column " + std::to_string(k));
  }
  return out;
}

std::vector<double> Weights(const std::string& path, const json& j, const char* key,
                            size_t n) {
  std::vector<double> w;
  if (!j.contains(key)) return w;
  const json& a = j[key];
  if (!a.is_array()) Fail(path, std::string("\"") + key + "\" is not an array");
  if (a.size() != n) {
    Fail(path, std::string("\"") + key + "\" has " + std::to_string(a.size()) +
                   " entries for " + std::to_string(n) + " rows");
  }
  for (size_t i = 0; i < n; ++i) {
    const double v = Number(path, a[i], std::string(key) + "[" + std::to_string(i) + "]");
    if (v < 0.0) Fail(path, std::string(key) + "[" + std::to_string(i) + "] is negative");
    w.push_back(v);
  }
  return w;
}

}  // namespace

CorrespondenceFile ReadCorrespondenceFile(const std::string& path) {
  if (std::filesystem::is_directory(path)) Fail(path, "is a directory, not a correspondence file");
  std::ifstream in(path);
  if (!in) Fail(path, "cannot open the file (does it exist and is it readable?)");
  json j;
  try {
    j = json::parse(in);
  } catch (const json::exception& e) {
    // parse errors and out-of-range numbers (e.g. 1e999) alike
    std::string msg = e.what();
    const size_t k = msg.find(']');
    Fail(path, "malformed JSON (" + (k == std::string::npos ? msg : msg.substr(k + 2)) + ")");
  }
  if (!j.is_object()) Fail(path, "expected a JSON object with \"pixel_normal\" and \"reflection\"");
  if (!j.contains("pixel_normal")) Fail(path, "missing \"pixel_normal\" array");
  if (!j["pixel_normal"].is_array()) Fail(path, "\"pixel_normal\" is not an array");
  if (j.contains("reflection") && !j["reflection"].is_array()) {
    Fail(path, "\"reflection\" is not an array");
  }
  CorrespondenceFile f;
  const json& pn = j["pixel_normal"];
  for (size_t i = 0; i < pn.size(); ++i) {
    const auto r = Row(path, pn[i], 10, "pixel_normal row " + std::to_string(i));
    PixelNormalCorr c;
    c.uv1 = Vec2(r[0], r[1]);
    c.uv2 = Vec2(r[2], r[3]);
    c.n1 = Vec3(r[4], r[5], r[6]);
    c.n2 = Vec3(r[7], r[8], r[9]);
    f.corrs.pixel_normal.push_back(c);
  }
  if (j.contains("reflection")) {
    const json& rf = j["reflection"];
    for (size_t i = 0; i < rf.size(); ++i) {
      const auto r = Row(path, rf[i], 6, "reflection row " + std::to_string(i));
      f.corrs.reflection.push_back(ReflectionCorr{Vec3(r[0], r[1], r[2]), Vec3(r[3], r[4], r[5])});
    }
  }
  f.corrs.pixel_normal_weight =
      Weights(path, j, "pixel_normal_weight", f.corrs.pixel_normal.size());
  f.corrs.reflection_weight = Weights(path, j, "reflection_weight", f.corrs.reflection.size());
  if (j.contains("pixel_normal_depth")) {  // optional: [d1, d2] or null per pixel_normal row
    const json& a = j["pixel_normal_depth"];
    if (!a.is_array()) Fail(path, "\"pixel_normal_depth\" is not an array");
    if (a.size() != f.corrs.pixel_normal.size()) {
      Fail(path, "\"pixel_normal_depth\" has " + std::to_string(a.size()) + " entries for " +
                     std::to_string(f.corrs.pixel_normal.size()) + " rows");
    }
    for (size_t i = 0; i < a.size(); ++i) {
      if (a[i].is_null()) continue;
      const auto r = Row(path, a[i], 2, "pixel_normal_depth[" + std::to_string(i) + "]");
      f.corrs.pixel_normal[i].d1 = r[0];
      f.corrs.pixel_normal[i].d2 = r[1];
    }
  }
  if (j.contains("step1")) {
    const json& s = j["step1"];
    if (!s.is_object()) Fail(path, "\"step1\" is not an object");
    for (const char* key : {"G21", "phi_rad", "theta_rad", "offset_px", "inliers"}) {
      if (!s.contains(key)) Fail(path, std::string("\"step1\" has no \"") + key + "\"");
    }
    Step1Result r;
    if (!s["G21"].is_array() || s["G21"].size() != 3) Fail(path, "\"step1\".G21 is not a 3 x 3 array");
    for (int a = 0; a < 3; ++a) {
      const auto row = Row(path, s["G21"][a], 3, "\"step1\".G21 row " + std::to_string(a));
      for (int b = 0; b < 3; ++b) r.model.G21(a, b) = row[b];
    }
    if (!(std::abs(r.model.G21.determinant()) > 1e-12)) Fail(path, "\"step1\".G21 is singular");
    r.model.angles.phi = Number(path, s["phi_rad"], "\"step1\".phi_rad");
    r.model.angles.theta = Number(path, s["theta_rad"], "\"step1\".theta_rad");
    r.model.offset = Number(path, s["offset_px"], "\"step1\".offset_px");
    if (s.contains("score")) r.score = Number(path, s["score"], "\"step1\".score");
    if (!s["inliers"].is_array()) Fail(path, "\"step1\".inliers is not an array");
    const size_t n = f.corrs.pixel_normal.size();
    r.inliers.assign(n, 0);
    for (size_t i = 0; i < s["inliers"].size(); ++i) {
      const json& v = s["inliers"][i];
      const std::string where = "\"step1\".inliers[" + std::to_string(i) + "]";
      if (!v.is_number_integer()) Fail(path, where + " is not a row index");
      const long long k = v.get<long long>();
      if (k < 0 || k >= static_cast<long long>(n)) {
        Fail(path, where + " = " + std::to_string(k) + " is not a pixel_normal row (0.." + std::to_string(n) + ")");
      }
      if (r.inliers[k]) Fail(path, where + " repeats row " + std::to_string(k));
      r.inliers[k] = 1;
      ++r.num_inliers;
    }
    if (r.num_inliers < 4) Fail(path, "\"step1\" has " + std::to_string(r.num_inliers) + " inliers; at least 4 are needed");
    r.ok = true;
    f.step1 = r;
  }
  if (j.contains("principal_point")) {
    const auto r = Row(path, j["principal_point"], 2, "\"principal_point\"");
    f.principal_point = Vec2(r[0], r[1]);
  }
  if (j.contains("pixels_per_unit")) {
    const double s = Number(path, j["pixels_per_unit"], "\"pixels_per_unit\"");
    if (!(s > 0.0)) Fail(path, "\"pixels_per_unit\" must be > 0");
    f.pixels_per_unit = s;
  }
  return f;
}

void WriteCorrespondenceFile(const CorrespondenceFile& f, const std::string& path) {
  json j;
  j["pixel_normal"] = json::array();
  for (const auto& c : f.corrs.pixel_normal) {
    j["pixel_normal"].push_back({c.uv1.x(), c.uv1.y(), c.uv2.x(), c.uv2.y(), c.n1.x(), c.n1.y(),
                                 c.n1.z(), c.n2.x(), c.n2.y(), c.n2.z()});
  }
  j["reflection"] = json::array();
  for (const auto& c : f.corrs.reflection) {
    j["reflection"].push_back({c.n1.x(), c.n1.y(), c.n1.z(), c.n2.x(), c.n2.y(), c.n2.z()});
  }
  if (!f.corrs.pixel_normal_weight.empty()) j["pixel_normal_weight"] = f.corrs.pixel_normal_weight;
  if (!f.corrs.reflection_weight.empty()) j["reflection_weight"] = f.corrs.reflection_weight;
  bool any_depth = false;
  for (const auto& c : f.corrs.pixel_normal) any_depth = any_depth || c.HasDepth();
  if (any_depth) {
    json d = json::array();
    for (const auto& c : f.corrs.pixel_normal) d.push_back(c.HasDepth() ? json{c.d1, c.d2} : json());
    j["pixel_normal_depth"] = d;
  }
  if (f.step1) {
    const Step1Result& r = *f.step1;
    if (!r.ok) throw std::runtime_error(path + ": a failed step 1 cannot be written");
    json s;
    s["G21"] = json::array();
    for (int a = 0; a < 3; ++a) s["G21"].push_back({r.model.G21(a, 0), r.model.G21(a, 1), r.model.G21(a, 2)});
    s["phi_rad"] = r.model.angles.phi;
    s["theta_rad"] = r.model.angles.theta;
    s["offset_px"] = r.model.offset;
    s["score"] = r.score;
    s["inliers"] = json::array();
    for (size_t i = 0; i < r.inliers.size(); ++i) {
      if (r.inliers[i]) s["inliers"].push_back(i);
    }
    j["step1"] = s;
  }
  if (f.principal_point) j["principal_point"] = {f.principal_point->x(), f.principal_point->y()};
  if (f.pixels_per_unit) j["pixels_per_unit"] = *f.pixels_per_unit;
  std::ofstream out(path);
  if (!out) throw std::runtime_error(path + ": cannot open for writing");
  out << std::setprecision(17) << j.dump() << "\n";
  if (!out) throw std::runtime_error(path + ": write failed");
}

}  // namespace reflpose
