"""The renderer: a snapshot (or plain arrays) of one replica -> an RGB image that looks like the
photographs of Kondic et al. (EPL 2003).

``Renderer(params).render(snapshot, replica=0)`` returns an (H, W, 3) uint8 array, row 0 at the top,
x to the right and y up. The static parts (plate, hill, outline) are painted once in numpy; the
spheres go through a raster backend (``"taichi"`` kernel by default, ``"ggui"`` offscreen where Vulkan
exists, ``"numpy"`` anywhere); the overlay text is blended in numpy at the end.

Taichi is initialised only through :func:`taichi_seg.runtime.ensure`, and only when a Taichi backend
is built: if a simulation already initialised Taichi, the renderer joins it as it is (it never
re-initialises, which would free the simulation's fields).
"""

from __future__ import annotations

import sys

import numpy as np

from ..errors import TaichiSegError
from .scene import Frame, Layout, disc_colours, paint_background
from .style import RenderStyle
from .text import draw_text

BACKENDS = ("taichi", "ggui", "numpy")


def _join_taichi(arch: str | None, precision: str) -> None:
    from .. import runtime

    if runtime.current() is None:
        runtime.ensure(arch or "cpu", precision)


class Renderer:
    """Draw replicas of a simulation with fixed parameters, size and palette.

    Args:
        params: the run's :class:`~taichi_seg.params.Params` (box, hill, sphere radius, drive).
        style: a :class:`RenderStyle`; keyword ``style_changes`` (``width=640``, ``palette="colorblind"``,
            ``colour_mode="speed"``, ...) adjust it.
        capacity: most spheres one frame may hold (grows on demand, at the cost of a recompile).
        backend: "taichi" (default), "ggui" or "numpy".
        arch: Taichi arch used if Taichi is not yet initialised ("cpu", "cuda", "auto").
        replica_params: optional list of per-replica Params (Gamma and hill of each replica).
        label_hint: the longest ``label`` that :meth:`render` will be given (e.g. "replica 3"),
            so that the overlay's font is chosen once to fit the whole line (see
            :func:`fit_overlay_font`).
    """

    def __init__(self, params, style: RenderStyle | None = None, *, capacity: int = 2048,
                 backend: str = "taichi", arch: str | None = None, replica_params=None,
                 label_hint: str | None = None, **style_changes):
        if backend not in BACKENDS:
            raise TaichiSegError(f"unknown render backend '{backend}' (choose from {', '.join(BACKENDS)})")
        style = style or RenderStyle()
        if style_changes:
            style = style.with_(**style_changes)
        self.params = params
        self.replica_params = list(replica_params) if replica_params else None
        if style.overlay:
            style = style.with_(font_px=fit_overlay_font(style, params, capacity, label_hint))
        self.style = style
        self.layout = Layout.for_box(params.box.length, params.box.width, params.spheres.radius, style)
        self.requested_backend = backend
        self._arch = arch
        self._capacity = int(capacity)
        self._bg_key = None
        self._bg_cache: dict = {}
        self._raster = self._make_raster(backend)

    # ---- construction ---------------------------------------------------------------------------
    def _make_raster(self, backend: str):
        h, w, cap = self.layout.height, self.layout.width, self._capacity
        if backend == "numpy":
            from .raster import NumpyRaster

            return NumpyRaster(h, w, cap)
        _join_taichi(self._arch, self.params.numerics.precision)
        if backend == "ggui":
            from .ggui import GguiRaster, ggui_unavailable_reason

            reason = ggui_unavailable_reason()
            if reason is None:
                try:
                    return GguiRaster(h, w, cap)
                except RuntimeError as exc:
                    reason = str(exc).splitlines()[0]
            print(f"taichi-seg: GGUI offscreen rendering unavailable ({reason}); using the Taichi raster kernel",
                  file=sys.stderr)
        from .raster import TaichiRaster

        return TaichiRaster(h, w, cap)

    @property
    def backend(self) -> str:
        """The backend in use ("taichi", "ggui" or "numpy"; ggui may have fallen back to taichi)."""
        return self._raster.name

    @property
    def width(self) -> int:
        return self.layout.width

    @property
    def height(self) -> int:
        return self.layout.height

    def params_of(self, replica: int):
        """Parameters of replica ``replica`` (the common ones where none were given per replica)."""
        if self.replica_params and 0 <= replica < len(self.replica_params):
            return self.replica_params[replica]
        return self.params

    def _ensure_live(self, n: int) -> None:
        """Rebuild the raster if Taichi was re-initialised since, or if it is too small for ``n``."""
        stale = False
        if self._raster.name != "numpy":
            from .. import runtime

            stale = getattr(self._raster, "generation", runtime.generation()) != runtime.generation()
        if stale or n > self._raster.capacity:
            self._capacity = max(self._capacity, n)
            self._raster = self._make_raster(self._raster.name)
            self._bg_key = None

    def _background(self, p) -> None:
        key = (p.hill.height, p.crest_x, self.style)
        if key == self._bg_key:
            return
        bg = self._bg_cache.get(key)
        if bg is None:
            bg = paint_background(self.layout, self.style, p.box.length, p.box.width, p.crest_x, p.hill.height)
            self._bg_cache[key] = bg
        self._raster.set_background(bg)
        self._bg_key = key

    # ---- drawing ----------------------------------------------------------------------------------
    def set_style(self, **changes) -> None:
        """Change colour mode, palette, shading or overlay (not the size) between frames."""
        if "width" in changes and changes["width"] != self.style.width:
            raise TaichiSegError("the image width is fixed when the renderer is built")
        self.style = self.style.with_(**changes)
        self._bg_key = None

    def render(self, data, replica: int = 0, params=None, label: str | None = None) -> np.ndarray:
        """Draw one replica of ``data`` -> (H, W, 3) uint8, row 0 at the top, y up.

        Args:
            data: a Snapshot, a :class:`~taichi_seg.render.scene.Frame` or a dict of arrays
                (``position`` (N, 2) or (R, N, 2) [m], ``species``, optional ``active``, ``velocity``,
                ``rolling``, ``time``).
            replica: which replica of (R, N, ...) data to draw.
            params: parameters for the overlay and the hill of this frame (default: the replica's).
            label: extra text at the right of the overlay (e.g. "replica 2").
        """
        frame = Frame.of(data, replica)
        p = params or self.params_of(replica)
        which = np.flatnonzero(frame.active)
        self._ensure_live(len(which))
        self._background(p)
        centres = self.layout.to_pixels(frame.position[which])
        colours = disc_colours(frame, self.style, which)
        img = self._raster.draw(centres, colours, self.layout.radius, self.style.shading)
        if self.style.overlay:
            self._overlay(img, frame, p, label)
        return img

    def _overlay(self, img: np.ndarray, frame: Frame, p, label: str | None) -> None:
        s = self.style
        n_smooth, n_rough = frame.count_left_of(p.crest_x)
        pieces = overlay_pieces(s, p, frame.time, n_smooth, n_rough, label)
        size = s.font_size
        room = self.layout.width - 2 * int(self.layout.x0)
        # a label longer than the hint: shrink this frame's text rather than cut it off
        while size > MIN_FONT_PX and overlay_width(pieces, size) > room:
            size -= 1
        while pieces[-1] and overlay_width(pieces, size) > room:   # still too long: trim the label
            pieces[-1] = pieces[-1][:-2] + "\u2026" if len(pieces[-1]) > 1 else ""
        ink = s.palette.text
        base = int(round(s.band_px * 0.5 + 0.36 * size))
        col = int(self.layout.x0)
        for text, advance in _overlay_layout(pieces, size):
            if text:
                draw_text(img, text, col, base, ink, size)
            col += advance

    def save_png(self, data, path, replica: int = 0, **kwargs) -> None:
        """Render and write a PNG (atomically: temporary name, then rename)."""
        from .png import write_png

        write_png(path, self.render(data, replica, **kwargs))


# ---- overlay text ---------------------------------------------------------------------------------
#: Smallest overlay font [px] the fitting goes down to (still legible in DejaVu Sans).
MIN_FONT_PX = 9


def overlay_pieces(style: RenderStyle, p, time, n_smooth, n_rough, label=None) -> list:
    """The overlay's texts, left to right: time, Gamma, counts, then label and colour mode."""
    where = "left of crest" if p.hill.height > 0 else "left half"
    mode = {"species": "", "speed": f"colour: speed 0-{style.speed_max:g} m/s",
            "rolling": "colour: rolling / sliding"}[style.colour_mode]
    right = "   ".join(t for t in (label, mode) if t)
    return [None if time is None else f"t = {time:.2f} s", f"\u0393 = {p.drive.gamma:.3f}",
            f"{where}: light {n_smooth}, dark {n_rough}", right]


def _overlay_layout(pieces, size: int):
    """(text, advance [px]) per piece: the time gets a fixed column, the others a gap after them."""
    from .text import text_mask

    gap = int(size * 1.6)
    time_col = max(int(8.2 * size), text_mask(pieces[0] or "t = 0.00 s", size)[0].shape[1] + gap)
    out = [(pieces[0], time_col)]
    for text in pieces[1:]:
        out.append((text, (text_mask(text, size)[0].shape[1] + gap) if text else 0))
    return out


def overlay_width(pieces, size: int) -> int:
    """[px] the overlay line needs at font size ``size`` (the last gap not counted)."""
    from .text import text_mask

    lay = _overlay_layout(pieces, size)
    last = max(i for i, (t, _) in enumerate(lay) if t or i == 0)
    width = sum(a for _, a in lay[:last])
    text = lay[last][0]
    return width + (text_mask(text, size)[0].shape[1] if text else lay[0][1])


def fit_overlay_font(style: RenderStyle, params, capacity: int = 2048, label_hint: str | None = None) -> int:
    """The largest font size <= ``style.font_size`` (at least :data:`MIN_FONT_PX`) at which the
    widest overlay line of this renderer fits the image: a time of 9999.99 s, counts as wide as
    ``capacity`` and the label ``label_hint``."""
    big = int(capacity)
    frame = Layout.for_box(params.box.length, params.box.width, params.spheres.radius, style)
    room = style.width - 2 * int(frame.x0)
    pieces = overlay_pieces(style, params, 9999.99, big, big, label_hint)
    size = style.font_size
    while size > MIN_FONT_PX and overlay_width(pieces, size) > room:
        size -= 1
    return size
