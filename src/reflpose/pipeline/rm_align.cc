#include "reflpose/pipeline/rm_align.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <stdexcept>

#include "reflpose/core/gbr.h"
#include "reflpose/core/reflection.h"
#include "reflpose/core/rm_layout.h"
#include "reflpose/core/rotation.h"
#include "reflpose/rmap/rm_features.h"
#include "reflpose/shape/silhouette.h"
#include "reflpose/solver/combined_transform.h"
#include "reflpose/solver/decomposition.h"
#include "reflpose/solver/scores.h"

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

// The texel map of TransferReflectionNormal with its matrices formed once per transfer (the
// same products as GbrUndistort / GbrDistort, so the same rounding).
struct Transfer {
  Mat3 G1T, Rt, G2iT;
  Transfer(const Gbr& g1, const Mat3& R21, const Gbr& g2)
      : G1T(GbrMatrix(g1).transpose()), Rt(R21.transpose()), G2iT(GbrInverseTranspose(g2)) {}
  // The normal transfer: the distorted view-2 normal of the same world normal (nothing when hidden).
  std::optional<Vec3> Normal(const Vec3& n1_distorted) const {
    const Vec3 n1 = (G1T * n1_distorted).normalized();
    const Vec3 n2 = (G2iT * (Rt * n1)).normalized();
    if (n2.z() >= -1e-6) return std::nullopt;
    return n2;
  }
  // cos1, cos2 (optional): the cosines -n_z of the undistorted normals of the two views.
  std::optional<Vec3> operator()(const Vec3& n1_distorted, double* cos1 = nullptr, double* cos2 = nullptr) const {
    const Vec3 n1 = (G1T * n1_distorted).normalized();
    const Vec3 l2 = Rt * Reflect<double>(n1);
    const Vec3 h = l2 + OmegaO();
    if (h.norm() < 1e-6) return std::nullopt;
    const Vec3 u2 = h.normalized();
    const Vec3 n2 = (G2iT * u2).normalized();
    if (n2.z() >= -1e-6) return std::nullopt;  // not visible in view 2
    if (cos1) *cos1 = std::clamp(-n1.z(), 0.0, 1.0);
    if (cos2) *cos2 = std::clamp(-u2.z(), 0.0, 1.0);
    return n2;
  }
};

// sin^2 of the tilt eta of R21 = Rz(phi) Rx(eta) Rz(-theta): 1 - r33^2, floored away from 0.
double SinSqTilt(const Mat3& R21) { return std::max(1.0 - R21(2, 2) * R21(2, 2), 1e-12); }

struct EtaScore {
  double corr = -1.0;
  double mix_w = -1.0;  // normal_transfer_mix: the fitted weight
  int overlap = 0;
  bool plausible = false;  // the decomposition exists and lies within the GBR bounds
};

// The score of one transfer (g1, R21, g2) between the RMs; plausibility is the caller's.
EtaScore ScoreTransfer(const Gbr& g1, const Mat3& R21, const Gbr& g2, const std::vector<Texel>& t1, const RmGrid& rm2,
                       double c2, const RmAlignOptions& o, std::vector<std::pair<int, Vec3>>* pairs) {
  EtaScore sc;
  sc.plausible = true;
  double sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
  // The radial gain's normal equations (radial_gain: sum of z z^T and of z (x - y)).
  const bool radial = o.radial_gain && o.score == RmAlignScore::kAbsDifference;
  Eigen::Matrix2d zz = Eigen::Matrix2d::Zero();
  Eigen::Vector2d zd = Eigen::Vector2d::Zero();
  const bool mix = o.normal_transfer_mix && o.score == RmAlignScore::kAbsDifference;
  double sdd = 0.0, sed = 0.0;  // mix: sums of d^2 and (x - y_M) d, d = y_N - y_M
  const bool capped = o.diff_cap > 0.0 && o.score == RmAlignScore::kAbsDifference && !radial;
  const double cap2 = o.diff_cap * o.diff_cap;
  double scap = 0.0;  // capped (without the mix): sum of min(d^2, cap^2)
  std::vector<std::array<double, 2>> mix_terms;  // capped with the mix: (x - y_M, y_N - y_M) per texel and channel
  if (capped && mix) mix_terms.reserve(3 * t1.size());
  int n = 0;
  const Transfer transfer(g1, R21, g2);
  for (size_t k = 0; k < t1.size(); ++k) {
    double cos1 = 1.0, cos2 = 1.0;
    const std::optional<Vec3> t = radial ? transfer(t1[k].n, &cos1, &cos2) : transfer(t1[k].n);
    if (!t) continue;
    const Vec3& n2 = *t;
    float conf = 0.0f;
    const Vec3 e = rm2.LookupWithConfidence(n2, &conf);
    if (conf < o.min_confidence) continue;
    Eigen::Vector2d z = Eigen::Vector2d::Zero();
    if (radial) {
      const double a1 = 1.0 - cos1, a2 = 1.0 - cos2;
      z = Eigen::Vector2d(a1 * a1 - a2 * a2, std::pow(a1, 5) - std::pow(a2, 5));
      zz += 3.0 * z * z.transpose();
    }
    Vec3 en = e;
    if (mix) {
      const std::optional<Vec3> tn = transfer.Normal(t1[k].n);
      float cn = 0.0f;
      if (tn) {
        const Vec3 v = rm2.LookupWithConfidence(*tn, &cn);
        if (cn >= o.min_confidence) en = v;
      }
    }
    for (int ch = 0; ch < 3; ++ch) {
      const double x = t1[k].value(ch), y = std::log1p(std::max(e(ch), 0.0) / c2);
      sx += x; sy += y; sxx += x * x; syy += y * y; sxy += x * y;
      if (capped && !mix) scap += std::min((x - y) * (x - y), cap2);
      if (radial) zd += z * (x - y);
      if (mix) {
        const double d = std::log1p(std::max(en(ch), 0.0) / c2) - y;
        sdd += d * d;
        sed += (x - y) * d;
        if (capped) mix_terms.push_back({x - y, d});
      }
    }
    ++n;
    if (pairs) pairs->push_back({static_cast<int>(k), n2});
  }
  sc.overlap = n;
  if (n < std::max(30.0, o.min_overlap * t1.size())) return sc;
  const double N = 3.0 * n;
  // The solver's mild prior toward undistorted shapes (s_reg^e, as in its g2): near eta = 0
  // strongly flattening GBRs make any two RMs agree on a small patch.
  double prior = std::pow(GbrRegularizer(g1, g2), o.sreg_exponent);
  if (o.family_measure > 0.0) prior *= std::pow(SinSqTilt(R21), o.family_measure * o.sreg_exponent);
  if (o.score == RmAlignScore::kAbsDifference) {
    // Both views see one environment through one camera: no gain or offset between them.
    double ss = capped && !mix ? scap : sxx - 2 * sxy + syy;
    // Minus the part of the differences a gain shared by both views explains: a(cos1) - a(cos2)
    // with a(c) = k1 (1 - c)^2 + k2 (1 - c)^5 (Fresnel: both views see one material).
    if (radial && zz.determinant() > 1e-12 * (1.0 + zz.squaredNorm())) ss -= zd.dot(zz.ldlt().solve(zd));
    // Minus what the fitted mix of view 2's values at the normal transfer explains.
    if (mix && sdd > 1e-12) {
      const double w = std::clamp(sed / sdd, 0.0, 1.0);
      ss += -2.0 * w * sed + w * w * sdd;
      sc.mix_w = w;
      if (capped) {  // the least-squares weight, then the capped differences from the mixed value
        ss = 0.0;
        for (const auto& md : mix_terms) ss += std::min((md[0] - w * md[1]) * (md[0] - w * md[1]), cap2);
      }
    } else if (mix && capped) {
      ss = 0.0;
      for (const auto& md : mix_terms) ss += std::min(md[0] * md[0], cap2);
    }
    sc.corr = prior * (1.0 - std::sqrt(std::max(ss, 0.0) / N));
    return sc;
  }
  const double vx = sxx - sx * sx / N, vy = syy - sy * sy / N;
  if (vx <= 1e-12 || vy <= 1e-12) return sc;
  const double cov = sxy - sx * sy / N;
  const double dm = (sx - sy) / N;
  const double c = o.score == RmAlignScore::kConcordance ? 2.0 * cov / (vx + vy + N * dm * dm)  // Lin's
                                                         : cov / std::sqrt(vx * vy);         // Pearson
  sc.corr = c > 0.0 ? prior * c : c;
  return sc;
}

// RmAlignOptions::symmetric: view 2's texels, scored in view 1's map through the inverse transfer.
struct ReverseTexels {
  const std::vector<Texel>* t2 = nullptr;
  const RmGrid* rm1 = nullptr;
};

// ScoreTransfer, averaged with the reverse direction's score where `rev` is given (absdiff only;
// no score when either direction has none).
EtaScore ScoreBoth(const Gbr& g1, const Mat3& R21, const Gbr& g2, const std::vector<Texel>& t1, const RmGrid& rm2,
                   double c2, const RmAlignOptions& o, std::vector<std::pair<int, Vec3>>* pairs, const ReverseTexels* rev) {
  EtaScore a = ScoreTransfer(g1, R21, g2, t1, rm2, c2, o, pairs);
  if (rev == nullptr || rev->t2 == nullptr || o.score != RmAlignScore::kAbsDifference || a.corr <= -1.0) return a;
  const EtaScore b = ScoreTransfer(g2, R21.transpose(), g1, *rev->t2, *rev->rm1, c2, o, nullptr);
  a.corr = b.corr <= -1.0 ? -1.0 : 0.5 * (a.corr + b.corr);
  return a;
}

EtaScore Score(const Step1Model& m, double eta, const std::vector<Texel>& t1, const RmGrid& rm2, double c2,
               const RmAlignOptions& o, std::vector<std::pair<int, Vec3>>* pairs, const ReverseTexels* rev = nullptr) {
  const auto d = DecomposeG21(m.G21, m.angles.phi, eta, m.angles.theta);
  if (!d || !o.gbr_bounds.Contains(d->g1) || !o.gbr_bounds.Contains(d->g2)) return EtaScore{};
  return ScoreBoth(d->g1, d->R21, d->g2, t1, rm2, c2, o, pairs, rev);
}

// The reflection rows of one transfer: every floor(pairs / max_corrs)-th co-observed texel pair.
void SetRows(const std::vector<Texel>& t1, const std::vector<std::pair<int, Vec3>>& pairs, int s, const RmAlignOptions& o,
             RmAlignResult* r) {
  r->corrs.clear();
  r->px1.clear();
  r->px2.clear();
  const size_t st = std::max<size_t>(1, pairs.size() / std::max(1, o.max_corrs));
  for (size_t k = 0; k < pairs.size(); k += st) {
    const Texel& t = t1[pairs[k].first];
    r->corrs.push_back(ReflectionCorr{t.n, pairs[k].second});
    r->px1.push_back(t.px);
    const Vec2 p = PixelOfDisk(DiskOfNormal(pairs[k].second, RmLayout::kReflection), s);
    r->px2.push_back(Vec2(p.x() + 0.5, p.y() + 0.5));
  }
}

// Nelder-Mead maximisation of f from x0 with initial steps `step` (standard coefficients).
template <int N, typename F>
Eigen::Matrix<double, N, 1> NelderMeadMax(const F& f, const Eigen::Matrix<double, N, 1>& x0,
                                          const Eigen::Matrix<double, N, 1>& step, int max_evals, double* best_value) {
  using V = Eigen::Matrix<double, N, 1>;
  std::vector<V> x(N + 1, x0);
  std::vector<double> fx(N + 1);
  for (int i = 0; i < N; ++i) x[i + 1](i) += step(i);
  int evals = 0;
  for (int i = 0; i <= N; ++i) { fx[i] = f(x[i]); ++evals; }
  std::vector<int> idx(N + 1);
  while (evals < max_evals) {
    for (int i = 0; i <= N; ++i) idx[i] = i;
    std::sort(idx.begin(), idx.end(), [&](int a, int b) { return fx[a] > fx[b]; });  // best first
    const int b = idx[0], w = idx[N], sw = idx[N - 1];
    if (std::abs(fx[b] - fx[w]) < 1e-7) break;
    V c = V::Zero();
    for (int i = 0; i < N; ++i) c += x[idx[i]];
    c /= N;
    const V xr = c + (c - x[w]);
    const double fr = f(xr); ++evals;
    if (fr > fx[b]) {
      const V xe = c + 2.0 * (c - x[w]);
      const double fe = f(xe); ++evals;
      if (fe > fr) { x[w] = xe; fx[w] = fe; } else { x[w] = xr; fx[w] = fr; }
    } else if (fr > fx[sw]) {
      x[w] = xr; fx[w] = fr;
    } else {
      const V xc = fr > fx[w] ? V(c + 0.5 * (xr - c)) : V(c + 0.5 * (x[w] - c));
      const double fc = f(xc); ++evals;
      if (fc > std::max(fr, fx[w])) {
        x[w] = xc; fx[w] = fc;
      } else {  // shrink toward the best
        for (int i = 0; i <= N; ++i) {
          if (i == b) continue;
          x[i] = x[b] + 0.5 * (x[i] - x[b]);
          fx[i] = f(x[i]); ++evals;
        }
      }
    }
  }
  int b = 0;
  for (int i = 1; i <= N; ++i) if (fx[i] > fx[b]) b = i;
  *best_value = fx[b];
  return x[b];
}

// The step-1 model of a transfer: G21 = G1^-T R21 G2^T normalised, offset = median residual.
bool ModelOfTransfer(const Mat3& R21, const Gbr& g1, const Gbr& g2, const Correspondences& rows, Step1Model* m) {
  m->G21 = CombinedTransform(R21, g1, g2);
  if (!NormalizeG21(&m->G21, &m->angles)) return false;
  std::vector<double> res;
  res.reserve(rows.pixel_normal.size());
  const PixelLine line(m->angles.phi, m->angles.theta);
  for (const PixelNormalCorr& c : rows.pixel_normal) res.push_back(line.Residual(c.uv1, c.uv2, 0.0));
  if (res.empty()) return false;
  std::nth_element(res.begin(), res.begin() + res.size() / 2, res.end());
  m->offset = res[res.size() / 2];
  return true;
}

// rm1's confident texels (an even subsample of at most max_texels) and the scales c1, c2.
std::vector<Texel> SampleTexels(const RmGrid& rm1, const RmGrid& rm2, const RmAlignOptions& o, double* c2,
                                int max_texels, double c_fixed = 0.0) {
  if (rm1.empty() || rm2.empty() || rm1.size() != rm2.size()) throw std::invalid_argument("RM alignment: RMs must be non-empty and of one size");
  if (rm1.layout != RmLayout::kReflection || rm2.layout != RmLayout::kReflection) {
    throw std::invalid_argument("RM alignment: RMs must be in the reflection layout");
  }
  const int s = rm1.size();
  const double c1 = c_fixed > 0.0 ? c_fixed : RobustScale(rm1, o.min_confidence);
  *c2 = o.score == RmAlignScore::kCorrelation ? (c_fixed > 0.0 ? c_fixed : RobustScale(rm2, o.min_confidence)) : c1;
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
  std::vector<Texel> t1;
  if (all.size() < 30) return t1;
  const size_t stride = std::max<size_t>(1, all.size() / std::max(1, max_texels));
  for (size_t k = 0; k < all.size(); k += stride) t1.push_back(all[k]);
  return t1;
}

// The polynomial basis of the diffuse base in a unit normal: degree 2 (9 terms, the span of the
// real spherical harmonics of order <= 2) or 3 (16).
int BaseTerms(int order) { return order >= 3 ? 16 : (order == 2 ? 9 : 4); }
void BaseBasis(const Vec3& n, int order, double* b) {
  const double x = n.x(), y = n.y(), z = n.z();
  b[0] = 1.0; b[1] = x; b[2] = y; b[3] = z;
  if (order < 2) return;
  b[4] = x * y; b[5] = x * z; b[6] = y * z; b[7] = x * x - y * y; b[8] = 3.0 * z * z - 1.0;
  if (order < 3) return;
  b[9] = x * (x * x - 3.0 * y * y); b[10] = y * (3.0 * x * x - y * y); b[11] = z * (x * x - y * y); b[12] = x * y * z;
  b[13] = x * (5.0 * z * z - 1.0); b[14] = y * (5.0 * z * z - 1.0); b[15] = z * (5.0 * z * z - 3.0);
}

// One view's base (see RemoveDiffuseBase): `self`'s confident texels, each the per-channel
// minimum with `other` at the transferred normal Norm(T n) where that is visible and confident.
RmGrid OneDiffuseBase(const RmGrid& self, const RmGrid& other, const Mat3& T, const RmAlignOptions& o) {
  const int s = self.size(), order = o.diffuse_base_order, nb = BaseTerms(order);
  std::vector<Vec3> normals;
  std::vector<Vec3> values;
  for (int i = 0; i < s; ++i) {
    for (int j = 0; j < s; ++j) {
      if (!self.InDisk(i, j) || self.confidence.at(j, i) < o.min_confidence) continue;
      const Vec3 n = NormalOfDisk(DiskOfPixel(i, j, s), RmLayout::kReflection);
      Vec3 v(self.rgb.at(j, i, 0), self.rgb.at(j, i, 1), self.rgb.at(j, i, 2));
      const Vec3 t = (T * n).normalized();
      if (t.z() < -1e-6) {
        float conf = 0.0f;
        const Vec3 e = other.LookupWithConfidence(t, &conf);
        if (conf >= o.min_confidence) v = v.cwiseMin(e);
      }
      normals.push_back(n);
      values.push_back(v.cwiseMax(Vec3::Zero()));
    }
  }
  RmGrid base = self;
  base.rgb.data.assign(base.rgb.data.size(), 0.0f);
  if (static_cast<int>(normals.size()) < 3 * nb) return base;  // too few texels: no base
  Eigen::MatrixXd A(normals.size(), nb);
  for (size_t k = 0; k < normals.size(); ++k) {
    double b[16];
    BaseBasis(normals[k], order, b);
    for (int q = 0; q < nb; ++q) A(k, q) = b[q];
  }
  Eigen::MatrixXd AtA = A.transpose() * A;
  AtA.diagonal().array() += 1e-6 * (AtA.trace() / nb);
  const Eigen::LDLT<Eigen::MatrixXd> ldlt(AtA);
  Eigen::MatrixXd coef(nb, 3);
  for (int ch = 0; ch < 3; ++ch) {
    Eigen::VectorXd v(normals.size());
    for (size_t k = 0; k < normals.size(); ++k) v(k) = values[k](ch);
    Eigen::VectorXd c = ldlt.solve(A.transpose() * v);
    for (int it = 1; it < o.diffuse_base_iterations; ++it) {
      v = v.cwiseMin(A * c);  // clamp the data to the fit: the fit sinks under the highlights
      c = ldlt.solve(A.transpose() * v);
    }
    coef.col(ch) = c;
  }
  for (int i = 0; i < s; ++i) {
    for (int j = 0; j < s; ++j) {
      if (!self.InDisk(i, j)) continue;
      double b[16];
      BaseBasis(NormalOfDisk(DiskOfPixel(i, j, s), RmLayout::kReflection), order, b);
      for (int ch = 0; ch < 3; ++ch) {
        double d = 0.0;
        for (int q = 0; q < nb; ++q) d += b[q] * coef(q, ch);
        base.rgb.at(j, i, ch) = static_cast<float>(std::max(d, 0.0));
      }
    }
  }
  return base;
}

}  // namespace

void RemoveDiffuseBase(const RmGrid& rm1, const RmGrid& rm2, const Mat3& G21, const RmAlignOptions& o, RmGrid* out1,
                       RmGrid* out2, double* share) {
  if (rm1.empty() || rm2.empty() || rm1.size() != rm2.size()) throw std::invalid_argument("RemoveDiffuseBase: RMs must be non-empty and of one size");
  if (rm1.layout != RmLayout::kReflection || rm2.layout != RmLayout::kReflection) {
    throw std::invalid_argument("RemoveDiffuseBase: RMs must be in the reflection layout");
  }
  if (!(std::abs(G21.determinant()) > 1e-12)) throw std::invalid_argument("RemoveDiffuseBase: singular G21");
  // n1' ~ G21 n2' (positive scale: det G21 > 0 after NormalizeG21; any positive multiple works).
  const Mat3 T21 = G21.determinant() > 0 ? G21 : Mat3(-G21);
  const RmGrid b1 = OneDiffuseBase(rm1, rm2, T21.inverse(), o);
  const RmGrid b2 = OneDiffuseBase(rm2, rm1, T21, o);
  const float a = static_cast<float>(o.diffuse_base);
  *out1 = rm1;
  *out2 = rm2;
  for (size_t k = 0; k < out1->rgb.data.size(); ++k) out1->rgb.data[k] = std::max(rm1.rgb.data[k] - a * b1.rgb.data[k], 0.0f);
  for (size_t k = 0; k < out2->rgb.data.size(); ++k) out2->rgb.data[k] = std::max(rm2.rgb.data[k] - a * b2.rgb.data[k], 0.0f);
  if (share) {
    double e = 0.0, b = 0.0;
    const int s = rm1.size();
    for (int i = 0; i < s; ++i)
      for (int j = 0; j < s; ++j) {
        if (!rm1.InDisk(i, j) || rm1.confidence.at(j, i) < o.min_confidence) continue;
        for (int ch = 0; ch < 3; ++ch) {
          e += std::max(rm1.rgb.at(j, i, ch), 0.0f);
          b += std::min(b1.rgb.at(j, i, ch), std::max(rm1.rgb.at(j, i, ch), 0.0f));
        }
      }
    *share = e > 0.0 ? b / e : 0.0;
  }
}

namespace {
// The maps the scores compare: the inputs, or with options.diffuse_base > 0 (and a base share of
// at least options.diffuse_base_min_share) the inputs less their diffuse bases under G21. c: the
// log scale of the inputs' rm1 (the base removal would otherwise shrink it to the noise floor),
// 0 when the inputs are used as they are.
struct ScoredMaps {
  RmGrid b1, b2;
  const RmGrid* rm1;
  const RmGrid* rm2;
  double c = 0.0;
  double share = -1.0;
  ScoredMaps(const RmGrid& r1, const RmGrid& r2, const Mat3& G21, const RmAlignOptions& o) : rm1(&r1), rm2(&r2) {
    if (!(o.diffuse_base > 0.0)) return;
    if (r1.empty() || r2.empty() || r1.size() != r2.size() || r1.layout != RmLayout::kReflection ||
        r2.layout != RmLayout::kReflection) return;  // SampleTexels reports it
    RemoveDiffuseBase(r1, r2, G21, o, &b1, &b2, &share);
    if (share < o.diffuse_base_min_share) return;  // a mirror-like pair: the maps as they are
    c = RobustScale(r1, o.min_confidence);
    rm1 = &b1;
    rm2 = &b2;
  }
};

}  // namespace

std::optional<Vec3> TransferReflectionNormal(const Vec3& n1_distorted, const Gbr& g1, const Mat3& R21, const Gbr& g2) {
  return Transfer(g1, R21, g2)(n1_distorted);
}

RmAlignResult AlignRmsOverEta(const Step1Model& m, const RmGrid& rm1_in, const RmGrid& rm2_in, const RmAlignOptions& o) {
  RmAlignResult r;
  const ScoredMaps maps(rm1_in, rm2_in, m.G21, o);
  const RmGrid& rm1 = *maps.rm1;
  const RmGrid& rm2 = *maps.rm2;
  const int s = rm1.size();
  double c2 = 1.0;
  const std::vector<Texel> t1 = SampleTexels(rm1, rm2, o, &c2, o.max_texels, maps.c);
  if (t1.empty()) return r;
  double c_rev = 1.0;
  const std::vector<Texel> t2 = o.symmetric ? SampleTexels(rm2, rm1, o, &c_rev, o.max_texels, c2) : std::vector<Texel>{};
  const ReverseTexels rev_data{&t2, &rm1};
  const ReverseTexels* rev = t2.empty() ? nullptr : &rev_data;

  const int nc = static_cast<int>(std::lround(360.0 / o.coarse_step_deg));
  r.sweep.assign(nc, -1.0);
  // Every eta is scored independently (in parallel); the best is then taken in eta order.
  std::vector<EtaScore> coarse(nc);
#pragma omp parallel for schedule(static)
  for (int k = 0; k < nc; ++k) coarse[k] = Score(m, DegToRad(k * o.coarse_step_deg), t1, rm2, c2, o, nullptr, rev);
  int best = -1;
  for (int k = 0; k < nc; ++k) {
    r.sweep[k] = coarse[k].corr;
    r.plausible_etas += coarse[k].plausible ? 1 : 0;
    if (r.sweep[k] > -1.0 && (best < 0 || r.sweep[k] > r.sweep[best])) best = k;
  }
  if (best < 0) return r;
  double best_eta = best * o.coarse_step_deg, best_c = r.sweep[best];
  std::vector<double> fine_etas;
  for (double e = best_eta - o.coarse_step_deg; e <= best_eta + o.coarse_step_deg + 1e-9; e += o.fine_step_deg) fine_etas.push_back(e);
  std::vector<double> fine(fine_etas.size());
#pragma omp parallel for schedule(static)
  for (int k = 0; k < static_cast<int>(fine_etas.size()); ++k) fine[k] = Score(m, DegToRad(fine_etas[k]), t1, rm2, c2, o, nullptr, rev).corr;
  for (size_t k = 0; k < fine_etas.size(); ++k) {
    if (fine[k] > best_c) { best_c = fine[k]; best_eta = fine_etas[k]; }
  }
  for (int k = 0; k < nc; ++k) {
    double d = std::abs(k * o.coarse_step_deg - best_eta);
    d = std::min(d, 360.0 - d);
    if (d > 20.0) r.second_best = std::max(r.second_best, r.sweep[k]);
  }
  best_eta = std::fmod(best_eta + 360.0, 360.0);
  std::vector<std::pair<int, Vec3>> pairs;
  const EtaScore sc = Score(m, DegToRad(best_eta), t1, rm2, c2, o, &pairs, rev);
  r.ok = sc.corr > -1.0;
  r.eta = DegToRad(best_eta);
  r.correlation = sc.corr;
  r.overlap = sc.overlap;
  r.mix_weight = sc.mix_w;
  r.base_share = maps.share;
  SetRows(t1, pairs, s, o, &r);
  return r;
}

RmAlignResult RefineRmAlignment(const Step1Model& step1, const RmAlignResult& sweep, const RmGrid& rm1_in,
                                const RmGrid& rm2_in, const RmRefineInput& in, const RmAlignOptions& o,
                                Step1Model* refined) {
  if (sweep.sweep.empty() || in.rows == nullptr || in.rows->pixel_normal.empty()) return sweep;
  // The bases of step 1's normal transfer (the sweep's), kept through the search.
  const ScoredMaps maps(rm1_in, rm2_in, step1.G21, o);
  const RmGrid& rm1 = *maps.rm1;
  const RmGrid& rm2 = *maps.rm2;
  double c2 = 1.0;
  const std::vector<Texel> t_search = SampleTexels(rm1, rm2, o, &c2, o.refine_texels, maps.c);
  if (t_search.empty()) return sweep;
  double c_rev = 1.0;
  const std::vector<Texel> t2_search =
      o.symmetric ? SampleTexels(rm2, rm1, o, &c_rev, o.refine_texels, c2) : std::vector<Texel>{};
  const ReverseTexels rev_search{&t2_search, &rm1};
  const ReverseTexels* rev = t2_search.empty() ? nullptr : &rev_search;
  // An even subsample of the pixel + 3D rows for the search.
  Correspondences rows;
  const size_t rstride = std::max<size_t>(1, in.rows->pixel_normal.size() / std::max(1, o.refine_rows));
  for (size_t k = 0; k < in.rows->pixel_normal.size(); k += rstride) rows.pixel_normal.push_back(in.rows->pixel_normal[k]);
  using V9 = Eigen::Matrix<double, 9, 1>;
  auto unpack = [](const V9& x, Mat3* R, Gbr* g1, Gbr* g2) {
    *R = EulerZXZToRotation<double>(x(0), x(1), x(2));
    *g1 = Gbr{x(3), x(4), std::exp(x(5))};
    *g2 = Gbr{x(6), x(7), std::exp(x(8))};
  };
  RmAlignOptions search_options = o;
  search_options.sreg_exponent = o.refine_sreg_exponent;
  search_options.family_measure = o.refine_family_measure;
  auto silhouette_term = [&](const V9& x) {
    if (!(o.silhouette_weight > 0.0) || in.widths1.empty() || in.widths2.empty()) return 0.0;
    const double z = WidthMismatch(in.widths1, in.widths2, x(0), x(2)) / o.silhouette_sigma;
    return -0.5 * o.silhouette_weight * z * z;
  };
  auto objective = [&](const V9& x) {
    Mat3 R;
    Gbr g1, g2;
    unpack(x, &R, &g1, &g2);
    if (!o.gbr_bounds.Contains(g1) || !o.gbr_bounds.Contains(g2)) return -10.0;
    const double rm = ScoreBoth(g1, R, g2, t_search, rm2, c2, search_options, nullptr, rev).corr;
    if (rm <= -1.0) return -5.0;
    Step1Model m;
    if (!ModelOfTransfer(R, g1, g2, rows, &m)) return -5.0;
    double prior = 0.0;
    if (o.canonical_prior_weight > 0.0 && in.prior_g1 && in.prior_g2) {
      auto dev = [&](const Gbr& g, const Gbr& c) {
        const double a = (g.mu - c.mu) / o.canonical_prior_sigma_mu_nu, b = (g.nu - c.nu) / o.canonical_prior_sigma_mu_nu;
        const double l = std::log(g.lambda / c.lambda) / o.canonical_prior_sigma_log_lambda;
        return a * a + b * b + l * l;
      };
      prior = -0.5 * o.canonical_prior_weight * (dev(g1, *in.prior_g1) + dev(g2, *in.prior_g2));
      if (o.refine_family_measure > 0.0) prior += o.refine_family_measure * o.canonical_prior_weight * std::log(SinSqTilt(R));
    }
    return rm + prior + silhouette_term(x) + o.refine_pixel_weight * ScoreStep1(rows, m, in.t_pixel_px, in.t_normal_rad, nullptr, in.t_depth_px);
  };
  // Starts: the best local maxima of the coarse sweep, at least 10 deg apart.
  const int nc = static_cast<int>(sweep.sweep.size());
  const double step_deg = 360.0 / nc;
  std::vector<int> order;
  for (int k = 0; k < nc; ++k) {
    const double v = sweep.sweep[k];
    if (v <= -1.0) continue;
    if (v >= sweep.sweep[(k + nc - 1) % nc] && v >= sweep.sweep[(k + 1) % nc]) order.push_back(k);
  }
  std::sort(order.begin(), order.end(), [&](int a, int b) { return sweep.sweep[a] > sweep.sweep[b]; });
  std::vector<double> start_etas;
  if (sweep.ok) start_etas.push_back(RadToDeg(sweep.eta));
  for (int k : order) {
    if (static_cast<int>(start_etas.size()) >= o.refine_starts) break;
    bool far = true;
    for (double e : start_etas) {
      double d = std::abs(k * step_deg - e);
      d = std::min(d, 360.0 - d);
      far = far && d >= 10.0;
    }
    if (far) start_etas.push_back(k * step_deg);
  }
  V9 best_x;
  double best_f = -1e9;
  V9 step;
  step << DegToRad(8.0), DegToRad(8.0), DegToRad(8.0), 0.2, 0.2, 0.2, 0.2, 0.2, 0.2;
  std::vector<V9> starts;
  for (double eta_deg : start_etas) {
    const auto d = DecomposeG21(step1.G21, step1.angles.phi, DegToRad(eta_deg), step1.angles.theta);
    if (!d) continue;
    const EulerZXZ e = RotationToEulerZXZ(d->R21, std::sin(DegToRad(eta_deg)) < 0.0);
    V9 x0;
    x0 << e.phi, e.eta, e.theta, d->g1.mu, d->g1.nu, std::log(d->g1.lambda), d->g2.mu, d->g2.nu, std::log(d->g2.lambda);
    starts.push_back(x0);
  }
  // Undistorted starts at step 1's (phi, theta): where no eta decomposes step 1's G21 into
  // plausible GBRs the sweep has nothing to offer.
  for (double eta_deg : o.refine_identity_etas_deg) {
    V9 x0;
    x0 << step1.angles.phi, DegToRad(eta_deg), step1.angles.theta, 0, 0, 0, 0, 0, 0;
    starts.push_back(x0);
  }
  // Given starts (e.g. rotations from the RMs alone, RmRotationCandidates).
  for (const RmTransfer& t : in.extra_starts) {
    const EulerZXZ e = RotationToEulerZXZ(t.R21, false);
    V9 x0;
    x0 << e.phi, e.eta, e.theta, t.g1.mu, t.g1.nu, std::log(t.g1.lambda), t.g2.mu, t.g2.nu, std::log(t.g2.lambda);
    starts.push_back(x0);
  }
  // Each start is independent (and deterministic): in parallel, the best taken in start order.
  std::vector<V9> xs(starts.size());
  std::vector<double> fs(starts.size(), -1e9);
  std::vector<int> go_on;  // the starts that get the full budget
  if (o.refine_screen_evals > 0 && static_cast<int>(starts.size()) > o.refine_keep) {
    // Screening: a short search from every start; the refine_keep best (ties in start order) go on
    // from where it ended.
#pragma omp parallel for schedule(dynamic)
    for (int k = 0; k < static_cast<int>(starts.size()); ++k) {
      xs[k] = NelderMeadMax<9>(objective, starts[k], step, o.refine_screen_evals, &fs[k]);
    }
    std::vector<int> order(starts.size());
    for (size_t k = 0; k < order.size(); ++k) order[k] = static_cast<int>(k);
    std::stable_sort(order.begin(), order.end(), [&](int a, int b) { return fs[a] > fs[b]; });
    go_on.assign(order.begin(), order.begin() + std::max(0, o.refine_keep));
    for (int k : go_on) starts[k] = xs[k];
  } else {
    for (size_t k = 0; k < starts.size(); ++k) go_on.push_back(static_cast<int>(k));
  }
#pragma omp parallel for schedule(dynamic)
  for (int q = 0; q < static_cast<int>(go_on.size()); ++q) {
    const int k = go_on[q];
    double f = 0.0;
    V9 x = NelderMeadMax<9>(objective, starts[k], step, o.refine_max_evals, &f);
    // Restarts from the optimum with a fresh simplex (Nelder-Mead stalls on flat stretches).
    for (int rs = 0; rs < o.refine_restarts; ++rs) {
      double f2 = 0.0;
      const V9 x2 = NelderMeadMax<9>(objective, x, step, o.refine_max_evals / 2, &f2);
      const bool better = f2 > f + 1e-4;
      if (f2 > f) { x = x2; f = f2; }
      if (!better) break;
    }
    // A continued start keeps its screening optimum when the search from it found nothing better.
    if (f >= fs[k] || o.refine_screen_evals <= 0) {
      xs[k] = x;
      fs[k] = f;
    }
  }
  for (size_t k = 0; k < starts.size(); ++k) {
    if (fs[k] > best_f) { best_f = fs[k]; best_x = xs[k]; }
  }
  if (best_f <= -1.0) return sweep;
  Mat3 R;
  Gbr g1, g2;
  unpack(best_x, &R, &g1, &g2);
  Step1Model m;
  if (!ModelOfTransfer(R, g1, g2, *in.rows, &m)) return sweep;
  // Rows and score at the refined transfer with the full texel set (as the sweep reports).
  const std::vector<Texel> t1 = SampleTexels(rm1, rm2, o, &c2, o.max_texels, maps.c);
  std::vector<std::pair<int, Vec3>> pairs;
  const EtaScore sc = ScoreTransfer(g1, R, g2, t1, rm2, c2, o, &pairs);
  if (sc.corr <= -1.0) return sweep;
  RmAlignResult r = sweep;
  r.ok = true;
  r.refined = true;
  r.objective = best_f - silhouette_term(best_x);  // comparable between runs with and without the term
  r.R21 = R;
  r.g1 = g1;
  r.g2 = g2;
  r.eta = RotationToEulerZXZ(R, std::sin(best_x(1)) < 0.0).eta;
  r.correlation = sc.corr;
  r.overlap = sc.overlap;
  r.mix_weight = sc.mix_w;
  r.base_share = maps.share;
  SetRows(t1, pairs, rm1.size(), o, &r);
  *refined = m;
  return r;
}

double RmAlignmentScore(const RmGrid& rm1_in, const RmGrid& rm2_in, const Gbr& g1, const Mat3& R21, const Gbr& g2,
                        const RmAlignOptions& o) {
  const ScoredMaps maps(rm1_in, rm2_in, CombinedTransform(R21, g1, g2), o);
  const RmGrid& rm1 = *maps.rm1;
  const RmGrid& rm2 = *maps.rm2;
  double c2 = 1.0;
  const std::vector<Texel> t1 = SampleTexels(rm1, rm2, o, &c2, o.max_texels, maps.c);
  if (t1.empty()) return -1.0;
  return ScoreTransfer(g1, R21, g2, t1, rm2, c2, o, nullptr).corr;
}

std::string RmRotationSearchOptions::Check() const {
  if (!(step_deg > 0.0 && step_deg <= 90.0) || !(eta_step_deg > 0.0 && eta_step_deg <= 90.0))
    return "grid steps must be in (0, 90] deg";
  if (!(max_eta_deg >= 0.0 && max_eta_deg <= 180.0)) return "max_eta_deg must be in [0, 180]";
  if (grid_texels < 10 || keep < 1 || refine_evals < 0) return "grid_texels >= 10, keep >= 1, refine_evals >= 0";
  if (widths1.empty() != widths2.empty()) return "silhouette widths of both views or of neither";
  if (!(max_angle_deg > 0.0 && max_angle_deg <= 180.0)) return "max_angle_deg must be in (0, 180]";
  if (!(curve_phi_step_deg > 0.0 && curve_phi_step_deg <= 90.0)) return "curve_phi_step_deg must be in (0, 90]";
  if (!(silhouette_weight >= 0.0) || !(silhouette_sigma > 0.0)) return "silhouette_weight >= 0, silhouette_sigma > 0";
  return "";
}

void RmRotationSearchOptions::SetWidths(const Image& mask1, const Image& mask2) {
  widths1 = MaskWidths(mask1);
  widths2 = MaskWidths(mask2);
}

std::vector<double> WidthCurveThetas(const std::vector<double>& widths1, const std::vector<double>& widths2, double phi) {
  std::vector<double> out;
  if (widths1.empty() || widths2.empty()) return out;
  const double w1 = WidthAt(widths1, phi);
  constexpr int kSamples = 1440;  // 0.25 deg
  const double step = 2.0 * kPi / kSamples;
  double f0 = WidthAt(widths2, 0.0) - w1;
  for (int i = 0; i < kSamples; ++i) {
    const double f1 = WidthAt(widths2, step * (i + 1)) - w1;
    if (f0 == 0.0) {
      out.push_back(step * i);
    } else if ((f0 < 0.0) != (f1 < 0.0) && f1 != 0.0) {
      out.push_back(step * (i + f0 / (f0 - f1)));
    }
    f0 = f1;
  }
  return out;
}

namespace {
// The rotation grid of SearchRmRotation, scored with fixed GBRs on search.grid_texels RM1 texels:
// (score, phi, eta, theta) in grid order. Empty when there are too few confident texels.
std::vector<std::array<double, 4>> ScoreRotationGrid(const RmGrid& rm1, const RmGrid& rm2, const Gbr& g1, const Gbr& g2,
                                                     const RmAlignOptions& o, const RmRotationSearchOptions& search) {
  double c2 = 1.0;
  const std::vector<Texel> tg = SampleTexels(rm1, rm2, o, &c2, search.grid_texels);
  if (tg.empty()) return {};
  const int ne = static_cast<int>(std::floor(search.max_eta_deg / search.eta_step_deg + 1e-9)) + 1;
  // The (phi, thetas) rows: every theta of the grid, or those on the silhouettes' width curve.
  std::vector<double> phis;
  std::vector<std::vector<double>> thetas;
  const bool curve = search.UsesWidths();
  if (!curve) {
    const int np = static_cast<int>(std::ceil(360.0 / search.step_deg - 1e-9));
    std::vector<double> all(np);
    for (int b = 0; b < np; ++b) all[b] = DegToRad(search.step_deg * b);
    for (int a = 0; a < np; ++a) {
      phis.push_back(DegToRad(search.step_deg * a));
      thetas.push_back(all);
    }
  } else {
    const int nc = static_cast<int>(std::ceil(360.0 / search.curve_phi_step_deg - 1e-9));
    for (int a = 0; a < nc; ++a) {
      const double phi = DegToRad(search.curve_phi_step_deg * a);
      phis.push_back(phi);
      thetas.push_back(WidthCurveThetas(search.widths1, search.widths2, phi));
    }
  }
  std::vector<size_t> offset(phis.size() + 1, 0);
  for (size_t a = 0; a < phis.size(); ++a) offset[a + 1] = offset[a] + ne * thetas[a].size();
  std::vector<std::array<double, 4>> grid(offset.back());
  // One phi row per task; the results are taken in grid order (phi, eta, theta).
#pragma omp parallel for schedule(dynamic)
  for (int a = 0; a < static_cast<int>(phis.size()); ++a)
    for (int e = 0; e < ne; ++e)
      for (size_t b = 0; b < thetas[a].size(); ++b) {
        const double phi = phis[a], eta = DegToRad(search.eta_step_deg * e), theta = thetas[a][b];
        const double sc = ScoreTransfer(g1, EulerZXZToRotation<double>(phi, eta, theta), g2, tg, rm2, c2, o, nullptr).corr;
        grid[offset[a] + e * thetas[a].size() + b] = {sc, phi, eta, theta};
      }
  return grid;
}
}  // namespace

std::vector<RmTransfer> RmRotationCandidates(const RmGrid& rm1, const RmGrid& rm2, const Gbr& g1, const Gbr& g2,
                                             int count, double min_separation_deg, const RmAlignOptions& options,
                                             const RmRotationSearchOptions& search) {
  const std::string bad = search.Check();
  if (!bad.empty()) throw std::invalid_argument("RM rotation candidates: " + bad);
  if (count < 0 || !(min_separation_deg >= 0.0)) throw std::invalid_argument("RM rotation candidates: count and separation must be >= 0");
  RmAlignOptions o = options;
  o.diffuse_base = 0.0;  // the base is fitted under step 1's G21; the candidates are to be independent of it
  const std::vector<std::array<double, 4>> grid = ScoreRotationGrid(rm1, rm2, g1, g2, o, search);
  std::vector<size_t> order;
  for (size_t i = 0; i < grid.size(); ++i)
    if (grid[i][0] > -1.0) order.push_back(i);
  std::stable_sort(order.begin(), order.end(), [&](size_t x, size_t y) { return grid[x][0] > grid[y][0]; });
  std::vector<RmTransfer> out;
  for (size_t i : order) {
    if (static_cast<int>(out.size()) >= count) break;
    const Mat3 R = EulerZXZToRotation<double>(grid[i][1], grid[i][2], grid[i][3]);
    bool far = true;
    for (const RmTransfer& t : out) far = far && RotationErrorDeg(t.R21, R) >= min_separation_deg;
    if (far) out.push_back(RmTransfer{R, g1, g2, grid[i][0]});
  }
  return out;
}

RmRotationSearchResult SearchRmRotation(const RmGrid& rm1, const RmGrid& rm2, const RmAlignOptions& options,
                                        const RmRotationSearchOptions& search) {
  RmRotationSearchResult res;
  const std::string bad = search.Check();
  if (!bad.empty()) throw std::invalid_argument("RM rotation search: " + bad);
  RmAlignOptions o = options;
  o.diffuse_base = 0.0;  // the base is fitted under step 1's G21, which there is none of
  const Gbr I;
  double c2 = 1.0;
  const std::vector<Texel> tf = SampleTexels(rm1, rm2, o, &c2, o.max_texels);
  std::vector<std::array<double, 4>> grid = tf.empty() ? std::vector<std::array<double, 4>>{}
                                                             : ScoreRotationGrid(rm1, rm2, I, I, o, search);
  if (grid.empty()) {
    res.message = "too few confident RM texels";
    return res;
  }
  auto rot = [](double phi, double eta, double theta) { return EulerZXZToRotation<double>(phi, eta, theta); };
  res.evaluations = static_cast<int>(grid.size());
  if (search.max_angle_deg < 180.0)  // the prior: grid rotations beyond it are not candidates
    for (std::array<double, 4>& g : grid)
      if (RotationErrorDeg(rot(g[1], g[2], g[3]), Mat3::Identity()) > search.max_angle_deg) g[0] = -2.0;
  std::vector<size_t> order(grid.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  const size_t k = std::min<size_t>(search.keep, order.size());
  std::partial_sort(order.begin(), order.begin() + k, order.end(),
                    [&](size_t x, size_t y) { return grid[x][0] > grid[y][0] || (grid[x][0] == grid[y][0] && x < y); });
  using V3 = Eigen::Matrix<double, 3, 1>;
  const bool curve = search.UsesWidths();
  auto mismatch = [&](const V3& x) { return WidthMismatch(search.widths1, search.widths2, x(0), x(2)); };
  const bool bounded = search.max_angle_deg < 180.0;
  auto objective = [&](const V3& x) {
    const Mat3 R = rot(x(0), x(1), x(2));
    if (bounded && RotationErrorDeg(R, Mat3::Identity()) > search.max_angle_deg) return -1.0;
    const double sc = ScoreTransfer(I, R, I, tf, rm2, c2, o, nullptr).corr;
    if (!curve || sc <= -1.0) return sc;
    const double m = mismatch(x) / search.silhouette_sigma;
    return std::max(sc - search.silhouette_weight * 0.5 * m * m, -1.0 + 1e-9);  // above -1: still a valid score
  };
  std::vector<V3> xs(k);
  std::vector<double> fs(k, -2.0);
#pragma omp parallel for schedule(dynamic)
  for (int q = 0; q < static_cast<int>(k); ++q) {
    const std::array<double, 4>& g = grid[order[q]];
    const V3 x0(g[1], g[2], g[3]);
    const V3 step = V3(DegToRad(search.step_deg), DegToRad(search.eta_step_deg), DegToRad(search.step_deg)) * 0.5;
    if (search.refine_evals > 0) {
      xs[q] = NelderMeadMax<3>(objective, x0, step, search.refine_evals, &fs[q]);
    } else {
      xs[q] = x0;
      fs[q] = objective(x0);
    }
  }
  int best = -1;
  for (int q = 0; q < static_cast<int>(k); ++q)
    if (fs[q] > -1.0 && (best < 0 || fs[q] > fs[best])) best = q;
  res.evaluations += static_cast<int>(k) * std::max(1, search.refine_evals);
  if (best < 0) {
    res.message = "no rotation gave the two RMs enough shared texels";
    return res;
  }
  res.ok = true;
  res.R21 = rot(xs[best](0), xs[best](1), xs[best](2));
  res.score = ScoreTransfer(I, res.R21, I, tf, rm2, c2, o, nullptr).corr;
  if (curve) res.silhouette_mismatch = mismatch(xs[best]);
  return res;
}

}  // namespace reflpose
