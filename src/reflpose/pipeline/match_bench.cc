#include "reflpose/pipeline/match_bench.h"

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <numeric>
#include <random>
#include <stdexcept>

#include "reflpose/core/gbr.h"
#include "reflpose/core/reflection.h"
#include "reflpose/core/rotation.h"
#include "reflpose/pipeline/training_data.h"
#include "reflpose/pipeline/distortion.h"
#include "reflpose/shape/integrate.h"
#include "reflpose/solver/point_transform.h"
#include "reflpose/solver/combined_transform.h"
#include "reflpose/solver/decomposition.h"
#include "reflpose/solver/two_step.h"
#include "reflpose/io/image_io.h"

namespace reflpose {
namespace {

Mat3 ReadR21(const std::filesystem::path& gt_path) {
  std::ifstream in(gt_path);
  const nlohmann::json gt = nlohmann::json::parse(in, nullptr, false);
  if (gt.is_discarded() || !gt.contains("R21")) throw std::runtime_error(gt_path.string() + ": no R21");
  Mat3 R;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) R(r, c) = gt.at("R21").at(r).at(c).get<double>();
  return R;
}

double WrapDeg(double a) { return RadToDeg(WrapAngle(DegToRad(a))); }

// max(|d phi|, |d theta|) [deg] of a step-1 model against the nearer z-x-z branch of R21.
double AngleErrorDeg(const Step1Model& m, const Mat3& R21) {
  const EulerZXZ e = RotationToEulerZXZ(R21);
  double best = 1e9;
  for (int b = 0; b < 2; ++b) {
    best = std::min(best, std::max(std::abs(WrapDeg(RadToDeg(m.angles.phi) - RadToDeg(e.phi) - 180.0 * b)),
                                   std::abs(WrapDeg(RadToDeg(m.angles.theta) - RadToDeg(e.theta) - 180.0 * b))));
  }
  return best;
}

Vec3 BilinearNormal(const Image& n, const Vec2& p) {
  float v[3];
  SampleBilinear(n, p.x(), p.y(), v);
  return Vec3(v[0], v[1], v[2]);
}

// The eta sweep on step-1 model m: the rotation error [deg] of its decomposition at the best eta
// (-1 when the sweep or the decomposition fails); *score gets the sweep's score when it ran.
double SweepRotationErrorDeg(const Step1Model& m, const MatchResult& r, const RmAlignOptions& ao, const Mat3& R21,
                             double* score = nullptr, double* eta_deg = nullptr) {
  const RmAlignResult ts = AlignRmsOverEta(m, r.rm1, r.rm2, ao);
  if (!ts.ok) return -1.0;
  if (score) *score = ts.correlation;
  if (eta_deg) *eta_deg = RadToDeg(ts.eta);
  const auto td = DecomposeG21(m.G21, m.angles.phi, ts.eta, m.angles.theta);
  return td ? RotationErrorDeg(td->R21, R21) : -1.0;
}

// The k-th oracle slot of d (MatchAlignDiagnostics::oracle_*) from model m.
void RecordOracle(const Step1Model& m, const Mat3& R21, const Gbr& g1, const Gbr& g2, const MatchResult& r,
                  const MatchPipelineOptions& mo, int k, MatchAlignDiagnostics* d) {
  Mat3 G21_true = CombinedTransform(R21, g1, g2);
  PhiTheta pt;
  if (!NormalizeG21(&G21_true, &pt)) return;
  d->oracle_g21_rel_error[k] = (m.G21 - G21_true).norm() / G21_true.norm();
  d->oracle_g21[k] = m.G21;
  d->oracle_angle_error_deg[k] = AngleErrorDeg(m, R21);
  d->oracle_sweep_rotation_error_deg[k] = SweepRotationErrorDeg(m, r, mo.rm_align, R21);
}

// Step 1 on oracle rows, k-th slot of d (MatchAlignDiagnostics::oracle_*).
void OracleStep1(const Correspondences& rows, const Mat3& R21, const Gbr& g1, const Gbr& g2, const MatchResult& r,
                 const MatchPipelineOptions& mo, int k, MatchAlignDiagnostics* d) {
  d->oracle_rows[k] = static_cast<int>(rows.pixel_normal.size());
  if (rows.pixel_normal.size() < 8) return;
  Correspondences unit = rows;
  for (PixelNormalCorr& c : unit.pixel_normal) {
    c.n1.normalize();
    c.n2.normalize();
  }
  const Step1Result s1 = RunStep1(unit, mo.align_solver.step1);
  if (s1.ok) RecordOracle(s1.model, R21, g1, g2, r, mo, k, d);
}

// Oracle k from depth: rows lifted to 3D with the integrated depth maps, the point transform
// fitted (IRLS when !ransac), G21 = A^-T.
void OracleDepth(const Correspondences& rows, const Image& depth1, const Image& mask1, const Image& depth2,
                 const Image& mask2, bool ransac, const Mat3& R21, const Gbr& g1, const Gbr& g2, const MatchResult& r,
                 const MatchPipelineOptions& mo, int k, MatchAlignDiagnostics* d) {
  std::vector<Vec3> P1, P2;
  for (const PixelNormalCorr& c : rows.pixel_normal) {
    double z1, z2;
    if (!SampleMaskedDepth(depth1, mask1, c.uv1.x(), c.uv1.y(), &z1) ||
        !SampleMaskedDepth(depth2, mask2, c.uv2.x(), c.uv2.y(), &z2)) continue;
    P1.emplace_back(c.uv1.x(), c.uv1.y(), z1);
    P2.emplace_back(c.uv2.x(), c.uv2.y(), z2);
  }
  d->oracle_rows[k] = static_cast<int>(P1.size());
  if (P1.size() < 8) return;
  PointTransformOptions po;
  if (!ransac) po.iterations = 0;
  const PointTransformResult f = RobustPointTransform(P1, P2, po);
  if (!f.ok) return;
  Step1Model m;
  m.G21 = f.A.inverse().transpose();
  if (!NormalizeG21(&m.G21, &m.angles)) return;
  RecordOracle(m, R21, g1, g2, r, mo, k, d);
}

// The rendered ground-truth RM (reflection layout) seen through g, E'(n) = E(Norm(G^T n)), with
// the confidence of `support` when given (the estimated map's, so that only the values differ)
// or the full disk.
RmGrid DistortedTruthRm(const Image& rgb, const Gbr& g, const RmGrid* support) {
  RmGrid t = MakeRmGrid(RmLayout::kReflection, rgb.width);
  t.rgb = rgb;
  for (int i = 0; i < t.size(); ++i) {
    for (int j = 0; j < t.size(); ++j) t.confidence.at(j, i) = t.InDisk(i, j) ? 1.0f : 0.0f;
  }
  RmGrid d = ResampleGbr(t, g);
  if (support) d.confidence = support->confidence;
  return d;
}

MatchAlignDiagnostics Diagnose(const MatchResult& r, const Mat3& R21, const Gbr& g1, const Gbr& g2,
                               const RmAlignOptions& ao, const Image* gt_rm1 = nullptr, const Image* gt_rm2 = nullptr) {
  MatchAlignDiagnostics d;
  for (Mat3& g : d.oracle_g21) g.setZero();
  if (!r.step1.ok) return d;
  d.valid = true;
  const Step1Model& m = r.step1.model;
  d.step1_phi_deg = RadToDeg(m.angles.phi);
  d.step1_theta_deg = RadToDeg(m.angles.theta);
  // The two z-x-z branches of the truth: (phi, eta, theta) and (phi + pi, -eta, theta + pi).
  const EulerZXZ e = RotationToEulerZXZ(R21);
  double best = 1e9;
  for (int b = 0; b < 2; ++b) {
    const double phi = RadToDeg(e.phi) + 180.0 * b, eta = b ? -RadToDeg(e.eta) : RadToDeg(e.eta),
                 theta = RadToDeg(e.theta) + 180.0 * b;
    const double err = std::max(std::abs(WrapDeg(d.step1_phi_deg - phi)), std::abs(WrapDeg(d.step1_theta_deg - theta)));
    if (err < best) {
      best = err;
      d.gt_phi_deg = WrapDeg(phi);
      d.gt_eta_deg = std::fmod(eta + 360.0, 360.0);
      d.gt_theta_deg = WrapDeg(theta);
    }
  }
  d.step1_angle_error_deg = best;
  Mat3 G21_true = CombinedTransform(R21, g1, g2);
  PhiTheta pt;
  if (NormalizeG21(&G21_true, &pt)) {
    d.step1_g21_rel_error = (m.G21 - G21_true).norm() / G21_true.norm();
    d.step1_g21 = m.G21;
    d.true_g21 = G21_true;
    const Mat3 T = G21_true / G21_true.norm();
    Mat3 G = m.G21 / m.G21.norm();
    if ((G.array() * T.array()).sum() < 0.0) G = -G;
    const Mat3 u = Mat3::Identity() / std::sqrt(3.0) - T;
    if (u.squaredNorm() > 1e-12) d.lean_toward_identity = ((G - T).array() * u.array()).sum() / u.squaredNorm();
    Step1Model tm;
    tm.G21 = G21_true;
    tm.angles = pt;
    d.true_g21_sweep_rotation_error_deg =
        SweepRotationErrorDeg(tm, r, ao, R21, &d.true_g21_sweep_score, &d.true_g21_sweep_eta_deg);
    // The same sweep on the rendered ground-truth RMs (distorted by the applied GBRs): on the
    // estimated maps' support, and on the whole disk.
    if (gt_rm1 && gt_rm2 && !gt_rm1->empty() && gt_rm1->width == r.rm1.size() && gt_rm2->width == r.rm2.size() &&
        gt_rm1->height == gt_rm1->width && gt_rm2->height == gt_rm2->width) {
      for (int full = 0; full < 2; ++full) {
        const RmGrid t1 = DistortedTruthRm(*gt_rm1, g1, full ? nullptr : &r.rm1);
        const RmGrid t2 = DistortedTruthRm(*gt_rm2, g2, full ? nullptr : &r.rm2);
        const RmAlignResult ts = AlignRmsOverEta(tm, t1, t2, ao);
        if (ts.ok) (full ? d.true_g21_gtrm_full_sweep_eta_deg : d.true_g21_gtrm_sweep_eta_deg) = RadToDeg(ts.eta);
      }
    }
    // The eta of the true G21's (phi, theta) branch whose rotation is the truth (0.1 deg grid).
    double best_err = 1e9;
    for (int k = 0; k < 3600; ++k) {
      const auto td = DecomposeG21(tm.G21, tm.angles.phi, DegToRad(0.1 * k), tm.angles.theta);
      if (!td) continue;
      const double e = RotationErrorDeg(td->R21, R21);
      if (e < best_err) {
        best_err = e;
        d.true_g21_true_eta_deg = 0.1 * k;
      }
    }
  } else {
    d.step1_g21_rel_error = -1.0;
  }
  if (r.align.ok) {
    d.chosen_eta_deg = RadToDeg(r.align.eta);
    d.chosen_score = r.align.correlation;
  }
  const auto dec = DecomposeG21(m.G21, m.angles.phi, DegToRad(d.gt_eta_deg), m.angles.theta);
  d.true_eta_plausible = dec && ao.gbr_bounds.Contains(dec->g1) && ao.gbr_bounds.Contains(dec->g2);
  if (d.true_eta_plausible) d.true_eta_score = RmAlignmentScore(r.rm1, r.rm2, dec->g1, dec->R21, dec->g2, ao);
  d.true_transfer_score = RmAlignmentScore(r.rm1, r.rm2, g1, R21, g2, ao);
  if (r.align.refined) d.refined_rotation_error_deg = RotationErrorDeg(r.align.R21, R21);
  return d;
}

}  // namespace

Mat3 ViewVariantRotation(const Mat3& R21, bool swap, bool mirror) {
  const Mat3 F = Vec3(-1.0, 1.0, 1.0).asDiagonal();
  const Mat3 m = mirror ? Mat3(F * R21 * F) : R21;
  return swap ? Mat3(m.transpose()) : m;
}

void MirrorView(ViewInput* v) {
  for (Image* im : {&v->image, &v->mask, &v->normals}) {
    if (im->empty()) continue;
    Image out(im->width, im->height, im->channels);
    for (int y = 0; y < im->height; ++y)
      for (int x = 0; x < im->width; ++x)
        for (int c = 0; c < im->channels; ++c) out.at(im->width - 1 - x, y, c) = im->at(x, y, c);
    *im = std::move(out);
  }
  for (int y = 0; y < v->normals.height; ++y)
    for (int x = 0; x < v->normals.width; ++x) v->normals.at(x, y, 0) = -v->normals.at(x, y, 0);
}

// The material class of a pair: scene.json's material type (`reflpose dataset`: "conductor",
// "dielectric", "lambert", "neural"), else gt.json's Principled BSDF (../shared/pairs: "conductor"
// when metallic >= 0.5, else "dielectric"); "" when neither says.
// Whether a match lands within correct_px of the truth. A pixel not visible in view 2 is wrong by
// definition. corr12 holds the projection of view-1 pixel centres; 0.75 px bounds the sub-pixel
// offset of the match's centre.
bool MatchIsRight(const PixelNormalCorr& c, const Image& corr12, double correct_px) {
  const int x = std::clamp(static_cast<int>(c.uv1.x()), 0, corr12.width - 1);
  const int y = std::clamp(static_cast<int>(c.uv1.y()), 0, corr12.height - 1);
  return corr12.at(x, y, 2) >= 0.5f &&
         (c.uv2 - Vec2(corr12.at(x, y, 0), corr12.at(x, y, 1))).norm() <= correct_px + 0.75;
}

// Row indices ordered by key, smallest or largest first; ties keep the row order.
std::vector<size_t> RankedRows(const std::vector<float>& key, bool smallest_first) {
  std::vector<size_t> order(key.size());
  std::iota(order.begin(), order.end(), size_t{0});
  std::stable_sort(order.begin(), order.end(), [&](size_t a, size_t b) {
    return smallest_first ? key[a] < key[b] : key[a] > key[b];
  });
  return order;
}

// The first k rows of `order` among those `keep` marks (all rows when keep is null): how many they
// are, and how many of them are correct.
void CountTopK(const std::vector<size_t>& order, int k, const std::vector<char>& is_correct,
               const std::vector<char>* keep, int* count, int* correct) {
  *count = *correct = 0;
  for (const size_t row : order) {
    if (*count >= k) break;
    if (keep && !(*keep)[row]) continue;
    ++*count;
    *correct += is_correct[row];
  }
}

std::string ReadPairMaterial(const std::filesystem::path& dir) {
  auto read = [](const std::filesystem::path& p) {
    std::ifstream in(p);
    return in ? nlohmann::json::parse(in, nullptr, false) : nlohmann::json();
  };
  const nlohmann::json s = read(dir / "scene.json");
  if (s.is_object() && s.contains("material") && s["material"].is_object() && s["material"].contains("type") &&
      s["material"]["type"].is_string()) {
    return s["material"]["type"].get<std::string>();
  }
  const nlohmann::json g = read(dir / "gt.json");
  if (g.is_object() && g.contains("material") && g["material"].is_object() && g["material"].contains("metallic") &&
      g["material"]["metallic"].is_number()) {
    return g["material"]["metallic"].get<double>() >= 0.5 ? "conductor" : "dielectric";
  }
  return "";
}


std::vector<MatchBenchPair> RunMatchBench(const std::string& dir, const MatchBenchOptions& o,
                                          const std::function<void(const MatchBenchPair&, int, int)>& progress) {
  namespace fs = std::filesystem;
  std::vector<fs::path> dirs;
  for (const std::string& d : ListPairDirectories(dir, "gt.json", "view1.exr", o.max_pairs)) dirs.emplace_back(d);
  MatchPipelineOptions matcher = o.matcher;
  matcher.align_solver = o.solver;
  std::vector<MatchBenchPair> out;
  for (size_t i = 0; i < dirs.size(); ++i) {
    const fs::path& d = dirs[i];
    ViewInput v1, v2;
    v1.image = ReadExr((d / "view1.exr").string());
    v2.image = ReadExr((d / "view2.exr").string());
    v1.mask = ReadMask((d / "mask1.png").string());
    v2.mask = ReadMask((d / "mask2.png").string());
    v1.normals = ReadExr((d / "normal1.exr").string());
    v2.normals = ReadExr((d / "normal2.exr").string());
    const bool has_dense = fs::exists(d / "corr12.exr") && !o.swap_views && !o.mirror_views;
    const Image gt = has_dense ? ReadExr((d / "corr12.exr").string()) : Image();
    const Mat3 R21 = ReadR21(d / "gt.json");
    std::mt19937_64 rng(o.seed * 1000003ull + i);
    // Without GBR and noise the normals go in as read (as `reflpose match` reads them), not
    // renormalised: the two paths then see the same bits.
    const bool as_read = !o.distort && o.noise_deg == 0.0;
    const Gbr g1 = o.distort ? RandomGbr(rng) : Gbr{};
    if (!as_read) DistortNormalImage(&v1.normals, v1.mask, g1, 0.0, o.noise_deg, rng);
    const Gbr g2 = o.distort ? RandomGbr(rng) : Gbr{};
    if (!as_read) DistortNormalImage(&v2.normals, v2.mask, g2, 0.0, o.noise_deg, rng);
    // Test-time variants (MatchBenchOptions::swap_views, mirror_views), after the distortion.
    const bool variant = o.swap_views || o.mirror_views;
    if (o.mirror_views) {
      for (ViewInput* v : {&v1, &v2}) MirrorView(v);
    }
    if (o.swap_views) std::swap(v1, v2);
    MatchPipelineOptions mo_pair = matcher;
    if ((o.oracle_warp || o.diagnose) && variant) {
      throw std::invalid_argument("match bench: the oracle warp and the diagnosis do not take view variants");
    }
    // A rotation of the variant back to the pair's own frame; the variant's truth and GBRs.
    auto to_pair_frame = [&](const Mat3& Rv) { return ViewVariantRotation(Rv, o.swap_views, o.mirror_views); };
    const Mat3 R21v = to_pair_frame(R21);  // the map is its own inverse
    auto mirrored = [&](Gbr g) {
      if (o.mirror_views) g.mu = -g.mu;
      return g;
    };
    const Gbr g1v = mirrored(o.swap_views ? g2 : g1), g2v = mirrored(o.swap_views ? g1 : g2);
    if (o.oracle_warp) {
      mo_pair.warp2 = {GbrMatrix(g1) * R21 * GbrMatrix(g2).inverse()};
      mo_pair.warp2_with_identity = false;
    }
    const MatchResult r = MatchViews(v1, v2, mo_pair);
    MatchBenchPair p;
    p.name = d.filename().string();
    p.material = ReadPairMaterial(d);
    p.time_s = r.time_features_s + r.time_match_s;
    p.time_features_s = r.time_features_s;
    p.time_step1_s = r.time_step1_s;
    p.time_sweep_s = r.time_sweep_s;
    p.time_refine_s = r.time_refine_s;
    p.matches = static_cast<int>(r.corrs.pixel_normal.size());
    p.match_note = r.note;
    if (r.step1.ok) p.step1_score = r.step1.score;
    p.warp2_chosen = r.warp2_chosen;
    p.warp2_inliers = r.warp2_inliers;
    if (has_dense) {
      p.correct = 0;
      const bool verified = r.step1.ok && r.step1.inliers.size() == r.corrs.pixel_normal.size();
      // Step 1 ran but found no model (its message says why): no verified match.
      if (verified || (!r.step1.ok && !r.step1.message.empty())) p.verified = p.verified_correct = 0;
      const auto is_right = [&](const PixelNormalCorr& c) { return MatchIsRight(c, gt, o.correct_px); };
      std::vector<char> is_correct(r.corrs.pixel_normal.size(), 0);
      for (size_t k = 0; k < r.corrs.pixel_normal.size(); ++k) {
        const bool ok = is_right(r.corrs.pixel_normal[k]);
        is_correct[k] = ok;
        if (ok) ++p.correct;
        if (verified && r.step1.inliers[k]) {
          ++p.verified;
          if (ok) ++p.verified_correct;
        }
      }
      // The top_k most distinctive matches, of all and of the verified ones, and the top_k most similar.
      if (r.px_ratio.size() == r.corrs.pixel_normal.size()) {
        const std::vector<size_t> order = RankedRows(r.px_ratio, /*smallest_first=*/true);
        CountTopK(order, o.top_k, is_correct, nullptr, &p.top, &p.top_correct);
        if (verified) CountTopK(order, o.top_k, is_correct, &r.step1.inliers, &p.top_verified, &p.top_verified_correct);
        else if (p.verified == 0) p.top_verified_correct = 0;
      }
      if (r.px_similarity.size() == r.corrs.pixel_normal.size()) {
        CountTopK(RankedRows(r.px_similarity, /*smallest_first=*/false), o.top_k, is_correct, nullptr, &p.top_similar,
                  &p.top_similar_correct);
      }
      p.precision = p.matches ? static_cast<double>(p.correct) / p.matches : 0.0;
      if (r.dense_applied) {
        p.dense_rows = static_cast<int>(r.dense_rows.size());
        p.dense_correct = 0;
        for (const PixelNormalCorr& c : r.dense_rows) p.dense_correct += is_right(c);
      }
    }
    // Reflection rows: the true reflected directions in view 2's frame must agree.
    for (const ReflectionCorr& c : r.corrs.reflection) {
      ++p.rm_matches;
      const Vec3 l2_true = R21v.transpose() * Reflect<double>(GbrUndistort(c.n1, g1v));
      const Vec3 l2 = Reflect<double>(GbrUndistort(c.n2, g2v));
      if (RadToDeg(AngleBetween(l2_true, l2)) <= o.correct_rm_deg) ++p.rm_correct;
    }
    p.rm_precision = p.rm_matches ? static_cast<double>(p.rm_correct) / p.rm_matches : 0.0;
    if (r.align.ok) {
      p.align_score = r.align.correlation;
      p.align_objective = r.align.objective;
      p.silhouette_mismatch = r.silhouette_mismatch;
      p.silhouette_candidate = r.silhouette_candidate;
      for (const MatchResult::SilhouetteAnswer& a : r.silhouette_answers)
        p.silhouette_answers.push_back({a.refined ? RotationErrorDeg(to_pair_frame(a.R21), R21) : -1.0, a.objective, a.mismatch});
      p.align_mix_weight = r.align.mix_weight;
      p.align_base_share = r.align.base_share;
    }
    if (o.diagnose) {
      Image gt_rm1, gt_rm2;
      if (fs::exists(d / "rm1_reflection.exr") && fs::exists(d / "rm2_reflection.exr")) {
        gt_rm1 = ReadExr((d / "rm1_reflection.exr").string());
        gt_rm2 = ReadExr((d / "rm2_reflection.exr").string());
      }
      p.diag = Diagnose(r, R21, g1, g2, matcher.rm_align, &gt_rm1, &gt_rm2);
    }
    if (o.diagnose && p.diag.valid && has_dense) {
      Correspondences correct, truepos, dense, fullres, jitter;
      std::mt19937_64 jrng(o.seed * 7919ull + i);
      const Mat3 G12t = CombinedTransform(R21, g1, g2).inverse();
      int nclose = 0, closer_raw = 0, closer_true = 0;
      std::normal_distribution<double> jn(0.0, 0.7);
      auto truth_at = [&gt](const Vec2& uv1, Vec2* uv2) {
        const int x = std::clamp(static_cast<int>(uv1.x()), 0, gt.width - 1);
        const int y = std::clamp(static_cast<int>(uv1.y()), 0, gt.height - 1);
        if (gt.at(x, y, 2) < 0.5f) return false;
        *uv2 = Vec2(gt.at(x, y, 0), gt.at(x, y, 1)) + (uv1 - Vec2(x + 0.5, y + 0.5));
        return true;
      };
      for (const PixelNormalCorr& c : r.corrs.pixel_normal) {
        Vec2 t;
        if (!truth_at(c.uv1, &t) || (c.uv2 - t).norm() > o.correct_px + 0.75) continue;
        correct.pixel_normal.push_back(c);
        PixelNormalCorr f = c;
        f.n1 = BilinearNormal(v1.normals, c.uv1);
        f.n2 = BilinearNormal(v2.normals, c.uv2);
        if (f.n1.norm() > 0.5 && f.n2.norm() > 0.5) fullres.pixel_normal.push_back(f);
        const Vec3 nt = BilinearNormal(v2.normals, t);
        if (f.n1.norm() > 0.5 && f.n2.norm() > 0.5 && nt.norm() > 0.5) {
          const Vec3 a = f.n1.normalized(), pr = (G12t * a).normalized();
          ++nclose;
          if (AngleBetween(f.n2.normalized(), a) < AngleBetween(nt.normalized(), a)) ++closer_raw;
          if (AngleBetween(f.n2.normalized(), pr) < AngleBetween(nt.normalized(), pr)) ++closer_true;
        }
        PixelNormalCorr m = c;
        m.uv2 = t;
        m.n2 = BilinearNormal(v2.normals, t);
        if (m.n2.norm() > 0.5) truepos.pixel_normal.push_back(m);
        PixelNormalCorr jm = m;
        jm.uv2 = t + Vec2(jn(jrng), jn(jrng));
        jm.n2 = BilinearNormal(v2.normals, jm.uv2);
        if (jm.n2.norm() > 0.5) jitter.pixel_normal.push_back(jm);
      }
      for (int y = 1; y < gt.height; y += 3) {
        for (int x = 1; x < gt.width; x += 3) {
          if (!(v1.mask.at(x, y) > 0.5f)) continue;
          PixelNormalCorr m;
          m.uv1 = Vec2(x + 0.5, y + 0.5);
          if (!truth_at(m.uv1, &m.uv2)) continue;
          m.n1 = Vec3(v1.normals.at(x, y, 0), v1.normals.at(x, y, 1), v1.normals.at(x, y, 2));
          m.n2 = BilinearNormal(v2.normals, m.uv2);
          if (m.n1.norm() > 0.5 && m.n2.norm() > 0.5) dense.pixel_normal.push_back(m);
        }
      }
      OracleStep1(correct, R21, g1, g2, r, matcher, 0, &p.diag);
      OracleStep1(truepos, R21, g1, g2, r, matcher, 1, &p.diag);
      OracleStep1(dense, R21, g1, g2, r, matcher, 2, &p.diag);
      OracleStep1(fullres, R21, g1, g2, r, matcher, 3, &p.diag);
      OracleStep1(jitter, R21, g1, g2, r, matcher, 4, &p.diag);
      const Image D1 = IntegrateNormals(v1.normals, v1.mask), D2 = IntegrateNormals(v2.normals, v2.mask);
      OracleDepth(correct, D1, v1.mask, D2, v2.mask, false, R21, g1, g2, r, matcher, 5, &p.diag);
      OracleDepth(r.corrs, D1, v1.mask, D2, v2.mask, true, R21, g1, g2, r, matcher, 6, &p.diag);
      OracleDepth(dense, D1, v1.mask, D2, v2.mask, false, R21, g1, g2, r, matcher, 7, &p.diag);
      if (nclose > 0) {
        p.diag.closer_raw_fraction = static_cast<double>(closer_raw) / nclose;
        p.diag.closer_true_fraction = static_cast<double>(closer_true) / nclose;
      }
    }
    if (o.solve) {
      // The matcher ran step 1 with o.solver (matcher.align_solver below): not repeated.
      Correspondences sc;
      Step1Result s1;
      SolverStart(r, matcher, &sc, &s1);
      const SolverReport s = s1.ok ? SolveFromStep1(sc, s1, o.solver) : SolveRelativePose(sc, o.solver);
      p.solved = s.eta_resolved;
      p.solver_message = s.message;
      p.time_solve_s = s.time_total_s;
      if (s.eta_resolved) {
        const Mat3 est = to_pair_frame(s.R21);  // mirrored: F R F; swapped: R12 = R21^T
        p.rotation_error_deg = RotationErrorDeg(est, R21);
        p.R21 = est;
      }
    }
    out.push_back(p);
    if (progress) progress(p, static_cast<int>(i + 1), static_cast<int>(dirs.size()));
  }
  return out;
}

}  // namespace reflpose
