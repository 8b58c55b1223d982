"""Step throughput of the engine on the C1 system (2000 spheres at 80 % area, default dt).

Prints particle-steps per second and simulated seconds per wall second for R = 1, 4, 16 replicas
on ti.cpu (and ti.cuda where a GPU exists), and writes them as JSON. Configurations are run
interleaved, several rounds each, and medians are reported: these machines are noisy, so only
ratios measured side by side in one run mean much.

    python benchmarks/step_throughput.py [--replicas 1 4 16] [--modes serial replicas] [--rounds 3]
                                         [--periods 0.5] [--out FILE.json]

Each measurement covers half a drive period (every phase once), see steps_per_measurement.

Reference (issue 2): LAMMPS GRANULAR runs an equivalent tray at ~9e6 particle-steps/s on one
core of the 2-core CI machine; targets: 2.7e7 for R = 1, 5.4e7 for R = 4.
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

import numpy as np

import taichi_seg as ts
from taichi_seg import runtime

LAMMPS_ONE_CORE = 9.0e6  # particle-steps/s, shared/reference/lammps/README.md


def c1_state(sim: "ts.Simulation", seed: int) -> None:
    """Default lattice (2000 spheres fill the box at 80 % area) with random in-plane velocities."""
    rng = np.random.default_rng(seed)
    sim.set_state(velocity=rng.normal(0.0, 0.05, (sim.n_replicas, sim.n_slots, 2)))


def build(arch: str, replicas: int, mode: str, n: int = 2000) -> "ts.Simulation":
    params = ts.load_params("c1")
    species = np.tile((np.arange(n) % 2)[None, :], (replicas, 1))
    sim = ts.Simulation(params, species, arch=arch, mode=mode)
    c1_state(sim, seed=replicas)
    sim.run(0.02)  # compile, and let the pack develop contacts and sliding
    return sim


def measure(sim: "ts.Simulation", n_steps: int) -> float:
    """Particle-steps per second over ``n_steps`` steps."""
    start = time.perf_counter()
    sim.step(n_steps)
    elapsed = time.perf_counter() - start
    return sim.n_replicas * sim.n_slots * n_steps / elapsed


def steps_per_measurement(sim: "ts.Simulation", periods: float) -> int:
    """Steps in ``periods`` drive periods.

    The cost of a step depends on the drive phase (the pack piles against a wall and slides, then
    spreads and rolls; measured here: 1.5e7 to 2.8e7 particle-steps/s for R = 1 within one period),
    so a measurement must cover whole phases. By the mirror symmetry x -> L - x a half period
    already samples every phase once; that is the default.
    """
    period = 1.0 / sim.params.drive.frequency
    return max(1, int(round(periods * period / sim.dt)))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--replicas", type=int, nargs="+", default=[1, 4, 16])
    ap.add_argument("--modes", nargs="+", default=["serial"], help="CPU modes (serial, replicas, particles)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--periods", type=float, default=0.5,
                    help="drive periods per measurement (0.5: every phase once, by mirror symmetry)")
    ap.add_argument("--out", type=Path, default=Path("benchmarks/results/step_throughput.json"))
    ap.add_argument("--no-cuda", action="store_true")
    args = ap.parse_args(argv)

    arches = ["cpu"]
    if not args.no_cuda and runtime.cuda_available():
        arches.append("cuda")
    results = []
    for arch in arches:
        modes = args.modes if arch == "cpu" else ["particles"]
        sims = {(m, r): build(arch, r, m) for m in modes for r in args.replicas}
        dt = next(iter(sims.values())).dt
        rates = {key: [] for key in sims}
        for _ in range(args.rounds):  # interleaved rounds
            for key, sim in sims.items():
                rates[key].append(measure(sim, steps_per_measurement(sim, args.periods)))
        for (mode, r), values in rates.items():
            med = statistics.median(values)
            row = {
                "arch": arch, "mode": mode, "replicas": r, "spheres": 2000, "dt_s": dt,
                "particle_steps_per_s": med, "particle_steps_per_s_all": values,
                "sim_seconds_per_wall_second": med / (r * 2000) * dt,
                "vs_lammps_one_core": med / LAMMPS_ONE_CORE,
            }
            results.append(row)
            print(f"{arch:4s} {mode:9s} R={r:3d}: {med:.3g} particle-steps/s "
                  f"(min {min(values):.3g}, max {max(values):.3g}); "
                  f"{row['sim_seconds_per_wall_second']:.3g} sim-s per wall-s (all replicas); "
                  f"{row['vs_lammps_one_core']:.2f}x LAMMPS/core")
        if arch == "cuda":
            runtime.ensure("cpu")
    meta = {
        "benchmark": "step_throughput", "when": datetime.now(timezone.utc).isoformat(),
        "machine": platform.platform(), "processor": platform.processor(), "python": sys.version.split()[0],
        "taichi": runtime.taichi_version(), "rounds": args.rounds, "drive_periods_per_measurement": args.periods,
        "results": results,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(meta, indent=2))
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
