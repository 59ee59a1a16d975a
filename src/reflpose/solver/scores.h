// Residuals and the soft RANSAC scores g1, g2 (supplement C).
#pragma once

#include <vector>

#include "reflpose/core/types.h"
#include "reflpose/solver/combined_transform.h"

namespace reflpose {

// The step-1 model: the normalised combined transform with its Euler angles and the
// pixel-constraint offset.
struct Step1Model {
  Mat3 G21 = Mat3::Identity();  // normalised by NormalizeG21
  PhiTheta angles;              // (phi, theta) read off G21 [rad]
  double offset = 0.0;          // pixel-constraint offset [px]
};

// Residuals of one pixel + 3D correspondence under a step-1 model.
struct PixelNormalError {
  double pixel_px = 0.0;  // |p_i| [px]
  double q12_rad = 0.0;   // angle(n1', Norm(G21 n2')) [rad]
  double q21_rad = 0.0;   // angle(n2', Norm(G12 n1')) [rad]
  bool facing = false;    // both warped normals face their camera (z < 0)
};
PixelNormalError EvaluatePixelNormal(const PixelNormalCorr& c, const Step1Model& m,
                                     const Mat3& G12);
// The same with the model's sines and cosines formed once (loops over rows).
PixelNormalError EvaluatePixelNormal(const PixelNormalCorr& c, const Step1Model& m, const Mat3& G12,
                                     const PixelLine& line);

// g1: weighted mean of exp(-p^2/T_I^2) exp(-(q12^2 + q21^2)/T_N^2) (0 where a warped normal
// faces away). Hard inliers: p < T_I, q12, q21 < T_N and facing. Weights may be empty.
// With t_depth_px > 0 and at least 4 rows with depth (PixelNormalCorr::d1, d2), each such row's
// term is also multiplied by exp(-|P1 - A P2 - t|^2 / T_D^2), A = G21^-T and t the rows' median
// offset (solver/point_transform.h); the hard inliers are unchanged.
double ScoreStep1(const Correspondences& corrs, const Step1Model& m, double t_pixel_px,
                  double t_normal_rad, std::vector<char>* inliers, double t_depth_px = 0.0);

// Residual angles (r12, r21) [rad] of one reflection correspondence for a full model;
// pi for both when a reflection falls on the singular direction -omega_o.
struct ReflectionError {
  double r12_rad = 0.0;
  double r21_rad = 0.0;
};
// The matrices of a full model, built once per model and reused per correspondence.
struct ReflectionModel {
  ReflectionModel(const Mat3& R21, const Gbr& g1, const Gbr& g2);
  Mat3 R21, R12, G1T, G2T, G1iT, G2iT;
};
ReflectionError EvaluateReflection(const ReflectionCorr& c, const ReflectionModel& m);

// s_reg = exp(-(||G1 - I||_F^2 + ||G2 - I||_F^2)) (REFERENCE-NOTES), a mild prior toward
// undistorted shapes.
double GbrRegularizer(const Gbr& g1, const Gbr& g2);

// g2 without s_reg: weighted mean of exp(-(r12^2 + r21^2)/T_R^2). Hard inliers: both
// residuals < T_R.
double ScoreReflections(const Correspondences& corrs, const Mat3& R21, const Gbr& g1,
                        const Gbr& g2, double t_reflection_rad, std::vector<char>* inliers);

}  // namespace reflpose
