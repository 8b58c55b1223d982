"""Argument checks shared by the library's entry points: each returns the value or raises one
:class:`~taichi_seg.errors.ConfigError` whose message starts with the argument's name
(``argument=name``), which a front end words as its own option (``taichi_seg.cli.flags``).
Booleans are refused where a number is asked for (``True`` is an ``int`` to Python)."""

from __future__ import annotations

import math

import numpy as np

from .errors import ConfigError


def _is_number(value) -> bool:
    return not isinstance(value, bool) and isinstance(value, (int, float, np.integer, np.floating)) \
        and math.isfinite(value)


def positive_number(value, name: str) -> float:
    """``value`` as a float if it is a finite number > 0."""
    if not (_is_number(value) and value > 0):
        raise ConfigError(f"{name} must be a finite number > 0 (got {value!r})", argument=name)
    return float(value)


def non_negative_seconds(value, name: str) -> float:
    """``value`` as a float if it is a finite number of seconds >= 0."""
    if not (_is_number(value) and value >= 0):
        raise ConfigError(f"{name} must be a non-negative number of seconds (got {value!r})", argument=name)
    return float(value)


def count(value, name: str) -> int:
    """``value`` as an int if it is an integer >= 1."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise ConfigError(f"{name} must be an integer >= 1 (got {value!r})", argument=name)
    return int(value)


__all__ = ["count", "non_negative_seconds", "positive_number"]
