// `reflpose train features --kind normal|rmap --data DIR --out MODEL.pt ...`: contrastive
// training of the correspondence feature extractors (issue 4). Progress per logged step,
// checkpoints and resume (--checkpoint-dir), Ctrl-C stops after writing a checkpoint.
#include <cstdio>
#include <filesystem>
#include <memory>

#include "commands.h"
#include "reflpose/pipeline/rm_training.h"
#include "reflpose/pipeline/sfs_data.h"
#include "reflpose/pipeline/training_data.h"
#include "reflpose/rmap/rm_features.h"

namespace reflpose::cli {
namespace {

struct TrainFeatureArgs {
  std::string kind = "normal", data, val, out, checkpoint_dir;
  int max_pairs = 0, val_pairs = 64, crop = 128, rm_size = 128;
  bool no_gbr = false, no_rot_scale = false, force = false;
  FeatureTrainOptions o;
};

void RunTrainFeatures(const TrainFeatureArgs& a) {
  CheckOutputFile(a.out, a.force);
  FeatureTrainOptions o = a.o;
  o.gbr_augmentation = !a.no_gbr;
  if (o.canonical_gbr_input && a.kind != "normal") throw CommandError("--canonical-gbr applies to --kind normal only");
  if (o.hard_negative_weight > 0.0 && a.kind != "normal") throw CommandError("--hard-negatives applies to --kind normal only");
  if (o.geometry_channels && a.kind != "normal") throw CommandError("--geometry-channels applies to --kind normal only");
  if (!o.init_model.empty() && !std::filesystem::exists(o.init_model))
    throw CommandError("--init-from " + o.init_model + ": model file not found");
  o.rotation_scale_augmentation = !a.no_rot_scale;
  o.checkpoint_dir = a.checkpoint_dir;
  const std::string bad = o.Check();
  if (!bad.empty()) throw CommandError("invalid option: " + bad);
  auto prog = [](const char* what) {
    return [what](int i, int n) {
      if (i % 100 == 0 || i == n) std::fprintf(stderr, "\rloading %s pairs: %d/%d", what, i, n);
      if (i == n) std::fprintf(stderr, "\n");
    };
  };
  const bool rmap = a.kind == "rmap";
  if (rmap && a.crop <= 0) throw CommandError("--kind rmap needs --crop > 0 (RMs are estimated on the crops)");
  const auto train = LoadFeatureTrainingPairs(a.data, a.max_pairs, prog("training"), a.crop, rmap);
  std::vector<FeatureTrainingPair> val;
  if (!a.val.empty()) val = LoadFeatureTrainingPairs(a.val, a.val_pairs, prog("validation"), a.crop, rmap);
  std::printf("training %s feature extractor on %zu pairs (%zu validation), %d steps, GBR aug %s, rotation/scale aug %s\n",
              a.kind.c_str(), train.size(), val.size(), o.steps, o.gbr_augmentation ? "on" : "off",
              o.rotation_scale_augmentation ? "on" : "off");
  std::fflush(stdout);
  auto log = [](const std::string& l) {
    std::printf("%s\n", l.c_str());
    std::fflush(stdout);
  };
  FeatureTrainReport r;
  if (rmap) {
    RmSamplerOptions so;
    so.rm_size = a.rm_size;
    so.noise_deg = o.normal_noise_deg;
    so.gbr_augmentation = o.gbr_augmentation;
    so.rotation_max_deg = o.rotation_scale_augmentation ? o.rotation_max_deg : 0.0;
    const FeatureSampleFn train_fn = MakeRmSampler(train, so), val_fn = MakeRmSampler(val, so);
    const double radius = a.rm_size * 5.0 / 360.0;  // 5 deg: an upper bound on the angle per texel
    std::printf("RM extractor: %dx%d reflection-layout maps, validation precision within %.2f texels (<= 5 deg)\n",
                a.rm_size, a.rm_size, radius);
    r = TrainFeatureNetFromSampler(train.size(), train_fn, val.size(), val_fn, kRmFeatureChannels, radius, o, a.out, log);
  } else {
    r = TrainFeatureNet(train, val, o, a.out, log);
  }
  if (r.interrupted) {
    std::printf("interrupted at step %d; checkpoint written to %s (rerun the same command to resume)\n",
                r.steps_done, a.checkpoint_dir.c_str());
    throw CommandError("training interrupted", 130);
  }
  std::printf("done: %d steps, last loss %.4f, validation nearest-neighbour precision (GBR + 3 deg) %.4f, %.0f s; wrote %s\n",
              r.steps_done, r.last_loss, r.val_precision, r.wall_s, a.out.c_str());
}

struct TrainSfsArgs {
  std::string data, val, out, checkpoint_dir;
  int max_pairs = 0, val_pairs = 16, work_size = 128;
  double init_smoothing = kSilhouetteSmoothing;
  bool no_flips = false, force = false;
  SfsTrainOptions o;
};

void RunTrainSfs(const TrainSfsArgs& a) {
  CheckOutputFile(a.out, a.force);
  SfsTrainOptions o = a.o;
  o.flips = !a.no_flips;
  o.checkpoint_dir = a.checkpoint_dir;
  const std::string bad = o.Check();
  if (!bad.empty()) throw CommandError("invalid option: " + bad);
  if (a.work_size < 32 || a.work_size % 8 != 0) throw CommandError("--work-size must be >= 32 and divisible by 8");
  auto prog = [](const char* what) {
    return [what](int i, int n) {
      if (i % 50 == 0 || i == n) std::fprintf(stderr, "\rloading %s pairs: %d/%d", what, i, n);
      if (i == n) std::fprintf(stderr, "\n");
    };
  };
  const int rm_size = SfsDefaultRmSize();
  auto views = [](const std::vector<SfsDataView>& d) {
    std::vector<SfsView> v;
    for (const auto& x : d) v.push_back(x.view);
    return v;
  };
  if (!(a.init_smoothing >= 0)) throw CommandError("--init-smoothing must be >= 0");
  const auto train = views(LoadSfsViews(a.data, a.max_pairs, a.work_size, rm_size, true, prog("training"), a.init_smoothing));
  std::vector<SfsView> val;
  if (!a.val.empty()) {
    val = views(LoadSfsViews(a.val, a.val_pairs, a.work_size, rm_size, true, prog("validation"), a.init_smoothing));
  }
  std::printf("training single-view networks on %zu views (%zu validation), %d steps of %d views, %d iterations, flips %s\n",
              train.size(), val.size(), o.steps, o.batch, o.iterations, o.flips ? "on" : "off");
  std::fflush(stdout);
  auto log = [](const std::string& l) {
    std::printf("%s\n", l.c_str());
    std::fflush(stdout);
  };
  const SfsTrainReport r = TrainSfsNet(train, val, o, a.out, log);
  if (r.interrupted) {
    std::printf("interrupted at step %d; checkpoint written to %s (rerun the same command to resume)\n",
                r.steps_done, a.checkpoint_dir.c_str());
    throw CommandError("training interrupted", 130);
  }
  std::printf("done: %d steps, last loss %.4f, validation mean normal error %.2f deg, %.0f s; wrote %s\n", r.steps_done,
              r.last_loss, r.val_error_deg, r.wall_s, a.out.c_str());
}

void RegisterTrainSfs(CLI::App* train) {
  auto a = std::make_shared<TrainSfsArgs>();
  CLI::App* sub = train->add_subcommand("sfs", "Supervised training of the single-view RM and normal networks");
  sub->add_option("--data", a->data, "training split (reflpose dataset output, with normals and RMs)")->required();
  sub->add_option("--val", a->val, "validation split (mean normal error)");
  sub->add_option("--val-pairs", a->val_pairs, "validation pairs used")->capture_default_str();
  sub->add_option("--max-pairs", a->max_pairs, "use at most this many training pairs (0 = all)")->capture_default_str();
  sub->add_option("--out", a->out, "output model (.pt, with a .json sidecar)")->required();
  sub->add_option("--checkpoint-dir", a->checkpoint_dir, "checkpoints; an existing one is resumed");
  sub->add_option("--steps", a->o.steps, "total optimiser steps")->capture_default_str();
  sub->add_option("--batch", a->o.batch, "views per step")->capture_default_str();
  sub->add_option("--lr", a->o.learning_rate, "Adam learning rate")->capture_default_str();
  sub->add_option("--rm-weight", a->o.rm_weight, "weight of the RM loss")->capture_default_str();
  sub->add_option("--iterations", a->o.iterations, "unrolled RM / normal alternations")->capture_default_str();
  sub->add_option("--refine-widths", a->o.refine_widths, "a new model's refinement UNet widths (recorded in the model)")->delimiter(',')->capture_default_str();
  sub->add_flag("--residual-input", a->o.residual_input, "a new model's normal network corrects its input normals instead of the attended cell normal (recorded in the model)");
  sub->add_option("--gbr-loss", a->o.gbr_loss_weight,
                  "weight of the GBR-invariant normal loss (1 - cos after each view's best GBR fit), 0..1")
      ->capture_default_str();
  sub->add_option("--teacher-rm", a->o.teacher_rm_prob, "probability that the normal network sees the ground-truth RM")->capture_default_str();
  sub->add_option("--work-size", a->work_size, "crop side [px] (as `reflpose shape`)")->check(CLI::Range(32, 512))->capture_default_str();
  sub->add_option("--threads", a->o.threads, "torch threads")->check(CLI::Range(1, 256))->capture_default_str();
  sub->add_option("--seed", a->o.seed, "seed")->capture_default_str();
  sub->add_option("--val-every", a->o.val_every, "validation interval [steps]")->capture_default_str();
  sub->add_option("--checkpoint-every", a->o.checkpoint_every, "checkpoint interval [steps]")->capture_default_str();
  sub->add_option("--init-smoothing", a->init_smoothing, "smoothing of the silhouette's starting normals (sigma / object radius; 0 = none)")->capture_default_str();
  sub->add_flag("--no-flips", a->no_flips, "disable flip augmentation");
  sub->add_flag("--force", a->force, "overwrite --out");
  sub->callback([a]() { RunTrainSfs(*a); });
}

}  // namespace

void RegisterTrainCommand(CLI::App& app) {
  CLI::App* train = app.add_subcommand("train", "Train networks (feature extractors, single-view networks)");
  train->require_subcommand(1);
  RegisterTrainSfs(train);
  auto a = std::make_shared<TrainFeatureArgs>();
  CLI::App* sub = train->add_subcommand("features", "Contrastive (InfoNCE) training of correspondence features");
  sub->add_option("--kind", a->kind, "normal (normal-map extractor) or rmap")->check(CLI::IsMember({"normal", "rmap"}))->capture_default_str();
  sub->add_option("--data", a->data, "training split (reflpose dataset output)")->required();
  sub->add_option("--val", a->val, "validation split for precision@3px");
  sub->add_option("--val-pairs", a->val_pairs, "validation pairs used")->capture_default_str();
  sub->add_option("--max-pairs", a->max_pairs, "use at most this many training pairs (0 = all)")->capture_default_str();
  sub->add_option("--out", a->out, "output model (.pt, with a .json sidecar)")->required();
  sub->add_option("--checkpoint-dir", a->checkpoint_dir, "checkpoints; an existing one is resumed");
  sub->add_option("--steps", a->o.steps, "total optimiser steps")->capture_default_str();
  sub->add_option("--batch", a->o.batch_pairs, "pairs per step")->capture_default_str();
  sub->add_option("--corrs", a->o.corrs_per_pair, "correspondences per pair")->capture_default_str();
  sub->add_option("--lr", a->o.learning_rate, "Adam learning rate")->capture_default_str();
  sub->add_option("--local-negatives", a->o.local_negative_weight, "weight of the localisation term: the other view's features within --local-radius px of each true position as negatives (0 = off)")->check(kNonNegative)->capture_default_str();
  sub->add_option("--local-radius", a->o.local_negative_radius, "radius of the localisation term's offsets [px]")->check(kPositive)->capture_default_str();
  sub->add_option("--hard-negatives", a->o.hard_negative_weight, "normal kind: weight of the hard-negative term: the other view's pixels whose input normals look most like the query's, away from its true position (0 = off)")->check(kNonNegative)->capture_default_str();
  sub->add_option("--hard-count", a->o.hard_negative_count, "hard-negative term: negatives per correspondence")->check(kPositive)->capture_default_str();
  sub->add_option("--hard-min-px", a->o.hard_negative_min_px, "hard-negative term: least distance of a negative from the true position [px]")->check(kNonNegative)->capture_default_str();
  sub->add_option("--negative-exclusion", a->o.negative_exclusion_px, "leave InfoNCE negatives within this many px of the query's true position (either view) out of its softmax (0 = plain InfoNCE)")->check(kNonNegative)->capture_default_str();
  sub->add_option("--threads", a->o.threads, "torch threads")->check(CLI::Range(1, 256))->capture_default_str();
  sub->add_option("--seed", a->o.seed, "seed")->capture_default_str();
  sub->add_option("--val-every", a->o.val_every, "validation interval [steps]")->capture_default_str();
  sub->add_option("--noise", a->o.normal_noise_deg, "normal noise augmentation [deg]")->capture_default_str();
  sub->add_option("--rot-max", a->o.rotation_max_deg, "in-plane rotation augmentation per view, +- [deg]")->capture_default_str();
  sub->add_option("--scale-min", a->o.scale_min, "scale augmentation minimum")->capture_default_str();
  sub->add_option("--scale-max", a->o.scale_max, "scale augmentation maximum")->capture_default_str();
  sub->add_option("--rm-size", a->rm_size, "--kind rmap: RM side [texels]")->capture_default_str();
  sub->add_option("--crop", a->crop, "crop each view to its mask at this size like `reflpose match` (0 = as rendered)")->capture_default_str();
  sub->add_option("--save-at", a->o.save_at, "also keep model_step<N>.pt snapshots in --checkpoint-dir at these steps")->delimiter(',');
  sub->add_flag("--no-gbr-aug", a->no_gbr, "disable GBR augmentation (the paper's ablation)");
  sub->add_flag("--canonical-gbr", a->o.canonical_gbr_input, "--kind normal: the net sees every input at its canonical GBR (core/gbr.h CanonicalGbr; recorded in the model, applied by every user of it)");
  sub->add_flag("--geometry-channels", a->o.geometry_channels, "--kind normal: the net also sees 4 GBR-invariant channels of its input's shape (nn/feature_net.h NormalGeometryChannels; recorded in the model)");
  sub->add_option("--init-from", a->o.init_model, "without a checkpoint to resume: start from this model's weights (a model without --geometry-channels may seed one with them; the new channels start at 0); the optimiser starts afresh");
  sub->add_option("--init-step", a->o.init_step, "with --init-from: the step to start counting at (the per-step draws depend on it)")->check(kNonNegative)->capture_default_str();
  sub->add_flag("--no-rot-scale-aug", a->no_rot_scale, "disable in-plane rotation and scale augmentation");
  sub->add_flag("--force", a->force, "overwrite --out");
  sub->callback([a]() { RunTrainFeatures(*a); });
}

}  // namespace reflpose::cli
