"""Frames and movies: PNG sequences, MP4 (imageio-ffmpeg, h264) and GIF, written atomically.

:class:`MovieWriter` collects images into a temporary file (or folder) next to the target and
renames it into place on :meth:`~MovieWriter.close`, so a reader never sees half a movie; on an
error the temporary is removed. :class:`MovieObserver` renders each snapshot it is handed and
appends it to an open writer, so a run can film itself as it goes (``sim.run(seconds,
callback=observer, every=1 / fps)``). :func:`render_run` films a finished (or running) run folder
from its ``snapshots.npz`` (format in docs/CONTRACT.md).
"""

from __future__ import annotations

import math
import os
import shutil
import sys
import warnings
from pathlib import Path

import numpy as np

from ..errors import TaichiSegError
from ..runfolder import load_run  # noqa: F401  (public here too: taichi_seg.render.load_run)
from .png import _imageio, _partial_name, write_png  # noqa: F401  (write_png: public here too)

FORMATS = ("mp4", "gif", "frames")


def default_output(run_dir, fmt: str, replica: int = 0) -> Path:
    """``RUN/movie.mp4``, ``RUN/movie.gif`` or ``RUN/frames`` (``-r<replica>`` for replicas > 0)."""
    tag = "" if replica == 0 else f"-r{replica}"
    run_dir = Path(run_dir)
    return run_dir / f"frames{tag}" if fmt == "frames" else run_dir / f"movie{tag}.{fmt}"


#: Colours of a GIF's one palette (taken from its first frame).
GIF_COLOURS = 48


class _GifWriter:
    """GIF frames on one palette (median cut of the first frame), mapped without dithering.

    The scenes are flat plate + shaded discs + text: a few dozen colours. Per-frame adaptive
    palettes with dithering (Pillow's default) speckle the plate and make every frame differ
    everywhere, which LZW compresses badly; one shared, undithered palette keeps the colours
    steady from frame to frame and the files smaller (C1, 2000 spheres, 38 frames at 640 px:
    5.6 MB with Pillow's default, 3.6 MB with 64 shared colours).
    """

    def __init__(self, path: Path, duration_ms: int):
        self.path, self.duration_ms = path, int(duration_ms)
        self.frames: list = []
        self.palette = None

    def append_data(self, image: np.ndarray) -> None:
        from PIL import Image

        rgb = np.ascontiguousarray(image[..., :3])
        img = Image.fromarray(rgb, "RGB")
        if self.palette is None:
            # median cut over the frame's distinct colours weighted by sqrt(pixel count), so that
            # thin features (the crest line, text, highlights) keep a palette entry next to the plate
            colours, counts = np.unique(rgb.reshape(-1, 3), axis=0, return_counts=True)
            sample = np.repeat(colours, np.ceil(np.sqrt(counts)).astype(np.int64), axis=0)
            self.palette = Image.fromarray(sample[None], "RGB").quantize(
                colors=GIF_COLOURS, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
        self.frames.append(img.quantize(palette=self.palette, dither=Image.Dither.NONE))

    def close(self) -> None:
        if self.frames:
            self.frames[0].save(self.path, format="GIF", save_all=True, append_images=self.frames[1:],
                                duration=self.duration_ms, loop=0)
        self.frames = []


class MovieWriter:
    """Append (H, W, 3) uint8 images; the output appears under its final name only on close.

    Args:
        path: target file (``.mp4``, ``.gif``) or folder (format "frames": ``000000.png``, ...).
        fps: frames per second of the movie.
        fmt: "mp4", "gif" or "frames" (default: from the suffix of ``path``; a folder otherwise).
        quality: MP4 only, 1..10 (imageio's scale: H.264 crf = int(51 (1 - quality / 10)); 7 gives
            crf 15, 4.5 crf 28, about a third of the size for these flat-shaded scenes).
    """

    def __init__(self, path, fps: float = 25.0, fmt: str | None = None, quality: float = 7.0):
        self.path = Path(path)
        if not 1.0 <= float(quality) <= 10.0:
            raise TaichiSegError(f"movie quality must be 1..10 (got {quality})")
        self.quality = float(quality)
        fmt = fmt or (self.path.suffix.lstrip(".").lower() or "frames")
        if fmt not in FORMATS:
            raise TaichiSegError(f"unknown movie format '{fmt}' (choose from {', '.join(FORMATS)})")
        if not fps > 0:
            raise TaichiSegError(f"fps must be positive (got {fps})")
        self.fmt, self.fps, self.count = fmt, float(fps), 0
        self.shape: tuple[int, int] | None = None
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._tmp = _partial_name(self.path, "" if fmt == "frames" else f".{fmt}")
        self._writer = None
        if fmt == "frames":
            self._tmp.mkdir()

    def _open(self):
        iio = _imageio()
        if self.fmt == "mp4":
            return iio.get_writer(self._tmp, format="FFMPEG", fps=self.fps, codec="libx264", quality=self.quality,
                                  pixelformat="yuv420p", macro_block_size=16, ffmpeg_log_level="error")
        # GIF through Pillow: per-frame duration in ms, stored in whole centiseconds (viewers
        # clamp less than 2 cs), looping forever
        duration_ms = 10 * max(2, int(round(100.0 / self.fps)))
        return _GifWriter(self._tmp, duration_ms)

    def append(self, image: np.ndarray) -> None:
        """Add one frame (all frames must share one size)."""
        image = np.asarray(image)
        if self.shape is None:
            self.shape = image.shape[:2]
        elif image.shape[:2] != self.shape:
            raise TaichiSegError(f"frame size {image.shape[:2]} differs from the movie's {self.shape}")
        if self.fmt == "frames":
            _imageio().imwrite(self._tmp / f"{self.count:06d}.png", image, compress_level=1)  # ~2x faster than 6
        else:
            if self._writer is None:
                self._writer = self._open()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                self._writer.append_data(image)
        self.count += 1

    def close(self) -> Path:
        """Finish the movie and move it into place; returns its path."""
        if self._tmp is None:
            return self.path
        if self._writer is not None:
            self._writer.close()
        if self.fmt == "frames":
            if self.path.exists():
                shutil.rmtree(self.path)
            os.replace(self._tmp, self.path)
        elif self.count:
            os.replace(self._tmp, self.path)
        self._tmp = None
        return self.path

    def abort(self) -> None:
        """Drop what was written; leave any earlier output untouched."""
        if self._tmp is None:
            return
        try:
            if self._writer is not None:
                self._writer.close()
        except Exception:  # the temporary is thrown away anyway
            pass
        if self._tmp.is_dir():
            shutil.rmtree(self._tmp, ignore_errors=True)
        else:
            self._tmp.unlink(missing_ok=True)
        self._tmp = None

    def __enter__(self) -> "MovieWriter":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


class MovieObserver:
    """Callable that renders a Snapshot (or a Simulation's current snapshot) into a movie.

    ``MovieObserver(run_dir, params)`` films replica 0 into ``run_dir/movie.mp4`` (what
    :func:`movie_factory` builds for ``taichi-seg run --movie``); ``observer(snapshot)`` or
    ``observer(sim)`` appends one frame. It only reads what it is given, never changes the
    simulation. :meth:`close` puts the movie in place; :meth:`abort` drops it.

    Args:
        run_dir: run folder the movie goes in (ignored when ``out`` or ``writer`` is given).
        params: the run's Params (ignored when ``renderer`` is given).
        fps: frames per second; pass ``1 / snapshot_every`` for real time.
        fmt: "mp4", "gif" or "frames".
        replica: which replica to film.
        out: explicit output path.
        renderer, writer: ready-made :class:`Renderer` and :class:`MovieWriter` to use instead.
        style: RenderStyle options for the renderer built here.
    """

    def __init__(self, run_dir=None, params=None, *, fps: float = 25.0, fmt: str = "mp4", replica: int = 0,
                 out=None, replica_params=None, renderer=None, writer: MovieWriter | None = None,
                 capacity: int = 2048, backend: str = "taichi", **style):
        from .renderer import Renderer

        self.replica = int(replica)
        if renderer is None:
            if params is None:
                raise TaichiSegError("MovieObserver needs params (or a renderer)")
            renderer = Renderer(params, capacity=capacity, backend=backend, replica_params=replica_params, **style)
        if writer is None:
            if out is None and run_dir is None:
                raise TaichiSegError("MovieObserver needs a run folder or an output path")
            writer = MovieWriter(Path(out) if out else default_output(run_dir, fmt, self.replica), fps, fmt)
        self.renderer, self.writer = renderer, writer

    @property
    def path(self) -> Path:
        return self.writer.path

    trigger = "frames"  #: the run loop shows it every movie frame (taichi_seg.run.schedule.TRIGGERS)

    def __call__(self, data) -> None:
        snapshot = data.snapshot() if callable(getattr(data, "snapshot", None)) else data
        self.writer.append(self.renderer.render(snapshot, self.replica))

    def close(self) -> Path:
        return self.writer.close()

    def abort(self) -> None:
        self.writer.abort()


def movie_fps(frame_interval: float) -> float:
    """Frames per second of a live movie: real time (1 / frame interval [s]), kept within 10-30 fps."""
    if frame_interval <= 0:
        return 25.0
    return float(min(30.0, max(10.0, 1.0 / frame_interval)))


def movie_factory(frame_every: float = 1.0, **options):
    """An observer factory for :func:`taichi_seg.recording.run_scenario` and ``resume_run``: a
    :class:`MovieObserver` filming each movie frame of the run into its folder, at real time
    (:func:`movie_fps` of the run's ``snapshot_every``). ``frame_every`` [s]: the frame interval
    the run takes when its scenario sets none; ``options`` go to :class:`MovieObserver`."""
    def factory(context) -> MovieObserver:
        fps = movie_fps(context.plan.snapshot_every)
        return MovieObserver(context.folder, context.params, fps=fps, **options)

    factory.frame_every = float(frame_every)
    return factory


# ---- run folders ----------------------------------------------------------------------------------
# load_run lives in taichi_seg.runfolder (the one reader of the format); re-exported here.


def snapshot_frame(arrays: dict, index: int) -> dict:
    """The arrays of snapshot ``index`` of a snapshots.npz (all replicas), as a dict for Renderer."""
    out = {k: arrays[k][index] for k in ("position", "species", "active", "velocity", "rolling") if k in arrays}
    out["time"] = float(arrays["time"][index])
    return out


def real_time_fps(times: np.ndarray) -> float:
    """Frame rate that plays snapshots spaced like ``times`` [s] in real time (1..60; 25 if unknown)."""
    dt = np.diff(np.asarray(times, dtype=np.float64))
    dt = dt[dt > 0]
    if dt.size == 0:
        return 25.0
    return float(np.clip(round(1.0 / np.median(dt), 3), 1.0, 60.0))


def render_run(run_dir, fps: float | None = None, fmt: str = "mp4", replica: int = 0, out=None,
               stride: int = 1, start: float | None = None, end: float | None = None,
               backend: str = "taichi", arch: str | None = None, progress: bool = False, quality: float = 7.0,
               **style) -> Path:
    """Film the snapshots of a run folder; returns the path of the movie (or frames folder).

    Args:
        run_dir: a run folder with manifest.json and snapshots.npz.
        fps: frames per second (default: real time, from the snapshot spacing).
        fmt: "mp4", "gif" or "frames".
        replica: which replica to draw.
        out: output path (default :func:`default_output`).
        stride: use every ``stride``-th snapshot.
        start, end: only snapshots with start <= t <= end [s].
        quality: MP4 quality 1..10 (:class:`MovieWriter`).
        style: RenderStyle options (``width=480``, ``palette="colorblind"``, ``colour_mode="speed"``).
    """
    from .renderer import Renderer

    if fmt not in FORMATS:
        raise TaichiSegError(f"unknown format '{fmt}' (choose from {', '.join(FORMATS)})")
    if stride < 1:
        raise TaichiSegError(f"`stride` must be >= 1 (got {stride})", arguments=("stride",))
    if fps is not None and not (fps > 0 and math.isfinite(fps)):
        raise TaichiSegError(f"`fps` must be a positive number of frames per second (got {fps:g}); leave it "
                             f"out for real time", arguments=("fps",))
    params, replica_params, arrays = load_run(run_dir)
    n_replicas = arrays["position"].shape[1]
    if not 0 <= replica < n_replicas:
        raise TaichiSegError(f"replica {replica} does not exist (the run has {n_replicas})")
    times = np.asarray(arrays["time"], dtype=np.float64)
    keep = np.ones(times.shape, dtype=bool)
    if start is not None:
        keep &= times >= start
    if end is not None:
        keep &= times <= end
    order = np.flatnonzero(keep)
    order = order[np.argsort(times[order], kind="stable")][::stride]
    if order.size == 0:
        raise TaichiSegError(f"{run_dir}: no snapshots in the requested time range")
    fps = real_time_fps(times[order]) if fps is None else fps
    out = Path(out) if out else default_output(run_dir, fmt, replica)
    label = f"replica {replica}" if n_replicas > 1 else None
    renderer = Renderer(params, capacity=arrays["position"].shape[2], backend=backend, arch=arch,
                        replica_params=replica_params, label_hint=label, **style)
    with MovieWriter(out, fps, fmt, quality=quality) as writer:
        for i, s in enumerate(order):
            writer.append(renderer.render(snapshot_frame(arrays, s), replica, label=label))
            if progress and (i % 50 == 49 or i == order.size - 1):
                print(f"\rrendered {i + 1}/{order.size} frames", end="", file=sys.stderr, flush=True)
    if progress:
        print(file=sys.stderr)
    return out


def sample_movie(run_dir, out, fmt: str = "gif", width: int = 640, max_frames: int = 150, fps: float | None = None,
                 start: float | None = None, end: float | None = None, max_bytes: int = 2_000_000,
                 min_width: int = 480, **style) -> Path:
    """A short movie of a run small enough to commit (the README samples).

    Uses every k-th snapshot so that at most ``max_frames`` remain. While the file is over
    ``max_bytes`` it first narrows the image by 0.85 down to ``min_width`` (the overlay stays
    readable: the renderer fits its text to the width), then keeps fewer frames (x 0.7, down to
    8; the frame rate drops with them so the clip spans the same simulated time). Returns the
    path written (over ``max_bytes`` only if even that did not suffice).
    """
    _, _, arrays = load_run(run_dir)
    times = np.asarray(arrays["time"], dtype=np.float64)
    n = int(np.count_nonzero((times >= (start if start is not None else -np.inf))
                             & (times <= (end if end is not None else np.inf))))
    width = max(int(width), int(min_width))
    frames = max(1, min(int(max_frames), n))
    while True:
        stride = max(1, int(np.ceil(n / frames)))
        rate = fps if fps is not None else min(real_time_fps(times[::stride]), 20.0)
        path = render_run(run_dir, fps=rate, fmt=fmt, out=out, stride=stride, start=start, end=end,
                          width=width, **style)
        if path.stat().st_size <= max_bytes:
            return path
        if width > min_width:
            width = max(int(min_width), int(width * 0.85))
        elif frames > 8 and stride < n:
            frames = max(8, int(frames * 0.7))
        else:
            return path
