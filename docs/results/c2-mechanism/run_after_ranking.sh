#!/usr/bin/env bash
# After the ranking: the shipped dilute scenario at full length (600 s, 4 seeds, reference
# numerics, through the CLI so it leaves a normal run folder with anatomy.npz), then the N0 where
# the wall-bounce regime dies (20 + 20, 4 seeds, 150 s, e_w = 0.82).
# Usage: bash run_after_ranking.sh TAICHI_SEG PYTHON OUTDIR
set -euo pipefail
TS=$1; PY=$2; OUT=$3; HERE=$(cd "$(dirname "$0")" && pwd)
[ -d "$OUT/runs/c2-dilute-600s" ] || nice -n 5 "$TS" run c2-dilute --seconds 600 --replicas 4 --seed 0 \
    --out "$OUT/runs/c2-dilute-600s" --quiet --threads 1 || echo "FAILED: c2-dilute"
[ -f "$OUT/n40_ew0.82.json" ] || nice -n 5 "$PY" "$HERE/escape_probe.py" --name n40_ew0.82 --seconds 150 \
    --seeds 0,1,2,3 --n-smooth 20 --n-rough 20 --xpack 6 --out "$OUT" --rep "G0.13ew0.82:contact.wall_restitution=0.82" \
    || echo "FAILED: n40"
