"""Palettes and drawing options of the renderer (pure data, no Taichi).

A :class:`Palette` holds the colours of one look, as RGB triples in [0, 1] written to the image as
they are (so, as displayed, sRGB). ``"paper"`` follows the photographs of Kondic et al. (EPL
2003): bright steel smooth spheres and dark rough ones, on a mid-grey plate so that *both* stand
out from it. ``"colorblind"`` uses yellow / dark blue, which keeps the light/dark order in
greyscale and is distinguishable with every common colour-vision deficiency (the two differ in
lightness, not only in hue). :class:`RenderStyle` gathers the size and the options; both are
frozen and cheap to copy.

Legibility is measured, not guessed: :func:`contrast_ratio` is the WCAG 2.x contrast of two
colours, (L1 + 0.05) / (L2 + 0.05) with :func:`relative_luminance` L; the shipped palettes keep
at least :data:`MIN_CONTRAST` (the WCAG 1.4.11 level for graphics) between each species' shaded
colour and every tone of the plate, the hill included (``scene.palette_contrast``).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

from ..errors import TaichiSegError

Colour = tuple[float, float, float]


@dataclass(frozen=True)
class Palette:
    """Colours of one look, RGB in [0, 1]."""

    name: str
    smooth: Colour  #: species 0, "light"
    rough: Colour  #: species 1, "dark"
    plate: Colour  #: the plate (floor) of the box
    wall: Colour  #: the box outline
    band: Colour  #: the strip behind the overlay text
    text: Colour
    crest: Colour  #: the crest line of the C2 hill
    rolling: Colour = (0.00, 0.45, 0.70)  #: colour mode "rolling": contact point stuck (Okabe-Ito blue)
    sliding: Colour = (0.84, 0.37, 0.00)  #: colour mode "rolling": sliding (Okabe-Ito vermillion)
    speed_map: str = "cividis"  #: matplotlib colormap of colour mode "speed" (colour-blind safe)

    def species_colour(self, species: int) -> Colour:
        """Base colour of species 0 (smooth) or 1 (rough)."""
        return self.smooth if species == 0 else self.rough


PALETTES: dict[str, Palette] = {
    "paper": Palette(
        name="paper", smooth=(1.0, 1.0, 1.0), rough=(0.08, 0.08, 0.09), plate=(0.46, 0.48, 0.51),
        wall=(0.20, 0.20, 0.22), band=(0.985, 0.98, 0.97), text=(0.08, 0.08, 0.10), crest=(0.85, 0.62, 0.25),
    ),
    "colorblind": Palette(
        name="colorblind", smooth=(1.0, 0.92, 0.40), rough=(0.00, 0.10, 0.26), plate=(0.47, 0.47, 0.47),
        wall=(0.15, 0.15, 0.15), band=(1.0, 1.0, 1.0), text=(0.0, 0.0, 0.0), crest=(0.90, 0.90, 0.90),
        rolling=(0.34, 0.71, 0.91), sliding=(0.84, 0.37, 0.00),
    ),
    "contrast": Palette(
        name="contrast", smooth=(1.0, 1.0, 1.0), rough=(0.0, 0.0, 0.0), plate=(0.45, 0.46, 0.47),
        wall=(0.10, 0.10, 0.10), band=(1.0, 1.0, 1.0), text=(0.0, 0.0, 0.0), crest=(0.85, 0.85, 0.85),
    ),
}

#: Least WCAG contrast between a species and the plate (WCAG 2.1, 1.4.11: graphical objects).
MIN_CONTRAST = 3.0


def relative_luminance(rgb) -> float:
    """WCAG 2.x relative luminance of an sRGB colour ``rgb`` (3 values in [0, 1]): 0 black, 1 white.

    Each channel is linearised (c / 12.92 below 0.04045, ((c + 0.055) / 1.055)^2.4 above) and
    weighted 0.2126 R + 0.7152 G + 0.0722 B.
    """
    out = 0.0
    for c, w in zip(rgb, (0.2126, 0.7152, 0.0722)):
        c = min(max(float(c), 0.0), 1.0)
        out += w * (c / 12.92 if c <= 0.04045 else ((c + 0.055) / 1.055) ** 2.4)
    return out


def contrast_ratio(a, b) -> float:
    """WCAG 2.x contrast ratio of colours ``a`` and ``b``: (L_hi + 0.05) / (L_lo + 0.05), 1..21."""
    la, lb = relative_luminance(a), relative_luminance(b)
    return (max(la, lb) + 0.05) / (min(la, lb) + 0.05)

COLOUR_MODES = ("species", "speed", "rolling")


def palette(name_or_palette: "str | Palette") -> Palette:
    """Look a palette up by name (``"paper"``, ``"colorblind"``, ``"contrast"``)."""
    if isinstance(name_or_palette, Palette):
        return name_or_palette
    try:
        return PALETTES[name_or_palette]
    except KeyError:
        raise TaichiSegError(f"unknown palette '{name_or_palette}' (choose from {', '.join(PALETTES)})") from None


@dataclass(frozen=True)
class RenderStyle:
    """Size and options of a rendered frame.

    The image is ``width`` pixels wide; its height follows from the box's aspect ratio, plus the
    text band, rounded up to a multiple of 16 so that every video codec accepts it.
    """

    width: int = 1024  #: image width [px]
    palette: Palette = PALETTES["paper"]
    colour_mode: str = "species"  #: "species", "speed" or "rolling"
    shading: bool = True  #: steel-like shading (highlight, rim); False: flat discs
    overlay: bool = True  #: the text band with time, Gamma and counts
    margin: int = 10  #: free pixels around the box outline [px]
    wall_px: int = 3  #: thickness of the box outline [px]
    speed_max: float = 0.15  #: speed mapped to the top of the colormap [m s^-1] (about A omega)
    font_px: int | None = None  #: overlay text size [px]; None: width / 64, within 12..28 (:attr:`font_size`)

    def __post_init__(self) -> None:
        if not (64 <= int(self.width) <= 8192):
            raise TaichiSegError(f"image width must be 64..8192 px (got {self.width})")
        if self.colour_mode not in COLOUR_MODES:
            raise TaichiSegError(f"unknown colour mode '{self.colour_mode}' (choose from {', '.join(COLOUR_MODES)})")
        if self.font_px is not None and not 6 <= int(self.font_px) <= 200:
            raise TaichiSegError(f"font size must be 6..200 px (got {self.font_px})")
        if not self.speed_max > 0:
            raise TaichiSegError(f"speed_max must be positive (got {self.speed_max})")

    @property
    def font_size(self) -> int:
        """Overlay text size [px]: ``font_px``, or by default one 64th of the width (12..28 px),
        so that a 1280 px movie gets 20 px text. The renderer lowers it where the line would not
        fit (``renderer.fit_overlay_font``)."""
        if self.font_px is not None:
            return int(self.font_px)
        return int(min(28, max(12, round(self.width / 64))))

    @property
    def band_px(self) -> int:
        """Height of the text band [px] (0 without overlay)."""
        return int(round(2.0 * self.font_size)) if self.overlay else 0

    def with_(self, **changes) -> "RenderStyle":
        """A copy with some options changed; ``palette`` may be a name."""
        if "palette" in changes:
            changes["palette"] = palette(changes["palette"])
        return replace(self, **changes)
