#include "reflpose/match/dense_match.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>

#ifdef _OPENMP
#include <omp.h>
#endif

namespace reflpose {

std::string DenseMatchOptions::Check() const {
  if (!(spread_fraction > 0.0 && spread_fraction <= 1.0)) return "spread_fraction must be in (0, 1]";
  if (!(spread_radius >= 0.0) || !(neighbourhood_radius >= 0.0) || !(mutual_radius >= 0.0)) {
    return "radii must be >= 0";
  }
  if (!(ratio > 0.0 && ratio <= 1.0)) return "ratio must be in (0, 1]";
  if (block_rows < 1) return "block_rows must be >= 1";
  return "";
}

void NormalizeRows(FeatureMatrix* F) {
  for (Eigen::Index r = 0; r < F->rows(); ++r) {
    const float n = F->row(r).norm();
    if (n > 0.0f) F->row(r) /= n;
  }
}

std::vector<DenseMatch> MatchDense(const FeatureMatrix& F1, const FeatureMatrix& P1,
                                   const FeatureMatrix& F2, const FeatureMatrix& P2,
                                   const DenseMatchOptions& o, const SimilarityGate& gate) {
  const std::string bad = o.Check();
  if (!bad.empty()) throw std::invalid_argument("invalid match options: " + bad);
  if (F1.cols() != F2.cols()) throw std::invalid_argument("descriptor dimensions differ");
  if (P1.rows() != F1.rows() || P2.rows() != F2.rows() || P1.cols() != P2.cols()) {
    throw std::invalid_argument("positions must have one row per descriptor and equal width");
  }
  const Eigen::Index n1 = F1.rows(), n2 = F2.rows();
  std::vector<DenseMatch> out;
  if (n1 == 0 || n2 == 0) return out;
  const double r2_spread = o.spread_radius * o.spread_radius;
  const double r2_neigh = o.neighbourhood_radius * o.neighbourhood_radius;
  const double r2_mutual = o.mutual_radius * o.mutual_radius;

  std::vector<int> best_j(n1, -1);
  std::vector<float> best_s(n1, -2.0f);
  std::vector<float> second_s(n1, -2.0f);
  std::vector<char> keep(n1, 0);
  const FeatureMatrix F2t = F2.transpose();
  // The blocks are shared out among the threads in contiguous runs (schedule(static)); each thread
  // forms its blocks' products, scans their rows and keeps column maxima of its own. Merged in
  // thread order with a strict comparison, these give the first row of the best similarity, as a
  // serial pass over the blocks would.
  const Eigen::Index nblocks = (n1 + o.block_rows - 1) / o.block_rows;
  int nthreads = 1;
#ifdef _OPENMP
  nthreads = std::max<int>(1, std::min<Eigen::Index>(omp_get_max_threads(), nblocks));
#endif
  std::vector<std::vector<float>> col_best_t(nthreads, std::vector<float>(n2, -2.0f));
  std::vector<std::vector<int>> col_arg_t(nthreads, std::vector<int>(n2, -1));
#pragma omp parallel num_threads(nthreads)
  {
    int t = 0;
#ifdef _OPENMP
    t = omp_get_thread_num();
#endif
    std::vector<float>& col_best = col_best_t[t];
    std::vector<int>& col_arg = col_arg_t[t];
    FeatureMatrix S;
#pragma omp for schedule(static)
    for (Eigen::Index blk = 0; blk < nblocks; ++blk) {
      const Eigen::Index b0 = blk * o.block_rows;
      const Eigen::Index nb = std::min<Eigen::Index>(o.block_rows, n1 - b0);
      S.noalias() = F1.middleRows(b0, nb) * F2t;  // nb x n2 cosine similarities
      if (gate) gate(b0, &S);
      for (Eigen::Index r = 0; r < nb; ++r) {
        const float* row = S.row(r).data();
        for (Eigen::Index j = 0; j < n2; ++j) {  // column maxima for the mutual check
          if (row[j] > col_best[j] && row[j] > -1.0f) {
            col_best[j] = row[j];
            col_arg[j] = static_cast<int>(b0 + r);
          }
        }
        const Eigen::Index jb = std::max_element(row, row + n2) - row;
        const float sb = row[jb];
        const Eigen::Index i = b0 + r;
        best_j[i] = static_cast<int>(jb);
        best_s[i] = sb;
        if (!(sb > o.min_similarity) || sb <= -1.0f) continue;
        bool ok = true;
        // The best similarity outside radius^2 r2 of the best (a second pass for kept spread rows).
        auto second_outside = [&](double r2) {
          float second = -2.0f;
          for (Eigen::Index j = 0; j < n2; ++j) {
            if (row[j] > second && (P2.row(j) - P2.row(jb)).squaredNorm() > r2) second = row[j];
          }
          return second;
        };
        if (o.filter == MatchFilter::kCandidateSpread) {
          const float thr = static_cast<float>(o.spread_fraction * sb);
          for (Eigen::Index j = 0; j < n2 && ok; ++j) {
            if (row[j] >= thr && (P2.row(j) - P2.row(jb)).squaredNorm() > r2_spread) ok = false;
          }
          if (ok) second_s[i] = second_outside(r2_spread);
        } else {
          second_s[i] = second_outside(r2_neigh);
          ok = second_s[i] < o.ratio * sb;
        }
        keep[i] = ok;
      }
    }
  }
  std::vector<float> col_best = std::move(col_best_t[0]);
  std::vector<int> col_arg = std::move(col_arg_t[0]);
  for (int t = 1; t < nthreads; ++t) {
    for (Eigen::Index j = 0; j < n2; ++j) {
      if (col_best_t[t][j] > col_best[j]) {
        col_best[j] = col_best_t[t][j];
        col_arg[j] = col_arg_t[t][j];
      }
    }
  }
  for (Eigen::Index i = 0; i < n1; ++i) {
    if (!keep[i]) continue;
    const int j = best_j[i];
    if (o.mutual) {
      const int back = col_arg[j];
      if (back < 0 || (P1.row(back) - P1.row(i)).squaredNorm() > r2_mutual) continue;
    }
    out.push_back(DenseMatch{static_cast<int>(i), j, best_s[i], second_s[i]});
  }
  return out;
}

}  // namespace reflpose
