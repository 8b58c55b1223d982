"""The one owner of signals: Ctrl-C, SIGTERM and SIGHUP while a command runs.

:func:`catching` installs the handlers (the only place in the package that does): Ctrl-C raises
KeyboardInterrupt, SIGTERM and SIGHUP raise :class:`~taichi_seg.errors.Terminated`, and each is
also *remembered*, because code that catches every exception (Taichi's import and kernel
decoration have bare ``except:`` clauses) can swallow the exception a signal raises. The run
calls :func:`check` after its start-up and after every event, so a swallowed signal is acted on
there. Inside :func:`deferred` (a checkpoint being written) a signal is only remembered, and
acted on as the block ends. :func:`exit_status` is the command's exit: 130 for Ctrl-C, 128 + the
signal for the others (143 for SIGTERM), with one line to print.

Nested :func:`catching` blocks share one state (the CLI's around the command, the run's inside
it); the outermost puts the old handlers back. Main thread only: elsewhere Python delivers no
signals, and these functions do nothing.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from typing import Iterator

from .errors import Terminated

#: Exit status of a command stopped by Ctrl-C (128 + SIGINT).
EXIT_INTERRUPTED = 128 + int(signal.SIGINT)
#: Exit status of a command stopped by SIGTERM (128 + SIGTERM).
EXIT_TERMINATED = 128 + int(signal.SIGTERM)

_state = {"depth": 0, "old": {}, "pending": None, "deferred": 0}


def _signals() -> list[int]:
    """SIGINT and SIGTERM always; SIGHUP where it exists and is not ignored (``nohup`` keeps it so)."""
    out = [signal.SIGINT, signal.SIGTERM]
    hup = getattr(signal, "SIGHUP", None)
    if hup is not None and signal.getsignal(hup) is not signal.SIG_IGN:
        out.append(hup)
    return out


def _exception(signum: int) -> BaseException:
    return KeyboardInterrupt() if signum == signal.SIGINT else Terminated(signum)


def _handler(signum, frame):
    if _state["pending"] is None:
        _state["pending"] = signum
    if not _state["deferred"]:
        raise _exception(signum)


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


@contextlib.contextmanager
def catching() -> Iterator[None]:
    """Install the handlers for the block (module docstring); nested blocks share them."""
    if not _main_thread():
        yield
        return
    if _state["depth"] == 0:
        _state["pending"] = None
        _state["old"] = {sig: signal.signal(sig, _handler) for sig in _signals()}
    _state["depth"] += 1
    try:
        yield
    finally:
        _state["depth"] -= 1
        if _state["depth"] == 0:
            for sig, old in _state["old"].items():
                signal.signal(sig, old if old is not None else signal.SIG_DFL)
            _state["old"] = {}
            _state["pending"] = None


def check() -> None:
    """Raise for a signal that arrived inside :func:`catching` and may have been swallowed."""
    if _state["pending"] is not None:
        raise _exception(_state["pending"])


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Remember a signal during the block instead of raising it; act on it as the block ends
    (not when the block itself raises: that error is the one to report)."""
    _state["deferred"] += 1
    try:
        yield
    finally:
        _state["deferred"] -= 1
    if not _state["deferred"]:
        check()


def exit_status(exc: KeyboardInterrupt) -> tuple[int, str]:
    """(exit status, the line to print) of a command stopped by ``exc``."""
    if isinstance(exc, Terminated):
        return 128 + exc.signum, f"terminated ({exc.name})"
    return EXIT_INTERRUPTED, "interrupted"


def describe(exc: KeyboardInterrupt) -> str:
    """What stopped a run, for its manifest: "interrupt (Ctrl-C)", "SIGTERM", "SIGHUP"."""
    return exc.name if isinstance(exc, Terminated) else "interrupt (Ctrl-C)"


__all__ = ["EXIT_INTERRUPTED", "EXIT_TERMINATED", "catching", "check", "deferred", "describe", "exit_status"]
