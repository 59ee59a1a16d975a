// One-bounce interreflection (options.interreflection): it changes exactly the pixels
// whose reflected ray hits the object, and nothing on a convex object.
#include <gtest/gtest.h>

#include <cstdio>

#include "reflpose/core/reflection.h"
#include "reflpose/render/renderer.h"
#include "reflpose/render/test_util.h"

namespace reflpose {
namespace {

Scene InterreflectionScene(std::shared_ptr<TriangleMesh> mesh, double roughness) {
  ProceduralEnvOptions eo;
  eo.kind = ProceduralKind::kMixed;
  eo.seed = 5;
  auto env = MakeProceduralEnvironmentMap(eo, test::RandomRotation(40));
  auto brdf = std::make_shared<ConductorBrdf>(Vec3(0.95, 0.9, 0.85), roughness);
  Scene s = test::MakeScene(std::move(mesh), env, brdf, test::RandomRotation(41), test::RandomRotation(42), 96);
  s.options.supersampling = 1;  // one primary ray per pixel: the test re-casts it
  s.options.rm.resolution = 48;
  s.options.rm.brdf_samples = s.options.rm.env_samples = 8;
  return s;
}

TEST(Interreflection, ChangesOnlyPixelsWhoseReflectedRayHitsTheObject) {
  PrimitiveOptions po;
  po.type = PrimitiveType::kTorus;  // the inner side of the tube reflects the other side
  po.size = Vec3::Ones();
  po.minor_radius = 0.45;
  po.resolution = 96;
  auto mesh = std::make_shared<TriangleMesh>(MakePrimitive(po));
  Scene s = InterreflectionScene(mesh, 0.0);  // mirror: the lobe is the reflected ray
  const PairRender off = RenderPair(s);
  s.options.interreflection = true;
  const PairRender on = RenderPair(s);
  // Independent mirror rays: from each pixel's surface point along refl(view) about its normal.
  RayCaster caster(*mesh);
  const OrthoCamera& cam = s.camera1;
  const Mat3 Rt = cam.cam_from_world.transpose();
  int object = 0, hits = 0, changed = 0, changed_without_hit = 0, hit_unchanged = 0;
  for (int y = 0; y < 96; ++y)
    for (int x = 0; x < 96; ++x) {
      Vec3 o, d;
      cam.Ray(x + 0.5, y + 0.5, -8.0, &o, &d);
      const Hit h = caster.Intersect(o, d);
      if (h.prim < 0) continue;
      ++object;
      const Vec3 n_cam(off.view1.normal.at(x, y, 0), off.view1.normal.at(x, y, 1), off.view1.normal.at(x, y, 2));
      const Vec3 n = Rt * n_cam.normalized(), wo = -d;
      const Vec3 r = 2.0 * wo.dot(n) * n - wo;
      const Vec3 ng = caster.GeometricNormal(h);
      const Vec3 origin = caster.Position(h) + 1e-4 * (ng.dot(wo) > 0 ? ng : Vec3(-ng));
      const bool hit = caster.Intersect(origin, r).prim >= 0;
      bool diff = false;
      for (int k = 0; k < 3; ++k) diff = diff || on.view1.radiance.at(x, y, k) != off.view1.radiance.at(x, y, k);
      hits += hit;
      changed += diff;
      changed_without_hit += diff && !hit;
      hit_unchanged += hit && !diff;
    }
  std::printf("[ interreflection ] %d object pixels, %d mirror rays hit, %d changed, %d changed without a hit, "
              "%d hit but unchanged\n", object, hits, changed, changed_without_hit, hit_unchanged);
  ASSERT_GT(object, 2000);
  EXPECT_GT(hits, object / 50);  // the test is meaningful: the torus sees itself
  // Sampled lobe directions deviate from the mirror ray by ~1e-4 rad (alpha = 1e-4): only
  // rays grazing a silhouette can disagree.
  EXPECT_LE(changed_without_hit, std::max(2, object / 500));
  EXPECT_LE(hit_unchanged, std::max(2, object / 500));
  // Geometry and masks never change.
  EXPECT_EQ(on.view1.normal.data, off.view1.normal.data);
  EXPECT_EQ(on.view1.coverage.data, off.view1.coverage.data);
}

TEST(Interreflection, ConvexObjectIsUnchanged) {
  // No secondary ray from a convex surface can hit it again, whatever the lobe.
  Scene s = InterreflectionScene(test::UnitSphere(64), 0.5);
  s.options.supersampling = 2;
  const PairRender off = RenderPair(s);
  s.options.interreflection = true;
  s.options.interreflection_samples = 8;
  const PairRender on = RenderPair(s);
  EXPECT_EQ(on.view1.radiance.data, off.view1.radiance.data);
  EXPECT_EQ(on.view2.radiance.data, off.view2.radiance.data);
}

TEST(Interreflection, OptionsAreChecked) {
  RenderOptions o;
  o.interreflection = true;
  o.shading = ShadingMode::kOcclusion;
  EXPECT_THROW(o.Check(), std::runtime_error);
  o.shading = ShadingMode::kReflectanceMap;
  o.interreflection_samples = 0;
  EXPECT_THROW(o.Check(), std::runtime_error);
}

}  // namespace
}  // namespace reflpose
