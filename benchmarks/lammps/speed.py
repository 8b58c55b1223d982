"""Speed against LAMMPS: the 2000-sphere C1 tray, same N and dt, particle-steps per second.

    python benchmarks/lammps/speed.py                 # 3 rounds x 3000 steps
    python benchmarks/lammps/speed.py --steps 2000 --rounds 5

Each round runs, in this order, LAMMPS on 1 MPI rank, our CPU engine with 1 thread, LAMMPS on 2
ranks, ours with 2 threads, so that load from other users of the machine hits all four alike;
medians over the rounds are reported. Both codes start from the same lattice state (crosscheck.
c1_initial_state) with the C1 parameters (force convention) and the deck of
taichi_seg.interop.lammps. Timed: LAMMPS's own "Loop time" of the run (no setup, no dump) and, for
ours, ``Simulation.step(steps)`` after a warm-up that compiles the kernels, each in a fresh
process (Taichi fixes its thread count at ti.init). Neighbour settings are each code's own best:
LAMMPS's skin is the reference deck's 0.5 mm (0.12 d; --lammps-skin), ours its default 0.3 d.
MPI ranks run with mpirun --bind-to none and mpi_yield_when_idle (taichi_seg.interop.lammps.
mpi_prefix): on a loaded 2-core machine busy-polling ranks are several times slower.
Writes benchmarks/results/lammps_speed.json.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _state():
    from taichi_seg.interop import crosscheck as C

    p = C.base_params()
    return (p, *C.c1_initial_state(p))


def run_lammps(steps: int, nprocs: int, skin: float) -> float:
    """Particle-steps per second of LAMMPS on ``nprocs`` ranks (its Loop time), neighbour skin [m]."""
    from taichi_seg.interop import lammps as L

    p, pos, species, vel, omg, _ = _state()
    mp = L.mapping(p)
    run = L.run_lammps(L.deck(p, steps, thermo_every=steps, mp=mp, skin=skin),
                       {"init.data": L.data_file_text(mp, pos, species, vel, omg)}, nprocs=nprocs)
    return len(pos) * steps / run.loop_seconds


def run_ours_worker(steps: int, threads: int) -> float:
    """Particle-steps per second of our CPU engine with ``threads`` threads (call in a fresh process)."""
    import numpy as np

    from taichi_seg.simulation import Simulation

    p, pos, species, vel, omg, rolling = _state()
    sim = Simulation(p, species[None], arch="cpu", threads=threads)
    sim.set_state(position=pos[None], velocity=vel[None], angular_velocity=omg[None], rolling=rolling[None])
    sim.step(200)  # compile and warm up
    sim.snapshot()
    t0 = time.perf_counter()
    sim.step(steps)
    sim.snapshot()  # synchronise
    seconds = time.perf_counter() - t0
    assert np.isfinite(sim.snapshot().kinetic).all()
    return len(pos) * steps / seconds


def run_ours(steps: int, threads: int) -> float:
    cmd = [sys.executable, __file__, "--worker", str(threads), "--steps", str(steps)]
    env = dict(os.environ, OMP_NUM_THREADS=str(threads))
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=900)
    if out.returncode != 0:
        raise RuntimeError(f"engine worker failed: {out.stderr.strip()[-500:]}")
    return float(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=3000)
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--lammps-skin", type=float, default=5e-4,
                    help="LAMMPS neighbour skin [m] (default 0.5 mm, the reference deck's, faster than our 0.3 d)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks/results/lammps_speed.json"))
    ap.add_argument("--worker", type=int, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.worker is not None:
        print(run_ours_worker(args.steps, args.worker))
        return 0
    runs = {"lammps_1rank": [], "ours_1thread": [], "lammps_2ranks": [], "ours_2threads": []}
    order = (("lammps_1rank", lambda: run_lammps(args.steps, 1, args.lammps_skin)),
             ("ours_1thread", lambda: run_ours(args.steps, 1)),
             ("lammps_2ranks", lambda: run_lammps(args.steps, 2, args.lammps_skin)),
             ("ours_2threads", lambda: run_ours(args.steps, 2)))
    for k in range(args.rounds):
        for name, fn in order:
            rate = fn()
            runs[name].append(rate)
            print(f"round {k + 1} {name:14s} {rate:.3e} particle-steps/s", file=sys.stderr)
    med = {name: statistics.median(v) for name, v in runs.items()}
    ratios = {
        "ours_1thread / lammps_1rank": med["ours_1thread"] / med["lammps_1rank"],
        "ours_2threads / lammps_2ranks": med["ours_2threads"] / med["lammps_2ranks"],
        "ours_2threads / lammps_1rank": med["ours_2threads"] / med["lammps_1rank"],
        "lammps_2ranks / lammps_1rank": med["lammps_2ranks"] / med["lammps_1rank"],
        "ours_2threads / ours_1thread": med["ours_2threads"] / med["ours_1thread"],
    }
    print(f"C1 tray, N = 2000, {args.steps} steps, {args.rounds} rounds (medians, particle-steps/s):")
    for name, v in med.items():
        print(f"  {name:15s} {v:.3e}   (runs: {', '.join(f'{x:.2e}' for x in runs[name])})")
    for name, v in ratios.items():
        print(f"  {name:30s} {v:.3f}")
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(json.dumps({"n": 2000, "steps": args.steps, "lammps_skin": args.lammps_skin, "rounds": args.rounds,
                               "runs": runs, "median": med,
                               "ratios": ratios, "cpu_count": os.cpu_count(), "machine": platform.machine(),
                               "processor": platform.processor(), "python": platform.python_version()}, indent=1))
    print(f"wrote {out}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
