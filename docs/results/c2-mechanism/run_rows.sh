#!/usr/bin/env bash
# Rows at the wall: 50 + 50 spheres in boxes 1.5x and 2x as wide as the paper's (2.4 and 1.8 rows),
# beside the 1x (3.6 rows, the ranking's base) and 3x (1.2 rows) runs; k = 1e3 m g/d screening.
# Usage: bash run_rows.sh PYTHON OUTDIR
set -uo pipefail
PY=$1; OUT=$2; HERE=$(cd "$(dirname "$0")" && pwd)
K=contact.stiffness=661.3; EW=contact.wall_restitution=0.82
for spec in 2:0.2246 1.5:0.16845; do
  f=${spec%%:*}; w=${spec##*:}
  [ -f "$OUT/n100_W${f}x.json" ] || nice -n 5 "$PY" "$HERE/escape_probe.py" --name "n100_W${f}x" --seconds 120 \
    --seeds 0,1 --n-smooth 50 --n-rough 50 --xpack 10 --out "$OUT" --set $K --set $EW --set box.width=$w --rep "W${f}x:"
done
