"""CLI subcommand ``view`` (the live GGUI viewer), registered by ``taichi_seg.cli`` by module name.

The viewer sits above the package: it imports ``taichi_seg``, never the reverse. ``taichi_seg.cli``
names this module once, in ``taichi_seg.cli.VIEWER`` (one of its ``GROUPS``), and imports it only
while building the parser, so ``taichi-seg view`` works while no module of ``taichi_seg`` imports
``viewer``; without the viewer installed the command is left out.
"""

from __future__ import annotations

import argparse

from taichi_seg.render.style import PALETTES


def add_subcommands(subparsers) -> None:
    """Add ``view`` to the ``taichi-seg`` parser."""
    v = subparsers.add_parser("view", help="live GGUI viewer of c1, c2 or a run folder",
                              description="Open a window that runs c1/c2 live, or replays a run folder.")
    v.add_argument("target", nargs="?", default="c2", metavar="c1|c2|RUN_DIR",
                   help="scenario to simulate live, or a run folder to replay (default c2)")
    v.add_argument("--arch", choices=("cpu", "cuda", "auto"), default="auto", help="Taichi arch (default auto)")
    v.add_argument("--width", type=int, default=1280, help="window width in pixels (default 1280)")
    v.add_argument("--palette", choices=sorted(PALETTES), default="paper", help="colours (default paper)")
    v.add_argument("--seed", type=int, default=0, help="seed of the initial state (default 0)")
    v.set_defaults(func=_view)


def _view(args: argparse.Namespace) -> int:
    from .app import main as view_main

    return view_main(args.target, arch=args.arch, width=args.width, palette=args.palette, seed=args.seed)
