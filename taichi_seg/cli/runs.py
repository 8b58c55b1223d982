"""Subcommands ``run``, ``resume``, ``list`` and ``info`` of the ``taichi-seg`` command.

Thin wrappers: argument parsing here, the work in :mod:`taichi_seg.recording` and
:mod:`taichi_seg.scenarios`; ``demo`` is :mod:`.demo`. ``run`` and ``resume`` print the run folder on stdout when done;
messages and the progress bar go to stderr.
"""

from __future__ import annotations

import sys

from ..errors import ConfigError, TaichiSegError
from ..params import PROFILE_HELP, PROFILES, parse_overrides, profile_overrides
from .flags import cli_flags


def _groups(text: str | None):
    if text is None:
        return None
    try:
        groups = [int(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise ConfigError(f"--groups must be comma-separated sphere counts, e.g. 25,50,75,100 (got {text!r})") from None
    if not groups:
        raise ConfigError("--groups must name at least one sphere count")
    return groups


def _times(text: str | None, scenario: str, seconds: float | None):
    """``--snapshot-times``: each within the run (0 to its driven time), or an error; a time
    outside would be dropped without a word."""
    if text is None:
        return None
    try:
        times = [float(s) for s in text.split(",") if s.strip()]
    except ValueError:
        raise ConfigError(f"--snapshot-times must be comma-separated seconds, e.g. 60,360,960 (got {text!r})") from None
    if seconds is None:
        from ..scenarios import load_scenario

        seconds = load_scenario(scenario).seconds
    for t in times:
        if seconds > 0 and not 0 <= t <= seconds:
            raise ConfigError(f"--snapshot-times: {t:g} s is outside the run (0 to {seconds:g} s driven); "
                              f"give times within it, or a longer --seconds")
    return times


def movie_observers(movie: bool) -> list:
    """``[taichi_seg.render.movie_factory()]`` for ``--movie`` (else none); one line if the renderer
    is not available here, before anything is written."""
    if not movie:
        return []
    try:
        from ..render import movie_factory  # imported only for --movie: the renderer has its own kernels
    except ImportError as exc:
        raise TaichiSegError(f"--movie needs taichi_seg.render.MovieObserver, which is not available "
                             f"here ({exc}); record with --snapshot-every and render later") from None
    return [movie_factory()]


@cli_flags()
def cmd_run(args) -> int:
    from ..recording import progress_wanted, run_scenario

    path = run_scenario(
        args.scenario, seconds=args.seconds, replicas=args.replicas, seed=args.seed, variant=args.variant,
        overrides={**parse_overrides(args.set), **profile_overrides(args.profile)}, n_smooth=args.n_smooth,
        n_rough=args.n_rough, groups=_groups(args.groups),
        out=args.out, arch=args.arch, threads=args.threads,
        snapshot_times=_times(args.snapshot_times, args.scenario, args.seconds),
        snapshot_every=args.snapshot_every, sample_every=args.sample_every, equilibration=args.equilibration,
        checkpoint_every=args.checkpoint_every, progress=progress_wanted(args.quiet),
        observers=movie_observers(args.movie),
        command=["taichi-seg", *sys.argv[1:]], force=args.force,
    )
    print(path)
    return 0


@cli_flags()
def cmd_resume(args) -> int:
    from ..recording import progress_wanted, resume_run

    print(resume_run(args.folder, checkpoint_every=args.checkpoint_every, progress=progress_wanted(args.quiet),
                     observers=movie_observers(args.movie), force=args.force))
    return 0


def cmd_list(args) -> int:
    from ..scenarios import list_scenarios

    scenarios = list_scenarios()
    width = max((len(name) for name, _, _ in scenarios), default=0)
    for name, description, variants in scenarios:
        print(f"{name:<{width}}  {description}")
        for vname, vdesc in variants:
            print(f"  --variant {vname:<22} {vdesc}")
    return 0


def cmd_info(args) -> int:
    from ..recording import summarize

    print(summarize(args.folder))
    return 0


def add_subcommands(subparsers) -> None:
    """Add ``run``, ``resume``, ``list``, ``info`` to the ``taichi-seg`` parser."""
    p = subparsers.add_parser("run", help="run a scenario (c1, c2, c2-light or a scenario .toml) into a run folder",
                              description="Equilibrate, assign species and drive a scenario; record a run folder.")
    p.add_argument("scenario", help="c1, c2, c2-light (see `taichi-seg list`) or a scenario .toml file")
    p.add_argument("--seconds", type=float, help="driven simulated time [s] (default: the scenario's)")
    p.add_argument("--replicas", type=int, help="seeds (per group for c2-light; default: the scenario's)")
    p.add_argument("--seed", type=int, default=0, help="seed of replica 0; replica r uses seed + r (default 0)")
    p.add_argument("--arch", default="cpu", choices=("cpu", "cuda", "auto"), help="Taichi backend (default cpu)")
    p.add_argument("--threads", type=int, help="CPU threads for Taichi (default: all cores)")
    p.add_argument("--variant", help="a named variant of the scenario, e.g. no-sliding, no-rolling-friction")
    p.add_argument("--set", action="append", metavar="KEY=VALUE",
                   help="parameter override in SI units, e.g. drive.amplitude=0.02 (repeatable)")
    p.add_argument("--profile", choices=tuple(PROFILES), help=PROFILE_HELP + " (none: the config's)")
    p.add_argument("--n-smooth", type=int, help="number of smooth (light) spheres")
    p.add_argument("--n-rough", type=int, help="number of rough (dark) spheres")
    p.add_argument("--groups", help="replica-group sizes (smooth spheres), e.g. 25,50,75,100 (c2-light)")
    p.add_argument("--out", help="the run folder to create (default recordings/<scenario>-<UTC time>)")
    p.add_argument("--snapshot-times", help="requested snapshot times [s], comma-separated")
    p.add_argument("--snapshot-every", type=float, help="also save a movie frame every S simulated seconds")
    p.add_argument("--sample-every", type=float, help="timeseries interval [s] (default: the scenario's)")
    p.add_argument("--equilibration", type=float, help="frictionless settling time before t = 0 [s]")
    p.add_argument("--checkpoint-every", type=float, default=60.0,
                   help="wall seconds between checkpoints (default 60; 0: only at the end)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--movie", action="store_true", help="render a movie of the frames (taichi_seg.render)")
    p.add_argument("--force", action="store_true",
                   help="run even past the cost limits (steps, replicas, memory; taichi_seg/limits.py)")
    p.set_defaults(func=cmd_run)

    p = subparsers.add_parser("resume", help="continue a killed or interrupted run from its latest checkpoint")
    p.add_argument("folder", help="run folder")
    p.add_argument("--checkpoint-every", type=float, help="wall seconds between checkpoints (default 60)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--movie", action="store_true", help="render a movie of the remaining frames")
    p.add_argument("--force", action="store_true",
                   help="take over a lock that cannot be checked (another host); a stale lock here is taken anyway")
    p.set_defaults(func=cmd_resume)

    p = subparsers.add_parser("list", help="shipped scenarios and their variants")
    p.set_defaults(func=cmd_list)

    p = subparsers.add_parser("info", help="summary of a run folder")
    p.add_argument("folder", help="run folder")
    p.set_defaults(func=cmd_info)


__all__ = ["add_subcommands"]
