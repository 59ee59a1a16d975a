// The options `reflpose estimate`, `reflpose bench pairs` and `reflpose demo` share: model
// paths, rounds, threads, seed, solver thresholds, and the matcher's options, which `reflpose
// match` shares too (MatcherCliArgs). One definition of their flags, defaults and checks (models
// must exist) for the four subcommands.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>

#include "reflpose/pipeline/estimate.h"

namespace reflpose::cli {

// The matcher's options that `match`, `estimate`, `bench pairs` and `demo` all take.
struct MatcherCliArgs {
  bool guided = false, no_refine_align = false, second_step1 = false;
  int warp_rounds = 0;
  bool warp_keep_unwarped = false;
  double canonical_prior = RmAlignOptions{}.canonical_prior_weight;
  double family_measure = RmAlignOptions{}.family_measure;
  bool silhouette_retry = MatchPipelineOptions{}.silhouette_retry;
  int silhouette_retry_warp_rounds = MatchPipelineOptions{}.silhouette_retry_warp_rounds;
  bool dense_step1 = MatchPipelineOptions{}.dense_step1;
};

// Adds --guided, --no-refine-align, --second-step1, --warp-rounds, --warp-keep-unwarped,
// --canonical-prior, --family-measure, --silhouette-retry, --silhouette-retry-warp-rounds and --[no-]dense-step1 to `sub`.
void AddMatcherCliOptions(CLI::App* sub, MatcherCliArgs* a);

// Sets those options in `o`.
void ApplyMatcherCliArgs(const MatcherCliArgs& a, MatchPipelineOptions* o);

struct EstimateCliArgs {
  std::string model_sfs;     // default: models/sfs/model.pt of the source tree
  std::string model_normal;  // default: models/feature_normal_gbr/model.pt
  int rounds = 3, threads = 2;
  std::string keep_round = "best-rm";
  bool rm_search_candidate = false;
  double rm_search_max_angle = RmRotationSearchOptions{}.max_angle_deg;
  double normal_threshold = 20.0, reflection_threshold = 10.0;
  uint64_t seed = 1;
  bool step1_depth = false;
  MatcherCliArgs matcher;
  EstimateCliArgs();
};

// Adds --model-sfs, --model-normal, --rounds, --threads, --seed, --normal-threshold,
// --reflection-threshold, --step1-depth and the matcher's options (AddMatcherCliOptions) to `sub`.
void AddEstimateCliOptions(CLI::App* sub, EstimateCliArgs* a);

// EstimateOptions from the flags; throws CommandError when a model file is missing or an
// option is invalid (EstimateOptions::Check).
EstimateOptions MakeEstimateOptions(const EstimateCliArgs& a);

}  // namespace reflpose::cli
