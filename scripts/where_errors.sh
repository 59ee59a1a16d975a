#!/usr/bin/env bash
# Where the match -> solve errors come from (docs/matching.md, "Where the errors are"): the first
# 50 validation pairs ($VAL, default data/test_v2: the scenes choices are made on, never the test
# split) through `bench match --solve --diagnose` with the default matcher, with inputs made easier
# (no GBR; no GBR and no noise), with other RANSAC seeds, the radial gain, the mirror / normal mix and
# its material-aware form; then the per-pair
# table of scripts/where_errors.py. Writes docs/results/matching/where_errors/*.{json,txt}; existing
# files are replaced. ONLY="base seed1 ..." runs only the named configurations. (The options tried and
# removed, tried_options.patch there, apply to commit 9161b6a; their runs used this script's command.)
# before_diffuse_base/ there holds this script's output for commit 2e9f80e, before the diffuse-base
# removal became the default; `no_diffuse_base` below reproduces its base run.
set -euo pipefail
cd "$(dirname "$0")/.."
VAL=${VAL:-data/test_v2}
OUT=docs/results/matching/where_errors
BIN=${BIN:-build/reflpose}
N=${N:-50}
M=models/feature_normal_gbr/model.pt
mkdir -p "$OUT"
# name|options, one configuration per line
while IFS='|' read -r name opts; do
  [ -z "$name" ] && continue
  if [ -n "${ONLY:-}" ] && [[ " $ONLY " != *" $name "* ]]; then continue; fi
  echo "== $name: $opts"
  # shellcheck disable=SC2086  # $opts holds several options
  "$BIN" bench match --threads 2 --force --max-pairs "$N" --pairs "$VAL" --model "$M" --solve --diagnose $opts \
    --out "$OUT/$name.json" 2> "$OUT/$name.log" < /dev/null | tee "$OUT/$name.txt"
done <<'CONFIGS'
base|
nogbr|--no-distort
clean|--no-distort --noise 0
seed1|--ransac-seed 1
seed2|--ransac-seed 2
radial|--align-radial-gain
mix|--align-normal-mix
auto_mix_0.75|--align-auto-mix 0.75
no_diffuse_base|--align-diffuse-base 0
always_diffuse_base|--align-diffuse-base-min-share 0
CONFIGS
/usr/bin/python3 scripts/where_errors.py "$OUT" | tee "$OUT/summary.md"
