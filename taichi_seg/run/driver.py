"""The run driver: the one loop that advances a Simulation through its schedule.

:class:`Driver` steps the Simulation from its ``step_count`` to the next event of its
:class:`~taichi_seg.run.schedule.Schedule`, hands the state to the attached writers
(:mod:`taichi_seg.run.writers`) whose trigger fires there, and checks for a signal that arrived and
may have been swallowed (:func:`taichi_seg.signals.check`), until the stop step. At each stop the
writers of the state itself (samples, snapshots, frames) come first, then the signal check, then
the writers of every event (progress, checkpoints, heartbeats): a state reached is recorded, and a
checkpoint is never written past a pending signal. A recorded run (:mod:`taichi_seg.run.session`),
a sweep batch (:mod:`taichi_seg.sweep.batch`) and the lone-sphere threshold
(:mod:`taichi_seg.sweep.threshold`) all run here; the steps taken are the schedule's, so the same
schedule gives the same records, bit for bit on the CPU.
"""

from __future__ import annotations

from typing import Sequence

from .. import signals
from .schedule import Schedule, check_trigger
from .writers import Event, Writer


class Driver:
    """Advance ``sim`` through ``schedule``, showing ``writers`` (in order) the state at their triggers.

    Args:
        sim: a :class:`taichi_seg.Simulation` (or anything with ``step(n)``, ``step_count``,
            ``time``, ``dt`` and ``snapshot()``); its ``step_count`` is the schedule's step.
        schedule: the events (:class:`Schedule`).
        writers: objects with the hooks of :class:`~taichi_seg.run.writers.Writer`.
    """

    def __init__(self, sim, schedule: Schedule, writers: Sequence[Writer] = ()):
        self.sim = sim
        self.schedule = schedule
        self.writers = list(writers)
        for w in self.writers:
            check_trigger(w)
        self._state = [w for w in self.writers if getattr(w, "trigger", None) != "events"]
        self._events = [w for w in self.writers if getattr(w, "trigger", None) == "events"]

    def run(self) -> None:
        """Step to the end of the schedule; the writers see step 0 too when the run starts there.

        Raises:
            SimulationError: the engine's guard (the writers have seen the events before it).
            KeyboardInterrupt: a signal (:class:`~taichi_seg.errors.Terminated` for SIGTERM, SIGHUP).
        """
        sim, schedule = self.sim, self.schedule
        step = int(sim.step_count)
        first = Event(sim, step, schedule.total)
        for w in self.writers:
            w.start(first)
        if step == 0:
            self._stop(first)
        while step < schedule.total:
            nxt = schedule.next_event(step)
            sim.step(nxt - step)
            step = nxt
            self._stop(Event(sim, step, schedule.total))

    def _stop(self, event: Event) -> None:
        fires = self.schedule.fires
        for w in self._state:
            if fires(w.trigger, event.step):
                w.write(event)
        signals.check()
        for w in self._events:
            if fires("events", event.step):
                w.write(event)

    def close(self) -> None:
        """The run reached its end: a last signal check, then each writer's ``close`` in reverse
        order of attachment (a checkpoint attached last is on disk before a movie is encoded)."""
        signals.check()
        event = Event(self.sim, int(self.sim.step_count), self.schedule.total)
        for w in reversed(self.writers):
            w.close(event)

    def abort(self) -> None:
        """The run failed or was interrupted: each writer's ``abort`` (:func:`abort_writers`)."""
        abort_writers(self.writers)


def abort_writers(writers: Sequence[Writer]) -> None:
    """Each writer's ``abort``; an error in one is ignored (the failure being reported matters more)."""
    for w in writers:
        try:
            w.abort()
        except Exception:  # noqa: BLE001 - the failure being reported matters more
            pass


__all__ = ["Driver", "abort_writers"]
