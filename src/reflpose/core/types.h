// Plain value types shared by every module (docs/CONVENTIONS.md).
#pragma once

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <cmath>
#include <limits>
#include <vector>

namespace reflpose {

using Vec2 = Eigen::Vector2d;
using Vec3 = Eigen::Vector3d;
using Mat3 = Eigen::Matrix3d;
// Row-major float matrix: one descriptor (or position) per row.
using FeatureMatrix = Eigen::Matrix<float, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// One pixel correspondence with its 3D (normal) correspondence: the same surface point
// seen in both views. Pixels in the orthographic image frame (u right, v down, origin at
// the top-left corner); normals in each camera's OpenCV frame, possibly GBR-distorted.
struct PixelNormalCorr {
  Vec2 uv1 = Vec2::Zero();  // pixel in view 1 [px]
  Vec2 uv2 = Vec2::Zero();  // pixel in view 2 [px]
  Vec3 n1 = Vec3::Zero();   // (distorted) unit normal in camera-1 frame
  Vec3 n2 = Vec3::Zero();   // (distorted) unit normal in camera-2 frame
  // Optional depths at uv1, uv2 [px, +z away from the camera] of each view's (distorted) normal
  // map integrated on its own (shape/integrate.h), up to one constant per view; NaN = unknown.
  // Step 1 uses them through P1' = G21^-T P2' + t (solver/point_transform.h).
  double d1 = std::numeric_limits<double>::quiet_NaN();
  double d2 = std::numeric_limits<double>::quiet_NaN();
  bool HasDepth() const { return std::isfinite(d1) && std::isfinite(d2); }
};

// One reflection correspondence: normals (one per view) whose mirror reflections of the
// view ray point to the same world direction (before GBR distortion).
struct ReflectionCorr {
  Vec3 n1 = Vec3::Zero();  // (distorted) unit normal in camera-1 frame
  Vec3 n2 = Vec3::Zero();  // (distorted) unit normal in camera-2 frame
};

// The input of the two-step solver. Weights are optional (empty = all 1).
struct Correspondences {
  std::vector<PixelNormalCorr> pixel_normal;  // pixel + 3D correspondences
  std::vector<ReflectionCorr> reflection;     // reflection correspondences
  std::vector<double> pixel_normal_weight;    // per pixel_normal row, >= 0 (e.g. 1/sqrt(density))
  std::vector<double> reflection_weight;      // per reflection row, >= 0 (e.g. solid angle)
};

// Generalised bas-relief parameters: G = [[1,0,0],[0,1,0],[mu,nu,lambda]], lambda > 0.
struct Gbr {
  double mu = 0.0;      // depth slope along u
  double nu = 0.0;      // depth slope along v
  double lambda = 1.0;  // depth scale, > 0
};

// z-x-z Euler angles of R21 = Rz(phi) Rx(eta) Rz(-theta), radians.
struct EulerZXZ {
  double phi = 0.0;    // [rad]
  double eta = 0.0;    // [rad]
  double theta = 0.0;  // [rad]
};

}  // namespace reflpose
