// Step-1 building blocks: the orthographic pixel constraint (paper eq. 1), the (phi,
// theta) seed from pixel pairs, and the linear (DLT) estimate of the combined transform
// G21 from n1' x (G21 n2') = 0 (supplement C).
#pragma once

#include <optional>
#include <vector>

#include "reflpose/core/types.h"

namespace reflpose {

// Pixel residual u1 cos(phi) + v1 sin(phi) - (u2 cos(theta) + v2 sin(theta)) - offset.
// The offset absorbs the translation, so pixel pairs need no centring. [px]
// PixelLine forms the four sines and cosines once, for loops over many rows (the same values).
struct PixelLine {
  double cp, sp, ct, st;
  PixelLine(double phi, double theta)
      : cp(std::cos(phi)), sp(std::sin(phi)), ct(std::cos(theta)), st(std::sin(theta)) {}
  double Residual(const Vec2& uv1, const Vec2& uv2, double offset) const {
    return uv1.x() * cp + uv1.y() * sp - uv2.x() * ct - uv2.y() * st - offset;
  }
};
inline double PixelResidual(const Vec2& uv1, const Vec2& uv2, double phi, double theta,
                            double offset) {
  return PixelLine(phi, theta).Residual(uv1, uv2, offset);
}

struct PhiTheta {
  double phi = 0.0;    // [rad]
  double theta = 0.0;  // [rad]
};

// Closed-form (phi, theta) from >= 4 pixel pairs: null vector x ~ (cos phi, sin phi,
// cos theta, sin theta) of the centred N x 4 matrix [u1, v1, -u2, -v2]. The copy shifted
// by pi fits equally. Returns nullopt when the pairs are degenerate (rank < 3).
std::optional<PhiTheta> SeedPhiThetaFromPixels(const std::vector<Vec2>& uv1,
                                               const std::vector<Vec2>& uv2);

// Linear estimate of G21 (up to scale) from >= 4 normal pairs, n1' ~ G21 n2'. If
// phi_theta is given, G21 is further constrained to map (cos theta, sin theta, 0) onto the
// line of (cos phi, sin phi, 0), which is what the pixel constraint implies (2 linear
// equations). Returns nullopt when the system is degenerate.
std::optional<Mat3> EstimateG21Linear(const std::vector<Vec3>& n1, const std::vector<Vec3>& n2,
                                      const std::optional<PhiTheta>& phi_theta = std::nullopt);

// Normalises a combined transform and reads (phi, theta) off it.
// Scale: for G21 = G1^-T R21 G2^T, R21 maps w = (cos theta, sin theta, 0) to exactly
// (cos phi, sin phi, 0) and the third row of G1^-T is (0, 0, 1/lambda1), so
// G21 w = (cos phi, sin phi, 0) with unit length. Hence: fix the sign by det > 0 (det G21 =
// lambda2 / lambda1 > 0), take theta from the third row (perpendicular to w, assuming
// sin(eta) > 0), and divide by |G21 w|. This is the scale the decomposition (supplement B)
// needs; it does not depend on eta. Returns false if G21 is singular or its third row has
// no x-y part.
bool NormalizeG21(Mat3* G21, PhiTheta* phi_theta);

}  // namespace reflpose
