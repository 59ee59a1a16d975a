#!/usr/bin/env bash
# Acceptance check of issue 2 through the CLI: N noiseless synthetic sets with 20 pixel+3D
# and 5 reflection correspondences, each written by `reflpose synth`, solved by
# `reflpose solve` and compared by `reflpose compare`. Prints the worst error and the
# number of sets at or above 1e-4 deg. Usage: bench/solve_cli_check.sh [N=1000] [build/reflpose]
set -euo pipefail
N=${1:-1000}
BIN=${2:-build/reflpose}
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
worst=0; bad=0
for ((i = 1; i <= N; i++)); do
  "$BIN" synth --seed "$((100000 + i))" --pixel-normal 20 --reflection 5 \
      --out "$tmp/s.corrs.json" --gt "$tmp/gt.json" --force > /dev/null
  "$BIN" solve --quiet --force --seed "$i" --corrs "$tmp/s.corrs.json" --out "$tmp/pose.json"
  e=$("$BIN" compare --pose "$tmp/pose.json" --gt "$tmp/gt.json")
  worst=$(awk -v a="$worst" -v b="$e" 'BEGIN { print (b > a) ? b : a }')
  bad=$(awk -v n="$bad" -v b="$e" 'BEGIN { print (b >= 1e-4) ? n + 1 : n }')
  if (( i % 100 == 0 )); then echo "[$i/$N] worst so far ${worst} deg, ${bad} sets >= 1e-4 deg" >&2; fi
done
echo "sets=$N worst_error_deg=$worst sets_at_or_above_1e-4_deg=$bad"
[ "$bad" -eq 0 ]
