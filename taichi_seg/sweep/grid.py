"""Sweep grids: ``key=lo:hi:n`` axes, their product as parameter points, and batching.

An axis is a dotted parameter key with its values: ``drive.amplitude=0.010:0.030:9`` (nine evenly
spaced values, ends included), ``substrate.rolling_friction=force,deceleration`` (a list; each
item read as a TOML literal, bare words as strings) or ``contact.restitution=0.9`` (one value).
The pseudo-key ``drive.gamma`` sweeps Gamma = A omega^2 / g [-] and is turned into
``drive.amplitude`` [m] at the point's frequency, so a point is always a plain override dict.

A point is the product of one value per axis; its id is a hash of its overrides, so a sweep folder
recognises finished points whatever order they are listed in. :func:`batches` packs points x seeds
into replica batches of one Simulation: replicas of one batch may differ only in
:data:`taichi_seg.params.PER_REPLICA_KEYS` (with the same "mode" for keys that take a word or a
number), so points are grouped by everything else first.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass
from typing import Any, Mapping, Sequence

import numpy as np

from ..errors import ConfigError
from ..params import GRAVITY, PER_REPLICA_KEYS, Params, parse_override

#: Pseudo-key: Gamma = A omega^2 / g, converted to drive.amplitude at the point's frequency.
GAMMA_KEY = "drive.gamma"
#: Hard cap of :func:`expand` (the soft one, ``limits.MAX_SWEEP_POINTS``, is lifted by ``force``).
MAX_POINTS_BUILT = 10_000_000


@dataclass(frozen=True)
class Axis:
    """One swept key and its values (SI units; words for choice keys)."""

    key: str
    values: tuple

    @property
    def numeric(self) -> bool:
        return all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in self.values)


def parse_axis(axis: str) -> Axis:
    """Parse ``key=lo:hi:n``, ``key=a,b,c`` or ``key=v`` (values in SI units).

    Raises:
        ConfigError: malformed text, n < 1, or lo:hi:n with non-numbers (``argument="axis"``: the
            message starts with the word, which the command line words as ``--grid``).
    """
    if "=" not in axis:
        raise ConfigError(f"axis '{axis}' must look like key=lo:hi:n or key=a,b,c", argument="axis")
    key, raw = (s.strip() for s in axis.split("=", 1))
    if not key or not raw:
        raise ConfigError(f"axis '{axis}' needs a key and values", argument="axis")
    if raw.count(":") == 2 and "," not in raw:
        lo_s, hi_s, n_s = raw.split(":")
        try:
            lo, hi, n = float(lo_s), float(hi_s), int(n_s)
        except ValueError:
            raise ConfigError(f"axis '{axis}': lo:hi:n needs two numbers and an integer", argument="axis") from None
        if n < 1 or not (math.isfinite(lo) and math.isfinite(hi)):
            raise ConfigError(f"axis '{axis}': n must be >= 1 and lo, hi finite", argument="axis")
        if lo > hi:
            raise ConfigError(f"axis '{axis}': a reversed range (lo {lo:g} > hi {hi:g}); give it as lo:hi:n",
                              argument="axis")
        from ..limits import MAX_AXIS_VALUES

        if n > MAX_AXIS_VALUES:
            raise ConfigError(f"axis '{axis}': {n} values, past the limit of {MAX_AXIS_VALUES} per axis",
                              argument="axis")
        values = (lo,) if n == 1 else tuple(float(v) for v in np.linspace(lo, hi, n))
        return Axis(key, values)
    values = tuple(parse_override(f"{key}={item.strip()}")[1] for item in raw.split(",") if item.strip())
    if not values:
        raise ConfigError(f"axis '{axis}' has no values", argument="axis")
    return Axis(key, values)


#: Keys that set other parameters: wherever both are given, the derived key's value wins.
DERIVED_KEYS = {GAMMA_KEY: ("drive.amplitude",)}


def quoted(*texts: str) -> tuple[str, ...]:
    """The argument names quoted (```name```) in ``texts``: what a ConfigError lists as its arguments."""
    return tuple(dict.fromkeys(n for w in texts for n in re.findall(r"`(\w+)`", w)))


def check_keys(given: Sequence[tuple[str, str]]) -> None:
    """ConfigError for a key given twice, or a key together with a derived key that overrides it.

    Args:
        given: ``(where, key)`` pairs, e.g. ``("`overrides`", "drive.amplitude")``,
            ``("`axes`", "drive.gamma")``; ``where`` says in the message where the key was given,
            quoting the argument (```overrides```, ``"the default `box`"``), so the error's
            :attr:`~taichi_seg.errors.TaichiSegError.arguments` let a front end name its option.
    """
    seen: dict[str, str] = {}
    for where, key in given:
        if key in seen:
            twice = f"twice in {where}" if seen[key] == where else f"twice (in {seen[key]} and in {where})"
            raise ConfigError(f"{key} is given {twice}; give each key once", arguments=quoted(seen[key], where))
        seen[key] = where
    for derived, targets in DERIVED_KEYS.items():
        for target in targets:
            if derived in seen and target in seen:
                raise ConfigError(f"{target} (in {seen[target]}) and {derived} (in {seen[derived]}) both set "
                                  f"{target}: {derived} overrides it, so every point would run the same "
                                  f"{target}; give one of the two", arguments=quoted(seen[target], seen[derived]))


def check_value(key: str, value: Any, base: Params, where: str) -> None:
    """ConfigError unless ``key = value`` is a valid override of ``base``, checked as ``overrides``
    are (type, range, the other parameters), and a finite number where it is a number; ``where``
    (quoting the argument, as :func:`check_keys`'s) starts the message.
    ``drive.gamma`` is checked as the amplitude it gives at ``base``'s frequency."""
    names = quoted(where)
    if isinstance(value, float) and not math.isfinite(value):
        raise ConfigError(f"{where}: {key} = {value!r} is not a finite number", arguments=names)
    if key == GAMMA_KEY:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{where}: {key} must be a number (got {value!r})", arguments=names)
        try:
            base.with_overrides(resolve_point({key: value}, base), origin=where)
        except ConfigError as exc:
            raise ConfigError(f"{exc} (from {key} = {value!r})", arguments=names) from None
        return
    try:
        base.with_overrides({key: value}, origin=where)
    except ConfigError as exc:
        raise ConfigError(str(exc), arguments=names) from None


def point_id(overrides: Mapping[str, Any]) -> str:
    """Stable 10-hex-digit id of a parameter point (its overrides, keys sorted)."""
    text = json.dumps({k: overrides[k] for k in sorted(overrides)}, sort_keys=True, default=str)
    return hashlib.sha1(text.encode()).hexdigest()[:10]


def resolve_point(values: Mapping[str, Any], base: Params) -> dict[str, Any]:
    """Dotted overrides of one point: ``drive.gamma`` becomes ``drive.amplitude`` [m]."""
    out = {k: v for k, v in values.items() if k != GAMMA_KEY}
    if GAMMA_KEY in values:
        if "drive.amplitude" in values:
            raise ConfigError(f"a point sets both drive.amplitude and {GAMMA_KEY} ({values['drive.amplitude']!r}, "
                              f"{values[GAMMA_KEY]!r}): {GAMMA_KEY} overrides the amplitude; give one of the two")
        freq = float(out.get("drive.frequency", base.drive.frequency))
        omega = 2.0 * math.pi * freq
        if omega <= 0:
            raise ConfigError("drive.gamma needs a positive drive.frequency")
        out["drive.amplitude"] = float(values[GAMMA_KEY]) * GRAVITY / omega**2
    return out


def expand(axes: Sequence[Axis]) -> list[dict[str, Any]]:
    """Every combination of the axes' values, first axis slowest: a list of {key: value}."""
    keys = [a.key for a in axes]
    if len(set(keys)) != len(keys):
        raise ConfigError(f"axes: a key is named twice ({', '.join(keys)})", argument="axes")
    n = math.prod(len(a.values) for a in axes)
    if n > MAX_POINTS_BUILT:
        raise ConfigError(f"axes: the grid has {n:.3g} points, past the {MAX_POINTS_BUILT:.3g} that can be listed",
                          argument="axes")
    return [dict(zip(keys, combo)) for combo in itertools.product(*(a.values for a in axes))]


def batch_key(params: Params) -> str:
    """What replicas of one Simulation must share: every non-per-replica key, and the mode
    (word or number) of the per-replica keys that take either."""
    from ..params import flat_dict

    flat = flat_dict(params)
    shared = {k: v for k, v in flat.items() if k not in PER_REPLICA_KEYS}
    modes = {k: isinstance(flat[k], str) for k in PER_REPLICA_KEYS if k in flat}
    return json.dumps({"shared": shared, "modes": modes}, sort_keys=True, default=str)


def batches(point_params: Sequence[Params], seeds: int, max_replicas: int, min_batches: int = 1) -> list[list[int]]:
    """Pack points (all seeds of a point together) into batches of compatible replicas.

    Args:
        point_params: the Params of each point.
        seeds: seeds per point (replicas per point).
        max_replicas: most replicas in one Simulation.
        min_batches: split into at least this many batches (e.g. the number of workers), when
            there are enough points.

    Returns:
        Lists of point indices; every point appears once.
    """
    groups: dict[str, list[int]] = {}
    for i, p in enumerate(point_params):
        groups.setdefault(batch_key(p), []).append(i)
    per_batch = max(1, max_replicas // max(1, seeds))
    n_points = len(point_params)
    if n_points and min_batches > 1:
        per_batch = min(per_batch, max(1, math.ceil(n_points / min_batches)))
    out = []
    for members in groups.values():
        for k in range(0, len(members), per_batch):
            out.append(members[k:k + per_batch])
    return out


__all__ = ["Axis", "DERIVED_KEYS", "GAMMA_KEY", "batch_key", "batches", "check_keys", "check_value", "expand",
           "parse_axis", "point_id", "quoted", "resolve_point"]
