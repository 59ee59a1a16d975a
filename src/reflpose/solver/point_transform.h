// The combined transform from 3D point correspondences on GBR-distorted depth maps.
// Orthographic views in pixel units, P = (u, v, d): P1 = R21 P2 + t (CONVENTIONS.md), and a
// GBR distorts depth as P' = G P, so P1' = A P2' + t' with A = G1 R21 G2^-1 = G21^-T.
// Depth from integrating each view's distorted normal map (shape/integrate.h) therefore gives a
// linear, global estimate of G21 (up to the eta ambiguity of step 1, like the normals).
#pragma once

#include <cstdint>
#include <vector>

#include "reflpose/core/types.h"


namespace reflpose {

struct PointTransformResult {
  bool ok = false;
  Mat3 A = Mat3::Identity();    // P1' = A P2' + t
  Vec3 t = Vec3::Zero();
  std::vector<char> inliers;    // per row
  int num_inliers = 0;
  double rms = 0.0;             // of the inliers' residuals [px]
};

struct PointTransformOptions {
  int iterations = 500;         // RANSAC samples of 4 rows (0: no RANSAC, IRLS from all rows)
  double threshold_px = 3.0;    // inlier distance |P1 - (A P2 + t)| [px]
  double huber_px = 1.0;        // IRLS Huber scale of the refit [px]
  int irls_rounds = 10;
  std::uint64_t seed = 1;
};

// A = G21^-T (G21 at the scale of NormalizeG21, which is the true scale for the true G21).
inline Mat3 PointTransformOfG21(const Mat3& G21) { return G21.inverse().transpose(); }

// The 3D points of a row: (u1, v1, d1) and (u2, v2, d2) [px].
inline Vec3 Point1(const PixelNormalCorr& c) { return Vec3(c.uv1.x(), c.uv1.y(), c.d1); }
inline Vec3 Point2(const PixelNormalCorr& c) { return Vec3(c.uv2.x(), c.uv2.y(), c.d2); }

// The residuals P1 - A P2 of the rows with depth, in row order, into *res (cleared first).
void PointResiduals(const std::vector<PixelNormalCorr>& rows, const Mat3& A, std::vector<Vec3>* res);
// Per-axis median of residuals (the robust offset t of a model); scratch is reused storage.
// False with fewer than 4 residuals.
bool MedianOffset(const std::vector<Vec3>& res, Vec3* t, std::vector<double>* scratch);
// Both: the median offset of P1 - A P2 over the rows with depth.
bool MedianPointOffset(const std::vector<PixelNormalCorr>& rows, const Mat3& A, Vec3* t);

// Weighted linear least squares of P1 = A P2 + t (12 unknowns); false when degenerate.
bool FitPointTransform(const std::vector<Vec3>& P1, const std::vector<Vec3>& P2, const std::vector<double>& w, Mat3* A,
                       Vec3* t);

// RANSAC (4-row samples) then a Huber IRLS refit on the inliers.
PointTransformResult RobustPointTransform(const std::vector<Vec3>& P1, const std::vector<Vec3>& P2,
                                          const PointTransformOptions& options = {});

}  // namespace reflpose
