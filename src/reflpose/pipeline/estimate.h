// Two photos in, relative camera pose and shape out (issue 6; paper 3.5-3.6): single-view
// shape for each image, normal-map features and dense matching, reflection
// correspondences, the two-step solver, then joint refinement rounds:
//   (a) undistort both normal maps with the estimated G1, G2 and consolidate them under the
//       current pose (matched surface points get one normal in 3D, n1 = R21 n2; the
//       correction is spread smoothly over each map),
//   (b) re-estimate both RMs from the samples of both views (the environment is shared:
//       a view-2 sample's reflection direction maps into view 1 through R21),
//   (c) re-match and re-solve.
// The GBRs of successive rounds compose (G_total = G_round1 G_round2 ...), so the reported
// gbr1 / gbr2 relate the final solve to the single-view networks' raw normals.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "reflpose/core/image.h"
#include "reflpose/pipeline/matcher.h"
#include "reflpose/pipeline/rm_align.h"
#include "reflpose/pipeline/single_view.h"
#include "reflpose/solver/no_rm.h"
#include "reflpose/solver/two_step.h"

namespace reflpose {

struct EstimateOptions {
  SingleViewOptions single_view;   // single-view model, working size, depth fit
  MatchPipelineOptions matcher;    // normal feature model, reflection matcher (align by default)
  SolverOptions solver;            // two-step solver
  int rounds = 3;                  // joint refinement rounds (0 = the "no-joint" ablation)
  // Which round's pose is the answer: "best-rm" (default since stop 36): the round whose pose,
  // with its GBRs composed back to the input normals, scores best on round 0's RMs
  // (RmAlignmentScore; the maps estimated from the given or the networks' normals, before any
  // consolidation); or "last": the last round that solved, as in the paper. use_rm only
  // (docs/estimate.md, "Which round to keep").
  std::string keep_round = "best-rm";
  // Opt-in (best-rm only; docs/estimate.md, "The RM search as a candidate"): the rotation from
  // round 0's two RMs alone (SearchRmRotation with rm_search, its widths those of the two input
  // masks unless a crop is clipped: the silhouettes' width curve) competes with the rounds. It is
  // scored like them on round 0's RMs, with G1 = G2 = I (the input normals as they are); when it
  // scores best it is the answer (GBRs identity, the matches of round 0, no translation).
  bool rm_search_candidate = false;
  RmRotationSearchOptions rm_search;
  bool use_rm = true;              // false: the "no-rm" ablation (SolveNoRm, no RMs, no GBR)
  // When the two-step solver does not resolve eta (step 1 on noisy single-view normals
  // often gives a G21 with no plausible decomposition), "auto" retries with the w/o-RM
  // rotation standing in for G21 (paper supplement E): the RMs are aligned from it and step 2
  // resolves eta. "two-step" never retries. The strategy used is reported per round.
  std::string seed = "auto";
  double consolidate_sigma_px = 6.0;  // spread of a matched pixel's normal correction [working px]
  bool normalize_intensity = true; // divide both images by one common scale (median object luminance)
  int threads = 2;                 // torch threads (single view and features)
  // Normal maps in the input images' pixel frame and size (camera frame, unit inside the mask),
  // e.g. ground truth under a GBR or an external estimator's: given, they stand in for the
  // single-view networks' normals (both or neither; the networks do not run). Each is cropped
  // like its image (matcher.work_size, matcher.margin) and its RM splatted from it.
  Image normals1, normals2;
  // Differs from the matcher's defaults: no depth in step 1 (matcher.integrate_depth = false,
  // solver.step1.depth_threshold_px = 0), no dense step 1 (matcher.dense_step1 = false;
  // docs/estimate.md), the alignment refinement's pixel weight 1 and its full
  // search from every start (matcher.rm_align.refine_screen_evals = 0). On predicted normals the
  // integrated depth did not help (docs/estimate.md, "Depth in step 1"); the screening was
  // chosen on ground-truth normals (docs/matching.md, "Speed") and not measured here.
  EstimateOptions();
  std::string Check() const;       // empty when valid
};

struct EstimateRound {
  int round = 0;                   // 0 = before joint refinement
  bool ok = false;                 // pose estimated in this round
  std::string message;             // the solver's message when !ok
  Mat3 R21 = Mat3::Identity();     // this round's pose (valid when ok)
  Gbr g1, g2;                      // GBRs of this round's solve (relative to its input normals)
  int pixel_matches = 0, reflection_matches = 0;
  int pixel_inliers = 0, reflection_inliers = 0;
  double change_deg = 0.0;         // rotation change from the previous round [deg]
  // This round's pose (R21 and the GBRs composed back to the input normals) scored on round 0's
  // RMs (RmAlignmentScore; -1: not solved, no RMs, or the maps share too few texels).
  double round0_rm_score = -1.0;
  double mean_consolidation_deg = 0.0;  // (a): mean normal correction applied before the match [deg]
  std::string match_note;          // the matcher's note (e.g. the RM alignment's eta and score)
  std::string strategy;            // "two-step", "rotation-seeded" (after the two-step failed: why in seed_note) or "no-rm"
  std::string seed_note;
  double time_consolidate_s = 0, time_rm_s = 0, time_match_s = 0, time_solve_s = 0;  // [s]
};

// EstimateResult::silhouette_mismatch above this is reported as a likely wrong pose.
constexpr double kSilhouetteMismatchWarning = 0.02;

struct EstimateResult {
  bool ok = false;                 // a pose was estimated (eta resolved)
  std::string message;             // why not, when !ok
  Mat3 R21 = Mat3::Identity();     // cam1_from_cam2 (input frames)
  Gbr g1, g2;                      // total GBR of each view's network normals
  SolverReport report;             // the final round's solver report (its GBRs are the round's)
  NoRmResult no_rm;                // the final round's result with use_rm false
  std::vector<EstimateRound> rounds;
  int kept_round = -1;             // the round whose pose is the answer (keep_round; -1: none solved or the RM search's)
  struct RmSearchCandidate {       // EstimateOptions::rm_search_candidate
    bool ran = false, ok = false;
    bool kept = false;             // its pose is the answer
    Mat3 R21 = Mat3::Identity();
    double round0_rm_score = -1.0;     // RmAlignmentScore on round 0's RMs, G1 = G2 = I
    double silhouette_mismatch = -1.0; // WidthMismatch at R21 (-1 without widths)
    std::string message;
  } rm_search;
  SingleViewResult view1, view2;   // the single-view results (network normals, RM, depth)
  Image normals1, normals2;        // final working-size normals (undistorted, consolidated)
  RmGrid rm1, rm2;                 // final RMs (reflection layout)
  MatchResult match;               // the final round's matches
  double intensity_scale = 1.0;    // the images were divided by this
  // The final pose's silhouette check (shape/silhouette.h WidthMismatch of the input masks at the
  // pose's phi, theta; orthographic views agree within about 1%, docs/matching.md "Silhouette
  // widths"): -1 when there is no pose or a mask touches its image's border.
  double silhouette_mismatch = -1.0;
  double time_single_view_s = 0, time_match_s = 0, time_solve_s = 0, time_joint_s = 0, time_total_s = 0;
};

// progress(stage line) is called at the start and end of every stage. Throws
// std::invalid_argument with a one-line reason on bad input (see ValidateViewInput and
// EstimateSingleView) or options, std::runtime_error when a model cannot be loaded. A pose
// that cannot be estimated is not an exception: ok = false with the reason.
EstimateResult EstimatePose(const Image& image1, const Image& mask1, const Image& image2, const Image& mask2,
                            const EstimateOptions& options,
                            const std::function<void(const std::string&)>& progress = {});

// The rotation from the two views' RMs alone (`bench pairs --method rm-search`): one intensity
// scale for both images, the single view per image, the RMs splatted from the networks'
// normals (options.matcher.rm), then SearchRmRotation (pipeline/rm_align.h). No matching, no
// GBR. Throws like EstimatePose on bad input.
RmRotationSearchResult RmRotationFromImages(const Image& image1, const Image& mask1, const Image& image2,
                                            const Image& mask2, const EstimateOptions& options,
                                            const RmRotationSearchOptions& search = {});

// Spreads the per-match corrections that make matched normals agree in 3D (n1 = R21 n2,
// both moved half way) over each map, Gaussian-weighted by image distance (sigma) and
// fading to 0 far from every match. Inputs: working-size normal maps and masks, matched
// crop pixels and the inlier flags. Returns the mean correction angle [deg] over the
// matches; the maps are modified in place.
double ConsolidateNormals(Image* normals1, const Image& mask1, Image* normals2, const Image& mask2,
                          const std::vector<Vec2>& px1, const std::vector<Vec2>& px2, const std::vector<char>& inliers,
                          const Mat3& R21, double sigma_px);

// RMs of both views (reflection layout) from the samples of both: view 2's (normal,
// radiance) samples are mapped into view 1 by their reflection directions (l1 = R21 l2,
// n1 = refl^-1(l1)) and view 1's into view 2 by R21^T.
void EstimateTwoViewRms(const Image& normals1, const Image& image1, const Image& mask1, const Image& normals2,
                        const Image& image2, const Image& mask2, const Mat3& R21, const RmEstimateOptions& options,
                        RmGrid* rm1, RmGrid* rm2);

// G_a G_b as GBR parameters (the product of two GBRs is a GBR).
Gbr ComposeGbr(const Gbr& a, const Gbr& b);

}  // namespace reflpose
