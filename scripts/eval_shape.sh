#!/usr/bin/env bash
# Issue-5 evaluation of the committed single-view model (docs/shape.md): every figure in that
# document comes from one run of this script. Needs the test split (reflpose dataset --split
# test --seed 13 --count 100 --res 128; environments and meshes disjoint from training) in $TEST
# (default data/test_s13; seed 12's scenes, data/test and data/test_v2, are the validation
# split the model choices were made on) and ../shared/pairs/dev. Writes docs/results/shape/*.json,
# *.txt and the figures docs/images/shape_*.png; existing files are replaced.
set -euo pipefail
cd "$(dirname "$0")/.."
TEST=${TEST:-data/test_s13}
DEV=${DEV:-../shared/pairs/dev}
MODEL=${MODEL:-models/sfs/model.pt}
OUT=docs/results/shape
mkdir -p "$OUT" docs/images
BIN=${BIN:-build/reflpose}
B="$BIN bench shape --threads 2 --force --model $MODEL"
run() { local name=$1; shift; echo "== $name: $*"; $B "$@" --out "$OUT/$name.json" 2> "$OUT/$name.log" | tee "$OUT/$name.txt"; }
run test --pairs "$TEST" --viz docs/images/shape_test.png --viz-count 6
if [ -d "$DEV" ]; then
  run dev --pairs "$DEV" --viz docs/images/shape_dev.png --viz-count 8
fi
