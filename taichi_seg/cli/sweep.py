"""Subcommands ``sweep``, ``calibrate``, ``threshold`` and ``reproduce`` of the ``taichi-seg`` command.

Argument parsing only; the work is in :mod:`taichi_seg.sweep`'s :mod:`~taichi_seg.sweep.core`,
:mod:`~taichi_seg.sweep.calibrate`, :mod:`~taichi_seg.sweep.threshold` and :mod:`~taichi_seg.sweep.reproduce`.
``sweep`` and ``calibrate`` print their folder on stdout when done; progress goes to stderr.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
from pathlib import Path

from ..errors import ConfigError, TaichiSegError
from ..params import PROFILE_HELP, PROFILES, parse_override, parse_overrides, profile_overrides
from .flags import cli_flags


def _stamp() -> str:
    from ..runfolder import utc_stamp

    return utc_stamp()


def _executor(args):
    from ..sweep.executors import make_executor

    return make_executor(args.executor, args.workers, args.scheduler)


def _add_execution(p) -> None:
    p.add_argument("--executor", choices=("local", "dask"), default="local",
                   help="local worker processes or a dask.distributed cluster")
    p.add_argument("--scheduler", metavar="ADDRESS", help="dask scheduler address (none: a LocalCluster)")
    p.add_argument("--workers", type=int, default=2, help="local processes or LocalCluster workers")
    p.add_argument("--max-replicas", type=int, default=32, help="most replicas in one Simulation")
    p.add_argument("--sample-every", type=float, default=5.0, help="count sampling interval [s]")
    p.add_argument("--seed", type=int, default=0, help="seed of the first seed replica")
    p.add_argument("--n-smooth", type=int, help="smooth spheres per replica (none: the scenario's)")
    p.add_argument("--n-rough", type=int, help="rough spheres per replica (none: the scenario's)")
    p.add_argument("--equilibration", type=float, help="settling time [s] (none: the scenario's)")
    p.add_argument("--profile", choices=tuple(PROFILES), help=PROFILE_HELP + " (none: the configs')")


@cli_flags(axis="--grid", axes="--grid", kind="--executor")
def cmd_sweep(args) -> int:
    from ..sweep.core import SweepSpec, run_sweep
    from ..sweep.grid import parse_axis

    if not args.grid:
        raise ConfigError("sweep needs at least one --grid key=lo:hi:n")
    spec = SweepSpec(args.scenario, axes=tuple(parse_axis(g) for g in args.grid), seeds=args.seeds, seed=args.seed,
                     seconds=args.seconds, sample_every=args.sample_every, equilibration=args.equilibration,
                     overrides={**parse_overrides(args.set), **profile_overrides(args.profile)},
                     n_smooth=args.n_smooth, n_rough=args.n_rough,
                     max_replicas=args.max_replicas, arch=args.arch, force=args.force,
                     checkpoint_every=args.checkpoint_every)
    out = args.out or Path("recordings") / "sweeps" / f"{Path(args.scenario).stem}-{_stamp()}"
    path = run_sweep(spec, out, _executor(args), command=["taichi-seg", *sys.argv[1:]],
                     figures=not args.no_figures)
    print(path)
    return 0


def _once(out: dict, key: str, value, option: str) -> None:
    if key in out:
        raise ConfigError(f"{option} gives {key} twice; give each key once")
    out[key] = value


def _ranges(items) -> dict:
    out: dict = {}
    for text in items or ():
        key, _, raw = text.partition("=")
        try:
            lo, hi = (float(v) for v in raw.split(":"))
        except ValueError:
            raise ConfigError(f"--range '{text}' must look like key=lo:hi") from None
        _once(out, key.strip(), (lo, hi), "--range")
    return out


def _choices(items) -> dict:
    out: dict = {}
    for text in items or ():
        key, _, raw = text.partition("=")
        vals = tuple(parse_override(f"{key}={v.strip()}")[1] for v in raw.split(",") if v.strip())
        if not vals or not key.strip():
            raise ConfigError(f"--choices '{text}' must look like key=a,b")
        if len(set(map(repr, vals))) != len(vals):
            raise ConfigError(f"--choices '{text}' names a value twice")
        _once(out, key.strip(), vals, "--choices")
    return out


@cli_flags(overrides="--fix", fixed="--fix", box="--range", kind="--executor")
def cmd_calibrate(args) -> int:
    from ..sweep.calibrate import DEFAULT_BOX, DEFAULT_CHOICES, calibrate
    from ..sweep.grid import check_keys

    ranges, picks, fixed = _ranges(args.range), _choices(args.choices), parse_overrides(args.fix, "fixed")
    check_keys([("`fixed`", k) for k in fixed] + [("`box`", k) for k in ranges] + [("`choices`", k) for k in picks])
    # a key the user searches in one way replaces the default search of it in the other
    box = {k: v for k, v in DEFAULT_BOX.items() if k not in picks}
    box.update(ranges)
    choices = {k: v for k, v in DEFAULT_CHOICES.items() if k not in ranges}
    choices.update(picks)
    out = args.out or Path("recordings") / "sweeps" / f"calibrate-{Path(args.scenario).stem}-{_stamp()}"
    result = calibrate(args.scenario, out, points=args.points, seconds=args.seconds, seeds=args.seeds,
                       coarse_seconds=args.coarse_seconds, coarse_seeds=args.coarse_seeds,
                       coarse_fraction=args.coarse_fraction, refine=args.refine, shrink=args.shrink, box=box,
                       choices=choices, fixed={**fixed, **profile_overrides(args.profile)},
                       seed=args.seed, sample_every=args.sample_every,
                       executor=_executor(args), max_replicas=args.max_replicas, result_path=args.result,
                       command=["taichi-seg", *sys.argv[1:]], n_smooth=args.n_smooth, n_rough=args.n_rough,
                       equilibration=args.equilibration, target=args.target, force=args.force)
    print(f"{result['verdict']}: misfit {result['misfit']:.3f} (light rms {result['light_rms']:.3f}, "
          f"dark left {result['dark_end']:.2f}, light left {result['light_end']:.2f}, "
          f"regime {result['regime'] or 'undetermined'}); "
          f"{json.dumps(result['overrides'])}", file=sys.stderr)
    print(out)
    return 0


@cli_flags(gammas="--gamma")
def cmd_threshold(args) -> int:
    from ..sweep.threshold import lone_sphere_thresholds, parse_gammas, threshold_text

    result = lone_sphere_thresholds(args.scenario, parse_gammas(args.gamma), seconds=args.seconds,
                                    starts=args.starts, overrides=parse_overrides(args.set), arch=args.arch,
                                    seed=args.seed, force=args.force)
    print(threshold_text(result))
    if args.json:
        Path(args.json).write_text(json.dumps(result, indent=1) + "\n")
    return 0


#: The second column shipped with the package: the c2-dilute regime (docs/results/c2-mechanism/).
#: The calibration search's best point (``sweep/calibration_result.json``) does not match the
#: paper and stays available with ``--calibrated``.
SHIPPED_CALIBRATION = Path(__file__).resolve().parent.parent / "scenarios" / "second_column.json"


def cmd_reproduce(args) -> int:
    from ..sweep.reproduce import load_calibration, load_runner, reproduce

    size = "full" if args.full else ("tiny" if args.tiny else "quick")
    load_runner()  # fails with one line before anything is created
    calibrated = args.calibrated
    if calibrated is None and not args.no_calibrated and SHIPPED_CALIBRATION.is_file():
        calibrated = SHIPPED_CALIBRATION
    calibration = load_calibration(calibrated) if calibrated else None
    if args.workers < 1:
        raise TaichiSegError(f"--workers must be >= 1 (got {args.workers})")
    out = Path(args.out) if args.out else Path("recordings") / ("reproduce-" + _stamp())
    log = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    log(f"reproduce: runs and report in {out} (rerun with --out {out} to reuse and resume them)")
    report = reproduce(out, size=size, arch=args.arch, calibration=calibration, workers=args.workers,
                       progress=not args.quiet and args.workers == 1, profile=args.profile,
                       log=log, only=args.only.split(",") if args.only else None)
    print(report)
    if args.gallery:
        from ..analysis.gallery import write_gallery

        readme = write_gallery(out, args.gallery, command="taichi-seg " + " ".join(
            shlex.quote(a) for a in sys.argv[1:]))
        log(f"reproduce: gallery in {readme}")
    return 0


def add_subcommands(subparsers) -> None:
    p = subparsers.add_parser("sweep", help="batched parameter sweep: segregation map, escape fits, report",
                              formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("scenario", help="scenario name or path (c2)")
    p.add_argument("--grid", action="append", metavar="KEY=LO:HI:N",
                   help="swept key (repeat); also KEY=a,b,c; drive.gamma sweeps Gamma via the amplitude")
    p.add_argument("--seeds", type=int, default=4, help="seeds per point")
    p.add_argument("--seconds", type=float, default=600.0, help="driven time [s]")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="fixed override for every point (drive.gamma=G sets the amplitude for Gamma G)")
    p.add_argument("--out", help="sweep folder (resumed if it holds the same sweep)")
    p.add_argument("--arch", default="cpu", help="cpu or cuda")
    p.add_argument("--no-figures", action="store_true", help="skip figures and report")
    p.add_argument("--force", action="store_true", help="run even past the cost limits (taichi_seg/limits.py)")
    p.add_argument("--checkpoint-every", type=float, default=300.0,
                   help="wall seconds between a batch's checkpoints (0: none); a stopped batch goes on from its own")
    _add_execution(p)
    p.set_defaults(func=cmd_sweep)

    p = subparsers.add_parser("calibrate", help="search the paper's uncertainties and open choices for its C2 outcome",
                              formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("scenario", help="scenario to calibrate (c2)")
    p.add_argument("--points", type=int, default=24, help="parameter points in all (budget)")
    p.add_argument("--seconds", type=float, default=600.0, help="driven time of the fine stage [s] (budget)")
    p.add_argument("--seeds", type=int, default=4, help="seeds of the fine stage (budget)")
    p.add_argument("--coarse-seconds", type=float, help="driven time of the coarse stage [s] (none: seconds/2)")
    p.add_argument("--coarse-seeds", type=int, default=1, help="seeds of the coarse stage")
    p.add_argument("--coarse-fraction", type=float, default=2 / 3, help="share of the points in the coarse stage")
    p.add_argument("--refine", type=int, default=2, help="coarse points the fine stage refines around")
    p.add_argument("--shrink", type=float, default=0.25, help="width of the refinement box (fraction of the box)")
    p.add_argument("--fix", action="append", metavar="KEY=VALUE", help="fix a key (taken out of the search)")
    p.add_argument("--range", action="append", metavar="KEY=LO:HI", help="set or add a continuous range")
    p.add_argument("--choices", action="append", metavar="KEY=A,B", help="set or add a discrete choice")
    p.add_argument("--out", help="calibration folder (stage1/, stage2/, calibration.json)")
    p.add_argument("--result", help="also write the result JSON here")
    p.add_argument("--target", choices=("fractions", "anatomy"), default="fractions",
                   help="misfit: the paper's curves, or the escape anatomy (light rate and kappa, MODEL.md 13)")
    p.add_argument("--force", action="store_true", help="run even past the cost limits (taichi_seg/limits.py)")
    _add_execution(p)
    p.set_defaults(func=cmd_calibrate)

    p = subparsers.add_parser("threshold", help="lone-sphere escape threshold in Gamma for each species",
                              formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("scenario", help="scenario (c2)")
    p.add_argument("--gamma", default="0.09:0.14:11", help="Gamma values lo:hi:n or a,b,c")
    p.add_argument("--seconds", type=float, default=60.0, help="time given to each sphere [s]")
    p.add_argument("--starts", type=int, default=1, help="starting places (1: against the left wall)")
    p.add_argument("--set", action="append", metavar="KEY=VALUE", help="parameter override")
    p.add_argument("--seed", type=int, default=0, help="seed of the random starting places")
    p.add_argument("--arch", default="cpu", help="cpu or cuda")
    p.add_argument("--json", help="write the result as JSON here")
    p.add_argument("--force", action="store_true", help="run even past the cost limits (taichi_seg/limits.py)")
    p.set_defaults(func=cmd_threshold)

    p = subparsers.add_parser("reproduce", help="rerun the paper's study and write report.md",
                              description="Run c1, c2, c2-light and the two ablations, analyse them and write "
                                          "report.md comparing our numbers with the paper's. It first prints "
                                          "an estimate of the wall time measured on this machine, then one line "
                                          "per finished run with an ETA (on stderr, also with --quiet). Rerun "
                                          "with the same --out to reuse finished runs and resume interrupted "
                                          "ones; an interrupted reproduce (Ctrl-C, SIGTERM) still writes a "
                                          "partial report.md naming the missing rows.")
    size = p.add_mutually_exclusive_group()
    size.add_argument("--quick", action="store_true",
                      help="reduced times and counts (default); tens of minutes on 2 CPU cores, the estimate for "
                           "this machine is printed before it starts")
    size.add_argument("--full", action="store_true", help="the paper's protocol (hours on a CPU)")
    size.add_argument("--tiny", action="store_true", help="smoke test in seconds; the numbers mean nothing")
    p.add_argument("--arch", default="cpu", choices=("cpu", "cuda", "auto"), help="Taichi backend (default cpu)")
    p.add_argument("--profile", choices=tuple(PROFILES), help=PROFILE_HELP + " (none: the configs')")
    p.add_argument("--out", help="folder for the runs and report.md (default recordings/reproduce-<UTC time>)")
    p.add_argument("--calibrated", metavar="FILE",
                   help='JSON {"name", "how", "overrides": {dotted key: value}, "scenarios": {"c2": NAME}}: '
                        "run this parameter set (and scenarios) as the second column (default: the shipped "
                        "c2-dilute column, taichi_seg/scenarios/second_column.json; the calibration search's "
                        "best point is taichi_seg/sweep/calibration_result.json)")
    p.add_argument("--no-calibrated", action="store_true",
                   help="skip the second column (only the paper's parameters)")
    p.add_argument("--gallery", metavar="DIR",
                   help="also write the gallery (README.md walking through the paper's figures, with the "
                        "small files a reader needs) into DIR, e.g. docs/results/paper")
    p.add_argument("--workers", type=int, default=2,
                   help="runs at once, each in its own process (default 2: one per core here)")
    p.add_argument("--only", metavar="ROWS",
                   help="run only these rows, comma-separated (c1, c2, c2-light, c2-no-sliding, "
                        "c2-no-rolling-friction); the report names the others as missing until a call "
                        "with the same --out runs them")
    p.add_argument("--quiet", action="store_true",
                   help="no progress bars (the estimate and one line per finished run still go to stderr)")
    p.set_defaults(func=cmd_reproduce)


__all__ = ["add_subcommands"]
