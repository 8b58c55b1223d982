"""CLI subcommand ``render`` (film a run folder). ``view`` lives above the package, in ``viewer.commands``."""

from __future__ import annotations

import argparse
import sys

from ..render.movie import FORMATS
from ..render.style import COLOUR_MODES, PALETTES


def add_subcommands(subparsers) -> None:
    p = subparsers.add_parser("render", help="render a run folder's snapshots to frames, MP4 or GIF",
                              description="Render the snapshots of a run folder to "
                                          "RUN/movie.mp4, RUN/movie.gif or RUN/frames/000000.png ...")
    p.add_argument("run_dir", metavar="DIR", help="run folder (recordings/<scenario>-<time>/)")
    p.add_argument("--fps", type=float, default=None, help="frames per second (default: real time)")
    p.add_argument("--format", dest="fmt", choices=FORMATS, default="mp4", help="output kind (default mp4)")
    p.add_argument("--replica", type=int, default=0, help="replica to draw (default 0)")
    p.add_argument("--palette", choices=sorted(PALETTES), default="paper", help="colours (default paper)")
    p.add_argument("--colour", dest="colour_mode", choices=COLOUR_MODES, default="species",
                   help="colour spheres by species, speed or rolling state")
    p.add_argument("--width", type=int, default=1024, help="image width in pixels (default 1024)")
    p.add_argument("--quality", type=float, default=7.0,
                   help="MP4 quality 1-10 (H.264 crf = 51 (1 - q/10); default 7 = crf 15, 4.5 = crf 28)")
    p.add_argument("--stride", type=int, default=1, help="use every n-th snapshot")
    p.add_argument("--start", type=float, default=None, help="first time to film [s]")
    p.add_argument("--end", type=float, default=None, help="last time to film [s]")
    p.add_argument("--out", default=None, help="output path (default inside DIR)")
    p.add_argument("--backend", choices=("taichi", "ggui", "numpy"), default="taichi",
                   help="raster backend (default: the Taichi kernel)")
    p.add_argument("--arch", choices=("cpu", "cuda", "auto"), default="cpu", help="Taichi arch (default cpu)")
    p.set_defaults(func=_render)


def _render(args: argparse.Namespace) -> int:
    from ..render.movie import render_run

    out = render_run(args.run_dir, fps=args.fps, fmt=args.fmt, replica=args.replica, out=args.out,
                     stride=args.stride, start=args.start, end=args.end, backend=args.backend, arch=args.arch,
                     progress=sys.stderr.isatty(), palette=args.palette, colour_mode=args.colour_mode,
                     width=args.width, quality=args.quality)
    print(out)
    return 0
