"""Palettes and drawing options of the renderer (pure data, no Taichi).

A :class:`Palette` holds the colours of one look, as linear RGB triples in [0, 1]. ``"paper"``
imitates the photographs of Kondic et al. (EPL 2003): a pale plate, bright steel smooth spheres and
dark rough ones. ``"colorblind"`` uses the Okabe-Ito pair orange/blue, which keeps the
light/dark order in greyscale and is distinguishable with every common colour-vision deficiency.
:class:`RenderStyle` gathers the size and the options; both are frozen and cheap to copy.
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
        name="paper", smooth=(0.82, 0.83, 0.85), rough=(0.16, 0.16, 0.18), plate=(0.93, 0.92, 0.88),
        wall=(0.28, 0.28, 0.30), band=(0.985, 0.98, 0.97), text=(0.08, 0.08, 0.10), crest=(0.55, 0.50, 0.42),
    ),
    "colorblind": Palette(
        name="colorblind", smooth=(0.90, 0.62, 0.00), rough=(0.00, 0.30, 0.55), plate=(0.94, 0.94, 0.92),
        wall=(0.25, 0.25, 0.25), band=(1.0, 1.0, 1.0), text=(0.0, 0.0, 0.0), crest=(0.45, 0.45, 0.45),
        rolling=(0.34, 0.71, 0.91), sliding=(0.84, 0.37, 0.00),
    ),
    "contrast": Palette(
        name="contrast", smooth=(1.0, 1.0, 1.0), rough=(0.0, 0.0, 0.0), plate=(0.62, 0.64, 0.66),
        wall=(0.10, 0.10, 0.10), band=(1.0, 1.0, 1.0), text=(0.0, 0.0, 0.0), crest=(0.30, 0.30, 0.30),
    ),
}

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
    font_px: int = 14  #: overlay text size [px]

    def __post_init__(self) -> None:
        if not (64 <= int(self.width) <= 8192):
            raise TaichiSegError(f"image width must be 64..8192 px (got {self.width})")
        if self.colour_mode not in COLOUR_MODES:
            raise TaichiSegError(f"unknown colour mode '{self.colour_mode}' (choose from {', '.join(COLOUR_MODES)})")
        if not self.speed_max > 0:
            raise TaichiSegError(f"speed_max must be positive (got {self.speed_max})")

    @property
    def band_px(self) -> int:
        """Height of the text band [px] (0 without overlay)."""
        return int(round(2.0 * self.font_px)) if self.overlay else 0

    def with_(self, **changes) -> "RenderStyle":
        """A copy with some options changed; ``palette`` may be a name."""
        if "palette" in changes:
            changes["palette"] = palette(changes["palette"])
        return replace(self, **changes)
