// `reflpose bench match`: precision of normal-map matches on rendered pairs whose
// ground-truth normals are distorted by a random GBR and noise (issue 4 acceptance form).
#pragma once

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "reflpose/pipeline/matcher.h"

namespace reflpose {

struct MatchBenchOptions {
  MatchPipelineOptions matcher;  // model path and match filters
  bool distort = true;           // random GBR per view (mu, nu ~ 0.5 N(0,1), lambda = exp(0.5 N(0,1)))
  double noise_deg = 3.0;        // normal noise on top [deg]
  double correct_px = 3.0;       // a match is correct within this distance [input px]
  uint64_t seed = 1;             // distortion seed (per pair: derived)
  int max_pairs = 0;             // 0 = all
};

struct MatchBenchPair {
  std::string name;
  int matches = 0;
  int correct = 0;        // within correct_px of the ground truth (corr12.exr)
  double precision = 0.0; // correct / matches (0 when no match)
  double time_s = 0.0;    // features + matching [s]
};

// Pair directories need view1/2.exr, mask1/2.png, normal1/2.exr and corr12.exr.
std::vector<MatchBenchPair> RunMatchBench(const std::string& dir, const MatchBenchOptions& o,
                                          const std::function<void(const MatchBenchPair&, int, int)>& progress = {});

}  // namespace reflpose
