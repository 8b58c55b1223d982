"""``python -m viewer [c1|c2|RUN_DIR] [--arch ...]``: the live viewer, errors as one line."""

import argparse
import sys

from taichi_seg.cli.flags import lift_in_flags
from taichi_seg.errors import TaichiSegError

from .app import main


def run(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="python -m viewer", description="Live viewer of taichi-seg.")
    parser.add_argument("target", nargs="?", default="c2", metavar="c1|c2|RUN_DIR")
    parser.add_argument("--arch", choices=("cpu", "cuda", "auto"), default="auto")
    parser.add_argument("--width", type=int, default=1280)
    parser.add_argument("--palette", default="paper")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)
    try:
        return main(args.target, arch=args.arch, width=args.width, palette=args.palette, seed=args.seed)
    except TaichiSegError as exc:
        print(f"viewer: {lift_in_flags(exc)}", file=sys.stderr)  # quoted arguments as its flags
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(run())
