"""Compatibility names for the run driver, which lives in :mod:`taichi_seg.run` now.

``taichi_seg.recording.run_scenario``, ``resume_run``, ``summarize`` and the observer types are
the programmatic entry points of docs/CONTRACT.md; the CLI and ``reproduce`` look them up here at
call time, so a caller (or a test) that replaces one here replaces it for them.
"""

from __future__ import annotations

from .run.schedule import TRIGGERS, Schedule
from .run.session import DEFAULT_BASE, _manifest, _resume_session, _Session, resume_run, run_scenario
from .run.summary import summarize
from .run.writers import HEARTBEAT_EVERY, Observer, ObserverFactory, RunContext, _Progress, progress_wanted

__all__ = ["DEFAULT_BASE", "HEARTBEAT_EVERY", "TRIGGERS", "Observer", "ObserverFactory", "RunContext", "Schedule",
           "_Progress", "_Session", "_manifest", "_resume_session", "progress_wanted", "resume_run", "run_scenario",
           "summarize"]
