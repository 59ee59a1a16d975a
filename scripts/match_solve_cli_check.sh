#!/usr/bin/env bash
# `reflpose match` -> `reflpose solve` through the files against `bench match --solve` on the
# same pairs (ground-truth normals, no GBR, no noise: the files hold the normals as rendered).
# Prints one line per pair: the rotation error of the CLI path, of the CLI path with
# `solve --rerun-step1`, and of the bench; docs/matching.md "match -> solve through the files".
# Usage: scripts/match_solve_cli_check.sh [SPLIT=data/test_v2] [N=12]
set -euo pipefail
cd "$(dirname "$0")/.."
SPLIT=${1:-data/test_v2}
N=${2:-12}
BIN=${BIN:-build/reflpose}
MODEL=${MODEL:-models/feature_normal_gbr/model.pt}
TMP=$(mktemp -d)
trap 'rm -rf "$TMP"' EXIT
err() {  # geodesic error [deg] of pose.json $2 against gt.json $1, or "unresolved"
  python3 - "$1" "$2" <<'PY'
import json, math, sys
g = json.load(open(sys.argv[1]))["R21"]
p = json.load(open(sys.argv[2]))
if not p.get("eta_resolved", True) or p.get("R21") is None:
    print("unresolved"); sys.exit()
e = p["R21"]
tr = sum(g[k][i] * e[k][i] for i in range(3) for k in range(3))
print("%.2f" % math.degrees(math.acos(max(-1.0, min(1.0, (tr - 1) / 2)))))
PY
}
$BIN bench match --threads 2 --force --max-pairs "$N" --pairs "$SPLIT" --model "$MODEL" --solve --no-distort --noise 0 \
  --out "$TMP/bench.json" > /dev/null 2>&1
printf "%-8s %12s %14s %12s\n" pair "match->solve" "--rerun-step1" "bench"
for D in $(ls -d "$SPLIT"/*/ | head -n "$N"); do
  p=$(basename "$D")
  $BIN match --image1 "$D/view1.exr" --mask1 "$D/mask1.png" --normal1 "$D/normal1.exr" \
    --image2 "$D/view2.exr" --mask2 "$D/mask2.png" --normal2 "$D/normal2.exr" --model-normal "$MODEL" \
    --out "$TMP/$p.corrs.json" --force > /dev/null 2>&1
  a=unresolved; b=unresolved
  if $BIN solve --quiet --force --corrs "$TMP/$p.corrs.json" --out "$TMP/a.json" > /dev/null 2>&1 || [ -f "$TMP/a.json" ]; then a=$(err "$D/gt.json" "$TMP/a.json"); fi
  rm -f "$TMP/a.json"
  if $BIN solve --quiet --force --rerun-step1 --corrs "$TMP/$p.corrs.json" --out "$TMP/b.json" > /dev/null 2>&1 || [ -f "$TMP/b.json" ]; then b=$(err "$D/gt.json" "$TMP/b.json"); fi
  rm -f "$TMP/b.json"
  c=$(python3 -c "
import json, sys
for q in json.load(open('$TMP/bench.json'))['pairs']:
    if q['pair'] == '$p': print('%.2f' % q['rotation_error_deg'] if q.get('solved') else 'unresolved')")
  printf "%-8s %12s %14s %12s\n" "$p" "$a" "$b" "$c"
done
