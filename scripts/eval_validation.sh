#!/usr/bin/env bash
# Matching choices on the validation scenes (docs/matching.md, "Validation on all 100 pairs"):
# `bench match --solve` on every pair of $VAL (default data/test_v2 = `reflpose dataset --split test
# --seed 12 --count 100 --res 128`, the scenes choices are made on; never the test split) for the
# default and each candidate option. Writes docs/results/matching/validation100/*.json; existing
# files are replaced. Extra models (e.g. a training continuation) can be added with
# EXTRA_MODELS="name=path.pt ...". ONLY="default no_dense ..." runs only the named configurations.
# (docs/results/matching/validation100_before_dense/ holds this script's output for the code of
# commit 734aadb, before the dense step-1 refinement became the default.)
set -euo pipefail
cd "$(dirname "$0")/.."
VAL=${VAL:-data/test_v2}
OUT=docs/results/matching/validation100
BIN=${BIN:-build/reflpose}
M=models/feature_normal_gbr/model.pt
mkdir -p "$OUT"
run() {
  local name=$1; shift
  if [ -n "${ONLY:-}" ] && [[ " $ONLY " != *" $name "* ]]; then return 0; fi
  echo "== $name: $*"
  "$BIN" bench match --threads 2 --force --max-pairs 100 --pairs "$VAL" --solve "$@" --out "$OUT/$name.json" \
    2> "$OUT/$name.log" | tee "$OUT/$name.txt"
}
run default --model "$M"
run no_dense --model "$M" --no-dense-step1
run dense_matched_rows_in_refinement --model "$M" --no-dense-rows-in-refinement
run dense_rows_for_solver --model "$M" --dense-rows-for-solver
run dense_depth_scale_10 --model "$M" --dense-depth-scale 10
run dense_stride2_50it --model "$M" --dense-stride 2 --dense-iterations 50
run pixel_weight_1.5 --model "$M" --refine-pixel-weight 1.5
run pixel_weight_6 --model "$M" --refine-pixel-weight 6
run concordance --model "$M" --align-score concordance
run spread_0.99 --model "$M" --spread-fraction 0.99
run position3 --model "$M" --position-rounds 3
run guided_p2_n10 --model "$M" --guided --guided-pixel 2 --guided-normal 10
run no_step1_depth --model "$M" --no-step1-depth --refine-pixel-weight 1 --no-dense-step1
# Robust integration of each crop's normals (shape/integrate.h; opt-in) and the s_reg prior's
# exponents of the eta sweep / the alignment refinement (defaults 0.1 / 0.02).
# The material-aware mirror / normal mix of the RM score (docs/matching.md, "Where the errors are").
run auto_mix_0.75 --model "$M" --align-auto-mix 0.75
# The diffuse-base removal (default since its revision; docs/matching.md, "Diffuse base"): off, and the
# degree-3 base.
run no_diffuse_base --model "$M" --align-diffuse-base 0
run diffuse_base_order3 --model "$M" --align-diffuse-base-order 3
run integrate_cauchy_20_0.2 --model "$M" --integrate-robust-iterations 20 --integrate-robust-scale 0.2 --integrate-robust-cauchy
run integrate_cauchy_50_0.2 --model "$M" --integrate-robust-iterations 50 --integrate-robust-scale 0.2 --integrate-robust-cauchy
run integrate_huber_20_0.05 --model "$M" --integrate-robust-iterations 20 --integrate-robust-scale 0.05 --integrate-robust-huber
run sreg_0_0 --model "$M" --align-sreg-exponent 0 --refine-sreg-exponent 0
run sreg_0.02_0.02 --model "$M" --align-sreg-exponent 0.02 --refine-sreg-exponent 0.02
run sreg_0.05_0.01 --model "$M" --align-sreg-exponent 0.05 --refine-sreg-exponent 0.01
run sreg_0.1_0.05 --model "$M" --align-sreg-exponent 0.1 --refine-sreg-exponent 0.05
run sreg_0.2_0.02 --model "$M" --align-sreg-exponent 0.2 --refine-sreg-exponent 0.02
run sreg_0.3_0.05 --model "$M" --align-sreg-exponent 0.3 --refine-sreg-exponent 0.05
run sreg_0.3_0.02 --model "$M" --align-sreg-exponent 0.3 --refine-sreg-exponent 0.02
run sreg_0.3_0.1 --model "$M" --align-sreg-exponent 0.3 --refine-sreg-exponent 0.1
run sreg_0.5_0.05 --model "$M" --align-sreg-exponent 0.5 --refine-sreg-exponent 0.05
run radial_gain --model "$M" --align-radial-gain
for nm in ${EXTRA_MODELS:-}; do run "${nm%%=*}" --model "${nm#*=}"; done
