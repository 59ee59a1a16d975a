// Measured BRDFs as tiny MLPs (Sztrajman et al. 2021; ../shared/assets/brdf/FORMAT.md).
#include <cmath>
#include <fstream>
#include <stdexcept>

#include "reflpose/core/rotation.h"
#include "reflpose/render/brdf.h"
#include "reflpose/render/sampling.h"

namespace reflpose {
namespace {

constexpr int kIn = 6, kHidden = 21, kOut = 3;
constexpr int kWeightCount = kIn * kHidden + kHidden + kHidden * kHidden + kHidden + kHidden * kOut + kOut;  // 675
// Sampling mixture: cosine + GGX lobes.
constexpr double kMixCosine = 0.25;
constexpr double kMixLobe = 0.25;

}  // namespace

NeuralBrdf::NeuralBrdf(const std::string& path, bool clamp_albedo) : path_(path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read neural BRDF '" + path + "': file does not exist or is unreadable");
  in.seekg(0, std::ios::end);
  const auto bytes = size_t(in.tellg());
  if (bytes != kWeightCount * sizeof(float)) {
    throw std::runtime_error("neural BRDF '" + path + "' has " + std::to_string(bytes) + " bytes; expected " +
                             std::to_string(kWeightCount * 4) + " (675 float32, brdf/FORMAT.md)");
  }
  std::vector<float> all(kWeightCount);
  in.seekg(0);
  in.read(reinterpret_cast<char*>(all.data()), bytes);
  size_t o = 0;
  auto take = [&](std::vector<float>& dst, int n) {
    dst.assign(all.begin() + o, all.begin() + o + n);
    o += n;
  };
  take(fc1_, kIn * kHidden);
  take(b1_, kHidden);
  take(fc2_, kHidden * kHidden);
  take(b2_, kHidden);
  take(fc3_, kHidden * kOut);
  take(b3_, kOut);
  for (float v : all)
    if (!std::isfinite(v)) throw std::runtime_error("neural BRDF '" + path + "' holds non-finite weights");
  lobes_[0].alpha = 0.01;
  lobes_[1].alpha = 0.06;
  lobes_[2].alpha = 0.3;

  // Maximum directional albedo over view angles (deterministic estimate).
  scale_ = 1.0;
  double max_a = 0.0;
  for (int i = 0; i < 8; ++i) {
    const double t = DegToRad(5.0 + 10.0 * i);  // 5..75 deg
    const Vec3 wo(std::sin(t), 0.0, std::cos(t));
    max_a = std::max(max_a, DirectionalAlbedo(*this, wo, 4096, MixSeed(17, i)).maxCoeff());
  }
  max_raw_albedo_ = max_a;
  if (clamp_albedo && max_a > 1.0) scale_ = 1.0 / max_a;
}

Vec3 NeuralBrdf::Mlp(const double x[6]) const {
  float a1[kHidden], a2[kHidden];
  for (int j = 0; j < kHidden; ++j) {
    float s = b1_[j];
    for (int i = 0; i < kIn; ++i) s += float(x[i]) * fc1_[i * kHidden + j];
    a1[j] = s > 0 ? s : 0;
  }
  for (int j = 0; j < kHidden; ++j) {
    float s = b2_[j];
    for (int i = 0; i < kHidden; ++i) s += a1[i] * fc2_[i * kHidden + j];
    a2[j] = s > 0 ? s : 0;
  }
  Vec3 y;
  for (int j = 0; j < kOut; ++j) {
    float s = b3_[j];
    for (int i = 0; i < kHidden; ++i) s += a2[i] * fc3_[i * kOut + j];
    y[j] = std::max(0.0, std::expm1(double(s)));
  }
  return y;
}

Vec3 NeuralBrdf::EvalRusinkiewicz(double theta_h, double theta_d, double phi_d) const {
  const double x[6] = {std::sin(theta_h), 0.0, std::cos(theta_h), std::sin(theta_d) * std::cos(phi_d),
                       std::sin(theta_d) * std::sin(phi_d), std::cos(theta_d)};
  return Mlp(x);
}

Vec3 NeuralBrdf::EvalRaw(const Vec3& wi, const Vec3& wo) const {
  if (wi.z() <= 0.0 || wo.z() <= 0.0) return Vec3::Zero();
  const Vec3 h = (wi + wo).normalized();
  const double theta_h = std::acos(std::clamp(h.z(), -1.0, 1.0));
  const double phi_h = std::atan2(h.y(), h.x());
  // d = Ry(-theta_h) Rz(-phi_h) wi: the light direction in the half-vector frame.
  const double cp = std::cos(-phi_h), sp = std::sin(-phi_h);
  const Vec3 r1(cp * wi.x() - sp * wi.y(), sp * wi.x() + cp * wi.y(), wi.z());
  const double ct = std::cos(-theta_h), st = std::sin(-theta_h);
  const Vec3 d(ct * r1.x() + st * r1.z(), r1.y(), -st * r1.x() + ct * r1.z());
  const double x[6] = {std::sin(theta_h), 0.0, std::cos(theta_h), d.x(), d.y(), d.z()};
  return Mlp(x);
}

Vec3 NeuralBrdf::EvalGlossy(const Vec3& wi, const Vec3& wo) const { return scale_ * EvalRaw(wi, wo); }

bool NeuralBrdf::SampleGlossy(const Vec3& wo, const Vec3& u, Vec3* wi, double* pdf) const {
  if (wo.z() <= 0.0) return false;
  // Choose a mixture component with u.z, reusing its remainder is unnecessary: u.x, u.y warp.
  if (u.z() < kMixCosine) {
    *wi = SampleCosineHemisphere(u.x(), u.y());
  } else {
    const int k = std::min(2, int((u.z() - kMixCosine) / kMixLobe));
    const Vec3 h = lobes_[k].SampleVisibleNormal(wo, u.x(), u.y());
    *wi = 2.0 * wo.dot(h) * h - wo;
  }
  if (wi->z() <= 0.0) return false;
  *pdf = PdfGlossy(wo, *wi);
  return *pdf > 0.0;
}

double NeuralBrdf::PdfGlossy(const Vec3& wo, const Vec3& wi) const {
  if (wi.z() <= 0.0 || wo.z() <= 0.0) return 0.0;
  double p = kMixCosine * wi.z() / kPi;
  for (const Ggx& g : lobes_) p += kMixLobe * g.PdfReflected(wo, wi);
  return p;
}

}  // namespace reflpose
