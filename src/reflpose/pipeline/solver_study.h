// The solver study of `reflpose bench solver` (issue 2; paper supplement C.1): failure
// rates against the number of correspondences, and accuracy against noise and outliers,
// on seeded synthetic sets. Runs sets in parallel worker threads; each set's seed is
// derived from the study seed, so results do not depend on the thread count.
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "reflpose/solver/synthetic.h"

namespace reflpose {

struct StudyOptions {
  int count_sets = 10000;      // sets per point of the correspondence-count curves
  int accuracy_sets = 200;     // sets per point of the noise / outlier curves
  uint64_t seed = 1;           // study seed
  int threads = 2;             // worker threads
  double g21_fail_frobenius = 0.01;  // G21 failure threshold (Frobenius error)
  double pose_fail_deg = 0.1;        // pose failure threshold of the count curves [deg]
  double accuracy_fail_deg = 10.0;   // failure threshold of the noise / outlier curves [deg]
  SyntheticOptions realistic;  // base set of the noise / outlier curves (defaults below)
  std::function<void(const std::string&)> progress;  // one line per finished point
  StudyOptions();
};

struct StudyPoint {
  double x = 0.0;          // the swept quantity
  int sets = 0;
  int failures = 0;        // by the curve's failure criterion
  double failure_rate = 0.0;
  double mean_deg = 0.0, median_deg = 0.0, p95_deg = 0.0;  // rotation error (accuracy curves)
  double mean_time_ms = 0.0;
};

struct StudyCurve {
  std::string name, xlabel, ylabel;
  std::vector<StudyPoint> points;
};

// Failure of G21 (Frobenius > threshold) against 1..10 pixel + 3D correspondences.
StudyCurve StudyPixelNormalCount(const StudyOptions& opt);
// Failure of the pose (> threshold) against 0..5 reflection correspondences, 4 pixel + 3D.
StudyCurve StudyReflectionCount(const StudyOptions& opt);
// Rotation error against normal noise 0..10 deg (realistic set otherwise).
StudyCurve StudyNormalNoise(const StudyOptions& opt);
// Rotation error against the outlier ratio 0..70% (both kinds; realistic set otherwise).
StudyCurve StudyOutliers(const StudyOptions& opt);
// The realistic set (opt.realistic) alone: the acceptance point.
StudyCurve StudyRealistic(const StudyOptions& opt);
// One accuracy point: errors over `sets` sets; failure = unresolved or > fail_deg.
StudyPoint AccuracyPoint(const SyntheticOptions& so, int sets, uint64_t seed, int threads,
                         double fail_deg);

}  // namespace reflpose
