"""GGUI offscreen backend: Taichi's Vulkan rasteriser, no display needed.

``ti.ui.Window(show_window=False)`` draws the background as an image and the spheres as
``canvas.circles`` (flat discs: GGUI has no per-pixel shading, so this backend ignores ``shading``),
then reads the frame back. It needs a Vulkan driver (on a CPU machine Debian's mesa-vulkan-drivers
provides lavapipe); :func:`ggui_unavailable_reason` says why not, and the renderer falls back to
the Taichi raster kernel with a one-line notice.
"""

import glob
import os

import numpy as np


def ggui_unavailable_reason() -> str | None:
    """None if GGUI can plausibly run here, else a short reason (checks files, starts nothing)."""
    icd_dirs = ("/usr/share/vulkan/icd.d", "/etc/vulkan/icd.d", "/usr/local/share/vulkan/icd.d")
    if not os.environ.get("VK_ICD_FILENAMES") and not any(glob.glob(f"{d}/*.json") for d in icd_dirs):
        return "no Vulkan driver found; install mesa-vulkan-drivers and libvulkan1"
    return None


class GguiRaster:
    """Same interface as :class:`~taichi_seg.render.raster.TaichiRaster`; flat discs."""

    name = "ggui"

    def __init__(self, height: int, width: int, capacity: int):
        from .. import runtime
        from .raster import _taichi

        ti = _taichi()
        self.height, self.width, self.capacity = int(height), int(width), max(int(capacity), 1)
        self.generation = runtime.generation()
        self._window = ti.ui.Window("taichi-seg render", (self.width, self.height), show_window=False, vsync=False)
        self._canvas = self._window.get_canvas()
        self._centre = ti.Vector.field(2, ti.f32, shape=self.capacity)
        self._colour = ti.Vector.field(3, ti.f32, shape=self.capacity)
        self._centre_np = np.zeros((self.capacity, 2), dtype=np.float32)
        self._colour_np = np.zeros((self.capacity, 3), dtype=np.float32)
        self._bg = np.zeros((self.width, self.height, 3), dtype=np.uint8)

    def set_background(self, bg: np.ndarray) -> None:
        # GGUI images are indexed [x, y] with y up
        self._bg = np.ascontiguousarray(np.asarray(bg, dtype=np.uint8)[::-1].transpose(1, 0, 2))

    def draw(self, centres: np.ndarray, colours: np.ndarray, radius: float, shading: bool) -> np.ndarray:
        m = len(centres)
        self._canvas.set_image(self._bg)
        if m:
            self._centre_np[:] = -1.0  # unused slots drawn off-canvas
            self._centre_np[:m, 0] = centres[:, 0] / self.width
            self._centre_np[:m, 1] = 1.0 - centres[:, 1] / self.height
            self._colour_np[:m] = colours
            self._centre.from_numpy(self._centre_np)
            self._colour.from_numpy(self._colour_np)
            # GGUI's circle radius is a fraction of the window height
            self._canvas.circles(self._centre, radius=float(radius) / self.height, per_vertex_color=self._colour)
        buf = self._window.get_image_buffer_as_numpy()  # (W, H, 4) float, y up
        rgb = np.clip(np.rint(buf[..., :3] * 255.0), 0, 255).astype(np.uint8)
        return np.ascontiguousarray(rgb.transpose(1, 0, 2)[::-1])
