#!/usr/bin/env bash
# C1 from the lattice start against C1 from a disordered dense start (MODEL.md §9, start layouts).
# The lattice run is the gallery's C1 (taichi-seg reproduce --full --profile fast, 2 seeds x 960 s);
# the disordered start runs 2 seeds x 360 s (the 6 min panel) with snapshots at the lattice run's first times.
# Usage: bash docs/results/c1-start/run.sh REPRO_OUT WORK   (REPRO_OUT: reproduce's --out)
set -euo pipefail
repro=${1:?reproduce --out folder}
work=${2:?folder for the disordered run}
ts=${TAICHI_SEG:-taichi-seg}
py=${PYTHON:-python}
if [ ! -f "$work/c1-disordered/manifest.json" ]; then
  nice "$ts" run c1-disordered --profile fast --replicas 2 --seed 0 --seconds 360 \
    --snapshot-times 30,60,120,180,240,300,360 --out "$work/c1-disordered"
elif ! grep -q '"status": "completed"' "$work/c1-disordered/manifest.json"; then
  nice "$ts" resume "$work/c1-disordered"
fi
"$ts" analyze "$repro/paper/c1"          # analysis.json of this layout (reproduce may hold an older one)
"$ts" analyze "$work/c1-disordered"
"$py" "$(dirname "$0")/compare.py" --run lattice="$repro/paper/c1" --run disordered="$work/c1-disordered" \
  --out "$(dirname "$0")"
