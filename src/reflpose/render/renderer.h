// Two-view rendering of one scene through reflectance maps (the paper's image formation
// model: distant light, no shadows), plus ground-truth correspondences.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "reflpose/core/types.h"
#include "reflpose/io/image_io.h"
#include "reflpose/render/brdf.h"
#include "reflpose/render/camera.h"
#include "reflpose/render/environment.h"
#include "reflpose/render/reflectance_map.h"
#include "reflpose/render/shape.h"

namespace reflpose {

enum class ShadingMode {
  kReflectanceMap,  // radiance = E_k(n) looked up per sample (paper model, default)
  kOcclusion,       // per-sample integration of eq. (6) with shadow rays (self-occlusion)
};

struct RenderOptions {
  int supersampling = 2;           // samples per pixel per axis (n x n jittered-grid)
  ReflectanceMapOptions rm;        // reflectance-map grid and sampling
  ShadingMode shading = ShadingMode::kReflectanceMap;
  int occlusion_samples = 64;      // per-pixel samples per strategy, kOcclusion only
  // One-bounce interreflection (kReflectanceMap only): per pixel sample, interreflection_samples
  // secondary rays drawn from the glossy lobe; where one hits the object, the environment
  // radiance of that direction is replaced by the hit point's RM radiance (docs/render.md).
  bool interreflection = false;
  int interreflection_samples = 4;  // secondary rays per pixel sample, >= 1
  double exposure_stops = 0.0;     // radiance *= 2^exposure (applied to EXR and PNG)
  double noise_sigma = 0.0;        // additive Gaussian sensor noise, std relative to mean object radiance
  double png_white = 0.0;          // PNG tone map: radiance/white then sRGB; <= 0: auto (99th pct on object)
  int max_pixel_corrs = 4000;      // cap on ground-truth pixel correspondences (random subset)
  int reflection_corr_grid = 32;   // RM grid side for reflection correspondences
  uint64_t seed = 0;               // jitter, noise, subsets
  void Check() const;
};

// One rendered view.
struct ViewImages {
  Image radiance;     // RGB linear, premultiplied by coverage, background 0
  Image normal;       // RGB = unit camera-frame normal (n_z < 0), background 0
  Image depth;        // 1 channel camera-frame z of the surface [world units], background 0
  Image coverage;     // 1 channel soft mask in [0, 1]
  std::shared_ptr<const ReflectanceMap> rm;
};

// Everything a pair needs. The mesh lives in world coordinates (unit sphere).
struct Scene {
  std::shared_ptr<TriangleMesh> mesh;
  std::shared_ptr<EnvironmentMap> env;
  std::shared_ptr<Brdf> brdf;
  OrthoCamera camera1, camera2;  // R1, R2, shared resolution and scale
  RenderOptions options;
  std::string description_json = "{}";  // spec/metadata copied into gt.json ("scene")
  void Check() const;
};

struct GroundTruthCorrespondences {
  // Pixel centres of view 1 that see a point also visible (depth-consistent) in view 2,
  // the exact projection in view 2 and both normals of that point.
  std::vector<PixelNormalCorr> pixel_normal;
  std::vector<Vec3> points_world;  // the surface points
  // RM texel normals n1 (reflection-correspondence grid) and n2 = refl^-1(R21^T refl(n1)).
  std::vector<ReflectionCorr> reflection;
  // Dense maps, W x H x 3: at every pixel centre of view 1 (dense12) / view 2 (dense21)
  // whose surface point is visible and depth-consistent in the other view, (u, v, 1) =
  // its exact projection there [px, pixel centres at +0.5]; (0, 0, 0) elsewhere. Not
  // subsampled (pixel_normal above is the capped list of dense12's valid pixels).
  Image dense12, dense21;
};

struct PairRender {
  ViewImages view1, view2;
  GroundTruthCorrespondences corrs;
  Mat3 R1, R2, R21;
};

// Renders one view: ray casting with supersampling and RM shading.
ViewImages RenderView(const RayCaster& caster, const OrthoCamera& camera, const EnvironmentMap& env,
                      const Brdf& brdf, const RenderOptions& options, std::shared_ptr<const ReflectanceMap> rm,
                      uint64_t seed);

// Renders both views and the ground truth. cache may be null.
PairRender RenderPair(const Scene& scene, ReflectanceMapCache* cache = nullptr);

// Ground truth: pixel/3D and reflection correspondences (tolerance: depth consistency).
GroundTruthCorrespondences ComputeCorrespondences(const RayCaster& caster, const OrthoCamera& c1,
                                                  const OrthoCamera& c2, const RenderOptions& options);

// Reflection-layout RM correspondence map for RM images of side `size`: at every pixel of
// view 1's reflection-layout RM inside the disk, (x, y, 1) = the position [px, centres at
// +0.5] in view 2's reflection-layout RM that sees the same world direction,
// l2 = R21^T l1 (a bijection of the disk); (0, 0, 0) outside the disk.
Image ReflectionLayoutCorrespondenceMap(const Mat3& R21, int size);

// Exposure, noise (seeded) on a radiance image (in place).
void ApplySensor(Image* radiance, const Image& coverage, const RenderOptions& options, uint64_t seed);
// Tone-mapped 8-bit-ready image (values in [0,1], linear; WritePng applies sRGB).
Image ToneMap(const Image& radiance, const Image& coverage, double white);

}  // namespace reflpose
