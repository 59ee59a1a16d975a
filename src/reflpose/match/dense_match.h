// Exhaustive dense descriptor matching (paper 3.5; REFERENCE-NOTES "Matching"): cosine
// similarity of L2-normalised descriptors as blocked matrix products, a per-row filter
// (candidate spread for normal maps, ratio test for reflectance maps) and a mutual check.
#pragma once

#include <Eigen/Core>
#include <functional>
#include <string>
#include <vector>

#include "reflpose/core/types.h"

namespace reflpose {


enum class MatchFilter {
  kCandidateSpread,  // every candidate with sim >= spread_fraction * best lies within
                     // spread_radius of the best (normal maps: 0.95, 10 px)
  kRatio,            // best outside neighbourhood_radius of the best / best < ratio (RMs: 0.9)
};

struct DenseMatchOptions {
  MatchFilter filter = MatchFilter::kCandidateSpread;
  double spread_fraction = 0.95;     // kCandidateSpread: similarity fraction of the best
  double spread_radius = 10.0;       // kCandidateSpread: allowed spread [position units]
  double ratio = 0.9;                // kRatio: second / best similarity must be below
  double neighbourhood_radius = 0.2; // kRatio: candidates this close to the best are not "second"
  bool mutual = true;                // the reverse best match must land near the query
  double mutual_radius = 10.0;       // [position units] (RMs: chord of cos 0.9 = 0.447)
  double min_similarity = 0.0;       // best similarity must exceed this
  int block_rows = 1024;             // rows of view 1 per matrix product
  std::string Check() const;         // empty when valid
};

struct DenseMatch {
  int i = 0;                // row in view 1
  int j = 0;                // row in view 2
  float similarity = 0.0f;  // cosine similarity
  // The best similarity of a view-2 row outside the filter's radius around j (spread_radius for
  // kCandidateSpread, neighbourhood_radius for kRatio); -2 when every row is inside. second /
  // similarity ranks the matches by how distinctive they are (lower = more distinctive).
  float second = -2.0f;
};

// Optional gate on a block of similarities: called with the block's first view-1 row and the
// nb x N2 block S; entries it sets to kGatedOut (or any value <= -1) can neither be a best
// match, a spread candidate nor a column best (guided matching, pipeline/matcher.h).
using SimilarityGate = std::function<void(Eigen::Index row0, FeatureMatrix* S)>;
constexpr float kGatedOut = -2.0f;

// F1: N1 x D, F2: N2 x D (rows L2-normalised; not checked). P1: N1 x K, P2: N2 x K
// positions (pixels or unit directions) used by the filters. Throws std::invalid_argument
// on mismatched shapes or invalid options. Returns matches ordered by i.
std::vector<DenseMatch> MatchDense(const FeatureMatrix& F1, const FeatureMatrix& P1,
                                   const FeatureMatrix& F2, const FeatureMatrix& P2,
                                   const DenseMatchOptions& options, const SimilarityGate& gate = {});

// Normalises each row to unit length in place (zero rows stay zero).
void NormalizeRows(FeatureMatrix* F);

}  // namespace reflpose
