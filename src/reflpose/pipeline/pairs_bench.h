// `reflpose bench pairs` (issue 6): every pair directory under a root through the full
// method, its ablations and the baselines, from the images and masks only (view*.exr,
// mask*.png); the rotation error against gt.json's R21. A method that fails on a pair is
// a failure row, never a dropped pair.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "reflpose/pipeline/baselines.h"
#include "reflpose/pipeline/estimate.h"

namespace reflpose {

// full, no-rm, no-joint, no-aug, colmap, sift, ortho-sfm, and the reference "identity"
// (R21 = I: its error is the true rotation angle, the level of an uninformative estimate).
const std::vector<std::string>& PairsBenchMethods();

struct PairsBenchOptions {
  std::vector<std::string> methods = {"full"};
  EstimateOptions estimate;           // the full method (ablations are derived from it)
  std::string no_aug_normal_model;    // no-aug: the feature extractor trained without GBR augmentation
  BaselineOptions baseline;           // sift, ortho-sfm, colmap
  int max_pairs = 0;                  // 0 = all
  std::string outputs_dir;            // non-empty: `reflpose estimate` outputs per pair and method
  // true: the estimate methods take each pair's ground-truth normals (normal1/2.exr) under a
  // random GBR per view and noise_deg of noise, drawn as `bench match` draws them (same seed,
  // same pairs: the same distorted maps), in place of the single-view networks' normals, with the
  // matcher's and solver's library defaults (MatchPipelineOptions, SolverOptions; model paths
  // kept) instead of estimate's (tuned for network normals). The joint refinement's own gain
  // on good normals.
  bool gt_normals = false;
  // rm-search: the search's options; with rm_search_silhouette (default) its widths are the two
  // input masks' (shape/silhouette.h MaskWidths): the search keeps to the silhouettes' width curve.
  RmRotationSearchOptions rm_search;
  bool rm_search_silhouette = true;
  double noise_deg = 3.0;
  uint64_t seed = 1;
  std::string Check() const;
};

struct PairsBenchRow {
  std::string pair, method;
  bool ok = false;
  double error_deg = -1.0;            // geodesic rotation error (when ok)
  std::string message;                // failure reason
  double time_s = 0.0;                // wall time of the method on the pair (outputs excluded)
  int matches = 0, inliers = 0;       // pixel(+3D) matches and inliers of the final solve
  int reflection_matches = 0, reflection_inliers = 0;
  std::vector<double> round_errors_deg;  // estimate methods: error after each round (-1: round failed)
  std::vector<double> round0_rm_scores;  // estimate methods: each round's EstimateRound::round0_rm_score
  int kept_round = -1;                   // estimate methods: EstimateResult::kept_round
  bool rm_search_kept = false;           // estimate methods: the RM search candidate's pose is the answer
  double rm_search_error_deg = -1.0;     // estimate methods: the RM search candidate's error (-1: not run or failed)
  double silhouette_mismatch = -1.0;     // estimate methods: the final pose's silhouette check (-1: not run)
  Mat3 R21 = Mat3::Identity();           // the answer (when ok)
  Mat3 gt_R21 = Mat3::Identity();        // gt.json's
};

struct PairsBenchSummary {
  std::string method;
  int pairs = 0, failures = 0;
  double mean_deg = -1, median_deg = -1;  // over solved pairs
  double under5 = 0, under10 = 0;         // shares of all pairs (failures count as not under)
  double mean_time_s = 0;
};

// progress(row, index, total) after every method on every pair.
std::vector<PairsBenchRow> RunPairsBench(const std::string& dir, const PairsBenchOptions& o,
                                         const std::function<void(const PairsBenchRow&, int, int)>& progress = {});

std::vector<PairsBenchSummary> SummarisePairsBench(const std::vector<PairsBenchRow>& rows,
                                                   const std::vector<std::string>& methods);
// The one summary table (plain text).
std::string FormatPairsBenchTable(const std::vector<PairsBenchSummary>& s);

}  // namespace reflpose
