#!/usr/bin/env bash
# Light-only N0 = 100 and 75 through the CLI (checkpointed: `taichi-seg resume FOLDER` continues a
# run cut off by the end of a session), 4 seeds, 300 s, reference numerics, both wall restitutions.
# Usage: bash run_light_cli.sh TAICHI_SEG OUTDIR
set -uo pipefail
TS=$1; OUT=$2
for spec in 100:0.82 100:0.9 75:0.82 75:0.9; do
  n=${spec%%:*}; ew=${spec##*:}; f="$OUT/runs/c2-light-n$n-ew$ew"
  if [ -d "$f" ]; then
    grep -q '"status": "completed"' "$f/manifest.json" || nice -n 2 "$TS" resume "$f" --quiet
  else
    nice -n 2 "$TS" run c2-light --groups "$n" --replicas 4 --seconds 300 --seed 0 --threads 1 \
      --set contact.wall_restitution="$ew" --out "$f" --quiet
  fi
done
