// Contrastive losses of the feature training (nn/feature_training.cc), exposed for tests.
#pragma once

#include <torch/torch.h>

namespace reflpose {

// Bilinear features of a D x H x W map at pixel positions (N x 2, [px], centres at +0.5) -> N x D
// (border padding).
torch::Tensor SampleFeatureMap(const torch::Tensor& f, const torch::Tensor& uv);

// Localisation loss of queries q (N x D) against the other view's feature map f (D x H x W): the
// logits of the true positions uv (N x 2) and of uv + every integer offset o with 0 < |o| <= radius,
// cross-entropy with the true position as the target. log(1 + #offsets) for a constant map.
torch::Tensor LocalNegativeLoss(const torch::Tensor& q, const torch::Tensor& f, const torch::Tensor& uv, int radius,
                                double temperature);

// Normal-similarity hard negatives of queries q (N x D, input normals n_query: N x 3) against the
// other view's feature map f (D x H x W) and input normal map in_other (3 x H x W, zero = no
// object): the logits of the true positions uv (N x 2) and of the k object pixels of in_other whose
// normals have the largest cosine with n_query among those at least min_dist_px from uv (pixel
// centres), cross-entropy with the true position as the target. The selection has no gradient.
torch::Tensor NormalHardNegativeLoss(const torch::Tensor& q, const torch::Tensor& f, const torch::Tensor& n_query,
                                     const torch::Tensor& in_other, const torch::Tensor& uv, int k, double min_dist_px,
                                     double temperature);

// Symmetric InfoNCE of N correspondences (features f1, f2: N x D at positions uv1, uv2: N x 2):
// row i's positive is column i; columns j != i whose uv1 or uv2 lies within exclusion_px of
// row i's are left out of the softmax (exclusion_px <= 0: the plain InfoNCE).
torch::Tensor InfoNceLoss(const torch::Tensor& f1, const torch::Tensor& f2, const torch::Tensor& uv1,
                          const torch::Tensor& uv2, double temperature, double exclusion_px);

}  // namespace reflpose
