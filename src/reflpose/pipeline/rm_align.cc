#include "reflpose/pipeline/rm_align.h"

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "reflpose/core/gbr.h"
#include "reflpose/core/reflection.h"
#include "reflpose/core/rm_layout.h"
#include "reflpose/core/rotation.h"
#include "reflpose/rmap/rm_features.h"
#include "reflpose/solver/decomposition.h"

namespace reflpose {
namespace {

// The scale c of log(1 + E / c): the median luminance of the confident texels.
double RobustScale(const RmGrid& rm, float min_conf) {
  const double m = RmMedianLuminance(rm, min_conf);
  return m < 0.0 ? 1.0 : std::max(m, 1e-9);
}

struct Texel {
  Vec3 n;      // distorted normal of the texel centre
  Vec3 value;  // log(1 + E / c)
  Vec2 px;
};

struct EtaScore {
  double corr = -1.0;
  int overlap = 0;
  bool plausible = false;  // the decomposition exists and lies within the GBR bounds
};

EtaScore Score(const Step1Model& m, double eta, const std::vector<Texel>& t1, const RmGrid& rm2, double c2,
               const RmAlignOptions& o, std::vector<std::pair<int, Vec3>>* pairs) {
  EtaScore sc;
  const auto d = DecomposeG21(m.G21, m.angles.phi, eta, m.angles.theta);
  if (!d || !o.gbr_bounds.Contains(d->g1) || !o.gbr_bounds.Contains(d->g2)) return sc;
  sc.plausible = true;
  double sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
  int n = 0;
  for (size_t k = 0; k < t1.size(); ++k) {
    const std::optional<Vec3> t = TransferReflectionNormal(t1[k].n, d->g1, d->R21, d->g2);
    if (!t) continue;
    const Vec3& n2 = *t;
    if (rm2.LookupConfidence(n2) < o.min_confidence) continue;
    const Vec3 e = rm2.Lookup(n2);
    for (int ch = 0; ch < 3; ++ch) {
      const double x = t1[k].value(ch), y = std::log1p(std::max(e(ch), 0.0) / c2);
      sx += x; sy += y; sxx += x * x; syy += y * y; sxy += x * y;
    }
    ++n;
    if (pairs) pairs->push_back({static_cast<int>(k), n2});
  }
  sc.overlap = n;
  if (n < std::max(30.0, o.min_overlap * t1.size())) return sc;
  const double N = 3.0 * n;
  // The solver's mild prior toward undistorted shapes (s_reg^e, as in its g2): near eta = 0
  // strongly flattening GBRs make any two RMs agree on a small patch.
  const double prior = std::pow(GbrRegularizer(d->g1, d->g2), o.sreg_exponent);
  if (o.score == RmAlignScore::kAbsDifference) {
    // Both views see one environment through one camera: no gain or offset between them.
    sc.corr = prior * (1.0 - std::sqrt(std::max(sxx - 2 * sxy + syy, 0.0) / N));
    return sc;
  }
  const double vx = sxx - sx * sx / N, vy = syy - sy * sy / N;
  if (vx <= 1e-12 || vy <= 1e-12) return sc;
  const double c = (sxy - sx * sy / N) / std::sqrt(vx * vy);
  sc.corr = c > 0.0 ? prior * c : c;
  return sc;
}

}  // namespace

std::optional<Vec3> TransferReflectionNormal(const Vec3& n1_distorted, const Gbr& g1, const Mat3& R21, const Gbr& g2) {
  const Mat3 Rt = R21.transpose();  // materialised, as before the helper existed (same rounding)
  const Vec3 l2 = Rt * Reflect<double>(GbrUndistort(n1_distorted, g1));
  const Vec3 h = l2 + OmegaO();
  if (h.norm() < 1e-6) return std::nullopt;
  const Vec3 n2 = GbrDistort(h.normalized(), g2);
  if (n2.z() >= -1e-6) return std::nullopt;  // not visible in view 2
  return n2;
}

RmAlignResult AlignRmsOverEta(const Step1Model& m, const RmGrid& rm1, const RmGrid& rm2, const RmAlignOptions& o) {
  if (rm1.empty() || rm2.empty() || rm1.size() != rm2.size()) throw std::invalid_argument("RM alignment: RMs must be non-empty and of one size");
  if (rm1.layout != RmLayout::kReflection || rm2.layout != RmLayout::kReflection) {
    throw std::invalid_argument("RM alignment: RMs must be in the reflection layout");
  }
  RmAlignResult r;
  const int s = rm1.size();
  const double c1 = RobustScale(rm1, o.min_confidence);
  const double c2 = o.score == RmAlignScore::kAbsDifference ? c1 : RobustScale(rm2, o.min_confidence);
  std::vector<Texel> all;
  for (int i = 0; i < s; ++i) {
    for (int j = 0; j < s; ++j) {
      if (!rm1.InDisk(i, j) || rm1.confidence.at(j, i) < o.min_confidence) continue;
      Texel t;
      t.n = NormalOfDisk(DiskOfPixel(i, j, s), RmLayout::kReflection);
      for (int ch = 0; ch < 3; ++ch) t.value(ch) = std::log1p(std::max(rm1.rgb.at(j, i, ch), 0.0f) / c1);
      t.px = Vec2(j + 0.5, i + 0.5);
      all.push_back(t);
    }
  }
  if (all.size() < 30) return r;
  std::vector<Texel> t1;
  const size_t stride = std::max<size_t>(1, all.size() / o.max_texels);
  for (size_t k = 0; k < all.size(); k += stride) t1.push_back(all[k]);

  const int nc = static_cast<int>(std::lround(360.0 / o.coarse_step_deg));
  r.sweep.assign(nc, -1.0);
  int best = -1;
  for (int k = 0; k < nc; ++k) {
    const EtaScore sc = Score(m, DegToRad(k * o.coarse_step_deg), t1, rm2, c2, o, nullptr);
    r.sweep[k] = sc.corr;
    r.plausible_etas += sc.plausible ? 1 : 0;
    if (r.sweep[k] > -1.0 && (best < 0 || r.sweep[k] > r.sweep[best])) best = k;
  }
  if (best < 0) return r;
  double best_eta = best * o.coarse_step_deg, best_c = r.sweep[best];
  for (double e = best_eta - o.coarse_step_deg; e <= best_eta + o.coarse_step_deg + 1e-9; e += o.fine_step_deg) {
    const double c = Score(m, DegToRad(e), t1, rm2, c2, o, nullptr).corr;
    if (c > best_c) { best_c = c; best_eta = e; }
  }
  for (int k = 0; k < nc; ++k) {
    double d = std::abs(k * o.coarse_step_deg - best_eta);
    d = std::min(d, 360.0 - d);
    if (d > 20.0) r.second_best = std::max(r.second_best, r.sweep[k]);
  }
  best_eta = std::fmod(best_eta + 360.0, 360.0);
  std::vector<std::pair<int, Vec3>> pairs;
  const EtaScore sc = Score(m, DegToRad(best_eta), t1, rm2, c2, o, &pairs);
  r.ok = sc.corr > -1.0;
  r.eta = DegToRad(best_eta);
  r.correlation = sc.corr;
  r.overlap = sc.overlap;
  const size_t st = std::max<size_t>(1, pairs.size() / std::max(1, o.max_corrs));
  for (size_t k = 0; k < pairs.size(); k += st) {
    const Texel& t = t1[pairs[k].first];
    r.corrs.push_back(ReflectionCorr{t.n, pairs[k].second});
    r.px1.push_back(t.px);
    const Vec2 p = PixelOfDisk(DiskOfNormal(pairs[k].second, RmLayout::kReflection), s);
    r.px2.push_back(Vec2(p.x() + 0.5, p.y() + 0.5));
  }
  return r;
}

}  // namespace reflpose
