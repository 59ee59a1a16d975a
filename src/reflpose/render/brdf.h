// BRDF interface and the analytic/measured implementations (materials.cc, neural_brdf.cc).
//
// All directions are unit vectors in the local shading frame (normal = +z), both pointing
// away from the surface (w_i toward the light, w_o toward the camera). Values are RGB in
// 1/sr, without the cosine. A BRDF splits into a Lambertian part whose value does not
// depend on w_i, f_d(w_o) = DiffuseReflectance(w_o) / pi (integrated exactly against the
// environment's precomputed irradiance), and a glossy part that is importance-sampled.
#pragma once

#include <algorithm>
#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "reflpose/core/types.h"

namespace reflpose {

class Brdf {
 public:
  virtual ~Brdf() = default;
  // Full BRDF f(w_i, w_o) = EvalGlossy + DiffuseReflectance / pi; 0 if either is below
  // the horizon.
  Vec3 Eval(const Vec3& wi, const Vec3& wo) const;
  // Directional reflectance of the Lambertian part, in [0, 1] per channel.
  virtual Vec3 DiffuseReflectance(const Vec3& wo) const { return Vec3::Zero(); }
  virtual bool HasGlossy() const { return true; }
  virtual Vec3 EvalGlossy(const Vec3& wi, const Vec3& wo) const = 0;
  // Samples w_i for the glossy part from u in [0,1)^3; returns false if no sample.
  // *pdf is w.r.t. solid angle and equals PdfGlossy(wo, *wi).
  virtual bool SampleGlossy(const Vec3& wo, const Vec3& u, Vec3* wi, double* pdf) const = 0;
  virtual double PdfGlossy(const Vec3& wo, const Vec3& wi) const = 0;
  // Unique description, used as a reflectance-map cache key.
  virtual std::string Key() const = 0;
  // True if the glossy lobe is so narrow (GGX alpha < 0.01) that lobe sampling alone is
  // the better estimator: MIS with environment samples would drop the lobe's long tail
  // samples (weight ~0) without an environment sample to cover them, i.e. high variance.
  virtual bool SharpGlossy() const { return false; }
  // GGX alpha of the narrowest glossy lobe (its angular bandwidth), or 0 if unknown
  // (then the reflectance map keeps its nominal grid). Lambert: no glossy part, 0.
  virtual double LobeAlpha() const { return 0.0; }
};

// Directional albedo a(w_o) = int f(w_i, w_o) cos(theta_i) dw_i by importance sampling
// (n samples, seeded); RGB.
Vec3 DirectionalAlbedo(const Brdf& brdf, const Vec3& wo, int n, uint64_t seed);

// ---- Fresnel ----------------------------------------------------------------------------
Vec3 FresnelSchlick(const Vec3& f0, double cos_theta);
// Unpolarised Fresnel reflectance of a conductor with complex IOR eta + i k (per channel).
Vec3 FresnelConductor(double cos_theta, const Vec3& eta, const Vec3& k);
// Unpolarised Fresnel reflectance of a dielectric interface (outside n = 1, inside ior).
double FresnelDielectric(double cos_theta, double ior);

// Complex IOR (eta, k) of a metal as RGB, read from <dir>/<metal>.eta.spd and .k.spd
// ("wavelength_nm value" lines), averaged over 600-700, 500-600, 400-500 nm.
struct ComplexIor {
  Vec3 eta = Vec3::Ones();
  Vec3 k = Vec3::Zero();
};
ComplexIor LoadComplexIor(const std::string& ior_dir, const std::string& metal);

// ---- GGX (Trowbridge-Reitz) microfacet lobe, Smith height-correlated masking --------------
struct Ggx {
  double alpha = 0.1;  // GGX alpha = roughness^2 (Disney/Blender mapping), clamped >= 1e-4
  double D(const Vec3& h) const;
  double Lambda(const Vec3& w) const;
  double G1(const Vec3& w) const { return 1.0 / (1.0 + Lambda(w)); }
  double G2(const Vec3& wi, const Vec3& wo) const { return 1.0 / (1.0 + Lambda(wi) + Lambda(wo)); }
  // Visible-normal sampling (Heitz 2018): half vector h for w_o.
  Vec3 SampleVisibleNormal(const Vec3& wo, double u0, double u1) const;
  // pdf of w_i = reflect(w_o, h) under visible-normal sampling, w.r.t. solid angle.
  double PdfReflected(const Vec3& wo, const Vec3& wi) const;
};
inline double RoughnessToAlpha(double roughness) { return std::max(1e-4, roughness * roughness); }

// ---- Implementations ------------------------------------------------------------------------
class LambertBrdf : public Brdf {
 public:
  explicit LambertBrdf(const Vec3& albedo) : albedo_(albedo) {}
  Vec3 DiffuseReflectance(const Vec3&) const override { return albedo_; }
  bool HasGlossy() const override { return false; }
  Vec3 EvalGlossy(const Vec3&, const Vec3&) const override { return Vec3::Zero(); }
  bool SampleGlossy(const Vec3&, const Vec3&, Vec3*, double*) const override { return false; }
  double PdfGlossy(const Vec3&, const Vec3&) const override { return 0.0; }
  std::string Key() const override;

 private:
  Vec3 albedo_;
};

// Metal: f = F(w_o.h) D G2 / (4 cos_i cos_o). Fresnel: Schlick with f0 = color, or exact
// with a complex IOR.
class ConductorBrdf : public Brdf {
 public:
  ConductorBrdf(const Vec3& f0, double roughness);                  // Schlick
  ConductorBrdf(const ComplexIor& ior, double roughness, std::string name);  // complex IOR
  Vec3 EvalGlossy(const Vec3& wi, const Vec3& wo) const override;
  bool SampleGlossy(const Vec3& wo, const Vec3& u, Vec3* wi, double* pdf) const override;
  double PdfGlossy(const Vec3& wo, const Vec3& wi) const override;
  std::string Key() const override;
  bool SharpGlossy() const override { return ggx_.alpha < 0.01; }
  double LobeAlpha() const override { return ggx_.alpha; }
  Vec3 Fresnel(double cos_theta) const;

 private:
  bool schlick_ = true;
  Vec3 f0_ = Vec3::Ones();
  ComplexIor ior_;
  std::string ior_name_;
  Ggx ggx_;
};

// Glossy dielectric: a GGX coat (dielectric Fresnel, colourless) over a Lambertian base,
// plus an optional second (clear)coat lobe. The base is attenuated by the coat's Fresnel
// transmission toward the camera: f_d = (1 - F(cos_o)) * color / pi (independent of w_i,
// so that the base is integrated exactly through the irradiance).
struct DielectricOptions {
  Vec3 color = Vec3(0.8, 0.8, 0.8);  // base albedo, [0,1] per channel
  double roughness = 0.2;            // coat roughness, alpha = roughness^2
  double ior = 1.5;                  // coat index of refraction
  double specular_scale = 1.0;       // multiplier on the coat lobe (Blender "specular"/0.5)
  double clearcoat = 0.0;            // weight of a second lobe, [0, 1]
  double clearcoat_roughness = 0.03; // its roughness
};
class DielectricBrdf : public Brdf {
 public:
  explicit DielectricBrdf(const DielectricOptions& options);
  Vec3 DiffuseReflectance(const Vec3& wo) const override;
  Vec3 EvalGlossy(const Vec3& wi, const Vec3& wo) const override;
  bool SampleGlossy(const Vec3& wo, const Vec3& u, Vec3* wi, double* pdf) const override;
  double PdfGlossy(const Vec3& wo, const Vec3& wi) const override;
  std::string Key() const override;
  bool SharpGlossy() const override { return coat_.alpha < 0.01 && (o_.clearcoat <= 0 || clear_.alpha < 0.01); }
  double LobeAlpha() const override { return o_.clearcoat > 0 ? std::min(coat_.alpha, clear_.alpha) : coat_.alpha; }

 private:
  DielectricOptions o_;
  Ggx coat_, clear_;
};

// Measured BRDF as the 6-21-21-3 neural fit of Sztrajman et al. (assets/brdf/FORMAT.md).
// Sampled by a mixture of cosine and three GGX lobes (alpha 0.01, 0.06, 0.3). On load the
// maximum directional albedo over view angles is estimated; if it exceeds 1 the BRDF is
// scaled down so that it is 1 (reported by albedo_scale()).
class NeuralBrdf : public Brdf {
 public:
  // Throws if the file is missing or not 675 float32 values.
  explicit NeuralBrdf(const std::string& path, bool clamp_albedo = true);
  Vec3 EvalGlossy(const Vec3& wi, const Vec3& wo) const override;
  bool SampleGlossy(const Vec3& wo, const Vec3& u, Vec3* wi, double* pdf) const override;
  double PdfGlossy(const Vec3& wo, const Vec3& wi) const override;
  std::string Key() const override { return "neural:" + path_; }
  // The raw MLP output (before albedo clamping), RGB 1/sr.
  Vec3 EvalRaw(const Vec3& wi, const Vec3& wo) const;
  // Raw MLP at Rusinkiewicz angles (theta_h, theta_d, phi_d) in radians.
  Vec3 EvalRusinkiewicz(double theta_h, double theta_d, double phi_d) const;
  double max_raw_albedo() const { return max_raw_albedo_; }  // max over channels and views
  double albedo_scale() const { return scale_; }             // 1 unless clamped

 private:
  Vec3 Mlp(const double x[6]) const;
  std::string path_;
  std::vector<float> fc1_, b1_, fc2_, b2_, fc3_, b3_;
  double scale_ = 1.0, max_raw_albedo_ = 0.0;
  std::array<Ggx, 3> lobes_;
};

}  // namespace reflpose
