"""``taichi-seg info``: a few lines describing a run folder (read through :mod:`taichi_seg.runfolder`)."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from ..errors import TaichiSegError
from ..runfolder import MANIFEST, RunFolder, RunLock, _ago


def summarize(path: str | Path) -> str:
    """A few lines describing a run folder (for ``taichi-seg info``)."""
    folder = RunFolder.open(Path(path))
    m = folder.manifest
    mpath = folder.path / MANIFEST

    def number(key: str, default=None) -> float:
        value = m.get(key, default)
        value = default if value is None else value
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise TaichiSegError(f"{mpath}: '{key}' must be a number (got {value!r})")
        return float(value)

    try:
        lines = [f"run folder   {folder.path}",
                 f"scenario     {m['scenario']}" + (f" (variant {m['variant']})" if m.get("variant") else ""),
                 f"status       {_status(folder)}",
                 f"simulated    {number('progress_time', 0.0):.2f} of {number('seconds'):.2f} s",
                 f"replicas     {m['replicas']} x {m['n_slots']} slots, seeds {_ranges(m['seeds'])}",
                 f"engine       {m.get('arch')} / {m.get('precision')} / mode {m.get('mode')}, "
                 f"dt {number('dt', 0.0):.3g} s",
                 f"wall time    {number('wall_seconds', 0.0):.1f} s, started {m.get('start_time')}"
                 + (f", ended {m['end_time']}" if m.get("end_time") else ""),
                 f"revision     {m.get('git_revision')}",
                 f"identity     {_identity_line(folder)}"]
        groups = m.get("groups") or []
        if any(groups):
            sizes = sorted({g.get("n0") for g in groups if g})
            lines.append(f"groups       N0 = {', '.join(str(s) for s in sizes)}")
    except (KeyError, TypeError, ValueError, AttributeError) as exc:  # a field missing or of another type
        raise TaichiSegError(f"{mpath}: not what a run manifest holds ({type(exc).__name__}: {exc})") from None
    rows = folder.read_timeseries()
    if rows:
        t_end = rows[-1][0]
        last = [r for r in rows if r[0] == t_end]
        first = [r for r in rows if r[0] == rows[0][0]]
        lines.append(f"left of crest at t = {rows[0][0]:.1f} s: smooth {np.mean([r[2] for r in first]):.1f}, "
                     f"rough {np.mean([r[3] for r in first]):.1f}; at t = {t_end:.1f} s: smooth "
                     f"{np.mean([r[2] for r in last]):.1f}, rough {np.mean([r[3] for r in last]):.1f} (replica mean)")
    if folder.has_snapshots():
        times = folder.snapshot_arrays(("time",))["time"]
        lines.append(f"snapshots    {len(times)} at t = {_times(times)} s")
    ckpts = folder.checkpoints()
    lines.append(f"checkpoints  {len(ckpts)}" + (f", latest {ckpts[-1].name}" if ckpts else ""))
    return "\n".join(lines)


def _identity_line(folder: RunFolder) -> str:
    ident = folder.identity
    if ident is None:
        return "none (written before run identities)"
    line = f"run {folder.token}" + (f" (adopted {ident['adopted']})" if ident.get("adopted") else "")
    changed = folder.changed_keys()
    return line + (f"; the manifest's {', '.join(changed)} changed since the run began" if changed else "")


def _status(folder: RunFolder) -> str:
    """The manifest's status, and for a "running" one whether a process still runs it."""
    m = folder.manifest
    status = f"{m['status']}" + (f": {m['reason']}" if m.get("reason") else "")
    if m["status"] != "running" and RunLock.read(folder.path) is None:
        return status
    state, info = RunLock.state(folder.path)
    beat = f"last heartbeat {_ago(m.get('heartbeat'))}"
    resume = f"continue with: taichi-seg resume {folder.path}"
    if state == "running":
        return f"running (pid {info['pid']}, {beat})"
    if state == "elsewhere":
        return (f"running on host {info.get('host')} (pid {info.get('pid')}, {beat}; cannot be checked from "
                f"here; if it is gone: taichi-seg resume --force {folder.path})")
    if state == "stale":
        return f"stale: the process is gone (pid {info.get('pid')}, {beat}); {resume}"
    return f"stale: no process holds the run ({beat}); {resume}"


def _ranges(seeds: Sequence[int]) -> str:
    seeds = list(seeds)
    if seeds and seeds == list(range(seeds[0], seeds[0] + len(seeds))) and len(seeds) > 2:
        return f"{seeds[0]}..{seeds[-1]}"
    return ", ".join(str(s) for s in seeds)


def _times(times: np.ndarray) -> str:
    if len(times) <= 8:
        return ", ".join(f"{t:g}" for t in times)
    return ", ".join(f"{t:g}" for t in times[:4]) + ", ..., " + ", ".join(f"{t:g}" for t in times[-2:])


__all__ = ["summarize"]
