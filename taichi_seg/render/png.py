"""PNG files and the image I/O the movies share (imageio), written atomically.

A leaf of :mod:`taichi_seg.render`: the renderer (``Renderer.save_png``) and the movie writers
both use it, so neither imports the other for it.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np


def _imageio():
    import imageio.v2 as iio

    return iio


def _partial_name(path: Path, suffix: str) -> Path:
    return path.with_name(f".{path.stem}.partial-{os.getpid()}{suffix}")


def write_png(path, image: np.ndarray) -> Path:
    """Write (H, W, 3) uint8 ``image`` as a PNG at ``path`` atomically; returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = _partial_name(path, ".png")
    try:
        _imageio().imwrite(tmp, image, compress_level=1)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
