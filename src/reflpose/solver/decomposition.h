// Analytic decomposition of G21 = G1^-T R21 G2^T for a given eta (supplement B).
#pragma once

#include <cmath>
#include <optional>

#include "reflpose/core/types.h"

namespace reflpose {

struct Decomposition {
  Mat3 R21 = Mat3::Identity();  // cam1_from_cam2 rotation Rz(phi) Rx(eta) Rz(-theta)
  Gbr g1;                       // view-1 GBR
  Gbr g2;                       // view-2 GBR
  double recompose_sq_error = 0.0;  // ||G1^-T R21 G2^T - G21||_F^2
};

// Decomposes a combined transform normalised by NormalizeG21 for the given Euler angles
// (radians). lambda1 = sqrt((r31^2 + r32^2) / (g31^2 + g32^2)), lambda2 = det(G21) lambda1,
// then the 7 x 4 linear least-squares system (supplement eqs. m11, m12, m13, m21, m22, m23,
// m33) for mu1, nu1, mu2, nu2. The candidate is returned only if re-composing gives back
// G21 within max_sq_error (squared Frobenius norm), which rejects the wrong sign of eta,
// and if lambda1, lambda2 > 0.
// A prior on plausible single-view distortions: decompositions outside it are rejected by
// step 2 and by the RM alignment. Near eta = 0 (and 180 deg) the decomposition degenerates
// into extreme GBRs (|mu| >> 1) under which every reflection correspondence agrees; the
// bounds keep such eta from winning. The training distortions are mu, nu ~ 0.5 N(0, 1),
// lambda = exp(0.5 N(0, 1)): the defaults are 6 and 4 standard deviations.
struct GbrBounds {
  double max_abs_mu_nu = 3.0;       // |mu|, |nu| <= this
  double max_abs_log_lambda = 2.0;  // |log lambda| <= this
  bool Contains(const Gbr& g) const {
    return std::abs(g.mu) <= max_abs_mu_nu && std::abs(g.nu) <= max_abs_mu_nu && g.lambda > 0.0 &&
           std::abs(std::log(g.lambda)) <= max_abs_log_lambda;
  }
};

std::optional<Decomposition> DecomposeG21(const Mat3& G21, double phi, double eta,
                                          double theta, double max_sq_error = 1e-3);

}  // namespace reflpose
