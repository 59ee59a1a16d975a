// `reflpose bench solver`: the solver study (issue 2, paper supplement C.1).
#include <algorithm>
#include <map>
#include <cstdio>
#include <numeric>
#include <filesystem>
#include <memory>

#include <chrono>
#include <fstream>

#include "commands.h"
#include "estimate_args.h"
#include "reflpose/pipeline/pairs_bench.h"
#include "reflpose/pipeline/sfs_data.h"
#include "reflpose/pipeline/shape_bench.h"
#include "reflpose/io/json_util.h"
#include "reflpose/io/plot.h"
#include "reflpose/pipeline/match_bench.h"
#include "reflpose/pipeline/view_warp.h"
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
  std::string pairs, model, model_rmap, out, rm_matcher = "align";
  int max_pairs = 0, threads = 2, guided_rounds = 1, position_rounds = MatchPipelineOptions{}.position_rounds;
  int top_k = MatchBenchOptions{}.top_k;
  bool swap_views = false, mirror_views = false;
  double distinct_weight = MatchPipelineOptions{}.distinct_weight_power;
  double position_window = MatchPipelineOptions{}.position_window, position_prior = MatchPipelineOptions{}.position_prior_px;
  uint64_t seed = 1;
  bool no_distort = false, no_mutual = false, force = false, solve = false, guided = false, diagnose = false, no_refine_align = false;
  bool no_step1_depth = false, dense_step1 = MatchPipelineOptions{}.dense_step1,
       dense_rows_in_refinement = MatchPipelineOptions{}.dense_rows_in_refinement,
       dense_rows_for_solver = MatchPipelineOptions{}.dense_rows_for_solver;
  DenseStep1Options dense = MatchPipelineOptions{}.dense;
  IntegrateOptions integrate = MatchPipelineOptions{}.integrate;
  double align_sreg_exponent = MatchPipelineOptions{}.rm_align.sreg_exponent;
  double refine_sreg_exponent = MatchPipelineOptions{}.rm_align.refine_sreg_exponent;
  bool align_radial_gain = MatchPipelineOptions{}.rm_align.radial_gain;
  double align_diff_cap = -1.0;  // < 0: the library's default (RmAlignOptions::diff_cap)
  double align_family_measure = -1.0;  // < 0: the library's default (RmAlignOptions::family_measure)
  double refine_family_measure = -1.0;  // < 0: the library's default (RmAlignOptions::refine_family_measure)
  double rm_normal_smooth = -1.0;  // < 0: the library's default (RmEstimateOptions::normal_smooth_sigma)
  double normal_smooth = -1.0;     // < 0: the library's default (MatchPipelineOptions::normal_smooth_sigma)
  bool align_symmetric = false;
  int rm_size = MatchPipelineOptions{}.rm.size;
  uint64_t ransac_seed = SolverOptions{}.step1.ransac.seed;
  bool second_step1 = false;
  bool oracle_warp = false;
  std::vector<double> warp_tilts;
  int warp_axes = 12;
  int warp_step1_rounds = 0;
  bool warp_only_if_more = false;
  bool warp_keep_unwarped = false;
  bool canonical_gbr = false;
  double shape_weight = 0.0;
  int ransac_min_iterations = SolverOptions{}.step1.ransac.min_iterations;
  int ransac_max_iterations = SolverOptions{}.step1.ransac.max_iterations;
  bool align_normal_mix = RmAlignOptions{}.normal_transfer_mix;
  double align_auto_mix = RmAlignOptions{}.auto_mix_weight;
  double align_diffuse_base = RmAlignOptions{}.diffuse_base;
  int align_diffuse_base_order = RmAlignOptions{}.diffuse_base_order;
  double align_diffuse_base_min_share = RmAlignOptions{}.diffuse_base_min_share;
  double depth_threshold = Step1Options{}.depth_threshold_px, depth_weight = Step1Options{}.depth_weight;
  double spread_fraction = 0.95, noise = 3.0, ratio = 0.9, guided_pixel = 0.0, guided_normal = 0.0, refine_pixel_weight = RmAlignOptions{}.refine_pixel_weight;
  std::vector<double> refine_etas = RmAlignOptions{}.refine_identity_etas_deg;
  double canonical_prior = RmAlignOptions{}.canonical_prior_weight;
  double canonical_sigma_mu_nu = RmAlignOptions{}.canonical_prior_sigma_mu_nu;
  double canonical_sigma_lambda = RmAlignOptions{}.canonical_prior_sigma_log_lambda;
  int rotation_search_starts = RmAlignOptions{}.rotation_search_starts;
  double silhouette_weight = RmAlignOptions{}.silhouette_weight, silhouette_sigma = RmAlignOptions{}.silhouette_sigma;
  bool silhouette_retry = MatchPipelineOptions{}.silhouette_retry;
  double silhouette_retry_threshold = MatchPipelineOptions{}.silhouette_retry_threshold;
  int silhouette_retry_seeds = MatchPipelineOptions{}.silhouette_retry_seeds;
  int silhouette_retry_warp_rounds = MatchPipelineOptions{}.silhouette_retry_warp_rounds;
  int silhouette_retry_rotation_search = MatchPipelineOptions{}.silhouette_retry_rotation_search;
  double rotation_search_step = RmRotationSearchOptions{}.step_deg, rotation_search_eta_step = RmRotationSearchOptions{}.eta_step_deg;
  double rotation_search_max_eta = RmRotationSearchOptions{}.max_eta_deg;
  int rotation_search_texels = RmRotationSearchOptions{}.grid_texels;
  int refine_starts = RmAlignOptions{}.refine_starts, refine_evals = RmAlignOptions{}.refine_max_evals,
      refine_restarts = RmAlignOptions{}.refine_restarts, refine_texels = RmAlignOptions{}.refine_texels,
      refine_rows = RmAlignOptions{}.refine_rows, refine_screen_evals = RmAlignOptions{}.refine_screen_evals,
      refine_keep = RmAlignOptions{}.refine_keep;
  std::vector<double> scales{1.0};
  std::string align_score = "absdiff";
};

nlohmann::json MatJson(const Mat3& m) {
  nlohmann::json j = nlohmann::json::array();
  for (int r = 0; r < 3; ++r) j.push_back({m(r, 0), m(r, 1), m(r, 2)});
  return j;
}

double Quantile(std::vector<double> v, double q) {
  if (v.empty()) return -1.0;
  std::sort(v.begin(), v.end());
  const double x = q * (v.size() - 1);
  const size_t i = static_cast<size_t>(x);
  return i + 1 < v.size() ? v[i] + (x - i) * (v[i + 1] - v[i]) : v[i];
}

// --diagnose: where step 1 loses its accuracy (docs/matching.md, "What limits step 1's G21").
void PrintDiagnosisSummary(const std::vector<MatchBenchPair>& res, nlohmann::json* j) {
  std::vector<double> ang, g21, lean, truesweep, closer;
  std::vector<double> og[MatchAlignDiagnostics::kOracles], oa[MatchAlignDiagnostics::kOracles], os[MatchAlignDiagnostics::kOracles];
  for (const MatchBenchPair& p : res) {
    const MatchAlignDiagnostics& d = p.diag;
    if (!d.valid) continue;
    ang.push_back(d.step1_angle_error_deg);
    g21.push_back(d.step1_g21_rel_error);
    lean.push_back(d.lean_toward_identity);
    truesweep.push_back(d.true_g21_sweep_rotation_error_deg >= 0 ? d.true_g21_sweep_rotation_error_deg : 1e9);
    if (d.closer_raw_fraction >= 0) closer.push_back(d.closer_raw_fraction);
    for (int k = 0; k < MatchAlignDiagnostics::kOracles; ++k) {
      if (d.oracle_rows[k] == 0) continue;  // no ground truth (no corr12.exr)
      og[k].push_back(d.oracle_g21_rel_error[k] >= 0 ? d.oracle_g21_rel_error[k] : 1e9);
      oa[k].push_back(d.oracle_angle_error_deg[k] >= 0 ? d.oracle_angle_error_deg[k] : 1e9);
      os[k].push_back(d.oracle_sweep_rotation_error_deg[k] >= 0 ? d.oracle_sweep_rotation_error_deg[k] : 1e9);
    }
  }
  if (ang.empty()) return;
  auto under = [](const std::vector<double>& v, double t) { return static_cast<int>(std::count_if(v.begin(), v.end(), [t](double x) { return x < t; })); };
  auto med = [](const std::vector<double>& v) { const double m = Quantile(v, 0.5); return m >= 1e8 ? std::string("failed") : std::to_string(m).substr(0, 5); };
  std::printf("  diagnose (%zu pairs with step 1; failures count as infinite):\n", ang.size());
  std::printf("    step 1 (the matcher's final model): (phi, theta) error median %s deg (%d under 3 deg), G21 relative error median %s,"
              " leans toward G21 = I on %d pairs (lean median %s)\n",
              med(ang).c_str(), under(ang, 3.0), med(g21).c_str(), static_cast<int>(std::count_if(lean.begin(), lean.end(), [](double x) { return x > 0; })),
              med(lean).c_str());
  std::printf("    eta sweep on the true G21: rotation error median %s deg, under 3 / 5 / 10 deg: %d / %d / %d\n", med(truesweep).c_str(),
              under(truesweep, 3), under(truesweep, 5), under(truesweep, 10));
  nlohmann::json& s = (*j)["summary"]["diagnose"];
  s = {{"step1_angle_error_median_deg", Quantile(ang, 0.5)}, {"step1_g21_rel_error_median", Quantile(g21, 0.5)},
       {"true_g21_sweep_rotation_error_median_deg", Quantile(truesweep, 0.5)}, {"true_g21_sweep_under_5", under(truesweep, 5)}};
  static const char* kName[MatchAlignDiagnostics::kOracles] = {
      "correct matches as read", "true positions", "dense ground truth", "correct, full-resolution normals",
      "true positions + 0.7 px iid", "depth: correct matches as read", "depth: RANSAC on all rows", "depth: dense ground truth"};
  static const char* kKey[MatchAlignDiagnostics::kOracles] = {"correct", "truepos", "dense", "fullres", "jitter", "depth_correct", "depth_ransac", "depth_dense"};
  for (int k : {0, 3, 4, 1, 2, 5, 6, 7}) {
    if (og[k].empty()) continue;
    std::printf("    step 1 on %-33s G21 relative error median %s, (phi, theta) median %s deg, sweep rotation error median %s deg (%d under 5)\n",
                (std::string(kName[k]) + ":").c_str(), med(og[k]).c_str(), med(oa[k]).c_str(), med(os[k]).c_str(), under(os[k], 5));
    s["oracle"][kKey[k]] = {{"g21_rel_error_median", Quantile(og[k], 0.5)}, {"angle_error_median_deg", Quantile(oa[k], 0.5)},
                            {"sweep_rotation_error_median_deg", Quantile(os[k], 0.5)}, {"sweep_under_5", under(os[k], 5)}};
  }
  if (!closer.empty()) {
    std::printf("    correct matches whose n2 is closer to the raw n1 than the true position's: median share %s (over one half on %d of %zu pairs)\n",
                med(closer).c_str(), static_cast<int>(std::count_if(closer.begin(), closer.end(), [](double x) { return x > 0.5; })), closer.size());
    s["closer_raw_fraction_median"] = Quantile(closer, 0.5);
  }
}

void RunBenchMatch(const BenchMatchArgs& a) {
  if (!a.out.empty()) CheckOutputFile(a.out, a.force);
  MatchBenchOptions o;
  o.matcher.normal_model = a.model;
  o.matcher.rmap_model = a.model_rmap;
  o.matcher.rm_matcher = a.rm_matcher;
  o.matcher.threads = a.threads;
  o.matcher.normal_match.spread_fraction = a.spread_fraction;
  o.matcher.normal_match.mutual = !a.no_mutual;
  o.matcher.rm_match.ratio = a.ratio;
  o.matcher.normal_scales = a.scales;
  o.matcher.guided = a.guided;
  o.matcher.guided_pixel_px = a.guided_pixel;
  o.matcher.guided_rounds = a.guided_rounds;
  o.matcher.guided_normal_deg = a.guided_normal;
  o.matcher.position_rounds = a.position_rounds;
  o.matcher.position_window = a.position_window;
  o.matcher.position_prior_px = a.position_prior;
  o.matcher.dense_step1 = a.dense_step1;
  o.matcher.dense = a.dense;
  o.matcher.integrate = a.integrate;
  o.matcher.rm_align.sreg_exponent = a.align_sreg_exponent;
  o.matcher.rm_align.refine_sreg_exponent = a.refine_sreg_exponent;
  o.matcher.rm_align.radial_gain = a.align_radial_gain;
  if (a.align_diff_cap >= 0.0) o.matcher.rm_align.diff_cap = a.align_diff_cap;
  if (a.align_family_measure >= 0.0) o.matcher.rm_align.family_measure = a.align_family_measure;
  if (a.refine_family_measure >= 0.0) o.matcher.rm_align.refine_family_measure = a.refine_family_measure;
  if (a.rm_normal_smooth >= 0.0) o.matcher.rm.normal_smooth_sigma = a.rm_normal_smooth;
  if (a.normal_smooth >= 0.0) o.matcher.normal_smooth_sigma = a.normal_smooth;
  o.matcher.rm.size = a.rm_size;
  o.matcher.dense_rows_in_refinement = a.dense_rows_in_refinement;
  o.matcher.dense_rows_for_solver = a.dense_rows_for_solver;
  o.matcher.rm_align.score = a.align_score == "correlation"   ? RmAlignScore::kCorrelation
                             : a.align_score == "concordance" ? RmAlignScore::kConcordance
                                                              : RmAlignScore::kAbsDifference;
  if (a.align_radial_gain && o.matcher.rm_align.score != RmAlignScore::kAbsDifference) {
    throw CommandError("--align-radial-gain applies to --align-score absdiff only (got " + a.align_score + ")");
  }
  if (a.align_diff_cap > 0.0 && (o.matcher.rm_align.score != RmAlignScore::kAbsDifference || a.align_radial_gain)) {
    throw CommandError("--align-diff-cap applies to --align-score absdiff without --align-radial-gain only");
  }
  if (a.align_symmetric) {
    if (o.matcher.rm_align.score != RmAlignScore::kAbsDifference) throw CommandError("--align-symmetric applies to --align-score absdiff only");
    o.matcher.rm_align.symmetric = true;
  }
  o.distort = !a.no_distort;
  o.noise_deg = a.noise;
  o.max_pairs = a.max_pairs;
  o.top_k = a.top_k;
  o.swap_views = a.swap_views;
  o.mirror_views = a.mirror_views;
  o.seed = a.seed;
  o.solve = a.solve;
  o.diagnose = a.diagnose;
  o.matcher.rm_align.refine = !a.no_refine_align;
  o.matcher.integrate_depth = !a.no_step1_depth;
  o.solver.step1.depth_threshold_px = a.no_step1_depth ? 0.0 : a.depth_threshold;
  o.solver.step1.depth_weight = a.depth_weight;
  o.solver.step1.ransac.seed = a.ransac_seed;
  o.matcher.second_step1 = a.second_step1;
  o.oracle_warp = a.oracle_warp;
  if ((a.swap_views || a.mirror_views) && (a.diagnose || a.oracle_warp)) {
    throw CommandError("--swap-views and --mirror-views do not go with --diagnose or --oracle-warp");
  }
  o.matcher.warp2_step1_rounds = a.warp_step1_rounds;
  o.matcher.warp2_accept_any = !a.warp_only_if_more;
  o.matcher.warp2_keep_unwarped = a.warp_keep_unwarped;
  o.matcher.canonical_gbr_features = a.canonical_gbr;
  o.matcher.normal_shape_weight = a.shape_weight;
  o.matcher.distinct_weight_power = a.distinct_weight;
  if (!a.warp_tilts.empty()) o.matcher.warp2 = TiltWarpCandidates(a.warp_tilts, a.warp_axes);
  o.solver.step1.ransac.min_iterations = a.ransac_min_iterations;
  o.solver.step1.ransac.max_iterations = a.ransac_max_iterations;
  o.matcher.rm_align.normal_transfer_mix = a.align_normal_mix;
  o.matcher.rm_align.auto_mix_weight = a.align_auto_mix;
  o.matcher.rm_align.diffuse_base = a.align_diffuse_base;
  o.matcher.rm_align.diffuse_base_order = a.align_diffuse_base_order;
  o.matcher.rm_align.diffuse_base_min_share = a.align_diffuse_base_min_share;
  o.matcher.rm_align.refine_pixel_weight = a.refine_pixel_weight;
  o.matcher.rm_align.refine_identity_etas_deg = a.refine_etas;
  o.matcher.rm_align.canonical_prior_weight = a.canonical_prior;
  o.matcher.rm_align.canonical_prior_sigma_mu_nu = a.canonical_sigma_mu_nu;
  o.matcher.rm_align.canonical_prior_sigma_log_lambda = a.canonical_sigma_lambda;
  o.matcher.rm_align.rotation_search_starts = a.rotation_search_starts;
  o.matcher.rm_align.silhouette_weight = a.silhouette_weight;
  o.matcher.rm_align.silhouette_sigma = a.silhouette_sigma;
  o.matcher.silhouette_retry = a.silhouette_retry;
  o.matcher.silhouette_retry_threshold = a.silhouette_retry_threshold;
  o.matcher.silhouette_retry_seeds = a.silhouette_retry_seeds;
  o.matcher.silhouette_retry_warp_rounds = a.silhouette_retry_warp_rounds;
  o.matcher.silhouette_retry_rotation_search = a.silhouette_retry_rotation_search;
  o.matcher.rotation_search.step_deg = a.rotation_search_step;
  o.matcher.rotation_search.eta_step_deg = a.rotation_search_eta_step;
  o.matcher.rotation_search.max_eta_deg = a.rotation_search_max_eta;
  o.matcher.rotation_search.grid_texels = a.rotation_search_texels;
  o.matcher.rm_align.refine_starts = a.refine_starts;
  o.matcher.rm_align.refine_max_evals = a.refine_evals;
  o.matcher.rm_align.refine_restarts = a.refine_restarts;
  o.matcher.rm_align.refine_texels = a.refine_texels;
  o.matcher.rm_align.refine_rows = a.refine_rows;
  o.matcher.rm_align.refine_screen_evals = a.refine_screen_evals;
  o.matcher.rm_align.refine_keep = a.refine_keep;
  const auto res = RunMatchBench(a.pairs, o, [](const MatchBenchPair& p, int i, int n) {
    std::fprintf(stderr, "[%d/%d] %s: %d pixel matches (precision %s), %d RM matches (precision %.3f), %.0f ms", i, n,
                 p.name.c_str(), p.matches, p.correct < 0 ? "n/a" : std::to_string(p.precision).substr(0, 5).c_str(),
                 p.rm_matches, p.rm_precision, 1e3 * p.time_s);
    if (p.solved) std::fprintf(stderr, ", rotation error %.2f deg", p.rotation_error_deg);
    else if (!p.solver_message.empty()) std::fprintf(stderr, ", not solved: %s", p.solver_message.c_str());
    std::fprintf(stderr, "\n");
  });
  double prec = 0.0, m = 0.0, t = 0.0, rprec = 0.0, rm = 0.0, tf = 0.0, ts1 = 0.0, tsw = 0.0, trf = 0.0;
  int with = 0, rwith = 0, with_gt = 0, unsolved = 0;
  double vm = 0.0, vprec = 0.0;  // step-1 inliers (geometrically verified matches)
  int vpairs = 0, vwith = 0, v200 = 0;
  double dm = 0.0, dprec = 0.0;  // dense step 1's rows
  int dpairs = 0, dwith = 0, d200 = 0;
  // The top_k most distinctive matches of each pair: of all, and of step 1's inliers.
  double tprec = 0.0, tvprec = 0.0;
  int twith = 0, tfull = 0, tvwith = 0, tvfull = 0;
  double tsprec = 0.0;  // ranked by similarity instead
  int tswith = 0;
  std::vector<double> errs, pmatch, rmatch;
  nlohmann::json j;
  for (const auto& p : res) {
    m += p.matches;
    rm += p.rm_matches;
    t += p.time_s;
    tf += p.time_features_s;
    ts1 += p.time_step1_s;
    tsw += p.time_sweep_s;
    trf += p.time_refine_s;
    if (p.correct >= 0) {
      ++with_gt;
      if (p.matches) { prec += p.precision; ++with; }
    }
    if (p.rm_matches) { rprec += p.rm_precision; ++rwith; }
    if (p.top_correct >= 0 && p.top > 0) {
      tprec += static_cast<double>(p.top_correct) / p.top;
      ++twith;
      if (p.top >= a.top_k) ++tfull;
    }
    if (p.top_similar_correct >= 0 && p.top_similar > 0) {
      tsprec += static_cast<double>(p.top_similar_correct) / p.top_similar;
      ++tswith;
    }
    if (p.top_verified_correct >= 0 && p.top_verified > 0) {
      tvprec += static_cast<double>(p.top_verified_correct) / p.top_verified;
      ++tvwith;
      if (p.top_verified >= a.top_k) ++tvfull;
    }
    if (p.verified >= 0) {
      ++vpairs;
      vm += p.verified;
      if (p.verified > 0) { vprec += static_cast<double>(p.verified_correct) / p.verified; ++vwith; }
      if (p.verified >= 200) ++v200;
    }
    if (p.dense_rows >= 0) {
      ++dpairs;
      dm += p.dense_rows;
      if (p.dense_rows > 0) { dprec += static_cast<double>(p.dense_correct) / p.dense_rows; ++dwith; }
      if (p.dense_rows >= 200) ++d200;
    }
    if (a.solve) {
      if (p.solved) errs.push_back(p.rotation_error_deg);
      else ++unsolved;
    }
    nlohmann::json row = {{"pair", p.name}, {"matches", p.matches}, {"correct", p.correct}, {"precision", p.precision},
                          {"rm_matches", p.rm_matches}, {"rm_correct", p.rm_correct}, {"rm_precision", p.rm_precision}, {"material", p.material},
                          {"align_score", p.align_score}, {"align_objective", p.align_objective}, {"silhouette_mismatch", p.silhouette_mismatch}, {"silhouette_candidate", p.silhouette_candidate}, {"silhouette_answers", p.silhouette_answers}, {"align_mix_weight", p.align_mix_weight}, {"align_base_share", p.align_base_share},
                          {"time_s", p.time_s}, {"time_features_s", p.time_features_s}, {"time_step1_s", p.time_step1_s},
                          {"time_sweep_s", p.time_sweep_s}, {"time_refine_s", p.time_refine_s}, {"match_note", p.match_note}};
    if (p.verified >= 0) {
      row["step1_inliers"] = p.verified;
      row["step1_score"] = p.step1_score;
      if (!p.warp2_inliers.empty()) {
        row["warp2_chosen"] = p.warp2_chosen;
        row["warp2_inliers"] = p.warp2_inliers;
      }
      row["step1_inliers_correct"] = p.verified_correct;
    }
    if (p.top_correct >= 0) {
      row["top_k_matches"] = p.top;
      row["top_k_correct"] = p.top_correct;
      row["top_k_by_similarity_correct"] = p.top_similar_correct;
    }
    if (p.top_verified_correct >= 0) {
      row["top_k_step1_inliers"] = p.top_verified;
      row["top_k_step1_inliers_correct"] = p.top_verified_correct;
    }
    if (p.dense_rows >= 0) {
      row["dense_rows"] = p.dense_rows;
      row["dense_rows_correct"] = p.dense_correct;
    }
    if (a.solve) {
      row["solved"] = p.solved;
      row["rotation_error_deg"] = p.solved ? nlohmann::json(p.rotation_error_deg) : nlohmann::json(nullptr);
      if (p.solved) {
        nlohmann::json R = nlohmann::json::array();
        for (int r = 0; r < 3; ++r) R.push_back({p.R21(r, 0), p.R21(r, 1), p.R21(r, 2)});
        row["R21"] = R;
      }
      row["solver_message"] = p.solver_message;
      row["time_solve_s"] = p.time_solve_s;
    }
    if (p.diag.valid) {
      const MatchAlignDiagnostics& d = p.diag;
      row["diagnostics"] = {{"gt_phi_deg", d.gt_phi_deg}, {"gt_eta_deg", d.gt_eta_deg}, {"gt_theta_deg", d.gt_theta_deg},
                            {"step1_phi_deg", d.step1_phi_deg}, {"step1_theta_deg", d.step1_theta_deg},
                            {"step1_angle_error_deg", d.step1_angle_error_deg}, {"step1_g21_rel_error", d.step1_g21_rel_error},
                            {"chosen_eta_deg", d.chosen_eta_deg}, {"chosen_score", d.chosen_score},
                            {"true_eta_plausible", d.true_eta_plausible}, {"true_eta_score", d.true_eta_score},
                            {"true_transfer_score", d.true_transfer_score},
                            {"refined_rotation_error_deg", d.refined_rotation_error_deg},
                            {"true_g21_sweep_rotation_error_deg", d.true_g21_sweep_rotation_error_deg},
                            {"true_g21_sweep_score", d.true_g21_sweep_score},
                            {"true_g21_sweep_eta_deg", d.true_g21_sweep_eta_deg},
                            {"true_g21_true_eta_deg", d.true_g21_true_eta_deg},
                            {"true_g21_gtrm_sweep_eta_deg", d.true_g21_gtrm_sweep_eta_deg},
                            {"true_g21_gtrm_full_sweep_eta_deg", d.true_g21_gtrm_full_sweep_eta_deg}};
      row["diagnostics"]["step1_g21"] = MatJson(d.step1_g21);
      row["diagnostics"]["closer_raw_fraction"] = d.closer_raw_fraction;
      row["diagnostics"]["closer_true_fraction"] = d.closer_true_fraction;
      row["diagnostics"]["lean_toward_identity"] = d.lean_toward_identity;
      row["diagnostics"]["true_g21"] = MatJson(d.true_g21);
      for (int k = 0; k < MatchAlignDiagnostics::kOracles; ++k) {
        static const char* kName[MatchAlignDiagnostics::kOracles] = {"correct", "truepos", "dense", "fullres", "jitter", "depth_correct", "depth_ransac", "depth_dense"};
        row["diagnostics"]["oracle"][kName[k]] = {{"rows", d.oracle_rows[k]}, {"g21_rel_error", d.oracle_g21_rel_error[k]},
                                                  {"angle_error_deg", d.oracle_angle_error_deg[k]},
                                                  {"sweep_rotation_error_deg", d.oracle_sweep_rotation_error_deg[k]},
                                                  {"g21", MatJson(d.oracle_g21[k])}};
      }
    }
    j["pairs"].push_back(row);
  }
  const double n = static_cast<double>(res.size());
  const double mean_prec = with ? prec / with : 0.0, mean_rprec = rwith ? rprec / rwith : 0.0;
  std::printf("%zu pairs (GBR %s, %.1f deg noise, seed %llu)\n", res.size(), o.distort ? "on" : "off", o.noise_deg,
              static_cast<unsigned long long>(a.seed));
  if (with_gt) {
    std::printf("  pixel+3D: mean matches %.1f, mean precision (pairs with matches) %.4f, %d of %d pairs without matches\n",
                m / n, mean_prec, with_gt - with, with_gt);
  } else {
    std::printf("  pixel+3D: mean matches %.1f (no corr12.exr: precision not measured)\n", m / n);
  }
  if (vpairs) {
    std::printf("  step-1 inliers (verified pixel+3D matches, %d pairs that ran step 1): mean %.1f, mean precision "
                "(pairs with inliers) %.4f, %d pairs with >= 200\n",
                vpairs, vm / vpairs, vwith ? vprec / vwith : 0.0, v200);
  }
  if (twith) {
    std::printf("  the %d most distinctive matches of each pair (all of them where fewer): mean precision (pairs with "
                "matches) %.4f, %d of %d pairs have %d\n",
                a.top_k, tprec / twith, tfull, twith, a.top_k);
    if (tswith) std::printf("  the %d most similar matches of each pair: mean precision (pairs with matches) %.4f\n", a.top_k, tsprec / tswith);
  }
  if (tvwith) {
    std::printf("  the %d most distinctive step-1 inliers of each pair: mean precision (pairs with inliers) %.4f, %d of "
                "%d pairs have %d\n",
                a.top_k, tvprec / tvwith, tvfull, tvwith, a.top_k);
  }
  if (dpairs) {
    std::printf("  dense step-1 rows (the refined model's correspondences, %d pairs where it ran): mean %.1f, mean "
                "precision (pairs with rows) %.4f, %d pairs with >= 200\n",
                dpairs, dm / dpairs, dwith ? dprec / dwith : 0.0, d200);
  }
  if (a.rm_matcher != "none") {
    std::printf("  reflection (%s): mean matches %.1f, mean precision within %.0f deg (pairs with matches) %.4f, %d pairs without matches\n",
                a.rm_matcher.c_str(), rm / n, o.correct_rm_deg, mean_rprec, static_cast<int>(res.size()) - rwith);
  }
  std::printf("  mean features + matching %.0f ms per pair (features %.0f, step 1 %.0f, RM sweep %.0f, RM refinement %.0f, "
              "the rest of the matching %.0f)\n",
              1e3 * t / n, 1e3 * tf / n, 1e3 * ts1 / n, 1e3 * tsw / n, 1e3 * trf / n, 1e3 * (t - tf - ts1 - tsw - trf) / n);
  j["summary"] = {{"pairs", res.size()}, {"mean_matches", m / n}, {"mean_precision", mean_prec},
                  {"pairs_without_matches", with_gt - with}, {"pairs_with_pixel_ground_truth", with_gt},
                  {"mean_rm_matches", rm / n}, {"mean_rm_precision", mean_rprec},
                  {"pairs_without_rm_matches", static_cast<int>(res.size()) - rwith},
                  {"model", a.model}, {"model_rmap", a.model_rmap}, {"rm_matcher", a.rm_matcher}, {"align_score", a.align_score}, {"seed", a.seed}, {"gbr", o.distort}, {"noise_deg", o.noise_deg},
                  {"mean_time_s", t / n}, {"mean_time_features_s", tf / n}, {"mean_time_step1_s", ts1 / n},
                  {"mean_time_sweep_s", tsw / n}, {"mean_time_refine_s", trf / n}};
  if (vpairs) {
    j["summary"]["step1_pairs"] = vpairs;
    j["summary"]["mean_step1_inliers"] = vm / vpairs;
    j["summary"]["mean_step1_inlier_precision"] = vwith ? vprec / vwith : 0.0;
    j["summary"]["step1_pairs_with_200_inliers"] = v200;
  }
  if (twith) {
    j["summary"]["top_k"] = a.top_k;
    j["summary"]["mean_top_k_precision"] = tprec / twith;
    j["summary"]["pairs_with_top_k_matches"] = tfull;
    if (tswith) j["summary"]["mean_top_k_by_similarity_precision"] = tsprec / tswith;
  }
  if (tvwith) {
    j["summary"]["mean_top_k_step1_inlier_precision"] = tvprec / tvwith;
    j["summary"]["pairs_with_top_k_step1_inliers"] = tvfull;
  }
  if (dpairs) {
    j["summary"]["dense_pairs"] = dpairs;
    j["summary"]["mean_dense_rows"] = dm / dpairs;
    j["summary"]["mean_dense_row_precision"] = dwith ? dprec / dwith : 0.0;
    j["summary"]["dense_pairs_with_200_rows"] = d200;
  }
  if (a.solve) {
    int u5 = 0, u10 = 0;
    for (double e : errs) { u5 += e < 5.0; u10 += e < 10.0; }
    std::printf("  solve: %zu of %zu resolved; rotation error median %.2f deg, mean %.2f, p25 %.2f, p75 %.2f, p90 %.2f; "
                "under 5 deg %d, under 10 deg %d (unresolved pairs count as failures)\n",
                errs.size(), res.size(), Quantile(errs, 0.5), errs.empty() ? -1.0 : std::accumulate(errs.begin(), errs.end(), 0.0) / errs.size(),
                Quantile(errs, 0.25), Quantile(errs, 0.75), Quantile(errs, 0.9), u5, u10);
    // The median over all pairs with unresolved ones as +inf (the honest figure).
    std::vector<double> all = errs;
    for (int k = 0; k < unsolved; ++k) all.push_back(1e9);
    const double med_all = Quantile(all, 0.5);
    std::printf("  median over all pairs (unresolved = infinite error): %s\n",
                med_all >= 1e8 ? "unresolved" : (std::to_string(med_all).substr(0, 6) + " deg").c_str());
    j["summary"]["solve"] = {{"resolved", errs.size()}, {"unresolved", unsolved}, {"median_deg", Quantile(errs, 0.5)},
                             {"median_all_deg", med_all >= 1e8 ? nlohmann::json(nullptr) : nlohmann::json(med_all)},
                             {"p25_deg", Quantile(errs, 0.25)}, {"p75_deg", Quantile(errs, 0.75)}, {"p90_deg", Quantile(errs, 0.9)},
                             {"under_5", u5}, {"under_10", u10}};
  }
  if (a.solve) {
    // Per material (scene.json of rendered pairs): the RM alignment's mirror transfer fits some
    // materials better than others (docs/matching.md, "Where the errors are").
    std::map<std::string, std::vector<double>> by, sweep;
    for (const MatchBenchPair& p : res) {
      if (p.material.empty()) continue;
      by[p.material].push_back(p.solved ? p.rotation_error_deg : 1e9);
      if (a.diagnose) {
        const double e = p.diag.true_g21_sweep_rotation_error_deg;
        sweep[p.material].push_back(p.diag.valid && e >= 0.0 ? e : 1e9);
      }
    }
    auto fmt = [](double m) { return m >= 1e8 ? std::string("unresolved") : std::to_string(m).substr(0, 5) + " deg"; };
    for (const auto& [m, v] : by) {
      const int u5 = static_cast<int>(std::count_if(v.begin(), v.end(), [](double e) { return e < 5.0; }));
      const int u10 = static_cast<int>(std::count_if(v.begin(), v.end(), [](double e) { return e < 10.0; }));
      std::string extra;
      if (a.diagnose) extra = "; eta sweep on the true G21: median " + fmt(Quantile(sweep[m], 0.5));
      std::printf("  material %s, %zu pairs: median over all %s, under 5 deg %d, under 10 deg %d%s\n", m.c_str(), v.size(),
                  fmt(Quantile(v, 0.5)).c_str(), u5, u10, extra.c_str());
      nlohmann::json mj = {{"pairs", v.size()}, {"under_5", u5}, {"under_10", u10},
                           {"median_all_deg", Quantile(v, 0.5) >= 1e8 ? nlohmann::json(nullptr) : nlohmann::json(Quantile(v, 0.5))}};
      if (a.diagnose) {
        const double s = Quantile(sweep[m], 0.5);
        mj["true_g21_sweep_median_deg"] = s >= 1e8 ? nlohmann::json(nullptr) : nlohmann::json(s);
      }
      j["summary"]["by_material"][m] = mj;
    }
  }
  if (a.diagnose) PrintDiagnosisSummary(res, &j);
  if (!a.out.empty()) WriteJsonFile(j, a.out);
}

struct BenchShapeArgs {
  std::string pairs, model = CommittedModel("sfs"), out, viz;
  int max_pairs = 0, viz_count = 6, threads = 2, iterations = 0;
  bool force = false, no_integrate = false, silhouette = false, flip_average = false, lookup_report = false;
  int lookup_cells = 32;
};

void RunBenchShape(const BenchShapeArgs& a) {
  if (a.lookup_report) {
    if (a.lookup_cells < 2 || SfsDefaultRmSize() % a.lookup_cells != 0) {
      throw CommandError("--lookup-cells must divide the RM side " + std::to_string(SfsDefaultRmSize()) +
                         " (got " + std::to_string(a.lookup_cells) + ")");
    }
    const auto views = LoadSfsViews(a.pairs, a.max_pairs, 128, SfsDefaultRmSize(), true, [](int i, int n) {
      std::fprintf(stderr, "\rloading pair %d/%d", i, n);
      if (i == n) std::fprintf(stderr, "\n");
    });
    std::vector<SfsView> v;
    for (const auto& x : views) v.push_back(x.view);
    std::printf("explicit RM lookup on %zu views of %s (mean angular error [deg]):\n", v.size(), a.pairs.c_str());
    for (const std::string& l :
         SfsLookupReport(v, a.silhouette ? "" : a.model, a.lookup_cells, {0.05, 0.1, 0.2}, {10.0, 20.0}, a.threads))
      std::printf("  %s\n", l.c_str());
    return;
  }
  if (!a.out.empty()) CheckOutputFile(a.out, a.force);
  if (!a.viz.empty()) CheckOutputFile(a.viz, a.force);
  ShapeBenchOptions o;
  o.model = a.silhouette ? "" : a.model;
  o.max_pairs = a.max_pairs;
  o.integrate = !a.no_integrate;
  o.viz_path = a.viz;
  o.viz_count = a.viz_count;
  o.threads = a.threads;
  o.iterations = a.iterations;
  o.flip_average = a.flip_average;
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<ShapeViewResult> res = RunShapeBench(a.pairs, o, [](int i, int n) {
    std::fprintf(stderr, "\rview %d/%d", i, n);
    if (i == n) std::fprintf(stderr, "\n");
  });
  const double wall = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  nlohmann::json j;
  j["pairs_dir"] = a.pairs;
  j["model"] = o.model.empty() ? "silhouette" : o.model;
  auto errs = [](const ShapeErrors& e) {
    return nlohmann::json{{"raw_deg", e.raw_deg}, {"gbr_deg", e.gbr_deg}, {"rm_raw", e.rm_raw}, {"rm_gbr", e.rm_gbr},
                          {"gbr", {e.gbr.mu, e.gbr.nu, e.gbr.lambda}}};
  };
  struct Acc {
    std::vector<double> raw, gbr, rm_raw, rm_gbr;
    void Add(const ShapeErrors& e) {
      raw.push_back(e.raw_deg);
      gbr.push_back(e.gbr_deg);
      if (e.rm_raw >= 0) rm_raw.push_back(e.rm_raw);
      if (e.rm_gbr >= 0) rm_gbr.push_back(e.rm_gbr);
    }
  } net, fit, base, splat;
  double tn = 0.0, tf = 0.0;
  for (const ShapeViewResult& r : res) {
    nlohmann::json row = {{"pair", r.pair}, {"view", r.view}, {"silhouette", errs(r.base)}};
    base.Add(r.base);
    if (!o.model.empty()) {
      row["network"] = errs(r.net);
      row["network_splat_rm"] = errs(r.net_splat);
      net.Add(r.net);
      splat.Add(r.net_splat);
      if (o.integrate) {
        row["integrated"] = errs(r.fit);
        fit.Add(r.fit);
      }
    }
    row["time_net_s"] = r.time_net_s;
    row["time_fit_s"] = r.time_fit_s;
    tn += r.time_net_s;
    tf += r.time_fit_s;
    j["views"].push_back(row);
  }
  auto mean = [](const std::vector<double>& v) {
    return v.empty() ? -1.0 : std::accumulate(v.begin(), v.end(), 0.0) / v.size();
  };
  const double n = std::max<size_t>(1, res.size());
  std::printf("%zu views of %s (crop %d px; normal errors [deg] mean / median; RM relative L1 where observed)\n",
              res.size(), a.pairs.c_str(), o.work_size);
  std::printf("  %-12s %16s %16s %10s %10s\n", "method", "raw", "after GBR", "RM raw", "RM GBR");
  auto line = [&](const char* name, const Acc& x, const char* key) {
    std::printf("  %-12s %7.2f / %6.2f %7.2f / %6.2f %10.3f %10.3f\n", name, mean(x.raw), Quantile(x.raw, 0.5),
                mean(x.gbr), Quantile(x.gbr, 0.5), mean(x.rm_raw), mean(x.rm_gbr));
    j["summary"][key] = {{"mean_raw_deg", mean(x.raw)}, {"median_raw_deg", Quantile(x.raw, 0.5)},
                         {"mean_gbr_deg", mean(x.gbr)}, {"median_gbr_deg", Quantile(x.gbr, 0.5)},
                         {"mean_rm_raw", mean(x.rm_raw)}, {"mean_rm_gbr", mean(x.rm_gbr)}};
  };
  line("silhouette", base, "silhouette");
  if (!o.model.empty()) {
    line("network", net, "network");
    line("net+splatRM", splat, "network_splat_rm");
    if (o.integrate) line("integrated", fit, "integrated");
    std::printf("  network vs silhouette: raw %+.2f deg, after GBR %+.2f deg, RM raw %+.3f, RM GBR %+.3f\n",
                mean(net.raw) - mean(base.raw), mean(net.gbr) - mean(base.gbr), mean(net.rm_raw) - mean(base.rm_raw),
                mean(net.rm_gbr) - mean(base.rm_gbr));
  }
  std::printf("  time per view: networks %.2f s, depth fit %.2f s (wall %.0f s in all)\n", tn / n, tf / n, wall);
  j["summary"]["views"] = res.size();
  j["summary"]["mean_time_net_s"] = tn / n;
  j["summary"]["mean_time_fit_s"] = tf / n;
  if (!a.out.empty()) WriteJsonFile(j, a.out);
  if (!a.viz.empty()) std::printf("wrote %s\n", a.viz.c_str());
}

struct BenchPairsArgs {
  std::string pairs, out, outputs_dir;
  std::vector<std::string> methods = {"full"};
  EstimateCliArgs common;
  std::string model_normal_noaug = CommittedModel("feature_normal_nogbr");
  int max_pairs = 0;
  bool force = false;
  bool gt_normals = false;
  double gt_noise = PairsBenchOptions{}.noise_deg;
  uint64_t gt_seed = PairsBenchOptions{}.seed;
  bool rm_search_no_silhouette = false;
  double rm_search_silhouette_weight = RmRotationSearchOptions{}.silhouette_weight;
  double rm_search_phi_step = RmRotationSearchOptions{}.curve_phi_step_deg;
  double rm_search_max_angle = RmRotationSearchOptions{}.max_angle_deg;
  int rm_search_keep = RmRotationSearchOptions{}.keep;
  double rm_search_eta_step = RmRotationSearchOptions{}.eta_step_deg;
};

void RunBenchPairs(const BenchPairsArgs& a) {
  std::vector<std::string> methods = a.methods;
  if (methods.size() == 1 && methods[0] == "all") methods = PairsBenchMethods();
  if (!a.out.empty()) PrepareOutputDir(a.out, a.force);
  PairsBenchOptions o;
  o.methods = methods;
  o.estimate = MakeEstimateOptions(a.common);
  o.no_aug_normal_model = a.model_normal_noaug;
  o.baseline.seed = a.common.seed;
  o.max_pairs = a.max_pairs;
  o.outputs_dir = a.outputs_dir;
  o.gt_normals = a.gt_normals;
  o.noise_deg = a.gt_noise;
  o.seed = a.gt_seed;
  o.rm_search_silhouette = !a.rm_search_no_silhouette;
  o.rm_search.silhouette_weight = a.rm_search_silhouette_weight;
  o.rm_search.curve_phi_step_deg = a.rm_search_phi_step;
  o.rm_search.max_angle_deg = a.rm_search_max_angle;
  o.rm_search.keep = a.rm_search_keep;
  o.rm_search.eta_step_deg = a.rm_search_eta_step;
  const std::string bad = o.Check();
  if (!bad.empty()) throw CommandError("invalid option: " + bad);
  if (!a.outputs_dir.empty()) PrepareOutputDir(a.outputs_dir, a.force);
  std::vector<PairsBenchRow> rows;
  try {
    rows = RunPairsBench(a.pairs, o, [](const PairsBenchRow& r, int i, int n) {
      if (r.ok) {
        std::fprintf(stderr, "[%d/%d] %s %-9s error %6.2f deg  %5.1f s\n", i, n, r.pair.c_str(), r.method.c_str(), r.error_deg, r.time_s);
      } else {
        std::fprintf(stderr, "[%d/%d] %s %-9s FAILED (%s)  %5.1f s\n", i, n, r.pair.c_str(), r.method.c_str(), r.message.c_str(), r.time_s);
      }
    });
  } catch (const std::runtime_error& e) {
    throw CommandError(e.what());
  }
  const std::vector<PairsBenchSummary> sum = SummarisePairsBench(rows, methods);
  const std::string table = FormatPairsBenchTable(sum);
  std::printf("%s: rotation error of R21 against gt.json (mean / median over solved pairs; shares over all pairs)\n%s",
              a.pairs.c_str(), table.c_str());
  if (a.out.empty()) return;
  nlohmann::json j;
  j["pairs_dir"] = a.pairs;
  j["methods"] = methods;
  for (const PairsBenchRow& r : rows) {
    j["rows"].push_back({{"pair", r.pair}, {"method", r.method}, {"ok", r.ok}, {"error_deg", r.ok ? nlohmann::json(r.error_deg) : nlohmann::json()},
                         {"message", r.message}, {"time_s", r.time_s}, {"matches", r.matches}, {"inliers", r.inliers},
                         {"reflection_matches", r.reflection_matches}, {"reflection_inliers", r.reflection_inliers},
                         {"round_errors_deg", r.round_errors_deg}, {"round0_rm_scores", r.round0_rm_scores}, {"kept_round", r.kept_round}, {"rm_search_kept", r.rm_search_kept}, {"rm_search_error_deg", r.rm_search_error_deg},
                         {"silhouette_mismatch", r.silhouette_mismatch >= 0.0 ? nlohmann::json(r.silhouette_mismatch) : nlohmann::json(nullptr)},
                         {"R21", r.ok ? MatToJson(r.R21) : nlohmann::json(nullptr)}, {"gt_R21", MatToJson(r.gt_R21)}});
  }
  for (const PairsBenchSummary& s : sum) {
    j["summary"].push_back({{"method", s.method}, {"pairs", s.pairs}, {"failures", s.failures}, {"mean_deg", s.mean_deg},
                            {"median_deg", s.median_deg}, {"under_5", s.under5}, {"under_10", s.under10}, {"mean_time_s", s.mean_time_s}});
  }
  WriteJsonFile(j, a.out + "/pairs.json");
  std::ofstream(a.out + "/table.txt") << a.pairs << "\n" << table;
  std::printf("wrote %s/pairs.json and %s/table.txt\n", a.out.c_str(), a.out.c_str());
}

}  // namespace

void RegisterBenchCommand(CLI::App& app) {
  CLI::App* bench = app.add_subcommand("bench", "Benchmarks and studies");
  bench->require_subcommand(1);
  auto a = std::make_shared<BenchSolverArgs>();
  CLI::App* sub = bench->add_subcommand(
      "solver", "Synthetic solver study: failure vs correspondence counts, error vs noise and outliers");
  sub->add_option("--out", a->out, "output directory for solver_study.json / .png")->capture_default_str();
  sub->add_option("--sets", a->sets, "sets per point of the count curves")->check(kPositive)->capture_default_str();
  sub->add_option("--accuracy-sets", a->accuracy_sets, "sets per point of the noise/outlier curves")->check(kPositive)->capture_default_str();
  sub->add_option("--threads", a->threads, "worker threads")->check(CLI::Range(1, 256))->capture_default_str();
  sub->add_option("--seed", a->seed, "study seed")->capture_default_str();
  sub->add_option("--only", a->only, "subset: pixel-count reflection-count realistic noise outliers");
  sub->add_flag("--force", a->force, "overwrite existing outputs");
  sub->callback([a]() { RunBenchSolver(*a); });

  auto m = std::make_shared<BenchMatchArgs>();
  CLI::App* ms = bench->add_subcommand("match", "Match precision (normal maps and RMs) and match->solve rotation error on rendered pairs (random GBR + noise on GT normals)");
  ms->add_option("--pairs", m->pairs, "directory of pair directories (reflpose dataset output)")->required();
  m->model = CommittedModel("feature_normal_gbr");  // match's default
  ms->add_option("--model", m->model, "normal-map feature extractor (.pt)")->capture_default_str();
  ms->add_option("--rm-matcher", m->rm_matcher, "reflection matches: align (photometric eta sweep after step 1), sift, learned (--model-rmap) or none")
      ->check(CLI::IsMember({"align", "sift", "learned", "none"}))->capture_default_str();
  ms->add_option("--align-score", m->align_score, "--rm-matcher align: absdiff (1 - RMS log difference), correlation or concordance (Lin's)")
      ->check(CLI::IsMember({"absdiff", "correlation", "concordance"}))->capture_default_str();
  ms->add_option("--model-rmap", m->model_rmap, "RM feature extractor (.pt) for --rm-matcher learned");
  ms->add_option("--ratio", m->ratio, "RM ratio test")->capture_default_str();
  ms->add_option("--scales", m->scales, "test-time scales of the normal features (comma-separated)")->delimiter(',');
  ms->add_option("--seed", m->seed, "distortion seed")->capture_default_str();
  ms->add_flag("--solve", m->solve, "also run the two-step solver and report rotation errors");
  ms->add_flag("--no-step1-depth", m->no_step1_depth, "rows without depth: step 1 from pixels and normals alone (no integration of the normal maps)");
  ms->add_option("--depth-threshold", m->depth_threshold, "step 1's depth scale T_D [px]")->check(kPositive);
  ms->add_option("--depth-weight", m->depth_weight, "step 1's depth residual weight in the refit [1/px]")->check(kNonNegative);
  ms->add_flag("--no-refine-align", m->no_refine_align, "align matcher: the eta sweep alone, without refining all nine parameters (RM agreement + step 1's pixel + 3D score)");
  ms->add_option("--refine-pixel-weight", m->refine_pixel_weight, "align refinement: weight of step 1's pixel + 3D score")->capture_default_str();
  ms->add_option("--refine-etas", m->refine_etas, "align refinement: etas [deg] of the undistorted starts at step 1's (phi, theta)")->delimiter(',')->capture_default_str();
  ms->add_option("--canonical-sigma-mu-nu", m->canonical_sigma_mu_nu, "canonical prior: spread of the mu, nu estimates")->check(kPositive)->capture_default_str();
  ms->add_option("--canonical-sigma-lambda", m->canonical_sigma_lambda, "canonical prior: spread of the log lambda estimates")->check(kPositive)->capture_default_str();
  ms->add_option("--canonical-prior", m->canonical_prior, "align refinement: weight of a Gaussian prior centring both GBRs on each view's canonical-GBR estimate (0 = off)")->check(kNonNegative)->capture_default_str();
  ms->add_option("--silhouette-weight", m->silhouette_weight, "align refinement: weight of the silhouette-width term (view 1's mask width at phi against view 2's at theta; 0 = off)")->check(kNonNegative)->capture_default_str();
  ms->add_flag("--silhouette-retry", m->silhouette_retry, "align matcher: retry answers whose silhouette widths disagree (other refinements and RANSAC seeds)");
  ms->add_option("--silhouette-retry-threshold", m->silhouette_retry_threshold, "silhouette retry: largest relative width mismatch accepted")->check(kPositive)->capture_default_str();
  ms->add_option("--silhouette-retry-seeds", m->silhouette_retry_seeds, "silhouette retry: other RANSAC seeds tried")->check(kNonNegative)->capture_default_str();
  ms->add_option("--silhouette-retry-warp-rounds", m->silhouette_retry_warp_rounds, "silhouette retry: one more retry by warped matching with this many rounds (0 = none)")->check(kNonNegative)->capture_default_str();
  ms->add_option("--silhouette-retry-rotation-search", m->silhouette_retry_rotation_search, "silhouette retry: one more retry with this many rotation-search starts (0 = none; 4 before stop 42)")->check(kNonNegative)->capture_default_str();
  ms->add_option("--silhouette-sigma", m->silhouette_sigma, "silhouette-width term: spread of the width difference, as a fraction of the mean width")->check(kPositive)->capture_default_str();
  ms->add_option("--rotation-search-starts", m->rotation_search_starts, "align refinement: more starts from a grid search of R21 on the two RMs alone, GBRs at the canonical estimates (0 = off)")->check(kNonNegative)->capture_default_str();
  ms->add_option("--rotation-search-step", m->rotation_search_step, "rotation-search starts: phi, theta grid step [deg]")->check(CLI::Range(1.0, 90.0))->capture_default_str();
  ms->add_option("--rotation-search-eta-step", m->rotation_search_eta_step, "rotation-search starts: eta grid step [deg]")->check(CLI::Range(1.0, 90.0))->capture_default_str();
  ms->add_option("--rotation-search-max-eta", m->rotation_search_max_eta, "rotation-search starts: largest eta of the grid [deg]")->check(CLI::Range(0.0, 180.0))->capture_default_str();
  ms->add_option("--rotation-search-texels", m->rotation_search_texels, "rotation-search starts: RM1 texels scored per grid rotation")->check(CLI::Range(10, 100000))->capture_default_str();
  ms->add_option("--refine-starts", m->refine_starts, "align refinement: sweep maxima refined")->check(kNonNegative)->capture_default_str();
  ms->add_option("--refine-evals", m->refine_evals, "align refinement: Nelder-Mead evaluations per start (half per restart)")->check(kPositive)->capture_default_str();
  ms->add_option("--refine-restarts", m->refine_restarts, "align refinement: restarts per start while the score improves")->check(kNonNegative)->capture_default_str();
  ms->add_option("--refine-texels", m->refine_texels, "align refinement: RM texels scored per evaluation")->check(kPositive)->capture_default_str();
  ms->add_option("--refine-rows", m->refine_rows, "align refinement: pixel + 3D rows scored per evaluation")->check(kPositive)->capture_default_str();
  ms->add_option("--refine-screen-evals", m->refine_screen_evals, "align refinement: > 0 screens every start with this many evaluations and continues only the --refine-keep best (0 = all starts get the full budget)")->check(kNonNegative)->capture_default_str();
  ms->add_option("--refine-keep", m->refine_keep, "align refinement: starts continued after the screening")->check(kPositive)->capture_default_str();
  ms->add_flag("--diagnose", m->diagnose, "align matcher: per-pair step-1 angles and G21 against the truth and the sweep score at the chosen eta, the true eta and the true transfer (JSON \"diagnostics\")");
  ms->add_option("--max-pairs", m->max_pairs, "at most this many pairs (0 = all)")->capture_default_str();
  ms->add_flag("--swap-views", m->swap_views, "run every pair as (view 2, view 1); the rotation is mapped back to R21 (a test-time variant; no pixel precision)");
  ms->add_flag("--mirror-views", m->mirror_views, "mirror both views left to right (image, mask, normal x); the rotation is mapped back (a test-time variant; no pixel precision)");
  ms->add_option("--top-k", m->top_k, "also report the precision of each pair's K most distinctive matches")->check(kPositive)->capture_default_str();
  ms->add_option("--spread-fraction", m->spread_fraction, "candidate-spread filter fraction")->capture_default_str();
  ms->add_option("--noise", m->noise, "normal noise [deg]")->capture_default_str();
  ms->add_option("--threads", m->threads, "torch threads")->check(CLI::Range(1, 256))->capture_default_str();
  ms->add_flag("--no-distort", m->no_distort, "no GBR distortion");
  ms->add_flag("--no-mutual", m->no_mutual, "no mutual check");
  ms->add_flag("--guided", m->guided, "guided re-matching of the normal features under step 1's model");
  ms->add_option("--guided-rounds", m->guided_rounds, "guided re-matching rounds")->check(kPositive)->capture_default_str();
  ms->add_option("--guided-pixel", m->guided_pixel, "guided re-matching pixel gate [input px] (0 = step 1's T_I)")->check(kNonNegative)->capture_default_str();
  ms->add_option("--guided-normal", m->guided_normal, "guided re-matching normal gate [deg] (0 = step 1's T_N)")->check(kNonNegative)->capture_default_str();
  ms->add_option("--position-rounds", m->position_rounds, "position refinement rounds: step-1 inliers' view-2 positions moved to fit step 1's model, then step 1 re-run (0 = off)")->check(kNonNegative)->capture_default_str();
  ms->add_option("--position-window", m->position_window, "position refinement window [+- crop px]")->check(kPositive)->capture_default_str();
  ms->add_option("--position-prior", m->position_prior, "position refinement displacement prior [crop px] (0 = none)")->check(kNonNegative)->capture_default_str();
  ms->add_flag("--dense-step1,!--no-dense-step1", m->dense_step1, "refine step 1's model densely on the integrated depth and normal maps")->capture_default_str();
  ms->add_flag("--dense-rows-in-refinement,!--no-dense-rows-in-refinement", m->dense_rows_in_refinement, "the RM refinement scores the dense rows of --dense-step1 instead of the matched rows")->capture_default_str();
  ms->add_flag("--dense-rows-for-solver,!--no-dense-rows-for-solver", m->dense_rows_for_solver, "the solver starts from the dense rows of --dense-step1 instead of the matched rows")->capture_default_str();
  ms->add_option("--dense-rounds", m->dense.rounds, "dense step-1 rounds")->check(kNonNegative)->capture_default_str();
  ms->add_option("--dense-stride", m->dense.stride, "dense step-1: every n-th crop pixel of view 2")->check(kPositive)->capture_default_str();
  ms->add_option("--dense-iterations", m->dense.max_iterations, "dense step-1 Ceres iterations per round")->check(kPositive)->capture_default_str();
  ms->add_option("--dense-weight", m->dense.weight, "dense step-1 rows' total weight (matched inliers: 1)")->check(kPositive)->capture_default_str();
  ms->add_option("--dense-depth-scale", m->dense.depth_scale_px, "dense step-1 depth residual unit [input px]")->check(kPositive)->capture_default_str();
  ms->add_option("--dense-normal-weight", m->dense.normal_weight, "dense step-1 normal residual weight")->check(kNonNegative)->capture_default_str();
  ms->add_option("--dense-gate-depth", m->dense.gate_depth_px, "dense step-1 depth gate [input px]")->check(kPositive)->capture_default_str();
  ms->add_option("--integrate-robust-iterations", m->integrate.robust_iterations, "reweighted (Huber) solves after the least-squares integration of each crop's normals (0 = least squares)")->check(CLI::Range(0, 100))->capture_default_str();
  ms->add_option("--integrate-robust-scale", m->integrate.robust_scale, "the robust integration's scale [crop px]")->check(kPositive)->capture_default_str();
  ms->add_flag("--integrate-robust-cauchy,!--integrate-robust-huber", m->integrate.robust_cauchy, "the robust integration's weights: Cauchy (redescending) or Huber")->capture_default_str();
  ms->add_option("--align-sreg-exponent", m->align_sreg_exponent, "align matcher: exponent e of the s_reg^e prior on the eta sweep's RM score")->check(kNonNegative)->capture_default_str();
  ms->add_option("--rm-size", m->rm_size, "side of the estimated RMs [texels] (the learned RM matcher's model was trained at 128)")->check(CLI::Range(16, 512))->capture_default_str();
  ms->add_flag("--align-normal-mix,!--no-align-normal-mix", m->align_normal_mix, "align matcher (absdiff score): compare each texel with a fitted mix of view 2's values at the mirror and at the normal transfer (a diffuse base follows the normal)")->capture_default_str();
  ms->add_option("--align-diffuse-base", m->align_diffuse_base, "align matcher: subtract this share of each RM's diffuse base (a smooth lower envelope of both RMs under step 1's normal transfer) before scoring (0 = off)")->check(CLI::Range(0.0, 1.0))->capture_default_str();
  ms->add_option("--align-diffuse-base-min-share", m->align_diffuse_base_min_share, "align matcher: remove the diffuse base only where it holds at least this share of view 1's RM energy (0 = always)")->check(CLI::Range(0.0, 1.0))->capture_default_str();
  ms->add_option("--align-diffuse-base-order", m->align_diffuse_base_order, "align matcher: polynomial degree of the diffuse base (1-3)")->check(CLI::Range(1, 3))->capture_default_str();
  ms->add_option("--align-auto-mix", m->align_auto_mix, "align matcher: --align-normal-mix only where its sweep's fitted weight is at least this (0 = off)")->check(CLI::Range(0.0, 1.0))->capture_default_str();
  ms->add_flag("--oracle-warp", m->oracle_warp, "diagnosis: view 2's surface warped by the true point map G1 R21 G2^-1 before its features are extracted (no unwarped candidate)");
  ms->add_option("--warp-tilts", m->warp_tilts, "warped matching: view 2's surface rotated by these tilts [deg] about --warp-axes image-plane axes; the candidate (or the unwarped rows) with the most step-1 inliers is kept")->delimiter(',');
  ms->add_option("--warp-rounds", m->warp_step1_rounds, "warped matching from step 1's model: view 2's surface warped by G21^-T, its features re-extracted, re-matched, step 1 again, this many rounds (0 = off; docs/matching.md \"Warped matching\")")->check(kNonNegative)->capture_default_str();
  ms->add_option("--distinct-weight", m->distinct_weight, "> 0: each pixel row weighs ((f - r) / f)^P in step 1 and the solver, r its second-best / best similarity, f the spread fraction (MatchPipelineOptions::distinct_weight_power; 0 = off)")->check(kNonNegative)->capture_default_str();
  ms->add_option("--shape-weight", m->shape_weight, "> 0: each normal descriptor also carries its pixel's GBR-invariant shape channel with this weight (MatchPipelineOptions::normal_shape_weight; 0 = off)")->check(kNonNegative)->capture_default_str();
  ms->add_flag("--canonical-gbr", m->canonical_gbr, "the normal-map extractor sees each crop's normals at their canonical GBR (core/gbr.h CanonicalGbr)");
  ms->add_flag("--warp-keep-unwarped", m->warp_keep_unwarped, "--warp-rounds: also run without the warp and keep the answer whose RM refinement objective is larger (costs both runs)");
  ms->add_flag("--warp-only-if-more", m->warp_only_if_more, "--warp-rounds: keep a round only when it gives more step-1 inliers (else the rounds stop)");
  ms->add_option("--warp-axes", m->warp_axes, "warped matching: axis directions per tilt (evenly over 360 deg)")->check(kPositive)->capture_default_str();
  ms->add_flag("--second-step1", m->second_step1, "align matcher: a second step-1 candidate from the rows outside the first's inliers; the answer with the larger refinement objective is kept");
  ms->add_option("--ransac-min-iterations", m->ransac_min_iterations, "step 1's RANSAC: hypotheses at least, before early stopping")->capture_default_str();
  ms->add_option("--ransac-max-iterations", m->ransac_max_iterations, "step 1's RANSAC: hypotheses at most")->capture_default_str();
  ms->add_option("--ransac-seed", m->ransac_seed, "step 1's RANSAC seed (the matcher's step 1 and the solve)")->capture_default_str();
  ms->add_option("--align-diff-cap", m->align_diff_cap, "align matcher (absdiff score, without --align-radial-gain): cap each texel's log difference at this before the RMS (0 = off; default " + std::to_string(RmAlignOptions{}.diff_cap).substr(0, 4) + ")")->check(CLI::NonNegativeNumber);
  ms->add_flag("--align-symmetric", m->align_symmetric, "align matcher (absdiff score): score each transfer in both directions (view 1's texels in view 2's map and back) and average");
  ms->add_option("--normal-smooth", m->normal_smooth, "matcher: smooth each crop's normals by a Gaussian of this sigma [working px] within the mask before the features, step 1 and the RMs (0 = off; default " + std::to_string(MatchPipelineOptions{}.normal_smooth_sigma).substr(0, 4) + ")")->check(CLI::NonNegativeNumber);
  ms->add_option("--rm-normal-smooth", m->rm_normal_smooth, "RM estimation: smooth the normals by a Gaussian of this sigma [working px] within the mask before splatting (0 = off; default " + std::to_string(RmEstimateOptions{}.normal_smooth_sigma).substr(0, 4) + ")")->check(CLI::NonNegativeNumber);
  ms->add_flag("--align-radial-gain,!--no-align-radial-gain", m->align_radial_gain, "align matcher (absdiff score): remove a Fresnel-like gain of -n_z shared by both RMs before scoring")->capture_default_str();
  ms->add_option("--align-family-measure", m->align_family_measure, "align matcher: weight f of the GBR prior's volume factor along step 1's family in the eta sweep, (sin^2 eta)^(f e) on its score (0 = off; default " + std::to_string(RmAlignOptions{}.family_measure).substr(0, 4) + ")")->check(CLI::NonNegativeNumber);
  ms->add_option("--refine-family-measure", m->refine_family_measure, "align matcher: the same in the refinement, (sin^2 eta)^(f e) on its RM score and f w log(sin^2 eta) beside the canonical prior of weight w (0 = off; default " + std::to_string(RmAlignOptions{}.refine_family_measure).substr(0, 4) + ")")->check(CLI::NonNegativeNumber);
  ms->add_option("--refine-sreg-exponent", m->refine_sreg_exponent, "align matcher: exponent of the s_reg prior during the refinement")->check(kNonNegative)->capture_default_str();
  ms->add_option("--out", m->out, "per-pair JSON");
  ms->add_flag("--force", m->force, "overwrite --out");
  ms->callback([m]() { RunBenchMatch(*m); });

  auto sh = std::make_shared<BenchShapeArgs>();
  CLI::App* ss = bench->add_subcommand("shape", "Single-view normal and RM accuracy on pairs with ground-truth normals, against the silhouette baseline");
  ss->add_option("--pairs", sh->pairs, "directory of pair directories (with normal{1,2}.exr)")->required();
  ss->add_option("--model", sh->model, "single-view model (.pt)")->capture_default_str();
  ss->add_option("--max-pairs", sh->max_pairs, "at most this many pairs (0 = all)")->capture_default_str();
  ss->add_option("--iterations", sh->iterations, "RM / normal alternations (0 = the model's)")->capture_default_str();
  ss->add_flag("--flip-average", sh->flip_average, "test-time averaging over the four image flips");
  ss->add_option("--threads", sh->threads, "torch threads")->check(CLI::Range(1, 256))->capture_default_str();
  ss->add_option("--viz", sh->viz, "figure PNG of the first views (image, GT, predictions, RMs)");
  ss->add_option("--viz-count", sh->viz_count, "views in the figure")->capture_default_str();
  ss->add_flag("--no-integrate", sh->no_integrate, "skip the depth-grid fit");
  ss->add_flag("--silhouette", sh->silhouette, "baseline only (no model)");
  ss->add_flag("--lookup-report", sh->lookup_report, "diagnosis: errors of the explicit RM lookup (nn/sfs_net.h RmLookup) in the ground-truth and the model's RMs, then exit");
  ss->add_option("--lookup-cells", sh->lookup_cells, "--lookup-report: lookup grid side")->capture_default_str();
  ss->add_option("--out", sh->out, "per-view JSON");
  ss->add_flag("--force", sh->force, "overwrite --out / --viz");
  ss->callback([sh]() { RunBenchShape(*sh); });
  auto bp = std::make_shared<BenchPairsArgs>();
  // Study options under their own headings of --help, apart from what every run needs.
  static const std::string kGtNormalsGroup = "Study: ground-truth normals instead of the networks'";
  static const std::string kRmSearchGroup = "Study: the rm-search method's search (defaults are the method's)";
  CLI::App* ps = bench->add_subcommand("pairs", "Relative-pose error of the full method, its ablations and the baselines on pair directories");
  ps->add_option("--pairs", bp->pairs, "directory of pair directories (view*.exr, mask*.png, gt.json)")->required();
  ps->add_option("--method", bp->methods, "full, no-rm, no-joint, no-aug, colmap, sift, ortho-sfm, identity (reference: R21 = I), rm-search (the rotation from the two RMs alone) (repeat or comma-separate), or all")
      ->delimiter(',')->capture_default_str();
  ps->add_option("--max-pairs", bp->max_pairs, "at most this many pairs (0 = all)")->capture_default_str();
  AddEstimateCliOptions(ps, &bp->common);
  ps->add_flag("--gt-normals", bp->gt_normals, "the estimate methods take each pair's ground-truth normals (normal1/2.exr) under a random GBR per view plus noise, drawn as `bench match` draws them, instead of the networks', with the matcher's and solver's library defaults")->group(kGtNormalsGroup);
  ps->add_option("--gt-noise", bp->gt_noise, "--gt-normals: noise on the distorted normals [deg]")->check(CLI::NonNegativeNumber)->capture_default_str()->group(kGtNormalsGroup);
  ps->add_option("--gt-seed", bp->gt_seed, "--gt-normals: seed of the GBR and noise draws (that of `bench match --seed`)")->capture_default_str()->group(kGtNormalsGroup);
  ps->add_flag("--rm-search-no-silhouette", bp->rm_search_no_silhouette, "rm-search: search every (phi, theta), not only the silhouettes' width curve W1(phi) = W2(theta) of the input masks")->group(kRmSearchGroup);
  ps->add_option("--rm-search-silhouette-weight", bp->rm_search_silhouette_weight, "rm-search: weight of the width term in the refinement")->check(CLI::NonNegativeNumber)->capture_default_str()->group(kRmSearchGroup);
  ps->add_option("--rm-search-phi-step", bp->rm_search_phi_step, "rm-search: phi step of the width curve's grid [deg]")->check(CLI::Range(0.1, 90.0))->capture_default_str()->group(kRmSearchGroup);
  ps->add_option("--rm-search-max-angle", bp->rm_search_max_angle, "rm-search: only rotations of at most this angle [deg] (a prior; 180 = none)")->check(CLI::Range(1.0, 180.0))->capture_default_str()->group(kRmSearchGroup);
  ps->add_option("--rm-search-keep", bp->rm_search_keep, "rm-search: grid maxima refined by Nelder-Mead")->check(CLI::PositiveNumber)->capture_default_str()->group(kRmSearchGroup);
  ps->add_option("--rm-search-eta-step", bp->rm_search_eta_step, "rm-search: eta grid step [deg]")->check(CLI::Range(0.5, 90.0))->capture_default_str()->group(kRmSearchGroup);
  ps->add_option("--model-normal-noaug", bp->model_normal_noaug, "extractor trained without GBR augmentation (no-aug)")->capture_default_str();
  ps->add_option("--out", bp->out, "output directory: pairs.json (per-pair rows, summary) and table.txt");
  ps->add_option("--outputs-dir", bp->outputs_dir, "write every estimate's outputs (pose.json, matches.png, cameras.png, ...) here");
  ps->add_flag("--force", bp->force, "write into non-empty output directories");
  ps->callback([bp]() { RunBenchPairs(*bp); });
}

}  // namespace reflpose::cli
