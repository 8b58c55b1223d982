"""``taichi-seg demo``: a short C1 and C2 run with movies and figures, the README's main job.

Runs both experiments of the paper briefly (C1: 2000 spheres, 10 s; C2: 2 seeds of 50 + 50
spheres, 60 s), analyses them and films them, all under ``recordings/demo-<UTC stamp>/``:

    c1/  c2/                     run folders (manifest.json, timeseries.csv, snapshots.npz, ...)
    c1/analysis.json, figures    neighbour statistics (C1), escape curves and fits (C2)
    c1.mp4  c2.mp4               movies of replica 0

``--quick`` shrinks everything to seconds of wall time (the test suite uses it). The full paper
protocols are ``taichi-seg run c1 --seconds 960`` and ``taichi-seg reproduce --full``.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from ..errors import TaichiSegError
from ..runfolder import utc_stamp

#: (scenario, run options) of the demo; "quick" is for tests and smoke checks.
PLANS = {
    "full": {
        "c1": dict(seconds=10.0, replicas=1, snapshot_every=0.1, sample_every=0.5),
        "c2": dict(seconds=60.0, replicas=2, snapshot_every=0.25, sample_every=1.0),
    },
    "quick": {
        "c1": dict(seconds=0.2, replicas=1, n_smooth=60, n_rough=60, snapshot_every=0.05,
                   sample_every=0.05, equilibration=0.05),
        "c2": dict(seconds=0.3, replicas=2, n_smooth=10, n_rough=10, snapshot_every=0.05,
                   sample_every=0.05, equilibration=0.05),
    },
}


def run_demo(out: Path | None = None, quick: bool = False, arch: str = "cpu", progress: bool = False,
             movie_format: str = "mp4") -> Path:
    """Run, analyse and film the demo; returns the demo folder."""
    from ..analysis.run import analyze_run
    from ..run.session import run_scenario
    from ..render.movie import render_run

    plans = PLANS["quick" if quick else "full"]
    if out is None:
        stamp = utc_stamp()
        out = Path("recordings") / f"demo-{stamp}"
    out = Path(out)
    if out.exists() and any(out.iterdir()):
        raise TaichiSegError(f"{out} exists and is not empty; choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    for name, options in plans.items():
        start = time.perf_counter()
        _say(f"demo: running {name} ({options['seconds']:g} s simulated, {options['replicas']} replica(s))")
        run_dir = run_scenario(name, out=out / name, arch=arch, progress=progress, checkpoint_every=60.0,
                               command=["taichi-seg", "demo"] + (["--quick"] if quick else []), **options)
        analyze_run(run_dir)
        movie = render_run(run_dir, fmt=movie_format, out=out / f"{name}.{movie_format}")
        _say(f"demo: {name} done in {time.perf_counter() - start:.0f} s -> {run_dir}, {movie}")
    return out


def _say(text: str) -> None:
    print(text, file=sys.stderr, flush=True)


def _cmd(args: argparse.Namespace) -> int:
    from ..run.writers import progress_wanted

    path = run_demo(out=args.out, quick=args.quick, arch=args.arch, progress=progress_wanted(args.quiet),
                    movie_format=args.format)
    print(path)
    return 0


def add_subcommands(subparsers) -> None:
    p = subparsers.add_parser("demo", help="short C1 and C2 runs with movies and figures under recordings/",
                              description=__doc__.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help="tiny sizes, seconds of wall time")
    p.add_argument("--out", type=Path, default=None, help="demo folder (default recordings/demo-<stamp>)")
    p.add_argument("--arch", default="cpu", choices=("cpu", "cuda", "auto"))
    p.add_argument("--format", default="mp4", choices=("mp4", "gif"), help="movie format")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=_cmd)
