"""Library errors in the command line's terms: an argument's name becomes the command's flag.

A library error names the argument at fault, never a flag (docs/CONTRACT.md, *Parameters*), in
one of three ways: a ``ConfigError`` whose :attr:`~taichi_seg.errors.ConfigError.argument` is
``"overrides"`` starts with that word; one that a keyword lifts
(:attr:`~taichi_seg.errors.ConfigError.lifted_by`, ``"force"``: the soft limits of
:mod:`taichi_seg.limits`) ends with ``pass force=True ...``; and any
:class:`~taichi_seg.errors.TaichiSegError` quotes the arguments in
:attr:`~taichi_seg.errors.TaichiSegError.arguments` as ```name``` anywhere in its message
(``drive.amplitude (in `overrides`) and drive.gamma (in `axes`)``). A command decorated with
:func:`cli_flags` puts its own option in each place (``--set``, ``--grid``, ``--force``);
:func:`lift_in_flags` does the last two alone, for the commands without a table (their
options are ``--`` plus the argument's name).
"""

from __future__ import annotations

import functools
from typing import Mapping

from ..errors import ConfigError, TaichiSegError

#: Flags of the library arguments whose option is not ``--`` plus the name with hyphens.
DEFAULT_FLAGS = {"overrides": "--set"}


def flag(name: str, table: Mapping[str, str] = DEFAULT_FLAGS) -> str:
    """The option that gives library argument ``name``: ``table``'s, else ``--`` plus the name
    with hyphens (``n_smooth`` -> ``--n-smooth``)."""
    return table.get(name, "--" + name.replace("_", "-"))


def lift_in_flags(exc: TaichiSegError, table: Mapping[str, str] = DEFAULT_FLAGS) -> str:
    """``exc``'s message with its ``pass <argument>=True`` hint naming the flag instead (``pass
    --force``) and each argument it quotes (```out```) named by its flag (``--out``)."""
    message = str(exc)
    lifted_by = getattr(exc, "lifted_by", None)
    if lifted_by:
        message = message.replace(f"pass {lifted_by}=True", f"pass {flag(lifted_by, table)}")
    for name in getattr(exc, "arguments", ()):
        message = message.replace(f"`{name}`", flag(name, table))
    return message


def in_flags(exc: TaichiSegError, table: Mapping[str, str] = DEFAULT_FLAGS) -> str:
    """``exc``'s message in a command's terms: the argument it starts with, the one that lifts it
    and the ones it quotes, each named by its option in ``table`` (or the default ``--name``)."""
    message = lift_in_flags(exc, table)
    name = getattr(exc, "argument", None)
    if name and message.startswith(name) and message[len(name):][:1] in (" ", ":"):
        message = flag(name, table) + message[len(name):]
    return message


def cli_flags(**flags: str):
    """Decorator of a subcommand: an error about a library argument (``exc.argument``, the first
    word of a ConfigError's message; ``exc.lifted_by``, the keyword its hint names;
    ``exc.arguments``, the ones any TaichiSegError quotes) names the command's option for it
    instead.

    ``overrides`` becomes ``--set`` and any other argument ``--`` plus its name with hyphens
    (``n_smooth`` -> ``--n-smooth``) unless ``flags`` maps it (``overrides="--fix"``).
    """
    table = {**DEFAULT_FLAGS, **flags}

    def decorate(command):
        @functools.wraps(command)
        def run(args) -> int:
            try:
                return command(args)
            except TaichiSegError as exc:
                message = in_flags(exc, table)
                if message == str(exc) or type(exc) not in (ConfigError, TaichiSegError):
                    raise
                raise type(exc)(message) from exc
        run.flags = table  # what the command calls each argument (tests read it)
        return run
    return decorate


__all__ = ["DEFAULT_FLAGS", "cli_flags", "flag", "in_flags", "lift_in_flags"]
