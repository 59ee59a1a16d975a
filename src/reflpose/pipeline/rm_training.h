// Training samples for the RM feature extractor (issue 4): each view's normals are
// distorted (random GBR, in-plane rotation, noise), its RM is estimated from the distorted
// normals and the image (module rmap), and the ground-truth reflection correspondences
// between the two estimated RMs follow analytically from the distortions and R21:
// texel l1' -> n1' = refl^-1(l1') -> n1 = Norm(G1^T Rz(-a1) n1') -> l2 = R21^T refl(n1)
// -> n2 = refl^-1(l2) -> n2' = Rz(a2) Norm(G2^-T n2) -> texel of RM2.
#pragma once

#include <vector>

#include "reflpose/nn/feature_training.h"
#include "reflpose/rmap/estimate.h"

namespace reflpose {

struct RmSamplerOptions {
  int rm_size = 128;               // RM side [texels] (= `reflpose match`)
  float min_confidence = 0.3f;     // texels used (both ends of a correspondence)
  double noise_deg = 3.0;          // normal noise [deg] (training and validation)
  bool gbr_augmentation = true;    // training: random GBR per view (validation: always)
  double rotation_max_deg = 30.0;  // training: in-plane rotation per view [deg]
};

// The sampler reads pairs by reference: they must outlive it. Pairs need image1/image2.
FeatureSampleFn MakeRmSampler(const std::vector<FeatureTrainingPair>& pairs, const RmSamplerOptions& options);

}  // namespace reflpose
