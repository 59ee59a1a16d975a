#include "reflpose/pipeline/matcher.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <stdexcept>

#include "reflpose/core/rm_layout.h"
#include "reflpose/core/rotation.h"
#include "reflpose/nn/feature_extractor.h"
#include "reflpose/solver/step1.h"
#include "reflpose/pipeline/rm_align.h"
#include "reflpose/solver/two_step.h"
#include "reflpose/rmap/rm_features.h"

namespace reflpose {
namespace {

double Since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

// Bilinear sample with zero outside.
void Bilinear(const Image& im, double x, double y, float* out) {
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

}  // namespace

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
  if (n < min_mask_pixels) bad("mask has " + std::to_string(n) + " object pixels (need at least " + std::to_string(min_mask_pixels) + ")");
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
  ViewInput out;
  out.image = Image(size, size, 3);
  out.mask = Image(size, size, 1);
  const bool normals = !v.normals.empty();
  if (normals) out.normals = Image(size, size, 3);
  for (int y = 0; y < size; ++y) {
    for (int x = 0; x < size; ++x) {
      const Vec2 p = crop->ToInput(Vec2(x + 0.5, y + 0.5));
      float m[1], c[4], n[4];
      Bilinear(v.mask, p.x(), p.y(), m);
      if (!(m[0] > 0.5f)) continue;
      Bilinear(v.image, p.x(), p.y(), c);
      Vec3 nn(0.0, 0.0, -1.0);
      if (normals) {
        Bilinear(v.normals, p.x(), p.y(), n);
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

MatchResult MatchViews(const ViewInput& v1, const ViewInput& v2, const MatchPipelineOptions& o) {
  if (o.work_size % 8 != 0 || o.work_size < 32) throw std::invalid_argument("work_size must be >= 32 and divisible by 8");
  ValidateViewInput(v1, "view 1", o.min_mask_pixels);
  ValidateViewInput(v2, "view 2", o.min_mask_pixels);
  Crop crop1, crop2;
  auto t = std::chrono::steady_clock::now();
  const ViewInput c1 = CropView(v1, o.work_size, o.margin, &crop1);
  const ViewInput c2 = CropView(v2, o.work_size, o.margin, &crop2);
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

MatchResult MatchCropped(const ViewInput& c1, const Crop& crop1, RmGrid rm1_in, const ViewInput& c2,
                         const Crop& crop2, RmGrid rm2_in, const MatchPipelineOptions& o) {
  if (c1.normals.empty() || c2.normals.empty()) throw std::invalid_argument("MatchCropped needs both views' normal maps");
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
  auto extractor = FeatureExtractor::Load(o.normal_model, o.threads);
  extractor->SetScales(o.normal_scales);
  FeatureMatrix P1, P2;
  const FeatureMatrix F1 = extractor->Extract(c1.normals, c1.mask, &P1);
  const FeatureMatrix F2 = extractor->Extract(c2.normals, c2.mask, &P2);
  r.time_features_s = Since(t);

  t = std::chrono::steady_clock::now();
  const std::vector<DenseMatch> m = MatchDense(F1, P1, F2, P2, o.normal_match);
  for (const DenseMatch& d : m) {
    const Vec2 a(P1(d.i, 0), P1(d.i, 1)), b(P2(d.j, 0), P2(d.j, 1));
    const int ax = static_cast<int>(a.x()), ay = static_cast<int>(a.y());
    const int bx = static_cast<int>(b.x()), by = static_cast<int>(b.y());
    PixelNormalCorr c;
    c.uv1 = r.crop1.ToInput(a);
    c.uv2 = r.crop2.ToInput(b);
    c.n1 = Vec3(c1.normals.at(ax, ay, 0), c1.normals.at(ax, ay, 1), c1.normals.at(ax, ay, 2));
    c.n2 = Vec3(c2.normals.at(bx, by, 0), c2.normals.at(bx, by, 1), c2.normals.at(bx, by, 2));
    r.corrs.pixel_normal.push_back(c);
    r.px1.push_back(a);
    r.px2.push_back(b);
  }
  r.time_match_s = Since(t);
  if (o.rm_matcher == "none") {
    r.note = "reflection matching off: no reflection correspondences (eta will not be resolved)";
    return r;
  }
  t = std::chrono::steady_clock::now();
  const RmGrid rm1 = r.rm1.layout == RmLayout::kReflection ? r.rm1 : ConvertLayout(r.rm1, RmLayout::kReflection, r.rm1.size());
  const RmGrid rm2 = r.rm2.layout == RmLayout::kReflection ? r.rm2 : ConvertLayout(r.rm2, RmLayout::kReflection, r.rm2.size());
  const int s = rm1.size();
  auto normal_at = [s](const Vec2& px) {  // texel coordinates (centres at +0.5) -> distorted normal
    return NormalOfDisk(Vec2(2.0 * px.x() / s - 1.0, 2.0 * px.y() / s - 1.0), RmLayout::kReflection);
  };
  if (o.rm_matcher == "align") {
    // Step 1 of the solver on the pixel rows, then the eta sweep of the RMs' agreement.
    const std::string bad = o.align_solver.Check();
    if (!bad.empty()) throw std::invalid_argument("invalid solver options: " + bad);
    Correspondences unit = r.corrs;  // unit in double precision, as SolveRelativePose makes them
    for (PixelNormalCorr& c : unit.pixel_normal) {
      c.n1.normalize();
      c.n2.normalize();
    }
    r.step1 = RunStep1(unit, o.align_solver.step1);
    const Step1Result& s1 = r.step1;
    if (!s1.ok) {
      r.note = "RM alignment needs step 1 of the solver, which failed: step 1 failed: " + s1.message;
      r.time_match_s += Since(t);
      return r;
    }
    const RmAlignResult a = AlignRmsOverEta(s1.model, rm1, rm2, o.rm_align);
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
      r.note = line;
    }
    r.time_match_s += Since(t);
    return r;
  }
  if (o.rm_matcher == "sift") {
    for (const RmKeyMatch& m : MatchRmSift(rm1, rm2, o.rm_sift)) {
      r.corrs.reflection.push_back(ReflectionCorr{normal_at(m.p1), normal_at(m.p2)});
      r.rm_px1.push_back(m.p1);
      r.rm_px2.push_back(m.p2);
    }
    r.time_match_s += Since(t);
    return r;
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
    return r;
  }
  const std::vector<DenseMatch> rm = MatchDense(G1, directions(T1), G2, directions(T2), o.rm_match);
  for (const DenseMatch& d : rm) {
    const Vec2 a(T1(d.i, 0), T1(d.i, 1)), b(T2(d.j, 0), T2(d.j, 1));
    r.corrs.reflection.push_back(ReflectionCorr{normal_at(a), normal_at(b)});
    r.rm_px1.push_back(a);
    r.rm_px2.push_back(b);
  }
  r.time_match_s += Since(t);
  return r;
}

}  // namespace reflpose
