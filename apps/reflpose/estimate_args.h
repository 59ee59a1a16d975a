// The options `reflpose estimate`, `reflpose bench pairs` and `reflpose demo` share: model
// paths, rounds, threads, seed, solver thresholds, guided matching. One definition of their
// flags, defaults and checks (models must exist) for the three subcommands.
#pragma once

#include <CLI/CLI.hpp>
#include <cstdint>
#include <string>

#include "reflpose/pipeline/estimate.h"

namespace reflpose::cli {

struct EstimateCliArgs {
  std::string model_sfs;     // default: models/sfs/model.pt of the source tree
  std::string model_normal;  // default: models/feature_normal_gbr/model.pt
  int rounds = 3, threads = 2;
  double normal_threshold = 20.0, reflection_threshold = 10.0;
  uint64_t seed = 1;
  bool guided = false, no_refine_align = false, step1_depth = false, second_step1 = false;
  int warp_rounds = 0;
  bool warp_keep_unwarped = false;
  double canonical_prior = RmAlignOptions{}.canonical_prior_weight;
  double family_measure = RmAlignOptions{}.family_measure;
  bool silhouette_retry = MatchPipelineOptions{}.silhouette_retry;
  bool dense_step1 = EstimateOptions{}.matcher.dense_step1;
  EstimateCliArgs();
};

// Adds --model-sfs, --model-normal, --rounds, --threads, --seed, --normal-threshold,
// --reflection-threshold, --guided, --no-refine-align, --step1-depth, --second-step1 and --[no-]dense-step1 to `sub`.
void AddEstimateCliOptions(CLI::App* sub, EstimateCliArgs* a);

// EstimateOptions from the flags; throws CommandError when a model file is missing or an
// option is invalid (EstimateOptions::Check).
EstimateOptions MakeEstimateOptions(const EstimateCliArgs& a);

}  // namespace reflpose::cli
