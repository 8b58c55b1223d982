#!/usr/bin/env bash
# After the ranking: does the regime follow the number of spheres per wall length (a covered
# wall) rather than N? 50 + 50 in a box 3x as wide (1.2 rows at the wall) and 15 + 15 in a box
# 1/3 as wide (3.3 rows), k = 1e3 m g/d screening numerics as the ranking; then the shipped dilute scenario at full length (600 s, 4 seeds, reference
# numerics, through the CLI so it leaves a normal run folder with anatomy.npz), then the N0 where
# the wall-bounce regime dies (20 + 20, 4 seeds, 150 s, e_w = 0.82).
# Usage: bash run_after_ranking.sh TAICHI_SEG PYTHON OUTDIR
set -euo pipefail
TS=$1; PY=$2; OUT=$3; HERE=$(cd "$(dirname "$0")" && pwd)
K=contact.stiffness=661.3; EW=contact.wall_restitution=0.82
[ -f "$OUT/n100_wide.json" ] || nice -n 5 "$PY" "$HERE/escape_probe.py" --name n100_wide --seconds 120 --seeds 0,1 \
    --n-smooth 50 --n-rough 50 --xpack 8 --out "$OUT" --set $K --set $EW --set box.width=0.3369 --rep "W3x:" || echo "FAILED: wide"
[ -f "$OUT/n30_narrow.json" ] || nice -n 5 "$PY" "$HERE/escape_probe.py" --name n30_narrow --seconds 120 --seeds 0,1,2,3 \
    --n-smooth 15 --n-rough 15 --xpack 8 --out "$OUT" --set $K --set $EW --set box.width=0.03743 --rep "W/3:" || echo "FAILED: narrow"
[ -f "$OUT/n30_k1e3.json" ] || nice -n 5 "$PY" "$HERE/escape_probe.py" --name n30_k1e3 --seconds 120 --seeds 0,1,2,3 \
    --n-smooth 15 --n-rough 15 --xpack 6 --out "$OUT" --set $K --set $EW --rep "W:" || echo "FAILED: n30 k1e3"
[ -d "$OUT/runs/c2-dilute-600s" ] || nice -n 5 "$TS" run c2-dilute --seconds 600 --replicas 4 --seed 0 \
    --out "$OUT/runs/c2-dilute-600s" --quiet --threads 1 || echo "FAILED: c2-dilute"
[ -f "$OUT/n40_ew0.82.json" ] || nice -n 5 "$PY" "$HERE/escape_probe.py" --name n40_ew0.82 --seconds 150 \
    --seeds 0,1,2,3 --n-smooth 20 --n-rough 20 --xpack 6 --out "$OUT" --rep "G0.13ew0.82:contact.wall_restitution=0.82" \
    || echo "FAILED: n40"
