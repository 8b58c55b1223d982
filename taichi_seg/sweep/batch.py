"""One batch of a sweep: several parameter points x seeds as the replicas of one Simulation.

:func:`run_batch` is what an executor runs, in this process, in a worker process or on a dask
worker: its argument and result are plain dicts (picklable, JSON-able), and it initialises Taichi
itself (through :class:`taichi_seg.Simulation`). It starts with the one start protocol of MODEL.md
section 9, :func:`taichi_seg.scenarios.protocol.prepare` with per-replica parameters (lattice and
velocities with one seed per replica, so a seed gives the same start whatever point it is paired
with: common random numbers; frictionless, undriven equilibration, each replica with its own
frictionless parameters; random species, zero spins), then drives the batch with each replica's
parameters through the run driver (:class:`taichi_seg.run.driver.Driver`) with a
:class:`~taichi_seg.run.writers.CountsWriter`, sampling the counts left of the crest every
``sample_every`` seconds (:meth:`taichi_seg.run.schedule.Schedule.periodic`).

A replica with given parameters therefore evolves exactly as a batch holding only that replica,
and as ``taichi-seg run`` with its seed and overrides (tests check both), provided the time step
is the same: ``numerics.dt = "auto"`` follows the batch's first point, so the sweep pins
``numerics.dt`` to one number for every point.
"""

from __future__ import annotations

import dataclasses
import time as _time
from typing import Any, Mapping

import numpy as np


def task(scenario: str, replicas: list[dict], *, seconds: float, sample_every: float, equilibration: float,
         overrides: Mapping[str, Any] | None = None, n_smooth: int | None = None, n_rough: int | None = None,
         arch: str = "cpu", threads: int | None = 1, mode: str = "auto", keep_state: bool = False) -> dict:
    """The argument of :func:`run_batch`.

    Args:
        scenario: scenario name or path (``"c2"``).
        replicas: ``[{"point": id, "overrides": {dotted: value}, "seed": int}, ...]``; the first
            replica's parameters are the Simulation's base.
        seconds: driven time [s]; sample_every: sampling interval [s]; equilibration: [s].
        overrides: applied to every replica before its own (e.g. the pinned ``numerics.dt``).
        n_smooth, n_rough: sphere counts (default: the scenario's).
        keep_state: also return the final positions and velocities (for tests).
    """
    return {"scenario": str(scenario), "replicas": [dict(r) for r in replicas], "seconds": float(seconds),
            "sample_every": float(sample_every), "equilibration": float(equilibration),
            "overrides": dict(overrides or {}), "n_smooth": n_smooth, "n_rough": n_rough, "arch": arch,
            "threads": threads, "mode": mode, "keep_state": bool(keep_state)}


def _plan(t: dict):
    from ..scenarios import resolve

    reps = t["replicas"]
    plan = resolve(t["scenario"], seconds=t["seconds"], replicas=1, seed=0, overrides=t["overrides"],
                   n_smooth=t["n_smooth"], n_rough=t["n_rough"], sample_every=t["sample_every"],
                   equilibration=t["equilibration"], snapshot_times=[])
    group = plan.groups[0]
    return dataclasses.replace(plan, groups=(group,) * len(reps), group_labels=({},) * len(reps),
                               seeds=tuple(int(r["seed"]) for r in reps))


def run_batch(t: dict) -> dict:
    """Run one batch (a :func:`task` dict) and return its counts.

    Returns:
        ``{"time": [T] s, "replicas": [{"point", "seed", "n0": [n_smooth, n_rough],
        "n_left": [[T] smooth, [T] rough], "anatomy": {"reach_hist": [2][B], "exposure": [2]}}, ...],
        "anatomy": {bin_width, crest_x, edge_x0, edge_dx} (MODEL.md section 13), "wall_seconds" (all of it),
        "run_wall_seconds" (the driven run: its first launch compiles the kernels),
        "steady_wall_seconds" and "steady_steps" (from the first sample to the end, compiled), "dt",
        "error": None | str,
        "host"}``, plus ``"position"``/``"velocity"`` (R, N, 2) lists with ``keep_state``.
        An unstable replica (the engine's guard) ends the batch with ``error`` set and the
        counts recorded so far.
    """
    import socket

    from ..errors import SimulationError
    from ..run.driver import Driver
    from ..run.schedule import Schedule
    from ..run.writers import CountsWriter
    from ..scenarios.protocol import prepare

    start_wall = _time.perf_counter()
    plan = _plan(t)
    base = plan.params()
    rps = [base.with_overrides(r["overrides"]) for r in t["replicas"]]
    base = rps[0]
    sim = prepare(plan, base, arch=t["arch"], threads=t["threads"], mode=t["mode"], replica_params=rps).simulation
    counts = CountsWriter(base.crest_x)  # at t = 0 and every sample_every (Simulation.run's steps)
    error = None
    run_start = _time.perf_counter()
    try:
        Driver(sim, Schedule.periodic(plan.seconds, plan.sample_every, sim.dt), [counts]).run()
    except SimulationError as exc:
        error = str(exc)
    c = np.asarray(counts.counts, dtype=float)  # (T, R, 2)
    anatomy = sim.anatomy()  # escape anatomy, MODEL.md section 13
    n0, steady = counts.n0, counts.steady
    out = {
        "time": [float(x) for x in counts.times],
        "replicas": [{"point": rep["point"], "seed": int(rep["seed"]), "n0": n0[r],
                      "n_left": [c[:, r, 0].tolist(), c[:, r, 1].tolist()],
                      "anatomy": {"reach_hist": anatomy["reach_hist"][r].tolist(),
                                  "exposure": anatomy["exposure"][r].tolist()}}
                     for r, rep in enumerate(t["replicas"])],
        "anatomy": {k: float(anatomy[k]) for k in ("bin_width", "crest_x", "edge_x0", "edge_dx")},
        "wall_seconds": _time.perf_counter() - start_wall,
        "run_wall_seconds": _time.perf_counter() - run_start,
        "steady_wall_seconds": _time.perf_counter() - steady["wall"] if steady else 0.0,
        "steady_steps": sim.step_count - steady["step"] if steady else 0,
        "dt": float(sim.dt), "error": error, "host": socket.gethostname(),
    }
    if t["keep_state"]:
        snap = sim.snapshot()
        out["position"] = snap.position.tolist()
        out["velocity"] = snap.velocity.tolist()
    return out


__all__ = ["run_batch", "task"]
