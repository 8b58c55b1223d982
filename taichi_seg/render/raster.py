"""Raster backends: draw shaded, anti-aliased discs over a prepared background.

Each backend has the same two calls: ``set_background(bg)`` with an (H, W, 3) uint8 image, and
``draw(centres, colours, radius, shading)`` -> (H, W, 3) uint8, where ``centres`` are (M, 2)
float32 pixel coordinates (column, row from the top; pixel (r, c) covers [c, c+1) x [r, r+1)),
``colours`` (M, 3) float32 base colours and ``radius`` the disc radius [px].

* :class:`TaichiRaster` (the default): one Taichi kernel, compiled once per instance. Fields are
  sized at construction (image and a sphere capacity); per-frame data enters through fields and
  kernel arguments, so nothing is baked into the compiled code. One loop iteration per sphere walks
  the pixel span of each row its disc covers. On the CPU the loop is serialized (deterministic and, on 2 cores,
  faster: TAICHI_NOTES.md); on a GPU it is parallel, where two spheres' anti-aliased edges landing
  on one pixel at once may lose one blend (invisible).
* :class:`NumpyRaster`: the same maths in numpy, for machines without Taichi kernels and for tests.

Coverage of a pixel is ``clamp(radius - distance + 1/2, 0, 1)`` (one-pixel linear ramp); the
colour is :func:`taichi_seg.render.scene.shade`, sampled through its table
(:func:`~taichi_seg.render.scene.shading_lut`), blended over what is below by coverage.
"""

# no `from __future__ import annotations`: Taichi reads kernel annotations as objects

import numpy as np

from .scene import LUT_SIZE, lut_index, shading_lut


class NumpyRaster:
    """Pure-numpy backend (slow for thousands of spheres; exact reference for the kernel)."""

    name = "numpy"

    def __init__(self, height: int, width: int, capacity: int):
        self.height, self.width, self.capacity = int(height), int(width), int(capacity)
        self._bg = np.zeros((self.height, self.width, 3), dtype=np.uint8)
        self._lut = shading_lut()

    def set_background(self, bg: np.ndarray) -> None:
        self._bg = np.array(bg, dtype=np.uint8, copy=True)

    def draw(self, centres: np.ndarray, colours: np.ndarray, radius: float, shading: bool) -> np.ndarray:
        img = self._bg.astype(np.float32) / 255.0
        half = int(np.ceil(radius + 1.0))
        for (cx, cy), base in zip(np.asarray(centres, np.float64), np.asarray(colours, np.float32)):
            c0, r0 = int(np.floor(cx)) - half, int(np.floor(cy)) - half
            cols = np.arange(max(c0, 0), min(c0 + 2 * half + 1, self.width))
            rows = np.arange(max(r0, 0), min(r0 + 2 * half + 1, self.height))
            if cols.size == 0 or rows.size == 0:
                continue
            dx = (cols[None, :] + 0.5 - cx) / radius
            dy = (cy - (rows[:, None] + 0.5)) / radius
            dist = np.sqrt(dx * dx + dy * dy) * radius
            cov = np.clip(radius - dist + 0.5, 0.0, 1.0)[..., None]
            if shading:
                f = self._lut[lut_index(dy), lut_index(dx)]
                col = np.clip(base * f[..., :1] + f[..., 1:], 0.0, 1.0)
            else:
                col = base
            patch = img[rows[0]:rows[-1] + 1, cols[0]:cols[-1] + 1]
            patch[:] = patch * (1.0 - cov) + col * cov
        return np.clip(np.rint(img * 255.0), 0, 255).astype(np.uint8)


def _taichi():
    from ..runtime import _taichi as load

    return load()


class TaichiRaster:
    """Taichi kernel backend. Needs Taichi initialised (``taichi_seg.runtime.ensure``) first."""

    name = "taichi"

    def __init__(self, height: int, width: int, capacity: int, serial: bool | None = None):
        ti = _taichi()
        from .. import runtime

        self.height, self.width, self.capacity = int(height), int(width), max(int(capacity), 1)
        cfg = runtime.current()
        self.generation = runtime.generation()
        self.serial = (cfg is None or cfg.arch == "cpu") if serial is None else bool(serial)
        self._bg = ti.Vector.field(3, ti.u8, shape=(self.height, self.width))
        self._img = ti.Vector.field(3, ti.u8, shape=(self.height, self.width))
        self._centre = ti.Vector.field(2, ti.f32, shape=self.capacity)
        self._colour = ti.Vector.field(3, ti.f32, shape=self.capacity)
        self._lut = ti.Vector.field(2, ti.f32, shape=(LUT_SIZE, LUT_SIZE))
        self._lut.from_numpy(shading_lut())
        self._centre_np = np.zeros((self.capacity, 2), dtype=np.float32)
        self._colour_np = np.zeros((self.capacity, 3), dtype=np.float32)
        self._kernel = _build_kernel(ti, self)

    def set_background(self, bg: np.ndarray) -> None:
        self._bg.from_numpy(np.ascontiguousarray(bg, dtype=np.uint8))

    def draw(self, centres: np.ndarray, colours: np.ndarray, radius: float, shading: bool) -> np.ndarray:
        self.draw_fields(centres, colours, radius, shading)
        return self._img.to_numpy()

    def draw_fields(self, centres, colours, radius: float, shading: bool):
        """Like :meth:`draw` but leaves the result in the (H, W) u8 vector field ``image_field``."""
        m = len(centres)
        if m > self.capacity:
            raise ValueError(f"{m} spheres exceed the raster's capacity {self.capacity}")
        self._centre_np[:m] = centres
        self._colour_np[:m] = colours
        self._centre.from_numpy(self._centre_np)
        self._colour.from_numpy(self._colour_np)
        self._kernel(m, float(radius), int(bool(shading)))
        return self._img

    @property
    def image_field(self):
        return self._img


def _build_kernel(ti, r: TaichiRaster):
    """Compile-once kernel bound to the fields of ``r`` (closure over fields, not over numbers)."""
    bg, img, centre, colour = r._bg, r._img, r._centre, r._colour
    height, width, serial = r.height, r.width, r.serial
    lut = r._lut
    half_size = 0.5 * LUT_SIZE

    # All per-pixel arithmetic is f32 whatever the simulation's default float (f64 costs ~30 % here).
    f32 = ti.f32

    @ti.func
    def shade_ti(base, dx, dy, shaded):
        out = base
        if shaded:
            ix = ti.math.clamp(ti.cast(ti.floor((dx + f32(1.0)) * f32(half_size)), ti.i32), 0, LUT_SIZE - 1)
            iy = ti.math.clamp(ti.cast(ti.floor((dy + f32(1.0)) * f32(half_size)), ti.i32), 0, LUT_SIZE - 1)
            f = lut[iy, ix]
            out = ti.math.clamp(base * f[0] + f[1], f32(0.0), f32(1.0))
        return out

    @ti.kernel
    def draw(n: ti.i32, radius: ti.f32, shaded: ti.i32):
        for i, j in ti.ndrange(height, width):
            img[i, j] = bg[i, j]
        half, one, zero = f32(0.5), f32(1.0), f32(0.0)
        reach = radius + half  # coverage is zero beyond radius + 1/2
        inv_r = one / radius
        ti.loop_config(serialize=serial)
        for k in range(n):
            c = centre[k]
            base = colour[k]
            row_lo = ti.max(ti.cast(ti.floor(c[1] - reach), ti.i32), 0)
            row_hi = ti.min(ti.cast(ti.floor(c[1] + reach), ti.i32), height - 1)
            for row in range(row_lo, row_hi + 1):
                dy_px = c[1] - (ti.cast(row, f32) + half)
                span2 = reach * reach - dy_px * dy_px
                if span2 > zero:
                    span = ti.sqrt(span2)  # only the pixels of this row the disc can cover
                    col_lo = ti.max(ti.cast(ti.floor(c[0] - span), ti.i32), 0)
                    col_hi = ti.min(ti.cast(ti.floor(c[0] + span), ti.i32), width - 1)
                    for col in range(col_lo, col_hi + 1):
                        dx_px = ti.cast(col, f32) + half - c[0]
                        dist = ti.sqrt(dx_px * dx_px + dy_px * dy_px)
                        cov = ti.math.clamp(radius - dist + half, zero, one)
                        if cov > zero:
                            below = ti.cast(img[row, col], f32) * f32(1 / 255)
                            rgb = shade_ti(base, dx_px * inv_r, dy_px * inv_r, shaded)
                            out = below * (one - cov) + rgb * cov
                            img[row, col] = ti.cast(ti.math.clamp(out * f32(255.0) + half, zero, f32(255.0)), ti.u8)

    return draw
