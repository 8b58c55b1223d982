#!/usr/bin/env bash
# What governs the layer (issue: c2 mechanism, item 3): the open choices ranked by kappa and the
# light rate at Gamma = 0.1299, wall restitution 0.82, 2 seeds, 120 s (screening). Screening
# numerics: k = 1e3 m g/d (dt = t_c/50 of that k, 3.2x fewer steps than the reference k = 1e4);
# the base point is also run at the reference k as the anchor. The ranking compares options at
# the same k.
# Usage: bash run_ranking.sh PYTHON OUTDIR [N_SMOOTH N_ROUGH XPACK TAG]
set -euo pipefail
PY=${1:-.venv/bin/python}; OUT=${2:-data}; NS=${3:-50}; NR=${4:-50}; XP=${5:-14}; TAG=${6:-n100}
HERE=$(cd "$(dirname "$0")" && pwd)
S=120; SEEDS=0,1; EW=contact.wall_restitution=0.82; K=contact.stiffness=661.3
run() {  # name, then probe arguments
  local name=$1; shift
  [ -f "$OUT/${TAG}_$name.json" ] && return 0
  nice -n 5 "$PY" "$HERE/escape_probe.py" --name "${TAG}_$name" --seconds $S --seeds $SEEDS \
    --n-smooth "$NS" --n-rough "$NR" --xpack "$XP" --out "$OUT" --set "$EW" "$@" || echo "FAILED: $name"
}
run base_e     --set $K --rep "base:contact.restitution=0.9" --rep "e0.949:contact.restitution=0.9487"
run foot       --set $K --set hill.foot=0.15 --rep "foot0.15:"
run fill       --set $K --fill random --rep "fill_random:"
run periodic   --set $K --set box.transverse=periodic --rep "periodic:"
run rollslide  --set $K --set substrate.rolling_friction_while_sliding=true --rep "roll_while_sliding:"
run wallfric   --set $K --set contact.wall_friction=0.11 --rep "nuw0:contact.wall_friction=0.0" --rep "nuw0.3:contact.wall_friction=0.3"
run nu         --set $K --set contact.sphere_friction=0.0 --rep "nu0:" --rep "nu0.3:contact.sphere_friction=0.3"
run foot30     --set $K --set hill.foot=0.30 --rep "foot0.30:"
run base_k1e4  --rep "base_k1e4:"
run speed_lo   --set $K --speed-rms 0.05 --rep "v0.05:"
run speed_hi   --set $K --speed-rms 1.0 --rep "v1.0:"
