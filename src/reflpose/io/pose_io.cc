#include "reflpose/io/pose_io.h"

#include <algorithm>
#include <fstream>
#include <iomanip>
#include <stdexcept>

#include "reflpose/core/rotation.h"
#include "reflpose/io/json_util.h"

namespace reflpose {
namespace {

using nlohmann::json;

json Indices(const std::vector<char>& mask) {
  json a = json::array();
  for (size_t i = 0; i < mask.size(); ++i) {
    if (mask[i]) a.push_back(i);
  }
  return a;
}

int Count(const std::vector<char>& m) { return static_cast<int>(std::count(m.begin(), m.end(), 1)); }

}  // namespace

Mat3 JsonToMat(const json& j, const std::string& what) {
  if (!j.is_array() || j.size() != 3) throw std::runtime_error(what + " must be a 3x3 list of rows");
  Mat3 M;
  for (int r = 0; r < 3; ++r) {
    if (!j[r].is_array() || j[r].size() != 3) throw std::runtime_error(what + " must be a 3x3 list of rows");
    for (int c = 0; c < 3; ++c) {
      if (!j[r][c].is_number()) throw std::runtime_error(what + " has a non-numeric entry");
      M(r, c) = j[r][c].get<double>();
    }
  }
  return M;
}

void WriteJsonFile(const json& j, const std::string& path) {
  std::ofstream out(path);
  if (!out) throw std::runtime_error(path + ": cannot open for writing");
  out << std::setw(1) << j << "\n";
  if (!out) throw std::runtime_error(path + ": write failed");
}

void SetNullPose(json* j) {
  (*j)["R21"] = nullptr;
  (*j)["euler_zxz_deg"] = nullptr;
  (*j)["gbr1"] = nullptr;
  (*j)["gbr2"] = nullptr;
  (*j)["t21"] = {nullptr, nullptr, nullptr};
}

json PoseReportToJson(const SolverReport& r, const SolverOptions& opt) {
  json j;
  j["eta_resolved"] = r.eta_resolved;
  j["message"] = r.message;
  if (r.eta_resolved) {
    j["R21"] = MatToJson(r.R21);
    j["euler_zxz_deg"] = {RadToDeg(r.euler.phi), RadToDeg(r.euler.eta), RadToDeg(r.euler.theta)};
    j["gbr1"] = {r.g1.mu, r.g1.nu, r.g1.lambda};
    j["gbr2"] = {r.g2.mu, r.g2.nu, r.g2.lambda};
    const Vec3& t = r.translation.t21_min_norm;
    j["t21"] = r.translation.ok ? json{t.x(), t.y(), nullptr} : json{nullptr, nullptr, nullptr};
    j["translation"] = {
        {"observable_direction", VecToJson(r.translation.observable_direction)},
        {"observable_value", r.translation.observable_value},
        {"unobservable_directions",
         {VecToJson(r.translation.unobservable_1), VecToJson(r.translation.unobservable_2)}},
        {"units", opt.pixels_per_unit == 1.0 ? "pixels (pixels_per_unit = 1)" : "world units"},
        {"note", "only the component along observable_direction is determined; t21 is its "
                 "minimum-norm representative with tz = 0"},
        {"rms_spread_px", r.translation.rms_residual_px}};
  } else {
    SetNullPose(&j);
  }
  j["joint_refined"] = r.joint_refined;
  j["step1"] = {{"ok", r.step1.ok},
                {"score_g1", r.step1.score},
                {"ransac_score_g1", r.step1.ransac_score},
                {"iterations", r.step1.iterations},
                {"hypotheses", r.step1.num_models}};
  if (r.step1.ok) {
    j["step1"]["G21"] = MatToJson(r.step1.model.G21);
    j["step1"]["phi_deg"] = RadToDeg(r.step1.model.angles.phi);
    j["step1"]["theta_deg"] = RadToDeg(r.step1.model.angles.theta);
    j["step1"]["pixel_offset_px"] = r.step1.model.offset;
  }
  j["step2"] = {{"ok", r.step2.ok},
                {"eta_deg", RadToDeg(r.step2.eta)},
                {"score_g2", r.step2.score},
                {"decompositions", r.step2.num_evaluated},
                {"rejected_by_check", r.step2.num_rejected}};
  if (r.step2.ok) j["step2"]["R21"] = MatToJson(r.step2.decomposition.R21);
  j["inliers"] = {{"pixel_normal", Count(r.pixel_normal_inliers)},
                  {"pixel_normal_total", r.step1.inliers.size()},
                  {"reflection", Count(r.reflection_inliers)},
                  {"reflection_total", r.step2.inliers.size()},
                  {"pixel_normal_indices", Indices(r.pixel_normal_inliers)},
                  {"reflection_indices", Indices(r.reflection_inliers)}};
  j["timing_s"] = {{"step1", r.step1.time_s},
                   {"step2", r.step2.time_s},
                   {"joint", r.time_joint_s},
                   {"total", r.time_total_s}};
  j["convention"] = "R21 = R1 R2^T maps camera-2 to camera-1 coordinates (OpenCV axes, orthographic); "
                    "euler_zxz_deg = [phi, eta, theta] with R21 = Rz(phi) Rx(eta) Rz(-theta)";
  return j;
}

}  // namespace reflpose
