"""The files of one sweep folder (layout: :mod:`taichi_seg.sweep.core`): finished points and their
counts, written atomically through :mod:`taichi_seg.runfolder`. A leaf of the sweep package:
the run loop (``core``), the figures and the calibration read points through it.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Mapping

import numpy as np


def json_default(x):
    if isinstance(x, (np.floating, np.integer)):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    raise TypeError(type(x))


def write_json(path: Path, data) -> None:
    from ..runfolder import atomic_write_text

    atomic_write_text(path, json.dumps(data, indent=1, default=json_default, allow_nan=True) + "\n")


class SweepFolder:
    """The files of one sweep (module docstring)."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.points = self.path / "points"

    def done(self) -> set[str]:
        out = set()
        if self.points.is_dir():
            for f in self.points.glob("*.json"):
                try:
                    if json.loads(f.read_text()).get("status") == "completed" and f.with_suffix(".npz").exists():
                        out.add(f.stem)
                except (OSError, json.JSONDecodeError):
                    continue
        return out

    def read_point(self, pid: str) -> tuple[dict, dict]:
        meta = json.loads((self.points / f"{pid}.json").read_text())
        with np.load(self.points / f"{pid}.npz") as z:
            arrays = {k: z[k] for k in z.files}
        return meta, arrays

    def write_point(self, pid: str, meta: dict, arrays: Mapping[str, np.ndarray]) -> None:
        from ..runfolder import atomic_savez

        self.points.mkdir(parents=True, exist_ok=True)
        atomic_savez(self.points / f"{pid}.npz", arrays)
        write_json(self.points / f"{pid}.json", meta)  # last: its presence marks the point done


def point_curves(folder: SweepFolder, pid: str) -> dict:
    """time (T,), fractions left (S, 2, T) of one finished point."""
    _, a = folder.read_point(pid)
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = a["n_left"] / a["n0"][:, :, None]
    return {"time": a["time"], "fraction": frac, "n_left": a["n_left"], "n0": a["n0"]}


__all__ = ["SweepFolder", "json_default", "point_curves", "write_json"]
