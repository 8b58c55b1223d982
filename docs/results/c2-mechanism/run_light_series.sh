#!/usr/bin/env bash
# Light-only C2 series against the paper's Fig. 4 (issue: c2 mechanism, item 2).
# N0 = 25/50/75/100 smooth spheres, 4 seeds, 300 s, wall restitution 0.9 ("same") and 0.82 as
# per-replica variants of one Simulation per N0. Reference numerics (k = 1e4 m g/d, dt = t_c/50).
# Run from a checkout with the package installed: bash run_light_series.sh PYTHON OUTDIR
set -euo pipefail
PY=${1:-.venv/bin/python}; OUT=${2:-data}; HERE=$(cd "$(dirname "$0")" && pwd)
for spec in ${SERIES:-25:6 50:8 100:14 75:11}; do
  n=${spec%%:*}; xp=${spec##*:}
  [ -f "$OUT/light_n$n.json" ] && continue
  nice -n 5 "$PY" "$HERE/escape_probe.py" --name "light_n$n" --seconds 300 --seeds 0,1,2,3 \
    --n-smooth "$n" --n-rough 0 --xpack "$xp" --out "$OUT" \
    --rep "ew0.9:contact.wall_restitution=0.9" --rep "ew0.82:contact.wall_restitution=0.82"
done
