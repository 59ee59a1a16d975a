// Speed of the two-step solver on realistic synthetic sets (issue 2 target: <= 100 ms
// median per set, Release, one thread). Reports step 1, step 2 and the joint refinement
// separately as counters (ms per solve; median over 200 solves of 32 seeded sets).
#include <benchmark/benchmark.h>

#include <algorithm>
#include <vector>

#include "reflpose/solver/synthetic.h"
#include "reflpose/solver/two_step.h"

namespace reflpose {
namespace {


void BM_SolveRealistic(benchmark::State& state) {
  std::vector<SyntheticSet> sets;
  for (int i = 0; i < 32; ++i) sets.push_back(GenerateSynthetic(RealisticSyntheticOptions(), 500 + i));
  SolverOptions opt;
  opt.joint.enabled = state.range(0) != 0;
  double t1 = 0, t2 = 0, tj = 0;
  int n = 0;
  std::vector<double> total, s1, s2;
  for (auto _ : state) {
    opt.step1.ransac.seed = n;
    const SolverReport r = SolveRelativePose(sets[n % sets.size()].corrs, opt);
    benchmark::DoNotOptimize(r.R21);
    t1 += r.step1.time_s;
    t2 += r.step2.time_s;
    tj += r.time_joint_s;
    total.push_back(1e3 * r.time_total_s);
    s1.push_back(1e3 * r.step1.time_s);
    s2.push_back(1e3 * r.step2.time_s);
    ++n;
  }
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v[v.size() / 2];
  };
  state.counters["median_ms"] = median(total);
  state.counters["step1_median_ms"] = median(s1);
  state.counters["step2_median_ms"] = median(s2);
  state.counters["step1_ms"] = 1e3 * t1 / n;
  state.counters["step2_ms"] = 1e3 * t2 / n;
  state.counters["joint_ms"] = 1e3 * tj / n;
}
BENCHMARK(BM_SolveRealistic)->Arg(1)->Arg(0)->ArgName("joint")->Unit(benchmark::kMillisecond)
    ->Iterations(200);

}  // namespace
}  // namespace reflpose

BENCHMARK_MAIN();
