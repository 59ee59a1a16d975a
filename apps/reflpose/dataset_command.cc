// `reflpose dataset --out DIR --count N --seed S --split train|test [--res 128] [--assets DIR]`
#include <filesystem>
#include <cstdio>
#include <memory>

#include "commands.h"
#include "reflpose/render/dataset.h"

namespace reflpose::cli {
namespace {

struct DatasetArgs {
  DatasetOptions o;
  int rm_res = 96, rm_samples = 32, supersampling = 2;
  bool quiet = false;
};

void RunDataset(DatasetArgs a) {
  if (!a.o.assets_dir.empty() && !std::filesystem::is_directory(a.o.assets_dir))
    throw CommandError("--assets " + a.o.assets_dir + ": not an existing directory");
  a.o.render.rm.resolution = a.rm_res;
  a.o.render.rm.brdf_samples = a.o.render.rm.env_samples = a.rm_samples;
  a.o.render.supersampling = a.supersampling;
  const bool tty = !a.quiet;
  const DatasetReport r = GenerateDataset(a.o, [&](int done, int total, double elapsed) {
    if (!tty) return;
    const double rate = done / std::max(1e-9, elapsed);
    std::fprintf(stderr, "\r[%6d/%d] %5.1f pairs/s, %4.0f s elapsed, ETA %4.0f s", done, total, rate, elapsed,
                 (total - done) / std::max(1e-9, rate));
    std::fflush(stderr);
  });
  if (tty) std::fprintf(stderr, "\n");
  if (!a.quiet)
    std::printf("%s: %d pairs written, %d already complete, %.1f s\n", a.o.out_dir.c_str(), r.written, r.skipped,
                r.seconds);
}

}  // namespace

void RegisterDatasetCommand(CLI::App& app) {
  auto a = std::make_shared<DatasetArgs>();
  CLI::App* sub = app.add_subcommand("dataset", "Render a resumable dataset of random pairs (docs/render.md)");
  sub->add_option("--out", a->o.out_dir, "output directory (pairs in DIR/NNNNNN/)")->required();
  sub->add_option("--count", a->o.count, "number of pairs")->required()->check(kNonNegative);
  sub->add_option("--seed", a->o.seed, "base seed")->capture_default_str();
  sub->add_option("--split", a->o.split, "train or test (disjoint environment maps and meshes)")
      ->required()->check(CLI::IsMember({"train", "test"}));
  sub->add_option("--res", a->o.resolution, "image side [px]")->check(CLI::Range(1, 4096))->capture_default_str();
  sub->add_option("--assets", a->o.assets_dir, "assets directory with hdri/, meshes/, brdf/ (e.g. ../shared/assets)");
  sub->add_option("--rm-res", a->rm_res, "reflectance-map grid side")->check(CLI::Range(8, 4096))->capture_default_str();
  sub->add_option("--rm-samples", a->rm_samples, "RM samples per strategy per texel")->check(kPositive)->capture_default_str();
  sub->add_option("--supersampling", a->supersampling, "samples per pixel per axis")->check(CLI::Range(1, 16))->capture_default_str();
  sub->add_option("--mesh-probability", a->o.mesh_probability, "share of scenes with a mesh (when the split has meshes)")->check(CLI::Range(0.0, 1.0))->capture_default_str();
  sub->add_option("--compound-probability", a->o.compound_probability, "share of the other scenes with a compound of 2-5 primitives instead of one (0 keeps earlier datasets' scenes)")->check(CLI::Range(0.0, 1.0))->capture_default_str();
  sub->add_option("--open-probability", a->o.open_probability, "share of scenes whose shape gets 1-3 openings cut into it (an open shell seen inside; 0 keeps earlier datasets' scenes)")->check(CLI::Range(0.0, 1.0))->capture_default_str();
  sub->add_flag("--force", a->o.force, "write into a non-empty directory that is not this dataset");
  sub->add_flag("--quiet", a->quiet, "no progress line");
  sub->callback([a]() { RunDataset(*a); });
}

}  // namespace reflpose::cli
