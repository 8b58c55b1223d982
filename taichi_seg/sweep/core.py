"""Run a sweep into a sweep folder, resumably, and write its table, figures and report.

Sweep folder::

    sweep.json          the spec (scenario, axes, seeds, seconds, overrides, pinned dt), provenance,
                        status and the list of points of the current grid
    points/<id>.json    one finished point: its overrides, row of the table, wall time, status
    points/<id>.npz     its counts: time (T,), n_left (S, 2, T), n0 (S, 2), seeds (S,)
    batches/<hash>.npz  the checkpoint of a batch still running or stopped (removed once its points
                        are written)
    sweep.csv           one row per finished point of the grid (:mod:`.summary`)
    fig_heatmap.png     S over two swept keys;  fig_escape_panels.png  escape curves of a few points
    report.md           the table's answers: Gamma window with S > 0.5, smallest mu_r ratio

A point is written as soon as its batch returns, so a killed sweep keeps what it finished, and
running the same sweep again (same scenario, seconds, seeds, sampling, overrides) skips the
points already there; a grid that differs only in its points extends the folder. A batch
checkpoints every ``checkpoint_every`` wall seconds (:mod:`.batch`): run again, a stopped batch
goes on from its checkpoint with the same points and seeds, bit for bit, instead of from its start.
"""

from __future__ import annotations

import csv
import dataclasses
import io
import math
import sys
import time as _time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Mapping, Sequence

import numpy as np

from ..errors import ConfigError, TaichiSegError
from ..runfolder import jsonable
from . import batch as _batch
from .grid import GAMMA_KEY, batches, check_keys, check_value, expand, point_id, resolve_point
from .folder import SweepFolder, point_curves
from .summary import summarize_point


@dataclass(frozen=True)
class SweepSpec:
    """What a sweep runs. Times in seconds; overrides in SI units.

    Attributes:
        scenario: scenario name or path (``"c2"``).
        axes: the swept keys (:class:`Axis`); ``points`` (explicit override dicts) may be given
            instead or as well (the calibration does).
        seeds: seeds per point; seed k of every point is ``seed + k``.
        seconds, sample_every, equilibration: driven time, sampling interval, settling time.
        overrides: fixed overrides for every point (applied before the point's own).
        n_smooth, n_rough: sphere counts (None: the scenario's).
        max_replicas: most replicas in one Simulation (one batch).
        arch: "cpu" or "cuda"; mode: engine mode.
        checkpoint_every: wall seconds between each batch's checkpoints in ``batches/`` (0: none).
    """

    scenario: str = "c2"
    axes: tuple = ()
    points: tuple = ()
    seeds: int = 4
    seed: int = 0
    seconds: float = 600.0
    sample_every: float = 5.0
    equilibration: float | None = None
    overrides: dict = field(default_factory=dict)
    n_smooth: int | None = None
    n_rough: int | None = None
    max_replicas: int = 32
    arch: str = "cpu"
    mode: str = "auto"
    force: bool = False  #: go past the soft limits of :mod:`taichi_seg.limits`
    checkpoint_every: float = _batch.CHECKPOINT_EVERY  #: wall seconds between a batch's checkpoints (0: none)

    def run_settings(self) -> dict:
        """What must match for a folder to be resumed (everything but the grid and batching)."""
        return {"scenario": self.scenario, "seeds": self.seeds, "seed": self.seed, "seconds": self.seconds,
                "sample_every": self.sample_every, "equilibration": self.equilibration,
                "overrides": {k: self.overrides[k] for k in sorted(self.overrides)},
                "n_smooth": self.n_smooth, "n_rough": self.n_rough}


@dataclass
class Plan:
    """A resolved sweep: points with their overrides, ids, Params and the pinned time step."""

    spec: SweepSpec
    overrides: list  #: per point: {dotted: value} (fixed overrides are not repeated)
    values: list  #: per point: the swept values as given (``drive.gamma`` kept)
    ids: list
    params: list
    common: dict  #: overrides for every replica (the spec's plus the pinned numerics.dt)
    axis_keys: list


def plan_sweep(spec: SweepSpec) -> Plan:
    """Resolve and validate every point before anything runs (bad keys fail here)."""
    from .. import checks, limits, runtime
    from ..scenarios import resolve

    if spec.seeds < 1:
        raise ConfigError(f"seeds must be >= 1 (got {spec.seeds})", argument="seeds")
    checks.non_negative_seconds(spec.checkpoint_every, "checkpoint_every")
    runtime.check_arch(spec.arch)  # "tpu", or CUDA without a GPU: one line before any folder
    n_grid = math.prod(len(a.values) for a in spec.axes) if spec.axes else 1
    if not spec.force and n_grid + len(spec.points) > limits.MAX_SWEEP_POINTS:
        raise ConfigError(f"the sweep has {n_grid + len(spec.points):.3g} points, past the limit of "
                          f"{limits.MAX_SWEEP_POINTS}; {limits.FORCE_HINT}",
                          lifted_by="force")
    def base_params(overrides):
        return resolve(spec.scenario, seconds=spec.seconds, replicas=1, seed=spec.seed, overrides=overrides,
                       n_smooth=spec.n_smooth, n_rough=spec.n_rough, sample_every=spec.sample_every,
                       equilibration=spec.equilibration, snapshot_times=[], force=spec.force).params()

    # every key once, none beside a key that overrides it (drive.gamma sets drive.amplitude)
    check_keys([("`overrides`", k) for k in spec.overrides] + [("`axes`", a.key) for a in spec.axes])
    fixed = dict(spec.overrides)
    if GAMMA_KEY in fixed:  # --set drive.gamma=G: the amplitude that gives G at the fixed frequency
        if any(a.key == "drive.frequency" for a in spec.axes):
            raise ConfigError("a fixed drive.gamma cannot go with a swept drive.frequency "
                              "(sweep drive.gamma and drive.frequency together instead)")
        fixed = resolve_point(fixed, base_params({k: v for k, v in fixed.items() if k != GAMMA_KEY}))
    base = base_params(fixed)
    for a in spec.axes:  # each value as --set checks it, before any point is built
        for v in a.values:
            check_value(a.key, v, base, "`axes`")
    values = expand(spec.axes) if spec.axes else []
    values += [dict(p) for p in spec.points]
    if not values:
        values = [{}]
    overrides = [resolve_point(v, base) for v in values]
    params = [base.with_overrides(o) for o in overrides]
    common = dict(fixed)
    if "numerics.dt" not in common:
        # one time step for every replica (MODEL.md 7: t_c / 50 of the stiffest-damped point)
        common["numerics.dt"] = float(min(p.dt for p in params))
        params = [p.with_overrides({"numerics.dt": common["numerics.dt"]}) for p in params]
    _check_cost(spec, params, common["numerics.dt"] if "numerics.dt" in common else None, fixed)
    ids = [point_id(o) for o in overrides]
    seen = {}
    for i, pid in enumerate(ids):
        if pid in seen:
            raise ConfigError(f"points {seen[pid]} and {i} of the sweep are the same parameters ({overrides[i]})")
        seen[pid] = i
    axis_keys = [a.key for a in spec.axes] or sorted({k for v in values for k in v})
    return Plan(spec, overrides, values, ids, params, common, axis_keys)


def _check_cost(spec: SweepSpec, params: list, dt, overrides) -> None:
    """The whole sweep's sphere-steps and one batch's memory against :mod:`taichi_seg.limits`.
    ``overrides``: the fixed overrides with a ``drive.gamma`` already turned into the amplitude."""
    from .. import limits
    from ..scenarios import resolve

    plan = resolve(spec.scenario, seconds=spec.seconds, replicas=1, seed=spec.seed, overrides=dict(overrides),
                   n_smooth=spec.n_smooth, n_rough=spec.n_rough, sample_every=spec.sample_every,
                   equilibration=spec.equilibration, snapshot_times=[], force=True)
    p = params[0]
    replicas = float(len(params) * spec.seeds)
    cost = limits.estimate(p, replicas=replicas, n_slots=plan.n_slots, seconds=spec.seconds,
                           equilibration=plan.equilibration, sample_every=spec.sample_every, snapshot_every=0.0)
    batch = limits.estimate(p, replicas=float(min(replicas, spec.max_replicas)), n_slots=plan.n_slots,
                            seconds=spec.seconds, equilibration=plan.equilibration,
                            sample_every=spec.sample_every, snapshot_every=0.0)
    limits.check(batch, p, force=spec.force, seconds=spec.seconds)  # memory, steps: per batch
    limits.check(limits.Cost(cost.steps, cost.sphere_steps, 1.0, 0.0, cost.dt), p, force=spec.force)


def _open_folder(out: Path, plan: Plan, executor_info: dict, command) -> SweepFolder:
    from ..runfolder import git_revision, utc_now, versions

    folder = SweepFolder(out)
    settings = jsonable(plan.spec.run_settings())  # as sweep.json holds them
    if folder.manifest_path.exists():
        old = folder.read_manifest()
        if old["run_settings"] != settings:
            diff = [k for k in settings if old["run_settings"].get(k) != settings[k]]
            raise TaichiSegError(f"{folder.path} holds a sweep with other settings ({', '.join(diff)}); "
                                 f"use another `out`", arguments=("out",))
        manifest = old
    else:
        folder.path.mkdir(parents=True, exist_ok=True)
        manifest = {"kind": "sweep", "run_settings": settings, "created": utc_now()}
    manifest.update({
        "axes": [{"key": a.key, "values": list(a.values)} for a in plan.spec.axes],
        "axis_keys": plan.axis_keys, "common_overrides": plan.common,
        "points": [{"id": i, "values": v, "overrides": o} for i, v, o in zip(plan.ids, plan.values, plan.overrides)],
        "max_replicas": plan.spec.max_replicas, "arch": plan.spec.arch, "mode": plan.spec.mode,
        "numerics": plan.params[0].numerics_record(),
        "executor": executor_info, "versions": versions(), "git_revision": git_revision(),
        "command": list(command) if command else None, "status": "running", "updated": utc_now(),
    })
    folder.write_manifest(manifest)
    return folder


def run_sweep(spec: SweepSpec, out: str | Path, executor=None, log: Callable[[str], None] | None = None,
              command: Sequence[str] | None = None, figures: bool = True) -> Path:
    """Run every point of ``spec`` not yet in ``out`` and write sweep.csv, figures and report.md.

    Args:
        spec: the sweep.
        out: the sweep folder (created; resumed when it holds the same sweep).
        executor: :class:`~taichi_seg.sweep.executors.LocalExecutor` (default, 2 workers) or
            :class:`~taichi_seg.sweep.executors.DaskExecutor`.
        log: progress messages (default: stderr).
        command: argv to record.
        figures: write the figures and the report.

    Returns:
        The sweep folder.
    """
    from ..runfolder import utc_now
    from .executors import LocalExecutor

    log = log or (lambda s: print(s, file=sys.stderr, flush=True))
    executor = executor or LocalExecutor(2)
    plan = plan_sweep(spec)
    folder = _open_folder(Path(out), plan, executor.describe(), command)
    from ..runfolder import notice

    done = folder.done(note=notice)
    todo = [i for i, pid in enumerate(plan.ids) if pid not in done]
    log(f"sweep: {len(plan.ids)} points x {spec.seeds} seeds, {len(plan.ids) - len(todo)} already done, "
        f"{len(todo)} to run; dt = {plan.common['numerics.dt']:.4g} s")
    if not getattr(executor, "shares_files", True):  # a remote cluster: its files are not ours to find again
        spec = dataclasses.replace(spec, checkpoint_every=0.0)
    stopped = _stopped_batches(folder, plan, todo, spec, log)  # go on from their checkpoints
    rest = [i for i in todo if not any(i in g for g, _ in stopped)]
    groups = [g for g, _ in stopped] + [[rest[j] for j in g] for g in batches(
        [plan.params[i] for i in rest], spec.seeds, spec.max_replicas, min_batches=getattr(executor, "workers", 1))]
    tasks = [t for _, t in stopped] + [_task(spec, plan, g, folder) for g in groups[len(stopped):]]
    t0 = _time.perf_counter()
    failures = []
    try:
        for k, (bi, result) in enumerate(executor.map(_batch.run_batch, tasks)):
            _record(folder, plan, groups[bi], result)
            if tasks[bi]["checkpoint"]:
                Path(tasks[bi]["checkpoint"]).unlink(missing_ok=True)  # its points are written
            if result["error"]:
                failures.append(result["error"])
            went_on = result.get("resumed_from")
            log(f"sweep: batch {k + 1}/{len(tasks)} ({len(groups[bi])} points, {len(groups[bi]) * spec.seeds} "
                f"replicas) in {result['wall_seconds']:.1f} s"
                + (f" (went on from its checkpoint at {went_on['time']:.1f} s)" if went_on else "")
                + (f"; FAILED: {result['error']}" if result["error"] else ""))
    except BaseException as exc:  # a worker's error, Ctrl-C, SIGTERM: sweep.json must not say "running"
        reason = ("interrupted" if isinstance(exc, KeyboardInterrupt) else
                  str(exc) if isinstance(exc, TaichiSegError) else f"internal error: {type(exc).__name__}: {exc}")
        try:
            folder.update_manifest(status="failed", updated=utc_now(),
                                   reason=f"{reason}; the finished points are kept: run the same sweep again to go on")
        except Exception:  # noqa: BLE001 - the error being raised matters more
            pass
        raise
    log(f"sweep: ran {len(tasks)} batches in {_time.perf_counter() - t0:.1f} s wall")
    _drop_checkpoints(folder)
    rows = write_table(folder, plan)
    if figures:
        from .figures import escape_panels, heatmap
        from .report import write_report

        heatmap(folder, plan, rows)
        escape_panels(folder, plan, rows)
        write_report(folder, plan, rows)
    complete = len(folder.done() & set(plan.ids)) == len(plan.ids)
    folder.update_manifest(status="completed" if complete else "failed", updated=utc_now(),
                           reason=None if complete else "; ".join(failures) or "points missing")
    return folder.path


def _task(spec: SweepSpec, plan: Plan, group: Sequence[int], folder: SweepFolder) -> dict:
    """The batch task of the points ``group`` (plan indices), all seeds of each, with its checkpoint
    file in ``folder``'s ``batches/`` named by its identity."""
    reps = [{"point": plan.ids[i], "overrides": plan.overrides[i], "seed": spec.seed + k}
            for i in group for k in range(spec.seeds)]
    t = _batch.task(spec.scenario, reps, seconds=spec.seconds, sample_every=spec.sample_every,
                    equilibration=_equilibration(spec), overrides=plan.common, n_smooth=spec.n_smooth,
                    n_rough=spec.n_rough, arch=spec.arch, mode=spec.mode, checkpoint_every=spec.checkpoint_every)
    if spec.checkpoint_every > 0:
        t["checkpoint"] = str(folder.path / BATCHES / f"{_batch.identity(t)[:24]}.npz")
    return t


#: The sweep folder's subfolder of batch checkpoints.
BATCHES = "batches"


def _stopped_batches(folder: SweepFolder, plan: Plan, todo: Sequence[int], spec: SweepSpec,
                     log: Callable[[str], None]) -> list[tuple[list[int], dict]]:
    """(points, task) of each batch that a checkpoint in ``batches/`` can go on from: all its points
    still to run and the same task as this sweep would give them (settings, seeds, overrides)."""
    out, taken = [], set()
    if spec.checkpoint_every <= 0:
        return out
    index = {pid: i for i, pid in enumerate(plan.ids)}
    for path in sorted((folder.path / BATCHES).glob("*.npz")):
        meta = _batch.read_checkpoint_meta(path)
        if meta is None:
            continue
        pids = list(dict.fromkeys(r.get("point") for r in _batch.task_replicas(meta)))
        group = [index.get(p) for p in pids]
        if None in group or not set(group) <= set(todo) - taken:
            continue
        t = _task(spec, plan, group, folder)
        if _batch.identity(t) != meta["identity"] or Path(t["checkpoint"]) != path:
            continue
        out.append((group, t))
        taken |= set(group)
        log(f"sweep: {len(group)} points go on from their batch's checkpoint at {meta['time']:.1f} s ({path.name})")
    return out


def _drop_checkpoints(folder: SweepFolder) -> None:
    """Remove the batch checkpoints of no further use: those whose points are all written (by this
    grid or another run in the folder), unreadable ones and left-over partial writes; then
    ``batches/`` if nothing else is in it. A stopped batch of points not yet written stays."""
    where = folder.path / BATCHES
    if not where.is_dir():
        return
    done = folder.done()
    for path in where.glob("*.npz.tmp"):
        path.unlink(missing_ok=True)
    for path in where.glob("*.npz"):
        meta = _batch.read_checkpoint_meta(path)
        points = {r.get("point") for r in _batch.task_replicas(meta)} if meta else set()
        if not points or points <= done:
            path.unlink(missing_ok=True)
    try:
        where.rmdir()
    except OSError:  # a stopped batch's checkpoint (or something else) is still there
        pass


def _equilibration(spec: SweepSpec) -> float:
    if spec.equilibration is not None:
        return float(spec.equilibration)
    from ..scenarios import load_scenario

    return load_scenario(spec.scenario).equilibration


def _record(folder: SweepFolder, plan: Plan, members: Sequence[int], result: Mapping) -> None:
    """Store each point of a finished batch (a failed batch stores its points as failed)."""
    t = np.asarray(result["time"], float)
    for i in members:
        pid = plan.ids[i]
        reps = [r for r in result["replicas"] if r["point"] == pid]
        n_left = np.asarray([r["n_left"] for r in reps], float)
        n0 = np.asarray([r["n0"] for r in reps], float)
        meta = {"id": pid, "values": plan.values[i], "overrides": plan.overrides[i],
                "seeds": [r["seed"] for r in reps], "batch_wall_seconds": result["wall_seconds"],
                "batch_replicas": len(result["replicas"]), "dt": result["dt"], "host": result.get("host")}
        anatomy = None
        arrays = {"time": t, "n_left": n_left, "n0": n0, "seeds": np.asarray(meta["seeds"])}
        if result.get("anatomy") and all("anatomy" in r for r in reps):
            anatomy = dict(result["anatomy"])
            anatomy["reach_hist"] = np.asarray([r["anatomy"]["reach_hist"] for r in reps], np.int64)
            anatomy["exposure"] = np.asarray([r["anatomy"]["exposure"] for r in reps], float)
            arrays.update(reach_hist=anatomy["reach_hist"], exposure=anatomy["exposure"])
        if result["error"]:
            meta.update(status="failed", reason=result["error"])
        else:
            meta.update(status="completed", row=summarize_point(t, n_left, n0, plan.params[i], anatomy=anatomy))
        folder.write_point(pid, meta, arrays)


#: Columns of sweep.csv after the swept keys.
COLUMNS = ("gamma", "mu_r_ratio", "seeds", "end_time", "n0_light", "n0_dark", "b", "b_err", "b_seed_std",
           "c", "c_err", "c_seed_std", "light_end_mean", "light_end_std", "dark_end_mean", "dark_end_std",
           "S_mean", "S_std", "S_sem", "f_light", "f_dark", "P_light", "P_dark", "lambda_light_d",
           "lambda_dark_d", "kappa", "kappa_low", "kappa_high", "regime")


def load_rows(folder: SweepFolder, plan: Plan) -> list[dict]:
    """Rows of the finished points of the plan, in grid order (swept values + :data:`COLUMNS`)."""
    done = folder.done()
    rows = []
    for idx, (pid, values) in enumerate(zip(plan.ids, plan.values)):
        if pid not in done:
            continue
        meta, _ = folder.read_point(pid)
        row = {"index": idx, "id": pid}
        for k in plan.axis_keys:
            row[k] = values.get(k, plan.overrides[idx].get(k))
        row.update(meta["row"])
        rows.append(row)
    return rows


def write_table(folder: SweepFolder, plan: Plan) -> list[dict]:
    """Write sweep.csv (one row per finished point) and return the rows."""
    from ..runfolder import atomic_write_text

    rows = load_rows(folder, plan)
    header = ["index", "id", *plan.axis_keys, *COLUMNS]
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(header)
    for r in rows:
        w.writerow([_fmt(r.get(k)) for k in header])
    atomic_write_text(folder.path / "sweep.csv", buf.getvalue())
    return rows


def _fmt(v) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else repr(v)
    return "" if v is None else str(v)


__all__ = ["COLUMNS", "Plan", "SweepFolder", "SweepSpec", "load_rows", "plan_sweep", "point_curves",
           "run_sweep", "write_table"]
