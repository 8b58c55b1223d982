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

A task with a ``checkpoint`` path writes the engine's state and the counts so far there every
``checkpoint_every`` wall seconds (:class:`BatchCheckpoint`); a batch started again with a
checkpoint of the same task (:func:`identity`: every setting, replica and seed, and the
parameters they resolve to) goes on from it and ends bit for bit as if it had not stopped (a test
checks). A checkpoint of another task, a damaged one, or one this engine cannot load is not used:
the batch starts afresh. A checkpoint that cannot be written (a full disk) is said once, and the
batch runs on without.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import sys
import time as _time
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..run.writers import Writer

#: Wall seconds between a batch's checkpoints when its task names a path.
CHECKPOINT_EVERY = 300.0
#: Task keys that say where and how often to checkpoint, not what runs (outside :func:`identity`).
_NOT_IDENTITY = ("checkpoint", "checkpoint_every", "keep_state")


def task(scenario: str, replicas: list[dict], *, seconds: float, sample_every: float, equilibration: float,
         overrides: Mapping[str, Any] | None = None, n_smooth: int | None = None, n_rough: int | None = None,
         arch: str = "cpu", threads: int | None = 1, mode: str = "auto", keep_state: bool = False,
         checkpoint: str | Path | None = None, checkpoint_every: float = CHECKPOINT_EVERY) -> dict:
    """The argument of :func:`run_batch`.

    Args:
        scenario: scenario name or path (``"c2"``).
        replicas: ``[{"point": id, "overrides": {dotted: value}, "seed": int}, ...]``; the first
            replica's parameters are the Simulation's base.
        seconds: driven time [s]; sample_every: sampling interval [s]; equilibration: [s].
        overrides: applied to every replica before its own (e.g. the pinned ``numerics.dt``).
        n_smooth, n_rough: sphere counts (default: the scenario's).
        keep_state: also return the final positions and velocities (for tests).
        checkpoint: a file the batch checkpoints to and goes on from (None: no checkpoints);
            checkpoint_every: wall seconds between its checkpoints.
    """
    return {"scenario": str(scenario), "replicas": [dict(r) for r in replicas], "seconds": float(seconds),
            "sample_every": float(sample_every), "equilibration": float(equilibration),
            "overrides": dict(overrides or {}), "n_smooth": n_smooth, "n_rough": n_rough, "arch": arch,
            "threads": threads, "mode": mode, "keep_state": bool(keep_state),
            "checkpoint": None if checkpoint is None else str(checkpoint), "checkpoint_every": float(checkpoint_every)}


def identity(t: Mapping) -> str:
    """A hash of what task ``t`` runs: every key but where and how often it checkpoints, and each
    replica's parameters as resolved now (so an edited scenario file, or a default changed since,
    gives another identity). A checkpoint is used only by a task with the same identity."""
    what = {k: v for k, v in t.items() if k not in _NOT_IDENTITY}
    base = _plan(dict(t)).params()
    what["resolved"] = [base.with_overrides(r["overrides"]).to_dict() for r in t["replicas"]]
    return hashlib.sha256(json.dumps(what, sort_keys=True, default=repr).encode()).hexdigest()


class BatchCheckpoint(Writer):
    """The checkpoint of one batch at ``path``: the engine's state, the counts written so far
    (``counts``, a :class:`~taichi_seg.run.writers.CountsWriter`) and the task's identity, written
    atomically every ``every`` wall seconds (never at the end: the result is the record then).
    Each checkpoint also prints the batch's progress to stderr (simulated time of ``seconds``, wall
    so far, an estimate of the wall to go)."""

    trigger = "events"

    def __init__(self, path: str | Path, task: Mapping, every: float, seconds: float | None = None):
        self.path, self.every, self.seconds = Path(path), float(every), seconds
        self.identity = identity(task)
        self.task = {k: v for k, v in task.items() if k not in _NOT_IDENTITY}
        self.counts = None
        self.wall_before = 0.0  #: wall seconds of the batch's earlier sessions
        self.since = self.last = _time.perf_counter()
        self.sim_since = self.run_since = None  #: simulated time and wall clock when this session's run began

    def load(self):
        """``(state, counts arrays, meta)`` of this task's checkpoint, or None (no file, another
        task's, or unreadable)."""
        if not self.path.is_file():
            return None
        try:
            with np.load(self.path, allow_pickle=False) as z:
                meta = json.loads(str(z["meta"]))
                if meta.get("identity") != self.identity:
                    return None
                state = {k[6:]: z[k] for k in z.files if k.startswith("state.")}
                counts = {k[7:]: z[k] for k in z.files if k.startswith("counts.")}
        except Exception:  # noqa: BLE001 - zip, zlib, npy and JSON errors alike: damaged, start afresh
            return None
        self.wall_before = float(meta.get("wall_seconds", 0.0))
        return state, counts, meta

    def start(self, event) -> None:
        self.sim_since, self.run_since = float(event.sim.time), _time.perf_counter()

    def write(self, event) -> None:
        if self.every > 0 and not event.final and _time.perf_counter() - self.last >= self.every:
            self.save(event.sim)

    def save(self, sim) -> None:
        """Write the checkpoint; if it cannot be written (a full disk), say so once and let the
        batch run on without checkpoints rather than lose it."""
        from ..errors import TaichiSegError

        try:
            self._save(sim)
        except (TaichiSegError, OSError) as exc:
            print(f"sweep: {exc}; this batch runs on without checkpoints", file=sys.stderr, flush=True)
            self.every = 0.0
            return
        self.last = _time.perf_counter()
        self._progress(sim)

    def _save(self, sim) -> None:
        from .. import signals
        from ..runfolder import atomic_savez, git_revision

        with signals.deferred():  # a signal now is acted on once the checkpoint is on disk
            arrays = {f"state.{k}": np.asarray(v) for k, v in sim.get_state().items()}
            arrays.update({"counts.times": np.asarray(self.counts.times, float),
                           "counts.counts": np.asarray(self.counts.counts),
                           "counts.n0": np.asarray(self.counts.n0, np.int64)})
            arrays["meta"] = np.asarray(json.dumps({
                "identity": self.identity, "task": self.task, "step": int(sim.step_count), "time": float(sim.time),
                "wall_seconds": self.wall_seconds(), "git_revision": git_revision()}, default=repr))
            self.path.parent.mkdir(parents=True, exist_ok=True)
            atomic_savez(self.path, arrays)

    def _progress(self, sim) -> None:
        t, wall = float(sim.time), self.wall_seconds()
        line = f"sweep: batch of {sim.n_replicas} replicas at {t:.1f}"
        if self.seconds:
            line += f" of {self.seconds:.1f}"
        line += f" simulated s, {wall:.0f} s wall"
        if self.seconds and self.sim_since is not None and t > self.sim_since:
            line += f", ~{(self.seconds - t) * (self.last - self.run_since) / (t - self.sim_since):.0f} s to go"
        print(f"{line} (checkpoint {self.path.name})", file=sys.stderr, flush=True)

    def wall_seconds(self) -> float:
        """Wall seconds of the batch so far, its earlier sessions included."""
        return self.wall_before + _time.perf_counter() - self.since


def task_replicas(meta: Mapping) -> list[dict]:
    """The replicas of the task a checkpoint's ``meta`` (:meth:`BatchCheckpoint.load`) is of."""
    task = meta.get("task")
    replicas = task.get("replicas") if isinstance(task, dict) else None
    return [dict(r) for r in replicas if isinstance(r, dict)] if isinstance(replicas, list) else []


def read_checkpoint_meta(path: str | Path) -> dict | None:
    """The meta of the batch checkpoint at ``path`` (``identity``, ``task``, ``step``, ``time``,
    ``wall_seconds``), or None when it cannot be read."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
        return meta if isinstance(meta, dict) and "identity" in meta and "task" in meta else None
    except Exception:  # noqa: BLE001 - damaged: not a checkpoint to go on from
        return None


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
        counts recorded so far. ``"resumed_from"``: ``{"step", "time"}`` of the checkpoint it went
        on from, or None; ``wall_seconds`` then counts the earlier sessions too.
    """
    import socket

    from ..errors import SimulationError
    from ..run.driver import Driver
    from ..run.schedule import Schedule
    from ..run.writers import CountsWriter
    from ..scenarios.protocol import new_simulation, prepare

    start_wall = _time.perf_counter()
    plan = _plan(t)
    base = plan.params()
    rps = [base.with_overrides(r["overrides"]) for r in t["replicas"]]
    base = rps[0]
    counts = CountsWriter(base.crest_x)  # at t = 0 and every sample_every (Simulation.run's steps)
    ckpt = BatchCheckpoint(t["checkpoint"], t, t.get("checkpoint_every", CHECKPOINT_EVERY), plan.seconds) \
        if t.get("checkpoint") else None
    found = ckpt.load() if ckpt else None
    sim = None
    if found is not None:  # go on from the checkpoint: the engine's state and the counts up to it
        state, saved, meta = found
        try:
            sim = new_simulation(base, np.asarray(state["species"]), arch=t["arch"], seed=plan.seeds[0],
                                 threads=t["threads"], mode=t["mode"], replica_params=rps)
            sim.load_state(state)
            counts.times = [float(x) for x in saved["times"]]
            counts.counts = list(np.asarray(saved["counts"]))
            counts.n0 = [[int(n) for n in row] for row in saved["n0"]]
        except Exception as exc:  # noqa: BLE001 - readable but not this engine's (missing keys, shapes)
            print(f"sweep: the batch checkpoint {ckpt.path.name} cannot be used ({exc}); the batch starts afresh",
                  file=sys.stderr, flush=True)
            sim, found, ckpt.wall_before = None, None, 0.0
            counts = CountsWriter(base.crest_x)
    if sim is None:
        sim = prepare(plan, base, arch=t["arch"], threads=t["threads"], mode=t["mode"],
                      replica_params=rps).simulation
    writers = [counts]
    if ckpt is not None:
        ckpt.counts = counts
        writers.append(ckpt)
    error = None
    run_start = _time.perf_counter()
    try:
        Driver(sim, Schedule.periodic(plan.seconds, plan.sample_every, sim.dt), writers).run()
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
        "wall_seconds": _time.perf_counter() - start_wall + (ckpt.wall_before if ckpt else 0.0),
        "run_wall_seconds": _time.perf_counter() - run_start,
        "steady_wall_seconds": _time.perf_counter() - steady["wall"] if steady else 0.0,
        "steady_steps": sim.step_count - steady["step"] if steady else 0,
        "dt": float(sim.dt), "error": error, "host": socket.gethostname(),
        "resumed_from": None if found is None else {"step": int(found[2]["step"]), "time": float(found[2]["time"])},
    }
    if t["keep_state"]:
        snap = sim.snapshot()
        out["position"] = snap.position.tolist()
        out["velocity"] = snap.velocity.tolist()
    return out


__all__ = ["CHECKPOINT_EVERY", "BatchCheckpoint", "identity", "read_checkpoint_meta", "run_batch", "task",
           "task_replicas"]
