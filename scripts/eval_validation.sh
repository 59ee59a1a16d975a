#!/usr/bin/env bash
# Matching choices on the validation scenes (docs/matching.md, "Validation on all 100 pairs"):
# `bench match --solve` on every pair of $VAL (default data/test_v2 = `reflpose dataset --split test
# --seed 12 --count 100 --res 128`, the scenes choices are made on; never the test split) for the
# default and each candidate option. Writes docs/results/matching/validation100/*.json; existing
# files are replaced. Extra models (e.g. a training continuation) can be added with
# EXTRA_MODELS="name=path.pt ...".
set -euo pipefail
cd "$(dirname "$0")/.."
VAL=${VAL:-data/test_v2}
OUT=docs/results/matching/validation100
BIN=${BIN:-build/reflpose}
M=models/feature_normal_gbr/model.pt
mkdir -p "$OUT"
run() {
  local name=$1; shift
  echo "== $name: $*"
  "$BIN" bench match --threads 2 --force --max-pairs 100 --pairs "$VAL" --solve "$@" --out "$OUT/$name.json" \
    2> "$OUT/$name.log" | tee "$OUT/$name.txt"
}
run default --model "$M"
run pixel_weight_1.5 --model "$M" --refine-pixel-weight 1.5
run pixel_weight_6 --model "$M" --refine-pixel-weight 6
run concordance --model "$M" --align-score concordance
run spread_0.99 --model "$M" --spread-fraction 0.99
run position3 --model "$M" --position-rounds 3
run guided_p2_n10 --model "$M" --guided --guided-pixel 2 --guided-normal 10
run no_step1_depth --model "$M" --no-step1-depth --refine-pixel-weight 1
for nm in ${EXTRA_MODELS:-}; do run "${nm%%=*}" --model "${nm#*=}"; done
