"""``taichi-seg reproduce``: run the paper's study and write its report (MODEL.md §9, §10).

What runs (:data:`PLANS`, per size: the paper's protocol ``full``, a shortened ``quick`` and a
smoke-test ``tiny``), how long it will take (:func:`measure_speed`, :func:`planned_work`), reuse
and resume of an earlier attempt in the same folder (:func:`job_state`, ``reproduce.json``), and
the runs themselves, in worker processes of the sweep's :class:`~taichi_seg.sweep.executors.LocalExecutor`.
The report is :func:`taichi_seg.analysis.report.write_report` (analysis only reads folders).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable, Mapping, NamedTuple, Sequence

import numpy as np

from .. import runtime, signals
from ..errors import TaichiSegError
from ..runfolder import MANIFEST, write_json
from ..analysis.report import write_report
from ..analysis.run import analysis_is_current, analyze_run
from .executors import LocalExecutor

@dataclass(frozen=True)
class RunSpec:
    """One run of the study: runner keywords for a given size."""

    key: str
    scenario: str
    variant: str | None = None
    kwargs: dict = field(default_factory=dict)


def _c1_quick_box(scale_area: float) -> dict:
    """Box overrides that keep C1's 80 % area fraction for scale_area x the spheres."""
    s = math.sqrt(scale_area)
    return {"box.length": round(0.2873 * s, 5), "box.width": round(0.1123 * s, 5)}


#: What each size runs (keywords of the runner). ``full`` is the paper's protocol (the scenario
#: files' defaults); ``quick`` is meant to finish in ~15 min on 2 CPU cores; ``tiny`` is a smoke test.
PLANS: dict[str, tuple[RunSpec, ...]] = {
    "full": (
        # two seeds (the paper shows one run); a snapshot a minute to watch the structure
        RunSpec("c1", "c1", kwargs=dict(replicas=2, snapshot_times=[30.0] + [60.0 * i for i in range(1, 17)])),
        RunSpec("c2", "c2"),
        RunSpec("c2-light", "c2-light"),
        RunSpec("c2-no-sliding", "c2", "no-sliding"),
        RunSpec("c2-no-rolling-friction", "c2", "no-rolling-friction"),
    ),
    "quick": (
        RunSpec("c1", "c1", kwargs=dict(seconds=80.0, n_smooth=200, n_rough=200,
                                        overrides=_c1_quick_box(0.2),
                                        snapshot_times=[5.0, 30.0, 80.0])),
        RunSpec("c2", "c2", kwargs=dict(seconds=200.0, replicas=4)),
        RunSpec("c2-light", "c2-light", kwargs=dict(seconds=200.0, replicas=1, groups=[25, 50, 100])),
        RunSpec("c2-no-sliding", "c2", "no-sliding", kwargs=dict(seconds=100.0, replicas=2)),
        RunSpec("c2-no-rolling-friction", "c2", "no-rolling-friction",
                kwargs=dict(seconds=100.0, replicas=2)),
    ),
    "tiny": (
        RunSpec("c1", "c1", kwargs=dict(seconds=0.5, n_smooth=20, n_rough=20,
                                        overrides=_c1_quick_box(0.05), equilibration=0.05,
                                        snapshot_times=[0.1, 0.3, 0.5])),
        RunSpec("c2", "c2", kwargs=dict(seconds=0.5, replicas=1, n_smooth=5, n_rough=5,
                                        equilibration=0.05, sample_every=0.05)),
        RunSpec("c2-light", "c2-light", kwargs=dict(seconds=0.5, replicas=1, groups=[3, 6],
                                                    equilibration=0.05, sample_every=0.05)),
        RunSpec("c2-no-sliding", "c2", "no-sliding",
                kwargs=dict(seconds=0.5, replicas=1, n_smooth=5, n_rough=5, equilibration=0.05,
                            sample_every=0.05)),
        RunSpec("c2-no-rolling-friction", "c2", "no-rolling-friction",
                kwargs=dict(seconds=0.5, replicas=1, n_smooth=5, n_rough=5, equilibration=0.05,
                            sample_every=0.05)),
    ),
}


# ---- running the study ------------------------------------------------------------------------
def load_calibration(path) -> dict:
    """Read a second-column file: JSON ``{"name", "how", "overrides": {dotted key: value},
    "scenarios": {paper scenario: scenario to run instead}, "only": [run keys]}`` ("scenarios"
    optional, e.g. ``{"c2": "c2-dilute"}`` runs the C2 rows, variants included, on that scenario;
    "only" optional: the runs of the column, the others say "not measured").

    A JSON object without "overrides" is taken as the overrides themselves.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise TaichiSegError(f"{path}: cannot read calibration ({exc})") from None
    if not isinstance(data, dict):
        raise TaichiSegError(f"{path}: calibration must be a JSON object")
    if "overrides" not in data:
        data = {"name": path.stem, "how": "not stated in the file", "overrides": data}
    if not isinstance(data["overrides"], dict):
        raise TaichiSegError(f"{path}: 'overrides' must be an object of dotted keys")
    swaps = data.get("scenarios", {})
    if not isinstance(swaps, dict) or not all(isinstance(v, str) for v in swaps.values()):
        raise TaichiSegError(f"{path}: 'scenarios' must map scenario names to scenario names")
    only = data.get("only")
    known = {spec.key for plan in PLANS.values() for spec in plan}
    if only is not None and (not isinstance(only, list) or not set(only) <= known):
        raise TaichiSegError(f"{path}: 'only' must list runs among {', '.join(sorted(known))}")
    data.setdefault("name", path.stem)
    data.setdefault("how", "not stated in the file")
    return data


def _describe(spec: RunSpec) -> str:
    kw = ", ".join(f"{k}={v}" for k, v in spec.kwargs.items() if k != "overrides")
    ov = spec.kwargs.get("overrides")
    return f"{spec.key}: {spec.scenario}" + (f" / {spec.variant}" if spec.variant else "") + \
        (f" ({kw})" if kw else " (scenario defaults)") + (f", overrides {ov}" if ov else "")


# ---- how long a reproduction takes ----------------------------------------------------------------
#: Keywords of a RunSpec that :func:`taichi_seg.scenarios.resolve` takes (the rest go to the runner).
_RESOLVE_KEYS = ("seconds", "replicas", "seed", "n_smooth", "n_rough", "groups", "overrides",
                 "snapshot_times", "snapshot_every", "sample_every", "equilibration")
#: Wall seconds per run outside stepping that the estimate adds (analysis, figures, I/O).
ANALYSIS_SECONDS = 5.0


@dataclass(frozen=True)
class Work:
    """The engine work of one run: replicas x slots x steps (equilibration plus driven time)."""

    kind: str       #: base config of the run ("c1": dense flat plate, "c2": small hill replicas)
    replicas: int
    n_slots: int
    steps: int
    dt: float       #: time step [s]

    @property
    def sphere_steps(self) -> float:
        return float(self.replicas) * self.n_slots * self.steps


def _plan_of(spec: RunSpec, kwargs: Mapping):
    from ..scenarios import resolve

    return resolve(spec.scenario, variant=spec.variant, **{k: v for k, v in kwargs.items() if k in _RESOLVE_KEYS})


def planned_work(spec: RunSpec, kwargs: Mapping) -> Work:
    """Replicas, slots and steps of one run of the study (resolved as the runner would; no Taichi)."""
    plan = _plan_of(spec, kwargs)
    params = plan.params()
    steps = int(math.ceil((plan.equilibration + plan.seconds) / params.dt))
    return Work(Path(str(plan.config)).stem, plan.n_replicas, plan.n_slots, steps, float(params.dt))


@dataclass(frozen=True)
class Speed:
    """This machine's measured speed: sphere-steps per wall second for each kind of run."""

    rates: Mapping[str, float]   #: kind -> sphere-steps per wall second
    setup: float = 0.0           #: wall seconds per run besides stepping (kernel compilation, analysis)
    calibration_seconds: float = 0.0  #: how long the measurement took

    def seconds(self, work: Work) -> float:
        """Estimated wall seconds of ``work``."""
        rate = self.rates.get(work.kind) or min(self.rates.values())
        return self.setup + work.sphere_steps / rate

    def describe(self) -> str:
        rates = ", ".join(f"{k} {v:.3g}" for k, v in sorted(self.rates.items()))
        return f"{rates} sphere-steps/s, {self.setup:.0f} s set-up per run"


def measure_speed(items, arch: str = "cpu", seconds: float = 3.0, threads=None) -> Speed:
    """Time this machine on the largest system of each kind in ``items`` ((RunSpec, kwargs) pairs).

    Builds the run's start state (lattice, random velocities) with its driven parameters, steps a
    few times to compile, then steps for about ``seconds`` / (number of kinds) wall seconds.
    The driven pack is a little costlier than the start lattice; the ETA printed while the study
    goes corrects the estimate with the runs' real times.
    """
    from ..scenarios.builders import initial_state
    from ..scenarios.protocol import new_simulation

    t_start = time.perf_counter()
    largest: dict[str, tuple] = {}
    for spec, kwargs in items:
        work = planned_work(spec, kwargs)
        if work.kind not in largest or work.sphere_steps > largest[work.kind][0].sphere_steps:
            largest[work.kind] = (work, spec, kwargs)
    rates, setups = {}, []
    per_kind = max(0.2, seconds / max(1, len(largest)))
    for kind, (work, spec, kwargs) in largest.items():
        plan = _plan_of(spec, kwargs)
        params = plan.params()
        t0 = time.perf_counter()
        start = initial_state(plan, params)
        R, N = start.species.shape
        sim = new_simulation(params, start.species, arch=arch, seed=plan.seeds[0], threads=threads)
        sim.set_state(position=start.position, velocity=start.velocity, angular_velocity=np.zeros((R, N, 3)),
                      rolling=np.zeros((R, N), dtype=bool))
        sim.step(10)  # compiles the kernels
        setups.append(time.perf_counter() - t0)
        n = 100
        while True:
            t0 = time.perf_counter()
            sim.step(n)
            elapsed = time.perf_counter() - t0
            if elapsed >= 0.5 * per_kind or n >= 10_000_000:
                break
            n = int(n * min(100.0, max(2.0, per_kind / max(elapsed, 1e-4))))
        rates[kind] = R * N * n / elapsed
        del sim
    setup = 2 * max(setups, default=0.0) + ANALYSIS_SECONDS   # two Simulations per run (equilibration, drive)
    return Speed(rates, setup, time.perf_counter() - t_start)


def schedule_seconds(durations, workers: int = 1) -> float:
    """Wall time of ``durations`` run longest first on ``workers`` parallel slots."""
    loads = [0.0] * max(1, int(workers))
    for d in sorted(durations, reverse=True):
        i = loads.index(min(loads))
        loads[i] += d
    return max(loads)


def _minutes(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def _clock_at(seconds_from_now: float) -> str:
    return datetime.fromtimestamp(time.time() + seconds_from_now, timezone.utc).strftime("%H:%M UTC")


class _Tracker:
    """Overall progress: one line per finished run with the elapsed time and an ETA."""

    def __init__(self, estimates: Mapping[str, float | None], workers: int, log):
        self.estimates = dict(estimates)
        self.workers = workers
        self.log = log
        self.start = time.perf_counter()
        self.finished: dict[str, tuple[float, str]] = {}

    def done(self, job: str, wall: float, how: str) -> None:
        self.finished[job] = (wall, how)
        n, total = len(self.finished), len(self.estimates)
        elapsed = time.perf_counter() - self.start
        line = f"reproduce: [{n}/{total}] {job} {how}" + (f" in {_minutes(wall)}" if how != "reused" else "") + \
            f"; elapsed {_minutes(elapsed)}"
        remaining = [self.estimates[j] for j in self.estimates if j not in self.finished]
        if n < total and all(e is not None for e in remaining):
            ran = [(w, self.estimates[j]) for j, (w, h) in self.finished.items()
                   if h in ("done", "resumed") and self.estimates[j]]
            est_sum = sum(e for _, e in ran)
            ratio = sum(w for w, _ in ran) / est_sum if est_sum > 0 else 1.0
            eta = ratio * schedule_seconds(remaining, self.workers)
            line += f", ETA {_minutes(eta)} (~{_clock_at(eta)})" + \
                (f"; runs take {ratio:.2f}x the estimate so far" if ran else "")
        self.log(line)


# ---- reusing and resuming the runs of an earlier attempt ------------------------------------------
#: The settings of a reproduction, kept in its folder so that a rerun reuses only matching runs.
SETTINGS_FILE = "reproduce.json"


def _check_settings(out_dir: Path, settings: dict) -> None:
    path = out_dir / SETTINGS_FILE
    settings = json.loads(json.dumps(settings))
    if path.exists():
        try:
            old = json.loads(path.read_text())
        except (OSError, ValueError):
            old = None
        if old != settings:
            diff = sorted(k for k in set(settings) | set(old or {}) if (old or {}).get(k) != settings.get(k))
            raise TaichiSegError(f"{out_dir} holds a reproduction made with other settings "
                                 f"({', '.join(diff) or 'unreadable ' + SETTINGS_FILE}); rerun with the same "
                                 f"options, or choose another `out`", arguments=("out",))
        return
    write_json(path, settings)  # atomic, as every JSON beside the run folders


def job_state(folder: Path) -> tuple[str, str | None, float]:
    """What an earlier attempt left in ``folder``: (state, reason, fraction already simulated).

    state: "new" (no run there), "reuse" (completed), "resume" (interrupted, killed or still marked
    running: it goes on from its latest checkpoint), "failed" (failed for another reason; left as
    it is, its reason reported).
    """
    mpath = Path(folder) / MANIFEST
    if not mpath.is_file():
        return "new", None, 0.0
    try:
        m = json.loads(mpath.read_text())
    except (OSError, ValueError) as exc:
        return "failed", f"unreadable manifest ({exc}); delete {folder} to run it again", 0.0
    status, reason = m.get("status"), m.get("reason") or ""
    if status == "completed":
        return "reuse", None, 1.0
    try:
        frac = min(1.0, max(0.0, float(m.get("progress_time") or 0.0) / float(m.get("seconds"))))
    except (TypeError, ValueError, ZeroDivisionError):
        frac = 0.0
    if status == "running" or reason.startswith("interrupted"):
        return "resume", None, frac if m.get("checkpoint") else 0.0
    return "failed", f"failed in an earlier attempt: {reason or status}; delete {folder} to run it again", frac


class Job(NamedTuple):
    """One run of a reproduction: ``jid`` "<label>/<key>", the column ``label`` ("paper" or
    "calibrated"), its RunSpec, the runner keywords and its run folder."""

    jid: str
    label: str
    spec: RunSpec
    kwargs: dict
    folder: Path


def reproduce(out_dir, size: str = "quick", arch: str = "cpu", runner: Callable | None = None,
              calibration: Mapping | None = None, progress: bool = False, log=print,
              formats=("png", "pdf"), workers: int = 1, profile: str | None = None,
              resumer: Callable | None = None, speed: Speed | None = None,
              only: Sequence[str] | None = None) -> Path:
    """Run c1, c2, c2-light and both ablations, analyse them and write ``report.md``.

    Before starting it prints an estimate of the wall time (``speed``, or a few seconds' measurement
    of this machine with the default runner) and, after each run, one line with the overall
    progress and an ETA. Rerun with the same ``out_dir``, it reuses the runs that completed and
    resumes the interrupted ones from their checkpoints. Interrupted (Ctrl-C, SIGTERM, SIGHUP), it
    writes a partial report.md that names the missing runs and rows, then re-raises the
    KeyboardInterrupt (:class:`~taichi_seg.errors.Terminated` for SIGTERM and SIGHUP: the CLI exits
    130 or 128 + the signal, :mod:`taichi_seg.signals`).

    Args:
        out_dir: folder for the runs (``paper/<key>``, ``calibrated/<key>``) and the report.
        size: "full" (the paper's protocol), "quick" or "tiny" (:data:`PLANS`).
        runner: callable with the keywords of ``taichi_seg.recording.run_scenario``
            (``scenario, variant=, out=, arch=, progress=, overrides=, seconds=, replicas=, ...``)
            returning the run folder; None imports that function.
        calibration: ``{"name", "how", "overrides"}`` for the second column, or None. Its
            ``hill.*`` overrides are not applied to C1 (a flat plate).
        formats: figure formats written by the analyses.
        workers: run that many scenario runs at once in separate processes (only with the
            default runner); 1 runs them one after another in this process.
        profile: numerics profile ("reference", "fast") for every run, or None (the configs').
        resumer: callable ``(folder, progress=)`` continuing an interrupted run; None imports
            ``taichi_seg.recording.resume_run``.
        speed: this machine's speed for the estimate; None measures it (default runner only;
            with another runner no estimate is made).
        only: run only the rows with these keys (``c1``, ``c2``, ``c2-light``, ``c2-no-sliding``,
            ``c2-no-rolling-friction``), in both columns; the others are reused if an earlier call
            finished them in ``out_dir``, else the report names them as not run. The settings
            check covers every row, so later calls with other ``only`` add to the same folder.
    Returns:
        Path of report.md.
    """
    rows = _check_request(size, only)
    runtime.check_arch(arch)  # "tpu", or CUDA without a GPU: one line before any folder
    default_runner = runner is None
    if default_runner:
        load_runner()  # fail early, with a clear message, if the runner is missing
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    notes = _settings_notes(size, arch, profile, rows)
    jobs, swaps = _plan_jobs(size, calibration, profile, out_dir)
    _check_settings(out_dir, {"size": size, "arch": arch, "profile": profile,
                              "runs": {job.jid: job.kwargs for job in jobs},
                              **({"scenarios": swaps} if swaps else {})})
    # the jobs this call leaves out (--only); an earlier call's finished runs are still reused
    left_out = {job.jid for job in jobs if rows is not None and job.spec.key not in rows}
    states = {job.jid: job_state(job.folder) for job in jobs}
    n_workers = workers if (workers > 1 and default_runner) else 1
    estimates = _announce(jobs, states, left_out, speed, default_runner, arch, n_workers, log, notes)
    study = _Study(out_dir, ["paper"] + (["calibrated"] if calibration else []), formats,
                   _Tracker(estimates, n_workers, log))
    todo = study.sort(jobs, states, left_out)
    interrupted: KeyboardInterrupt | None = None
    with signals.catching():  # SIGTERM and SIGHUP too: a stopped reproduction still writes its report
        try:
            if n_workers > 1:
                _run_pool(todo, states, arch, n_workers, estimates, log, study.finish)
            else:
                _run_serial(todo, states, runner or load_runner(), resumer, arch, progress, log, study.finish)
        except KeyboardInterrupt as exc:
            interrupted = exc
    return study.report(jobs, calibration, notes, interrupted, log)


def _check_request(size: str, only: Sequence[str] | None) -> list[str] | None:
    """The rows ``only`` asks for (None: all) after checking them and ``size`` against :data:`PLANS`."""
    if size not in PLANS:
        raise TaichiSegError(f"unknown size {size!r} (choose from {', '.join(PLANS)})")
    keys = [spec.key for spec in PLANS[size]]
    rows = None if only is None else list(only)
    if rows is not None:
        unknown = [k for k in rows if k not in keys]
        if unknown or not rows:
            raise TaichiSegError(f"`only`: unknown row {', '.join(unknown) or '(none given)'} "
                                 f"(choose from {', '.join(keys)})", arguments=("only",))
    return rows


def _settings_notes(size: str, arch: str, profile: str | None, rows: list[str] | None) -> list[str]:
    """The report's notes on how the study was run (size, arch, profile, rows, each run)."""
    notes = [f"Size: `{size}`" + {"full": " (the paper's protocol: the scenario files' defaults).",
                                  "quick": " (shortened; numbers are indicative only, the paper's protocol is "
                                           "`--full`).",
                                  "tiny": " (smoke test: the numbers mean nothing)."}[size],
             f"Arch: `{arch}`."]
    if profile is not None:
        notes.append(f"Numerics profile: `{profile}` (each run's manifest records its resolved k and dt).")
    if rows is not None:
        notes.append(f"This call ran only the rows {', '.join(rows)} (`--only`); rows finished by earlier "
                     f"calls into the same folder are reused.")
    return notes + [f"Run {_describe(s)}" for s in PLANS[size]]


def _plan_jobs(size: str, calibration: Mapping | None, profile: str | None, out_dir: Path) -> tuple[list, dict]:
    """The runs of both columns (:class:`Job`) and the calibration's scenario swaps."""
    sets = [("paper", {})] + ([("calibrated", dict(calibration.get("overrides", {})))] if calibration else [])
    swaps = dict((calibration or {}).get("scenarios", {}))
    only = (calibration or {}).get("only")
    jobs = []
    for label, cal_overrides in sets:
        for spec in PLANS[size]:
            if label == "calibrated" and only is not None and spec.key not in only:
                continue
            if label == "calibrated" and spec.scenario in swaps:
                spec = replace(spec, scenario=swaps[spec.scenario])
            kwargs = dict(spec.kwargs)
            extra = {k: v for k, v in cal_overrides.items() if not (spec.key == "c1" and k.startswith("hill."))}
            if profile is not None:
                extra = {"numerics.profile": profile, **extra}
            if extra:
                kwargs["overrides"] = {**kwargs.get("overrides", {}), **extra}
            jobs.append(Job(f"{label}/{spec.key}", label, spec, kwargs, out_dir / label / spec.key))
    return jobs, swaps


def _announce(jobs, states, left_out, speed, default_runner, arch, n_workers, log, notes) -> dict:
    """Estimate each job's wall time (``speed``, or measured with the default runner), say what
    will run and how long it will take; returns the estimates (None: no estimate)."""
    estimates: dict[str, float | None] = {job.jid: None for job in jobs}
    try:
        if speed is None and default_runner:
            log("reproduce: measuring this machine's speed (a few seconds, plus compiling)...")
            speed = measure_speed([(job.spec, job.kwargs) for job in jobs
                                   if states[job.jid][0] != "reuse" and job.jid not in left_out]
                                  or [(jobs[0].spec, jobs[0].kwargs)], arch=arch)
        if speed is not None:
            for job in jobs:
                state, _, frac = states[job.jid]
                estimates[job.jid] = 0.0 if state in ("reuse", "failed") or job.jid in left_out else \
                    speed.setup + (1.0 - frac) * (speed.seconds(planned_work(job.spec, job.kwargs)) - speed.setup)
    except Exception as exc:  # noqa: BLE001 - a failed estimate must not stop the study
        log(f"reproduce: no time estimate ({type(exc).__name__}: {exc})")
        speed = None
    counts = {s: sum(1 for st, _, _ in states.values() if st == s) for s in ("new", "reuse", "resume", "failed")}
    log(f"reproduce: {len(jobs)} runs: {counts['new']} to run, {counts['resume']} to resume, "
        f"{counts['reuse']} finished earlier (reused), {counts['failed']} failed earlier (left as they are)")
    if speed is not None:
        total = schedule_seconds([e for e in estimates.values() if e], n_workers)
        work = sum(planned_work(job.spec, job.kwargs).sphere_steps for job in jobs
                   if states[job.jid][0] in ("new", "resume") and job.jid not in left_out)
        log(f"reproduce: estimated wall time {_minutes(total)} (~{_clock_at(total)}) for {work:.3g} sphere-steps "
            f"on {n_workers} worker{'s' if n_workers > 1 else ''}, from this machine's speed now "
            f"({speed.describe()}; measured in {speed.calibration_seconds:.0f} s)")
        notes.append(f"Estimated wall time before starting: {_minutes(total)} ({speed.describe()}).")
    return estimates


class _Study:
    """What the runs of a reproduction gave: the folders made per column, the failures, the
    rows left out; analyses each finished run and writes the (possibly partial) report."""

    def __init__(self, out_dir: Path, labels, formats, tracker: _Tracker):
        self.out_dir, self.formats, self.tracker = out_dir, formats, tracker
        self.made: dict[str, dict[str, Path]] = {label: {} for label in labels}
        self.failures: dict[str, str] = {}
        self.skipped: dict[str, str] = {}

    def sort(self, jobs, states, left_out) -> list:
        """Reuse the finished runs, report the earlier failures, set aside the rows left out;
        returns the jobs to run (new or to resume)."""
        todo = []
        for job in jobs:
            jid, label, spec, kwargs, folder = job
            state, reason, _ = states[jid]
            if state == "reuse":
                self.finish(jid, label, spec, folder, folder, None, 0.0, "reused")
            elif jid in left_out:
                self.skipped[jid] = "not run in this call (--only): run it with the same --out to add it"
            elif state == "failed":
                self.finish(jid, label, spec, folder, None, reason, 0.0, "failed")
            else:
                todo.append(job)
        return todo

    def finish(self, jid, label, spec, folder, path, error, wall, how) -> None:
        """A job ended (``how``: "done", "resumed", "reused", "failed"): analyse its run folder."""
        if error == "interrupted":   # a worker stopped by the interrupt: missing, not failed
            self.tracker.done(jid, wall, "interrupted")
            return
        if error is not None:
            self.failures[jid] = error
            path = folder if (folder / MANIFEST).exists() else None
            how = "failed"
        if path is not None:
            try:
                if not (how == "reused" and analysis_is_current(path)):   # an older layout: analyse again
                    analyze_run(path, formats=self.formats)
                self.made[label][spec.key] = Path(path)
            except TaichiSegError as exc:
                self.failures[jid] = f"analysis failed: {exc}"
        self.tracker.done(jid, wall, how)

    def report(self, jobs, calibration, notes, interrupted: KeyboardInterrupt | None, log) -> Path:
        """Write report.md (partial when ``interrupted``: it names the missing runs, then the
        interrupt is raised again) and return its path."""
        missing = dict(self.skipped) or None
        if interrupted is not None:
            missing = {**self.skipped, **{
                job.jid: "interrupted: " + ("started, resumes from its checkpoint on a rerun"
                                            if (job.folder / MANIFEST).exists() else "not started")
                for job in jobs if job.spec.key not in self.made[job.label] and job.jid not in self.failures
                and job.jid not in self.skipped}}
        report = write_report(self.out_dir, self.made["paper"], self.made.get("calibrated"), calibration,
                              notes=notes, failures=self.failures, missing=missing)
        if interrupted is not None:
            log(f"reproduce: interrupted; partial report {report} ({len(missing)} of {len(jobs)} runs missing). "
                f"Run the same command again (same --out) to reuse the finished runs and resume the others.")
            raise interrupted
        return report


def _run_serial(todo, states, runner, resumer, arch, progress, log, finish) -> None:
    """Run ``todo`` one after another in this process (a run's own signals reach it as usual)."""
    for jid, label, spec, kwargs, folder in todo:
        resume = states[jid][0] == "resume"
        log(f"reproduce: {'resuming' if resume else 'running'} {label} / {_describe(spec)}")
        t0 = time.perf_counter()
        try:
            if resume:
                path = (resumer or _load_resumer())(folder, progress=progress)
            else:
                path = runner(spec.scenario, variant=spec.variant, out=folder, arch=arch, progress=progress, **kwargs)
            error = None
        except TaichiSegError as exc:
            path, error = None, str(exc)
        finish(jid, label, spec, folder, path, error, time.perf_counter() - t0, "resumed" if resume else "done")


def _run_pool(todo, states, arch, workers, estimates, log, finish) -> None:
    """Run ``todo`` on the sweep's :class:`LocalExecutor` (worker processes), longest first; on an
    interrupt the executor stops the workers (they mark their runs interrupted) and this raises."""
    # Taichi uses one core per process here (TAICHI_NOTES.md): spread the runs over processes.
    # Progress bars would interleave, so the workers run quietly.
    order = sorted(todo, key=lambda j: -(estimates.get(j[0]) or _cost(j[3])))
    tasks = []
    for jid, label, spec, kwargs, folder in order:
        resume = states[jid][0] == "resume"
        log(f"reproduce: {'resuming' if resume else 'queued'} {label} / {_describe(spec)}")
        tasks.append({"scenario": spec.scenario, "variant": spec.variant, "folder": str(folder), "arch": arch,
                      "kwargs": dict(kwargs), "resume": resume})
    for i, (path, error, wall) in LocalExecutor(workers).map(_run_task, tasks):
        jid, label, spec, kwargs, folder = order[i]
        finish(jid, label, spec, folder, Path(path) if path else None, error, wall,
               "resumed" if states[jid][0] == "resume" else "done")


def _run_task(task: dict):
    """:func:`_run_job` of one task dict (the executor's interface). Run in this process (one
    task), an interrupt propagates instead of becoming an "interrupted" result."""
    import multiprocessing

    out = _run_job(task["scenario"], task["variant"], task["folder"], task["arch"], task["kwargs"], task["resume"])
    if out[1] == "interrupted" and multiprocessing.parent_process() is None:
        signals.check()  # the signal that stopped it (SIGTERM stays SIGTERM)
        raise KeyboardInterrupt()
    return out


def _cost(kwargs: Mapping) -> float:
    """Rough cost of a run for scheduling: simulated seconds x replicas."""
    return float(kwargs.get("seconds", 600.0)) * float(kwargs.get("replicas", 4))


def _run_job(scenario, variant, folder, arch, kwargs, resume=False):
    """One run in a worker process: (run folder or None, error message or None, wall seconds)."""
    t0 = time.perf_counter()
    try:
        if resume:
            return str(_load_resumer()(folder, progress=False)), None, time.perf_counter() - t0
        # one thread each: the workers already fill the cores
        kwargs = {"threads": 1, **kwargs} if arch == "cpu" else kwargs
        path = load_runner()(scenario, variant=variant, out=folder, arch=arch, progress=False, **kwargs)
        return str(path), None, time.perf_counter() - t0
    except TaichiSegError as exc:
        return None, str(exc), time.perf_counter() - t0
    except KeyboardInterrupt:   # the run marked its folder interrupted; a rerun resumes it
        return None, "interrupted", time.perf_counter() - t0


def _load_resumer() -> Callable:
    """``taichi_seg.recording.resume_run``, imported on first use."""
    try:
        from ..recording import resume_run
    except ImportError as exc:
        raise TaichiSegError(f"reproduce: run resumer not available (taichi_seg.recording.resume_run: {exc})") \
            from None
    return resume_run


def load_runner() -> Callable:
    """The scenario runner (``taichi_seg.recording.run_scenario``), imported on first use."""
    try:
        from ..recording import run_scenario
    except ImportError as exc:
        raise TaichiSegError(f"reproduce: scenario runner not available "
                             f"(taichi_seg.recording.run_scenario: {exc})") from None
    return run_scenario
