"""The ``taichi-seg`` command: argparse subcommands, one clear line per error.

The command groups are this package's modules, imported below, one per group (each exposes
``add_subcommands(subparsers)`` and gives every parser it adds ``func=callable(args) -> int``):

- :mod:`.runs`: ``run``, ``resume``, ``list``, ``info``;
- :mod:`.demo`: ``demo`` (and :func:`~taichi_seg.cli.demo.run_demo`);
- :mod:`.analysis`: ``analyze``; :mod:`.render`: ``render``; :mod:`.interop`: ``export``;
- :mod:`.sweep`: ``sweep``, ``calibrate``, ``threshold``, ``reproduce``;
- ``viewer.commands``: ``view``, the one group outside the package, registered by name
  (:data:`VIEWER`): the viewer imports ``taichi_seg``, so ``taichi_seg`` never imports it.

Library errors name arguments, not flags; :mod:`.flags` words them as the command's options.
The groups keep their heavy imports (Taichi, matplotlib, scipy) inside the command functions, so
``taichi-seg --help`` loads only argparse, numpy and the parameter tables.

Errors that are the user's (``TaichiSegError``, bad files) print one line on stderr and exit 2;
``--debug`` shows the traceback instead. Ctrl-C exits 130 and SIGTERM 143 (128 + the signal), each
with one line (the handlers: :mod:`taichi_seg.signals`); running out of memory is one line too. A
reader of stdout that leaves early (``taichi-seg list | head -1``) is not an error: exit 0, nothing
on stderr.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
from typing import Sequence

from .. import signals
from ..errors import TaichiSegError
from . import analysis, demo, interop, render, runs, sweep
from .flags import lift_in_flags

#: The viewer's command group, the one registered by module name: ``viewer`` sits above the
#: package (docs/CONTRACT.md, layer 10), so this string is the only place ``taichi_seg`` names it,
#: and the group is skipped where the viewer is not installed.
VIEWER = "viewer.commands"

#: The command groups in the order of ``--help``: modules, and :data:`VIEWER` by name.
GROUPS = (runs, demo, analysis, render, VIEWER, interop, sweep)


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="taichi-seg",
        description="Segregation by friction on a shaken plate: simulate, analyse, render.",
    )
    parser.add_argument("--debug", action="store_true", help="show full tracebacks on errors")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for group in GROUPS:
        module = _by_name(group) if isinstance(group, str) else group
        if module is not None:
            module.add_subcommands(sub)
    return parser


def _by_name(name: str):
    """The module ``name``, or None when its top-level package is not installed here."""
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as exc:
        if exc.name and (name == exc.name or name.startswith(exc.name + ".")):
            return None
        raise


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the console script; returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    try:
        args = parser.parse_args(argv)  # --help prints, then raises SystemExit(0)
    except SystemExit as exc:
        return _flushed(exc.code if isinstance(exc.code, int) else 2)
    if not getattr(args, "func", None):
        parser.print_help(sys.stderr)
        return 2
    try:
        with signals.catching():
            # flushed here, not at the interpreter's exit: a block-buffered stdout whose reader has
            # left (`taichi-seg list | head -1`, no PYTHONUNBUFFERED) fails inside this handler
            return _flushed(int(args.func(args) or 0))
    except KeyboardInterrupt as exc:
        code, line = signals.exit_status(exc)
        print(f"taichi-seg: {line}", file=sys.stderr)
        return code
    except BrokenPipeError:
        if not _stdout_reader_left():
            if args.debug:
                raise
            print("taichi-seg: error: broken pipe (not stdout: a helper process went away?)", file=sys.stderr)
            return 2
        _silence_stdout()
        return 0
    except MemoryError:
        if args.debug:
            raise
        print("taichi-seg: error: out of memory (a smaller box, fewer spheres or replicas, or smaller "
              "numerics capacities?)", file=sys.stderr)
        return 2
    except (TaichiSegError, OSError) as exc:
        if args.debug:
            raise
        # a soft limit says "pass force=True" and an error may quote `out`: every command words
        # them as its flags (the decorated ones, cli_flags, already have)
        message = lift_in_flags(exc) if isinstance(exc, TaichiSegError) else str(exc)
        print(f"taichi-seg: error: {message}", file=sys.stderr)
        return 2
    except Exception as exc:  # an internal error: still one line unless --debug
        if args.debug:
            raise
        print(f"taichi-seg: internal error: {type(exc).__name__}: {exc} (rerun with --debug for the traceback)",
              file=sys.stderr)
        return 1


def _flushed(code: int) -> int:
    """Flush stdout and return ``code``; 0 when stdout's reader has left (a pipe closed early)."""
    try:
        sys.stdout.flush()
    except BrokenPipeError:
        _silence_stdout()
        return 0
    except (OSError, ValueError):  # no stdout at all (closed, detached): nothing to say there
        pass
    return code


def _stdout_reader_left() -> bool:
    """Whether stdout is a pipe whose reading end is closed (POLLERR on its writing end)."""
    try:
        import select

        poller = select.poll()
        poller.register(sys.stdout.fileno(), 0)
        return any(ev & select.POLLERR for _, ev in poller.poll(0))
    except (AttributeError, OSError, ValueError):
        return True  # cannot tell (no poll here): the usual cause is the reader of stdout


def _silence_stdout() -> None:
    """Point stdout at /dev/null, so that what is still buffered, and the interpreter's final
    flush, go nowhere instead of raising into a closed pipe ("Exception ignored ...")."""
    try:
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
    except (OSError, ValueError):
        pass


__all__ = ["GROUPS", "VIEWER", "build_parser", "main"]
