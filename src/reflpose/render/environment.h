// Distant illumination from an equirectangular environment map (docs/render.md, "World
// frame and environment maps").
//
// World frame: z up (Blender's world). An environment-frame direction d maps to
//   column  u = (0.5 - atan2(d_y, d_x) / (2 pi)) W      (azimuth; u grows clockwise seen from +z)
//   row     v = (0.5 - e / pi) H, e = atan2(d_z, hypot(d_x, d_y))   (row 0 = top of the sky)
// which is Blender's convention, so that ../shared/pairs can be re-rendered. A world
// direction w is first rotated into the environment frame, d = env_from_world * w
// (Blender's "env_rotation_z_rad" is env_from_world = Rz(angle)).
#pragma once

#include <memory>
#include <mutex>
#include <string>

#include "reflpose/core/types.h"
#include "reflpose/io/image_io.h"
#include "reflpose/render/sampling.h"

namespace reflpose {

// Equirectangular direction <-> unit-square coordinates (s, t) in [0,1)^2 (s = u/W, t = v/H).
Vec2 DirectionToEquirect(const Vec3& d);
Vec3 EquirectToDirection(double s, double t);

// The rotation-independent part of an environment map, built once per image and shared
// by every EnvironmentMap that views it under some rotation (dataset generation reuses
// one per file across pairs): the image, its importance-sampling CDF, its irradiance
// table and its statistics, all in the environment frame.
class EnvironmentData {
 public:
  // image: RGB, linear radiance, 2:1 aspect recommended (any W, H >= 2 accepted).
  // Throws if the image is empty, not RGB, or holds non-finite values (negatives -> 0).
  EnvironmentData(Image image, std::string name);
  const Image& image() const { return image_; }
  const std::string& name() const { return name_; }
  const Distribution2D& distribution() const { return distribution_; }
  // Environment-frame irradiance table (128x64 equirect), built on first use (thread-safe).
  const Image& irradiance() const;
  double dynamic_range_stops() const { return stops_; }
  Vec3 mean_radiance() const { return mean_radiance_; }

 private:
  void BuildIrradiance() const;
  Image image_;
  std::string name_;
  Distribution2D distribution_;
  double stops_ = 0.0;
  Vec3 mean_radiance_ = Vec3::Zero();
  mutable std::once_flag irradiance_once_;
  mutable Image irradiance_;
};

class EnvironmentMap {
 public:
  // Builds the shared data from an image (see EnvironmentData).
  EnvironmentMap(Image image, const Mat3& env_from_world = Mat3::Identity(), std::string name = "");
  // A rotated view of already built data (cheap: no copy, no table rebuild).
  EnvironmentMap(std::shared_ptr<const EnvironmentData> data, const Mat3& env_from_world);

  // Radiance arriving from world direction w (unit), bilinear.
  Vec3 Radiance(const Vec3& w_world) const;
  // Radiance and Pdf(w) from one equirect lookup.
  Vec3 RadianceAndPdf(const Vec3& w_world, double* pdf) const;
  // Importance sample a world direction from (u0, u1) in [0,1)^2, proportional to
  // luminance * sin(theta) per texel; *pdf is w.r.t. solid angle. If radiance is given,
  // it receives Radiance(result) (without a second equirect conversion).
  Vec3 Sample(double u0, double u1, double* pdf, Vec3* radiance = nullptr) const;
  double Pdf(const Vec3& w_world) const;

  // Irradiance E(n) = int L(w) max(n.w, 0) dw for a world normal n: the shared
  // environment-frame table (128x64 equirect grid from a <= 64x32 box-filtered copy)
  // looked up bilinearly at env_from_world n.
  Vec3 Irradiance(const Vec3& n_world) const;

  const Image& image() const { return data_->image(); }
  const Mat3& env_from_world() const { return env_from_world_; }
  const std::string& name() const { return data_->name(); }
  const std::shared_ptr<const EnvironmentData>& data() const { return data_; }
  // Solid-angle-weighted mean radiance (RGB) and dynamic range in stops
  // (log2 of max / 1st-percentile luminance over texels with luminance > 0).
  Vec3 MeanRadiance() const { return data_->mean_radiance(); }
  double DynamicRangeStops() const { return data_->dynamic_range_stops(); }

  // Environment image resampled in a world-frame equirect parameterisation (for previews
  // and for tests), w x h.
  Image ToWorldEquirect(int w, int h) const;

 private:
  std::shared_ptr<const EnvironmentData> data_;
  Mat3 env_from_world_;
};

// Luminance (Rec. 709).
inline double Luminance(const Vec3& c) { return 0.2126 * c.x() + 0.7152 * c.y() + 0.0722 * c.z(); }

// Loads an EXR or HDR equirect map; throws with the path if unreadable.
std::shared_ptr<EnvironmentMap> LoadEnvironmentMap(const std::string& path,
                                                   const Mat3& env_from_world = Mat3::Identity());

// ---- Procedural environments (environments.cc) ---------------------------------------------
enum class ProceduralKind { kSky, kStudio, kBlobs, kMixed };
ProceduralKind ParseProceduralKind(const std::string& name);  // "sky", "studio", "blobs", "mixed"
std::string ProceduralKindName(ProceduralKind kind);

struct ProceduralEnvOptions {
  ProceduralKind kind = ProceduralKind::kSky;
  int width = 256;          // equirect width [px] (height = width / 2)
  double min_stops = 8.0;   // dynamic range drawn uniformly in [min_stops, max_stops]
  double max_stops = 25.0;  // (log2 of peak / 1st-percentile luminance)
  uint64_t seed = 0;
};

// Sky: elevation gradient over a darker ground, plus a sun disk with a glow.
// Studio: dark gradient room with rectangular area lights / windows.
// Blobs: smooth random coloured Gaussian blobs on the sphere, one of them the peak.
// Mixed: sky with windows and blobs. The peak light is scaled so the map spans the drawn
// number of stops. Environment frame as in the file header (z up).
Image MakeProceduralEnvironment(const ProceduralEnvOptions& options);
std::shared_ptr<EnvironmentMap> MakeProceduralEnvironmentMap(const ProceduralEnvOptions& options,
                                                             const Mat3& env_from_world = Mat3::Identity());
// Constant radiance everywhere (white furnace).
Image UniformEnvironment(int width, int height, const Vec3& radiance);

}  // namespace reflpose
