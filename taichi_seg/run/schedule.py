"""The schedule of a run: the time steps at which something happens, and who is told.

A run stops at its events only: the timeseries samples, the requested snapshots, the movie
frames and the end (``stop``). Each event is a whole time step, so a resumed run stops at the
steps an uninterrupted one stops at. A writer names one of :data:`TRIGGERS`; the driver
(:mod:`taichi_seg.run.driver`) hands it the state at exactly those steps. Checkpoints and
heartbeats are placed by the wall clock, at the events ("events": every stop after the start).

Two rules place the events: :meth:`Schedule.of` (a recorded run: event k of an interval T at the
step nearest k T) and :meth:`Schedule.periodic` (a sweep batch: every ``round(T / dt)`` steps and
the end, as :meth:`taichi_seg.Simulation.run` counts them). They differ by a step now and then, so
each caller keeps its own rule and its records stay what they were.
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, field

from ..errors import ConfigError

#: When a writer is shown the state: every movie frame (``snapshot_every``), every snapshot,
#: every timeseries sample, or every event after the start (checkpoints, heartbeats, progress).
TRIGGERS = ("frames", "snapshots", "samples", "events")


@dataclass
class Schedule:
    """The events of a run on whole time steps: samples, snapshots, movie frames, the end.

    Steps count from the start of driving (the Simulation's ``step_count``), and ``total`` is the
    stop step. With :meth:`of`, event k of an interval T falls on step ``round(k T / dt)``, the step
    nearest its nominal time, so the last sample of a run whose length is a multiple of T is the
    end itself.
    """

    total: int  #: steps of the driven run (the stop step)
    samples: frozenset  #: steps of the timeseries samples (with 0 and the end)
    snapshots: frozenset  #: steps of requested snapshots and movie frames (with 0 and the end)
    frames: frozenset  #: steps of movie frames
    events: tuple  #: every event step after 0, sorted
    _by_trigger: dict = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        self._by_trigger = {"frames": self.frames, "snapshots": self.snapshots, "samples": self.samples,
                            "events": frozenset(self.events)}

    @staticmethod
    def _every(interval: float, seconds: float, dt: float, total: int) -> set:
        if interval <= 0:
            return set()
        count = int(math.floor(seconds / interval + 1e-9))
        return {min(total, int(round(k * interval / dt))) for k in range(count + 1)}

    @classmethod
    def of(cls, plan, dt: float) -> "Schedule":
        """A recorded run's schedule: ``plan`` (a RunPlan: ``seconds``, ``sample_every``,
        ``snapshot_every``, ``snapshot_times`` [s]) at the time step ``dt`` [s]."""
        total = max(1, int(round(plan.seconds / dt)))
        samples = cls._every(plan.sample_every, plan.seconds, dt, total) | {0, total}
        frames = cls._every(plan.snapshot_every, plan.seconds, dt, total)
        snapshots = {0, total} | {min(total, int(round(t / dt))) for t in plan.snapshot_times} | frames
        events = tuple(sorted((samples | snapshots) - {0}))
        return cls(total, frozenset(samples), frozenset(snapshots), frozenset(frames), events)

    @classmethod
    def periodic(cls, seconds: float, every: float | None, dt: float, start: bool = True) -> "Schedule":
        """Samples every ``round(every / dt)`` steps and at the end (``every`` None: at the end
        only) over ``round(seconds / dt)`` steps, as :meth:`taichi_seg.Simulation.run` places its
        callbacks; with ``start``, a sample at step 0 too. No snapshots, no frames.

        Raises:
            ConfigError: ``seconds`` negative or not finite.
        """
        if not (seconds >= 0 and math.isfinite(seconds)):
            raise ConfigError(f"seconds must be a non-negative number (got {seconds})")
        total = int(round(seconds / dt))
        stride = total if not every else max(1, int(round(every / dt)))
        steps = set(range(stride, total, stride)) | ({total} if total > 0 else set())
        samples = steps | ({0} if start else set())
        return cls(total, frozenset(samples), frozenset(), frozenset(), tuple(sorted(steps)))

    def is_snapshot(self, step: int) -> bool:
        return step in self.snapshots

    def fires(self, trigger: str | None, step: int) -> bool:
        """Whether a writer with ``trigger`` (:data:`TRIGGERS`; None: never) sees ``step``."""
        return trigger is not None and step in self._by_trigger[trigger]

    def next_event(self, step: int) -> int:
        """The first event step after ``step``."""
        return self.events[bisect.bisect_right(self.events, step)]


def check_trigger(writer) -> str | None:
    """The ``trigger`` of ``writer`` (default "frames", as for the observers of earlier versions).

    Raises:
        ConfigError: a trigger not in :data:`TRIGGERS`.
    """
    trigger = getattr(writer, "trigger", "frames")
    if trigger is not None and trigger not in TRIGGERS:
        raise ConfigError(f"observer trigger {trigger!r} is not one of {', '.join(TRIGGERS)}")
    return trigger


__all__ = ["TRIGGERS", "Schedule", "check_trigger"]
