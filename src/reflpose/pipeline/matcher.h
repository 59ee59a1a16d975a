// From two views' images, masks and normal maps to the correspondences `reflpose solve`
// reads (paper 3.5): crop to the mask and resample at the working size, estimate each
// view's RM, extract learned per-pixel features, match densely.
#pragma once

#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "reflpose/core/image.h"
#include "reflpose/core/types.h"
#include "reflpose/match/dense_match.h"
#include "reflpose/match/rm_sift.h"
#include "reflpose/pipeline/rm_align.h"
#include "reflpose/rmap/estimate.h"
#include "reflpose/shape/integrate.h"
#include "reflpose/solver/dense_step1.h"
#include "reflpose/solver/options.h"
#include "reflpose/solver/step1.h"

namespace reflpose {

class FeatureExtractor;  // nn/feature_extractor.h

struct ViewInput {
  Image image;    // linear RGB, any size
  Image mask;     // 1 channel, object where > 0.5
  Image normals;  // RGB = camera-frame unit normals (possibly GBR-distorted), 0 outside
};

// Square crop around the mask: input pixel p = origin + crop_pixel * (side / size).
struct Crop {
  double x0 = 0.0, y0 = 0.0;  // input coordinates of the crop's top-left corner [px]
  double side = 0.0;          // crop side in input pixels
  int size = 0;               // working resolution [px]
  bool clipped = false;       // the mask touches the input image's border (the object may extend beyond it)
  Vec2 ToInput(const Vec2& c) const { return Vec2(x0 + c.x() * side / size, y0 + c.y() * side / size); }
};

struct MatchPipelineOptions {
  int work_size = 128;           // working resolution (divisible by 8)
  double margin = 0.05;          // crop margin around the mask's bounding box (REFERENCE: 5%)
  // > 0 (MatchViews): each crop's normals are smoothed within the mask by a Gaussian of this sigma
  // [working px] (rmap/estimate.h SmoothNormalsInMask) before everything else: the features, step
  // 1's rows and depths and the RMs see the smoothed map. 0 = the normals as given.
  double normal_smooth_sigma = 0.0;
  std::string normal_model;      // normal-map feature extractor (.pt)
  // The normal_model already loaded (e.g. once for the estimate's rounds): used instead of
  // loading normal_model per call. Not for concurrent calls (SetScales changes it).
  std::shared_ptr<FeatureExtractor> normal_extractor;
  std::string rmap_model;        // RM feature extractor (.pt); used when rm_matcher == "learned"
  // Reflection correspondences: "align" (step 1 on the pixel rows, then the eta at which the
  // two RMs agree best, pipeline/rm_align.h), "sift" (SIFT on the RMs), "learned" (RM
  // feature extractor, rmap_model) or "none".
  std::string rm_matcher = "align";
  RmSiftOptions rm_sift;         // rm_matcher == "sift"
  RmAlignOptions rm_align;       // rm_matcher == "align"
  SolverOptions align_solver;    // rm_matcher == "align": the solver whose step 1 the alignment starts from
  DenseMatchOptions normal_match;  // candidate spread 0.95 within 5 px, mutual 5 px (at 128)
  DenseMatchOptions rm_match;      // ratio 0.9 beyond chord 0.2, mutual within chord 0.447 (cos 0.9)
  // Guided re-matching: after step 1 of align_solver on the first normal-map rows, every
  // view-1 pixel is matched again among the view-2 pixels its step-1 model allows (pixel
  // residual < T_I, both warped-normal angles < T_N, both warped normals facing), with the
  // same filters; step 1 is then re-run on the guided rows. Falls back to the first rows
  // (said in MatchResult::note) when step 1 fails on either set. Off by default: it raised
  // the precision on ground-truth normals (41 -> 45-47%) but not the solve, and made the
  // end-to-end estimate worse and slower (docs/matching.md, "Guided re-matching").
  bool guided = false;
  int guided_rounds = 1;          // re-matching rounds (each from the previous round's step 1)
  double guided_pixel_px = 0.0;   // gate T_I [input px]; 0 = step 1's pixel threshold
  double guided_normal_deg = 0.0; // gate T_N [deg]; 0 = step 1's normal threshold
  // Position refinement: after step 1 on the normal-map rows, every step-1 inlier's view-2
  // position moves, within +-position_window crop px on a position_step grid (bilinear,
  // renormalised normals, inside the mask), to where the row best fits step 1's model (the
  // exponent of step 1's soft score, plus |d|^2 / position_prior_px^2 when that is > 0);
  // step 1 is then re-run on the moved rows. position_rounds times; 0 = off.
  // Integrate each crop's normal map (shape/integrate.h) and give every row its depths
  // (PixelNormalCorr::d1, d2), which step 1 uses unless step1.depth_threshold_px is 0.
  bool integrate_depth = true;
  IntegrateOptions integrate;  // the integration of both crops (step 1's depths, the dense step)
  int position_rounds = 0;
  double position_window = 2.0;    // [crop px]
  double position_step = 0.25;     // [crop px]
  double position_prior_px = 0.0;  // [crop px]; 0 = no displacement prior
  // Dense refinement of step 1's model on the two crops' integrated depth and normal maps
  // (solver/dense_step1.h; the maps are integrated for it even when integrate_depth is off),
  // after position refinement and guided re-matching, before the RM alignment.
  // On by default (docs/matching.md, "Dense step 1").
  bool dense_step1 = true;
  DenseStep1Options dense;
  // dense_step1: the RM refinement's pixel score g1 is taken over the dense rows of the
  // refined model (DenseRefineStep1's dense_rows) instead of the matched rows.
  bool dense_rows_in_refinement = true;
  // dense_step1: the solver (SolverStart) starts from the dense rows instead of the matched rows.
  bool dense_rows_for_solver = false;
  std::vector<double> normal_scales = {1.0};  // test-time scale averaging of normal features
  // The normal-map extractor sees each crop's normals brought to their canonical GBR
  // (core/gbr.h CanonicalGbr) instead of the given ones; rows, RMs and step 1 keep the given
  // normals. Set from the model's sidecar ("canonical_gbr_input") or by hand.
  bool canonical_gbr_features = false;
  // > 0 (opt-in): each normal descriptor gets the GBR-invariant shape channel c0 of its pixel
  // (nn/feature_extractor.h NormalGeometryImage) appended as w (cos(pi/2 c0), sin(pi/2 c0)),
  // so that the similarity becomes (f1.f2 + w^2 cos(pi/2 (c0_1 - c0_2))) / (1 + w^2): pixels
  // whose local shape (elliptic, parabolic, hyperbolic) differs lose similarity. 0 = off.
  double normal_shape_weight = 0.0;
  // > 0: every pixel row gets the weight ((f - r) / f)^p in step 1 and the solver
  // (Correspondences::pixel_normal_weight), r its MatchResult::px_ratio and f the spread fraction
  // of normal_match: a distinctive match counts more in step 1's consensus. 0 = off (all 1).
  double distinct_weight_power = 0.0;
  // A second step-1 candidate (opt-in; align matcher): step 1 again on the normal-map rows
  // outside the first model's hard inliers (sequential RANSAC); the dense step and the RM
  // alignment run from each model, and the answer whose refinement objective is larger is kept.
  bool second_step1 = false;
  // Step 1's model given instead of RANSAC (its inliers rescored on the rows); used by second_step1.
  std::optional<Step1Model> step1_override;
  // Warped matching (opt-in; large tilts): view 2's crop surface (its integrated depth) moved
  // by each of these 3 x 3 point maps (view 2 -> view 1, pipeline/view_warp.h) and re-rendered
  // before its features are extracted; the rows keep view 2's own pixels and normals. Step 1
  // runs on every candidate's rows (and on the unwarped rows when warp2_with_identity), and
  // the candidate with the most step-1 inliers gives the rows. Empty = off.
  std::vector<Mat3> warp2;
  bool warp2_with_identity = true;
  // Warped matching from step 1's own model (opt-in, `--warp-rounds`; docs/matching.md "Warped
  // matching"): step 1 on the rows, then view 2's surface warped by that model's point map
  // G21^-T, its features extracted again, re-matched and step 1 run again, this many rounds. A
  // round's rows are kept whenever its step 1 succeeds (warp2_accept_any; false: only when they
  // give more step-1 inliers), else the rounds stop. 0 = off.
  int warp2_step1_rounds = 0;
  bool warp2_accept_any = true;
  // With warp2_step1_rounds (align matcher): the pipeline also runs without the warp, and of the
  // two answers the one whose RM refinement objective is larger is kept (step1_candidate 0 =
  // unwarped, 1 = warped), like second_step1. Opt-in; costs both runs.
  bool warp2_keep_unwarped = false;
  // Silhouette check (align matcher; docs/matching.md "Silhouette widths"): under orthographic
  // projection view 1's silhouette width along the rotation axis (direction phi) equals view 2's
  // (direction theta). Every answer's relative mismatch is reported (MatchResult::
  // silhouette_mismatch). With silhouette_retry, an answer whose mismatch exceeds
  // silhouette_retry_threshold is retried: with the silhouette term in the RM refinement
  // (rm_align.silhouette_weight = silhouette_retry_weight), with silhouette_retry_seeds other RANSAC
  // seeds for step 1 (with the term), with warped matching (silhouette_retry_warp_rounds rounds), and
  // with rotation-search starts (rm_align.rotation_search_starts = silhouette_retry_rotation_search;
  // off since stop 42: it changed no figure, docs/matching.md "Silhouette widths"); of the answers
  // within the threshold the one with the largest refinement objective is kept, else the one with the
  // smallest mismatch. Not where a mask touches its image's border (Crop::clipped).
  bool silhouette_retry = false;
  double silhouette_retry_threshold = 0.02;
  double silhouette_retry_weight = 0.1;
  int silhouette_retry_seeds = 2;
  int silhouette_retry_warp_rounds = 10;  // > 0: one more retry, warped matching with this many rounds (warp2_step1_rounds)
  int silhouette_retry_rotation_search = 0;  // > 0: one more retry with this many rotation-search starts
  // The retry's answers share the features, the crops' depth, the unwarped rows and step 1 per RANSAC
  // seed (formed once; the answers are the same as without the sharing, which is there for the tests).
  bool silhouette_retry_cache = true;
  // rm_align.rotation_search_starts > 0: the grid those starts come from (RmRotationCandidates).
  RmRotationSearchOptions rotation_search;
  float rm_min_confidence = 0.3f;  // RM texels matched (confidence of the estimate)
  RmEstimateOptions rm;          // RM estimation (reflection layout, 128)
  int min_mask_pixels = 500;     // fewer object pixels is an error
  int threads = 2;               // torch threads
  MatchPipelineOptions();
};

struct MatchResult {
  Correspondences corrs;                  // pixel_normal rows in input pixel coordinates
  Crop crop1, crop2;
  Image crop_normals1, crop_normals2;     // working-size normal maps
  Image crop_mask1, crop_mask2;
  RmGrid rm1, rm2;                        // estimated RMs (reflection layout)
  std::vector<Vec2> px1, px2;             // matched pixels in crop coordinates (per row)
  // Per pixel row: how distinctive its match is, the best similarity outside the spread radius
  // over the match's own (DenseMatch::second / similarity; lower = more distinctive, < the
  // spread fraction for every kept row; <= 0 when no view-2 pixel lies outside the radius).
  std::vector<float> px_ratio;
  std::vector<float> px_similarity;       // per pixel row: its cosine similarity (DenseMatch::similarity)
  std::vector<Vec2> rm_px1, rm_px2;       // matched RM texels (x = column + 0.5, y = row + 0.5; per reflection row)
  std::string note;                       // e.g. why there are no reflection rows
  int unguided_rows = 0;                  // normal-map rows before guided re-matching
  int positions_moved = 0;                // position refinement: rows moved in the last round
  double position_shift_px = 0.0;         // position refinement: their mean total shift [crop px]
  bool guided = false;                    // the rows come from guided re-matching
  bool dense_applied = false;             // dense_step1: step 1's model was refined densely
  DenseStep1Stats dense_stats;            // dense_step1: rounds, rows, depth residual spread
  std::vector<PixelNormalCorr> dense_rows;  // dense_step1: the refined model's dense rows (input px)
  Step1Model guided_gate;                 // guided: the step-1 model whose gate the final rows passed
  RmAlignResult align;                    // rm_matcher "align": the sweep's result (ok = false otherwise)
  std::vector<char> first_step1_inliers;  // step 1's hard inliers before the dense step and the refinement
  int step1_candidate = 0;                 // second_step1: the candidate kept (0 first, 1 second)
  int warp2_chosen = -1;                  // warp2: the candidate whose rows were kept (-1: unwarped);
                                          // warp2_step1_rounds: the last round kept (-1: none)
  std::vector<int> warp2_inliers;         // step-1 inliers of every warp2 candidate (unwarped last),
                                          // then of the unwarped rows and every warp2_step1_rounds round
  double other_candidate_objective = -1.0; // second_step1: the refinement objective of the other candidate (-1: none)
  double silhouette_mismatch = -1.0;       // align: WidthMismatch of the answer's R21 (-1: no answer, or a clipped mask)
  int silhouette_retries = 0;              // silhouette_retry: answers tried beside the first (0: it passed)
  int silhouette_candidate = 0;            // silhouette_retry: the answer kept (0: the first, k: the k-th retry)
  struct SilhouetteAnswer {                // silhouette_retry: every answer tried, in order (the first is 0)
    bool refined = false;
    Mat3 R21 = Mat3::Identity();           // the refinement's rotation (when refined)
    double objective = -1.0, mismatch = -1.0;
  };
  std::vector<SilhouetteAnswer> silhouette_answers;
  Step1Result step1;                      // step 1 (align_solver) on the final pixel rows, reusable by
                                          // SolveFromStep1; ok = false when neither "align" nor guided
  double time_crop_s = 0, time_rm_s = 0, time_features_s = 0, time_match_s = 0;  // [s]
  // Parts of time_match_s [s]: step 1 on the pixel rows (all its runs: position refinement and
  // guided re-matching included), the RM alignment's eta sweep, and its refinement.
  double time_step1_s = 0, time_sweep_s = 0, time_refine_s = 0;  // time_refine_s includes time_rotation_search_s
  double time_rotation_search_s = 0;
};

// Throws std::invalid_argument with a one-line reason: sizes differ between image, mask
// and normals, mask under min_mask_pixels, NaN/Inf pixels, zero or non-unit normals inside
// the mask (|n| outside [0.9, 1.1]). With require_normals false an empty normal map is
// accepted (single-view input: image and mask only).
void ValidateViewInput(const ViewInput& v, const std::string& name, int min_mask_pixels,
                       bool require_normals = true);

// Bilinear sample of im at (x, y) [px, pixel centres at +0.5] into out[0 .. channels); zero
// outside the image.
void SampleBilinear(const Image& im, double x, double y, float* out);

// Crops and resamples a view (bilinear; normals renormalised; mask thresholded at 0.5). An
// empty normal map stays empty.
ViewInput CropView(const ViewInput& v, int size, double margin, Crop* crop);

MatchResult MatchViews(const ViewInput& v1, const ViewInput& v2, const MatchPipelineOptions& options);

// The pixel rows and step-1 result the solver starts from (SolveFromStep1): the matcher's rows
// and step 1, or, with options.dense_rows_for_solver and dense rows, those rows (their hard
// inliers scored under step 1's model with align_solver's thresholds) and the reflection rows.
void SolverStart(const MatchResult& r, const MatchPipelineOptions& options, Correspondences* corrs, Step1Result* step1);

// The matching half of MatchViews on views already cropped to the working size (normals
// set), with their crops and RMs given (e.g. the joint refinement's two-view RMs). The
// result's time_crop_s and time_rm_s are 0.
MatchResult MatchCropped(const ViewInput& c1, const Crop& crop1, RmGrid rm1, const ViewInput& c2,
                         const Crop& crop2, RmGrid rm2, const MatchPipelineOptions& options);

}  // namespace reflpose
