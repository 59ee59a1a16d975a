// Ground-truth correspondences, RM layouts, pair directories, scene specs, neural BRDFs.
#include <gtest/gtest.h>
#include <tbb/parallel_for.h>
#include <unistd.h>

#include <cmath>
#include <cstdio>
#include <dirent.h>
#include <fstream>

#include "reflpose/core/reflection.h"
#include "reflpose/core/rotation.h"
#include "reflpose/render/brdf.h"
#include "reflpose/render/pair_io.h"
#include "reflpose/render/reflectance_map.h"
#include "reflpose/render/scene_spec.h"
#include "reflpose/render/test_util.h"

namespace reflpose {
namespace {

using nlohmann::json;

PairRender RenderBumpyPair(Scene* out_scene = nullptr) {
  PrimitiveOptions po = RandomPrimitive(42, 64);
  po.type = PrimitiveType::kTorus;  // self-occluding: exercises the visibility test
  po.bumps.count = 6;
  auto mesh = std::make_shared<TriangleMesh>(MakePrimitive(po));
  ProceduralEnvOptions eo;
  eo.seed = 2;
  auto env = MakeProceduralEnvironmentMap(eo);
  auto brdf = std::make_shared<ConductorBrdf>(Vec3(0.9, 0.9, 0.9), 0.2);
  const Mat3 R1 = test::RandomRotation(31);
  const Mat3 R21 = EulerZXZToRotation<double>(DegToRad(20.0), DegToRad(35.0), DegToRad(-50.0));
  Scene s = test::MakeScene(mesh, env, brdf, R1, R21.transpose() * R1, 96);
  s.options.rm.resolution = 48;
  s.options.rm.brdf_samples = s.options.rm.env_samples = 8;
  s.options.max_pixel_corrs = 100000;
  PairRender pr = RenderPair(s);
  if (out_scene) *out_scene = s;
  return pr;
}

TEST(GroundTruth, CorrespondencesReprojectExactlyAndNormalsAgree) {
  Scene s;
  const PairRender pr = RenderBumpyPair(&s);
  const auto& c = pr.corrs;
  ASSERT_GT(c.pixel_normal.size(), 500u);
  ASSERT_EQ(c.pixel_normal.size(), c.points_world.size());
  double max_reproj = 0, max_normal = 0, max_3d = 0;
  for (size_t i = 0; i < c.pixel_normal.size(); ++i) {
    const PixelNormalCorr& p = c.pixel_normal[i];
    const Vec3 X = c.points_world[i];
    const Vec3 q1 = s.camera1.Project(X), q2 = s.camera2.Project(X);
    max_reproj = std::max({max_reproj, (q1.head<2>() - p.uv1).norm(), (q2.head<2>() - p.uv2).norm()});
    // Camera-frame points: x1 = R21 x2 (t21 = 0: both cameras look at the world origin).
    const Vec3 x1((p.uv1.x() - s.camera1.cu) / s.camera1.scale, (p.uv1.y() - s.camera1.cv) / s.camera1.scale, q1.z());
    const Vec3 x2((p.uv2.x() - s.camera2.cu) / s.camera2.scale, (p.uv2.y() - s.camera2.cv) / s.camera2.scale, q2.z());
    max_3d = std::max(max_3d, (x1 - pr.R21 * x2).norm());
    max_normal = std::max(max_normal, (p.n1 - pr.R21 * p.n2).norm());
    EXPECT_LT(p.n1.z(), 0.0);
    EXPECT_LT(p.n2.z(), 0.0);
    EXPECT_NEAR(p.n1.norm(), 1.0, 1e-12);
  }
  std::printf("[ gt ] %zu pixel corrs: max reprojection %.1e px, max |x1 - R21 x2| %.1e, max |n1 - R21 n2| %.1e\n",
              c.pixel_normal.size(), max_reproj, max_3d, max_normal);
  EXPECT_LT(max_reproj, 1e-6);
  EXPECT_LT(max_3d, 1e-6);
  EXPECT_LT(max_normal, 1e-12);
  // The orthographic pixel constraint of CONVENTIONS.md (centred on each set's mean).
  const EulerZXZ e = RotationToEulerZXZ(pr.R21);
  Vec2 m1 = Vec2::Zero(), m2 = Vec2::Zero();
  for (const auto& p : c.pixel_normal) m1 += p.uv1, m2 += p.uv2;
  m1 /= c.pixel_normal.size();
  m2 /= c.pixel_normal.size();
  double max_pc = 0;
  for (const auto& p : c.pixel_normal) {
    const Vec2 a = p.uv1 - m1, b = p.uv2 - m2;
    max_pc = std::max(max_pc, std::abs(a.x() * std::cos(e.phi) + a.y() * std::sin(e.phi) -
                                       b.x() * std::cos(e.theta) - b.y() * std::sin(e.theta)));
  }
  EXPECT_LT(max_pc, 1e-6);
  // Normal maps agree with the correspondences where fully covered (supersampled average).
  int checked = 0;
  for (const auto& p : c.pixel_normal) {
    const int x = int(p.uv1.x()), y = int(p.uv1.y());
    if (pr.view1.coverage.at(x, y) < 1.0f) continue;
    const Vec3 n(pr.view1.normal.at(x, y, 0), pr.view1.normal.at(x, y, 1), pr.view1.normal.at(x, y, 2));
    EXPECT_GT(n.dot(p.n1), 0.95);
    ++checked;
  }
  EXPECT_GT(checked, 300);
}

TEST(GroundTruth, ReflectionCorrespondencesSeeTheSameWorldDirection) {
  const PairRender pr = RenderBumpyPair();
  ASSERT_GT(pr.corrs.reflection.size(), 200u);
  double max_err = 0;
  for (const auto& r : pr.corrs.reflection) {
    max_err = std::max(max_err, (Reflect(r.n1) - pr.R21 * Reflect(r.n2)).norm());
    EXPECT_LT(r.n1.z(), 0.0);
    EXPECT_LT(r.n2.z(), 0.0);
  }
  std::printf("[ gt ] %zu reflection corrs: max |refl(n1) - R21 refl(n2)| %.1e\n", pr.corrs.reflection.size(), max_err);
  EXPECT_LT(max_err, 1e-12);
}

TEST(ReflectanceMapLayouts, DiskMappingsRoundTrip) {
  Rng rng(3);
  for (int i = 0; i < 1000; ++i) {
    const double r = 0.999 * std::sqrt(rng.Uniform()), p = rng.Uniform(0, 2 * kPi);
    const Vec2 ab(r * std::cos(p), r * std::sin(p));
    EXPECT_LT((DiskFromReflection(ReflectionFromDisk(ab.x(), ab.y())) - ab).norm(), 1e-9);
    // A normal at angle alpha from omega_o reflects to radius 2 alpha / pi.
    const Vec3 n = NormalFromDisk(ab.x(), ab.y());
    const double alpha = AngleBetween(n, OmegaO());
    EXPECT_NEAR(DiskFromReflection(Reflect(n)).norm(), 2 * alpha / kPi, 1e-9);
  }
}

TEST(ReflectanceMapLayouts, NormalAndReflectionImagesAgree) {
  ProceduralEnvOptions eo;
  eo.kind = ProceduralKind::kBlobs;
  eo.min_stops = eo.max_stops = 8;
  auto env = MakeProceduralEnvironmentMap(eo);
  LambertBrdf brdf(Vec3::Constant(0.5));
  ReflectanceMapOptions o;
  o.resolution = 64;
  const ReflectanceMap rm = ReflectanceMap::Compute(*env, brdf, test::RandomRotation(4), o);
  const Image nimg = rm.ToImage(RmLayout::kNormal, 128), rimg = rm.ToImage(RmLayout::kReflection, 128);
  // Resample the reflection image at each normal-layout pixel's reflected direction.
  double max_rel = 0;
  for (int i = 8; i < 120; i += 4)
    for (int j = 8; j < 120; j += 4) {
      const Vec2 ab = DiskOfPixel(i, j, 128);
      if (ab.norm() > 0.9) continue;
      const Vec2 q = DiskFromReflection(Reflect(NormalFromDisk(ab.x(), ab.y())));
      const int jj = std::clamp(int((q.x() + 1) * 64), 0, 127), ii = std::clamp(int((q.y() + 1) * 64), 0, 127);
      const double a = nimg.at(j, i, 1), b = rimg.at(jj, ii, 1);
      max_rel = std::max(max_rel, std::abs(a - b) / a);
    }
  EXPECT_LT(max_rel, 0.05);  // nearest-pixel resampling of a smooth diffuse map
}

std::string MakeTempDir(const std::string& tag) {
  std::string t = ::testing::TempDir() + "/render_test_" + tag + "_XXXXXX";
  std::vector<char> buf(t.begin(), t.end());
  buf.push_back('\0');
  if (!mkdtemp(buf.data())) throw std::runtime_error("mkdtemp failed");
  return buf.data();
}

TEST(PairDirectory, WriteThenReadGroundTruth) {
  Scene s;
  const PairRender pr = RenderBumpyPair(&s);
  const std::string dir = MakeTempDir("pair");
  WritePairDirectory(dir, s, pr);
  ASSERT_TRUE(PairIsComplete(dir));
  const GroundTruthPair g = ReadGroundTruthPair(dir);
  EXPECT_LT((g.R21 - pr.R21).norm(), 1e-12);
  ASSERT_TRUE(g.corrs.has_value());
  EXPECT_EQ(g.corrs->pixel_normal.size(), pr.corrs.pixel_normal.size());
  EXPECT_EQ(g.corrs->reflection.size(), pr.corrs.reflection.size());
  EXPECT_EQ(g.normal1.width, 96);
  EXPECT_EQ(g.mask2.height, 96);
  for (const char* f : {"view1.exr", "view2.png", "depth1.exr", "rm1_normal.exr", "rm2_reflection.exr"})
    EXPECT_TRUE(std::ifstream(dir + "/" + f).good()) << f;
  const Image n1 = ReadExr(dir + "/normal1.exr");
  EXPECT_EQ(n1.data, pr.view1.normal.data);
  // Everything the feature-network training needs comes back from ReadGroundTruthPair.
  EXPECT_EQ(g.view1.data, pr.view1.radiance.data);
  ASSERT_EQ(g.depth1.channels, 1);
  EXPECT_EQ(g.depth1.data, pr.view1.depth.data);
  EXPECT_EQ(g.depth2.data, pr.view2.depth.data);
  EXPECT_EQ(g.rm1_reflection.width, 128);
  EXPECT_EQ(g.rm2_reflection.width, 128);
  EXPECT_EQ(g.rm1_normal.width, 128);
  EXPECT_EQ(g.dense12.data, pr.corrs.dense12.data);
  EXPECT_EQ(g.dense21.data, pr.corrs.dense21.data);
  // Dense maps: every listed pixel correspondence is in dense12 (float precision); the
  // dense maps hold at least as many valid pixels; 1->2->1 returns to the pixel centre.
  int valid12 = 0, roundtrip = 0;
  double max_rt = 0.0;
  for (int y = 0; y < 96; ++y)
    for (int x = 0; x < 96; ++x) {
      if (g.dense12.at(x, y, 2) != 1.0f) continue;
      ++valid12;
      // Object pixels only: the correspondence needs coverage in both views.
      EXPECT_GT(g.mask1.at(x, y), 0.5f);
      const int x2 = int(g.dense12.at(x, y, 0)), y2 = int(g.dense12.at(x, y, 1));
      if (g.dense21.at(x2, y2, 2) != 1.0f) continue;
      // Going back from the nearest view-2 pixel centre lands within ~1 px of (x, y).
      max_rt = std::max(max_rt, std::hypot(g.dense21.at(x2, y2, 0) - (x + 0.5), g.dense21.at(x2, y2, 1) - (y + 0.5)));
      ++roundtrip;
    }
  EXPECT_GE(valid12, int(pr.corrs.pixel_normal.size()));
  EXPECT_GT(roundtrip, valid12 * 9 / 10);
  EXPECT_LT(max_rt, 3.0);
  for (const PixelNormalCorr& c : g.corrs->pixel_normal) {
    const int x = int(c.uv1.x()), y = int(c.uv1.y());
    ASSERT_EQ(g.dense12.at(x, y, 2), 1.0f);
    EXPECT_NEAR(g.dense12.at(x, y, 0), c.uv2.x(), 1e-4);
    EXPECT_NEAR(g.dense12.at(x, y, 1), c.uv2.y(), 1e-4);
  }
  // rm_corr12: positions in rm2_reflection that see the same world direction.
  ASSERT_EQ(g.rm_corr12.width, 128);
  double max_dir = 0.0;
  int inside = 0;
  for (int i = 0; i < 128; ++i)
    for (int j = 0; j < 128; ++j) {
      if (g.rm_corr12.at(j, i, 2) != 1.0f) continue;
      ++inside;
      const Vec2 ab1 = DiskOfPixel(i, j, 128);
      const Vec2 ab2(2.0 * g.rm_corr12.at(j, i, 0) / 128 - 1.0, 2.0 * g.rm_corr12.at(j, i, 1) / 128 - 1.0);
      const Vec3 l1 = ReflectionFromDisk(ab1.x(), ab1.y()), l2 = ReflectionFromDisk(ab2.x(), ab2.y());
      max_dir = std::max(max_dir, (l1 - pr.R21 * l2).norm());
    }
  EXPECT_GT(inside, 12000);  // pi 64^2 ~ 12868 texels inside the disk
  EXPECT_LT(max_dir, 1e-4);
}

// ---- Scene specs ------------------------------------------------------------------------------

json GoodSpec() {
  return json{{"resolution", 32},
              {"R1", MatrixToJson(Mat3::Identity())},
              {"euler_zxz_deg", {10, 30, -20}},
              {"shape", {{"primitive", "ellipsoid"}, {"resolution", 24}}},
              {"environment", {{"procedural", "sky"}, {"seed", 1}, {"width", 64}}},
              {"material", {{"type", "conductor"}, {"color", {0.9, 0.8, 0.7}}, {"roughness", 0.2}}},
              {"options", {{"rm_resolution", 16}, {"rm_brdf_samples", 4}, {"rm_env_samples", 4}}}};
}

std::string SpecError(const json& spec) {
  try {
    SceneFromSpec(spec, SpecContext{});
  } catch (const std::runtime_error& e) {
    return e.what();
  }
  return "";
}

TEST(SceneSpec, GoodSpecBuildsAndRenders) {
  const Scene s = SceneFromSpec(GoodSpec(), SpecContext{});
  const PairRender pr = RenderPair(s);
  EXPECT_EQ(pr.view1.radiance.width, 32);
  EXPECT_LT(RotationErrorDeg(pr.R21, EulerZXZToRotation<double>(DegToRad(10.), DegToRad(30.), DegToRad(-20.))), 1e-9);
}

TEST(SceneSpec, BadSpecsFailWithClearMessages) {
  json s = GoodSpec();
  s["shape"] = {{"mesh", "no/such/mesh.obj"}};
  EXPECT_NE(SpecError(s).find("unknown mesh path 'no/such/mesh.obj'"), std::string::npos) << SpecError(s);

  const std::string dir = MakeTempDir("spec");
  std::ofstream(dir + "/broken.hdr") << "#?RADIANCE\nFORMAT=32-bit_rle_rgbe\n\n-Y 10 +X 20\nxx";
  s = GoodSpec();
  s["environment"] = {{"file", dir + "/broken.hdr"}};
  EXPECT_NE(SpecError(s).find("unreadable environment map"), std::string::npos) << SpecError(s);

  s = GoodSpec();
  s["R1"] = {{1, 0, 0}, {0, 1, 0}, {0, 0.5, 1}};
  EXPECT_NE(SpecError(s).find("R1 is not a rotation matrix"), std::string::npos) << SpecError(s);
  s["R1"] = {{1, 0, 0}, {0, 1, 0}, {0, 0, -1}};  // det -1
  EXPECT_NE(SpecError(s).find("not a rotation"), std::string::npos) << SpecError(s);

  s = GoodSpec();
  s["resolution"] = 0;
  EXPECT_NE(SpecError(s).find("resolution must be"), std::string::npos) << SpecError(s);

  s = GoodSpec();
  s["material"]["type"] = "velvet";
  EXPECT_NE(SpecError(s).find("unknown material.type"), std::string::npos);
  s = GoodSpec();
  s.erase("R1");
  EXPECT_NE(SpecError(s).find("missing R1"), std::string::npos);

  // Values that used to pass: a ray-tracer abort, wrapped integers, ignored wrong types.
  s = GoodSpec();
  s["pixels_per_unit"] = 1e-20;
  EXPECT_NE(SpecError(s).find("pixels_per_unit must be in"), std::string::npos) << SpecError(s);
  s = GoodSpec();
  s["resolution"] = 4294967328.0;  // a double: not an integer
  EXPECT_NE(SpecError(s).find("resolution must be"), std::string::npos) << SpecError(s);
  s["resolution"] = uint64_t(4294967328ull);  // 2^32 + 32 would wrap to 32
  EXPECT_NE(SpecError(s).find("resolution must be in [1, 8192]"), std::string::npos) << SpecError(s);
  s = GoodSpec();
  s["shape"]["resolution"] = int64_t(4294967320ll);
  EXPECT_NE(SpecError(s).find("shape.resolution is out of the integer range"), std::string::npos) << SpecError(s);
  s = GoodSpec();
  s["shape"]["bumps"] = "x";
  EXPECT_NE(SpecError(s).find("shape.bumps must be an object"), std::string::npos) << SpecError(s);
  s = GoodSpec();
  s["euler_zxz_deg"] = {"a", 1, 2};
  EXPECT_NE(SpecError(s).find("euler_zxz_deg must be"), std::string::npos) << SpecError(s);
}

TEST(SceneSpec, CompoundShapeBuildsRendersAndRejectsBadParts) {
  json s = GoodSpec();
  s["shape"] = {{"compound",
                 {{{"primitive", "rounded_box"}, {"size", {1.0, 0.5, 0.4}}, {"scale", 1.0}},
                  {{"primitive", "torus"}, {"scale", 0.5}, {"offset", {0.0, 0.0, 0.6}},
                   {"part_rotation", {{1, 0, 0}, {0, 0, -1}, {0, 1, 0}}}}}}};
  const Scene scene = SceneFromSpec(s, SpecContext{});
  const PairRender pr = RenderPair(scene);
  int covered = 0;
  for (float v : pr.view1.coverage.data) covered += v > 0.5f;
  EXPECT_GT(covered, 50);
  // The union: both parts' triangles, inside the unit sphere, unit normals.
  PrimitiveOptions box, torus;
  box.type = PrimitiveType::kRoundedBox;
  torus.type = PrimitiveType::kTorus;
  const TriangleMesh b = MakePrimitive(box), t = MakePrimitive(torus);
  const TriangleMesh u = MakeCompound({{box, 1.0, Mat3::Identity(), Vec3::Zero()}, {torus, 0.5, Mat3::Identity(), Vec3(0.0, 0.0, 0.6)}});
  EXPECT_EQ(u.triangles.size(), b.triangles.size() + t.triangles.size());
  EXPECT_NEAR(u.MaxRadius(), 1.0, 1e-5);
  for (const Vec3f& n : u.normals) ASSERT_NEAR(n.norm(), 1.0f, 1e-4f);
  EXPECT_THROW(MakeCompound({}), std::invalid_argument);
  s["shape"] = {{"compound", json::array()}};
  EXPECT_NE(SpecError(s).find("shape.compound must be a non-empty array"), std::string::npos) << SpecError(s);
  s["shape"] = {{"compound", {{{"primitive", "torus"}, {"scale", -1.0}}}}};
  EXPECT_NE(SpecError(s).find("shape.compound[0].scale must be > 0"), std::string::npos) << SpecError(s);
  s["shape"] = {{"compound", {{{"primitive", "cone"}}}}};
  EXPECT_NE(SpecError(s).find("cone"), std::string::npos) << SpecError(s);
}

TEST(SceneSpec, AnOpeningShowsTheShellsInsideWithFacingNormals) {
  // R1 = identity: the camera looks along +z, so an opening in direction -z faces it.
  json closed = GoodSpec();
  closed["resolution"] = 48;
  closed["shape"] = {{"primitive", "ellipsoid"}, {"size", {1.0, 1.0, 1.0}}, {"resolution", 48}};
  json open = closed;
  open["shape"]["openings"] = {{{"direction", {0.0, 0.0, -1.0}}, {"radius", 0.6}}};
  const PairRender a = RenderPair(SceneFromSpec(closed, SpecContext{}));
  const PairRender b = RenderPair(SceneFromSpec(open, SpecContext{}));
  const int c = 24;
  // Through the opening the ray meets the far wall from inside: about 2 units deeper.
  EXPECT_NEAR(b.view1.depth.at(c, c, 0) - a.view1.depth.at(c, c, 0), 2.0, 0.1);
  // Its shading normal is the flipped (inward) one, facing the camera like the closed front's.
  EXPECT_LT(b.view1.normal.at(c, c, 2), -0.95f);
  EXPECT_LT(a.view1.normal.at(c, c, 2), -0.95f);
  // The silhouette stays the sphere's: the opening is inside it, the far wall covers it.
  EXPECT_GT(b.view1.coverage.at(c, c, 0), 0.99f);
  // An opening facing away changes nothing the camera sees in the middle.
  json back = closed;
  back["shape"]["openings"] = {{{"direction", {0.0, 0.0, 1.0}}, {"radius", 0.6}}};
  const PairRender d = RenderPair(SceneFromSpec(back, SpecContext{}));
  EXPECT_NEAR(d.view1.depth.at(c, c, 0), a.view1.depth.at(c, c, 0), 1e-6);
  // The cut itself: the support point's neighbourhood goes, the rest stays.
  PrimitiveOptions sphere;
  sphere.size = Vec3::Ones();
  TriangleMesh m = MakePrimitive(sphere);
  const size_t n = m.triangles.size();
  CutOpenings(&m, {{Vec3(0.0, 0.0, -1.0), 0.6}});
  EXPECT_LT(m.triangles.size(), n);
  EXPECT_GT(m.triangles.size(), n * 8 / 10);  // a cap of radius 0.6 on the unit sphere: ~9% of the area
  EXPECT_THROW(CutOpenings(&m, {{Vec3::Zero(), 0.5}}), std::invalid_argument);
  EXPECT_THROW(CutOpenings(&m, {{Vec3::UnitX(), 5.0}}), std::runtime_error);
  open["shape"]["openings"] = {{{"direction", {0.0, 0.0, 0.0}}, {"radius", 0.6}}};
  EXPECT_NE(SpecError(open).find("shape.openings[0].direction must be non-zero"), std::string::npos) << SpecError(open);
  open["shape"]["openings"] = {{{"direction", {0.0, 0.0, 1.0}}, {"radius", 3.0}}};
  EXPECT_NE(SpecError(open).find("remove every triangle"), std::string::npos) << SpecError(open);
  open["shape"]["openings"] = 1;
  EXPECT_NE(SpecError(open).find("shape.openings must be an array"), std::string::npos) << SpecError(open);
}

TEST(SceneSpec, ReadsRealAssetsFromDebianPackages) {
  const std::string hdr = "/usr/share/blender/datafiles/studiolights/world/forest.exr";
  const std::string obj = "/usr/share/glmark2/models/bunny.obj";
  if (!std::ifstream(hdr) || !std::ifstream(obj)) GTEST_SKIP() << "blender-data / glmark2-data not installed";
  json s = GoodSpec();
  s["shape"] = {{"mesh", obj}};
  s["environment"] = {{"file", hdr}, {"rotation_z_rad", 0.5}};
  const Scene sc = SceneFromSpec(s, SpecContext{});
  EXPECT_NEAR(sc.mesh->MaxRadius(), 1.0, 1e-5);
  EXPECT_GT(sc.env->DynamicRangeStops(), 5.0);
  const PairRender pr = RenderPair(sc);
  EXPECT_GT(pr.corrs.pixel_normal.size(), 50u);
}

// ---- Neural BRDFs (need ../shared) --------------------------------------------------------

TEST(NeuralBrdf, AlbedoNeverExceedsOneAfterClamp) {
  if (!test::SharedAssetsPresent()) GTEST_SKIP() << "/work/shared/assets not present";
  std::vector<std::string> files;
  for (const char* sub : {"merl_nbrdf", "rgl_nbrdf", "nielsen_nbrdf"}) {
    const std::string d = std::string("/work/shared/assets/brdf/") + sub;
    if (DIR* dir = opendir(d.c_str())) {
      while (dirent* e = readdir(dir)) {
        const std::string n = e->d_name;
        if (n.size() > 4 && n.substr(n.size() - 4) == ".f32") files.push_back(d + "/" + n);
      }
      closedir(dir);
    }
  }
  ASSERT_GT(files.size(), 100u);
  std::vector<double> raw(files.size()), clamped(files.size());
  tbb::parallel_for(size_t(0), files.size(), [&](size_t i) {
    const NeuralBrdf b(files[i]);
    raw[i] = b.max_raw_albedo();
    double m = 0;
    for (double t : {10.0, 40.0, 70.0}) {
      const Vec3 wo(std::sin(DegToRad(t)), 0, std::cos(DegToRad(t)));
      m = std::max(m, DirectionalAlbedo(b, wo, 4096, 99).maxCoeff());
    }
    clamped[i] = m;
  });
  int over = 0;
  double worst = 0;
  for (size_t i = 0; i < files.size(); ++i) {
    if (raw[i] > 1.0) ++over;
    worst = std::max(worst, clamped[i]);
  }
  std::printf("[ neural ] %zu BRDFs, %d with raw max albedo > 1 (clamped), max albedo after clamp %.3f\n",
              files.size(), over, worst);
  EXPECT_LE(worst, 1.05);  // independent re-estimate (different samples) of a clamped value of 1
}

TEST(NeuralBrdf, ChromeMatchesFormatReference) {
  const std::string p = "/work/shared/assets/brdf/merl_nbrdf/chrome.f32";
  if (!std::ifstream(p)) GTEST_SKIP() << p << " not present";
  const NeuralBrdf b(p, false);
  const double peak = b.EvalRusinkiewicz(0.0, DegToRad(30.0), DegToRad(90.0)).mean();
  const double off = b.EvalRusinkiewicz(DegToRad(10.0), DegToRad(30.0), DegToRad(90.0)).mean();
  std::printf("[ neural ] chrome theta_h=0: %.1f, theta_h=10deg: %.3f\n", peak, off);
  EXPECT_GT(peak, 300.0);
  EXPECT_LT(peak, 1300.0);
  EXPECT_LT(off, peak / 10);
}

TEST(NeuralBrdf, BadFileThrows) {
  EXPECT_THROW(NeuralBrdf("/nonexistent.f32"), std::runtime_error);
  const std::string dir = MakeTempDir("nbrdf");
  std::ofstream(dir + "/short.f32") << "abc";
  EXPECT_THROW(NeuralBrdf(dir + "/short.f32"), std::runtime_error);
}

}  // namespace
}  // namespace reflpose
