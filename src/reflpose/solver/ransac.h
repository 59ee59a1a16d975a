// One RANSAC template over a small estimator contract (DESIGN.md, "Style"):
//   struct Estimator {
//     using Model = ...;
//     int SampleSize() const;  // points per minimal sample
//     int NumData() const;
//     // Appends zero or more candidate models for the sample (minimal solver).
//     void Estimate(const std::vector<int>& sample, std::vector<Model>* models) const;
//     // Soft score (higher is better) and the hard inlier mask of a model.
//     double Score(const Model& m, std::vector<char>* inliers) const;
//   };
// Never throws; returns the best model, its score and inliers, and the iteration count.
// Stops early when the hard-inlier ratio makes further sampling pointless (the standard
// confidence bound), never before min_iterations.
// With RansacOptions::threads > 1 the hypotheses are estimated and scored in parallel batches
// (Estimate and Score must then be safe to call concurrently): the samples are drawn in the
// same order from the same seed and the results are taken in sample order under the same
// stopping rule, so the result is the one of threads = 1; only up to a batch of hypotheses past
// the stop is scored in vain.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <optional>
#include <random>
#include <vector>

namespace reflpose {

struct RansacOptions {
  int max_iterations = 1000;  // hypotheses at most (REFERENCE-NOTES: 1000)
  int min_iterations = 50;    // hypotheses at least, before early stopping
  double confidence = 0.9999;  // probability of drawing one all-inlier sample
  uint64_t seed = 0;          // RNG seed for sampling
  int threads = 1;            // OpenMP threads scoring hypotheses (the result does not depend on it;
                              // RunStep1 sets it from Step1Options::threads)
  bool Check() const {
    return max_iterations >= 1 && min_iterations >= 0 && min_iterations <= max_iterations &&
           confidence > 0.0 && confidence < 1.0 && threads >= 1;
  }
};

template <typename Model>
struct RansacResult {
  std::optional<Model> model;  // best model, if any hypothesis was produced
  double score = 0.0;          // its soft score
  std::vector<char> inliers;   // its hard inlier mask
  int num_inliers = 0;         // count of the mask
  int iterations = 0;          // samples drawn
  int num_models = 0;          // hypotheses scored
};

// Number of iterations needed to draw one all-inlier sample with the given confidence.
inline int RansacRequiredIterations(double inlier_ratio, int sample_size, double confidence,
                                    int max_iterations) {
  if (inlier_ratio <= 0.0) return max_iterations;
  const double p_good = std::pow(inlier_ratio, sample_size);
  if (p_good >= 1.0) return 1;
  const double n = std::log(1.0 - confidence) / std::log(1.0 - p_good);
  if (!std::isfinite(n) || n > max_iterations) return max_iterations;
  return std::max(1, static_cast<int>(std::ceil(n)));
}

// Draws k distinct indices from [0, n) (partial Fisher-Yates on a reusable buffer).
inline void RandomSample(int n, int k, std::mt19937_64* rng, std::vector<int>* pool,
                         std::vector<int>* sample) {
  if (static_cast<int>(pool->size()) != n) {
    pool->resize(n);
    for (int i = 0; i < n; ++i) (*pool)[i] = i;
  }
  sample->resize(k);
  for (int i = 0; i < k; ++i) {
    std::uniform_int_distribution<int> d(i, n - 1);
    const int j = d(*rng);
    std::swap((*pool)[i], (*pool)[j]);
    (*sample)[i] = (*pool)[i];
  }
}

template <typename Estimator>
RansacResult<typename Estimator::Model> Ransac(const Estimator& est,
                                               const RansacOptions& opt) {
  using Model = typename Estimator::Model;
  RansacResult<Model> res;
  const int n = est.NumData();
  const int k = est.SampleSize();
  if (k < 1 || n < k || !opt.Check()) return res;
  std::mt19937_64 rng(opt.seed);
  std::vector<int> pool;
  // With exactly one possible sample, one draw is enough.
  int needed = n == k ? 1 : opt.max_iterations;
  const int min_iterations = n == k ? 1 : opt.min_iterations;
  // Batches of samples (one sample at a time on one thread), scored in parallel and taken in order.
  const int batch = opt.threads > 1 ? 4 * opt.threads : 1;
  std::vector<std::vector<int>> samples(batch);
  std::vector<std::vector<Model>> models(batch);
  std::vector<std::vector<double>> scores(batch);
  std::vector<std::vector<std::vector<char>>> masks(batch);
  int it = 0;
  while (it < opt.max_iterations && !(it >= min_iterations && it >= needed)) {
    // No more samples than the stopping rule could still ask for as it stands (it only changes
    // with a better model, and a later batch draws the rest in the same order).
    const int b = std::min({batch, opt.max_iterations - it, std::max(needed, min_iterations) - it});
    for (int j = 0; j < b; ++j) RandomSample(n, k, &rng, &pool, &samples[j]);
#pragma omp parallel for num_threads(opt.threads) schedule(dynamic) if (b > 1)
    for (int j = 0; j < b; ++j) {
      models[j].clear();
      est.Estimate(samples[j], &models[j]);
      scores[j].resize(models[j].size());
      masks[j].resize(models[j].size());
      for (size_t q = 0; q < models[j].size(); ++q) scores[j][q] = est.Score(models[j][q], &masks[j][q]);
    }
    for (int j = 0; j < b; ++j, ++it) {
      if (it >= min_iterations && it >= needed) break;
      res.iterations = it + 1;
      for (size_t q = 0; q < models[j].size(); ++q) {
        ++res.num_models;
        if (!res.model || scores[j][q] > res.score) {
          res.model = models[j][q];
          res.score = scores[j][q];
          res.inliers = masks[j][q];
          res.num_inliers = static_cast<int>(std::count(res.inliers.begin(), res.inliers.end(), 1));
          if (n > k) needed = RansacRequiredIterations(static_cast<double>(res.num_inliers) / n, k,
                                                       opt.confidence, opt.max_iterations);
        }
      }
    }
  }
  return res;
}

}  // namespace reflpose
