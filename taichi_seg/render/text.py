"""Overlay text drawn straight into a numpy image with matplotlib's FreeType binding.

No figure, no Agg canvas: ``FT2Font`` rasterises a string to an 8-bit coverage mask, which is
alpha-blended into the frame. Masks are cached per string (the time label changes every frame,
the rest rarely), so a frame's overlay costs a fraction of a millisecond.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np


@lru_cache(maxsize=4)
def _font(size_px: int):
    from matplotlib import font_manager
    from matplotlib.ft2font import FT2Font

    font = FT2Font(font_manager.findfont("DejaVu Sans"))
    font.set_size(size_px, 72)  # at 72 dpi one point is one pixel
    return font


@lru_cache(maxsize=512)
def text_mask(text: str, size_px: int) -> tuple[np.ndarray, int]:
    """(mask (h, w) float32 in [0, 1], descent [px]) of ``text`` at ``size_px``."""
    font = _font(size_px)
    font.set_text(text, 0.0)
    font.draw_glyphs_to_bitmap(antialiased=True)
    mask = np.asarray(font.get_image(), dtype=np.float32) / 255.0
    return mask, int(round(font.get_descent() / 64.0))


def draw_text(img: np.ndarray, text: str, column: int, baseline: int, colour, size_px: int) -> int:
    """Blend ``text`` into ``img`` (H, W, 3) uint8 in place, left edge at ``column``, baseline at row
    ``baseline``. Returns the column just right of the text."""
    mask, descent = text_mask(text, size_px)
    h, w = mask.shape
    bottom = baseline + descent
    r0, c0 = bottom - h, column
    rr0, cc0 = max(r0, 0), max(c0, 0)
    rr1, cc1 = min(r0 + h, img.shape[0]), min(c0 + w, img.shape[1])
    if rr1 <= rr0 or cc1 <= cc0:
        return column + w
    a = mask[rr0 - r0:rr1 - r0, cc0 - c0:cc1 - c0, None]
    region = img[rr0:rr1, cc0:cc1].astype(np.float32)
    ink = np.asarray(colour, dtype=np.float32) * 255.0
    img[rr0:rr1, cc0:cc1] = np.rint(region * (1.0 - a) + ink * a).astype(np.uint8)
    return column + w
