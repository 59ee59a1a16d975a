#include "reflpose/pipeline/matcher.h"
#include "reflpose/pipeline/view_warp.h"

#include <Eigen/Dense>
#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <limits>
#include <map>
#include <memory>
#include <stdexcept>

#include "reflpose/core/gbr.h"
#include "reflpose/core/rm_layout.h"
#include "reflpose/core/rotation.h"
#include "reflpose/nn/feature_extractor.h"
#include "reflpose/solver/scores.h"
#include "reflpose/shape/integrate.h"
#include "reflpose/shape/silhouette.h"
#include "reflpose/solver/step1.h"
#include "reflpose/pipeline/rm_align.h"
#include "reflpose/solver/two_step.h"
#include "reflpose/rmap/rm_features.h"

namespace reflpose {
namespace {

double Since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

// Normal at a crop position (pixel centres at +0.5).
Vec3 NormalAt(const Image& n, const Vec2& p) {
  const int x = static_cast<int>(p.x()), y = static_cast<int>(p.y());
  return Vec3(n.at(x, y, 0), n.at(x, y, 1), n.at(x, y, 2));
}

// Rows with unit normals in double precision, as SolveRelativePose makes them.
Correspondences UnitRows(const Correspondences& c) {
  Correspondences unit = c;
  for (PixelNormalCorr& r : unit.pixel_normal) {
    r.n1.normalize();
    r.n2.normalize();
  }
  return unit;
}

Correspondences UnitRows(const std::vector<PixelNormalCorr>& rows) {
  Correspondences c;
  c.pixel_normal = rows;
  return UnitRows(c);
}

// Step 1's score and hard inliers of `model` on `rows` into *res (model untouched); false, and
// *res unchanged, when fewer than opt.min_inliers rows are inliers.
bool RescoreStep1(const Correspondences& rows, const Step1Model& model, const Step1Options& opt, Step1Result* res) {
  std::vector<char> inl;
  const double g = ScoreStep1(rows, model, opt.pixel_threshold_px, DegToRad(opt.normal_threshold_deg), &inl, opt.depth_threshold_px);
  const int n = static_cast<int>(std::count(inl.begin(), inl.end(), 1));
  if (n < opt.min_inliers) return false;
  res->score = g;
  res->inliers = std::move(inl);
  res->num_inliers = n;
  return true;
}

// Gate of guided matching: (i, j) is allowed when the step-1 model accepts the pair as an
// inlier (ScoreStep1's hard-inlier test: pixel residual < tp, both warped-normal angles < tn,
// both warped normals facing their camera). Matrix products per block, no per-pair solve.
SimilarityGate Step1Gate(const Step1Model& m, const FeatureMatrix& P1, const Crop& crop1, const Image& n1,
                         const FeatureMatrix& P2, const Crop& crop2, const Image& n2, double tp, double tn) {
  const Mat3 G12 = m.G21.inverse();
  const Vec2 e1(std::cos(m.angles.phi), std::sin(m.angles.phi)), e2(std::cos(m.angles.theta), std::sin(m.angles.theta));
  // View 1: unit n1, unit G12 n1, facing, a_i = uv1 . e1. View 2: unit n2, unit G21 n2, facing, b_j = uv2 . e2 + offset.
  auto prepare = [](const FeatureMatrix& P, const Crop& crop, const Image& n, const Mat3& G, const Vec2& e, double off,
                    FeatureMatrix* N, FeatureMatrix* W, std::vector<float>* proj, std::vector<char>* facing) {
    const Eigen::Index k = P.rows();
    N->resize(k, 3);
    W->resize(k, 3);
    proj->resize(k);
    facing->resize(k);
    for (Eigen::Index i = 0; i < k; ++i) {
      const Vec2 p(P(i, 0), P(i, 1));
      const Vec3 v = NormalAt(n, p).normalized();
      const Vec3 w = G * v;
      N->row(i) = v.cast<float>().transpose();
      W->row(i) = w.normalized().cast<float>().transpose();
      (*proj)[i] = static_cast<float>(crop.ToInput(p).dot(e) + off);
      (*facing)[i] = w.z() < 0.0;
    }
  };
  FeatureMatrix N1, W1, N2, W2;
  std::vector<float> a, b;
  std::vector<char> f1, f2;
  prepare(P1, crop1, n1, G12, e1, 0.0, &N1, &W1, &a, &f1);
  prepare(P2, crop2, n2, m.G21, e2, m.offset, &N2, &W2, &b, &f2);
  FeatureMatrix N2t = N2.transpose(), W2t = W2.transpose();
  const float cos_tn = static_cast<float>(std::cos(tn)), tpf = static_cast<float>(tp);
  return [N1 = std::move(N1), W1 = std::move(W1), N2t = std::move(N2t), W2t = std::move(W2t), a = std::move(a), b = std::move(b),
          f1 = std::move(f1), f2 = std::move(f2), cos_tn, tpf](Eigen::Index row0, FeatureMatrix* S) {
    const Eigen::Index nb = S->rows(), n = S->cols();
    const FeatureMatrix C12 = N1.middleRows(row0, nb) * W2t;  // n1 . Norm(G21 n2)
    const FeatureMatrix C21 = W1.middleRows(row0, nb) * N2t;  // Norm(G12 n1) . n2
#pragma omp parallel for schedule(static)
    for (Eigen::Index r = 0; r < nb; ++r) {
      float* row = S->row(r).data();
      const Eigen::Index i = row0 + r;
      if (!f1[i]) {
        std::fill(row, row + n, kGatedOut);
        continue;
      }
      const float ai = a[i];
      for (Eigen::Index j = 0; j < n; ++j) {
        if (!f2[j] || std::abs(ai - b[j]) >= tpf || C12(r, j) <= cos_tn || C21(r, j) <= cos_tn) row[j] = kGatedOut;
      }
    }
  };
}

// Moves every inlier's view-2 position (px2[i] and uv2, n2 of its row) within the window to where
// the row best fits model m: the smallest pixel^2 / tp^2 + (q12^2 + q21^2) / tn^2 (the exponent of
// ScoreStep1) + |d|^2 / prior^2, among facing positions whose four bilinear neighbours are inside
// view 2's mask. Returns the number of rows moved; *shift sums their displacements [crop px].
int MovePositionsToModel(const Step1Model& m, const std::vector<char>& inliers, const Image& n2, const Image& mask2,
                         const Image& depth2, const Crop& crop2, double window, double step, double tp, double tn,
                         double prior, Correspondences* corrs, std::vector<Vec2>* px2, double* shift) {
  const Mat3 G12 = m.G21.inverse();
  const PixelLine line(m.angles.phi, m.angles.theta);
  const double ip = 1.0 / (tp * tp), in = 1.0 / (tn * tn), ipr = prior > 0 ? 1.0 / (prior * prior) : 0.0;
  const int k = static_cast<int>(std::floor(window / step + 1e-9));
  int moved = 0;
  for (size_t i = 0; i < corrs->pixel_normal.size(); ++i) {
    if (!inliers[i]) continue;
    PixelNormalCorr& c = corrs->pixel_normal[i];
    PixelNormalCorr cand = c;
    cand.n1.normalize();
    const Vec2 base = (*px2)[i];
    double best = std::numeric_limits<double>::infinity();
    Vec2 best_p = base;
    Vec3 best_n = c.n2;
    for (int dy = -k; dy <= k; ++dy) {
      for (int dx = -k; dx <= k; ++dx) {
        const Vec2 p = base + Vec2(dx * step, dy * step);
        float mk[1], nv[3];
        SampleBilinear(mask2, p.x(), p.y(), mk);
        if (!(mk[0] > 0.999f)) continue;
        SampleBilinear(n2, p.x(), p.y(), nv);
        const Vec3 v(nv[0], nv[1], nv[2]);
        if (v.norm() < 1e-6) continue;
        cand.uv2 = crop2.ToInput(p);
        cand.n2 = v.normalized();
        const PixelNormalError e = EvaluatePixelNormal(cand, m, G12, line);
        if (!e.facing) continue;
        const double cost = e.pixel_px * e.pixel_px * ip + (e.q12_rad * e.q12_rad + e.q21_rad * e.q21_rad) * in +
                            (p - base).squaredNorm() * ipr;
        if (cost < best) {
          best = cost;
          best_p = p;
          best_n = cand.n2;
        }
      }
    }
    if ((best_p - base).squaredNorm() > 0.0) {
      ++moved;
      *shift += (best_p - base).norm();
      (*px2)[i] = best_p;
      c.uv2 = crop2.ToInput(best_p);
      c.n2 = best_n;
      // A row with depth takes view 2's depth at its new position (none when it cannot be read).
      if (c.HasDepth()) {
        double z2;
        if (!depth2.empty() && SampleMaskedDepth(depth2, mask2, best_p.x(), best_p.y(), &z2)) {
          c.d2 = z2 * crop2.side / crop2.size;
        } else {
          c.d1 = c.d2 = std::numeric_limits<double>::quiet_NaN();
        }
      }
    }
  }
  return moved;
}

}  // namespace

void SampleBilinear(const Image& im, double x, double y, float* out) {
  const int x0 = static_cast<int>(std::floor(x - 0.5)), y0 = static_cast<int>(std::floor(y - 0.5));
  const double fx = x - 0.5 - x0, fy = y - 0.5 - y0;
  for (int c = 0; c < im.channels; ++c) out[c] = 0.0f;
  for (int dy = 0; dy <= 1; ++dy) {
    for (int dx = 0; dx <= 1; ++dx) {
      const int xx = x0 + dx, yy = y0 + dy;
      if (xx < 0 || yy < 0 || xx >= im.width || yy >= im.height) continue;
      const double w = (dx ? fx : 1 - fx) * (dy ? fy : 1 - fy);
      for (int c = 0; c < im.channels; ++c) out[c] += static_cast<float>(w * im.at(xx, yy, c));
    }
  }
}

MatchPipelineOptions::MatchPipelineOptions() {
  normal_match.filter = MatchFilter::kCandidateSpread;
  normal_match.spread_fraction = 0.95;
  normal_match.spread_radius = 5.0;  // REFERENCE: 10 px at 256
  normal_match.mutual = true;
  normal_match.mutual_radius = 5.0;
  rm_match.filter = MatchFilter::kRatio;
  rm_match.ratio = 0.9;                 // REFERENCE
  rm_match.neighbourhood_radius = 0.2;  // chord between unit directions (~11.5 deg)
  rm_match.mutual = true;
  rm_match.mutual_radius = std::sqrt(2.0 - 2.0 * 0.9);  // direction cosine >= 0.9
}

void ValidateViewInput(const ViewInput& v, const std::string& name, int min_mask_pixels, bool require_normals) {
  auto bad = [&](const std::string& w) { throw std::invalid_argument(name + ": " + w); };
  if (v.image.empty() || v.mask.empty()) bad("empty image or mask");
  if (v.mask.channels != 1) bad("mask must have one channel");
  if (require_normals && v.normals.empty()) bad("empty normal map");
  const bool normals = !v.normals.empty();
  if (v.mask.width != v.image.width || v.mask.height != v.image.height) {
    bad("mask is " + std::to_string(v.mask.width) + "x" + std::to_string(v.mask.height) + " but the image is " +
        std::to_string(v.image.width) + "x" + std::to_string(v.image.height));
  }
  if (normals && (v.normals.width != v.image.width || v.normals.height != v.image.height)) {
    bad("normal map is " + std::to_string(v.normals.width) + "x" + std::to_string(v.normals.height) +
        " but the image is " + std::to_string(v.image.width) + "x" + std::to_string(v.image.height));
  }
  int n = 0;
  for (int y = 0; y < v.image.height; ++y) {
    for (int x = 0; x < v.image.width; ++x) {
      for (int c = 0; c < v.image.channels; ++c) {
        if (!std::isfinite(v.image.at(x, y, c))) bad("NaN or Inf pixel at (" + std::to_string(x) + ", " + std::to_string(y) + ")");
      }
      if (!(v.mask.at(x, y) > 0.5f)) continue;
      ++n;
      if (!normals) continue;
      const Vec3 nn(v.normals.at(x, y, 0), v.normals.at(x, y, 1), v.normals.at(x, y, 2));
      if (!nn.allFinite()) bad("non-finite normal at (" + std::to_string(x) + ", " + std::to_string(y) + ")");
      const double len = nn.norm();
      if (len < 0.9 || len > 1.1) {
        bad(std::string(len < 1e-6 ? "zero" : "non-unit") + " normal (length " + std::to_string(len) + ") inside the mask at (" +
            std::to_string(x) + ", " + std::to_string(y) + ")");
      }
    }
  }
  if (n < min_mask_pixels) {
    bad("mask has " + std::to_string(n) + " object pixels (need at least " + std::to_string(min_mask_pixels) + ")" +
        (n == 0 ? "; object pixels are those above 127" : ""));
  }
}

ViewInput CropView(const ViewInput& v, int size, double margin, Crop* crop) {
  int x0 = v.mask.width, y0 = v.mask.height, x1 = -1, y1 = -1;
  for (int y = 0; y < v.mask.height; ++y) {
    for (int x = 0; x < v.mask.width; ++x) {
      if (!(v.mask.at(x, y) > 0.5f)) continue;
      x0 = std::min(x0, x); y0 = std::min(y0, y); x1 = std::max(x1, x); y1 = std::max(y1, y);
    }
  }
  if (x1 < 0) throw std::invalid_argument("empty mask");
  const double w = x1 + 1 - x0, h = y1 + 1 - y0;
  crop->side = std::max(w, h) * (1.0 + 2.0 * margin);
  crop->x0 = 0.5 * (x0 + x1 + 1) - 0.5 * crop->side;
  crop->y0 = 0.5 * (y0 + y1 + 1) - 0.5 * crop->side;
  crop->size = size;
  crop->clipped = x0 == 0 || y0 == 0 || x1 == v.mask.width - 1 || y1 == v.mask.height - 1;
  ViewInput out;
  out.image = Image(size, size, 3);
  out.mask = Image(size, size, 1);
  const bool normals = !v.normals.empty();
  if (normals) out.normals = Image(size, size, 3);
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      const Vec2 p = crop->ToInput(Vec2(x + 0.5, y + 0.5));
      float m[1], c[4], n[4];
      SampleBilinear(v.mask, p.x(), p.y(), m);
      if (!(m[0] > 0.5f)) continue;
      SampleBilinear(v.image, p.x(), p.y(), c);
      Vec3 nn(0.0, 0.0, -1.0);
      if (normals) {
        SampleBilinear(v.normals, p.x(), p.y(), n);
        nn = Vec3(n[0], n[1], n[2]);
        if (nn.norm() < 1e-6) continue;
        nn.normalize();
      }
      out.mask.at(x, y) = 1.0f;
      for (int k = 0; k < 3; ++k) {
        out.image.at(x, y, k) = c[std::min(k, v.image.channels - 1)];
        if (normals) out.normals.at(x, y, k) = static_cast<float>(nn(k));
      }
    }
  }
  return out;
}

namespace {
// Of two answers of the align matcher, the one whose refinement objective is larger (b only when
// its alignment succeeded), with both answers' times and a note naming the two and the one kept.
MatchResult KeepLargerObjective(MatchResult a, MatchResult b, const std::string& what, const char* name_a,
                                const char* name_b) {
  const bool take_b = b.align.ok && (!a.align.ok || b.align.objective > a.align.objective);
  MatchResult& keep = take_b ? b : a;
  const MatchResult& other = take_b ? a : b;
  keep.step1_candidate = take_b ? 1 : 0;
  keep.other_candidate_objective = other.align.objective;
  keep.time_features_s += other.time_features_s;
  keep.time_match_s += other.time_match_s;
  keep.time_step1_s += other.time_step1_s;
  keep.time_sweep_s += other.time_sweep_s;
  keep.time_refine_s += other.time_refine_s;
  char line[240];
  std::snprintf(line, sizeof line, "%s: objective %.3f against %.3f, %s kept; ", what.c_str(), b.align.objective,
                a.align.objective, take_b ? name_b : name_a);
  keep.note = line + keep.note;
  return std::move(keep);
}
}  // namespace

MatchResult MatchViews(const ViewInput& v1, const ViewInput& v2, const MatchPipelineOptions& o) {
  if (o.work_size % 8 != 0 || o.work_size < 32) throw std::invalid_argument("work_size must be >= 32 and divisible by 8");
  ValidateViewInput(v1, "view 1", o.min_mask_pixels);
  ValidateViewInput(v2, "view 2", o.min_mask_pixels);
  Crop crop1, crop2;
  auto t = std::chrono::steady_clock::now();
  ViewInput c1 = CropView(v1, o.work_size, o.margin, &crop1);
  ViewInput c2 = CropView(v2, o.work_size, o.margin, &crop2);
  if (o.normal_smooth_sigma > 0.0) {
    c1.normals = SmoothNormalsInMask(c1.normals, c1.mask, o.normal_smooth_sigma, o.rm.min_coverage);
    c2.normals = SmoothNormalsInMask(c2.normals, c2.mask, o.normal_smooth_sigma, o.rm.min_coverage);
  }
  const double time_crop = Since(t);

  t = std::chrono::steady_clock::now();
  RmGrid rm1 = EstimateRm(c1.normals, c1.image, c1.mask, o.rm);
  RmGrid rm2 = EstimateRm(c2.normals, c2.image, c2.mask, o.rm);
  const double time_rm = Since(t);
  MatchResult r = MatchCropped(c1, crop1, std::move(rm1), c2, crop2, std::move(rm2), o);
  r.time_crop_s = time_crop;
  r.time_rm_s = time_rm;
  return r;
}

namespace {

// What the answers of one silhouette retry share (MatchPipelineOptions::silhouette_retry): the
// variants differ only in the RM refinement's options, the RANSAC seed and the warped matching,
// so the features, the crops' depth and the unwarped rows are formed once, and step 1 (with the
// dense step) once per seed. Everything cached is what the uncached run computes, so the answers
// are the same to the last digit (test Matcher.SilhouetteRetryAnswersMatchTheirUncachedRuns).
struct RetryCache {
  bool features = false;
  FeatureMatrix F1, P1, F2, P2;
  bool depth = false;
  Image D1, D2;
  bool rows = false;
  Correspondences corrs;
  std::vector<Vec2> px1, px2;
  std::vector<float> px_ratio, px_similarity;
  std::map<uint64_t, Step1Result> raw_step1;  // RANSAC seed -> RunStep1 on the unwarped rows
  struct AfterStep1 {                         // RANSAC seed -> step 1 after the dense step (no warp)
    Step1Result step1;
    std::vector<char> first_inliers;
    bool dense_applied = false;
    std::vector<PixelNormalCorr> dense_rows;
    DenseStep1Stats dense_stats;
  };
  std::map<uint64_t, AfterStep1> after_step1;
};

MatchResult MatchCroppedImpl(const ViewInput& c1, const Crop& crop1, RmGrid rm1_in, const ViewInput& c2,
                             const Crop& crop2, RmGrid rm2_in, const MatchPipelineOptions& o, RetryCache* cache);

}  // namespace

MatchResult MatchCropped(const ViewInput& c1, const Crop& crop1, RmGrid rm1_in, const ViewInput& c2,
                         const Crop& crop2, RmGrid rm2_in, const MatchPipelineOptions& o) {
  return MatchCroppedImpl(c1, crop1, std::move(rm1_in), c2, crop2, std::move(rm2_in), o, nullptr);
}

namespace {

MatchResult MatchCroppedImpl(const ViewInput& c1, const Crop& crop1, RmGrid rm1_in, const ViewInput& c2,
                             const Crop& crop2, RmGrid rm2_in, const MatchPipelineOptions& o, RetryCache* cache) {
  if (c1.normals.empty() || c2.normals.empty()) throw std::invalid_argument("MatchCropped needs both views' normal maps");
  if (o.second_step1 && o.rm_matcher == "align") {
    MatchPipelineOptions oa = o;
    oa.second_step1 = false;  // the first candidate: step1_override when given, else RANSAC
    MatchResult a = MatchCropped(c1, crop1, rm1_in, c2, crop2, rm2_in, oa);
    if (a.first_step1_inliers.size() != a.corrs.pixel_normal.size() || a.first_step1_inliers.empty()) return a;
    Correspondences rest;
    const bool weighted = a.corrs.pixel_normal_weight.size() == a.corrs.pixel_normal.size();
    for (size_t k = 0; k < a.corrs.pixel_normal.size(); ++k) {
      if (a.first_step1_inliers[k]) continue;
      rest.pixel_normal.push_back(a.corrs.pixel_normal[k]);
      if (weighted) rest.pixel_normal_weight.push_back(a.corrs.pixel_normal_weight[k]);
    }
    Step1Options so = o.align_solver.step1;
    so.threads = std::max(1, o.threads);
    auto t0 = std::chrono::steady_clock::now();
    const Step1Result s1b = RunStep1(UnitRows(rest), so);
    const double tb = Since(t0);
    a.time_step1_s += tb;
    a.time_match_s += tb;
    if (!s1b.ok) return a;
    oa.step1_override = s1b.model;
    MatchResult b = MatchCropped(c1, crop1, std::move(rm1_in), c2, crop2, std::move(rm2_in), oa);
    return KeepLargerObjective(std::move(a), std::move(b), "second step-1 candidate (" + std::to_string(rest.pixel_normal.size()) +
                               " rows outside the first's inliers)", "first", "second");
  }
  if (o.silhouette_retry && o.rm_matcher == "align") {
    MatchPipelineOptions oa = o;
    oa.silhouette_retry = false;
    RetryCache shared;
    RetryCache* rc = o.silhouette_retry_cache ? &shared : nullptr;
    // One extractor for every answer (the warped retry extracts features again); its loading counts
    // as the first answer's feature time, where it would be without the sharing.
    const auto tl = std::chrono::steady_clock::now();
    if (rc && !oa.normal_extractor) oa.normal_extractor = FeatureExtractor::Load(oa.normal_model, oa.threads);
    const double load_s = Since(tl);
    MatchResult first = MatchCroppedImpl(c1, crop1, rm1_in, c2, crop2, rm2_in, oa, rc);
    first.time_features_s += load_s;
    const double thr = o.silhouette_retry_threshold;
    if (first.silhouette_mismatch < 0.0 || first.silhouette_mismatch <= thr) return first;
    std::vector<MatchPipelineOptions> variants;
    MatchPipelineOptions v = oa;
    v.rm_align.silhouette_weight = o.silhouette_retry_weight;
    variants.push_back(v);
    if (o.silhouette_retry_rotation_search > 0) {
      v = oa;
      v.rm_align.rotation_search_starts = o.silhouette_retry_rotation_search;
      variants.push_back(v);
    }
    for (int k = 1; k <= o.silhouette_retry_seeds; ++k) {
      v = oa;
      v.rm_align.silhouette_weight = o.silhouette_retry_weight;
      v.align_solver.step1.ransac.seed = oa.align_solver.step1.ransac.seed + static_cast<uint64_t>(k);
      variants.push_back(v);
    }
    if (o.silhouette_retry_warp_rounds > 0) {
      v = oa;
      v.warp2_step1_rounds = o.silhouette_retry_warp_rounds;
      v.warp2_keep_unwarped = false;  // the unwarped answer is the first
      variants.push_back(v);
    }
    std::vector<MatchResult> answers;
    answers.push_back(std::move(first));
    for (const MatchPipelineOptions& vo : variants) answers.push_back(MatchCroppedImpl(c1, crop1, rm1_in, c2, crop2, rm2_in, vo, rc));
    int keep = -1;
    for (int k = 0; k < static_cast<int>(answers.size()); ++k) {
      const MatchResult& a = answers[k];
      if (!a.align.refined || a.silhouette_mismatch < 0.0 || a.silhouette_mismatch > thr) continue;
      if (keep < 0 || a.align.objective > answers[keep].align.objective) keep = k;
    }
    if (keep < 0) {
      for (int k = 0; k < static_cast<int>(answers.size()); ++k) {
        const MatchResult& a = answers[k];
        if (!a.align.refined || a.silhouette_mismatch < 0.0) continue;
        if (keep < 0 || a.silhouette_mismatch < answers[keep].silhouette_mismatch) keep = k;
      }
    }
    if (keep < 0) keep = 0;
    std::vector<MatchResult::SilhouetteAnswer> tried;
    for (const MatchResult& a : answers) tried.push_back({a.align.refined, a.align.R21, a.align.objective, a.silhouette_mismatch});
    MatchResult out = std::move(answers[keep]);
    out.silhouette_answers = std::move(tried);
    for (int k = 0; k < static_cast<int>(answers.size()); ++k) {
      if (k == keep) continue;
      out.time_features_s += answers[k].time_features_s;
      out.time_match_s += answers[k].time_match_s;
      out.time_step1_s += answers[k].time_step1_s;
      out.time_sweep_s += answers[k].time_sweep_s;
      out.time_refine_s += answers[k].time_refine_s;
    }
    out.silhouette_retries = static_cast<int>(variants.size());
    out.silhouette_candidate = keep;
    char line[200];
    std::snprintf(line, sizeof line, "silhouette check: width mismatch %.1f%% > %.1f%%, %d retries, answer %d kept (mismatch %.1f%%); ",
                  100.0 * answers.front().silhouette_mismatch, 100.0 * thr, out.silhouette_retries, keep,
                  100.0 * out.silhouette_mismatch);
    out.note = line + out.note;
    return out;
  }
  if (o.warp2_step1_rounds > 0 && o.warp2_keep_unwarped && o.rm_matcher == "align") {
    MatchPipelineOptions oa = o;
    oa.warp2_keep_unwarped = false;
    oa.warp2_step1_rounds = 0;
    MatchResult a = MatchCropped(c1, crop1, rm1_in, c2, crop2, rm2_in, oa);
    oa.warp2_step1_rounds = o.warp2_step1_rounds;
    MatchResult b = MatchCropped(c1, crop1, std::move(rm1_in), c2, crop2, std::move(rm2_in), oa);
    return KeepLargerObjective(std::move(a), std::move(b), "unwarped and warped matching", "unwarped", "warped");
  }
  MatchResult r;
  r.crop1 = crop1;
  r.crop2 = crop2;
  r.crop_normals1 = c1.normals;
  r.crop_normals2 = c2.normals;
  r.crop_mask1 = c1.mask;
  r.crop_mask2 = c2.mask;
  r.rm1 = std::move(rm1_in);
  r.rm2 = std::move(rm2_in);

  auto t = std::chrono::steady_clock::now();
  const std::shared_ptr<FeatureExtractor> extractor =
      o.normal_extractor ? o.normal_extractor : std::shared_ptr<FeatureExtractor>(FeatureExtractor::Load(o.normal_model, o.threads));
  extractor->SetScales(o.normal_scales);
  FeatureMatrix P1, P2;
  auto feature_input = [&](const Image& normals, const Image& mask) {
    return o.canonical_gbr_features ? DistortNormalMap(normals, mask, CanonicalGbr(normals, mask)) : normals;
  };
  // With o.normal_shape_weight > 0, each descriptor also carries its pixel's shape channel.
  auto with_shape = [&](FeatureMatrix F, const FeatureMatrix& P, const Image& normals) {
    const double w = o.normal_shape_weight;
    if (!(w > 0.0)) return F;
    const Image g = NormalGeometryImage(normals);
    FeatureMatrix out(F.rows(), F.cols() + 2);
    const double scale = 1.0 / std::sqrt(1.0 + w * w);
    for (Eigen::Index i = 0; i < F.rows(); ++i) {
      const int x = std::clamp(static_cast<int>(std::floor(P(i, 0))), 0, g.width - 1);
      const int y = std::clamp(static_cast<int>(std::floor(P(i, 1))), 0, g.height - 1);
      const double c0 = g.at(x, y, 0), c1 = g.at(x, y, 1), c2 = g.at(x, y, 2);
      const bool defined = c0 * c0 + c1 * c1 + c2 * c2 > 0.5;  // a unit (c0, c1, c2); all 0 where undefined
      out.row(i).head(F.cols()) = F.row(i) * static_cast<float>(scale);
      out(i, F.cols()) = defined ? static_cast<float>(w * std::cos(0.5 * M_PI * c0) * scale) : 0.0f;
      out(i, F.cols() + 1) = defined ? static_cast<float>(w * std::sin(0.5 * M_PI * c0) * scale) : 0.0f;
    }
    return out;
  };
  FeatureMatrix F1, F2;
  if (cache && cache->features) {
    F1 = cache->F1, P1 = cache->P1, F2 = cache->F2, P2 = cache->P2;
  } else {
    F1 = with_shape(extractor->Extract(feature_input(c1.normals, c1.mask), c1.mask, &P1), P1, c1.normals);
    F2 = with_shape(extractor->Extract(feature_input(c2.normals, c2.mask), c2.mask, &P2), P2, c2.normals);
    if (cache) {
      cache->F1 = F1, cache->P1 = P1, cache->F2 = F2, cache->P2 = P2;
      cache->features = true;
    }
  }
  r.time_features_s = Since(t);

  t = std::chrono::steady_clock::now();
  // Depth of each crop's normals integrated on its own (input px: x side / size), for step 1.
  Image D1, D2;
  const bool dense = o.dense_step1 && (o.guided || o.rm_matcher == "align");
  if (cache && cache->depth) {
    D1 = cache->D1;
    D2 = cache->D2;
  } else if (o.integrate_depth || dense || !o.warp2.empty() || o.warp2_step1_rounds > 0) {
    // The two crops at once (each a sparse solve of its own).
    std::exception_ptr e1, e2;  // an exception must not leave an OpenMP section
#pragma omp parallel sections num_threads(2)
    {
#pragma omp section
      try { D1 = IntegrateNormals(c1.normals, c1.mask, o.integrate); } catch (...) { e1 = std::current_exception(); }
#pragma omp section
      try { D2 = IntegrateNormals(c2.normals, c2.mask, o.integrate); } catch (...) { e2 = std::current_exception(); }
    }
    if (e1) std::rethrow_exception(e1);
    if (e2) std::rethrow_exception(e2);
    if (cache) {
      cache->D1 = D1;
      cache->D2 = D2;
      cache->depth = true;
    }
  }
  auto rows_of_p = [&](const std::vector<DenseMatch>& m, const FeatureMatrix& P2s, MatchResult* out) {
    out->corrs.pixel_normal.clear();
    out->px1.clear();
    out->px2.clear();
    out->px_ratio.clear();
    out->px_similarity.clear();
    out->corrs.pixel_normal_weight.clear();
    for (const DenseMatch& d : m) {
      const Vec2 a(P1(d.i, 0), P1(d.i, 1)), b(P2s(d.j, 0), P2s(d.j, 1));
      PixelNormalCorr c;
      c.uv1 = out->crop1.ToInput(a);
      c.uv2 = out->crop2.ToInput(b);
      c.n1 = NormalAt(c1.normals, a);
      c.n2 = NormalAt(c2.normals, b);
      double z1, z2;
      if (o.integrate_depth && SampleMaskedDepth(D1, c1.mask, a.x(), a.y(), &z1) &&
          SampleMaskedDepth(D2, c2.mask, b.x(), b.y(), &z2)) {
        c.d1 = z1 * out->crop1.side / out->crop1.size;
        c.d2 = z2 * out->crop2.side / out->crop2.size;
      }
      out->corrs.pixel_normal.push_back(c);
      out->px1.push_back(a);
      out->px2.push_back(b);
      out->px_ratio.push_back(d.similarity > 0.0f ? std::max(d.second, 0.0f) / d.similarity : 1.0f);
      out->px_similarity.push_back(d.similarity);
      if (o.distinct_weight_power > 0.0) {
        const double f = o.normal_match.spread_fraction;
        out->corrs.pixel_normal_weight.push_back(std::pow(std::max(0.0, (f - out->px_ratio.back()) / f), o.distinct_weight_power));
      }
    }
  };
  auto rows_of = [&](const std::vector<DenseMatch>& m, MatchResult* out) { rows_of_p(m, P2, out); };
  if (cache && cache->rows) {
    r.corrs = cache->corrs;
    r.px1 = cache->px1;
    r.px2 = cache->px2;
    r.px_ratio = cache->px_ratio;
    r.px_similarity = cache->px_similarity;
  } else {
    rows_of(MatchDense(F1, P1, F2, P2, o.normal_match), &r);
    if (cache) {
      cache->corrs = r.corrs;
      cache->px1 = r.px1;
      cache->px2 = r.px2;
      cache->px_ratio = r.px_ratio;
      cache->px_similarity = r.px_similarity;
      cache->rows = true;
    }
  }
  r.time_match_s = Since(t);
  // Warped matching: view 2's surface moved by a point map, its features extracted again and
  // matched; the rows keep view 2's own pixels (the warped pixels' source positions).
  std::optional<Step1Result> warp_step1;
  std::string warp_note;
  Step1Options warp_so = o.align_solver.step1;
  warp_so.threads = std::max(1, o.threads);
  auto count_inliers = [](const Step1Result& s1) {
    return s1.ok ? static_cast<int>(std::count(s1.inliers.begin(), s1.inliers.end(), 1)) : 0;
  };
  auto try_warp = [&](const Mat3& A, MatchResult* rows, Step1Result* s1) {
    auto tk = std::chrono::steady_clock::now();
    const WarpedView w = WarpViewLinear(c2.normals, c2.mask, D2, A, o.work_size, o.margin);
    FeatureMatrix Pw;
    const FeatureMatrix Fw = with_shape(extractor->Extract(feature_input(w.normals, w.mask), w.mask, &Pw), Pw, w.normals);
    r.time_features_s += Since(tk);
    tk = std::chrono::steady_clock::now();
    FeatureMatrix Ps = Pw;  // the source position of every warped pixel
    for (Eigen::Index j = 0; j < Pw.rows(); ++j) {
      const int x = std::clamp(static_cast<int>(std::floor(Pw(j, 0))), 0, w.source.width - 1);
      const int y = std::clamp(static_cast<int>(std::floor(Pw(j, 1))), 0, w.source.height - 1);
      Ps(j, 0) = w.source.at(x, y, 0);
      Ps(j, 1) = w.source.at(x, y, 1);
    }
    rows->crop1 = r.crop1;
    rows->crop2 = r.crop2;
    rows_of_p(MatchDense(F1, P1, Fw, Pw, o.normal_match), Ps, rows);
    const auto t1 = std::chrono::steady_clock::now();
    *s1 = RunStep1(UnitRows(rows->corrs), warp_so);
    r.time_step1_s += Since(t1);
    r.time_match_s += Since(tk);
  };
  auto take_rows = [&](MatchResult&& rows, Step1Result&& s1) {
    r.corrs.pixel_normal = std::move(rows.corrs.pixel_normal);
    r.corrs.pixel_normal_weight = std::move(rows.corrs.pixel_normal_weight);
    r.px1 = std::move(rows.px1);
    r.px2 = std::move(rows.px2);
    r.px_ratio = std::move(rows.px_ratio);
    r.px_similarity = std::move(rows.px_similarity);
    warp_step1 = std::move(s1);
  };
  // Step 1 on the unwarped rows (a retry's answers with one RANSAC seed share it).
  auto raw_step1 = [&](const Step1Options& so) {
    if (!cache) return RunStep1(UnitRows(r.corrs), so);
    const auto it = cache->raw_step1.find(so.ransac.seed);
    if (it != cache->raw_step1.end()) return it->second;
    return cache->raw_step1[so.ransac.seed] = RunStep1(UnitRows(r.corrs), so);
  };
  if (!o.warp2.empty()) {  // fixed candidates: the most step-1 inliers win
    std::vector<MatchResult> cand(o.warp2.size());
    std::vector<Step1Result> cand_s1(o.warp2.size());
    for (size_t k = 0; k < o.warp2.size(); ++k) {
      try_warp(o.warp2[k], &cand[k], &cand_s1[k]);
      r.warp2_inliers.push_back(count_inliers(cand_s1[k]));
    }
    int best = -1, best_n = -1;
    std::optional<Step1Result> id_s1;
    if (o.warp2_with_identity) {
      const auto tk = std::chrono::steady_clock::now();
      id_s1 = RunStep1(UnitRows(r.corrs), warp_so);
      r.time_step1_s += Since(tk);
      r.time_match_s += Since(tk);
      best_n = count_inliers(*id_s1);
      r.warp2_inliers.push_back(best_n);
    }
    for (size_t k = 0; k < cand.size(); ++k)
      if (r.warp2_inliers[k] > best_n) best = static_cast<int>(k), best_n = r.warp2_inliers[k];
    if (best >= 0 || !o.warp2_with_identity) {
      best = std::max(best, 0);
      take_rows(std::move(cand[best]), std::move(cand_s1[best]));
    } else {
      warp_step1 = std::move(id_s1);
    }
    r.warp2_chosen = best;
  }
  if (o.warp2_step1_rounds > 0 && !o.step1_override) {  // warps from step 1's own model
    if (!warp_step1) {
      const auto tk = std::chrono::steady_clock::now();
      warp_step1 = raw_step1(warp_so);
      r.time_step1_s += Since(tk);
      r.time_match_s += Since(tk);
    }
    const size_t first = r.warp2_inliers.size();
    r.warp2_inliers.push_back(count_inliers(*warp_step1));
    // A model whose G21 is near singular can neither be inverted for the warp nor be passed on.
    auto well_conditioned = [](const Step1Result& s1) {
      if (!s1.ok) return false;
      const Eigen::JacobiSVD<Mat3> svd(s1.model.G21);
      const Vec3 sv = svd.singularValues();
      return std::isfinite(sv(0)) && sv(0) > 0.0 && sv(2) > 1e-3 * sv(0);
    };
    for (int round = 0; round < o.warp2_step1_rounds && well_conditioned(*warp_step1); ++round) {
      Mat3 A = warp_step1->model.G21.inverse().transpose();  // points move by G21^-T (normals by G21)
      if (A.determinant() < 0) A = -A;
      MatchResult rows;
      Step1Result s1;
      try_warp(A, &rows, &s1);
      const int n = count_inliers(s1);
      r.warp2_inliers.push_back(n);
      if (!well_conditioned(s1)) break;
      if (!(o.warp2_accept_any ? s1.ok : n > count_inliers(*warp_step1))) break;
      take_rows(std::move(rows), std::move(s1));
      r.warp2_chosen = round;
    }
    char line[160];
    std::snprintf(line, sizeof line, "warped matching: %d of %d rounds kept, step-1 inliers %d -> %d", r.warp2_chosen + 1,
                  o.warp2_step1_rounds, r.warp2_inliers[first], count_inliers(*warp_step1));
    warp_note = line;
  }
  r.unguided_rows = static_cast<int>(r.corrs.pixel_normal.size());
  std::string guided_note;
  if (o.guided || o.rm_matcher == "align") {
    t = std::chrono::steady_clock::now();
    const std::string bad = o.align_solver.Check();
    if (!bad.empty()) throw std::invalid_argument("invalid solver options: " + bad);
    // Step 1's hypotheses scored on the matcher's threads (the result does not depend on them).
    Step1Options step1_options = o.align_solver.step1;
    step1_options.threads = std::max(1, o.threads);
    auto t1 = std::chrono::steady_clock::now();
    // A retry's answer without warped or moved rows continues from step 1 as an earlier answer with
    // its RANSAC seed left it, after the dense step.
    const bool after_cacheable = cache && !o.step1_override && o.warp2.empty() && o.warp2_step1_rounds == 0 &&
                                 o.position_rounds == 0 && !o.guided;  // (without a warp, warp_step1 is unset)
    const uint64_t seed = step1_options.ransac.seed;
    const bool restored = after_cacheable && cache->after_step1.count(seed) > 0;
    if (restored) {
      const RetryCache::AfterStep1& a = cache->after_step1.at(seed);
      r.step1 = a.step1;
      r.first_step1_inliers = a.first_inliers;
      r.dense_applied = a.dense_applied;
      r.dense_rows = a.dense_rows;
      r.dense_stats = a.dense_stats;
    } else if (o.step1_override) {
      r.step1 = Step1Result{};
      r.step1.model = *o.step1_override;
      r.step1.ok = RescoreStep1(UnitRows(r.corrs), r.step1.model, step1_options, &r.step1);
      if (!r.step1.ok) r.step1.message = "the given step-1 model has too few inliers on the rows";
    } else if (warp_step1) {
      r.step1 = std::move(*warp_step1);
    } else {
      r.step1 = raw_step1(step1_options);
    }
    if (!restored) r.first_step1_inliers = r.step1.inliers;
    r.time_step1_s += Since(t1);
    for (int round = 0; round < o.position_rounds && r.step1.ok; ++round) {
      const double tp = o.align_solver.step1.pixel_threshold_px, tn = DegToRad(o.align_solver.step1.normal_threshold_deg);
      Correspondences moved = r.corrs;
      std::vector<Vec2> moved_px2 = r.px2;
      double shift = 0.0;
      const int n = MovePositionsToModel(r.step1.model, r.step1.inliers, c2.normals, c2.mask, D2, r.crop2, o.position_window,
                                         o.position_step, tp, tn, o.position_prior_px, &moved, &moved_px2, &shift);
      t1 = std::chrono::steady_clock::now();
      Step1Result s1 = RunStep1(UnitRows(moved), step1_options);
      r.time_step1_s += Since(t1);
      if (!s1.ok) break;
      r.corrs.pixel_normal = std::move(moved.pixel_normal);
      r.px2 = std::move(moved_px2);
      r.step1 = std::move(s1);
      r.positions_moved = n;
      r.position_shift_px = n > 0 ? shift / n : 0.0;
    }
    if (o.guided && r.step1.ok) {
      const double tp = o.guided_pixel_px > 0 ? o.guided_pixel_px : o.align_solver.step1.pixel_threshold_px;
      const double tn = DegToRad(o.guided_normal_deg > 0 ? o.guided_normal_deg : o.align_solver.step1.normal_threshold_deg);
      for (int round = 0; round < o.guided_rounds; ++round) {
        const std::vector<DenseMatch> gm = MatchDense(
            F1, P1, F2, P2, o.normal_match, Step1Gate(r.step1.model, P1, r.crop1, c1.normals, P2, r.crop2, c2.normals, tp, tn));
        MatchResult g;
        g.crop1 = r.crop1;
        g.crop2 = r.crop2;
        rows_of(gm, &g);
        const Step1Model gate_model = r.step1.model;
        t1 = std::chrono::steady_clock::now();
        Step1Result s1 = RunStep1(UnitRows(g.corrs), step1_options);
        r.time_step1_s += Since(t1);
        if (!s1.ok) {
          guided_note = "guided re-matching round " + std::to_string(round + 1) + " not used (step 1 failed on its " +
                        std::to_string(gm.size()) + " rows: " + s1.message + ")";
          break;
        }
        r.corrs.pixel_normal = std::move(g.corrs.pixel_normal);
        r.corrs.pixel_normal_weight = std::move(g.corrs.pixel_normal_weight);
        r.px1 = std::move(g.px1);
        r.px2 = std::move(g.px2);
        r.px_ratio = std::move(g.px_ratio);
        r.px_similarity = std::move(g.px_similarity);
        r.step1 = std::move(s1);
        r.guided = true;
        r.guided_gate = gate_model;
        guided_note = "guided re-matching: " + std::to_string(r.unguided_rows) + " -> " +
                      std::to_string(r.corrs.pixel_normal.size()) + " normal-map rows";
      }
    } else if (o.guided) {
      guided_note = "guided re-matching not used (step 1 failed on the first rows: " + r.step1.message + ")";
    }
    if (dense && r.step1.ok && !restored) {
      const DenseStep1View a{&c1.normals, &c1.mask, &D1, r.crop1.x0, r.crop1.y0, r.crop1.side / r.crop1.size};
      const DenseStep1View b{&c2.normals, &c2.mask, &D2, r.crop2.x0, r.crop2.y0, r.crop2.side / r.crop2.size};
      const Correspondences rows = UnitRows(r.corrs);
      Step1Model dm = r.step1.model;
      t1 = std::chrono::steady_clock::now();
      std::vector<PixelNormalCorr> drows;
      if (DenseRefineStep1(rows, r.step1.inliers, a, b, o.align_solver.step1, o.dense, &dm, &r.dense_stats, &drows) &&
          RescoreStep1(rows, dm, o.align_solver.step1, &r.step1)) {
        r.step1.model = dm;
        r.dense_applied = true;
        r.dense_rows = std::move(drows);
      }
      r.time_step1_s += Since(t1);
    }
    if (after_cacheable && !restored) {
      cache->after_step1[seed] = RetryCache::AfterStep1{r.step1, r.first_step1_inliers, r.dense_applied, r.dense_rows, r.dense_stats};
    }
    r.time_match_s += Since(t);
  }
  auto add_note = [&guided_note, &warp_note](MatchResult* res) {
    for (const std::string* n : {&guided_note, &warp_note}) {
      if (n->empty()) continue;
      res->note = res->note.empty() ? *n : *n + "; " + res->note;
    }
  };
  if (o.rm_matcher == "none") {
    r.note = "reflection matching off: no reflection correspondences (eta will not be resolved)";
    add_note(&r);
    return r;
  }
  // Reflection rows (each branch returns early when it has none).
  auto reflections = [&]() {
    t = std::chrono::steady_clock::now();
    const RmGrid rm1 = r.rm1.layout == RmLayout::kReflection ? r.rm1 : ConvertLayout(r.rm1, RmLayout::kReflection, r.rm1.size());
    const RmGrid rm2 = r.rm2.layout == RmLayout::kReflection ? r.rm2 : ConvertLayout(r.rm2, RmLayout::kReflection, r.rm2.size());
    const int s = rm1.size();
    auto normal_at = [s](const Vec2& px) {  // texel coordinates (centres at +0.5) -> distorted normal
      return NormalOfDisk(Vec2(2.0 * px.x() / s - 1.0, 2.0 * px.y() / s - 1.0), RmLayout::kReflection);
    };
    if (o.rm_matcher == "align") {
      // The eta sweep of the RMs' agreement from step 1 on the pixel rows (above).
      const Step1Result& s1 = r.step1;
      if (!s1.ok) {
        r.note = "RM alignment needs step 1 of the solver, which failed: step 1 failed: " + s1.message;
        r.time_match_s += Since(t);
        return;
      }
      // Both crops' silhouette widths in input pixels (the rows' frame); none where a mask is clipped.
      std::vector<double> widths1, widths2;
      if (!r.crop1.clipped && !r.crop2.clipped) {
        widths1 = MaskWidths(c1.mask);
        widths2 = MaskWidths(c2.mask);
        for (double& w : widths1) w *= r.crop1.side / r.crop1.size;
        for (double& w : widths2) w *= r.crop2.side / r.crop2.size;
      }
      auto ts = std::chrono::steady_clock::now();
      // Material-aware mix (RmAlignOptions::auto_mix_weight): the mirror / normal mix only where its
      // sweep finds a large diffuse-like share.
      RmAlignOptions align_options = o.rm_align;
      if (o.rm_align.auto_mix_weight > 0.0) {
        align_options.normal_transfer_mix = true;
        r.align = AlignRmsOverEta(s1.model, rm1, rm2, align_options);
        if (!(r.align.ok && r.align.mix_weight >= o.rm_align.auto_mix_weight)) {
          align_options.normal_transfer_mix = false;
          r.align = AlignRmsOverEta(s1.model, rm1, rm2, align_options);
        }
      } else {
        r.align = AlignRmsOverEta(s1.model, rm1, rm2, align_options);
      }
      r.time_sweep_s = Since(ts);
      std::string refine_note;
      if (o.rm_align.refine) {
        // All nine parameters from the sweep's maxima: step 1's (phi, theta) may be far off.
        const Correspondences rows = UnitRows(r.corrs);
        const Correspondences dense_rows =
            o.dense_rows_in_refinement && r.dense_applied && r.dense_rows.size() >= 4 ? UnitRows(r.dense_rows) : Correspondences{};
        RmRefineInput in;
        in.rows = dense_rows.pixel_normal.empty() ? &rows : &dense_rows;
        in.t_pixel_px = o.align_solver.step1.pixel_threshold_px;
        in.t_normal_rad = DegToRad(o.align_solver.step1.normal_threshold_deg);
        in.t_depth_px = o.align_solver.step1.depth_threshold_px;
        if (align_options.canonical_prior_weight > 0.0) {
          // Each view's distortion as its canonical GBR C estimates it: G = C^-1 (core/gbr.h).
          auto estimate = [](const Image& n, const Image& m, const char* view) {
            try {
              const Gbr c = CanonicalGbr(n, m);
              return Gbr{-c.mu / c.lambda, -c.nu / c.lambda, 1.0 / c.lambda};
            } catch (const std::invalid_argument& e) {
              throw std::invalid_argument(std::string(view) + " normal map: " + e.what());
            }
          };
          in.prior_g1 = estimate(c1.normals, c1.mask, "view 1");
          in.prior_g2 = estimate(c2.normals, c2.mask, "view 2");
        }
        if (align_options.silhouette_weight > 0.0) {
          in.widths1 = widths1;
          in.widths2 = widths2;
        }
        if (align_options.rotation_search_starts > 0) {
          // Rotations from the two RMs alone, the GBRs at the prior's centres: starts that do not
          // depend on step 1's (phi, theta).
          const Gbr g1 = in.prior_g1 ? *in.prior_g1 : Gbr{}, g2 = in.prior_g2 ? *in.prior_g2 : Gbr{};
          ts = std::chrono::steady_clock::now();
          in.extra_starts = RmRotationCandidates(rm1, rm2, g1, g2, align_options.rotation_search_starts, 20.0, align_options,
                                                 o.rotation_search);
          r.time_rotation_search_s = Since(ts);
        }
        Step1Model refined;
        const double eta0 = r.align.eta;
        ts = std::chrono::steady_clock::now();
        RmAlignResult ra = RefineRmAlignment(s1.model, r.align, rm1, rm2, in, align_options, &refined);
        r.time_refine_s = Since(ts) + r.time_rotation_search_s;
        if (ra.refined) {
          std::vector<char> inl;
          const double g = ScoreStep1(rows, refined, in.t_pixel_px, in.t_normal_rad, &inl, in.t_depth_px);
          int n = 0;
          for (char c : inl) n += c ? 1 : 0;
          char line[200];
          if (n >= o.align_solver.step1.min_inliers) {
            const PhiTheta before = r.step1.model.angles;
            r.step1.model = refined;
            r.step1.score = g;
            r.step1.inliers = std::move(inl);
            r.step1.num_inliers = n;
            r.align = std::move(ra);
            std::snprintf(line, sizeof line, "refined: (phi, theta) (%.1f, %.1f) -> (%.1f, %.1f) deg, eta %.1f -> %.1f deg, %d pixel inliers; ",
                          RadToDeg(before.phi), RadToDeg(before.theta), RadToDeg(refined.angles.phi),
                          RadToDeg(refined.angles.theta), RadToDeg(eta0), RadToDeg(r.align.eta), n);
          } else {
            std::snprintf(line, sizeof line, "refinement dropped (%d pixel inliers); ", n);
          }
          refine_note = line;
        }
      }
      const RmAlignResult& a = r.align;
      if (!a.ok) {
        r.note = a.plausible_etas == 0
                     ? "RM alignment: no eta decomposes step 1's G21 into plausible GBRs (|mu|, |nu| <= " +
                           std::to_string(o.rm_align.gbr_bounds.max_abs_mu_nu).substr(0, 4) + ", |log lambda| <= " +
                           std::to_string(o.rm_align.gbr_bounds.max_abs_log_lambda).substr(0, 4) + ")"
                     : "RM alignment: the RMs share too few observed texels at every plausible eta";
      } else {
        r.corrs.reflection = a.corrs;
        r.rm_px1 = a.px1;
        r.rm_px2 = a.px2;
        char line[160];
        std::snprintf(line, sizeof line, "RM alignment: eta %.1f deg, score %.3f (best more than 20 deg away %.3f), %d co-observed texels",
                      RadToDeg(a.eta), a.correlation, a.second_best, a.overlap);
        r.note = refine_note.empty() ? std::string(line) : "RM alignment " + refine_note + (line + 14);
        if (!widths1.empty()) {
          // The answer's (phi, theta): the refinement's when it was kept, else step 1's (the sweep keeps them).
          r.silhouette_mismatch = WidthMismatch(widths1, widths2, r.step1.model.angles.phi, r.step1.model.angles.theta);
          std::snprintf(line, sizeof line, "; silhouette width mismatch %.1f%%", 100.0 * r.silhouette_mismatch);
          r.note += line;
        }
      }
      r.time_match_s += Since(t);
      return;
    }
    if (o.rm_matcher == "sift") {
      for (const RmKeyMatch& m : MatchRmSift(rm1, rm2, o.rm_sift)) {
        r.corrs.reflection.push_back(ReflectionCorr{normal_at(m.p1), normal_at(m.p2)});
        r.rm_px1.push_back(m.p1);
        r.rm_px2.push_back(m.p2);
      }
      r.time_match_s += Since(t);
      return;
    }
    if (o.rm_matcher != "learned") throw std::invalid_argument("unknown RM matcher '" + o.rm_matcher + "' (align, sift, learned, none)");
    if (o.rmap_model.empty()) throw std::invalid_argument("the learned RM matcher needs an RM feature model");
    auto rx = FeatureExtractor::Load(o.rmap_model, o.threads);
    if (rx->input_channels() != kRmFeatureChannels) {
      throw std::invalid_argument(o.rmap_model + ": not an RM feature model (" + std::to_string(rx->input_channels()) +
                                  " input channels, expected " + std::to_string(kRmFeatureChannels) + ")");
    }
    Image valid1, valid2;
    const Image in1 = RmFeatureInput(rm1, o.rm_min_confidence, &valid1);
    const Image in2 = RmFeatureInput(rm2, o.rm_min_confidence, &valid2);
    FeatureMatrix T1, T2;
    const FeatureMatrix G1 = rx->Extract(in1, valid1, &T1);
    const FeatureMatrix G2 = rx->Extract(in2, valid2, &T2);
    auto directions = [s](const FeatureMatrix& T) {
      FeatureMatrix D(T.rows(), 3);
      for (int k = 0; k < T.rows(); ++k) {
        const Vec2 ab = DiskOfPixel(static_cast<int>(T(k, 1)), static_cast<int>(T(k, 0)), s);
        D.row(k) = ReflectionFromDisk(ab.x(), ab.y()).cast<float>().transpose();
      }
      return D;
    };
    r.time_features_s += Since(t);
    t = std::chrono::steady_clock::now();
    if (G1.rows() == 0 || G2.rows() == 0) {
      r.note = "an RM has no texel with confidence >= " + std::to_string(o.rm_min_confidence) + ": no reflection correspondences";
      return;
    }
    const std::vector<DenseMatch> rm = MatchDense(G1, directions(T1), G2, directions(T2), o.rm_match);
    for (const DenseMatch& d : rm) {
      const Vec2 a(T1(d.i, 0), T1(d.i, 1)), b(T2(d.j, 0), T2(d.j, 1));
      r.corrs.reflection.push_back(ReflectionCorr{normal_at(a), normal_at(b)});
      r.rm_px1.push_back(a);
      r.rm_px2.push_back(b);
    }
    r.time_match_s += Since(t);
  };
  reflections();
  add_note(&r);
  return r;
}

}  // namespace

void SolverStart(const MatchResult& r, const MatchPipelineOptions& o, Correspondences* corrs, Step1Result* step1) {
  *corrs = r.corrs;
  *step1 = r.step1;
  if (!o.dense_rows_for_solver || !r.dense_applied || !r.step1.ok || r.dense_rows.size() < 4) return;
  Correspondences d = UnitRows(r.dense_rows);
  if (!RescoreStep1(d, r.step1.model, o.align_solver.step1, step1)) return;
  corrs->pixel_normal = std::move(d.pixel_normal);
  corrs->pixel_normal_weight.clear();
}

}  // namespace reflpose
