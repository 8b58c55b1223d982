"""Where the serial step's time goes, per sphere-step (issue 13 item 4).

Two measurements on the same started system (the scenario's start, driven, mode "serial"), in
interleaved rounds, medians reported in JSON:

1. **Stages removed one at a time**: subclasses of Simulation whose ``@ti.func`` for one stage does
   nothing (Taichi compiles the subclass's override), timed against the full step on the same
   state: the escape anatomy (``_track``), the energy books (``_add_books``), the guards' error
   flags (``Guards.flag``, swapped in through ``Simulation.guards_class``, so the neighbour build's
   overflow flags too; LLVM then drops the comparisons that only feed them). Removing these changes
   no trajectory, so the difference is that stage's cost.
2. **Stages run alone** on a frozen state: the pair loop (search of the Verlet list + contact law,
   ``_scatter``/``_gather``) repeated n times, and the neighbour rebuild (``Neighbours.build_serial``) with
   how often the full step rebuilds (counted by a subclass). The sphere update (walls, slope,
   drive, rolling friction, kick, projection, drift) is the rest: full - pairs - rebuilds x rate.

    python benchmarks/stage_profile.py --out benchmarks/results/stage_profile.json [--systems c1:1,c2:4]
"""


import argparse
import json
import statistics
import sys
import time
from datetime import datetime, timezone
from pathlib import Path


ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))


def variants():
    """The Simulation subclasses, built after Taichi is initialised."""
    import taichi as ti

    from taichi_seg.simulation import Simulation

    @ti.data_oriented
    class NoAnatomy(Simulation):
        @ti.func
        def _track(self, r, i, sp, x):
            pass

    @ti.data_oriented
    class NoBooks(Simulation):
        @ti.func
        def _add_books(self, r, pair_books, sphere_books):
            pass

    from taichi_seg.physics.guards import Guards

    @ti.data_oriented
    class SilentGuards(Guards):
        @ti.func
        def flag(self, r, code, i, value):
            pass

    @ti.data_oriented
    class NoGuards(Simulation):
        guards_class = SilentGuards  # every flag: the step's and the neighbour build's overflows

    @ti.data_oriented
    class Probe(Simulation):
        """The full step, plus kernels that run one stage alone and a rebuild counter."""

        def __init__(self, *a, **k):
            super().__init__(*a, **k)
            self.n_builds = ti.field(ti.i64, shape=self.R)

        @ti.kernel
        def count_builds(self, n: ti.i32, step0: ti.i64):
            """n full steps of replica 0, counting the rebuilds (same arithmetic as _advance_serial)."""
            ti.loop_config(serialize=True)
            for r in range(self.R):
                for s in range(n):
                    if self.nl.need_rebuild[r] == 1:
                        self.n_builds[r] += 1
                    step = step0 + s
                    self._replica_step(r, ti.cast(step, ti.f64) * self.dt, step)

        @ti.kernel
        def pairs_only(self, n: ti.i32):
            ti.loop_config(serialize=True)
            for r in range(self.R):
                for s in range(n):
                    for i in range(self.N):
                        if ti.static(self.half_list):
                            self._scatter(r, i)
                        else:
                            self._gather(r, i)

        @ti.kernel
        def build_only(self, n: ti.i32):
            ti.loop_config(serialize=True)
            for r in range(self.R):
                for s in range(n):
                    self.nl.build_serial(r)

        @ti.kernel
        def clear_forces(self):
            for r, i in self.f:
                self.f[r, i] = ti.Vector([0.0, 0.0])
                self.tz[r, i] = 0.0

    return {"full": Simulation, "no_anatomy": NoAnatomy, "no_books": NoBooks, "no_guards": NoGuards}, Probe


def build(cls, system: str, profile: str):
    from step_throughput import build as _build  # the benchmark's start (scenario lattice, driven)

    return _build(system, profile, "cpu", mode="serial", sim_class=cls)


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--systems", default="c1:1,c2:4")
    ap.add_argument("--profile", default="reference", choices=("reference", "fast"))
    ap.add_argument("--rounds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=2000, help="steps per timing")
    ap.add_argument("--out", default=str(ROOT / "benchmarks" / "results" / "stage_profile.json"))
    args = ap.parse_args(argv)

    from taichi_seg import runtime

    runtime.ensure("cpu", "f64", threads=1)
    classes, Probe = variants()  # noqa: N806 (a class)
    result = {"date": datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%SZ"), "profile": args.profile,
              "steps": args.steps, "rounds": args.rounds, "threads": 1, "mode": "serial", "systems": {}}
    for system in args.systems.split(","):
        sims = {name: build(cls, system, args.profile) for name, cls in classes.items()}
        probe = build(Probe, system, args.profile)
        R, N = probe.R, probe.N
        n = args.steps
        probe.pairs_only(1)  # compile the probe's kernels outside the timings
        probe.clear_forces()
        probe.build_only(1)
        probe.count_builds(1, probe.step_count)
        probe.step_count += 1
        for sim in sims.values():
            sim.step(n)
        times = {name: [] for name in sims}
        times.update(pairs=[], build=[])
        for _ in range(args.rounds):
            for name, sim in sims.items():
                times[name].append(timed(lambda: (sim.step(n), sim.snapshot())))
            times["pairs"].append(timed(lambda: (probe.pairs_only(n), probe.snapshot())))
            probe.clear_forces()
            times["build"].append(timed(lambda: (probe.build_only(max(n // 20, 1)), probe.snapshot())) * 20)
        # rebuild rate of the full step over the same kind of stretch
        probe.n_builds.fill(0)
        probe.count_builds(n * args.rounds, probe.step_count)
        probe.step_count += n * args.rounds
        rate = float(probe.n_builds.to_numpy().mean()) / (n * args.rounds)
        per = {k: statistics.median(v) / (n * R * N) * 1e9 for k, v in times.items()}  # ns per sphere-step
        full = per["full"]
        stages = {
            "pair loop (Verlet-list search + contact law)": per["pairs"],
            "neighbour rebuild (x its rate)": per["build"] * rate,
            "escape anatomy": full - per["no_anatomy"],
            "energy books": full - per["no_books"],
            "guards (error flags)": full - per["no_guards"],
        }
        stages["sphere update (walls, slope, drive, rolling friction, kick, projection, drift)"] = (
            full - per["pairs"] - per["build"] * rate - stages["escape anatomy"] - stages["energy books"]
            - stages["guards (error flags)"])
        result["systems"][system] = {
            "replicas": R, "spheres": N, "ns_per_sphere_step": per, "rebuilds_per_step": rate,
            "stages_ns_per_sphere_step": stages,
            "stages_fraction": {k: v / full for k, v in stages.items()},
            "raw_seconds": times}
        print(f"{system}: full {full:.1f} ns/sphere-step; " + "; ".join(
            f"{k.split(' (')[0]} {v:.1f} ({v / full:.0%})" for k, v in stages.items()), flush=True)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
