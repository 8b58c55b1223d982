"""Sweep batching: 16 points x 4 seeds of C2 as 64 replicas of one Simulation vs 64 separate runs.

Both sides run :func:`taichi_seg.sweep.batch.run_batch` in this process on one core (the serial
engine mode), from the same starts (common seeds), for a short simulated time: a frictionless
equilibration of ``--equilibration`` s and ``--seconds`` s of driving. Points: Gamma in
{0.120, 0.127, 0.133, 0.140} x mu_r(rough) in {3.0, 3.8, 4.6, 5.4} e-3. Reported:

- total wall time of each side (set-up, kernel compilation, equilibration, driven run), and
- the compiled, steady part of the driven run (from its first sample to its end), where batching
  saves only kernel launches and per-launch overheads: sphere-steps per second of each side,

and their ratios separate / batched. The separate side compiles its kernels once per run (Taichi
bakes each Simulation's sizes into its kernels; the offline cache helps after the first). The
machine is shared and noisy: the rounds are interleaved, medians reported.

    python benchmarks/sweep_batching.py [--seconds 0.5] [--rounds 1] [--out benchmarks/results/sweep_batching.json]
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import sys
import time
from datetime import datetime, timezone
from pathlib import Path


from taichi_seg.params import GRAVITY, load_params
from taichi_seg.sweep.batch import run_batch, task

GAMMAS = (0.120, 0.1267, 0.1333, 0.140)
MU_R = (3.0e-3, 3.8e-3, 4.6e-3, 5.4e-3)


def replicas(seeds: int) -> list[dict]:
    omega = load_params("c2").drive.omega
    out = []
    for g in GAMMAS:
        for m in MU_R:
            ov = {"drive.amplitude": g * GRAVITY / omega**2, "species.rough.mu_r": m}
            out += [{"point": f"{g}-{m}", "overrides": ov, "seed": s} for s in range(seeds)]
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seconds", type=float, default=0.5, help="driven simulated time [s]")
    ap.add_argument("--equilibration", type=float, default=0.1, help="equilibration [s]")
    ap.add_argument("--seeds", type=int, default=4)
    ap.add_argument("--rounds", type=int, default=1)
    ap.add_argument("--out", default="benchmarks/results/sweep_batching.json")
    args = ap.parse_args(argv)
    reps = replicas(args.seeds)
    kw = dict(seconds=args.seconds, sample_every=args.seconds / 5, equilibration=args.equilibration,
              overrides={"numerics.dt": float(load_params("c2").dt)})
    res = {"batched": [], "separate": [], "batched_steady": [], "separate_steady": []}
    steady_steps = {"batched": 0, "separate": 0}
    counts_equal = True
    for rnd in range(args.rounds):
        t0 = time.perf_counter()
        b = run_batch(task("c2", reps, **kw))
        res["batched"].append(time.perf_counter() - t0)
        res["batched_steady"].append(b["steady_wall_seconds"])
        steady_steps["batched"] = b["steady_steps"] * len(reps)
        t0 = time.perf_counter()
        run_sum, steps_sum = 0.0, 0
        for r, rep in enumerate(reps):
            one = run_batch(task("c2", [rep], **kw))
            run_sum += one["steady_wall_seconds"]
            steps_sum += one["steady_steps"]
            counts_equal &= one["replicas"][0]["n_left"] == b["replicas"][r]["n_left"]
        res["separate"].append(time.perf_counter() - t0)
        res["separate_steady"].append(run_sum)
        steady_steps["separate"] = steps_sum
        print(f"round {rnd + 1}: batched {res['batched'][-1]:.1f} s (steady {res['batched_steady'][-1]:.1f} s), "
              f"separate {res['separate'][-1]:.1f} s (steady {res['separate_steady'][-1]:.1f} s)", file=sys.stderr)
    med = {k: statistics.median(v) for k, v in res.items()}
    steps = int(round(args.seconds / kw["overrides"]["numerics.dt"]))
    n = 100
    out = {
        "benchmark": "sweep_batching", "date": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "host": platform.node(), "machine": platform.processor() or platform.machine(),
        "replicas": len(reps), "points": len(GAMMAS) * len(MU_R), "seeds": args.seeds, "spheres": n,
        "seconds": args.seconds, "equilibration": args.equilibration, "steps": steps, "rounds": args.rounds,
        "wall_seconds": res, "median": med,
        "steady_replica_steps": steady_steps,
        "ratio_total": med["separate"] / med["batched"],
        "batched_sphere_steps_per_s": n * steady_steps["batched"] / med["batched_steady"],
        "separate_sphere_steps_per_s": n * steady_steps["separate"] / med["separate_steady"],
        "replica_equals_separate_run": bool(counts_equal),
    }
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(out, indent=1) + "\n")
    out["ratio_steady"] = out["batched_sphere_steps_per_s"] / out["separate_sphere_steps_per_s"]
    print(f"separate / batched wall: total {out['ratio_total']:.2f}x; compiled stepping {out['ratio_steady']:.2f}x "
          f"({out['batched_sphere_steps_per_s']:.3g} vs {out['separate_sphere_steps_per_s']:.3g} sphere-steps/s); "
          f"counts equal: {counts_equal}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
