// Reflection correspondences by dense photometric alignment of the two RMs (an
// alternative to descriptor matching, measured beside it in docs/matching.md). After
// step 1 the combined transform G21 and (phi, theta) are known and only eta is free; for
// every eta the decomposition gives R21, G1, G2 and so the texel-to-texel map of the
// mirrored environment between the two distorted RMs:
//   n1' -> n1 = Norm(G1^T n1') -> l2 = R21^T refl(n1) -> n2' = Norm(G2^-T refl^-1(l2)).
// The eta whose map makes the RMs agree best (correlation of log(1 + E / c) over the
// texels observed in both) wins; its texel pairs become reflection correspondences.
#pragma once

#include <optional>
#include <vector>

#include "reflpose/core/types.h"
#include "reflpose/rmap/rm_grid.h"
#include "reflpose/solver/decomposition.h"
#include "reflpose/solver/scores.h"

namespace reflpose {

enum class RmAlignScore {
  kCorrelation,    // Pearson correlation of log(1 + E / c_k), each map with its own c_k
  kAbsDifference,  // 1 - RMS difference of log(1 + E / c1), one scale for both maps
};

struct RmAlignOptions {
  RmAlignScore score = RmAlignScore::kAbsDifference;
  float min_confidence = 0.3f;   // texels used on both sides
  double coarse_step_deg = 1.0;  // eta sweep over [0, 360)
  double fine_step_deg = 0.1;    // refinement within +- coarse step
  double min_overlap = 0.15;     // co-observed texels / observed RM1 texels, else no score
  int max_texels = 3000;         // RM1 texels used (an even subsample)
  GbrBounds gbr_bounds;          // eta whose decomposition is implausible is not scored
  double sreg_exponent = 0.1;    // score x s_reg^e (0 = no prior)
  int max_corrs = 400;           // subsampling stride floor(pairs / max_corrs): all pairs when
                                 // fewer than 2 max_corrs, else max_corrs to 2 max_corrs rows
};

struct RmAlignResult {
  bool ok = false;
  double eta = 0.0;            // best eta [rad]
  double correlation = -1.0;   // the score at the best eta (correlation, or 1 - RMS difference)
  double second_best = -1.0;   // best correlation more than 20 deg away from eta
  int overlap = 0;             // co-observed texels at the best eta
  std::vector<ReflectionCorr> corrs;     // texel pairs at the best eta
  std::vector<Vec2> px1, px2;            // their texel coordinates (+0.5 centres)
  std::vector<double> sweep;             // correlation per coarse eta (-1: none)
  int plausible_etas = 0;                // coarse etas whose decomposition lies within gbr_bounds
};

// The texel map above for one distorted view-1 normal: the distorted view-2 normal that
// mirrors the same environment direction, or nothing when it is not visible in view 2.
// Shared by the eta sweep and the RM training sampler's ground truth.
std::optional<Vec3> TransferReflectionNormal(const Vec3& n1_distorted, const Gbr& g1, const Mat3& R21,
                                             const Gbr& g2);

// rm1, rm2 in the reflection layout, of one size (std::invalid_argument otherwise).
RmAlignResult AlignRmsOverEta(const Step1Model& step1, const RmGrid& rm1, const RmGrid& rm2,
                              const RmAlignOptions& options = {});

}  // namespace reflpose
