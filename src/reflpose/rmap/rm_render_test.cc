// The RM estimated from a rendered view's ground-truth normals and image against the
// renderer's own ground-truth RM, where observed (issue 4 acceptance; prints the error).
#include <gtest/gtest.h>

#include <cstdio>
#include <nlohmann/json.hpp>

#include "reflpose/rmap/estimate.h"
#include "reflpose/render/renderer.h"
#include "reflpose/render/scene_spec.h"

namespace reflpose {
namespace {

TEST(RmRender, EstimatedMapMatchesRenderedGroundTruth) {
  for (const char* material : {R"({"type": "conductor", "color": [0.9, 0.7, 0.5], "roughness": 0.3})",
                               R"({"type": "dielectric", "color": [0.6, 0.2, 0.2], "roughness": 0.2})"}) {
    nlohmann::json spec = {
        {"resolution", 160},
        {"R1", {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}},
        {"euler_zxz_deg", {20, 30, -10}},
        {"shape", {{"primitive", "ellipsoid"}, {"size", {1, 1, 1}}, {"resolution", 96}}},
        {"environment", {{"procedural", "sky"}, {"seed", 3}, {"width", 256}}},
        {"material", nlohmann::json::parse(material)},
        {"options", {{"supersampling", 2}, {"rm_resolution", 96}, {"rm_brdf_samples", 32}, {"rm_env_samples", 32}}}};
    const Scene scene = SceneFromSpec(spec, SpecContext{});
    const PairRender pr = RenderPair(scene);
    Image mask = pr.view1.coverage;
    for (float& v : mask.data) v = v > 0.99f ? 1.0f : 0.0f;  // interior pixels only
    const RmGrid est = EstimateRm(pr.view1.normal, pr.view1.radiance, mask);
    double err = 0.0, ref = 0.0;
    int n = 0;
    for (int i = 0; i < est.size(); ++i) {
      for (int j = 0; j < est.size(); ++j) {
        if (!est.InDisk(i, j) || est.confidence.at(j, i) < 0.6) continue;
        const Vec3 nrm = NormalOfDisk(DiskOfPixel(i, j, est.size()), est.layout);
        const Vec3 t = pr.view1.rm->Lookup(nrm);
        const Vec3 e(est.rgb.at(j, i, 0), est.rgb.at(j, i, 1), est.rgb.at(j, i, 2));
        err += (e - t).norm();
        ref += t.norm();
        ++n;
      }
    }
    const double rel = err / ref;
    std::printf("[rm-vs-render] %s: %d observed texels, mean relative error %.4f\n", material, n, rel);
    EXPECT_GT(n, 3000);
    EXPECT_LT(rel, 0.05);
  }
}

}  // namespace
}  // namespace reflpose
