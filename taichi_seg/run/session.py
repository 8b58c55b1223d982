"""Run and resume: a scenario run on the engine, recorded so that nothing written is ever lost.

:func:`run_scenario` resolves a scenario (``taichi_seg.scenarios``), validates every input, then
creates a run folder (its format: :mod:`taichi_seg.runfolder`, docs/CONTRACT.md), runs the
protocol (equilibrate, assign species, drive) and records the manifest (resolved parameters,
plan, seeds, versions, status: running / completed / failed with a reason, wall time), the
timeseries (one row per sample and replica), the snapshots (the requested times, the movie
frames, t = 0 and the end), the escape anatomy and checkpoints (the engine's full state plus how
far the records had got, every ``checkpoint_every`` seconds of wall time and at the end).

:func:`resume_run` rebuilds the Simulation from the manifest and the latest good checkpoint and
makes the records after it again; the events of a run are placed on whole time steps
(:class:`~taichi_seg.run.schedule.Schedule`), so a resumed run takes exactly the steps of an
uninterrupted one (bit-identical on the CPU in the engine's serial mode). A resume reads the
records before it writes anything and keeps those on disk until it has made them again, so it
never shortens them, however it ends. A process holds the folder's lock while it writes it and
beats a heartbeat into the manifest; Ctrl-C and SIGTERM are remembered as well as raised
(:mod:`taichi_seg.signals`), so library code that swallows exceptions cannot lose them, and a
checkpoint being written finishes first.

Both drive the Simulation with :class:`~taichi_seg.run.driver.Driver` and the writers of
:mod:`taichi_seg.run.writers` (timeseries, snapshots, anatomy, checkpoints, progress, the
observers the caller attaches, e.g. the movie).
"""

from __future__ import annotations

import math
import sys
import time as _time
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from .. import checks, runtime, signals
from ..errors import ConfigError, SimulationError, TaichiSegError
from ..params import Params, params_from_dict
from ..runfolder import (ANATOMY, CHECKPOINTS, IDENTITY, MANIFEST, SNAPSHOTS, TIMESERIES, RunFolder, git_revision,
                         identity_token, new_identity, notice, read_npz, replica_diffs, utc_now, versions)
from ..scenarios import RunPlan, resolve
from .driver import Driver, abort_writers
from .schedule import Schedule
from .writers import (CheckpointWriter, ObserverFactory, ObserverWriter, ProgressWriter, Records, RunContext,
                      frame_every)

DEFAULT_BASE = Path("recordings")


class _Session:
    """The mutable part of one run while it goes: the Simulation, the records, the clocks.

    ``found_rows`` / ``found_snaps`` are the records a resume found on disk (possibly beyond its
    checkpoint): until the session has made as many again, :meth:`flush` writes them after its
    own, so a resume never shortens the records, whenever it stops.
    """

    def __init__(self, folder: RunFolder, plan: RunPlan, params: Params, *, rows=(), snaps=(), found_rows=(),
                 found_snaps=(), wall_before: float = 0.0, checkpoint_every: float = 60.0, progress: bool = False,
                 ckpt=None):
        self.folder, self.plan, self.params = folder, plan, params
        self.sim: Any = None  #: the Simulation, once prepared
        self.schedule: Schedule | None = None
        self.driver: Driver | None = None
        self.ckpt = ckpt  #: (state, meta) a resume starts from, or None
        self.wall_before = wall_before  #: wall seconds of earlier sessions of this run
        self.progress = progress
        self.started = _time.perf_counter()
        self.records = Records(folder, params.crest_x, rows, snaps, found_rows, found_snaps)
        self.checkpoints = CheckpointWriter(folder, self.records, checkpoint_every, self.wall, since=self.started)
        self.observers: list[ObserverWriter] = []

    @property
    def rows(self) -> list:
        return self.records.timeseries.made

    @property
    def found_rows(self) -> list:
        return self.records.timeseries.found

    @property
    def dirty(self) -> bool:
        return self.records.pending

    @dirty.setter
    def dirty(self, value: bool) -> None:
        self.records.dirty = bool(value)

    def wall(self) -> float:
        return self.wall_before + (_time.perf_counter() - self.started)

    def flush(self) -> None:
        self.records.flush(self.sim)

    def start(self, sim, factories: Sequence[ObserverFactory]) -> None:
        """The Simulation is built: its schedule, the observers (built now) and the driver."""
        self.sim = sim
        self.schedule = Schedule.of(self.plan, sim.dt)
        context = RunContext(self.folder.path, self.params, self.plan, sim.dt)
        for factory in factories:
            self.observers.append(ObserverWriter(factory(context)))
        progress = ProgressWriter(self.progress, self.plan.seconds, self.params.crest_x,
                                  self.params.hill.height > 0, self.plan.scenario)
        self.driver = Driver(sim, self.schedule, [*self.records.writers(), *self.observers, progress,
                                                  self.checkpoints])

    def abort(self) -> None:
        """Flush the records (up to the last event they agree with each other), then the writers'
        ``abort`` (e.g. no half movie: its frames are in snapshots.npz)."""
        try:
            self.flush()
        except Exception:  # noqa: BLE001 - the failure being reported matters more
            pass
        abort_writers(self.driver.writers if self.driver is not None else self.observers)


def _execute(session: _Session, prepare_fn, fresh: bool) -> Path:
    """Run ``prepare_fn`` then drive; mark the folder completed or failed (with the reason).

    A ConfigError while preparing a fresh run is a bad input the engine found (e.g. more spheres
    than its start lattice holds, CUDA without a GPU): the folder is removed again, as for inputs
    rejected earlier. The folder's lock is released whatever happens.
    """
    folder = session.folder
    try:
        with signals.catching():
            try:
                signals.check()  # one swallowed before (e.g. while Taichi was imported)
                prepare_fn(session)
                signals.check()  # an interrupt swallowed during start-up still counts
            except ConfigError:
                if fresh and session.sim is None:
                    folder.remove()
                else:
                    _fail(session, sys.exc_info()[1])
                raise
            except BaseException as exc:
                _fail(session, exc)
                _reraise(exc, folder)
            try:
                session.driver.run()
                session.driver.close()  # the last checkpoint, then the observers (a movie is encoded)
            except BaseException as exc:
                _fail(session, exc)
                _reraise(exc, folder)
            folder.write_manifest(status="completed", reason=None, end_time=utc_now(), wall_seconds=session.wall(),
                                  progress_time=float(session.sim.time))
    finally:
        folder.release()
    return folder.path


def _reraise(exc: BaseException, folder: RunFolder):
    if isinstance(exc, SimulationError):
        raise SimulationError(f"{exc} (run folder {folder.path} marked failed)", replica=exc.replica,
                              sphere=exc.sphere, time=exc.time) from None
    raise exc


def _fail(session: _Session, exc: BaseException) -> None:
    """Flush the records and mark the folder failed with the reason; never raises (the failure
    being reported matters more than a second one while reporting it)."""
    if isinstance(exc, KeyboardInterrupt):
        reason = f"interrupted by {signals.describe(exc)}; continue with: taichi-seg resume {session.folder.path}"
    elif isinstance(exc, TaichiSegError):
        reason = str(exc)
    else:
        reason = f"internal error: {type(exc).__name__}: {exc}"
    session.abort()
    # progress never goes back (a resume may start from an older checkpoint, or not get as far as
    # building its Simulation): the records on disk still reach what the manifest says
    t = float(session.folder.manifest.get("progress_time") or 0.0)
    if session.sim is not None:
        t = max(t, float(session.sim.time))
    try:
        session.folder.write_manifest(status="failed", reason=reason, end_time=utc_now(),
                                      wall_seconds=session.wall(), progress_time=t)
    except Exception:  # noqa: BLE001 - e.g. the disk is full: the error raised next names the file
        pass


def _manifest(plan: RunPlan, params: Params, arch: str, threads, command) -> dict:
    manifest = {
        "scenario": plan.scenario, "variant": plan.variant, "params": params.to_dict(),
        "replica_params": replica_diffs(params, None, plan.n_replicas),
        "groups": [dict(g) for g in plan.group_labels], "seeds": list(plan.seeds),
        "replicas": plan.n_replicas, "n_slots": plan.n_slots, "arch": arch,
        "precision": params.numerics.precision, "threads": threads, "mode": None, "dt": params.dt,
        "numerics_profile": params.numerics.profile, "stiffness": params.stiffness,
        "numerics": params.numerics_record(),
        "versions": versions(), "git_revision": git_revision(), "start_time": utc_now(), "end_time": None,
        "wall_seconds": 0.0, "seconds": plan.seconds, "status": "running", "reason": None,
        "crest_x": params.crest_x, "box": {"length": params.box.length, "width": params.box.width},
        "command": list(command) if command is not None else None, "plan": plan.to_dict(),
        "checkpoint": None, "progress_time": 0.0, "resumes": 0, "equilibration": None,
    }
    manifest[IDENTITY] = new_identity(manifest)
    return manifest


def run_scenario(scenario: str | Path, *, seconds: float | None = None, replicas: int | None = None,
                 seed: int = 0, variant: str | None = None, overrides: Mapping[str, Any] | None = None,
                 n_smooth: int | None = None, n_rough: int | None = None, groups: Sequence | None = None,
                 out: str | Path | None = None, base: str | Path = DEFAULT_BASE, arch: str = "cpu",
                 threads: int | None = None, mode: str = "auto", snapshot_times: Sequence[float] | None = None,
                 snapshot_every: float | None = None, sample_every: float | None = None,
                 equilibration: float | None = None, checkpoint_every: float = 60.0,
                 progress: bool = False, observers: Sequence[ObserverFactory] = (),
                 command: Sequence[str] | None = None,
                 force: bool = False) -> Path:
    """Run a scenario from start to end and return its run folder.

    Everything is validated before the folder is created (bad scenario, variant, override, counts
    that do not fit, unknown arch, CUDA without a GPU, a cost past :mod:`taichi_seg.limits`),
    so a bad input leaves nothing on disk; a bad input only the engine sees
    (a ConfigError while preparing) removes the folder again. A failure during the run (the
    engine's stability guard, Ctrl-C, SIGTERM) marks the folder ``failed`` with the reason, keeps
    every record made so far and re-raises. The folder is locked (``run.lock``) while it runs.

    Args:
        scenario: ``"c1"``, ``"c2"``, ``"c2-light"`` or a scenario TOML path.
        seconds: driven simulated time [s] (default: the scenario's).
        replicas: seeds per group (default: the scenario's); replica r has seed ``seed + r``.
        seed: seed of replica 0.
        variant: a variant of the scenario (``"no-sliding"``, ``"no-rolling-friction"``).
        overrides: dotted parameter overrides in SI units (``{"drive.amplitude": 0.02}``).
        n_smooth, n_rough: sphere counts (scenarios without groups).
        groups: replica-group sizes (ints: smooth counts, or (n_smooth, n_rough) pairs).
        out: the run folder itself (must not exist or be empty); default ``base/<name>-<stamp>``.
        base: parent of the default run folder.
        arch: "cpu", "cuda" or "auto"; threads: CPU threads (None: Taichi's default).
        mode: engine mode ("auto", "serial", "replicas", "particles").
        snapshot_times: requested snapshot times [s] (default: the scenario's).
        snapshot_every: movie-frame interval [s] (0: none).
        sample_every: timeseries interval [s].
        equilibration: frictionless settling time before t = 0 [s] (default: the scenario's).
        checkpoint_every: wall seconds between checkpoints (0: only at the end).
        progress: show a tqdm bar on stderr.
        observers: observer factories (:data:`ObserverFactory`), e.g. the movie the CLI attaches
            for ``--movie`` (``taichi_seg.render.movie_factory()``); when the scenario and
            ``snapshot_every`` set no frame interval, the smallest ``frame_every`` they carry does.
        command: argv to record in the manifest.
        force: go past the soft limits of :mod:`taichi_seg.limits` (steps, replicas, memory).

    Returns:
        The run folder (``manifest.json`` status "completed").
    """
    from ..scenarios import load_scenario

    sc = load_scenario(scenario)
    observers = list(observers)
    if not snapshot_every and not sc.snapshot_every and frame_every(observers):
        snapshot_every = frame_every(observers)
    plan = resolve(sc, variant=variant, seconds=seconds, replicas=replicas, seed=seed, n_smooth=n_smooth,
                   n_rough=n_rough, groups=groups, overrides=overrides, snapshot_times=snapshot_times,
                   snapshot_every=snapshot_every, sample_every=sample_every, equilibration=equilibration,
                   force=force)
    params = plan.params()
    arch = runtime.check_arch(arch)
    _check_run_options(checkpoint_every, threads)
    path = Path(out) if out is not None else RunFolder.default_path(Path(base), plan.scenario, plan.variant)
    folder = RunFolder.create(path, _manifest(plan, params, arch, threads, command))
    try:
        folder.acquire()
        folder.write_manifest()
    except BaseException:
        folder.remove()
        raise
    session = _Session(folder, plan, params, checkpoint_every=checkpoint_every, progress=progress)

    def prepare_fn(s: _Session) -> None:
        from ..scenarios.protocol import prepare

        prepared = prepare(plan, params, arch=arch, threads=threads, mode=mode)
        s.start(prepared.simulation, observers)
        folder.write_manifest(mode=s.sim.mode, arch=s.sim.arch, dt=s.sim.dt, equilibration={
            "seconds": plan.equilibration,
            "lattice_spacing": [float(x) for x in prepared.spacing],
            "max_overlap_after": [float(x) for x in prepared.overlap_after_equilibration],
            "kinetic_after": [float(x) for x in prepared.equilibration_kinetic]})

    return _execute(session, prepare_fn, fresh=True)


def _check_run_options(checkpoint_every, threads) -> None:
    checks.non_negative_seconds(checkpoint_every, "checkpoint_every")
    if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int) or threads < 1):
        raise ConfigError(f"threads must be a positive integer (got {threads!r})", argument="threads")


def resume_run(path: str | Path, *, checkpoint_every: float | None = None, progress: bool = False,
               observers: Sequence[ObserverFactory] = (), force: bool = False) -> Path:
    """Continue a killed, interrupted or failed run from its latest checkpoint.

    The Simulation is rebuilt from the manifest's resolved parameters, arch, threads and mode and
    loaded with the checkpoint's state; records after the checkpoint are made again (bit for bit
    the same on the CPU), and until they are, the ones on disk are kept: a resume that fails or
    is interrupted, even during its start-up, never shortens ``timeseries.csv`` or
    ``snapshots.npz`` nor resets the manifest's progress. Only the run's own parts are used (each
    record carries the run's identity, ``runfolder.new_identity``): a checkpoint of another run is
    passed over, and one line refuses the resume when no checkpoint of its own is left, when a record
    is another run's or not continuous (a row missing, repeated or off the schedule), or when the
    manifest's parameters no longer match the recorded digest. A damaged newest checkpoint
    (truncated, bit-flipped, empty, an array missing) falls back to the one before; a checkpoint
    that has seen more records than the files hold (someone shortened them) is passed over for
    one the records cover, or the run starts over from its plan (same seeds, same result). Each
    such choice is one ``taichi-seg: note:`` line on stderr and listed in the manifest's
    ``resume_notes``. A missing ``checkpoints/`` is made again (the run starts over from its plan); a
    folder written before run identities is given one, its unmarked parts taken as its own.

    Args:
        observers: observer factories, as for :func:`run_scenario` (a resumed movie starts at the
            checkpoint: the frames before it are in ``snapshots.npz``).
        force: take over a lock that cannot be checked (held from another host, or by a live PID
            that is not a taichi-seg run); a stale lock on this machine is taken over anyway.

    Raises:
        TaichiSegError: not a run folder, the run is already completed, another process is
            running it, or its records are damaged (one line naming the file).
    """
    folder = RunFolder.open(Path(path))
    m = folder.manifest
    if m["status"] == "completed":
        raise TaichiSegError(f"{folder.path}: the run is already completed")
    problem = folder.identity_problem()
    if problem:  # the manifest no longer describes the run its records come from
        raise TaichiSegError(problem)
    try:
        plan = RunPlan.from_dict(m["plan"])
        params = params_from_dict(m["params"], source=str(folder.path / MANIFEST))
    except (KeyError, TypeError) as exc:
        raise TaichiSegError(f"{folder.path / MANIFEST}: incomplete manifest ({exc})") from None
    arch, threads = m.get("arch", "cpu"), m.get("threads")
    mode = m.get("mode") or "auto"
    checkpoint_every = 60.0 if checkpoint_every is None else checkpoint_every
    _check_run_options(checkpoint_every, threads)
    observers = list(observers)
    with signals.catching():  # from here on an interrupt is never lost (Taichi's import can swallow one)
        try:
            arch = runtime.check_arch(arch)  # CUDA without a GPU: one line, nothing written
        except ConfigError as exc:  # a resume has no arch to choose: the run's is in its manifest
            if str(exc) != runtime.CUDA_UNAVAILABLE:
                raise
            raise ConfigError(f"{folder.path} runs on CUDA ({MANIFEST}: arch {arch!r}) but Taichi could not "
                              f"start on a GPU here; resume it on a machine with one") from None
        folder.acquire(force=force)
        try:
            session = _resume_session(folder, plan, params, checkpoint_every, progress)
        except BaseException:
            folder.release()
            raise
        return _execute(session, _resume_prepare(session.ckpt, plan, params, arch, threads, mode, observers),
                        fresh=False)


def _resume_prepare(ckpt, plan: RunPlan, params: Params, arch: str, threads, mode: str,
                    observers: Sequence[ObserverFactory]):
    """The start-up of a resume: the Simulation from the checkpoint ``ckpt`` (or afresh without one)."""

    def prepare_fn(s: _Session) -> None:
        from ..scenarios.protocol import new_simulation, prepare

        if ckpt is None:
            sim = prepare(plan, params, arch=arch, threads=threads, mode=mode).simulation
        else:
            state, _meta = ckpt
            sim = new_simulation(params, np.asarray(state["species"]), arch=arch, seed=plan.seeds[0],
                                 threads=threads, mode=mode)
            sim.load_state(state)
        s.start(sim, observers)

    return prepare_fn


def _resume_session(folder: RunFolder, plan: RunPlan, params: Params, checkpoint_every: float,
                    progress: bool) -> _Session:
    """Read the records, check that they are the run's own and continuous, and pick the newest of
    the run's checkpoints that they cover; nothing is written before."""
    from ..simulation import STATE_KEYS  # imports Taichi (not initialised): what a resume needs anyway

    ckpt_dir = folder.path / CHECKPOINTS
    ckpt_missing = not ckpt_dir.is_dir()
    if ckpt_missing and (ckpt_dir.exists() or ckpt_dir.is_symlink()):
        folder.checkpoint_folder()  # a file stands in its place: the one-line error naming it
    for tmp in [*folder.path.glob("*.tmp"), *(ckpt_dir.glob("*.tmp") if not ckpt_missing else ())]:
        tmp.unlink(missing_ok=True)  # half-written by a killed session; we hold the lock
    rows, snaps = folder.read_timeseries(), folder.read_snapshots()  # one line if damaged or another run's
    schedule = Schedule.of(plan, params.dt)
    _check_rows(folder.path / TIMESERIES, rows, schedule, plan.n_replicas, params.dt)
    _check_snapshots(folder.path / SNAPSHOTS, snaps, schedule)
    notes, ckpt, foreign = [], None, []
    checkpoints = folder.checkpoints()
    for path in reversed(checkpoints):
        try:
            state, meta = folder.read_checkpoint(path, STATE_KEYS)
        except TaichiSegError as exc:
            notes.append(f"{exc}; falling back to the checkpoint before it")
            continue
        if not folder.owns(meta.get(IDENTITY)):
            foreign.append(path.name)
            notes.append(f"{path.name} {folder.foreign(meta.get(IDENTITY))}; passing over it")
            continue
        if int(meta["n_rows"]) > len(rows) or int(meta["n_snapshots"]) > len(snaps):
            notes.append(f"{path.name} has seen {meta['n_rows']} rows and {meta['n_snapshots']} snapshots but "
                         f"{TIMESERIES} holds {len(rows)} and {SNAPSHOTS} {len(snaps)}; falling back to an earlier "
                         f"point the records cover")
            continue
        ckpt = (state, meta)
        break
    if checkpoints and len(foreign) == len(checkpoints):
        raise TaichiSegError(f"{ckpt_dir}: no checkpoint of this run is left ({', '.join(sorted(foreign))}: "
                             f"another run's); move them aside to start the run over from its plan")
    if ckpt is None and (checkpoints or ckpt_missing):
        why = f"{CHECKPOINTS}/ was missing (made again)" if ckpt_missing else "no usable checkpoint"
        notes.append(f"{why}: starting over from the plan (same seeds, same result); the "
                     f"{len(rows)} rows on disk are kept until they are made again")
    anatomy = _foreign_anatomy(folder)
    if anatomy:
        notes.append(anatomy)
    m, changes = folder.manifest, {}
    if folder.identity is None:  # written before run identities: adopt one
        changes[IDENTITY] = new_identity(m, adopted=True)
        notes.append(f"{MANIFEST} predates run identities: its records and checkpoints are taken as this run's "
                     f"unchecked; from now on they carry run {identity_token(changes[IDENTITY])}")
    for n in notes:
        notice(f"{folder.path}: {n}")
    wall_before = float(ckpt[1].get("wall_seconds", 0.0)) if ckpt else 0.0
    n_rows, n_snaps = (int(ckpt[1]["n_rows"]), int(ckpt[1]["n_snapshots"])) if ckpt else (0, 0)
    folder.checkpoint_folder()  # made again if it was missing
    folder.write_manifest(status="running", reason=None, end_time=None, resumes=int(m.get("resumes", 0)) + 1,
                          resume_notes=notes, **changes)
    return _Session(folder, plan, params, rows=rows[:n_rows], snaps=snaps[:n_snaps],
                    found_rows=rows, found_snaps=snaps, checkpoint_every=checkpoint_every, progress=progress,
                    wall_before=wall_before, ckpt=ckpt)


_RECOVER = "restore the file, or move it aside (resume then makes the records again)"


def _check_rows(path: Path, rows: Sequence[Sequence], schedule: Schedule, n_replicas: int, dt: float) -> None:
    """TaichiSegError naming ``path`` and the line of the first row of ``timeseries.csv`` that is not
    where the run's schedule puts it: a gap (a row missing), a repeat, a row off the schedule or
    past the end. Row i is sample i // R of replica i % R; a time is a sample's when it is within
    dt / 2 of its step (written times are exact: step x dt)."""
    steps = sorted(schedule.samples)
    index = {step: k for k, step in enumerate(steps)}
    for i, row in enumerate(rows):
        k, r = divmod(i, n_replicas)
        t, rep = float(row[0]), int(row[1])
        if k < len(steps) and abs(t - steps[k] * dt) <= 0.5 * dt and rep == r:
            continue
        step = int(round(t / dt)) if math.isfinite(t) else None
        j = (index[step] * n_replicas + rep if step in index and 0 <= rep < n_replicas
             and abs(t - step * dt) <= 0.5 * dt else None)
        if j is not None and j < i:
            what = f"a repeat of t = {_seconds(t)} s, replica {rep} (line {j + 2})"
        elif k >= len(steps):
            what = f"a row past the end of the run (t = {_seconds(t)} s, replica {rep})"
        elif j is not None:
            what = f"a gap: the row of t = {_seconds(steps[k] * dt)} s, replica {r} is missing"
        else:
            what = (f"t = {_seconds(t)} s, replica {rep} is not on this run's schedule (expected t = "
                    f"{_seconds(steps[k] * dt)} s, replica {r})")
        raise TaichiSegError(f"{path}: line {i + 2}: {what}; {_RECOVER}")


def _seconds(t: float) -> str:
    """A time for a message: to the millisecond (a sample's time is step x dt, e.g. 0.199997 s)."""
    return f"{round(t, 3):.10g}"


def _check_snapshots(path: Path, snaps: Sequence[Mapping], schedule: Schedule) -> None:
    """TaichiSegError naming ``path`` when its entries are not the run's snapshot steps in order."""
    steps = sorted(schedule.snapshots)
    for k, snap in enumerate(snaps):
        if k >= len(steps) or int(snap["step"]) != steps[k]:
            want = f"step {steps[k]}" if k < len(steps) else "none (past the end)"
            raise TaichiSegError(f"{path}: entry {k} is step {snap['step']}, not on this run's schedule "
                                 f"(expected {want}); {_RECOVER}")


def _foreign_anatomy(folder: RunFolder) -> str | None:
    """A note when ``anatomy.npz`` is another run's (the resume makes it again from its state)."""
    path = folder.path / ANATOMY
    if not path.exists():
        return None
    try:
        arrays = read_npz(path)
    except TaichiSegError:
        return None  # damaged: rewritten from the engine's state at the first flush
    token = str(arrays[IDENTITY]) if IDENTITY in arrays else None
    return None if folder.owns(token) else f"{ANATOMY} {folder.foreign(token)}; it is made again by this resume"


__all__ = ["DEFAULT_BASE", "resume_run", "run_scenario"]
