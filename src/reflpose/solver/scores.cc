#include "reflpose/solver/scores.h"

#include <cmath>

#include "reflpose/core/gbr.h"
#include "reflpose/core/reflection.h"
#include "reflpose/solver/cost_functions.h"
#include "reflpose/solver/point_transform.h"

namespace reflpose {
namespace {

double WeightAt(const std::vector<double>& w, size_t i) { return w.empty() ? 1.0 : w[i]; }

double AngleToUnit(const Vec3& unit, const Vec3& v) {
  // unit is (close to) unit length; v arbitrary non-zero.
  return std::atan2(unit.cross(v).norm(), unit.dot(v));
}

}  // namespace

PixelNormalError EvaluatePixelNormal(const PixelNormalCorr& c, const Step1Model& m,
                                     const Mat3& G12) {
  return EvaluatePixelNormal(c, m, G12, PixelLine(m.angles.phi, m.angles.theta));
}

PixelNormalError EvaluatePixelNormal(const PixelNormalCorr& c, const Step1Model& m, const Mat3& G12,
                                     const PixelLine& line) {
  PixelNormalError e;
  e.pixel_px = std::abs(line.Residual(c.uv1, c.uv2, m.offset));
  const Vec3 a = m.G21 * c.n2;
  const Vec3 b = G12 * c.n1;
  e.facing = a.z() < 0.0 && b.z() < 0.0;
  e.q12_rad = AngleToUnit(c.n1, a);
  e.q21_rad = AngleToUnit(c.n2, b);
  return e;
}

double ScoreStep1(const Correspondences& corrs, const Step1Model& m, double t_pixel_px,
                  double t_normal_rad, std::vector<char>* inliers, double t_depth_px) {
  const size_t n = corrs.pixel_normal.size();
  if (inliers) inliers->assign(n, 0);
  const Mat3 G12 = m.G21.inverse();
  const PixelLine line(m.angles.phi, m.angles.theta);
  const double ip = 1.0 / (t_pixel_px * t_pixel_px), in = 1.0 / (t_normal_rad * t_normal_rad);
  // Depth: the rows' residuals P1 - A P2 once (reused buffers: this runs per RANSAC hypothesis
  // and per objective evaluation of the alignment's refinement), their per-axis median t.
  thread_local std::vector<Vec3> dres;
  thread_local std::vector<double> daxis;
  dres.clear();  // stays empty without depth (indexed below only when depth)
  Vec3 t = Vec3::Zero();
  bool depth = false;
  if (t_depth_px > 0.0) {
    const Mat3 A = PointTransformOfG21(m.G21);
    if (A.allFinite()) {
      PointResiduals(corrs.pixel_normal, A, &dres);
      depth = MedianOffset(dres, &t, &daxis);
    }
  }
  const double id = depth ? 1.0 / (t_depth_px * t_depth_px) : 0.0;
  size_t di = 0;  // index into dres of the next row with depth
  double score = 0.0, wsum = 0.0;
  for (size_t i = 0; i < n; ++i) {
    const double w = WeightAt(corrs.pixel_normal_weight, i);
    wsum += w;
    const PixelNormalCorr& c = corrs.pixel_normal[i];
    const double dd = depth && c.HasDepth() ? (dres[di++] - t).squaredNorm() * id : 0.0;
    const PixelNormalError e = EvaluatePixelNormal(c, m, G12, line);
    if (!e.facing) continue;
    score += w * std::exp(-e.pixel_px * e.pixel_px * ip -
                          (e.q12_rad * e.q12_rad + e.q21_rad * e.q21_rad) * in - dd);
    if (inliers && e.pixel_px < t_pixel_px && e.q12_rad < t_normal_rad &&
        e.q21_rad < t_normal_rad) {
      (*inliers)[i] = 1;
    }
  }
  return wsum > 0.0 ? score / wsum : 0.0;
}

ReflectionModel::ReflectionModel(const Mat3& R, const Gbr& g1, const Gbr& g2)
    : R21(R),
      R12(R.transpose()),
      G1T(GbrMatrix(g1).transpose()),
      G2T(GbrMatrix(g2).transpose()),
      G1iT(GbrInverseTranspose(g1)),
      G2iT(GbrInverseTranspose(g2)) {}

ReflectionError EvaluateReflection(const ReflectionCorr& c, const ReflectionModel& m) {
  ReflectionError e{kPi, kPi};
  const Vec3 l1 = m.R21 * Reflect<double>(m.G2T * c.n2);
  const Vec3 l2 = m.R12 * Reflect<double>(m.G1T * c.n1);
  // refl^-1 is singular at l = -omega_o (the world straight behind the object).
  if ((l1 + OmegaO()).norm() > 1e-9) {
    e.r12_rad = AngleToUnit(c.n1, m.G1iT * ReflectInverse<double>(l1));
  }
  if ((l2 + OmegaO()).norm() > 1e-9) {
    e.r21_rad = AngleToUnit(c.n2, m.G2iT * ReflectInverse<double>(l2));
  }
  return e;
}

double GbrRegularizer(const Gbr& g1, const Gbr& g2) {
  const double d = (GbrMatrix(g1) - Mat3::Identity()).squaredNorm() +
                   (GbrMatrix(g2) - Mat3::Identity()).squaredNorm();
  return std::exp(-d);
}

double ScoreReflections(const Correspondences& corrs, const Mat3& R21, const Gbr& g1,
                        const Gbr& g2, double t_reflection_rad, std::vector<char>* inliers) {
  const size_t n = corrs.reflection.size();
  if (inliers) inliers->assign(n, 0);
  const double it = 1.0 / (t_reflection_rad * t_reflection_rad);
  const ReflectionModel model(R21, g1, g2);
  double score = 0.0, wsum = 0.0;
  for (size_t i = 0; i < n; ++i) {
    const double w = WeightAt(corrs.reflection_weight, i);
    wsum += w;
    const ReflectionError e = EvaluateReflection(corrs.reflection[i], model);
    score += w * std::exp(-(e.r12_rad * e.r12_rad + e.r21_rad * e.r21_rad) * it);
    if (inliers && e.r12_rad < t_reflection_rad && e.r21_rad < t_reflection_rad) {
      (*inliers)[i] = 1;
    }
  }
  return wsum > 0.0 ? score / wsum : 0.0;
}

}  // namespace reflpose
