// Seeded synthetic correspondence sets with ground truth, for tests, the solver study
// (`reflpose bench solver`) and `reflpose synth`. Surfaces are random smooth star-shaped
// blobs (a sphere with Gaussian bumps, stretched by a random diagonal scale), seen by two
// orthographic cameras; camera 1 is the world frame.
#pragma once

#include <cstdint>
#include <string>
#include <vector>

#include "reflpose/core/types.h"

namespace reflpose {

struct SyntheticOptions {
  int num_pixel_normal = 1000;        // pixel + 3D correspondences
  int num_reflection = 300;           // reflection correspondences
  double eta_min_deg = 15.0;          // R21 = Rz(phi) Rx(eta) Rz(-theta), eta ~ U[min, max] [deg]
  double eta_max_deg = 60.0;          // [deg]
  double gbr_sigma = 0.5;             // mu, nu ~ gbr_sigma N(0, 1)
  double log_lambda_sigma = 0.5;      // lambda = exp(log_lambda_sigma N(0, 1))
  double pixel_noise_px = 0.0;        // Gaussian, per coordinate [px]
  double normal_noise_deg = 0.0;      // Gaussian tangent perturbation, per axis [deg]
  double reflection_noise_deg = 0.0;  // same for reflection normals [deg]
  double pixel_outlier_ratio = 0.0;   // share of pixel + 3D rows with a wrong view-2 side
  double reflection_outlier_ratio = 0.0;  // share of reflection rows with a random n2
  double pixels_per_unit = 100.0;     // orthographic scale s [px per world unit]
  double image_size_px = 256.0;       // principal point at its centre [px]
  int num_bumps = 8;                  // Gaussian bumps on the unit sphere
  double bump_amplitude = 0.12;       // max |radial bump height| [world units]
  double min_facing = 0.05;           // normals need n_z < -min_facing in both views
  bool with_depth = false;            // rows carry the distorted depths d1, d2 (PixelNormalCorr)
  double depth_noise_px = 0.0;        // Gaussian noise on those depths [px]
  std::string Check() const;          // empty when valid
};

struct SyntheticSet {
  Correspondences corrs;               // distorted, noisy, with outliers
  Mat3 R21 = Mat3::Identity();         // ground truth cam1_from_cam2
  EulerZXZ euler;                      // its angles [rad], eta > 0
  Gbr g1, g2;                          // ground-truth GBR distortions
  Vec3 t21 = Vec3::Zero();             // x1 = R21 x2 + t21 [world units]
  std::vector<char> pixel_outlier;     // per pixel_normal row
  std::vector<char> reflection_outlier;  // per reflection row
  double principal_u = 0.0, principal_v = 0.0;  // [px]
  double pixels_per_unit = 1.0;        // [px per world unit]
};

SyntheticSet GenerateSynthetic(const SyntheticOptions& opt, uint64_t seed);

// The issue-2 "realistic" set: 1,000 pixel + 3D correspondences (2 deg normal noise, 1 px
// pixel noise, 30% outliers) and 300 reflection correspondences (2 deg, 50% outliers).
SyntheticOptions RealisticSyntheticOptions();

}  // namespace reflpose
