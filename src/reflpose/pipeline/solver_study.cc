#include "reflpose/pipeline/solver_study.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <thread>

#include "reflpose/core/gbr.h"
#include "reflpose/core/rotation.h"
#include "reflpose/solver/two_step.h"

namespace reflpose {
namespace {

uint64_t Mix(uint64_t a, uint64_t b) {
  uint64_t z = a * 0x9E3779B97F4A7C15ull + b + 0x632BE59BD9B4E019ull;
  z = (z ^ (z >> 30)) * 0xBF58476D1CE4E5B9ull;
  z = (z ^ (z >> 27)) * 0x94D049BB133111EBull;
  return z ^ (z >> 31);
}

// Runs f(i) for i in [0, n) on `threads` workers; f writes only its own slot.
template <typename F>
void ParallelFor(int n, int threads, F f) {
  std::atomic<int> next{0};
  auto work = [&]() {
    for (int i = next++; i < n; i = next++) f(i);
  };
  std::vector<std::thread> pool;
  for (int t = 1; t < std::max(1, threads); ++t) pool.emplace_back(work);
  work();
  for (auto& th : pool) th.join();
}

struct SetOutcome {
  bool g21_fail = true, pose_fail = true;
  double err_deg = 180.0, time_ms = 0.0;
};

SetOutcome RunSet(const SyntheticOptions& so, uint64_t seed, double g21_thr, double pose_thr) {
  const SyntheticSet s = GenerateSynthetic(so, seed);
  SolverOptions opt;
  opt.step1.ransac.seed = Mix(seed, 7);
  const auto t0 = std::chrono::steady_clock::now();
  const SolverReport r = SolveRelativePose(s.corrs, opt);
  SetOutcome o;
  o.time_ms = 1e3 * std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  if (r.step1_ok) {
    Mat3 truth = CombinedTransform(s.R21, s.g1, s.g2);
    PhiTheta pt;
    NormalizeG21(&truth, &pt);
    o.g21_fail = !((r.step1.model.G21 - truth).norm() <= g21_thr);
  }
  if (r.eta_resolved) {
    o.err_deg = RotationErrorDeg(r.R21, s.R21);
    o.pose_fail = !(o.err_deg <= pose_thr);
  }
  return o;
}

StudyPoint Summarize(double x, const std::vector<SetOutcome>& out, bool g21) {
  StudyPoint p;
  p.x = x;
  p.sets = static_cast<int>(out.size());
  std::vector<double> e;
  double t = 0.0;
  for (const auto& o : out) {
    p.failures += g21 ? o.g21_fail : o.pose_fail;
    e.push_back(o.err_deg);
    t += o.time_ms;
  }
  if (out.empty()) return p;
  std::sort(e.begin(), e.end());
  p.failure_rate = static_cast<double>(p.failures) / p.sets;
  double sum = 0.0;
  for (double v : e) sum += v;
  p.mean_deg = sum / e.size();
  p.median_deg = e[e.size() / 2];
  p.p95_deg = e[std::min(e.size() - 1, static_cast<size_t>(0.95 * e.size()))];
  p.mean_time_ms = t / out.size();
  return p;
}

void Report(const StudyOptions& opt, const StudyCurve& c, const StudyPoint& p) {
  if (!opt.progress) return;
  char b[256];
  std::snprintf(b, sizeof b, "  %s: %s = %g  failure %.4f  median %.4g deg  (%d sets, %.2f ms/set)",
                c.name.c_str(), c.xlabel.c_str(), p.x, p.failure_rate, p.median_deg, p.sets,
                p.mean_time_ms);
  opt.progress(b);
}

}  // namespace

StudyOptions::StudyOptions() : realistic(RealisticSyntheticOptions()) {}

StudyPoint AccuracyPoint(const SyntheticOptions& so, int sets, uint64_t seed, int threads,
                         double fail_deg) {
  std::vector<SetOutcome> out(sets);
  ParallelFor(sets, threads, [&](int i) { out[i] = RunSet(so, Mix(seed, i), 0.01, fail_deg); });
  return Summarize(0.0, out, false);
}

StudyCurve StudyPixelNormalCount(const StudyOptions& opt) {
  StudyCurve c{"G21 failure (F-err > 0.01)", "pixel+3D correspondences", "failure rate", {}};
  for (int n = 1; n <= 10; ++n) {
    SyntheticOptions so;
    so.num_pixel_normal = n;
    so.num_reflection = 5;
    std::vector<SetOutcome> out(opt.count_sets);
    ParallelFor(opt.count_sets, opt.threads, [&](int i) {
      out[i] = RunSet(so, Mix(opt.seed, 100000 * n + i), opt.g21_fail_frobenius, opt.pose_fail_deg);
    });
    c.points.push_back(Summarize(n, out, true));
    Report(opt, c, c.points.back());
  }
  return c;
}

StudyCurve StudyReflectionCount(const StudyOptions& opt) {
  StudyCurve c{"pose failure (> 0.1 deg), 4 pixel+3D", "reflection correspondences", "failure rate", {}};
  for (int k = 0; k <= 5; ++k) {
    SyntheticOptions so;
    so.num_pixel_normal = 4;
    so.num_reflection = k;
    std::vector<SetOutcome> out(opt.count_sets);
    ParallelFor(opt.count_sets, opt.threads, [&](int i) {
      out[i] = RunSet(so, Mix(opt.seed, 2000000 + 100000 * k + i), opt.g21_fail_frobenius, opt.pose_fail_deg);
    });
    c.points.push_back(Summarize(k, out, false));
    Report(opt, c, c.points.back());
  }
  return c;
}

StudyCurve StudyRealistic(const StudyOptions& opt) {
  StudyCurve c{"realistic sets (1000 px+3D: 2 deg, 1 px, 30% out; 300 refl: 2 deg, 50% out)",
               "set", "rotation error [deg]", {}};
  StudyPoint p = AccuracyPoint(opt.realistic, opt.accuracy_sets, Mix(opt.seed, 5000),
                               opt.threads, opt.accuracy_fail_deg);
  c.points.push_back(p);
  Report(opt, c, p);
  return c;
}

StudyCurve StudyNormalNoise(const StudyOptions& opt) {
  StudyCurve c{"rotation error vs normal noise", "normal noise [deg]", "rotation error [deg]", {}};
  for (int k = 0; k <= 10; k += 1) {
    SyntheticOptions so = opt.realistic;
    so.normal_noise_deg = k;
    so.reflection_noise_deg = k;
    StudyPoint p = AccuracyPoint(so, opt.accuracy_sets, Mix(opt.seed, 3000 + k), opt.threads,
                                 opt.accuracy_fail_deg);
    p.x = k;
    c.points.push_back(p);
    Report(opt, c, p);
  }
  return c;
}

StudyCurve StudyOutliers(const StudyOptions& opt) {
  StudyCurve c{"rotation error vs outlier ratio", "outlier ratio [%]", "rotation error [deg]", {}};
  for (int k = 0; k <= 70; k += 10) {
    SyntheticOptions so = opt.realistic;
    so.pixel_outlier_ratio = k / 100.0;
    so.reflection_outlier_ratio = k / 100.0;
    StudyPoint p = AccuracyPoint(so, opt.accuracy_sets, Mix(opt.seed, 4000 + k), opt.threads,
                                 opt.accuracy_fail_deg);
    p.x = k;
    c.points.push_back(p);
    Report(opt, c, p);
  }
  return c;
}

}  // namespace reflpose
