#!/usr/bin/env bash
# Issue-4 evaluation of the committed feature models (docs/matching.md): every figure in
# that document comes from one run of this script. Needs a test split (reflpose dataset
# --split test --seed 13 --count 100) in $TEST (default data/test_s13; data/test_v2, seed 12, holds the
# scenes of the validation split data/test and is used for choices) and, for the Blender pairs,
# ../shared/pairs/dev. Writes docs/results/matching/*.json; existing files are replaced.
set -euo pipefail
cd "$(dirname "$0")/.."
TEST=${TEST:-data/test_s13}
DEV=${DEV:-../shared/pairs/dev}
OUT=docs/results/matching
N=${N:-50}
mkdir -p "$OUT"
BIN=${BIN:-build/reflpose}
B="$BIN bench match --threads 2 --force --max-pairs $N"
M=models/feature_normal_gbr/model.pt
run() { local name=$1; shift; echo "== $name: $*"; $B "$@" --out "$OUT/$name.json" 2> "$OUT/$name.log" | tee "$OUT/$name.txt"; }
# Default matcher (RM alignment refined over all nine parameters), with per-pair diagnostics
# of step 1 and the alignment against the truth; then the eta sweep alone (the earlier default).
run test_gbr_s095_solve --pairs "$TEST" --model "$M" --solve --diagnose
run test_gbr_s095_sweep_solve --pairs "$TEST" --model "$M" --solve --diagnose --no-refine-align
# Without the dense step-1 refinement (the default before it), with and without the RM refinement
run test_gbr_s095_nodense_solve --pairs "$TEST" --model "$M" --solve --diagnose --no-dense-step1
run test_gbr_s095_nodense_sweep_solve --pairs "$TEST" --model "$M" --solve --diagnose --no-dense-step1 --no-refine-align
# Step 1 without the rows' depths (the default before depth, with its refinement weight 1; no dense step)
run test_gbr_s095_nodepth_solve --pairs "$TEST" --model "$M" --solve --no-step1-depth --refine-pixel-weight 1 --no-dense-step1
run test_gbr_s095_nodepth_sweep_solve --pairs "$TEST" --model "$M" --solve --no-step1-depth --no-refine-align --no-dense-step1
run test_gbr_s099_solve --pairs "$TEST" --model "$M" --spread-fraction 0.99 --solve
# Lin's concordance as the RM-alignment score (opt-in; docs/matching.md, "tried")
run test_gbr_s095_ccc_solve --pairs "$TEST" --model "$M" --solve --diagnose --align-score concordance
# The material-aware mirror / normal mix of the RM score (opt-in; docs/matching.md, "Where the errors are")
run test_auto_mix_0.75_solve --pairs "$TEST" --model "$M" --solve --diagnose --align-auto-mix 0.75
# The default before the diffuse-base removal (docs/matching.md, "Diffuse base")
run test_no_diffuse_base_solve --pairs "$TEST" --model "$M" --solve --diagnose --align-diffuse-base 0
run test_gbr_s095_scales --pairs "$TEST" --model "$M" --scales 0.8,1,1.25 --rm-matcher none
run test_nodistort_s095 --pairs "$TEST" --model "$M" --no-distort --rm-matcher none
# Guided re-matching under step 1's model (opt-in, pipeline/matcher.h): the step-1 gate, and a tighter one.
run test_guided --pairs "$TEST" --model "$M" --solve --guided
run test_guided_p2_n10 --pairs "$TEST" --model "$M" --solve --guided --guided-pixel 2 --guided-normal 10
# Position refinement of step 1's inliers (opt-in, pipeline/matcher.h), with the RM refinement and with the sweep alone.
run test_position3 --pairs "$TEST" --model "$M" --solve --diagnose --position-rounds 3
run test_position3_sweep --pairs "$TEST" --model "$M" --solve --diagnose --no-refine-align --position-rounds 3
# SKIP_FIXED=1 skips the runs whose figures do not depend on the default model (the ablation
# pair at step 2000 and the RM matchers' RM figures), e.g. after retraining feature_normal_gbr.
if [ "${SKIP_FIXED:-0}" != 1 ]; then
for s in 0.95 0.99; do
  run "ablation_aug_step2000_s$s" --pairs "$TEST" --model models/feature_normal_gbr/model_step2000.pt --spread-fraction $s --rm-matcher none
  run "ablation_noaug_step2000_s$s" --pairs "$TEST" --model models/feature_normal_nogbr/model_step2000.pt --spread-fraction $s --rm-matcher none
done
run test_rm_learned --pairs "$TEST" --model "$M" --rm-matcher learned --model-rmap models/feature_rmap_gbr/model.pt
run test_rm_sift --pairs "$TEST" --model "$M" --rm-matcher sift
fi
if [ -d "$DEV" ]; then
  run dev_gbr_s095_solve --pairs "$DEV" --model "$M" --solve --diagnose
  run dev_gbr_s095_sweep_solve --pairs "$DEV" --model "$M" --solve --diagnose --no-refine-align
  run dev_gbr_s095_nodense_solve --pairs "$DEV" --model "$M" --solve --diagnose --no-dense-step1
  run dev_gbr_s095_nodepth_solve --pairs "$DEV" --model "$M" --solve --no-step1-depth --refine-pixel-weight 1 --no-dense-step1
  run dev_gbr_s099_solve --pairs "$DEV" --model "$M" --spread-fraction 0.99 --solve
  run dev_guided --pairs "$DEV" --model "$M" --solve --guided
  run dev_auto_mix_0.75_solve --pairs "$DEV" --model "$M" --solve --diagnose --align-auto-mix 0.75
  run dev_no_diffuse_base_solve --pairs "$DEV" --model "$M" --solve --diagnose --align-diffuse-base 0
fi
# The augmentation ablation at step 4654 (feature_normal_gbr's first run stopped there; the run
# without augmentation was resumed from step 2000 to 4654 with the same recipe): matching and
# match -> solve on the test split. Fixed models: skipped with SKIP_ABLATION_4654=1.
if [ "${SKIP_ABLATION_4654:-0}" != 1 ]; then
for s in 0.95 0.99; do
  run "ablation_aug_step4654_s$s" --pairs "$TEST" --model models/feature_normal_gbr/model_step4654.pt --spread-fraction $s --rm-matcher none
  run "ablation_noaug_step4654_s$s" --pairs "$TEST" --model models/feature_normal_nogbr/model.pt --spread-fraction $s --rm-matcher none
done
run ablation_aug_step4654_solve --pairs "$TEST" --model models/feature_normal_gbr/model_step4654.pt --solve
run ablation_noaug_step4654_solve --pairs "$TEST" --model models/feature_normal_nogbr/model.pt --solve
fi
