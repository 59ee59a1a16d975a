// `reflpose bench solver`: the solver study (issue 2, paper supplement C.1).
#include <cstdio>
#include <filesystem>
#include <memory>

#include "commands.h"
#include "reflpose/io/json_util.h"
#include "reflpose/io/plot.h"
#include "reflpose/pipeline/match_bench.h"
#include "reflpose/pipeline/solver_study.h"

namespace reflpose::cli {
namespace {

struct BenchSolverArgs {
  std::string out = "bench-out";
  int sets = 10000, accuracy_sets = 200, threads = 2;
  uint64_t seed = 1;
  bool force = false;
  std::vector<std::string> only;
};

nlohmann::json CurveJson(const StudyCurve& c) {
  nlohmann::json j;
  j["name"] = c.name;
  j["x"] = c.xlabel;
  for (const auto& p : c.points) {
    j["points"].push_back({{"x", p.x}, {"sets", p.sets}, {"failures", p.failures},
                           {"failure_rate", p.failure_rate}, {"mean_deg", p.mean_deg},
                           {"median_deg", p.median_deg}, {"p95_deg", p.p95_deg},
                           {"mean_time_ms", p.mean_time_ms}});
  }
  return j;
}

void PrintCurve(const StudyCurve& c, bool failure) {
  std::printf("\n%s\n%-28s %8s %10s %12s %12s %12s %10s\n", c.name.c_str(), c.xlabel.c_str(),
              "sets", "failures", "fail_rate", "median_deg", "p95_deg", "ms/set");
  for (const auto& p : c.points) {
    std::printf("%-28g %8d %10d %12.4f %12.4g %12.4g %10.2f\n", p.x, p.sets, p.failures,
                p.failure_rate, p.median_deg, p.p95_deg, p.mean_time_ms);
  }
  (void)failure;
}

PlotPanel Panel(const StudyCurve& c, bool failure) {
  PlotPanel p{c.name, c.xlabel, failure ? "failure rate" : "rotation error [deg]", {}};
  PlotSeries a{failure ? "failure rate" : "median", {}, {}}, b{"95th percentile", {}, {}};
  for (const auto& q : c.points) {
    a.x.push_back(q.x);
    a.y.push_back(failure ? q.failure_rate : q.median_deg);
    b.x.push_back(q.x);
    b.y.push_back(q.p95_deg);
  }
  p.series.push_back(a);
  if (!failure) p.series.push_back(b);
  return p;
}

void RunBenchSolver(const BenchSolverArgs& a) {
  namespace fs = std::filesystem;
  const std::string json_path = (fs::path(a.out) / "solver_study.json").string();
  const std::string png_path = (fs::path(a.out) / "solver_study.png").string();
  fs::create_directories(a.out);
  CheckOutputFile(json_path, a.force);
  CheckOutputFile(png_path, a.force);
  StudyOptions so;
  so.count_sets = a.sets;
  so.accuracy_sets = a.accuracy_sets;
  so.seed = a.seed;
  so.threads = a.threads;
  so.progress = [](const std::string& s) { std::fprintf(stderr, "%s\n", s.c_str()); };
  auto want = [&](const std::string& k) {
    return a.only.empty() || std::find(a.only.begin(), a.only.end(), k) != a.only.end();
  };
  nlohmann::json j;
  j["seed"] = a.seed;
  std::vector<PlotPanel> panels;
  struct Item { const char* key; StudyCurve (*fn)(const StudyOptions&); bool failure; };
  const Item items[] = {{"pixel-count", StudyPixelNormalCount, true},
                        {"reflection-count", StudyReflectionCount, true},
                        {"realistic", StudyRealistic, false},
                        {"noise", StudyNormalNoise, false},
                        {"outliers", StudyOutliers, false}};
  for (const Item& it : items) {
    if (!want(it.key)) continue;
    std::fprintf(stderr, "running %s ...\n", it.key);
    const StudyCurve c = it.fn(so);
    PrintCurve(c, it.failure);
    j["curves"][it.key] = CurveJson(c);
    if (c.points.size() > 1) panels.push_back(Panel(c, it.failure));
  }
  WriteJsonFile(j, json_path);
  WritePlotPng(panels, png_path);
  std::printf("\nwrote %s and %s\n", json_path.c_str(), png_path.c_str());
}

struct BenchMatchArgs {
  std::string pairs, model, out;
  int max_pairs = 0, threads = 2;
  bool no_distort = false, no_mutual = false, force = false;
  double spread_fraction = 0.95, noise = 3.0;
};

void RunBenchMatch(const BenchMatchArgs& a) {
  if (!a.out.empty()) CheckOutputFile(a.out, a.force);
  MatchBenchOptions o;
  o.matcher.normal_model = a.model;
  o.matcher.threads = a.threads;
  o.matcher.normal_match.spread_fraction = a.spread_fraction;
  o.matcher.normal_match.mutual = !a.no_mutual;
  o.distort = !a.no_distort;
  o.noise_deg = a.noise;
  o.max_pairs = a.max_pairs;
  const auto res = RunMatchBench(a.pairs, o, [](const MatchBenchPair& p, int i, int n) {
    std::fprintf(stderr, "[%d/%d] %s: %d matches, precision %.3f, %.0f ms\n", i, n, p.name.c_str(), p.matches,
                 p.precision, 1e3 * p.time_s);
  });
  double prec = 0.0, m = 0.0, t = 0.0;
  int with = 0;
  nlohmann::json j;
  for (const auto& p : res) {
    m += p.matches;
    t += p.time_s;
    if (p.matches) { prec += p.precision; ++with; }
    j["pairs"].push_back({{"pair", p.name}, {"matches", p.matches}, {"correct", p.correct}, {"precision", p.precision}, {"time_s", p.time_s}});
  }
  const double mean_prec = with ? prec / with : 0.0;
  std::printf("%zu pairs (GBR %s, %.1f deg noise): mean matches %.1f, mean precision (pairs with matches) %.4f, %d pairs without matches, mean features+matching %.0f ms\n",
              res.size(), o.distort ? "on" : "off", o.noise_deg, m / res.size(), mean_prec,
              static_cast<int>(res.size()) - with, 1e3 * t / res.size());
  j["summary"] = {{"pairs", res.size()}, {"mean_matches", m / res.size()}, {"mean_precision", mean_prec},
                  {"pairs_without_matches", static_cast<int>(res.size()) - with}, {"model", a.model}};
  if (!a.out.empty()) WriteJsonFile(j, a.out);
}

}  // namespace

void RegisterBenchCommand(CLI::App& app) {
  CLI::App* bench = app.add_subcommand("bench", "Benchmarks and studies");
  bench->require_subcommand(1);
  auto a = std::make_shared<BenchSolverArgs>();
  CLI::App* sub = bench->add_subcommand(
      "solver", "Synthetic solver study: failure vs correspondence counts, error vs noise and outliers");
  sub->add_option("--out", a->out, "output directory for solver_study.json / .png")->capture_default_str();
  sub->add_option("--sets", a->sets, "sets per point of the count curves")->check(CLI::PositiveNumber)->capture_default_str();
  sub->add_option("--accuracy-sets", a->accuracy_sets, "sets per point of the noise/outlier curves")->check(CLI::PositiveNumber)->capture_default_str();
  sub->add_option("--threads", a->threads, "worker threads")->check(CLI::PositiveNumber)->capture_default_str();
  sub->add_option("--seed", a->seed, "study seed")->capture_default_str();
  sub->add_option("--only", a->only, "subset: pixel-count reflection-count realistic noise outliers");
  sub->add_flag("--force", a->force, "overwrite existing outputs");
  sub->callback([a]() { RunBenchSolver(*a); });

  auto m = std::make_shared<BenchMatchArgs>();
  CLI::App* ms = bench->add_subcommand("match", "Normal-map match precision on rendered pairs (random GBR + noise on GT normals)");
  ms->add_option("--pairs", m->pairs, "directory of pair directories (reflpose dataset output)")->required();
  ms->add_option("--model", m->model, "normal-map feature extractor (.pt)")->required();
  ms->add_option("--max-pairs", m->max_pairs, "at most this many pairs (0 = all)")->capture_default_str();
  ms->add_option("--spread-fraction", m->spread_fraction, "candidate-spread filter fraction")->capture_default_str();
  ms->add_option("--noise", m->noise, "normal noise [deg]")->capture_default_str();
  ms->add_option("--threads", m->threads, "torch threads")->capture_default_str();
  ms->add_flag("--no-distort", m->no_distort, "no GBR distortion");
  ms->add_flag("--no-mutual", m->no_mutual, "no mutual check");
  ms->add_option("--out", m->out, "per-pair JSON");
  ms->add_flag("--force", m->force, "overwrite --out");
  ms->callback([m]() { RunBenchMatch(*m); });
}

}  // namespace reflpose::cli
