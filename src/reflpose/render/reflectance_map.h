// Camera-view reflectance maps E_k(n), the paper's eq. (6):
//   E_k(n) = int L(R_k^T w_i) psi(w_i, w_o, n) max(w_i . n, 0) dw_i,
// with w_i, w_o = omega_o = (0,0,-1) and n in camera k's frame. Precomputed on a square
// grid in one of the two layouts of docs/CONVENTIONS.md (the `reflection` layout by
// default: uniform in the normal's angle, so the rim and mirror-like maps are sampled
// well), looked up bilinearly per pixel, and exported in either layout.
#pragma once

#include <cstdint>
#include <list>
#include <memory>
#include <mutex>
#include <string>
#include <unordered_map>

#include "reflpose/core/rm_layout.h"
#include "reflpose/core/types.h"
#include "reflpose/io/image_io.h"
#include "reflpose/render/brdf.h"
#include "reflpose/render/environment.h"

namespace reflpose {

// Layouts and their disk mappings: core/rm_layout.h.

struct ReflectanceMapOptions {
  int resolution = 128;    // S: side of the internal grid [texels], >= 8
  // Internal grid: kReflection (default) samples the normal's angle uniformly, which keeps
  // mirror-like maps sharp and the rim accurate; kNormal is the orthographic normal disk.
  RmLayout grid_layout = RmLayout::kReflection;
  int brdf_samples = 32;   // glossy-lobe samples per texel (MIS with env_samples)
  int env_samples = 32;    // environment samples per texel
  uint64_t seed = 0;       // sample pattern seed
  // Bandwidth-aware budget (docs/render.md): a BRDF whose narrowest lobe has GGX alpha a
  // gives a smooth map, so its grid shrinks to max(min_resolution, ceil(texels_per_alpha / a))
  // (never above `resolution`) and the samples per texel grow by the saved texel factor
  // (at most max_sample_factor), for about the same cost and less noise.
  bool adaptive = true;
  int min_resolution = 32;         // smallest adaptive grid side [texels]
  double texels_per_alpha = 8.0;   // grid side x alpha
  double max_sample_factor = 16.0; // cap on the per-texel sample multiplier
  void Check() const;      // throws on invalid values
};

// The grid side and sample counts Compute uses for this BRDF (options.adaptive applied).
ReflectanceMapOptions EffectiveRmOptions(const Brdf& brdf, const ReflectanceMapOptions& options);

class ReflectanceMap {
 public:
  ReflectanceMap() = default;
  // Integrates eq. (6) for every grid texel: the Lambertian part exactly through the
  // environment's irradiance, the glossy part by multiple importance sampling (power
  // heuristic) of the BRDF lobe and the environment. TBB-parallel over rows.
  static ReflectanceMap Compute(const EnvironmentMap& env, const Brdf& brdf, const Mat3& cam_from_world,
                                const ReflectanceMapOptions& options);
  // Reference integral at one camera-frame normal (n_z < 0) with n samples of each strategy.
  static Vec3 Integrate(const EnvironmentMap& env, const Brdf& brdf, const Mat3& cam_from_world, const Vec3& n,
                        int brdf_samples, int env_samples, uint64_t seed);

  // Bicubic (Catmull-Rom, clamped >= 0) lookup at a camera-frame normal (normalised
  // internally; n_z > 0 is clamped to the rim).
  Vec3 Lookup(const Vec3& n) const;
  // The map as an S x S RGB image in either layout (0 outside the disk).
  Image ToImage(RmLayout layout, int size) const;
  int resolution() const { return grid_.width; }
  RmLayout grid_layout() const { return layout_; }
  const Image& grid() const { return grid_; }  // internal grid, texels beyond the rim filled

 private:
  Image grid_;
  RmLayout layout_ = RmLayout::kReflection;
};

// Thread-safe LRU cache of reflectance maps keyed by (environment, rotation, BRDF, view,
// options). Maps reused across pairs (same environment, material and view) are computed once.
class ReflectanceMapCache {
 public:
  explicit ReflectanceMapCache(size_t capacity = 64) : capacity_(capacity) {}
  std::shared_ptr<const ReflectanceMap> Get(const EnvironmentMap& env, const Brdf& brdf, const Mat3& cam_from_world,
                                            const ReflectanceMapOptions& options);
  size_t hits() const { return hits_; }
  size_t misses() const { return misses_; }

 private:
  size_t capacity_;
  std::mutex mutex_;
  std::list<std::pair<std::string, std::shared_ptr<const ReflectanceMap>>> lru_;
  std::unordered_map<std::string, decltype(lru_)::iterator> index_;
  size_t hits_ = 0, misses_ = 0;
};

}  // namespace reflpose
