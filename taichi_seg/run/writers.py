"""Writers: the objects a caller attaches to the run driver, each shown the state at its trigger.

As HOOMD-blue's writers: the driver (:mod:`taichi_seg.run.driver`) owns the loop, a writer owns one
record. Each has a ``trigger`` (:data:`taichi_seg.run.schedule.TRIGGERS`, or None: never shown an
event) and the hooks ``start(event)`` (the driver begins), ``write(event)`` (at its trigger),
``close(event)`` (the run reached its end; in reverse order of attachment, so the checkpoint
attached last is written first) and ``abort()`` (the run failed or was interrupted).

The run folder's records (format: :mod:`taichi_seg.runfolder`): :class:`TimeseriesWriter`,
:class:`SnapshotWriter` and :class:`AnatomyWriter`, grouped in :class:`Records` and written to disk
together at each :meth:`Records.flush`; :class:`CheckpointWriter` flushes them and writes a
checkpoint every ``every`` wall seconds (a heartbeat otherwise) and at the end. Beside them: the
movie and other observers (:class:`ObserverWriter`: snapshots only, never the Simulation),
the progress bar (:class:`ProgressWriter`) and, for sweeps, :class:`CountsWriter` (spheres
left of the crest at each sample).
"""

from __future__ import annotations

import sys
import time as _time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable, Mapping, Protocol, Sequence

import numpy as np

from .. import signals
from ..params import Params
from ..runfolder import CHECKPOINTS, SNAPSHOT_FIELDS, RunFolder, notice, snapshot_record, timeseries_rows
from ..snapshot import Snapshot
from .schedule import check_trigger

#: Wall seconds between heartbeats (``manifest.json`` "heartbeat") while a run goes.
HEARTBEAT_EVERY = 30.0


class Event:
    """The state at one stop of the driver: the step, the time and a snapshot made on first use
    (shared by every writer of the stop)."""

    def __init__(self, sim, step: int, total: int):
        self.sim = sim  #: the Simulation: for the run's own records (checkpoint, anatomy) only
        self.step = int(step)  #: the step [time steps since the start of driving]
        self.total = int(total)  #: the stop step of the run
        self._snapshot: Snapshot | None = None

    @property
    def time(self) -> float:
        """Simulated time now [s]."""
        return self.sim.time

    @property
    def final(self) -> bool:
        """Whether this is the run's last step."""
        return self.step >= self.total

    @property
    def made_snapshot(self) -> Snapshot | None:
        """The snapshot if a writer of this stop made one, else None (for displays that need none)."""
        return self._snapshot

    def snapshot(self) -> Snapshot:
        """``sim.snapshot()`` now, made once per stop."""
        if self._snapshot is None:
            self._snapshot = self.sim.snapshot()
        return self._snapshot


class Writer:
    """A writer's hooks (module docstring); every hook does nothing unless overridden."""

    trigger: str | None = None

    def start(self, event: Event) -> None:
        pass

    def write(self, event: Event) -> None:
        pass

    def close(self, event: Event) -> None:
        pass

    def abort(self) -> None:
        pass


# ---- observers (the movie) ------------------------------------------------------------------------
@dataclass(frozen=True)
class RunContext:
    """What an observer factory is told about the run it will observe."""

    folder: Path  #: the run folder
    params: Params  #: the run's resolved parameters (replica 0)
    plan: Any  #: the resolved RunPlan (``snapshot_every`` [s], ``seconds`` [s], ...)
    dt: float  #: the time step [s]


class Observer(Protocol):
    """A writer from outside the package (HOOMD's writers with triggers): shown snapshots, never the
    Simulation, so it cannot change the run. ``trigger`` (one of :data:`TRIGGERS`, default
    "frames") says when; :meth:`close` is called when the run completes, :meth:`abort` when it
    fails or is interrupted."""

    def __call__(self, snapshot: Snapshot) -> None: ...

    def close(self) -> Any: ...

    def abort(self) -> None: ...


#: ``factory(context) -> Observer``, called once the Simulation exists (by a run and by each
#: resume). A factory may carry ``frame_every`` [s]: the frame interval it needs when the
#: scenario sets none (a movie: 1 s).
ObserverFactory = Callable[[RunContext], Observer]


def frame_every(factories: Sequence[ObserverFactory]) -> float | None:
    """The smallest ``frame_every`` [s] the factories carry, or None."""
    wanted = [float(f.frame_every) for f in factories if getattr(f, "frame_every", None)]
    return min(wanted) if wanted else None


class ObserverWriter(Writer):
    """An :class:`Observer` attached to the driver: shown the snapshot at its trigger."""

    def __init__(self, observer: Observer):
        self.observer = observer
        self.trigger = check_trigger(observer)

    def write(self, event: Event) -> None:
        self.observer(event.snapshot())

    def close(self, event: Event) -> None:
        self.observer.close()

    def abort(self) -> None:
        self.observer.abort()


# ---- the run folder's records ---------------------------------------------------------------------
class _RecordList(Writer):
    """Records made by this session (``made``) and those a resume found on disk (``found``):
    until the session has made as many again, the file keeps the found ones after its own, so a
    resume never shortens a record, whenever it stops."""

    def __init__(self, folder: RunFolder, made: list | None = None, found: list | None = None):
        self.folder = folder
        self.made = list(made or [])
        self.found = list(found or [])
        self.dirty = False  #: made since the last flush

    def _add(self, entries: list) -> None:
        start = len(self.made)
        self.made.extend(entries)
        if len(self.found) > start:
            self.found = self._agree(start)
        self.dirty = True

    def _agree(self, start: int) -> list:
        """Drop the records found on disk from the first one the session made differently."""
        for k in range(start, min(len(self.made), len(self.found))):
            if not self.same(self.made[k], self.found[k]):
                notice(f"{self.folder.path}: records made again from the checkpoint differ from those on disk "
                       f"from entry {k} on (another machine or build?); keeping the new ones")
                return []
        return self.found

    def kept(self) -> list:
        """What the file holds: the records made, then the found ones past them."""
        return self.made + self.found[len(self.made):]

    @staticmethod
    def same(a, b) -> bool:
        return a == b


class TimeseriesWriter(_RecordList):
    """``timeseries.csv``: one row per sample and replica (counts left of ``crest_x`` [m], energies)."""

    trigger = "samples"

    def __init__(self, folder: RunFolder, crest_x: float, made=None, found=None):
        super().__init__(folder, made, found)
        self.crest_x = crest_x

    def write(self, event: Event) -> None:
        self._add(timeseries_rows(event.snapshot(), self.crest_x))

    def flush(self, sim) -> None:
        self.folder.write_timeseries(self.kept())


class SnapshotWriter(_RecordList):
    """``snapshots.npz``: the state at every requested snapshot and movie frame."""

    trigger = "snapshots"

    def write(self, event: Event) -> None:
        self._add([snapshot_record(event.snapshot())])

    def flush(self, sim) -> None:
        self.folder.write_snapshots(self.kept())

    @staticmethod
    def same(a: Mapping, b: Mapping) -> bool:
        return a["step"] == b["step"] and all(np.array_equal(a[k], b[k]) for k in SNAPSHOT_FIELDS)


class AnatomyWriter(Writer):
    """``anatomy.npz``: the engine's cumulative escape anatomy (MODEL.md §13), rewritten at each flush."""

    def __init__(self, folder: RunFolder):
        self.folder = folder

    def flush(self, sim) -> None:
        if sim is not None:
            self.folder.write_anatomy(sim.anatomy())


class Records:
    """The records of a run folder, written together so that they agree with each other."""

    def __init__(self, folder: RunFolder, crest_x: float, rows=(), snaps=(), found_rows=(), found_snaps=()):
        self.timeseries = TimeseriesWriter(folder, crest_x, rows, found_rows)
        self.snapshots = SnapshotWriter(folder, snaps, found_snaps)
        self.anatomy = AnatomyWriter(folder)
        self.dirty = False  #: set to write at the next flush even if nothing new was made

    def writers(self) -> list[Writer]:
        """The writers to attach to the driver (the anatomy is written at each flush)."""
        return [self.timeseries, self.snapshots]

    @property
    def pending(self) -> bool:
        return self.dirty or self.timeseries.dirty or self.snapshots.dirty

    def flush(self, sim) -> None:
        """Write all three records if anything was made since the last flush."""
        if not self.pending:
            return
        for w in (self.timeseries, self.snapshots, self.anatomy):
            w.flush(sim)
        self.dirty = self.timeseries.dirty = self.snapshots.dirty = False


class CheckpointWriter(Writer):
    """Checkpoints (the engine's full state plus how far the records had got) every ``every``
    wall seconds (0: only at the end) and at the end, with the records flushed first; a heartbeat
    in the manifest at the other events, about every :data:`HEARTBEAT_EVERY` s. Its clocks run
    from ``since`` (perf_counter seconds: when the session began)."""

    trigger = "events"

    def __init__(self, folder: RunFolder, records: Records, every: float, wall: Callable[[], float],
                 since: float):
        self.folder, self.records, self.every, self.wall = folder, records, every, wall
        self.last_checkpoint = self.last_heartbeat = since

    def write(self, event: Event) -> None:
        if self.every > 0 and not event.final and _time.perf_counter() - self.last_checkpoint >= self.every:
            self.checkpoint(event.sim)
        else:
            self.heartbeat()

    def close(self, event: Event) -> None:
        self.checkpoint(event.sim)

    def checkpoint(self, sim) -> None:
        with signals.deferred():  # a signal now is acted on once the checkpoint is on disk
            self._checkpoint(sim)

    def _checkpoint(self, sim) -> None:
        self.records.dirty = True
        self.records.flush(sim)
        meta = {"step": int(sim.step_count), "time": float(sim.time), "n_rows": len(self.records.timeseries.made),
                "n_snapshots": len(self.records.snapshots.made), "wall_seconds": self.wall()}
        path = self.folder.write_checkpoint(sim.get_state(), meta)
        extra = {}
        lifts = sim.load_lifts()
        if lifts is not None:  # contact.vertical_friction (MODEL.md 4.3): per replica, since driving began
            extra["load_lifts"] = [int(n) for n in lifts]
        self.folder.write_manifest(checkpoint=f"{CHECKPOINTS}/{path.name}", progress_time=float(sim.time),
                                   wall_seconds=self.wall(), **extra)
        self.last_checkpoint = self.last_heartbeat = _time.perf_counter()

    def heartbeat(self) -> None:
        if _time.perf_counter() - self.last_heartbeat >= HEARTBEAT_EVERY:
            self.folder.write_manifest(wall_seconds=self.wall())
            self.last_heartbeat = _time.perf_counter()


# ---- progress ---------------------------------------------------------------------------------------
class _Progress:
    """tqdm bar over simulated time: fraction, sim-s per wall-s, ETA, live counts left of the crest."""

    def __init__(self, enabled: bool, total: float, initial: float, show_counts: bool, label: str):
        self.bar = None
        self.show_counts = show_counts
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(total=total, initial=initial, unit="sim-s", desc=label, dynamic_ncols=True,
                            file=sys.stderr, bar_format="{desc}: {percentage:3.0f}%|{bar}| {n:.1f}/{total:.1f} "
                            "sim-s [{elapsed}<{remaining}, {rate_fmt}{postfix}]")

    def update(self, t: float, snap: Snapshot | None, crest_x: float) -> None:
        if self.bar is None:
            return
        if snap is not None and self.show_counts:
            c = snap.count_left_of(crest_x).mean(axis=0)
            self.bar.set_postfix_str(f"left of crest: smooth {c[0]:.1f}, rough {c[1]:.1f}", refresh=False)
        self.bar.update(t - self.bar.n)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def progress_wanted(quiet: bool) -> bool:
    """A bar unless ``quiet`` or stderr is not a terminal."""
    return not quiet and sys.stderr.isatty()


class ProgressWriter(Writer):
    """The tqdm bar on stderr (when ``enabled``): simulated time of ``seconds`` [s], with the counts
    left of ``crest_x`` [m] at the samples and snapshots when ``show_counts``."""

    trigger = "events"

    def __init__(self, enabled: bool, seconds: float, crest_x: float, show_counts: bool, label: str):
        self.enabled, self.seconds, self.crest_x, self.show_counts, self.label = \
            enabled, seconds, crest_x, show_counts, label
        self.bar = _Progress(False, 0.0, 0.0, False, label)

    def start(self, event: Event) -> None:
        self.bar = _Progress(self.enabled, self.seconds, float(event.time), self.show_counts, self.label)
        if event.step == 0:
            self.write(event)

    def write(self, event: Event) -> None:
        self.bar.update(event.step * event.sim.dt, event.made_snapshot, self.crest_x)

    def close(self, event: Event) -> None:
        self.bar.close()

    def abort(self) -> None:
        self.bar.close()


# ---- sweeps ---------------------------------------------------------------------------------------------
class CountsWriter(Writer):
    """Spheres of each species left of ``crest_x`` [m] at every sample: ``times`` [s] and ``counts``
    ((R, 2) per sample), ``n0`` ((R, 2) spheres of each species, from the first sample) and the wall
    clock and step of the first sample after the start (``steady``: kernel compilation is behind it)."""

    trigger = "samples"

    def __init__(self, crest_x: float):
        self.crest_x = crest_x
        self.times: list[float] = []
        self.counts: list[np.ndarray] = []
        self.n0: list[list[int]] | None = None
        self.steady: dict = {}

    def write(self, event: Event) -> None:
        snap = event.snapshot()
        if self.n0 is None:
            self.n0 = [[int((row == s).sum()) for s in (0, 1)] for row in snap.species]
        self.times.append(event.time)
        self.counts.append(snap.count_left_of(self.crest_x))
        if event.step > 0 and not self.steady:
            self.steady.update(wall=_time.perf_counter(), step=event.sim.step_count)


__all__ = ["HEARTBEAT_EVERY", "AnatomyWriter", "CheckpointWriter", "CountsWriter", "Event", "Observer",
           "ObserverFactory", "ObserverWriter", "ProgressWriter", "Records", "RunContext", "SnapshotWriter",
           "TimeseriesWriter", "Writer", "frame_every", "progress_wanted"]
