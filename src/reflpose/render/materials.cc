// Analytic BRDFs: Lambert, GGX conductor, GGX-coated dielectric (brdf.h).
#include <cmath>
#include <fstream>
#include <map>
#include <sstream>
#include <stdexcept>

#include "reflpose/core/rotation.h"
#include "reflpose/render/brdf.h"
#include "reflpose/render/sampling.h"

namespace reflpose {
namespace {

std::string VecKey(const Vec3& v) {
  std::ostringstream s;
  s.precision(9);
  s << v.x() << "," << v.y() << "," << v.z();
  return s.str();
}

inline Vec3 ReflectAbout(const Vec3& wo, const Vec3& h) { return 2.0 * wo.dot(h) * h - wo; }

}  // namespace

Vec3 Brdf::Eval(const Vec3& wi, const Vec3& wo) const {
  if (wi.z() <= 0.0 || wo.z() <= 0.0) return Vec3::Zero();
  return EvalGlossy(wi, wo) + DiffuseReflectance(wo) / kPi;
}

Vec3 DirectionalAlbedo(const Brdf& brdf, const Vec3& wo, int n, uint64_t seed) {
  Rng rng(seed);
  Vec3 sum = brdf.DiffuseReflectance(wo) * double(n);  // the Lambert part integrates exactly
  if (brdf.HasGlossy()) {
    for (int i = 0; i < n; ++i) {
      // One-sample MIS between the BRDF's own sampler and cosine sampling (robust for all lobes).
      Vec3 wi;
      double pdf_b = 0.0;
      if (i % 2 == 0) {  // alternate strategies (stratified selection)
        if (!brdf.SampleGlossy(wo, Vec3(rng.Uniform(), rng.Uniform(), rng.Uniform()), &wi, &pdf_b)) continue;
      } else {
        wi = SampleCosineHemisphere(rng.Uniform(), rng.Uniform());
        pdf_b = brdf.PdfGlossy(wo, wi);
      }
      if (wi.z() <= 0.0) continue;
      const double pdf = 0.5 * pdf_b + 0.5 * wi.z() / kPi;
      if (pdf <= 0.0) continue;
      sum += brdf.EvalGlossy(wi, wo) * wi.z() / pdf;
    }
  }
  return sum / double(n);
}

// ---- Fresnel ----------------------------------------------------------------------------------

Vec3 FresnelSchlick(const Vec3& f0, double c) {
  const double m = std::pow(1.0 - std::clamp(c, 0.0, 1.0), 5.0);
  return f0 + (Vec3::Ones() - f0) * m;
}

Vec3 FresnelConductor(double c, const Vec3& eta, const Vec3& k) {
  c = std::clamp(c, 0.0, 1.0);
  const double cos2 = c * c, sin2 = 1.0 - cos2;
  Vec3 out;
  for (int i = 0; i < 3; ++i) {  // pbrt-v3 FrConductor, outside medium n = 1
    const double eta2 = eta[i] * eta[i], k2 = k[i] * k[i];
    const double t0 = eta2 - k2 - sin2;
    const double a2b2 = std::sqrt(t0 * t0 + 4.0 * eta2 * k2);
    const double t1 = a2b2 + cos2;
    const double a = std::sqrt(std::max(0.0, 0.5 * (a2b2 + t0)));
    const double t2 = 2.0 * c * a;
    const double rs = (t1 - t2) / (t1 + t2);
    const double t3 = cos2 * a2b2 + sin2 * sin2;
    const double t4 = t2 * sin2;
    const double rp = rs * (t3 - t4) / (t3 + t4);
    out[i] = 0.5 * (rp + rs);
  }
  return out;
}

double FresnelDielectric(double c, double ior) {
  c = std::clamp(c, 0.0, 1.0);
  const double sin_t2 = (1.0 - c * c) / (ior * ior);
  if (sin_t2 >= 1.0) return 1.0;
  const double ct = std::sqrt(1.0 - sin_t2);
  const double rs = (c - ior * ct) / (c + ior * ct);
  const double rp = (ior * c - ct) / (ior * c + ct);
  return 0.5 * (rs * rs + rp * rp);
}

namespace {

// Mean of a "wavelength value" spectrum over [lo, hi] nm (trapezoid on the samples inside,
// nearest sample if none).
double BandMean(const std::vector<std::pair<double, double>>& spd, double lo, double hi) {
  double sum = 0.0;
  int n = 0;
  for (const auto& [w, v] : spd)
    if (w >= lo && w <= hi) sum += v, ++n;
  if (n > 0) return sum / n;
  double best = 1e300, val = 0.0;
  for (const auto& [w, v] : spd)
    if (std::abs(w - 0.5 * (lo + hi)) < best) best = std::abs(w - 0.5 * (lo + hi)), val = v;
  return val;
}

std::vector<std::pair<double, double>> ReadSpd(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read IOR spectrum '" + path + "' (check --assets / brdf/ior)");
  std::vector<std::pair<double, double>> spd;
  std::string line;
  while (std::getline(in, line)) {
    std::istringstream s(line);
    double w, v;
    if (line.empty() || line[0] == '#') continue;
    if (s >> w >> v) spd.emplace_back(w, v);
  }
  if (spd.empty()) throw std::runtime_error("IOR spectrum '" + path + "' holds no 'wavelength value' lines");
  return spd;
}

}  // namespace

ComplexIor LoadComplexIor(const std::string& dir, const std::string& metal) {
  const auto eta = ReadSpd(dir + "/" + metal + ".eta.spd");
  const auto k = ReadSpd(dir + "/" + metal + ".k.spd");
  ComplexIor ior;
  const double bands[3][2] = {{600, 700}, {500, 600}, {400, 500}};
  for (int c = 0; c < 3; ++c) {
    ior.eta[c] = BandMean(eta, bands[c][0], bands[c][1]);
    ior.k[c] = BandMean(k, bands[c][0], bands[c][1]);
  }
  return ior;
}

// ---- GGX ----------------------------------------------------------------------------------------

double Ggx::D(const Vec3& h) const {
  if (h.z() <= 0.0) return 0.0;
  const double a2 = alpha * alpha;
  const double t = h.z() * h.z() * (a2 - 1.0) + 1.0;
  return a2 / (kPi * t * t);
}

double Ggx::Lambda(const Vec3& w) const {
  const double c2 = w.z() * w.z();
  if (c2 <= 0.0) return 1e30;
  const double tan2 = std::max(0.0, 1.0 - c2) / c2;
  return 0.5 * (-1.0 + std::sqrt(1.0 + alpha * alpha * tan2));
}

Vec3 Ggx::SampleVisibleNormal(const Vec3& wo, double u0, double u1) const {
  const Vec3 vh = Vec3(alpha * wo.x(), alpha * wo.y(), wo.z()).normalized();
  const double lensq = vh.x() * vh.x() + vh.y() * vh.y();
  const Vec3 t1 = lensq > 0 ? Vec3(-vh.y(), vh.x(), 0.0) / std::sqrt(lensq) : Vec3(1, 0, 0);
  const Vec3 t2 = vh.cross(t1);
  const double r = std::sqrt(u0), phi = 2.0 * kPi * u1;
  const double p1 = r * std::cos(phi);
  double p2 = r * std::sin(phi);
  const double s = 0.5 * (1.0 + vh.z());
  p2 = (1.0 - s) * std::sqrt(std::max(0.0, 1.0 - p1 * p1)) + s * p2;
  const Vec3 nh = p1 * t1 + p2 * t2 + std::sqrt(std::max(0.0, 1.0 - p1 * p1 - p2 * p2)) * vh;
  return Vec3(alpha * nh.x(), alpha * nh.y(), std::max(1e-9, nh.z())).normalized();
}

double Ggx::PdfReflected(const Vec3& wo, const Vec3& wi) const {
  if (wo.z() <= 0.0 || wi.z() <= 0.0) return 0.0;
  const Vec3 h = (wo + wi).normalized();
  // D_v(h) / (4 wo.h) with D_v = G1(wo) max(0, wo.h) D(h) / wo.z.
  return G1(wo) * D(h) / (4.0 * wo.z());
}

// ---- Lambert --------------------------------------------------------------------------------------

std::string LambertBrdf::Key() const { return "lambert:" + VecKey(albedo_); }

// ---- Conductor ------------------------------------------------------------------------------------

ConductorBrdf::ConductorBrdf(const Vec3& f0, double roughness) : schlick_(true), f0_(f0) {
  ggx_.alpha = RoughnessToAlpha(roughness);
}

ConductorBrdf::ConductorBrdf(const ComplexIor& ior, double roughness, std::string name)
    : schlick_(false), ior_(ior), ior_name_(std::move(name)) {
  ggx_.alpha = RoughnessToAlpha(roughness);
  f0_ = FresnelConductor(1.0, ior.eta, ior.k);
}

Vec3 ConductorBrdf::Fresnel(double c) const {
  return schlick_ ? FresnelSchlick(f0_, c) : FresnelConductor(c, ior_.eta, ior_.k);
}

Vec3 ConductorBrdf::EvalGlossy(const Vec3& wi, const Vec3& wo) const {
  if (wi.z() <= 0.0 || wo.z() <= 0.0) return Vec3::Zero();
  const Vec3 h = (wi + wo).normalized();
  return Fresnel(wo.dot(h)) * (ggx_.D(h) * ggx_.G2(wi, wo) / (4.0 * wi.z() * wo.z()));
}

bool ConductorBrdf::SampleGlossy(const Vec3& wo, const Vec3& u, Vec3* wi, double* pdf) const {
  if (wo.z() <= 0.0) return false;
  const Vec3 h = ggx_.SampleVisibleNormal(wo, u.x(), u.y());
  *wi = ReflectAbout(wo, h);
  if (wi->z() <= 0.0) return false;
  *pdf = ggx_.PdfReflected(wo, *wi);
  return *pdf > 0.0;
}

double ConductorBrdf::PdfGlossy(const Vec3& wo, const Vec3& wi) const { return ggx_.PdfReflected(wo, wi); }

std::string ConductorBrdf::Key() const {
  std::ostringstream s;
  s.precision(9);
  s << "conductor:" << (schlick_ ? "schlick:" + VecKey(f0_) : "ior:" + ior_name_ + VecKey(ior_.eta) + VecKey(ior_.k))
    << ":" << ggx_.alpha;
  return s.str();
}

// ---- Dielectric --------------------------------------------------------------------------------

DielectricBrdf::DielectricBrdf(const DielectricOptions& o) : o_(o) {
  if (!(o.ior > 1.0)) throw std::runtime_error("dielectric ior must be > 1");
  coat_.alpha = RoughnessToAlpha(o.roughness);
  clear_.alpha = RoughnessToAlpha(o.clearcoat_roughness);
}

Vec3 DielectricBrdf::DiffuseReflectance(const Vec3& wo) const {
  return o_.color * (1.0 - FresnelDielectric(wo.z(), o_.ior));
}

Vec3 DielectricBrdf::EvalGlossy(const Vec3& wi, const Vec3& wo) const {
  if (wi.z() <= 0.0 || wo.z() <= 0.0) return Vec3::Zero();
  const Vec3 h = (wi + wo).normalized();
  const double f = FresnelDielectric(wo.dot(h), o_.ior);
  double v = o_.specular_scale * f * coat_.D(h) * coat_.G2(wi, wo) / (4.0 * wi.z() * wo.z());
  if (o_.clearcoat > 0.0) {
    const double fc = FresnelDielectric(wo.dot(h), 1.5);
    v += o_.clearcoat * fc * clear_.D(h) * clear_.G2(wi, wo) / (4.0 * wi.z() * wo.z());
  }
  return Vec3::Constant(v);
}

bool DielectricBrdf::SampleGlossy(const Vec3& wo, const Vec3& u, Vec3* wi, double* pdf) const {
  if (wo.z() <= 0.0) return false;
  const double p_clear = o_.clearcoat > 0.0 ? 0.5 : 0.0;
  const Ggx& lobe = u.z() < p_clear ? clear_ : coat_;
  const Vec3 h = lobe.SampleVisibleNormal(wo, u.x(), u.y());
  *wi = ReflectAbout(wo, h);
  if (wi->z() <= 0.0) return false;
  *pdf = PdfGlossy(wo, *wi);
  return *pdf > 0.0;
}

double DielectricBrdf::PdfGlossy(const Vec3& wo, const Vec3& wi) const {
  const double p_clear = o_.clearcoat > 0.0 ? 0.5 : 0.0;
  return (1.0 - p_clear) * coat_.PdfReflected(wo, wi) + p_clear * clear_.PdfReflected(wo, wi);
}

std::string DielectricBrdf::Key() const {
  std::ostringstream s;
  s.precision(9);
  s << "dielectric:" << VecKey(o_.color) << ":" << o_.roughness << ":" << o_.ior << ":" << o_.specular_scale
    << ":" << o_.clearcoat << ":" << o_.clearcoat_roughness;
  return s.str();
}

}  // namespace reflpose
