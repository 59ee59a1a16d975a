// The acceptance distortion of issue 4, shared by the RM training sampler and
// `reflpose bench match`: a GBR (drawn by core/gbr.h's RandomGbr: mu, nu ~ 0.5 N(0,1),
// lambda = exp(0.5 N(0,1))), optionally an in-plane rotation, then Gaussian tangent noise
// on every object normal.
#pragma once

#include <random>

#include "reflpose/core/gbr.h"  // RandomGbr
#include "reflpose/core/image.h"
#include "reflpose/core/types.h"

namespace reflpose {

// n <- Norm(noise(Rz(alpha) G^-T n)) where mask > 0.5 (zero-length normals are left alone).
void DistortNormalImage(Image* normals, const Image& mask, const Gbr& g, double alpha_rad, double noise_deg,
                        std::mt19937_64& rng);

}  // namespace reflpose
