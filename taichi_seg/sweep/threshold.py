"""Lone-sphere escape threshold: the Gamma at which one sphere of each species first crosses the crest.

MODEL.md section 10a: a lone sphere of either species escapes the C2 well from Gamma ~0.11-0.12,
so no dark steady state can exist above both thresholds. This diagnostic measures them on the
engine: one replica per (Gamma, species, start), each holding a single sphere, all in one
Simulation (per-replica drive amplitude), run for ``seconds`` with the C2 parameters.

Start k = 0: at rest (rolling) against the left wall at mid-width, the bottom of the well; k > 0:
at rest at a random place in the left third of the plate (seeded). The threshold of a species and
start is the smallest swept Gamma at which the sphere crossed x_c within the time, bracketed by the
largest Gamma below it at which it did not.
"""

from __future__ import annotations

import math
import sys
import time as _time
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ..errors import ConfigError
from ..params import GRAVITY, ROUGH, SMOOTH
from ..run.writers import Writer


def parse_gammas(text: str) -> tuple[float, ...]:
    """Gamma values from ``lo:hi:n`` or ``a,b,c`` (the sweep axes' forms).

    Raises:
        ConfigError: malformed text or a value that is not a positive finite number; the message
            starts with ``gammas`` (``argument="gammas"``), which a command words as its option.
    """
    from .grid import parse_axis

    try:
        values = parse_axis(f"drive.gamma={text}").values
    except ConfigError as exc:
        raise ConfigError(str(exc).replace(f"axis 'drive.gamma={text}'", f"gammas '{text}'", 1),
                          argument="gammas") from None
    _check_gammas(values, text)
    return tuple(float(v) for v in values)


def _check_gammas(values, text) -> None:
    bad = [v for v in values if isinstance(v, bool) or not isinstance(v, (int, float))
           or not (math.isfinite(v) and v > 0)]
    if not values or bad:
        raise ConfigError(f"gammas '{text}': each Gamma must be a positive finite number "
                          f"(got {', '.join(map(repr, bad)) if bad else 'none'})", argument="gammas")


def lone_sphere_thresholds(scenario: str = "c2", gammas: Sequence[float] = tuple(np.linspace(0.09, 0.14, 11)),
                           seconds: float = 60.0, starts: int = 1, overrides: Mapping[str, Any] | None = None,
                           arch: str = "cpu", check_every: float = 0.05, seed: int = 0,
                           log: Callable[[str], None] | None = None, force: bool = False) -> dict:
    """Run the diagnostic; returns ``{"gammas", "crossing_time" {species: (starts, G) s or NaN},
    "threshold" {species: [per start {"gamma", "below"}]}, ...}``.

    Args:
        gammas: Gamma values [-] (drive.amplitude at the scenario's frequency).
        seconds: time each sphere is given [s]; starts: starting places per (Gamma, species).
        overrides: dotted parameter overrides (e.g. a calibrated set); drive.amplitude is swept.
        check_every: how often the crest is checked [s] (crossing times are this coarse).
        force: go past the soft limits of :mod:`taichi_seg.limits` (steps, replicas, memory).

    Raises:
        ConfigError: before anything is built, for an argument out of range (the message starts
            with its name) or a run past the limits of :mod:`taichi_seg.limits`.
    """
    from .. import checks, limits
    from ..run.driver import Driver
    from ..run.schedule import Schedule
    from ..scenarios import resolve
    from ..simulation import Simulation

    log = log or (lambda s: print(s, file=sys.stderr, flush=True))
    gammas = list(gammas)
    _check_gammas(gammas, ",".join(map(str, gammas)))
    gammas = [float(g) for g in gammas]
    checks.positive_number(seconds, "seconds")
    checks.positive_number(check_every, "check_every")
    checks.count(starts, "starts")
    base = resolve(scenario, replicas=1, overrides=dict(overrides or {})).params()
    base = base.with_overrides({"numerics.dt": float(base.dt)})
    omega = base.drive.omega
    limits.estimate_and_check(base, force=force, replicas=2.0 * starts * len(gammas), n_slots=1.0,
                              seconds=float(seconds), equilibration=0.0, sample_every=float(check_every), snapshot_every=0.0,
                              start_fraction=0.0)  # before the layout, a field or the schedule's sets exist
    layout = [(k, s, g) for k in range(starts) for s in (SMOOTH, ROUGH) for g in range(len(gammas))]
    R = len(layout)
    species = np.array([[s] for _, s, _ in layout], dtype=np.int32)
    rps = [base.with_overrides({"drive.amplitude": gammas[g] * GRAVITY / omega**2}) for _, _, g in layout]
    d, L, W = base.spheres.diameter, base.box.length, base.box.width
    rng = np.random.default_rng(seed)
    places = [(0.5 * d + 0.01 * d, 0.5 * W)] + [(rng.uniform(d, L / 3), rng.uniform(d, W - d))
                                                for _ in range(starts - 1)]
    position = np.array([[places[k]] for k, _, _ in layout], dtype=float)
    t0 = _time.perf_counter()
    sim = Simulation(base, species, arch=arch, replica_params=rps, seed=seed)
    sim.set_state(position=position, velocity=np.zeros((R, 1, 2)), angular_velocity=np.zeros((R, 1, 3)),
                  rolling=np.ones((R, 1), dtype=bool))
    crossing = _Crossing(R, base.crest_x)
    Driver(sim, Schedule.periodic(seconds, check_every, sim.dt, start=False), [crossing]).run()
    crossed = crossing.time
    wall = _time.perf_counter() - t0
    out: dict[str, Any] = {"scenario": scenario, "gammas": gammas, "seconds": seconds, "starts": starts,
                           "start_places_m": [list(p) for p in places], "overrides": dict(overrides or {}),
                           "dt": sim.dt, "wall_seconds": wall, "crossing_time": {}, "threshold": {}}
    for s, name in ((SMOOTH, "smooth"), (ROUGH, "rough")):
        times = np.full((starts, len(gammas)), np.nan)
        for r, (k, sp, g) in enumerate(layout):
            if sp == s:
                times[k, g] = crossed[r]
        out["crossing_time"][name] = [[None if math.isnan(v) else float(v) for v in row] for row in times]
        per_start = []
        for k in range(starts):
            hit = [g for g in range(len(gammas)) if not math.isnan(times[k, g])]
            if not hit:
                per_start.append({"gamma": None, "below": gammas[-1]})
                continue
            g0 = hit[0]
            per_start.append({"gamma": gammas[g0], "below": gammas[g0 - 1] if g0 > 0 else None,
                              "always_above": [gammas[g] for g in range(g0, len(gammas)) if g not in hit] == []})
        out["threshold"][name] = per_start
    log(f"threshold: {R} lone spheres, {seconds:g} s, {wall:.1f} s wall")
    return out


class _Crossing(Writer):
    """A writer of the run driver: the first time [s] sphere 0 of each of ``n`` replicas is past
    ``crest_x`` [m] (NaN: not yet), at each sample."""

    trigger = "samples"

    def __init__(self, n: int, crest_x: float):
        self.time = np.full(n, np.nan)
        self.crest_x = crest_x

    def write(self, event) -> None:
        x = event.sim.x.to_numpy()[:, 0, 0]  # the engine's precision (a snapshot is float64)
        new = np.isnan(self.time) & (x > self.crest_x)
        self.time[new] = event.time


def threshold_text(result: Mapping) -> str:
    """A few lines for the terminal."""
    lines = [f"lone-sphere escape threshold ({result['scenario']}, {result['seconds']:g} s per sphere, "
             f"Gamma {result['gammas'][0]:.4g}-{result['gammas'][-1]:.4g} in {len(result['gammas'])} steps)"]
    for name in ("smooth", "rough"):
        for k, th in enumerate(result["threshold"][name]):
            where = "left wall" if k == 0 else f"start {k}"
            if th["gamma"] is None:
                lines.append(f"  {name:6s} ({where}): no crossing up to Gamma = {th['below']:.4g}")
            else:
                below = "below the grid" if th["below"] is None else f"not at {th['below']:.4g}"
                t = result["crossing_time"][name][k]
                first = t[result["gammas"].index(th["gamma"])]
                lines.append(f"  {name:6s} ({where}): first crosses at Gamma = {th['gamma']:.4g} ({below}); "
                             f"after {first:.1f} s" + ("" if th.get("always_above", True) else
                                                       "; some larger Gamma did not cross"))
    return "\n".join(lines)


__all__ = ["lone_sphere_thresholds", "parse_gammas", "threshold_text"]
