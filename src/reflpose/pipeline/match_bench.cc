#include "reflpose/pipeline/match_bench.h"

#include <algorithm>
#include <filesystem>
#include <random>
#include <stdexcept>

#include "reflpose/core/gbr.h"
#include "reflpose/core/rotation.h"
#include "reflpose/io/image_io.h"

namespace reflpose {
namespace {

void DistortNormals(Image* n, const Image& mask, std::mt19937_64& rng, double noise_deg, bool gbr) {
  std::normal_distribution<double> nd(0.0, 1.0);
  const Gbr g = gbr ? Gbr{0.5 * nd(rng), 0.5 * nd(rng), std::exp(0.5 * nd(rng))} : Gbr{};
  const double s = DegToRad(noise_deg);
  for (int y = 0; y < n->height; ++y) {
    for (int x = 0; x < n->width; ++x) {
      if (!(mask.at(x, y) > 0.5f)) continue;
      Vec3 v(n->at(x, y, 0), n->at(x, y, 1), n->at(x, y, 2));
      if (v.norm() < 1e-6) continue;
      v = GbrDistort(v.normalized(), g);
      const Vec3 t1 = v.unitOrthogonal(), t2 = v.cross(t1);
      v = (v + s * nd(rng) * t1 + s * nd(rng) * t2).normalized();
      for (int k = 0; k < 3; ++k) n->at(x, y, k) = static_cast<float>(v(k));
    }
  }
}

}  // namespace

std::vector<MatchBenchPair> RunMatchBench(const std::string& dir, const MatchBenchOptions& o,
                                          const std::function<void(const MatchBenchPair&, int, int)>& progress) {
  namespace fs = std::filesystem;
  std::vector<fs::path> dirs;
  for (const auto& e : fs::directory_iterator(dir)) {
    if (e.is_directory() && fs::exists(e.path() / "corr12.exr")) dirs.push_back(e.path());
  }
  std::sort(dirs.begin(), dirs.end());
  if (o.max_pairs > 0 && static_cast<int>(dirs.size()) > o.max_pairs) dirs.resize(o.max_pairs);
  if (dirs.empty()) throw std::runtime_error(dir + ": no pair directory with corr12.exr");
  std::vector<MatchBenchPair> out;
  for (size_t i = 0; i < dirs.size(); ++i) {
    const fs::path& d = dirs[i];
    ViewInput v1, v2;
    v1.image = ReadExr((d / "view1.exr").string());
    v2.image = ReadExr((d / "view2.exr").string());
    v1.mask = ReadMask((d / "mask1.png").string());
    v2.mask = ReadMask((d / "mask2.png").string());
    v1.normals = ReadExr((d / "normal1.exr").string());
    v2.normals = ReadExr((d / "normal2.exr").string());
    const Image gt = ReadExr((d / "corr12.exr").string());
    std::mt19937_64 rng(o.seed * 1000003ull + i);
    DistortNormals(&v1.normals, v1.mask, rng, o.noise_deg, o.distort);
    DistortNormals(&v2.normals, v2.mask, rng, o.noise_deg, o.distort);
    const MatchResult r = MatchViews(v1, v2, o.matcher);
    MatchBenchPair p;
    p.name = d.filename().string();
    p.time_s = r.time_features_s + r.time_match_s;
    for (const PixelNormalCorr& c : r.corrs.pixel_normal) {
      ++p.matches;
      const int x = std::clamp(static_cast<int>(c.uv1.x()), 0, gt.width - 1);
      const int y = std::clamp(static_cast<int>(c.uv1.y()), 0, gt.height - 1);
      if (gt.at(x, y, 2) < 0.5f) continue;  // not visible in view 2: wrong by definition
      // corr12 holds the projection of view-1 pixel centres; shift by the sub-pixel offset.
      const Vec2 truth(gt.at(x, y, 0), gt.at(x, y, 1));
      if ((c.uv2 - truth).norm() <= o.correct_px + 0.75) ++p.correct;  // 0.75: centre offset bound
    }
    p.precision = p.matches ? static_cast<double>(p.correct) / p.matches : 0.0;
    out.push_back(p);
    if (progress) progress(p, static_cast<int>(i + 1), static_cast<int>(dirs.size()));
  }
  return out;
}

}  // namespace reflpose
