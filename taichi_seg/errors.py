"""Exceptions of taichi-seg. The CLI turns each into one clear line and a non-zero exit."""

import signal
from typing import Sequence


class TaichiSegError(Exception):
    """Base class of the errors this package raises on purpose.

    Attributes:
        arguments: the library arguments its message quotes, each as ```name``` (in backticks)
            anywhere in it (```out```, ```only```), so a front end can put its own option's name
            in each place (``taichi_seg.cli.flags``); empty when it quotes none.
    """

    def __init__(self, *args, arguments: Sequence[str] = ()):
        super().__init__(*args)
        self.arguments = tuple(arguments)


class ConfigError(TaichiSegError, ValueError):
    """A configuration is invalid: unknown key, wrong type or unphysical value (names key and file).

    Attributes:
        argument: the name of the library argument at fault (``"overrides"``, ``"seconds"``),
            or None; when set, the message starts with it, so a front end can put its own
            option's name in its place (``taichi_seg.cli.flags.cli_flags``).
        lifted_by: the keyword argument that lifts this refusal (``"force"``: a soft limit of
            :mod:`taichi_seg.limits`), or None; when set, the message says ``pass <name>=True``,
            which a front end words as its own option (``pass --force``).
    """

    def __init__(self, *args, argument: str | None = None, lifted_by: str | None = None,
                 arguments: Sequence[str] = ()):
        super().__init__(*args, arguments=arguments)
        self.argument = argument
        self.lifted_by = lifted_by


class SimulationError(TaichiSegError, RuntimeError):
    """The integration became unstable or a fixed-capacity buffer overflowed.

    Attributes:
        replica: replica index, or None.
        sphere: sphere index, or None.
        time: simulated time [s] at which it was detected, or None.
    """

    def __init__(self, message: str, replica=None, sphere=None, time=None):
        super().__init__(message)
        self.replica = replica
        self.sphere = sphere
        self.time = time


class Terminated(KeyboardInterrupt):
    """SIGTERM (or SIGHUP) arrived. Handled like Ctrl-C (records flushed, run marked failed and
    resumable); the CLI exits 128 + the signal (143 for SIGTERM) instead of 130.

    Attributes:
        signum: the signal's number.
    """

    def __init__(self, signum: int | None = None):
        self.signum = int(signal.SIGTERM if signum is None else signum)
        super().__init__(self.name)

    def __reduce__(self):  # pickled by signal number (worker processes hand errors back)
        return type(self), (self.signum,)

    @property
    def name(self) -> str:
        try:
            return signal.Signals(self.signum).name
        except ValueError:
            return f"signal {self.signum}"
