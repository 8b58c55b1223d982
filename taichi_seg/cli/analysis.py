"""Subcommand ``analyze`` of the ``taichi-seg`` command (``reproduce`` is in :mod:`taichi_seg.cli.sweep`).

``analyze DIR`` writes figures (PNG, PDF) and ``analysis.json`` into a run folder and prints a
short summary.
"""

from __future__ import annotations

from pathlib import Path

from ..runfolder import ANALYSIS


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
    from ..analysis.run import analyze_run

    result = analyze_run(args.folder, k=args.k, figures=not args.no_figures, n_perm=args.permutations)
    print("\n".join(_summary(result)))
    print(Path(args.folder) / ANALYSIS)
    return 0


def add_subcommands(subparsers) -> None:
    """Add ``analyze`` to the ``taichi-seg`` parser."""
    p = subparsers.add_parser("analyze", help="figures and analysis.json for a run folder",
                              description="Escape fits (hill runs) or neighbour-colour statistics (flat C1 "
                                          "runs); writes PNG/PDF figures and analysis.json into the folder.")
    p.add_argument("folder", help="run folder (manifest.json, timeseries.csv, snapshots.npz)")
    p.add_argument("--k", type=int, default=6, help="nearest neighbours per sphere in C1 statistics (default 6)")
    p.add_argument("--permutations", type=int, default=199,
                   help="colour-shuffle permutations at each C1 panel time (default 199)")
    p.add_argument("--no-figures", action="store_true", help="write analysis.json only")
    p.set_defaults(func=cmd_analyze)


__all__ = ["add_subcommands"]
