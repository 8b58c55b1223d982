"""Rendering: snapshots -> images that look like the paper's photographs, frames and movies.

    from taichi_seg.render import Renderer, render_run, MovieObserver
    img = Renderer(params).render(snapshot, replica=0)          # (H, W, 3) uint8, y up
    render_run("recordings/c2-...", fmt="gif", width=480)       # RUN/movie.gif
    sample_movie(run_dir, "docs/media/c2.gif")                  # < 2 MB, >= 480 px, for the README
    palette_contrast(RenderStyle(palette=palette("paper")))     # WCAG contrast species / plate
    observer = MovieObserver(run_dir, params, fps=25)            # RUN/movie.mp4
    sim.run(10.0, callback=observer, every=1 / 25); observer.close()

The default backend is a Taichi raster kernel (ti.cpu or ti.cuda, no display, no Vulkan); "ggui"
uses Taichi's offscreen Vulkan window where a driver exists, "numpy" needs no kernels at all.
Importing this package does not import Taichi.
"""

from .movie import (FORMATS, MovieObserver, MovieWriter, default_output, load_run, movie_factory, movie_fps,
                    render_run, sample_movie, write_png)
from .renderer import BACKENDS, Renderer
from .scene import Frame, Layout, centre_colour, palette_contrast
from .style import (COLOUR_MODES, MIN_CONTRAST, PALETTES, Palette, RenderStyle, contrast_ratio, palette,
                    relative_luminance)

__all__ = [
    "BACKENDS", "COLOUR_MODES", "FORMATS", "Frame", "Layout", "MIN_CONTRAST", "MovieObserver", "MovieWriter",
    "PALETTES", "Palette", "RenderStyle", "Renderer", "centre_colour", "contrast_ratio", "default_output",
    "load_run", "movie_factory", "movie_fps", "palette", "palette_contrast", "relative_luminance", "render_run",
    "sample_movie", "write_png",
]
