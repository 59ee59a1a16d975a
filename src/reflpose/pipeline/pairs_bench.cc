#include "reflpose/pipeline/pairs_bench.h"

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <numeric>
#include <random>
#include <stdexcept>

#include <nlohmann/json.hpp>

#include "reflpose/core/rotation.h"
#include "reflpose/io/image_io.h"
#include "reflpose/pipeline/distortion.h"
#include "reflpose/pipeline/estimate_output.h"
#include "reflpose/pipeline/training_data.h"

namespace reflpose {
namespace {

Mat3 ReadGtR21(const std::string& dir) {
  std::ifstream in(dir + "/gt.json");
  if (!in) throw std::runtime_error(dir + "/gt.json: cannot open");
  nlohmann::json j;
  try {
    in >> j;
  } catch (const std::exception& e) {
    throw std::runtime_error(dir + "/gt.json: malformed JSON");
  }
  if (!j.contains("R21") || !j["R21"].is_array() || j["R21"].size() != 3) throw std::runtime_error(dir + "/gt.json: no 3x3 R21");
  Mat3 R;
  for (int i = 0; i < 3; ++i)
    for (int k = 0; k < 3; ++k) R(i, k) = j["R21"][i][k].get<double>();
  return R;
}

double Since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

}  // namespace

const std::vector<std::string>& PairsBenchMethods() {
  static const std::vector<std::string> m = {"full", "no-rm", "no-joint", "no-aug", "colmap", "sift", "ortho-sfm", "identity", "rm-search"};
  return m;
}

std::string PairsBenchOptions::Check() const {
  if (methods.empty()) return "no method";
  for (const std::string& m : methods) {
    if (std::find(PairsBenchMethods().begin(), PairsBenchMethods().end(), m) == PairsBenchMethods().end()) {
      return "unknown method '" + m + "' (full, no-rm, no-joint, no-aug, colmap, sift, ortho-sfm, identity, rm-search)";
    }
    if (m == "no-aug" && no_aug_normal_model.empty()) return "no-aug needs the feature model trained without GBR augmentation";
  }
  const std::string bad_search = rm_search.Check();
  if (!bad_search.empty()) return "rm-search: " + bad_search;
  return estimate.Check();
}

std::vector<PairsBenchRow> RunPairsBench(const std::string& dir, const PairsBenchOptions& o,
                                         const std::function<void(const PairsBenchRow&, int, int)>& progress) {
  const std::string bad = o.Check();
  if (!bad.empty()) throw std::invalid_argument("bench pairs: " + bad);
  const std::vector<std::string> pairs = ListPairDirectories(dir, "view1.exr", "gt.json", o.max_pairs);
  std::vector<PairsBenchRow> rows;
  const int total = static_cast<int>(pairs.size() * o.methods.size());
  EstimateOptions base = o.estimate;
  if (o.gt_normals) {  // the library defaults of matching and solving (those of `bench match`)
    MatchPipelineOptions m;
    m.normal_model = base.matcher.normal_model;
    m.rmap_model = base.matcher.rmap_model;
    base.matcher = m;
    base.solver = SolverOptions();
  }
  for (size_t pi = 0; pi < pairs.size(); ++pi) {
    const std::string& p = pairs[pi];
    const std::string name = std::filesystem::path(p).filename().string();
    const Mat3 gt = ReadGtR21(p);
    const Image im1 = ReadImageLinear(p + "/view1.exr"), m1 = ReadMask(p + "/mask1.png");
    const Image im2 = ReadImageLinear(p + "/view2.exr"), m2 = ReadMask(p + "/mask2.png");
    EstimateOptions pair_options = base;
    if (o.gt_normals) {  // drawn as RunMatchBench draws them (seed, pair index, order)
      std::mt19937_64 rng(o.seed * 1000003ull + pi);
      pair_options.normals1 = ReadExr(p + "/normal1.exr");
      pair_options.normals2 = ReadExr(p + "/normal2.exr");
      const Gbr g1 = RandomGbr(rng);
      DistortNormalImage(&pair_options.normals1, m1, g1, 0.0, o.noise_deg, rng);
      const Gbr g2 = RandomGbr(rng);
      DistortNormalImage(&pair_options.normals2, m2, g2, 0.0, o.noise_deg, rng);
    }
    for (const std::string& method : o.methods) {
      PairsBenchRow row;
      row.pair = name;
      row.method = method;
      row.gt_R21 = gt;
      const auto t0 = std::chrono::steady_clock::now();
      try {
        if (method == "identity") {  // reference: R21 = I (the error is the true rotation angle)
          row.ok = true;
          row.R21 = Mat3::Identity();
          row.time_s = Since(t0);
        } else if (method == "rm-search") {  // the rotation from the two RMs alone (opt-in)
          RmRotationSearchOptions search = o.rm_search;
          if (o.rm_search_silhouette) search.SetWidths(m1, m2);
          const RmRotationSearchResult r = RmRotationFromImages(im1, m1, im2, m2, pair_options, search);
          row.silhouette_mismatch = r.silhouette_mismatch;
          row.ok = r.ok;
          row.message = r.message;
          row.R21 = r.R21;
          row.time_s = Since(t0);
        } else if (method == "colmap" || method == "sift" || method == "ortho-sfm") {
          BaselineOptions b = o.baseline;
          if (b.work_dir.empty()) b.work_dir = (std::filesystem::temp_directory_path() / ("reflpose_colmap_" + name)).string();
          const BaselineResult r = method == "colmap" ? ColmapBaseline(im1, m1, im2, m2, b)
                                   : method == "sift" ? SiftEssentialBaseline(im1, m1, im2, m2, b)
                                                      : OrthoSfmBaseline(im1, m1, im2, m2, b);
          row.ok = r.ok;
          row.message = r.message;
          row.matches = r.matches;
          row.inliers = r.inliers;
          row.R21 = r.R21;
          row.time_s = Since(t0);
        } else {
          EstimateOptions e = pair_options;
          if (method == "no-rm") e.use_rm = false;
          if (method == "no-joint") e.rounds = 0;
          if (method == "no-aug") e.matcher.normal_model = o.no_aug_normal_model;
          const EstimateResult r = EstimatePose(im1, m1, im2, m2, e);
          row.time_s = Since(t0);
          row.ok = r.ok;
          row.message = r.ok ? "" : r.message;
          row.R21 = r.R21;
          row.silhouette_mismatch = r.silhouette_mismatch;
          row.kept_round = r.kept_round;
          row.rm_search_kept = r.rm_search.kept;
          if (r.rm_search.ok) row.rm_search_error_deg = RotationErrorDeg(r.rm_search.R21, gt);
          for (const EstimateRound& rr : r.rounds) {
            row.round_errors_deg.push_back(rr.ok ? RotationErrorDeg(rr.R21, gt) : -1.0);
            row.round0_rm_scores.push_back(rr.round0_rm_score);
            if (rr.ok) {
              row.matches = rr.pixel_matches;
              row.inliers = rr.pixel_inliers;
              row.reflection_matches = rr.reflection_matches;
              row.reflection_inliers = rr.reflection_inliers;
            }
          }
          if (!o.outputs_dir.empty()) {
            const std::string d = o.outputs_dir + "/" + name + "_" + method;
            std::filesystem::create_directories(d);
            EstimateOutputOptions out;
            out.gt_R21 = gt;
            WriteEstimateOutputs(r, im1, m1, im2, m2, e, out, d);
          }
        }
      } catch (const std::invalid_argument& ex) {
        row.ok = false;
        row.message = ex.what();
        row.time_s = Since(t0);
      }
      if (row.ok) row.error_deg = RotationErrorDeg(row.R21, row.gt_R21);  // every method's error, in one place
      rows.push_back(row);
      if (progress) progress(rows.back(), static_cast<int>(rows.size()), total);
    }
  }
  return rows;
}

std::vector<PairsBenchSummary> SummarisePairsBench(const std::vector<PairsBenchRow>& rows, const std::vector<std::string>& methods) {
  std::vector<PairsBenchSummary> out;
  for (const std::string& m : methods) {
    PairsBenchSummary s;
    s.method = m;
    std::vector<double> e;
    double t = 0.0;
    for (const PairsBenchRow& r : rows) {
      if (r.method != m) continue;
      ++s.pairs;
      t += r.time_s;
      if (!r.ok) {
        ++s.failures;
        continue;
      }
      e.push_back(r.error_deg);
      s.under5 += r.error_deg < 5.0;
      s.under10 += r.error_deg < 10.0;
    }
    if (s.pairs > 0) {
      s.under5 /= s.pairs;
      s.under10 /= s.pairs;
      s.mean_time_s = t / s.pairs;
    }
    if (!e.empty()) {
      s.mean_deg = std::accumulate(e.begin(), e.end(), 0.0) / e.size();
      std::sort(e.begin(), e.end());
      s.median_deg = e.size() % 2 ? e[e.size() / 2] : 0.5 * (e[e.size() / 2 - 1] + e[e.size() / 2]);
    }
    out.push_back(s);
  }
  return out;
}

std::string FormatPairsBenchTable(const std::vector<PairsBenchSummary>& s) {
  std::string t;
  char line[256];
  std::snprintf(line, sizeof line, "%-10s %6s %9s %10s %10s %8s %8s %10s\n", "method", "pairs", "failures", "mean[deg]", "median",
                "<5deg", "<10deg", "time[s]");
  t += line;
  for (const PairsBenchSummary& x : s) {
    auto num = [](double v) {
      char b[32];
      if (v < 0) return std::string("-");
      std::snprintf(b, sizeof b, "%.2f", v);
      return std::string(b);
    };
    std::snprintf(line, sizeof line, "%-10s %6d %9d %10s %10s %7.0f%% %7.0f%% %10.2f\n", x.method.c_str(), x.pairs, x.failures,
                  num(x.mean_deg).c_str(), num(x.median_deg).c_str(), 100.0 * x.under5, 100.0 * x.under10, x.mean_time_s);
    t += line;
  }
  return t;
}

}  // namespace reflpose
