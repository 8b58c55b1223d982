"""Subcommands ``analyze`` and ``reproduce`` of the ``taichi-seg`` command.

``analyze DIR`` writes figures (PNG, PDF) and ``analysis.json`` into a run folder and prints a
short summary. ``reproduce`` runs c1, c2, c2-light and both ablations through the scenario runner
(``taichi_seg.recording.run_scenario``, imported only when needed), analyses them and writes
``report.md``; if the runner cannot be imported it fails with one line saying so.
"""

from __future__ import annotations

import shlex
import sys
from pathlib import Path

from ..errors import TaichiSegError
from ..params import PROFILE_HELP, PROFILES
from ..runfolder import ANALYSIS, utc_stamp

#: The second column shipped with the package: the c2-dilute regime (docs/results/c2-mechanism/).
#: The calibration search's best point (``sweep/calibration_result.json``) does not match the
#: paper and stays available with ``--calibrated``.
SHIPPED_CALIBRATION = Path(__file__).resolve().parent.parent / "scenarios" / "second_column.json"


def _summary(result: dict) -> list[str]:
    lines = [f"{result['run']}: {result.get('scenario')} ({result.get('status')}), {result['replicas']} replicas, "
             f"t_end = {result['time_end']:.4g} s"]
    for g in (result.get("escape") or {}).get("groups", []):
        lab = ", ".join(f"{k}={v}" for k, v in (g.get("label") or {}).items()) or "all"
        for sp, ens in g["species"].items():
            fit = ens.get("fit") or {}
            frac = ens["fraction_left_end"]
            b, c = fit.get("b"), fit.get("c")
            fit_text = f"b = {b:.4g}, c = {c:.4g}" if b is not None and c is not None else "no fit"
            left = f"{frac['mean']:.2f}" if frac.get("mean") is not None else "n/a"
            lines.append(f"  [{lab}] {sp}: N0 = {ens['n0']:g}, left at end {left}, {fit_text}")
    shared = (result.get("escape") or {}).get("light_only_shared_fit")
    if shared and shared.get("b") is not None:
        lines.append(f"  light only, shared fit: b = {shared['b']:.4g}, c = {shared['c']:.4g}")
    for p in (result.get("mixing") or {}).get("panels", []):
        mix = p.get("mixing_index_mean")
        pv = p.get("shuffle_p_min")
        lines.append(f"  t = {p['time']:.0f} s: mixing index {mix if mix is None else round(mix, 3)}, "
                     f"shuffle p (min over replicas) {pv}")
    if result.get("figures"):
        lines.append(f"  figures: {', '.join(result['figures'])}")
    return lines


def cmd_analyze(args) -> int:
    from .run import analyze_run

    result = analyze_run(args.folder, k=args.k, figures=not args.no_figures, n_perm=args.permutations)
    print("\n".join(_summary(result)))
    print(Path(args.folder) / ANALYSIS)
    return 0


def cmd_reproduce(args) -> int:
    from .report import load_calibration, load_runner, reproduce

    size = "full" if args.full else ("tiny" if args.tiny else "quick")
    load_runner()  # fails with one line before anything is created
    calibrated = args.calibrated
    if calibrated is None and not args.no_calibrated and SHIPPED_CALIBRATION.is_file():
        calibrated = SHIPPED_CALIBRATION
    calibration = load_calibration(calibrated) if calibrated else None
    if args.workers < 1:
        raise TaichiSegError(f"--workers must be >= 1 (got {args.workers})")
    out = Path(args.out) if args.out else Path("recordings") / (
        "reproduce-" + utc_stamp())
    log = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    log(f"reproduce: runs and report in {out} (rerun with --out {out} to reuse and resume them)")
    report = reproduce(out, size=size, arch=args.arch, calibration=calibration, workers=args.workers,
                       progress=not args.quiet and args.workers == 1, profile=args.profile,
                       log=log)
    print(report)
    if args.gallery:
        from .gallery import write_gallery

        readme = write_gallery(out, args.gallery, command="taichi-seg " + " ".join(
            shlex.quote(a) for a in sys.argv[1:]))
        log(f"reproduce: gallery in {readme}")
    return 0


def add_subcommands(subparsers) -> None:
    """Add ``analyze`` and ``reproduce`` to the ``taichi-seg`` parser."""
    p = subparsers.add_parser("analyze", help="figures and analysis.json for a run folder",
                              description="Escape fits (hill runs) or neighbour-colour statistics (flat C1 "
                                          "runs); writes PNG/PDF figures and analysis.json into the folder.")
    p.add_argument("folder", help="run folder (manifest.json, timeseries.csv, snapshots.npz)")
    p.add_argument("--k", type=int, default=6, help="nearest neighbours per sphere in C1 statistics (default 6)")
    p.add_argument("--permutations", type=int, default=199,
                   help="colour-shuffle permutations at each C1 panel time (default 199)")
    p.add_argument("--no-figures", action="store_true", help="write analysis.json only")
    p.set_defaults(func=cmd_analyze)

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
    p.add_argument("--quiet", action="store_true",
                   help="no progress bars (the estimate and one line per finished run still go to stderr)")
    p.set_defaults(func=cmd_reproduce)


__all__ = ["add_subcommands"]
