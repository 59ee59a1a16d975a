#include "reflpose/pipeline/estimate_output.h"

#include <cmath>
#include <stdexcept>

#include "reflpose/core/rotation.h"
#include "reflpose/io/camera_viz.h"
#include "reflpose/io/display.h"
#include "reflpose/io/match_viz.h"
#include "reflpose/io/pose_io.h"
#include "reflpose/shape/silhouette.h"

namespace reflpose {
namespace {

using nlohmann::json;

json Mat(const Mat3& M) {
  json j = json::array();
  for (int i = 0; i < 3; ++i) j.push_back({M(i, 0), M(i, 1), M(i, 2)});
  return j;
}
json GbrJson(const Gbr& g) { return {g.mu, g.nu, g.lambda}; }

// Camera-frame points (x, y from the pixel centre relative to the principal point, z =
// depth, all in input pixels) and normals of a view's object pixels.
void SurfacePoints(const Image& depth, const Image& normals, const Image& mask, const Crop& crop, const Vec2& principal,
                   std::vector<Vec3>* pts, std::vector<Vec3>* nrm) {
  for (int y = 0; y < mask.height; ++y)
    for (int x = 0; x < mask.width; ++x) {
      if (!(mask.at(x, y) > 0.5f)) continue;
      const Vec2 p = crop.ToInput(Vec2(x + 0.5, y + 0.5)) - principal;
      pts->push_back(Vec3(p.x(), p.y(), depth.at(x, y)));
      nrm->push_back(Vec3(normals.at(x, y, 0), normals.at(x, y, 1), normals.at(x, y, 2)));
    }
}

}  // namespace

json EstimateToJson(const EstimateResult& r, const EstimateOptions& o) {
  json j;
  j["method"] = o.use_rm ? (o.rounds > 0 ? "full" : "no-joint") : "no-rm";
  j["ok"] = r.ok;
  j["message"] = r.message;
  // The silhouette check (docs/matching.md "Silhouette widths"): null when not computed.
  j["silhouette_width_mismatch"] = r.silhouette_mismatch >= 0.0 ? json(r.silhouette_mismatch) : json(nullptr);
  j["silhouette_check"] = r.silhouette_mismatch < 0.0 ? "not run" : (r.silhouette_mismatch > kSilhouetteMismatchWarning ? "fail" : "pass");
  const EulerZXZ e = RotationToEulerZXZ(r.R21);
  if (r.ok) {
    j["R21"] = Mat(r.R21);
    j["euler_zxz_deg"] = {RadToDeg(e.phi), RadToDeg(e.eta), RadToDeg(e.theta)};
    if (o.use_rm) {
      j["gbr1"] = GbrJson(r.g1);
      j["gbr2"] = GbrJson(r.g2);
    } else {
      j["gbr1"] = nullptr;  // the w/o-RM ablation ignores the GBR
      j["gbr2"] = nullptr;
    }
    const TranslationEstimate& t = r.report.translation;
    j["t21"] = o.use_rm && t.ok ? json{t.t21_min_norm.x(), t.t21_min_norm.y(), nullptr} : json{nullptr, nullptr, nullptr};
    if (o.use_rm && t.ok) {
      j["translation"] = {{"observable_direction", {t.observable_direction.x(), t.observable_direction.y(), t.observable_direction.z()}},
                          {"observable_value_px", t.observable_value},
                          {"units", "input pixels (pixels_per_unit = 1)"}};
    }
  } else {
    SetNullPose(&j);
  }
  const EstimateRound* last_ok = nullptr;
  json rounds = json::array();
  for (const EstimateRound& rr : r.rounds) {
    json x = {{"round", rr.round},
              {"ok", rr.ok},
              {"message", rr.message},
              {"matches", {{"pixel_normal", rr.pixel_matches}, {"reflection", rr.reflection_matches}}},
              {"inliers", {{"pixel_normal", rr.pixel_inliers}, {"reflection", rr.reflection_inliers}}},
              {"match_note", rr.match_note},
              {"strategy", rr.strategy},
              {"seed_note", rr.seed_note},
              {"mean_consolidation_deg", rr.mean_consolidation_deg},
              {"timing_s", {{"consolidate", rr.time_consolidate_s}, {"rms", rr.time_rm_s}, {"match", rr.time_match_s}, {"solve", rr.time_solve_s}}}};
    if (rr.ok) {
      const EulerZXZ re = RotationToEulerZXZ(rr.R21);
      x["R21"] = Mat(rr.R21);
      x["euler_zxz_deg"] = {RadToDeg(re.phi), RadToDeg(re.eta), RadToDeg(re.theta)};
      x["change_deg"] = rr.change_deg;
      if (rr.round0_rm_score > -1.0) x["round0_rm_score"] = rr.round0_rm_score;
      if (o.use_rm) {
        x["gbr1_round"] = GbrJson(rr.g1);
        x["gbr2_round"] = GbrJson(rr.g2);
      }
      if (!r.rm_search.kept && (r.kept_round < 0 || rr.round <= r.kept_round)) last_ok = &rr;  // the kept round's inliers
    }
    rounds.push_back(x);
  }
  j["rounds"] = rounds;
  j["kept_round"] = r.kept_round;
  if (r.rm_search.ran) {
    json c = {{"ok", r.rm_search.ok}, {"kept", r.rm_search.kept}, {"message", r.rm_search.message}};
    if (r.rm_search.ok) {
      const EulerZXZ ce = RotationToEulerZXZ(r.rm_search.R21);
      c["R21"] = Mat(r.rm_search.R21);
      c["euler_zxz_deg"] = {RadToDeg(ce.phi), RadToDeg(ce.eta), RadToDeg(ce.theta)};
      c["round0_rm_score"] = r.rm_search.round0_rm_score;
      c["silhouette_width_mismatch"] = r.rm_search.silhouette_mismatch >= 0.0 ? json(r.rm_search.silhouette_mismatch) : json(nullptr);
    }
    j["rm_search_candidate"] = c;
  }
  j["inliers"] = last_ok ? json{{"pixel_normal", last_ok->pixel_inliers}, {"reflection", last_ok->reflection_inliers}}
                         : json{{"pixel_normal", 0}, {"reflection", 0}};
  j["timing_s"] = {{"single_view", r.time_single_view_s}, {"match", r.time_match_s}, {"solve", r.time_solve_s},
                   {"joint_refinement", r.time_joint_s}, {"total", r.time_total_s}};
  auto crop = [](const Crop& c) { return json{{"x0", c.x0}, {"y0", c.y0}, {"side", c.side}, {"size", c.size}}; };
  j["crops"] = {{"view1", crop(r.view1.crop)}, {"view2", crop(r.view2.crop)}};
  j["intensity_scale"] = r.intensity_scale;
  j["convention"] = "R21 = R1 R2^T maps camera-2 to camera-1 coordinates (OpenCV axes, orthographic); gbr_k = [mu, nu, lambda] "
                    "of view k's single-view normals (n' = Norm(G^-T n)); t21 in input pixels, tz unobservable (null)";
  return j;
}

std::vector<std::string> WriteEstimateOutputs(const EstimateResult& r, const Image& image1, const Image& mask1,
                                              const Image& image2, const Image& mask2, const EstimateOptions& o,
                                              const EstimateOutputOptions& out, const std::string& dir) {
  std::vector<std::string> files;
  // Per-view maps through the single-view writer (input frame, both RM layouts, depth).
  Image depth1, depth2;
  for (int k = 0; k < 2; ++k) {
    SingleViewResult v = k == 0 ? r.view1 : r.view2;
    const Image& mask = k == 0 ? mask1 : mask2;
    v.normals = k == 0 ? r.normals1 : r.normals2;
    v.rm = k == 0 ? r.rm1 : r.rm2;
    v.normals_full = UncropToInput(v.normals, v.input.mask, v.crop, mask, true);
    v.depth = Image();
    v.depth_full = Image();
    if (out.integrate) {
      const SilhouetteShape s = InflateSilhouette(v.input.mask);
      const DepthFitResult d = FitDepthGrid(v.normals, v.input.mask, s.height, out.depth);
      v.depth = d.depth;
      const double px = v.crop.side / v.crop.size;
      for (float& z : v.depth.data) z = static_cast<float>(z * px);
      v.depth_full = UncropToInput(v.depth, v.input.mask, v.crop, mask, false);
      (k == 0 ? depth1 : depth2) = v.depth;
    }
    // The single-view writer names its PLY shape.ply; per view it becomes view{k}_shape.ply.
    for (const std::string& f : WriteSingleViewOutputs(v, mask, dir, k == 0 ? "view1_" : "view2_")) files.push_back(f);
  }
  // pose.json
  {
    const std::string p = dir + "/pose.json";
    std::FILE* f = std::fopen(p.c_str(), "w");
    if (!f) throw std::runtime_error(p + ": cannot write");
    const std::string s = EstimateToJson(r, o).dump(1) + "\n";
    std::fwrite(s.data(), 1, s.size(), f);
    std::fclose(f);
    files.push_back(p);
  }
  // matches.png: pixel (images), 3D (normal maps), reflection (RMs).
  {
    std::vector<char> inl, rinl;
    if (r.ok) {
      inl = o.use_rm ? r.report.pixel_normal_inliers : r.no_rm.inliers;
      if (o.use_rm) rinl = r.report.reflection_inliers;
    }
    const MatchResult& m = r.match;
    std::vector<MatchPanel> panels;
    panels.push_back({r.view1.input.image, r.view2.input.image, false, m.px1, m.px2, inl, "images: pixel correspondences"});
    panels.push_back({m.crop_normals1, m.crop_normals2, true, m.px1, m.px2, inl, "normal maps: 3D correspondences"});
    if (o.use_rm) panels.push_back({m.rm1.rgb, m.rm2.rgb, false, m.rm_px1, m.rm_px2, rinl, "reflectance maps: reflection correspondences"});
    if (!m.crop_normals1.empty()) {
      const std::string p = dir + "/matches.png";
      WriteMatchesPng(panels, p, 256);
      files.push_back(p);
    }
  }
  // shape.ply and cameras.png (camera-1 frame, input pixels).
  if (out.integrate) {
    std::vector<Vec3> p1, n1, p2, n2;
    const Vec2 c1(0.5 * image1.width, 0.5 * image1.height), c2(0.5 * image2.width, 0.5 * image2.height);
    SurfacePoints(depth1, r.normals1, r.view1.input.mask, r.view1.crop, c1, &p1, &n1);
    SurfacePoints(depth2, r.normals2, r.view2.input.mask, r.view2.crop, c2, &p2, &n2);
    std::vector<Vec3> pts = p1, nrm = n1, rgb;
    if (r.ok && !p2.empty()) {
      Vec3 m1 = Vec3::Zero(), m2 = Vec3::Zero();
      for (const Vec3& p : p1) m1 += p;
      for (const Vec3& p : p2) m2 += r.R21 * p;
      m1 /= p1.size();
      m2 /= p2.size();
      for (size_t i = 0; i < p2.size(); ++i) {
        pts.push_back(r.R21 * p2[i] - m2 + m1);
        nrm.push_back(r.R21 * n2[i]);
      }
    }
    std::vector<float> xyz, nn;
    for (size_t i = 0; i < pts.size(); ++i) {
      for (int c = 0; c < 3; ++c) {
        xyz.push_back(static_cast<float>(pts[i](c)));
        nn.push_back(static_cast<float>(nrm[i](c)));
      }
      rgb.push_back(i < p1.size() ? Vec3(0.35, 0.35, 0.9) : Vec3(0.25, 0.7, 0.3));
    }
    const std::string ply = dir + "/shape.ply";
    WritePly(ply, xyz, nn);
    files.push_back(ply);
    std::vector<CameraGlyph> cams;
    cams.push_back({Mat3::Identity(), Vec3(0.2, 0.3, 0.95), "camera 1", false});
    if (r.ok) cams.push_back({r.R21, Vec3(0.1, 0.65, 0.2), "camera 2 (estimate)", false});
    if (out.gt_R21) cams.push_back({*out.gt_R21, Vec3(0.95, 0.55, 0.1), "camera 2 (ground truth)", true});
    std::string title = r.ok ? "cameras and shape (camera-1 frame)\npoints: view 1 blue, view 2 green" : "pose not estimated: view 1's points only";
    if (r.ok && out.gt_R21) {
      char b[96];
      std::snprintf(b, sizeof b, "; rotation error %.1f deg", RotationErrorDeg(r.R21, *out.gt_R21));
      title += b;
    }
    const std::string p = dir + "/cameras.png";
    WriteCamerasPng(pts, rgb, cams, title, p);
    files.push_back(p);
  }
  return files;
}

}  // namespace reflpose
