#include "reflpose/pipeline/rm_training.h"

#include <cmath>
#include <random>
#include <stdexcept>

#include "reflpose/core/gbr.h"
#include "reflpose/core/reflection.h"
#include "reflpose/core/rm_layout.h"
#include "reflpose/core/rotation.h"
#include "reflpose/pipeline/distortion.h"
#include "reflpose/pipeline/rm_align.h"
#include "reflpose/rmap/rm_features.h"

namespace reflpose {

FeatureSampleFn MakeRmSampler(const std::vector<FeatureTrainingPair>& pairs, const RmSamplerOptions& o) {
  for (const auto& p : pairs) {
    if (p.image1.empty() || p.image2.empty()) throw std::invalid_argument("RM sampler: pairs need their images");
  }
  return [&pairs, o](size_t index, uint64_t seed, bool train, FeatureSample* out) {
    const FeatureTrainingPair& p = pairs.at(index);
    std::mt19937_64 rng(seed);
    std::uniform_real_distribution<double> ua(-DegToRad(o.rotation_max_deg), DegToRad(o.rotation_max_deg));
    Gbr g[2];
    double alpha[2] = {0.0, 0.0};
    RmGrid rm[2];
    Image valid[2];
    RmEstimateOptions eo;
    eo.size = o.rm_size;
    eo.layout = RmLayout::kReflection;
    for (int k = 0; k < 2; ++k) {
      if (!train || o.gbr_augmentation) g[k] = RandomGbr(rng);
      if (train) alpha[k] = ua(rng);
      Image n = k == 0 ? p.normal1 : p.normal2;
      const Image& m = k == 0 ? p.mask1 : p.mask2;
      DistortNormalImage(&n, m, g[k], alpha[k], o.noise_deg, rng);
      rm[k] = EstimateRm(n, k == 0 ? p.image1 : p.image2, m, eo);
    }
    out->in1 = RmFeatureInput(rm[0], o.min_confidence, &valid[0]);
    out->in2 = RmFeatureInput(rm[1], o.min_confidence, &valid[1]);
    out->mask1 = valid[0];
    out->mask2 = valid[1];
    out->uv1.clear();
    out->uv2.clear();
    const int s = o.rm_size;
    const Mat3 rz1 = Eigen::AngleAxisd(-alpha[0], Vec3::UnitZ()).toRotationMatrix();
    const Mat3 rz2 = Eigen::AngleAxisd(alpha[1], Vec3::UnitZ()).toRotationMatrix();
    for (int i = 0; i < s; ++i) {
      for (int j = 0; j < s; ++j) {
        if (valid[0].at(j, i) < 0.5f) continue;
        const Vec3 n1d = NormalOfDisk(DiskOfPixel(i, j, s), RmLayout::kReflection);
        const std::optional<Vec3> t = TransferReflectionNormal(rz1 * n1d, g[0], p.R21, g[1]);
        if (!t) continue;  // not visible in view 2
        const Vec3 n2d = rz2 * *t;
        const Vec2 px = PixelOfDisk(DiskOfNormal(n2d, RmLayout::kReflection), s);
        const int x = static_cast<int>(std::lround(px.x())), y = static_cast<int>(std::lround(px.y()));
        if (x < 0 || y < 0 || x >= s || y >= s || valid[1].at(x, y) < 0.5f) continue;
        out->uv1.emplace_back(j + 0.5, i + 0.5);
        out->uv2.emplace_back(px.x() + 0.5, px.y() + 0.5);
      }
    }
    return out->uv1.size() >= 16;
  };
}

}  // namespace reflpose
