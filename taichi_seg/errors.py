"""Exceptions of taichi-seg. The CLI turns each into one clear line and a non-zero exit."""


class TaichiSegError(Exception):
    """Base class of the errors this package raises on purpose."""


class ConfigError(TaichiSegError, ValueError):
    """A configuration is invalid: unknown key, wrong type or unphysical value (names key and file)."""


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
    """SIGTERM arrived. Handled like Ctrl-C (records flushed, run marked failed and resumable);
    the CLI exits 143 (128 + SIGTERM) instead of 130."""
