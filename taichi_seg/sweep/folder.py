"""The files of one sweep folder (layout: :mod:`taichi_seg.sweep.core`): finished points and their
counts, written atomically as strict JSON through :mod:`taichi_seg.runfolder` (a number that is
not finite, such as the fit of a point whose light spheres never left, is written null and read
back as NaN). A leaf of the sweep package: the run loop (``core``), the figures and the
calibration read points through it.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Callable, Mapping

import numpy as np

from ..errors import TaichiSegError
from ..runfolder import atomic_savez, read_npz, write_json


def read_manifest(path: Path) -> dict:
    """``sweep.json`` of an existing sweep folder; TaichiSegError (one line) naming it when it
    is damaged or not a sweep's."""
    try:
        data = json.loads(Path(path).read_text())
    except (OSError, ValueError) as exc:
        raise TaichiSegError(f"{path}: unreadable sweep manifest ({exc}); move it aside or use another "
                             f"`out`", arguments=("out",)) from None
    if not isinstance(data, dict) or not isinstance(data.get("run_settings"), dict):
        raise TaichiSegError(f"{path}: not a taichi-seg sweep manifest; move it aside or use another `out`",
                             arguments=("out",))
    return data


#: The sweep's manifest: its spec, provenance, status and the points of its grid.
MANIFEST = "sweep.json"


class SweepFolder:
    """The files of one sweep (module docstring)."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.points = self.path / "points"
        self.manifest_path = self.path / MANIFEST

    def read_manifest(self) -> dict:
        """``sweep.json`` (:func:`read_manifest`)."""
        return read_manifest(self.manifest_path)

    def write_manifest(self, manifest: Mapping) -> None:
        """Replace ``sweep.json`` atomically (strict JSON, :func:`taichi_seg.runfolder.write_json`)."""
        write_json(self.manifest_path, manifest)

    def update_manifest(self, **changes) -> None:
        """Read ``sweep.json``, apply ``changes`` and write it back atomically."""
        manifest = self.read_manifest()
        manifest.update(changes)
        self.write_manifest(manifest)

    def done(self, note: Callable[[str], None] | None = None) -> set[str]:
        """Ids of the finished points whose files both read; a damaged one (truncated, not JSON,
        not a zip) is not finished, so it runs again, and ``note`` is told which file it was."""
        out = set()
        if self.points.is_dir():
            for f in sorted(self.points.glob("*.json")):
                try:
                    meta = json.loads(f.read_text())
                    if not isinstance(meta, dict) or meta.get("status") != "completed" \
                            or not f.with_suffix(".npz").exists():
                        continue
                    self.read_point(f.stem)
                except (OSError, ValueError, TaichiSegError) as exc:
                    if note is not None:
                        note(f"{exc}; the point runs again")
                    continue
                out.add(f.stem)
        return out

    def read_point(self, pid: str) -> tuple[dict, dict]:
        """(meta, arrays) of a finished point; TaichiSegError (one line) naming a damaged file."""
        path = self.points / f"{pid}.json"
        try:
            meta = json.loads(path.read_text())
        except (OSError, ValueError) as exc:
            raise TaichiSegError(f"{path}: unreadable point record ({exc})") from None
        if not isinstance(meta, dict) or not isinstance(meta.get("row"), dict):
            raise TaichiSegError(f"{path}: not a sweep point record")
        meta["row"] = {k: math.nan if v is None else v for k, v in meta["row"].items()}  # null: not finite
        return meta, read_npz(self.points / f"{pid}.npz", ("time", "n_left", "n0"))

    def write_point(self, pid: str, meta: dict, arrays: Mapping[str, np.ndarray]) -> None:
        self.points.mkdir(parents=True, exist_ok=True)
        atomic_savez(self.points / f"{pid}.npz", arrays)
        write_json(self.points / f"{pid}.json", meta)  # last: its presence marks the point done


def point_curves(folder: SweepFolder, pid: str) -> dict:
    """time (T,), fractions left (S, 2, T) of one finished point."""
    _, a = folder.read_point(pid)
    with np.errstate(invalid="ignore", divide="ignore"):
        frac = a["n_left"] / a["n0"][:, :, None]
    return {"time": a["time"], "fraction": frac, "n_left": a["n_left"], "n0": a["n0"]}


__all__ = ["MANIFEST", "SweepFolder", "point_curves", "read_manifest"]
