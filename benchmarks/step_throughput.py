"""Simulated seconds per wall second: C1 and C2 under the reference and fast numerics profiles.

The headline is what a user waits for: simulated seconds per wall second (sim-s/wall-s) of the
whole system (all replicas advance together), for

- C1, the 2000-sphere flat plate at 80 % area, R = 1 and R = 4 replicas;
- C2, 100 spheres (50 + 50) per replica on the hill, 4 and 32 replicas;

each under the numerics profiles "reference" (k = 1e4 m g/d, dt = t_c/50) and "fast"
(k = 1e4 m g/d, dt = t_c/20; MODEL.md §7.1), side by side, and LAMMPS on C1 (R = 1) at the
reference dt when ``lmp`` or ``lmp_serial`` is on PATH (or TAICHI_SEG_LMP names it; skipped with a
note otherwise). From the medians it extrapolates the wall time of the paper's full C1 (960 s,
2000 spheres, one replica) and of a 600 s, 4-seed C2.

Every configuration is built first (kernels compiled, a short driven warm-up), then measured in
interleaved rounds, so that load from other users of the machine hits all alike; medians over the
rounds are reported. A measurement covers ``--periods`` drive periods of simulated time (the cost
of a step depends on the drive phase; rounds continue where the previous one stopped, so the
rounds together sample more phases). Timings on shared machines are noisy: compare rows of one
run, not runs of different days.

    python benchmarks/step_throughput.py                # ~3-5 min on 2 cores: 3 rounds x 0.25 periods
    python benchmarks/step_throughput.py --quick        # ~1-2 min: 2 rounds x 0.1 periods
    python benchmarks/step_throughput.py --arch cuda --systems c1:1 c1:4 c1:16 c1:64 c2:256

Writes JSON (``--out``, default benchmarks/results/step_throughput.json) with every value and the
medians.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import statistics
import sys
import time
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from taichi_seg import runtime  # noqa: E402

FULL_C1_SECONDS = 960.0   # the paper's C1: 16 min
C2_SECONDS = 600.0        # a C2 run: 10 min, 4 seeds
DEFAULT_SYSTEMS = ("c1:1", "c1:4", "c2:4", "c2:32")


def build(system: str, profile: str, arch: str, mode: str = "auto", warmup: float = 0.02, sim_class=None):
    """A driven Simulation of ``system`` ("c1:R" or "c2:R") under ``profile``, compiled and warmed up.

    The start is the scenario's own (taichi_seg.scenarios: lattice, random velocities, species
    assigned as after equilibration), without the equilibration itself. ``sim_class``: a
    Simulation subclass to build instead (benchmarks/stage_profile.py).
    """
    from taichi_seg.scenarios import resolve
    from taichi_seg.scenarios.builders import assign_species, initial_state
    from taichi_seg.simulation import Simulation

    scenario, replicas = system.split(":")
    plan = resolve(scenario, replicas=int(replicas), overrides={"numerics.profile": profile})
    params = plan.params()
    start = initial_state(plan, params)
    R, N = start.species.shape
    species = assign_species(plan, start.position, start.species >= 0)
    sim = (sim_class or Simulation)(params, species, arch=arch, mode=mode, seed=0)
    sim.set_state(position=start.position, velocity=start.velocity, angular_velocity=np.zeros((R, N, 3)),
                  rolling=np.zeros((R, N), dtype=bool))
    sim.run(warmup)  # compiles; the pack starts to move
    sim.snapshot()
    return sim


def measure(sim, n_steps: int) -> float:
    """Wall seconds of ``n_steps`` steps (synchronised by a snapshot)."""
    t0 = time.perf_counter()
    sim.step(n_steps)
    sim.snapshot()
    return time.perf_counter() - t0


def lammps_binary() -> str | None:
    for name in (os.environ.get("TAICHI_SEG_LMP"), "lmp", "lmp_serial"):
        if name and (shutil.which(name) or Path(name).is_file()):
            return shutil.which(name) or name
    return None


def lammps_seconds(steps: int, skin: float = 5e-4) -> float:
    """LAMMPS's Loop time [s] for ``steps`` steps of the C1 tray (2000 spheres, reference dt, 1 rank)."""
    sys.path.insert(0, str(ROOT / "benchmarks" / "lammps"))
    import speed  # benchmarks/lammps/speed.py

    rate = speed.run_lammps(steps, 1, skin)     # particle-steps per second
    return 2000 * steps / rate


def cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def load_average():
    try:
        return list(os.getloadavg())
    except (OSError, AttributeError):
        return None


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--systems", nargs="+", default=list(DEFAULT_SYSTEMS),
                    help="c1:R (2000 spheres x R) and c2:R (100 spheres x R) (default: %(default)s)")
    ap.add_argument("--profiles", nargs="+", default=["reference", "fast"], choices=("reference", "fast"))
    ap.add_argument("--arch", default="cpu", choices=("cpu", "cuda", "auto"))
    ap.add_argument("--mode", default="auto", help="engine mode (auto, serial, replicas, particles)")
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--periods", type=float, default=0.25, help="drive periods of simulated time per measurement")
    ap.add_argument("--quick", action="store_true", help="2 rounds of 0.1 periods (noisier, ~1-2 min)")
    ap.add_argument("--no-lammps", action="store_true", help="skip LAMMPS even where it is installed")
    ap.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/step_throughput.json")
    args = ap.parse_args(argv)
    if args.quick:
        args.rounds, args.periods = 2, 0.1
    arch = runtime.resolve_arch(args.arch)

    t_start = time.perf_counter()
    load_before = load_average()
    sims = {}
    for system in args.systems:
        for profile in args.profiles:
            t0 = time.perf_counter()
            sims[(system, profile)] = build(system, profile, arch, args.mode)
            print(f"built {system:6s} {profile:9s} in {time.perf_counter() - t0:.1f} s "
                  f"(mode {sims[(system, profile)].mode})", file=sys.stderr, flush=True)
    lmp = None if args.no_lammps else lammps_binary()
    lammps_note = ("LAMMPS skipped (--no-lammps)" if args.no_lammps else
                   "LAMMPS not installed here (no lmp / lmp_serial on PATH, TAICHI_SEG_LMP unset): its row is "
                   "skipped; see benchmarks/lammps/README.md" if lmp is None else f"LAMMPS: {lmp}, 1 MPI rank")
    if lmp is not None:
        os.environ["TAICHI_SEG_LMP"] = lmp
    walls = {key: [] for key in sims}
    sim_seconds = {}
    lammps_walls, lammps_steps = [], None
    for k in range(args.rounds):
        for key, sim in sims.items():
            period = 1.0 / sim.params.drive.frequency
            n = max(1, int(round(args.periods * period / sim.dt)))
            sim_seconds[key] = n * sim.dt
            walls[key].append(measure(sim, n))
            print(f"round {k + 1} {key[0]:6s} {key[1]:9s} {sim_seconds[key] / walls[key][-1]:.3g} sim-s/wall-s",
                  file=sys.stderr, flush=True)
            if lmp is not None and key == ("c1:1", "reference"):
                lammps_steps = n
                try:
                    lammps_walls.append(lammps_seconds(n))
                    print(f"round {k + 1} lammps c1:1 reference {n * sim.dt / lammps_walls[-1]:.3g} sim-s/wall-s",
                          file=sys.stderr, flush=True)
                except Exception as exc:  # noqa: BLE001 - a broken LAMMPS must not lose our numbers
                    lammps_note = f"LAMMPS failed: {type(exc).__name__}: {exc}"[:300]
                    lmp = None

    rows = []
    for (system, profile), values in walls.items():
        sim = sims[(system, profile)]
        rates = [sim_seconds[(system, profile)] / w for w in values]
        med = statistics.median(rates)
        R, N = sim.n_replicas, sim.n_slots
        row = {"system": system, "scenario": system.split(":")[0], "replicas": R, "spheres_per_replica": N,
               "profile": profile, "provisional": sim.params.profile.provisional, "arch": arch, "mode": sim.mode,
               "stiffness_N_per_m": sim.params.stiffness, "dt_s": sim.dt, "steps_per_measurement":
               int(round(sim_seconds[(system, profile)] / sim.dt)),
               "sim_seconds_per_wall_second": med, "sim_seconds_per_wall_second_all": rates,
               "replica_seconds_per_wall_second": med * R,
               "particle_steps_per_s": med / sim.dt * R * N}
        if system.startswith("c1"):
            row["full_c1_wall_hours"] = FULL_C1_SECONDS / med / 3600.0 if R == 1 else None
        if system.startswith("c2"):
            # a 4-seed C2 is one Simulation of 4 replicas
            row["c2_600s_4seed_wall_minutes"] = C2_SECONDS / med / 60.0 if R == 4 else None
        rows.append(row)
    lammps_row = None
    if lammps_walls:
        dt = sims[("c1:1", "reference")].dt
        rates = [lammps_steps * dt / w for w in lammps_walls]
        med = statistics.median(rates)
        lammps_row = {"system": "c1:1", "code": "LAMMPS GRANULAR, 1 rank", "profile": "reference dt", "dt_s": dt,
                      "sim_seconds_per_wall_second": med, "sim_seconds_per_wall_second_all": rates,
                      "full_c1_wall_hours": FULL_C1_SECONDS / med / 3600.0}

    print(f"\nsimulated seconds per wall second, medians of {args.rounds} rounds x {args.periods:g} drive periods "
          f"({arch}; {cpu_model()}, {os.cpu_count()} CPUs; load average {load_before} -> {load_average()}):")
    print(f"{'system':22s} " + " ".join(f"{p:>14s}" for p in args.profiles) + "   extrapolated wall time")
    for system in args.systems:
        cells = {r["profile"]: r for r in rows if r["system"] == system}
        scen, R = system.split(":")
        label = f"C1 R={R} (2000/rep)" if scen == "c1" else f"C2 {R}x100"
        extra = []
        for p in args.profiles:
            r = cells[p]
            if r.get("full_c1_wall_hours"):
                extra.append(f"full C1 {p}: {r['full_c1_wall_hours']:.2f} h")
            if r.get("c2_600s_4seed_wall_minutes"):
                extra.append(f"600 s 4-seed C2 {p}: {r['c2_600s_4seed_wall_minutes']:.1f} min")
        print(f"{label:22s} " + " ".join(f"{cells[p]['sim_seconds_per_wall_second']:14.4g}" for p in args.profiles)
              + "   " + "; ".join(extra))
    if lammps_row:
        print(f"{'C1 R=1 LAMMPS (ref dt)':22s} {lammps_row['sim_seconds_per_wall_second']:14.4g}   "
              f"full C1: {lammps_row['full_c1_wall_hours']:.2f} h")
    print(lammps_note)
    meta = {
        "benchmark": "step_throughput", "headline": "simulated seconds per wall second (whole system)",
        "when": datetime.now(timezone.utc).isoformat(), "machine": platform.platform(),
        "processor": platform.processor(), "cpu_model": cpu_model(), "cpu_count": os.cpu_count(),
        "load_average_before": load_before, "load_average_after": load_average(),
        "python": sys.version.split()[0],
        "taichi": runtime.taichi_version(), "arch": arch, "rounds": args.rounds,
        "drive_periods_per_measurement": args.periods, "quick": args.quick,
        "wall_seconds": time.perf_counter() - t_start,
        "note": "profiles: MODEL.md §7.1 and docs/results/numerics-convergence; "
                "timings on shared machines are noisy",
        "results": rows, "lammps": lammps_row, "lammps_note": lammps_note,
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(meta, indent=2))
    print(f"wrote {args.out} ({meta['wall_seconds']:.0f} s)", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
