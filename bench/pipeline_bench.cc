// End-to-end speed of `reflpose estimate` (issue 6 target: <= 30 s per pair at 256x256 on
// 2 cores). One 256x256 pair is rendered once (glmark2-data's bunny under a blender-data
// HDRI when installed, else a bumpy ellipsoid under a procedural sky), then EstimatePose
// runs on its images and masks; per-stage wall times are reported as counters (seconds):
// single_view, match (round 0 RMs + features + matching), solve, joint (3 rounds), and the
// output stage (depth-grid fits, PNG/EXR/PLY writing) separately.
// Run: build/bench/pipeline_bench [--benchmark_min_time=1]
#include <benchmark/benchmark.h>

#include <chrono>
#include <filesystem>
#include <fstream>

#include <nlohmann/json.hpp>

#include "reflpose/core/rotation.h"
#include "reflpose/pipeline/estimate_output.h"
#include "reflpose/render/renderer.h"
#include "reflpose/render/scene_spec.h"

#ifndef REFLPOSE_SOURCE_DIR
#define REFLPOSE_SOURCE_DIR "."
#endif

namespace reflpose {
namespace {

const PairRender& Pair() {
  static const PairRender pr = [] {
    const std::string mesh = "/usr/share/glmark2/models/bunny.obj";
    const std::string hdri = "/usr/share/blender/datafiles/studiolights/world/forest.exr";
    const bool registry = std::filesystem::exists(mesh) && std::filesystem::exists(hdri);
    nlohmann::json spec = {
        {"resolution", 256},
        {"R1", MatrixToJson(EulerZXZToRotation(DegToRad(0.0), DegToRad(100.0), DegToRad(20.0)))},
        {"euler_zxz_deg", {25.0, 35.0, -10.0}},
        {"material", {{"type", "conductor"}, {"color", {0.95, 0.64, 0.54}}, {"roughness", 0.15}}},
        {"options", {{"supersampling", 2}, {"rm_resolution", 128}, {"seed", 1}}}};
    if (registry) {
      spec["shape"] = {{"mesh", mesh}, {"up_axis", "y"}};
      spec["environment"] = {{"file", hdri}, {"rotation_z_rad", 0.4}};
    } else {
      spec["shape"] = {{"primitive", "ellipsoid"}, {"resolution", 96}, {"bumps", {{"count", 6}, {"amplitude", 0.06}, {"width", 0.3}}}};
      spec["environment"] = {{"procedural", "mixed"}, {"seed", 7}};
    }
    return RenderPair(SceneFromSpec(spec, SpecContext{}));
  }();
  return pr;
}

Image Binary(const Image& coverage) {
  Image m(coverage.width, coverage.height, 1);
  for (size_t i = 0; i < m.data.size(); ++i) m.data[i] = coverage.data[i] > 0.5f ? 1.0f : 0.0f;
  return m;
}

EstimateOptions Options() {
  EstimateOptions o;
  o.single_view.model = std::string(REFLPOSE_SOURCE_DIR) + "/models/sfs/model.pt";
  o.matcher.normal_model = std::string(REFLPOSE_SOURCE_DIR) + "/models/feature_normal_gbr/model.pt";
  return o;
}

void BM_Estimate256(benchmark::State& state) {
  const PairRender& pr = Pair();
  const EstimateOptions o = Options();
  double sv = 0, match = 0, solve = 0, joint = 0, total = 0;
  int n = 0, ok = 0;
  for (auto _ : state) {
    const EstimateResult r = EstimatePose(pr.view1.radiance, Binary(pr.view1.coverage), pr.view2.radiance, Binary(pr.view2.coverage), o);
    sv += r.time_single_view_s;
    match += r.time_match_s;
    solve += r.time_solve_s;
    joint += r.time_joint_s;
    total += r.time_total_s;
    ok += r.ok;
    ++n;
  }
  state.counters["single_view_s"] = sv / n;
  state.counters["match_s"] = match / n;
  state.counters["solve_s"] = solve / n;
  state.counters["joint_s"] = joint / n;
  state.counters["total_s"] = total / n;
  state.counters["ok"] = static_cast<double>(ok) / n;
}
BENCHMARK(BM_Estimate256)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(3);

void BM_EstimateOutputs256(benchmark::State& state) {
  const PairRender& pr = Pair();
  const EstimateOptions o = Options();
  const EstimateResult r = EstimatePose(pr.view1.radiance, Binary(pr.view1.coverage), pr.view2.radiance, Binary(pr.view2.coverage), o);
  const std::string dir = (std::filesystem::temp_directory_path() / "reflpose_pipeline_bench").string();
  std::filesystem::create_directories(dir);
  for (auto _ : state) {
    WriteEstimateOutputs(r, pr.view1.radiance, Binary(pr.view1.coverage), pr.view2.radiance, Binary(pr.view2.coverage), o, EstimateOutputOptions{}, dir);
  }
  std::filesystem::remove_all(dir);
}
BENCHMARK(BM_EstimateOutputs256)->Unit(benchmark::kSecond)->UseRealTime()->Iterations(3);

}  // namespace
}  // namespace reflpose

BENCHMARK_MAIN();
