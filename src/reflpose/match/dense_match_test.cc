#include "reflpose/match/dense_match.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <numeric>
#include <random>

#include <omp.h>

namespace reflpose {
namespace {

FeatureMatrix RandomFeatures(int n, int d, uint64_t seed) {
  std::mt19937_64 rng(seed);
  std::normal_distribution<float> nd(0.0f, 1.0f);
  FeatureMatrix F(n, d);
  for (int i = 0; i < n; ++i) for (int k = 0; k < d; ++k) F(i, k) = nd(rng);
  NormalizeRows(&F);
  return F;
}

FeatureMatrix GridPositions(int n) {
  FeatureMatrix P(n, 2);
  for (int i = 0; i < n; ++i) {
    P(i, 0) = static_cast<float>(i % 50);
    P(i, 1) = static_cast<float>(i / 50);
  }
  return P;
}

TEST(DenseMatch, RecoversASyntheticPermutation) {
  const int n = 2000;
  const FeatureMatrix F1 = RandomFeatures(n, 36, 1), P1 = GridPositions(n);
  std::vector<int> perm(n);
  std::iota(perm.begin(), perm.end(), 0);
  std::shuffle(perm.begin(), perm.end(), std::mt19937_64(2));
  FeatureMatrix F2(n, 36), P2(n, 2);
  for (int i = 0; i < n; ++i) {
    F2.row(perm[i]) = F1.row(i);
    P2.row(perm[i]) = P1.row(i);
  }
  for (MatchFilter f : {MatchFilter::kCandidateSpread, MatchFilter::kRatio}) {
    DenseMatchOptions o;
    o.filter = f;
    o.block_rows = 300;  // exercise several blocks
    o.neighbourhood_radius = 0.5;
    const auto m = MatchDense(F1, P1, F2, P2, o);
    ASSERT_EQ(m.size(), static_cast<size_t>(n));
    for (const auto& x : m) {
      EXPECT_EQ(x.j, perm[x.i]);
      EXPECT_NEAR(x.similarity, 1.0f, 1e-5f);
    }
  }
}

// DenseMatch::second is the best similarity outside the filter's radius, as a brute-force scan
// finds it, for both filters; it ranks a noisy copy's matches below the exact ones.
TEST(DenseMatch, SecondIsTheBestSimilarityOutsideTheRadius) {
  const int n = 400;
  const FeatureMatrix F1 = RandomFeatures(n, 16, 3), P1 = GridPositions(n);
  FeatureMatrix F2 = F1 + 0.3f * RandomFeatures(n, 16, 4);
  for (int i = 0; i < n / 2; ++i) F2.row(i) = F1.row(i);  // the first half exact, the rest noisy
  NormalizeRows(&F2);
  const FeatureMatrix P2 = P1;
  for (MatchFilter f : {MatchFilter::kCandidateSpread, MatchFilter::kRatio}) {
    DenseMatchOptions o;
    o.filter = f;
    o.spread_fraction = 0.9;
    o.ratio = 0.95;
    o.spread_radius = o.neighbourhood_radius = 2.0;
    o.block_rows = 64;
    const auto m = MatchDense(F1, P1, F2, P2, o);
    ASSERT_GT(m.size(), static_cast<size_t>(n / 4));
    double exact = 0.0, noisy = 0.0;
    int n_exact = 0, n_noisy = 0;
    for (const auto& x : m) {
      float want = -2.0f;
      for (int j = 0; j < n; ++j) {
        if ((P2.row(j) - P2.row(x.j)).squaredNorm() > 4.0f) want = std::max(want, F1.row(x.i).dot(F2.row(j)));
      }
      EXPECT_NEAR(x.second, want, 1e-5f) << "row " << x.i;
      EXPECT_LT(x.second, (f == MatchFilter::kRatio ? o.ratio : o.spread_fraction) * x.similarity + 1e-6f);
      (x.i < n / 2 ? exact : noisy) += x.second / x.similarity;
      ++(x.i < n / 2 ? n_exact : n_noisy);
    }
    ASSERT_GT(n_exact, 0);
    ASSERT_GT(n_noisy, 0);
    EXPECT_LT(exact / n_exact, noisy / n_noisy);
  }
}

struct TwoViews {
  FeatureMatrix F1, P1, F2, P2;
};

// View 2 = view 1 plus a far-apart copy of descriptor 0 (column 100, at (40, 40)).
TwoViews AmbiguousViews() {
  TwoViews v;
  v.F1 = RandomFeatures(100, 16, 3);
  v.P1 = GridPositions(100);
  v.F2.resize(101, 16);
  v.P2.resize(101, 2);
  v.F2.topRows(100) = v.F1;
  v.P2.topRows(100) = v.P1;
  v.F2.row(100) = v.F1.row(0);
  v.P2.row(100) << 40.0f, 40.0f;
  return v;
}

TEST(DenseMatch, AmbiguousRowsAreRejected) {
  // View 2 holds two far-apart copies of descriptor 0: the spread filter and the ratio
  // test must both drop row 0; other rows match.
  const TwoViews v = AmbiguousViews();
  const FeatureMatrix &F1 = v.F1, &P1 = v.P1, &F2 = v.F2, &P2 = v.P2;
  for (MatchFilter f : {MatchFilter::kCandidateSpread, MatchFilter::kRatio}) {
    DenseMatchOptions o;
    o.filter = f;
    o.mutual = false;
    const auto m = MatchDense(F1, P1, F2, P2, o);
    EXPECT_EQ(m.size(), 99u);
    for (const auto& x : m) EXPECT_NE(x.i, 0);
  }
}

TEST(DenseMatch, GateResolvesAmbiguityAndForbidsPairs) {
  // The ambiguous row 0 of the test above: a gate that forbids the far copy (column 100)
  // makes row 0 match its true partner; a gate that forbids the true partners of rows 0-9
  // can never pair them and leaves the other 90 rows' matches as they were.
  const TwoViews v = AmbiguousViews();
  const FeatureMatrix &F1 = v.F1, &P1 = v.P1, &F2 = v.F2, &P2 = v.P2;
  DenseMatchOptions o;
  o.block_rows = 7;  // several blocks: the gate sees each block's first row
  int calls = 0;
  const auto m = MatchDense(F1, P1, F2, P2, o, [&](Eigen::Index row0, FeatureMatrix* S) {
    ++calls;
    EXPECT_EQ(row0 % 7, 0);
    S->col(100).setConstant(kGatedOut);
  });
  EXPECT_EQ(calls, 15);
  ASSERT_EQ(m.size(), 100u);
  for (const auto& x : m) EXPECT_EQ(x.j, x.i);
  const auto g = MatchDense(F1, P1, F2, P2, o, [](Eigen::Index row0, FeatureMatrix* S) {
    for (Eigen::Index r = 0; r < S->rows(); ++r) {
      if (row0 + r < 10) (*S)(r, row0 + r) = kGatedOut;
    }
    S->col(100).setConstant(kGatedOut);
  });
  int kept_free = 0;
  for (const auto& x : g) {
    if (x.i < 10) {
      EXPECT_NE(x.j, x.i) << "a gated pair was matched";
    } else {
      EXPECT_EQ(x.j, x.i);
      ++kept_free;
    }
  }
  EXPECT_EQ(kept_free, 90);
}

TEST(DenseMatch, MutualCheckDropsOneSidedMatches) {
  // Rows 0 and 1 of view 1 both best-match row 0 of view 2; only the closer one is mutual.
  FeatureMatrix F1(2, 2), F2(1, 2), P1(2, 2), P2(1, 2);
  F1 << 1.0f, 0.0f, 0.8f, 0.6f;
  F2 << 1.0f, 0.0f;
  P1 << 0, 0, 100, 100;
  P2 << 0, 0;
  DenseMatchOptions o;
  const auto m = MatchDense(F1, P1, F2, P2, o);
  ASSERT_EQ(m.size(), 1u);
  EXPECT_EQ(m[0].i, 0);
  o.mutual = false;
  EXPECT_EQ(MatchDense(F1, P1, F2, P2, o).size(), 2u);
}

// The blocks are shared among the threads and each keeps column maxima of its own; merged, they
// must give what one thread gives, ties included: where two rows of view 1 are equally similar to a
// view-2 row, the mutual check looks back at the first of them.
TEST(DenseMatch, ThreadsGiveTheOneThreadResult) {
  const int n = 700;
  FeatureMatrix F1 = RandomFeatures(n, 12, 11), P1 = GridPositions(n);
  // Exact ties between rows i and n - 1 - i (i < 50): far apart, so in different threads' blocks.
  for (int i = 0; i < 50; ++i) F1.row(n - 1 - i) = F1.row(i);
  FeatureMatrix F2 = RandomFeatures(n, 12, 12) * 0.5f + F1 * 0.5f;
  NormalizeRows(&F2);
  const FeatureMatrix P2 = GridPositions(n);
  const int threads = omp_get_max_threads();
  for (MatchFilter f : {MatchFilter::kCandidateSpread, MatchFilter::kRatio}) {
    for (int rows : {37, 256}) {
      DenseMatchOptions o;
      o.filter = f;
      o.block_rows = rows;
      o.mutual_radius = 0.5;  // only the first of two tied rows passes the mutual check
      omp_set_num_threads(1);
      const auto ref = MatchDense(F1, P1, F2, P2, o);
      omp_set_num_threads(2);
      const auto m = MatchDense(F1, P1, F2, P2, o);
      omp_set_num_threads(threads);
      ASSERT_GT(ref.size(), 50u);
      ASSERT_EQ(m.size(), ref.size()) << rows;
      for (size_t k = 0; k < m.size(); ++k) {
        EXPECT_EQ(m[k].i, ref[k].i);
        EXPECT_EQ(m[k].j, ref[k].j);
        EXPECT_EQ(m[k].similarity, ref[k].similarity);
        EXPECT_EQ(m[k].second, ref[k].second);
      }
      int first = 0, second = 0;  // matches of the tied rows: the first twins, the second twins
      for (const auto& x : m) {
        first += x.i < 50;
        second += x.i >= n - 50;
      }
      EXPECT_GT(first, 5);
      EXPECT_EQ(second, 0);
    }
  }
}

TEST(DenseMatch, BadShapesThrow) {
  const FeatureMatrix F = RandomFeatures(10, 8, 4), P = GridPositions(10);
  EXPECT_THROW(MatchDense(F, P, RandomFeatures(10, 9, 5), P, {}), std::invalid_argument);
  EXPECT_THROW(MatchDense(F, GridPositions(9), F, P, {}), std::invalid_argument);
  DenseMatchOptions o;
  o.ratio = 0.0;
  EXPECT_THROW(MatchDense(F, P, F, P, o), std::invalid_argument);
  EXPECT_TRUE(MatchDense(FeatureMatrix(0, 8), FeatureMatrix(0, 2), F, P, {}).empty());
}

}  // namespace
}  // namespace reflpose
