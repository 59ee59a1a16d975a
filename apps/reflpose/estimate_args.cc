#include "estimate_args.h"

#include "reflpose/nn/feature_extractor.h"
#include "reflpose/nn/sfs_training.h"

#include <filesystem>

#include "commands.h"


namespace reflpose::cli {

EstimateCliArgs::EstimateCliArgs()
    : model_sfs(CommittedModel("sfs")),
      model_normal(CommittedModel("feature_normal_gbr")) {
  matcher.dense_step1 = EstimateOptions{}.matcher.dense_step1;  // off in `estimate` (EstimateOptions)
}

void AddMatcherCliOptions(CLI::App* sub, MatcherCliArgs* a) {
  sub->add_flag("--guided", a->guided, "guided re-matching of the normal features under step 1's model (off by default, docs/matching.md)");
  sub->add_flag("--dense-step1,!--no-dense-step1", a->dense_step1,
                "refine step 1's model densely on both views' integrated depth and normal maps before the RM alignment (docs/matching.md, \"Dense step 1\")")
      ->capture_default_str();
  sub->add_flag("--second-step1", a->second_step1,
                "a second step-1 candidate from the rows outside the first's inliers, the answer with the larger RM refinement objective kept (off by default: about twice the matching time; docs/matching.md)");
  sub->add_option("--warp-rounds", a->warp_rounds, "warped matching: view 2's surface warped by step 1's model, its features re-extracted and re-matched, step 1 again, this many rounds per matching (0 = off; about 0.3 s per round; docs/matching.md \"Warped matching\")")->check(kNonNegative)->capture_default_str();
  sub->add_flag("--warp-keep-unwarped", a->warp_keep_unwarped, "--warp-rounds: also match without the warp and keep the answer whose RM refinement objective is larger (costs both)");
  sub->add_option("--canonical-prior", a->canonical_prior, "RM refinement: weight of a Gaussian prior that centres both views' GBRs on each view's canonical-GBR estimate of its distortion (0 = off; docs/matching.md \"Canonical-GBR prior\")")->check(kNonNegative)->capture_default_str();
  sub->add_option("--family-measure", a->family_measure, "RM alignment: weight f of the GBR priors' volume factor along step 1's family, (sin^2 eta)^(f e) on the eta sweep's and the refinement's RM score and f w log(sin^2 eta) beside the canonical prior (0 = off; opt-in; docs/matching.md \"The family's volume factor\")")->check(kNonNegative)->capture_default_str();
  sub->add_flag("--silhouette-retry", a->silhouette_retry, "retry an answer whose silhouette widths disagree (the silhouette term in the RM refinement, other RANSAC seeds, warped matching; more accurate on GBR-distorted inputs, several times slower on the retried pairs; docs/matching.md \"Silhouette widths\")");
  sub->add_option("--silhouette-retry-warp-rounds", a->silhouette_retry_warp_rounds, "--silhouette-retry: rounds of its warped-matching retry (0 = no such retry)")->check(kNonNegative)->capture_default_str();
  sub->add_flag("--no-refine-align", a->no_refine_align,
                "RM alignment by the eta sweep alone, without refining all nine parameters (faster; docs/matching.md, \"Refined alignment\")");
}

void ApplyMatcherCliArgs(const MatcherCliArgs& a, MatchPipelineOptions* o) {
  o->guided = a.guided;
  o->second_step1 = a.second_step1;
  o->warp2_step1_rounds = a.warp_rounds;
  o->warp2_keep_unwarped = a.warp_keep_unwarped;
  o->rm_align.refine = !a.no_refine_align;
  o->rm_align.canonical_prior_weight = a.canonical_prior;
  o->rm_align.family_measure = o->rm_align.refine_family_measure = a.family_measure;
  o->silhouette_retry = a.silhouette_retry;
  o->silhouette_retry_warp_rounds = a.silhouette_retry_warp_rounds;
  o->dense_step1 = a.dense_step1;
}

void AddEstimateCliOptions(CLI::App* sub, EstimateCliArgs* a) {
  sub->add_option("--rounds", a->rounds, "joint refinement rounds (0 = none)")->check(kNonNegative)->capture_default_str();
  sub->add_option("--keep-round", a->keep_round, "the answer: the round whose pose scores best on round 0's RMs (best-rm), or the last round that solved (last, the paper's)")->check(CLI::IsMember({"last", "best-rm"}))->capture_default_str();
  sub->add_flag("--rm-search-candidate", a->rm_search_candidate, "opt-in: the rotation from round 0's RMs alone, on the silhouettes' width curve, competes with the rounds (best-rm)");
  sub->add_option("--rm-search-candidate-max-angle", a->rm_search_max_angle, "--rm-search-candidate: only rotations of at most this angle [deg] (a prior; 180 = none)")->check(CLI::Range(1.0, 180.0))->capture_default_str();
  sub->add_option("--model-sfs", a->model_sfs, "single-view model")->capture_default_str();
  sub->add_option("--model-normal", a->model_normal, "normal-map feature extractor")->capture_default_str();
  sub->add_option("--threads", a->threads, "torch threads")->check(CLI::Range(1, 256))->capture_default_str();
  sub->add_option("--seed", a->seed, "RANSAC seed")->capture_default_str();
  sub->add_option("--normal-threshold", a->normal_threshold, "solver T_N: 3D inlier threshold [deg]")->check(kPositive)->capture_default_str();
  sub->add_option("--reflection-threshold", a->reflection_threshold, "solver T_R: reflection inlier threshold [deg]")
      ->check(kPositive)->capture_default_str();
  sub->add_flag("--step1-depth", a->step1_depth,
                "step 1 also from the depth integrated from each view's normals, as `match` does (off by default here: docs/estimate.md, \"Depth in step 1\")");
  AddMatcherCliOptions(sub, &a->matcher);
}

EstimateOptions MakeEstimateOptions(const EstimateCliArgs& a) {
  EstimateOptions o;
  o.single_view.model = a.model_sfs;
  o.matcher.normal_model = a.model_normal;
  ApplyMatcherCliArgs(a.matcher, &o.matcher);
  if (a.step1_depth) {  // the matcher's defaults (MatchPipelineOptions, Step1Options, RmAlignOptions)
    o.matcher.integrate_depth = true;
    o.solver.step1.depth_threshold_px = Step1Options{}.depth_threshold_px;
    o.matcher.rm_align.refine_pixel_weight = RmAlignOptions{}.refine_pixel_weight;
  }
  o.rounds = a.rounds;
  o.keep_round = a.keep_round;
  o.rm_search_candidate = a.rm_search_candidate;
  o.rm_search.max_angle_deg = a.rm_search_max_angle;
  o.threads = a.threads;
  o.solver.step1.ransac.seed = a.seed;
  o.solver.step1.normal_threshold_deg = a.normal_threshold;
  o.solver.step2.reflection_threshold_deg = a.reflection_threshold;
  const std::string bad = o.Check();
  if (!bad.empty()) throw CommandError("invalid option: " + bad);
  for (const std::string& m : {a.model_sfs, a.model_normal}) {
    if (!std::filesystem::exists(m)) throw CommandError(m + ": model file not found");
  }
  // Loaded once here, so that a corrupt or wrong model file is refused before anything is
  // written (the pipeline loads them again; about 0.1 s).
  try {
    (void)SfsEstimator::Load(a.model_sfs, a.threads);
  } catch (const std::exception& e) {
    throw CommandError("--model-sfs " + a.model_sfs + ": " + e.what());
  }
  try {
    (void)FeatureExtractor::Load(a.model_normal, a.threads);
  } catch (const std::exception& e) {
    throw CommandError("--model-normal " + a.model_normal + ": " + e.what());
  }
  return o;
}

}  // namespace reflpose::cli
