#!/usr/bin/env bash
# Issue-6 evaluation (docs/estimate.md): every figure there comes from one run of this script.
#  1. ../shared/pairs/dev (Blender Cycles renders): every method of `reflpose bench pairs`
#     in one run -> docs/results/pairs/dev/{pairs.json,table.txt}; the estimate outputs of
#     the full method per pair in runs/pairs_dev/ (matches.png, cameras.png for the docs).
#  2. Our test split ($TEST, default data/test_s13 = `reflpose dataset --split test --seed 13
#     --count 100 --res 128`, environments and meshes held out from training; seed 12's scenes
#     are the validation split's), first $TEST_PAIRS pairs:
#     every method -> docs/results/pairs/test/.
#  3. The flatness study: the dev scenes re-rendered by our renderer (`reflpose render
#     --from-blender`, assets from $ASSETS) with the mesh scaled along view 1's axis by
#     lambda in {0.69, 0.83, 1.0, 1.2, 1.44} (data/flatness/l<lambda>/), full against no-rm
#     -> docs/results/pairs/flatness_<lambda>/ and docs/results/pairs/flatness.txt.
# Existing result files are replaced; rendered pairs are reused if present. PARTS (default
# dev,test,flatness) picks the parts to run, e.g. PARTS=dev,test or PARTS=flatness.
set -euo pipefail
cd "$(dirname "$0")/.."
DEV=${DEV:-../shared/pairs/dev}
TEST=${TEST:-data/test_s13}
TEST_PAIRS=${TEST_PAIRS:-40}
ASSETS=${ASSETS:-../shared/assets}
OUT=docs/results/pairs
BIN=${BIN:-build/reflpose}
mkdir -p "$OUT"
B="$BIN bench pairs --threads 2 --force"
PARTS=${PARTS:-dev,test,flatness}
part() { [[ ",$PARTS," == *",$1,"* ]]; }

if part dev; then
  echo "== dev: $DEV"
  $B --pairs "$DEV" --method all --out "$OUT/dev" --outputs-dir runs/pairs_dev 2> "$OUT/dev.log"
fi
if part test; then
  echo "== test: $TEST (first $TEST_PAIRS pairs)"
  $B --pairs "$TEST" --max-pairs "$TEST_PAIRS" --method all --out "$OUT/test" 2> "$OUT/test.log"
fi

if ! part flatness; then
  echo "== flatness study skipped (PARTS=$PARTS)"
  exit 0
fi
echo "== flatness study"
: > "$OUT/flatness.txt"
for L in 0.69 0.83 1.0 1.2 1.44; do
  D=data/flatness/l$L
  mkdir -p "$D"
  for P in "$DEV"/*/; do
    name=$(basename "$P")
    [ -f "$D/$name/gt.json" ] && continue
    mkdir -p "$D/.spec"
    python3 - "$P/gt.json" "$D/.spec/$name.json" "$L" <<'PY'
import json, sys
g = json.load(open(sys.argv[1]))
g["depth_scale_along_view1"] = float(sys.argv[3])
json.dump(g, open(sys.argv[2], "w"), indent=1)
PY
    $BIN render --quiet --from-blender "$D/.spec/$name.json" --assets "$ASSETS" --out "$D/$name" --force
  done
  $B --pairs "$D" --method full,no-rm --out "$OUT/flatness_$L" 2> "$OUT/flatness_$L.log"
  { echo "lambda = $L"; tail -n 2 "$OUT/flatness_$L/table.txt"; } >> "$OUT/flatness.txt"
done
cat "$OUT/flatness.txt"
