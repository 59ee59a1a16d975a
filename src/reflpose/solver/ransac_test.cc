// RANSAC control flow with a mock estimator.
#include "reflpose/solver/ransac.h"

#include <gtest/gtest.h>

#include <cmath>

namespace reflpose {
namespace {

// Data: scalars. A model is a value; inliers lie within 0.5 of it.
struct MockEstimator {
  using Model = double;
  std::vector<double> data;
  int sample_size = 1;
  bool produce = true;
  mutable int estimate_calls = 0;
  int NumData() const { return static_cast<int>(data.size()); }
  int SampleSize() const { return sample_size; }
  void Estimate(const std::vector<int>& s, std::vector<Model>* models) const {
    ++estimate_calls;
    if (!produce) return;
    double m = 0;
    for (int i : s) m += data[i];
    models->push_back(m / s.size());
  }
  double Score(const Model& m, std::vector<char>* inl) const {
    inl->assign(data.size(), 0);
    double s = 0;
    for (size_t i = 0; i < data.size(); ++i) {
      if (std::abs(data[i] - m) < 0.5) {
        (*inl)[i] = 1;
        s += 1.0;
      }
    }
    return s / data.size();
  }
};

TEST(Ransac, FindsTheConsensusAndStopsEarly) {
  MockEstimator e;
  for (int i = 0; i < 60; ++i) e.data.push_back(10.0 + 0.001 * i);  // inliers
  for (int i = 0; i < 40; ++i) e.data.push_back(100.0 * (i + 1));  // scattered outliers
  RansacOptions o;
  o.seed = 1;
  o.min_iterations = 5;
  o.max_iterations = 1000;
  const auto r = Ransac(e, o);
  ASSERT_TRUE(r.model);
  EXPECT_NEAR(*r.model, 10.0, 0.1);
  EXPECT_EQ(r.num_inliers, 60);
  EXPECT_EQ(e.estimate_calls, r.iterations);
  // 60% inliers, sample size 1, confidence 0.9999 -> about 11 draws, far below the cap.
  EXPECT_LE(r.iterations, RansacRequiredIterations(0.6, 1, 0.9999, 1000));
  EXPECT_GE(r.iterations, o.min_iterations);
}

TEST(Ransac, RespectsMinAndMaxIterations) {
  MockEstimator e;
  e.data.assign(20, 1.0);
  RansacOptions o;
  o.min_iterations = 30;
  o.max_iterations = 40;
  EXPECT_EQ(Ransac(e, o).iterations, 30);  // all inliers: stops right at the minimum
  e.produce = false;
  e.estimate_calls = 0;
  const auto r = Ransac(e, o);
  EXPECT_FALSE(r.model);
  EXPECT_EQ(r.iterations, 40);  // no model ever: runs to the cap
  EXPECT_EQ(e.estimate_calls, 40);
}

TEST(Ransac, TooFewDataOrSingleSample) {
  MockEstimator e;
  e.sample_size = 3;
  e.data = {1.0, 2.0};
  EXPECT_FALSE(Ransac(e, RansacOptions{}).model);
  e.data = {1.0, 1.1, 1.2};
  const auto r = Ransac(e, RansacOptions{});
  ASSERT_TRUE(r.model);
  EXPECT_EQ(r.iterations, 1);  // only one possible sample
}

TEST(Ransac, DeterministicUnderSeed) {
  MockEstimator e;
  for (int i = 0; i < 50; ++i) e.data.push_back(i % 7 == 0 ? 5.0 : 1000.0 + i);
  RansacOptions o;
  o.seed = 42;
  o.min_iterations = 20;
  const auto a = Ransac(e, o), b = Ransac(e, o);
  EXPECT_EQ(a.iterations, b.iterations);
  EXPECT_EQ(*a.model, *b.model);
}

// Soft scores (every hypothesis scores differently) and no shared state: safe to run in parallel.
struct SoftEstimator {
  using Model = double;
  std::vector<double> data;
  int NumData() const { return static_cast<int>(data.size()); }
  int SampleSize() const { return 2; }
  void Estimate(const std::vector<int>& s, std::vector<Model>* models) const {
    models->push_back(0.5 * (data[s[0]] + data[s[1]]));
    models->push_back(data[s[0]]);  // two hypotheses per sample
  }
  double Score(const Model& m, std::vector<char>* inl) const {
    inl->assign(data.size(), 0);
    double s = 0;
    for (size_t i = 0; i < data.size(); ++i) {
      const double d = data[i] - m;
      s += std::exp(-d * d);
      (*inl)[i] = std::abs(d) < 0.7;
    }
    return s / data.size();
  }
};

TEST(Ransac, ThreadsGiveTheSequentialResult) {
  SoftEstimator e;
  for (int i = 0; i < 200; ++i) e.data.push_back(i % 5 < 2 ? 3.0 + 0.01 * (i % 13) : 50.0 + 7.0 * i);  // 40% inliers
  for (const int max_it : {1000, 37}) {  // early stop, and the cap inside a batch
    for (const uint64_t seed : {1ull, 7ull, 99ull}) {
      RansacOptions o;
      o.seed = seed;
      o.min_iterations = 10;
      o.max_iterations = max_it;
      const auto a = Ransac(e, o);
      ASSERT_TRUE(a.model);
      if (max_it == 1000) EXPECT_LT(a.iterations, 200);  // the early stop is exercised
      else EXPECT_EQ(a.iterations, max_it);
      for (const int threads : {2, 3, 8}) {
        o.threads = threads;
        const auto b = Ransac(e, o);
        ASSERT_TRUE(b.model);
        EXPECT_EQ(*a.model, *b.model) << "threads " << threads << " seed " << seed;
        EXPECT_EQ(a.score, b.score);
        EXPECT_EQ(a.inliers, b.inliers);
        EXPECT_EQ(a.iterations, b.iterations);
        EXPECT_EQ(a.num_models, b.num_models);
      }
    }
  }
  RansacOptions bad;
  bad.threads = 0;
  EXPECT_FALSE(bad.Check());
  EXPECT_FALSE(Ransac(e, bad).model);
}

TEST(Ransac, RequiredIterationsFormula) {
  EXPECT_EQ(RansacRequiredIterations(1.0, 4, 0.99, 1000), 1);
  EXPECT_EQ(RansacRequiredIterations(0.0, 4, 0.99, 1000), 1000);
  EXPECT_EQ(RansacRequiredIterations(0.5, 4, 0.99, 1000), 72);  // log(0.01)/log(15/16)
}

}  // namespace
}  // namespace reflpose
