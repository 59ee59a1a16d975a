// `reflpose bench match`: precision of normal-map and RM matches on rendered pairs whose
// ground-truth normals are distorted by a random GBR and noise (issue 4 acceptance form),
// and optionally the rotation error of `reflpose solve` on the matches.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <functional>
#include <string>
#include <vector>

#include "reflpose/pipeline/matcher.h"
#include "reflpose/solver/options.h"

namespace reflpose {

struct MatchBenchOptions {
  MatchPipelineOptions matcher;  // model path and match filters
  bool distort = true;           // random GBR per view (mu, nu ~ 0.5 N(0,1), lambda = exp(0.5 N(0,1)))
  double noise_deg = 3.0;        // normal noise on top [deg]
  double correct_px = 3.0;       // a match is correct within this distance [input px]
  double correct_rm_deg = 5.0;   // a reflection match is correct within this angle [deg]
  bool solve = false;            // run the two-step solver on the matches
  SolverOptions solver;
  bool diagnose = false;         // fill MatchBenchPair::diag (align matcher: step 1 and the sweep against the truth)
  uint64_t seed = 1;             // distortion seed (per pair: derived)
  int max_pairs = 0;             // 0 = all
  // Test-time variants of the same (distorted) inputs, for studies of how the answers of one
  // pair vary: swap_views runs the pair as (view 2, view 1), mirror_views mirrors both views
  // left to right (image, mask, normal x). The rotation is mapped back to the pair's own frame
  // (R21 = R12^T; F R F with F = diag(-1, 1, 1)) before its error is taken; the pixel precision
  // is not measured (corr12.exr holds view 1's pixels).
  bool swap_views = false;
  bool mirror_views = false;
  int top_k = 200;               // precision of each pair's top_k most distinctive matches (MatchResult::px_ratio)
  // An oracle for the warped matching: view 2 warped by the true point map G1 R21 G2^-1 alone
  // (matcher.warp2 replaced per pair, no unwarped candidate). For diagnosis only.
  bool oracle_warp = false;
};

// Where the RM alignment goes wrong (`bench match --diagnose`, align matcher): step 1's
// (phi, theta) and G21 against the truth, and the sweep's score at its chosen eta, at the true
// eta with step 1's G21, and at the true transfer (applied GBRs and gt R21).
struct MatchAlignDiagnostics {
  bool valid = false;               // step 1 ran
  double gt_phi_deg = 0, gt_eta_deg = 0, gt_theta_deg = 0;  // branch of the truth nearest step 1's (phi, theta)
  double step1_phi_deg = 0, step1_theta_deg = 0;
  double step1_angle_error_deg = 0;  // max of |phi|, |theta| differences on that branch
  double step1_g21_rel_error = 0;    // ||G21 - G21_true||_F / ||G21_true||_F (both normalised)
  double chosen_eta_deg = -1;        // sweep's eta (-1: none)
  double chosen_score = -1;          // sweep's score there
  bool true_eta_plausible = false;   // step 1's G21 decomposes at the true eta within the GBR bounds
  double true_eta_score = -1;        // the score at the true eta with step 1's G21 (-1: implausible / none)
  double true_transfer_score = -1;   // the score of the true (g1, R21, g2)
  // The sweep (1 deg, 0.1 deg) run on the true G21, (phi, theta): the rotation error at its eta
  // (-1: no eta scored) and its score; tells the RM score's own error from step 1's.
  double true_g21_sweep_rotation_error_deg = -1, true_g21_sweep_score = -1;
  double true_g21_sweep_eta_deg = -1;  // the eta it chose [0, 360)
  double true_g21_true_eta_deg = -1;   // the eta of that (phi, theta) branch that gives the true R21
  // The same sweep on the pair's rendered RMs (rm*_reflection.exr) distorted by the applied GBRs:
  // with the estimated maps' confidence (only the values differ) and on the whole disk (-1: none).
  double true_g21_gtrm_sweep_eta_deg = -1, true_g21_gtrm_full_sweep_eta_deg = -1;
  // Step 1 re-run on oracle rows (each: G21 relative error, (phi, theta) error, rotation error of
  // the eta sweep on that model; -1 where step 1 or the sweep failed): [0] the correct matches as
  // read, [1] those with the view-2 position moved onto the truth and n2 read there (bilinear, full
  // resolution), [2] dense ground-truth rows (every 3rd visible view-1 pixel, n2 read at the truth).
  // [3] the correct matches at their matched positions with n1 and n2 read from the full-resolution
  // maps (bilinear) instead of the working-size crops.
  // [4] the rows of [1] with the view-2 positions moved off the truth by iid N(0, 0.7^2) px per
  // axis (the spread of the correct matches' errors) and n2 read there.
  // [5] G21 = A^-T of the point transform fitted (Huber IRLS) to the rows of [0] lifted to 3D with
  // the depth integrated from each view's distorted normal map (shape/integrate.h,
  // solver/point_transform.h), [6] the same by RANSAC over all the matcher's rows, [7] on the
  // rows of [2].
  static constexpr int kOracles = 8;
  double oracle_g21_rel_error[kOracles] = {-1, -1, -1, -1, -1, -1, -1, -1},
         oracle_angle_error_deg[kOracles] = {-1, -1, -1, -1, -1, -1, -1, -1},
         oracle_sweep_rotation_error_deg[kOracles] = {-1, -1, -1, -1, -1, -1, -1, -1};
  int oracle_rows[kOracles] = {0, 0, 0, 0, 0, 0, 0, 0};
  // Of the correct matches, the share whose view-2 normal (as read, full resolution) is closer to
  // n1 than the normal at the true position is (0.5 = no lean toward similar raw normals), and the
  // same against Norm(G12_true n1), the normal the truth predicts.
  double closer_raw_fraction = -1, closer_true_fraction = -1;
  // Lean of step 1's G21 toward the identity: with G and the true T scaled to unit Frobenius norm
  // (same sign), s = <G - T, I/sqrt(3) - T> / |I/sqrt(3) - T|^2 (0: none, 1: G = I).
  double lean_toward_identity = 0;
  Mat3 step1_g21 = Mat3::Zero(), true_g21 = Mat3::Zero(), oracle_g21[kOracles];
  double refined_rotation_error_deg = -1;  // --refine-align: the refined transfer's rotation error (-1: not refined)
};

struct MatchBenchPair {
  std::string name;
  std::string material;   // material class (scene.json's type, or gt.json's metallic; "" when neither)
  int matches = 0;
  int correct = -1;       // within correct_px of the ground truth (corr12.exr); -1: no corr12.exr
  double precision = 0.0; // correct / matches (0 when no match or no ground truth)
  int verified = -1;         // matches that are inliers of the matcher's final step-1 model (0 when
                             // step 1 failed; -1: step 1 not run, e.g. --rm-matcher none, or no ground truth)
  int verified_correct = -1; // of those, correct
  // The pair's top_k most distinctive matches (smallest MatchResult::px_ratio; all of them when
  // fewer): how many, and how many correct (-1: no ground truth); the same among the verified ones.
  int top = 0, top_correct = -1;
  int top_verified = 0, top_verified_correct = -1;
  int top_similar = 0, top_similar_correct = -1;  // the same, ranked by similarity (largest first)
  int dense_rows = -1;       // dense step 1 (MatchResult::dense_rows): rows of its refined model (-1: not
                             // applied, or no ground truth)
  int dense_correct = -1;    // of those, within correct_px of the ground truth
  int rm_matches = 0;     // reflection correspondences
  int rm_correct = 0;     // within correct_rm_deg (from the GBRs applied and gt.json's R21)
  double rm_precision = 0.0;
  int warp2_chosen = -1;      // MatchResult::warp2_chosen
  std::vector<int> warp2_inliers;  // MatchResult::warp2_inliers
  double step1_score = -1.0;  // g1 of the matcher's final step-1 model (-1: step 1 did not run or failed)
  double align_score = -1.0, align_objective = -1.0;  // align matcher: RM score at the answer, refinement objective (-1: none)
  double silhouette_mismatch = -1.0;  // align matcher: the answer's silhouette width mismatch (-1: none)
  int silhouette_candidate = 0;       // silhouette retry: the answer kept (0: the first)
  // silhouette retry: every answer tried (the refinement's rotation error [deg], -1 when not refined;
  // its objective and mismatch), for studies of the choice
  std::vector<std::array<double, 3>> silhouette_answers;
  double align_base_share = -1.0;  // align matcher with --align-diffuse-base: the base's share of view 1's RM energy (-1: none)
  double align_mix_weight = -1.0;  // align matcher with the mirror / normal mix: its fitted weight at the answer (-1: none)
  double time_s = 0.0;    // features + matching (both kinds) [s]
  double time_features_s = 0.0, time_step1_s = 0.0, time_sweep_s = 0.0, time_refine_s = 0.0;  // parts of time_s [s]
  bool solved = false;    // solve: eta resolved
  double rotation_error_deg = -1.0;  // solve: geodesic error of R21 (-1 when not solved)
  Mat3 R21 = Mat3::Identity();       // solve: the estimated R21 (when solved)
  std::string solver_message;
  std::string match_note;  // the matcher's note (guided re-matching, RM alignment)
  double time_solve_s = 0.0;
  MatchAlignDiagnostics diag;
};

// MatchBenchOptions::swap_views / mirror_views: the variant's rotation of a pair's R21 (R21 =
// cam1_from_cam2: n1 = R21 n2): swapped R21^T, mirrored F R21 F (F = diag(-1, 1, 1)), both
// F R21^T F. The map is its own inverse, so it also takes a variant's answer back.
Mat3 ViewVariantRotation(const Mat3& R21, bool swap, bool mirror);

// A view mirrored left to right: image, mask and normals (pixel x -> width - 1 - x, n_x negated).
// The mirrored scene is a valid scene (shape and environment mirrored with it).
void MirrorView(ViewInput* v);

// The material class of a pair directory: scene.json's material type (`reflpose dataset`:
// "conductor", "dielectric", "lambert", "neural"), else gt.json's Principled BSDF
// (../shared/pairs: "conductor" when metallic >= 0.5, else "dielectric"); "" when neither says
// (missing or malformed files included).
std::string ReadPairMaterial(const std::filesystem::path& dir);

// Pair directories need view1/2.exr, mask1/2.png, normal1/2.exr and gt.json (R21);
// corr12.exr (reflpose dataset) gives the pixel precision, without it (e.g. Blender
// pairs) only RM precision and rotation errors are reported.
std::vector<MatchBenchPair> RunMatchBench(const std::string& dir, const MatchBenchOptions& o,
                                          const std::function<void(const MatchBenchPair&, int, int)>& progress = {});

}  // namespace reflpose
