// Renderer throughput (issue 3 targets, 2 cores): pairs/s with RM precomputation included.
//   BM_PrimitivePairs128  : new random bumpy primitive, material and R1/R2 per pair, 128x128;
//                           environments from a pool of 4 procedural maps built once.
//   BM_MeshPairs256/35k   : 35k-triangle bumpy mesh (built once) at 256x256, new views per pair.
//   BM_MeshPairs256/bunny : glmark2-data's bunny (69.7k triangles), if installed.
//   BM_*Cached            : views drawn from 8 fixed rotations, so RMs come from the cache.
//   BM_WritePair128       : writing one pair directory (EXR/PNG/JSON) to /tmp.
// Run: build-render/bench/render_bench [--benchmark_min_time=3]. "CPU" is the main
// thread's only; run it under /usr/bin/time for the process's CPU seconds, and report
// `uptime` beside every figure (the machine is shared). Figures: docs/render.md.
#include <benchmark/benchmark.h>

#include <filesystem>
#include <fstream>
#include <memory>

#include "reflpose/core/rotation.h"
#include "reflpose/render/pair_io.h"
#include "reflpose/render/renderer.h"
#include "reflpose/render/sampling.h"

namespace reflpose {
namespace {

Mat3 RandomRotation(Rng& rng) {
  return RotationFromAxisAngle(rng.UnitVector() * rng.Uniform(0.0, kPi));
}

std::vector<std::shared_ptr<EnvironmentMap>> EnvPool() {
  static std::vector<std::shared_ptr<EnvironmentMap>> pool = [] {
    std::vector<std::shared_ptr<EnvironmentMap>> p;
    for (int k = 0; k < 4; ++k) {
      ProceduralEnvOptions o;
      o.kind = ProceduralKind(k);
      o.seed = 100 + k;
      p.push_back(MakeProceduralEnvironmentMap(o));
      p.back()->Irradiance(Vec3(0, 0, 1));  // per-environment table, built once
    }
    return p;
  }();
  return pool;
}

std::shared_ptr<Brdf> RandomMaterial(Rng& rng) {
  const double r = std::exp(rng.Uniform(std::log(0.01), std::log(0.6)));
  switch (rng.UniformInt(3)) {
    case 0: return std::make_shared<ConductorBrdf>(Vec3(0.95, 0.64, 0.54), r);
    case 1: {
      DielectricOptions d;
      d.color = Vec3(0.6, 0.1, 0.1);
      d.roughness = r;
      return std::make_shared<DielectricBrdf>(d);
    }
    default: return std::make_shared<LambertBrdf>(Vec3(0.7, 0.7, 0.7));
  }
}

RenderOptions BenchOptions(int rm_res, int samples) {
  RenderOptions o;
  o.rm.resolution = rm_res;
  o.rm.brdf_samples = o.rm.env_samples = samples;
  o.supersampling = 2;
  return o;
}

void PrimitivePairs(benchmark::State& state, bool cached) {
  const auto envs = EnvPool();
  Rng rng(1);
  ReflectanceMapCache cache(4096);
  std::vector<Mat3> views;
  for (int i = 0; i < 8; ++i) views.push_back(RandomRotation(rng));
  std::vector<std::shared_ptr<Brdf>> mats = {RandomMaterial(rng), RandomMaterial(rng)};
  const int rm_res = int(state.range(0)), samples = int(state.range(1));
  if (cached) {  // warm the cache: every (environment, material, view) combination
    for (const auto& env : envs)
      for (const auto& m : mats)
        for (const Mat3& R : views) cache.Get(*env, *m, R, BenchOptions(rm_res, samples).rm);
  }
  for (auto _ : state) {
    Scene s;
    s.mesh = std::make_shared<TriangleMesh>(MakePrimitive(RandomPrimitive(rng.NextU32(), 96)));
    s.env = envs[rng.UniformInt(4)];
    s.brdf = cached ? mats[rng.UniformInt(2)] : RandomMaterial(rng);
    const Mat3 R1 = cached ? views[rng.UniformInt(8)] : RandomRotation(rng);
    const Mat3 R2 = cached ? views[rng.UniformInt(8)] : RandomRotation(rng);
    s.camera1 = OrthoCamera::Centered(R1, 128, 128, 128 / 2.2);
    s.camera2 = OrthoCamera::Centered(R2, 128, 128, 128 / 2.2);
    s.options = BenchOptions(rm_res, samples);
    benchmark::DoNotOptimize(RenderPair(s, cached ? &cache : nullptr));
  }
  state.counters["pairs/s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  state.SetLabel("rm " + std::to_string(rm_res) + "^2, " + std::to_string(samples) + "+" + std::to_string(samples) +
                 " spt, 2x2 spp");
}
void BM_PrimitivePairs128(benchmark::State& s) { PrimitivePairs(s, false); }
void BM_PrimitivePairs128Cached(benchmark::State& s) { PrimitivePairs(s, true); }
BENCHMARK(BM_PrimitivePairs128)->Args({64, 16})->Args({96, 32})->Args({128, 64})->Unit(benchmark::kMillisecond)->UseRealTime();
BENCHMARK(BM_PrimitivePairs128Cached)->Args({96, 32})->Unit(benchmark::kMillisecond)->UseRealTime();

void MeshPairs(benchmark::State& state, std::shared_ptr<TriangleMesh> mesh, const std::string& what) {
  const auto envs = EnvPool();
  Rng rng(2);
  const int rm_res = int(state.range(0)), samples = int(state.range(1));
  for (auto _ : state) {
    Scene s;
    s.mesh = mesh;
    s.env = envs[rng.UniformInt(4)];
    s.brdf = RandomMaterial(rng);
    s.camera1 = OrthoCamera::Centered(RandomRotation(rng), 256, 256, 256 / 2.2);
    s.camera2 = OrthoCamera::Centered(RandomRotation(rng), 256, 256, 256 / 2.2);
    s.options = BenchOptions(rm_res, samples);
    benchmark::DoNotOptimize(RenderPair(s));
  }
  state.counters["pairs/s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
  state.SetLabel(what + ", " + std::to_string(mesh->triangles.size()) + " tris, rm " + std::to_string(rm_res) + "^2, " +
                 std::to_string(samples) + "+" + std::to_string(samples) + " spt");
}

void BM_MeshPairs256_35k(benchmark::State& state) {
  PrimitiveOptions o = RandomPrimitive(5, 188);  // 188^2 ~ 35k triangles
  o.type = PrimitiveType::kEllipsoid;
  o.bumps.count = 10;
  static auto mesh = std::make_shared<TriangleMesh>(MakePrimitive(o));
  MeshPairs(state, mesh, "bumpy ellipsoid");
}
BENCHMARK(BM_MeshPairs256_35k)->Args({96, 32})->Args({128, 64})->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_MeshPairs256_Bunny(benchmark::State& state) {
  const std::string p = "/usr/share/glmark2/models/bunny.obj";
  if (!std::ifstream(p)) {
    state.SkipWithError("glmark2-data bunny not installed");
    return;
  }
  static auto mesh = std::make_shared<TriangleMesh>(LoadMesh(p));
  MeshPairs(state, mesh, "glmark2 bunny");
}
BENCHMARK(BM_MeshPairs256_Bunny)->Args({96, 32})->Unit(benchmark::kMillisecond)->UseRealTime();

void BM_WritePair128(benchmark::State& state) {
  Rng rng(3);
  Scene s;
  s.mesh = std::make_shared<TriangleMesh>(MakePrimitive(RandomPrimitive(7, 96)));
  s.env = EnvPool()[0];
  s.brdf = RandomMaterial(rng);
  s.camera1 = OrthoCamera::Centered(RandomRotation(rng), 128, 128, 128 / 2.2);
  s.camera2 = OrthoCamera::Centered(RandomRotation(rng), 128, 128, 128 / 2.2);
  s.options = BenchOptions(96, 32);
  const PairRender pr = RenderPair(s);
  const std::string dir = "/tmp/render_bench_pair";
  std::filesystem::create_directories(dir);
  for (auto _ : state) WritePairDirectory(dir, s, pr);
  state.counters["pairs/s"] = benchmark::Counter(double(state.iterations()), benchmark::Counter::kIsRate);
}
BENCHMARK(BM_WritePair128)->Unit(benchmark::kMillisecond)->UseRealTime();

}  // namespace
}  // namespace reflpose

BENCHMARK_MAIN();
