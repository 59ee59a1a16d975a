// Reflection correspondences by dense photometric alignment of the two RMs (an
// alternative to descriptor matching, measured beside it in docs/matching.md). After
// step 1 the combined transform G21 and (phi, theta) are known and only eta is free; for
// every eta the decomposition gives R21, G1, G2 and so the texel-to-texel map of the
// mirrored environment between the two distorted RMs:
//   n1' -> n1 = Norm(G1^T n1') -> l2 = R21^T refl(n1) -> n2' = Norm(G2^-T refl^-1(l2)).
// The eta whose map makes the RMs agree best (correlation of log(1 + E / c) over the
// texels observed in both) wins; its texel pairs become reflection correspondences.
#pragma once

#include <optional>
#include <vector>

#include "reflpose/core/types.h"
#include "reflpose/rmap/rm_grid.h"
#include "reflpose/solver/decomposition.h"
#include "reflpose/solver/scores.h"

namespace reflpose {

enum class RmAlignScore {
  kCorrelation,    // Pearson correlation of log(1 + E / c_k), each map with its own c_k
  kAbsDifference,  // 1 - RMS difference of log(1 + E / c1), one scale for both maps
  kConcordance,    // Lin's concordance 2 cov / (var1 + var2 + (mean1 - mean2)^2) of log(1 + E / c1), one
                   // scale for both maps: like kAbsDifference, but a transfer onto flat regions scores low
};

struct RmAlignOptions {
  RmAlignScore score = RmAlignScore::kAbsDifference;
  float min_confidence = 0.3f;   // texels used on both sides
  double coarse_step_deg = 1.0;  // eta sweep over [0, 360)
  double fine_step_deg = 0.1;    // refinement within +- coarse step
  double min_overlap = 0.15;     // co-observed texels / observed RM1 texels, else no score
  int max_texels = 3000;         // RM1 texels used (an even subsample)
  GbrBounds gbr_bounds;          // eta whose decomposition is implausible is not scored
  double sreg_exponent = 0.1;    // score x s_reg^e (0 = no prior)
  // > 0: the GBR priors are read as densities over the GBRs, so along step 1's family (G21 fixed,
  // eta free) they need the family's volume factor: the parameter volume that maps onto one G21
  // grows as sin^2(eta) (exactly; the Jacobian of (R21, G1, G2) -> (G21, eta), docs/matching.md
  // "The family's volume factor"). Without it an identity-centred prior favours shorter tilts.
  // The sweep's score gets x (sin^2 eta)^(f x e) (e: the s_reg exponent, so that the factor has the
  // prior's temperature), f = family_measure; the refinement's objective the same factor on its RM
  // score (e = refine_sreg_exponent) and + f x canonical_prior_weight x log(sin^2 eta),
  // f = refine_family_measure. 0 = off.
  double family_measure = 0.0;
  double refine_family_measure = 0.0;
  // kAbsDifference: each texel is compared with the convex mix (1 - w) y_M + w y_N of view 2's value
  // at the mirror transfer (y_M) and at the normal transfer n2 = R21^T n1 (y_N: where a diffuse lobe,
  // a function of the world normal, lands), w in [0, 1] fitted per transfer by least squares
  // (docs/matching.md, "Where the errors are"; opt-in).
  bool normal_transfer_mix = false;
  // > 0 (the matcher, pipeline/matcher.h): the sweep first runs with normal_transfer_mix; when its
  // fitted weight w at the best eta is at least this (a diffuse-looking pair) the mix stays on for
  // the refinement, else the plain sweep and refinement run. 0 = off (normal_transfer_mix decides).
  double auto_mix_weight = 0.0;
  // > 0: before scoring, subtract this share of each RM's diffuse base (RemoveDiffuseBase below):
  // a smooth lower envelope of the two RMs under the normal transfer, which step 1's G21 fixes
  // for every eta. A base that is a function of the world normal (a dielectric's diffuse lobe)
  // carries no information on eta but pulls the mirror sweep toward small rotations. 0 = off.
  // Default on, with the share threshold below (chosen on the first 50 validation pairs, where
  // every conductor's share was below 0.63 and most dielectrics' above 0.67; docs/matching.md,
  // "Diffuse base").
  double diffuse_base = 1.0;
  int diffuse_base_order = 2;       // polynomial degree (2: 9 terms, 3: 16) of the base in the distorted normal
  int diffuse_base_iterations = 10; // lower-envelope rounds: fit, then clamp the data to the fit
  double diffuse_base_min_share = 0.65;  // the base is removed only where it holds at least this share of
                                        // view 1's RM energy (a diffuse-looking pair; RmAlignResult::base_share)
  bool radial_gain = false;      // kAbsDifference: before the RMS, remove the least-squares fit of a
                                 // gain shared by both views' maps, k1 (1 - c)^2 + k2 (1 - c)^5 of each
                                 // texel's undistorted -n_z (a Fresnel rim is fixed to the camera and
                                 // pulls the sweep toward eta = 0)
  // > 0 (kAbsDifference, without radial_gain): each texel's squared difference of log(1 + E / c)
  // is capped at diff_cap^2 before the RMS, so that a few texels of a bright, sharp light (large
  // values, large interpolation errors even at the true transfer) do not decide the score. With
  // normal_transfer_mix the weight w is the uncapped least-squares fit and the differences from the
  // mixed value are capped. Default 3 (chosen on the validation split, docs/matching.md "A cap on the RM
  // score's differences"); 0 = off.
  double diff_cap = 3.0;
  // kAbsDifference: the score of a transfer is the mean of view 1's texels scored in view 2's map and
  // view 2's texels scored in view 1's map through the inverse transfer (the sweep and the
  // refinement's search), so that neither map's support alone decides. Opt-in.
  bool symmetric = false;
  // Refinement (RefineRmAlignment): a local search of all nine parameters (phi, eta, theta,
  // both GBRs) for the best sum of the RM agreement and step 1's soft pixel + 3D score.
  bool refine = true;
  int refine_starts = 4;         // best sweep maxima (>= 10 deg apart) refined
  int refine_max_evals = 400;    // objective evaluations per start (Nelder-Mead), half per restart
                                 // (600 before: same accuracy on the validation split, 1.5x the time)
  int refine_restarts = 3;       // restarts from the optimum with a fresh simplex while it improves
  int refine_screen_evals = 150; // > 0: every start first gets this many evaluations, and only the
                                 // refine_keep best go on (full budget and restarts from there); 0: all
                                 // do (before: same accuracy on the validation split, 1.5x the time)
  int refine_keep = 4;           // starts continued after the screening
  int refine_texels = 400;       // RM1 texels scored during the search (the final rows use max_texels)
  double refine_sreg_exponent = 0.02;  // the s_reg prior's exponent during the search (the sweep's 0.1
                                       // costs the true GBRs of sigma 0.5 about 15% of the score)
  int refine_rows = 300;         // pixel + 3D rows scored during the search (an even subsample)
  double refine_pixel_weight = 3.0;  // weight of the pixel + 3D score against the RM score (1 before step 1 had depth)
  std::vector<double> refine_identity_etas_deg = {-50, -30, -15, 15, 30, 50};  // more starts: G1 = G2 = I at step 1's (phi, theta)
  // > 0: the refinement's objective gets - w x 0.5 x the squared deviation of both GBRs from
  // RmRefineInput's prior_g1, prior_g2 (the matcher sets them to each view's distortion as its
  // canonical GBR estimates it: core/gbr.h CanonicalGbr, G = C^-1), in units of
  // canonical_prior_sigma_* (the spread of that estimate's error on the first 50 validation
  // pairs). Default 0.03, chosen on those pairs (docs/matching.md, "Canonical-GBR prior"); 0 = off.
  double canonical_prior_weight = 0.03;
  double canonical_prior_sigma_mu_nu = 0.36;
  double canonical_prior_sigma_log_lambda = 0.35;
  // > 0 (opt-in; docs/matching.md "Rotation-search starts"): this many more refinement starts from
  // a grid search of R21 on the two RMs alone (RmRotationCandidates below, the GBRs fixed at the
  // prior's centres, or the identity without them), so that the refinement can leave step 1's
  // (phi, theta) when the pixel rows are wrong. The matcher runs the search; 0 = off.
  int rotation_search_starts = 0;
  // > 0: the refinement's objective gets - w x 0.5 x ((W1(phi) - W2(theta)) / (s x mean(W1, W2)))^2,
  // W_k = view k's silhouette width along an in-plane direction (RmRefineInput::widths1, 2): under
  // orthographic projection the object's extent along the rotation axis is the same in both views
  // (docs/matching.md, "Silhouette widths"). s = silhouette_sigma. 0 = off.
  double silhouette_weight = 0.0;
  double silhouette_sigma = 0.01;
  int max_corrs = 400;           // subsampling stride floor(pairs / max_corrs): all pairs when
                                 // fewer than 2 max_corrs, else max_corrs to 2 max_corrs rows
};

struct RmAlignResult {
  bool ok = false;
  double eta = 0.0;            // best eta [rad]
  double correlation = -1.0;   // the score at the best eta (correlation, or 1 - RMS difference)
  double second_best = -1.0;   // best correlation more than 20 deg away from eta
  int overlap = 0;             // co-observed texels at the best eta
  std::vector<ReflectionCorr> corrs;     // texel pairs at the best eta
  std::vector<Vec2> px1, px2;            // their texel coordinates (+0.5 centres)
  std::vector<double> sweep;             // correlation per coarse eta (-1: none)
  int plausible_etas = 0;                // coarse etas whose decomposition lies within gbr_bounds
  double base_share = -1.0;              // diffuse_base: share of view 1's confident RM energy (luminance) in its base (-1: off)
  double mix_weight = -1.0;              // normal_transfer_mix: the fitted w at the answer (-1: not mixed)
  double objective = -1.0;               // the refinement's objective at its answer (RM + pixel score + canonical
                                         // prior, without the silhouette term; -1: not refined)
  bool refined = false;                  // RefineRmAlignment replaced the sweep's answer with:
  Mat3 R21 = Mat3::Identity();           //   its rotation and GBRs
  Gbr g1, g2;
};

// The texel map above for one distorted view-1 normal: the distorted view-2 normal that
// mirrors the same environment direction, or nothing when it is not visible in view 2.
// Shared by the eta sweep and the RM training sampler's ground truth.
std::optional<Vec3> TransferReflectionNormal(const Vec3& n1_distorted, const Gbr& g1, const Mat3& R21,
                                             const Gbr& g2);

// The diffuse bases of two RMs (reflection layout, one size) whose distorted normals are related
// by the normal transfer n1' ~ G21 n2' (step 1's combined transform: the same for every eta).
// For each view, the per-channel minimum of its own value and the other view's value at the
// transferred normal (where both are observed; its own value elsewhere) is fitted with a
// polynomial of degree options.diffuse_base_order in the distorted normal, repeatedly clamping
// the data to the fit (options.diffuse_base_iterations rounds: a lower envelope under the
// highlights). A mirror's two RMs disagree under the normal transfer and their minimum is dark
// where either view sees a dark part of the environment, so its base stays low; a diffuse
// lobe agrees and is taken out. out1, out2: max(E - options.diffuse_base x base, 0), the
// confidences unchanged. Throws std::invalid_argument on grids of another layout or size.
// share (optional): the base's share of view 1's confident RM energy (luminance, before the factor).
void RemoveDiffuseBase(const RmGrid& rm1, const RmGrid& rm2, const Mat3& G21, const RmAlignOptions& options,
                       RmGrid* out1, RmGrid* out2, double* share = nullptr);

// rm1, rm2 in the reflection layout, of one size (std::invalid_argument otherwise).
RmAlignResult AlignRmsOverEta(const Step1Model& step1, const RmGrid& rm1, const RmGrid& rm2,
                              const RmAlignOptions& options = {});

// One transfer between the two views' distorted RMs: rotation and both GBRs.
struct RmTransfer {
  Mat3 R21 = Mat3::Identity();
  Gbr g1, g2;
  double score = -1.0;  // the RM score it was found with (-1: none)
};

// Step 1's model and hard thresholds the refinement scores the pixel + 3D rows with.
struct RmRefineInput {
  const Correspondences* rows = nullptr;  // pixel_normal rows (unit normals), step 1's frame
  double t_pixel_px = 5.0;
  double t_normal_rad = 0.349;
  double t_depth_px = 0.0;                // step 1's T_D (0: rows' depths ignored)
  // Centres of the canonical_prior_weight prior (both or none).
  std::optional<Gbr> prior_g1, prior_g2;
  // More starts for the search (e.g. RmRotationCandidates), after the sweep's and the undistorted ones.
  std::vector<RmTransfer> extra_starts;
  // Both views' silhouette widths (shape/silhouette.h MaskWidths) in the rows' pixel units, for
  // silhouette_weight; empty = no such term.
  std::vector<double> widths1, widths2;
};

// Refines the sweep's answer: from each of the refine_starts best local maxima of
// sweep.sweep (eta, and the decomposition of step 1's G21 there) and from undistorted starts
// (G1 = G2 = I, step 1's (phi, theta), eta in refine_identity_etas_deg), a Nelder-Mead search
// (screened: refine_screen_evals evaluations from every start, then the refine_keep best go on
// with refine_max_evals and up to refine_restarts restarts) over (phi, eta, theta, mu1, nu1, log lambda1, mu2, nu2,
// log lambda2) maximises
//   RM agreement (as in the sweep, with the s_reg^refine_sreg_exponent prior) + refine_pixel_weight x g1
// (step 1's soft score of the pixel + 3D rows under the combined transform of the
// parameters, offset = median pixel residual), GBRs kept within gbr_bounds. Step 1's G21 is
// only a start: its (phi, theta) come from a few pixels of parallax and are often tens of
// degrees off (docs/matching.md), which no eta can repair. Returns the result at the best
// parameters (refined = true: eta, score, rows, R21, GBRs) and, in *refined, their step-1 model
// (G21, angles, offset); returns `sweep` unchanged (and leaves *refined) when there is no sweep,
// no row, or no start reaches a scored transfer. Deterministic (starts run in parallel).
RmAlignResult RefineRmAlignment(const Step1Model& step1, const RmAlignResult& sweep, const RmGrid& rm1,
                                const RmGrid& rm2, const RmRefineInput& in, const RmAlignOptions& options,
                                Step1Model* refined);

// The sweep's score (same texels, scale and prior) of one given transfer (g1, R21, g2), e.g.
// the ground truth's in `bench match --diagnose`; -1 when rm1 has too few confident texels or
// the maps share too few. No plausibility check.
double RmAlignmentScore(const RmGrid& rm1, const RmGrid& rm2, const Gbr& g1, const Mat3& R21, const Gbr& g2,
                        const RmAlignOptions& options = {});

// Rotation from the two RMs alone (opt-in; `bench pairs --method rm-search`): no pixel or 3D
// rows and no GBR (G1 = G2 = I), R21 = Rz(phi) Rx(eta) Rz(-theta) maximising the sweep's score
// (RmAlignmentScore without the diffuse base, which needs step 1's G21) over a grid of
// (phi, theta) every step_deg and eta in [0, max_eta_deg] every eta_step_deg (grid_texels RM1
// texels), then Nelder-Mead from the keep best grid points on options.max_texels texels.
// The environment is the one thing the two views share when their single-view normals are
// too poor to match (docs/estimate.md, "Rotation from the RMs alone"). Deterministic.
struct RmRotationSearchOptions {
  double step_deg = 15.0;       // phi, theta grid step
  double eta_step_deg = 7.5;    // eta grid step
  double max_eta_deg = 90.0;    // eta grid end
  int grid_texels = 750;        // RM1 texels scored on the grid
  int keep = 5;                 // grid maxima refined
  int refine_evals = 150;       // Nelder-Mead evaluations per refined start
  // Both non-empty (shape/silhouette.h MaskWidths of the two views' input masks; SearchRmRotation
  // only): the search keeps to the silhouettes' width curve W1(phi) = W2(theta) (docs/matching.md,
  // "Silhouette widths"). The grid takes phi every curve_phi_step_deg and, for each, every theta in
  // [0, 360) where view 2's width crosses view 1's (linear between 0.25-deg samples), with eta as
  // above; Nelder-Mead maximises the score - silhouette_weight x 0.5 x (WidthMismatch /
  // silhouette_sigma)^2. Empty: the plain grid.
  std::vector<double> widths1, widths2;
  // SearchRmRotation only: only rotations of at most this angle are candidates (grid) and accepted
  // (Nelder-Mead): a prior that the two views are at most this far apart (beyond 90 deg they share
  // little of the surface). 180 = none.
  double max_angle_deg = 90.0;
  double curve_phi_step_deg = 5.0;
  double silhouette_weight = 0.1;
  double silhouette_sigma = 0.01;
  bool UsesWidths() const { return !widths1.empty() && !widths2.empty(); }
  // widths1/2 = shape/silhouette.h MaskWidths of the two views' input masks.
  void SetWidths(const Image& mask1, const Image& mask2);
  std::string Check() const;
};
struct RmRotationSearchResult {
  bool ok = false;
  Mat3 R21 = Mat3::Identity();
  double score = -1.0;          // at R21, on options.max_texels texels (without the silhouette term)
  double silhouette_mismatch = -1.0;  // WidthMismatch at R21 (-1 without widths)
  int evaluations = 0;
  std::string message;          // why not ok
};
// The thetas in [0, 2 pi) where view 2's width crosses view 1's width at phi (the silhouettes' width
// curve W1(phi) = W2(theta); tables of shape/silhouette.h MaskWidths), in increasing order, linear
// between 0.25-deg samples. Empty when a table is.
std::vector<double> WidthCurveThetas(const std::vector<double>& widths1, const std::vector<double>& widths2, double phi);

RmRotationSearchResult SearchRmRotation(const RmGrid& rm1, const RmGrid& rm2, const RmAlignOptions& options = {},
                                        const RmRotationSearchOptions& search = {});

// The grid of SearchRmRotation scored with the given GBRs (view 1's g1, view 2's g2) instead of
// the identity: the count best grid rotations at least min_separation_deg apart (geodesic), best
// first, each with g1, g2 and its grid score; no Nelder-Mead (search.keep and refine_evals are
// not used). Fewer (or none) when fewer grid points are scored. Deterministic.
std::vector<RmTransfer> RmRotationCandidates(const RmGrid& rm1, const RmGrid& rm2, const Gbr& g1, const Gbr& g2,
                                             int count, double min_separation_deg, const RmAlignOptions& options = {},
                                             const RmRotationSearchOptions& search = {});

}  // namespace reflpose
