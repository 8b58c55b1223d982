"""From a snapshot to what a raster backend draws: pixel geometry, background, disc colours.

Everything here is numpy. :class:`Layout` maps plate coordinates [m] to pixels with x to the right
and y up (row 0 of the image is the top). :func:`paint_background` draws the static part of a
frame once: the text band, the pale plate, the C2 hill (MODEL.md section 6: the left slope rising
to the crest at ``x_c`` is lit, the steeper right slope falls into shade), the crest line and the box
outline. :class:`Frame` is one replica at one instant; :func:`disc_colours` gives each sphere its
base colour for the colour mode. :func:`shade` is the sphere shading model; both raster backends sample it
through the table of :func:`shading_lut`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import TaichiSegError
from .style import RenderStyle

#: Light direction (towards the light), from the upper left and above: gives the highlight.
LIGHT = np.array([-0.45, 0.55, 0.70]) / np.linalg.norm([-0.45, 0.55, 0.70])
#: Half vector between the light and the viewer (0, 0, 1), for the specular term.
HALF = (LIGHT + np.array([0.0, 0.0, 1.0])) / np.linalg.norm(LIGHT + np.array([0.0, 0.0, 1.0]))
AMBIENT, DIFFUSE, SPECULAR, RIM = 0.50, 0.60, 0.55, 0.45
#: Hill tones: the plate's colour is multiplied by HILL_TONE_LEFT[0] .. [1] on the left slope
#: (lit, brightening towards the crest) and HILL_TONE_RIGHT[0] .. [1] on the steep right one
#: (in shade, deepest at the crest). Kept small so that both species keep their contrast.
HILL_TONE_LEFT = (1.0, 1.03)
HILL_TONE_RIGHT = (0.97, 0.99)
SHININESS_LOG2 = 5  #: highlight exponent 2**5 = 32 (a power of two: the kernel squares, no pow)


@dataclass(frozen=True)
class Layout:
    """Pixel geometry of a frame for a box of ``length`` x ``width`` metres.

    Attributes:
        width, height: image size [px]; height is a multiple of 16.
        scale: pixels per metre.
        x0, y0: pixel coordinates (column, row measured from the top, both floats) of the plate's
            origin x = y = 0 (its lower left corner).
        radius: sphere radius [px].
    """

    width: int
    height: int
    scale: float
    x0: float
    y0: float
    radius: float
    band: int

    @classmethod
    def for_box(cls, length: float, box_width: float, sphere_radius: float, style: RenderStyle) -> "Layout":
        frame = style.margin + style.wall_px
        scale = (style.width - 2 * frame) / length
        box_px = box_width * scale
        height = int(math.ceil((style.band_px + 2 * frame + box_px) / 16.0) * 16)
        # centre the box vertically in the space below the band
        spare = height - style.band_px - 2 * frame - box_px
        y_bottom = height - frame - 0.5 * spare  # row coordinate of y = 0
        return cls(int(style.width), height, scale, float(frame), y_bottom, sphere_radius * scale, style.band_px)

    def to_pixels(self, position: np.ndarray) -> np.ndarray:
        """(N, 2) [m] plate coordinates -> (N, 2) float32 (column, row-from-top) pixel coordinates."""
        p = np.asarray(position, dtype=np.float64)
        out = np.empty(p.shape, dtype=np.float32)
        out[:, 0] = self.x0 + p[:, 0] * self.scale
        out[:, 1] = self.y0 - p[:, 1] * self.scale
        return out

    def pixel_of(self, x: float, y: float) -> tuple[int, int]:
        """(row, column) of the pixel containing plate point (x, y) [m]."""
        return int(math.floor(self.y0 - y * self.scale)), int(math.floor(self.x0 + x * self.scale))


@dataclass(frozen=True)
class Frame:
    """One replica at one instant: what the renderer needs.

    Attributes:
        position: (N, 2) [m]; species: (N,) int (0, 1, -1 empty); active: (N,) bool;
        velocity: (N, 2) [m s^-1] or None; rolling: (N,) bool or None; time [s] or None.
    """

    position: np.ndarray
    species: np.ndarray
    active: np.ndarray
    velocity: np.ndarray | None = None
    rolling: np.ndarray | None = None
    time: float | None = None

    @classmethod
    def of(cls, data, replica: int = 0) -> "Frame":
        """A Frame from a Snapshot (one replica), a Frame, or a mapping of plain arrays.

        Plain arrays may be (N, ...) for one replica or (R, N, ...); ``active`` defaults to
        ``species >= 0``.
        """
        if isinstance(data, Frame):
            return data
        get = (lambda k: data.get(k)) if isinstance(data, dict) else (lambda k: getattr(data, k, None))
        position = np.asarray(get("position"))
        species = np.asarray(get("species"))
        if position.ndim == 3:
            if not 0 <= replica < position.shape[0]:
                raise TaichiSegError(f"replica {replica} does not exist (the data holds {position.shape[0]})")
            pick = lambda a: None if a is None else np.asarray(a)[replica]  # noqa: E731
        elif position.ndim == 2:
            pick = lambda a: None if a is None else np.asarray(a)  # noqa: E731
        else:
            raise TaichiSegError(f"position must be (N, 2) or (R, N, 2) (got shape {position.shape})")
        species = pick(species).astype(np.int64)
        active = get("active")
        active = species >= 0 if active is None else pick(active).astype(bool) & (species >= 0)
        time = get("time")
        return cls(pick(position), species, active, pick(get("velocity")), pick(get("rolling")),
                   None if time is None else float(time))

    def count_left_of(self, x: float) -> tuple[int, int]:
        """(smooth, rough) active spheres with centre x < ``x`` [m]."""
        left = self.active & (self.position[:, 0] < x)
        return int((left & (self.species == 0)).sum()), int((left & (self.species == 1)).sum())


def _speed_lut(name: str) -> np.ndarray:
    from matplotlib import colormaps

    return colormaps[name](np.linspace(0.0, 1.0, 256))[:, :3].astype(np.float32)


_LUTS: dict[str, np.ndarray] = {}


def disc_colours(frame: Frame, style: RenderStyle, which: np.ndarray) -> np.ndarray:
    """(M, 3) float32 base colours of the spheres ``which`` (indices) for ``style.colour_mode``."""
    pal = style.palette
    if style.colour_mode == "species":
        table = np.array([pal.smooth, pal.rough], dtype=np.float32)
        return table[np.clip(frame.species[which], 0, 1)]
    if style.colour_mode == "speed":
        if frame.velocity is None:
            raise TaichiSegError("colour mode 'speed' needs velocities")
        lut = _LUTS.get(pal.speed_map)
        if lut is None:
            lut = _LUTS[pal.speed_map] = _speed_lut(pal.speed_map)
        speed = np.hypot(frame.velocity[which, 0], frame.velocity[which, 1])
        return lut[np.clip((speed / style.speed_max * 255.0).astype(np.int64), 0, 255)]
    if frame.rolling is None:
        raise TaichiSegError("colour mode 'rolling' needs the rolling flags")
    table = np.array([pal.sliding, pal.rolling], dtype=np.float32)
    return table[frame.rolling[which].astype(np.int64)]


def shade(base: np.ndarray, dx: np.ndarray, dy: np.ndarray, shading: bool = True) -> np.ndarray:
    """Colour of a sphere of base colour ``base`` (..., 3) seen at offset (dx, dy) from its centre.

    (dx, dy) are in units of the radius, y up; the sphere surface normal there is
    (dx, dy, sqrt(1 - dx^2 - dy^2)). Blinn-Phong: ambient + diffuse (n.l) + a white highlight
    (n.h)^32, darkened towards the silhouette by a rim term, clipped to [0, 1].
    """
    if not shading:
        return np.broadcast_to(base, np.broadcast_shapes(np.shape(base), np.shape(dx) + (3,))).astype(np.float32)
    gain, spec = _factors(np.asarray(dx, np.float64), np.asarray(dy, np.float64))
    col = base * np.asarray(gain)[..., None] + np.asarray(spec)[..., None]
    return np.clip(col, 0.0, 1.0).astype(np.float32)


#: Cells per side of the shading table; odd, so that one cell is centred on the sphere's centre.
LUT_SIZE = 129


def shading_lut(size: int = LUT_SIZE) -> np.ndarray:
    """(size, size, 2) float32 table of :func:`shade`'s factors (gain, highlight) over the unit disc.

    Cell (iy, ix) holds the value at dx = -1 + (ix + 1/2) * 2/size (dy likewise, y up), so that
    ``shade(base, dx, dy) = clip(base * gain + highlight, 0, 1)``. Both raster backends sample it
    (nearest cell, ~1/64 of a radius): the shading then costs one lookup per pixel.
    """
    u = -1.0 + (np.arange(size) + 0.5) * 2.0 / size
    dx, dy = np.meshgrid(u, u)
    return np.stack(_factors(dx, dy), axis=-1).astype(np.float32)


def _factors(dx, dy):
    rho2 = np.minimum(dx * dx + dy * dy, 1.0)
    nz = np.sqrt(1.0 - rho2)
    ndl = np.maximum(dx * LIGHT[0] + dy * LIGHT[1] + nz * LIGHT[2], 0.0)
    ndh = np.maximum(dx * HALF[0] + dy * HALF[1] + nz * HALF[2], 0.0)
    t = np.clip((np.sqrt(rho2) - 0.7) / 0.3, 0.0, 1.0)
    rim = 1.0 - RIM * t * t * (3.0 - 2.0 * t)
    return (AMBIENT + DIFFUSE * ndl) * rim, SPECULAR * ndh ** (2**SHININESS_LOG2)


def lut_index(d, size: int = LUT_SIZE):
    """Cell index of offset ``d`` (in radii, -1..1) in :func:`shading_lut`."""
    return np.clip(np.floor((d + 1.0) * (0.5 * size)).astype(np.int64), 0, size - 1)


def centre_colour(base, shading: bool = True) -> np.ndarray:
    """The shaded colour at a sphere's centre, (3,) float32 in [0, 1]."""
    return shade(np.asarray(base, dtype=np.float32), np.zeros(()), np.zeros(()), shading)


def hill_tone(x, crest_x: float, length: float) -> np.ndarray:
    """Brightness factor of the plate at x [m] on the C2 hill (1 on a flat plate)."""
    x = np.asarray(x, float)
    left = np.clip(x / crest_x, 0.0, 1.0)
    right = np.clip((x - crest_x) / max(length - crest_x, 1e-12), 0.0, 1.0)
    (l0, l1), (r0, r1) = HILL_TONE_LEFT, HILL_TONE_RIGHT
    return np.where(x <= crest_x, l0 + (l1 - l0) * left, r0 + (r1 - r0) * right)


def plate_tones(style: RenderStyle, hill: bool) -> list:
    """The plate colours a frame shows: the flat plate, or its lightest and darkest hill tones."""
    plate = np.asarray(style.palette.plate, float)
    if not hill:
        return [tuple(plate)]
    lo = min(HILL_TONE_LEFT + HILL_TONE_RIGHT)
    hi = max(HILL_TONE_LEFT + HILL_TONE_RIGHT)
    return [tuple(np.clip(plate * t, 0.0, 1.0)) for t in (lo, 1.0, hi)]


def palette_contrast(style: RenderStyle) -> dict:
    """Least WCAG contrast of each species against the plate, flat and on the hill.

    A species' colour is its shaded colour at the sphere's centre (:func:`centre_colour`, the
    lit face; flat colour without shading), the plate's every tone of :func:`plate_tones`.
    Returns ``{"light_plate", "dark_plate", "light_hill", "dark_hill"}`` (ratios, 1..21), and
    ``"light_disc_mean"`` / ``"dark_disc_mean"``: the same against the flat plate for the
    colour averaged over the disc in linear light (rim and highlight included), for information.
    """
    from .style import contrast_ratio

    pal = style.palette
    out = {}
    for name, base in (("light", pal.smooth), ("dark", pal.rough)):
        col = centre_colour(base, style.shading)
        out[f"{name}_plate"] = min(contrast_ratio(col, p) for p in plate_tones(style, False))
        out[f"{name}_hill"] = min(contrast_ratio(col, p) for p in plate_tones(style, True))
        out[f"{name}_disc_mean"] = contrast_ratio(disc_mean_colour(base, style.shading), pal.plate)
    return out


def disc_mean_colour(base, shading: bool = True, n: int = 129) -> np.ndarray:
    """The shaded colour of a sphere averaged over its disc in linear light, as sRGB (3,)."""
    u = -1.0 + (np.arange(n) + 0.5) * 2.0 / n
    dx, dy = np.meshgrid(u, u)
    col = shade(np.asarray(base, np.float32), dx, dy, shading)[dx * dx + dy * dy < 1.0].astype(np.float64)
    lin = np.where(col <= 0.04045, col / 12.92, ((col + 0.055) / 1.055) ** 2.4).mean(axis=0)
    return np.where(lin <= 0.0031308, lin * 12.92, 1.055 * lin ** (1 / 2.4) - 0.055)


def paint_background(layout: Layout, style: RenderStyle, length: float, box_width: float,
                     crest_x: float, hill_height: float) -> np.ndarray:
    """(H, W, 3) uint8: band, plate (with the hill shaded where ``hill_height > 0``) and outline."""
    pal = style.palette
    h, w = layout.height, layout.width
    img = np.empty((h, w, 3), dtype=np.float32)
    img[:] = pal.band
    c0, c1 = layout.x0, layout.x0 + length * layout.scale
    r1, r0 = layout.y0, layout.y0 - box_width * layout.scale  # r0 top row of the plate, r1 bottom
    cols = np.arange(w) + 0.5
    rows = np.arange(h) + 0.5
    # plate rows/cols, with fractional coverage on the edges (anti-aliased rectangle)
    cov_x = np.clip(np.minimum(cols - c0, c1 - cols) + 0.5, 0.0, 1.0)
    cov_y = np.clip(np.minimum(rows - r0, r1 - rows) + 0.5, 0.0, 1.0)
    plate = np.empty((w, 3), dtype=np.float32)
    plate[:] = pal.plate
    if hill_height > 0:
        # Stylised light from the left: brightness follows the slope's facing, the left side lit
        # and brightening towards the crest, the steep right side in shade, deepest at the crest.
        x = (cols - c0) / layout.scale
        xc = crest_x
        tone = hill_tone(x, xc, length)
        plate = np.clip(plate * tone[:, None], 0.0, 1.0)
    img[:] = img * (1 - cov_y[:, None, None] * cov_x[None, :, None]) + \
        (cov_y[:, None, None] * cov_x[None, :, None]) * plate[None, :, :]
    if hill_height > 0:
        cx = c0 + crest_x * layout.scale
        line = np.clip(1.2 - np.abs(cols - cx), 0.0, 1.0) * 0.8
        dashes = ((rows // 6) % 2 == 0).astype(np.float32) * (cov_y > 0.5)
        a = dashes[:, None] * line[None, :]
        img = img * (1 - a[..., None]) + a[..., None] * np.asarray(pal.crest, dtype=np.float32)
    # outline: a frame of wall_px outside the plate
    t = float(style.wall_px)
    out_x = np.clip(np.minimum(cols - (c0 - t), (c1 + t) - cols) + 0.5, 0.0, 1.0)
    out_y = np.clip(np.minimum(rows - (r0 - t), (r1 + t) - rows) + 0.5, 0.0, 1.0)
    ring = out_y[:, None] * out_x[None, :] - cov_y[:, None] * cov_x[None, :]
    ring = np.clip(ring, 0.0, 1.0)[..., None]
    img = img * (1 - ring) + ring * np.asarray(pal.wall, dtype=np.float32)
    return np.clip(np.rint(img * 255.0), 0, 255).astype(np.uint8)
