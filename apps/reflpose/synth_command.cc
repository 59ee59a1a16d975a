// `reflpose synth --out set.corrs.json --gt gt.json --seed S ...`: one seeded synthetic
// correspondence set with its ground truth (for trying and checking `reflpose solve`).
#include <filesystem>
#include <cstdio>
#include <memory>

#include "commands.h"
#include "reflpose/core/gbr.h"
#include "reflpose/core/rotation.h"
#include "reflpose/io/corrs_io.h"
#include "reflpose/io/json_util.h"
#include "reflpose/solver/synthetic.h"

namespace reflpose::cli {
namespace {

struct SynthArgs {
  std::string out, gt;
  uint64_t seed = 1;
  bool force = false;
  SyntheticOptions o;
};

void RunSynth(const SynthArgs& a) {
  CheckOutputFile(a.out, a.force);
  if (!a.gt.empty()) CheckOutputFile(a.gt, a.force);
  if (!a.gt.empty() && std::filesystem::weakly_canonical(a.gt) == std::filesystem::weakly_canonical(a.out))
    throw CommandError("--gt and --out name the same file");
  const std::string bad = a.o.Check();
  if (!bad.empty()) throw CommandError("invalid option: " + bad);
  const SyntheticSet s = GenerateSynthetic(a.o, a.seed);
  CorrespondenceFile f;
  f.corrs = s.corrs;
  f.principal_point = Vec2(s.principal_u, s.principal_v);
  f.pixels_per_unit = s.pixels_per_unit;
  WriteCorrespondenceFile(f, a.out);
  if (!a.gt.empty()) {
    nlohmann::json j;
    j["R21"] = MatToJson(s.R21);
    j["euler_zxz_deg"] = {RadToDeg(s.euler.phi), RadToDeg(s.euler.eta), RadToDeg(s.euler.theta)};
    j["gbr1"] = {s.g1.mu, s.g1.nu, s.g1.lambda};
    j["gbr2"] = {s.g2.mu, s.g2.nu, s.g2.lambda};
    j["G21"] = MatToJson(CombinedTransform(s.R21, s.g1, s.g2));
    j["t21"] = VecToJson(s.t21);
    j["seed"] = a.seed;
    j["pixel_outlier_count"] = std::count(s.pixel_outlier.begin(), s.pixel_outlier.end(), 1);
    j["reflection_outlier_count"] = std::count(s.reflection_outlier.begin(), s.reflection_outlier.end(), 1);
    WriteJsonFile(j, a.gt);
  }
  std::printf("wrote %s (%zu pixel_normal, %zu reflection rows)%s%s\n", a.out.c_str(),
              s.corrs.pixel_normal.size(), s.corrs.reflection.size(),
              a.gt.empty() ? "" : " and ", a.gt.c_str());
}

}  // namespace

void RegisterSynthCommand(CLI::App& app) {
  auto a = std::make_shared<SynthArgs>();
  CLI::App* sub = app.add_subcommand("synth", "Write a seeded synthetic correspondence set and its ground truth");
  sub->add_option("--out", a->out, "output correspondence file")->required();
  sub->add_option("--gt", a->gt, "output ground-truth JSON (R21, euler, GBRs, G21, t21)");
  sub->add_option("--seed", a->seed, "generator seed")->capture_default_str();
  sub->add_flag("--force", a->force, "overwrite existing outputs");
  sub->add_option("--pixel-normal", a->o.num_pixel_normal, "pixel + 3D correspondences")->capture_default_str();
  sub->add_option("--reflection", a->o.num_reflection, "reflection correspondences")->capture_default_str();
  sub->add_option("--normal-noise", a->o.normal_noise_deg, "normal noise [deg]")->capture_default_str();
  sub->add_option("--reflection-noise", a->o.reflection_noise_deg, "reflection-normal noise [deg]")->capture_default_str();
  sub->add_option("--pixel-noise", a->o.pixel_noise_px, "pixel noise [px]")->capture_default_str();
  sub->add_option("--pixel-outliers", a->o.pixel_outlier_ratio, "share of wrong pixel+3D rows")->capture_default_str();
  sub->add_option("--reflection-outliers", a->o.reflection_outlier_ratio, "share of wrong reflection rows")->capture_default_str();
  sub->add_option("--eta-min", a->o.eta_min_deg, "min eta [deg]")->capture_default_str();
  sub->add_option("--eta-max", a->o.eta_max_deg, "max eta [deg]")->capture_default_str();
  sub->callback([a]() { RunSynth(*a); });
}

}  // namespace reflpose::cli
