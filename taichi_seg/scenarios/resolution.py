"""The one resolver: a scenario plus the user's choices -> a validated :class:`RunPlan`.

:func:`resolve` merges the overrides (scenario, then variant, then the caller's), checks every
choice (seconds, replicas, seed, sphere counts, intervals), builds the run's parameters once
(a bad override fails here, naming its key), refuses a run whose estimated cost is past
:mod:`taichi_seg.limits` and checks that the spheres fit their start region, all before anything
is written. The :class:`RunPlan` it returns holds everything a run needs, is stored in the
manifest (:meth:`RunPlan.to_dict`) and rebuilt from it (:meth:`RunPlan.from_dict`).

Errors name the argument they are about (``ConfigError.argument``: ``"overrides"``,
``"seconds"``, ...) in its own words; a command line names its own options for them
(``taichi_seg.cli.flags.cli_flags``).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from typing import Any, Mapping, Sequence

from .. import checks, limits
from ..errors import ConfigError
from ..params import Params, load_params
from .schema import Group, Scenario, load_scenario


@dataclass(frozen=True)
class RunPlan:
    """Everything a run needs, resolved and validated; JSON-able via :meth:`to_dict`.

    Attributes:
        scenario: scenario name (``"c2"``).
        variant: variant name or None.
        config: base parameter config.
        overrides: all dotted overrides in force (scenario, then variant, then the user's).
        seconds: driven time [s].
        equilibration: settling time [s].
        groups: one :class:`Group` per replica (R entries).
        group_labels: manifest labels per replica ({} when the scenario has no groups).
        seeds: one seed per replica.
        arrangement, start_x, start_y, fill, spacing, speed_rms: as in :class:`Scenario`.
        snapshot_times: requested times within [0, seconds], sorted, without duplicates [s].
        snapshot_every: movie-frame interval [s] (0: none).
        sample_every: timeseries interval [s].
        resolved: the Params :func:`resolve` built and checked (None in a plan read back from a
            manifest); not part of the plan's record, its equality or its repr.
    """

    scenario: str
    variant: str | None
    config: str
    overrides: dict
    seconds: float
    equilibration: float
    groups: tuple
    group_labels: tuple
    seeds: tuple
    arrangement: str
    start_x: tuple
    start_y: tuple
    fill: str
    spacing: float
    speed_rms: float
    snapshot_times: tuple
    snapshot_every: float
    sample_every: float
    resolved: Params | None = field(default=None, compare=False, repr=False)

    @property
    def n_replicas(self) -> int:
        return len(self.groups)

    @property
    def n_slots(self) -> int:
        """N: the largest sphere count of any replica."""
        return max(g.n_smooth + g.n_rough for g in self.groups)

    def params(self) -> Params:
        """The driven run's parameters (base config plus :attr:`overrides`): the ones
        :func:`resolve` checked, or loaded again for a plan read back from a manifest."""
        return self.resolved if self.resolved is not None else load_params(self.config, self.overrides)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(replace(self, resolved=None))
        del d["resolved"]
        d["groups"] = [asdict(g) for g in self.groups]
        d["group_labels"] = [dict(g) for g in self.group_labels]
        for key in ("seeds", "start_x", "start_y", "snapshot_times"):
            d[key] = list(d[key])
        return d

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> "RunPlan":
        d = dict(d)
        d["groups"] = tuple(Group(**g) for g in d["groups"])
        d["group_labels"] = tuple(dict(g) for g in d["group_labels"])
        for key in ("seeds", "start_x", "start_y", "snapshot_times"):
            d[key] = tuple(d[key])
        return cls(**d)


def resolve(scenario: Scenario | str | Path, *, variant: str | None = None, seconds: float | None = None,
            replicas: int | None = None, seed: int = 0, n_smooth: int | None = None,
            n_rough: int | None = None, groups: Sequence | None = None,
            overrides: Mapping[str, Any] | None = None, snapshot_times: Sequence[float] | None = None,
            snapshot_every: float | None = None, sample_every: float | None = None,
            equilibration: float | None = None, force: bool = False) -> RunPlan:
    """Combine a scenario with the user's choices into a validated :class:`RunPlan`.

    Replica r gets seed ``seed + r`` (its initial velocities and species), so a replica's start
    does not depend on how many replicas run beside it. With groups, each group holds
    ``replicas`` replicas, group-major. Parameters are loaded once here so that every bad
    override fails before anything is written; the plan keeps them (:meth:`RunPlan.params`).

    Args:
        scenario: a :class:`Scenario`, or a name/path for :func:`load_scenario`.
        variant: a variant name of the scenario (``"no-sliding"``), or None.
        seconds: driven time [s]; default the scenario's.
        replicas: seeds (per group); default the scenario's.
        seed: seed of replica 0.
        n_smooth, n_rough: sphere counts (scenarios without groups only).
        groups: replace the groups: ints (smooth counts) or ``(n_smooth, n_rough)`` pairs.
        overrides: dotted parameter overrides (``{"drive.amplitude": 0.02}``), applied last.
        snapshot_times: replace the requested snapshot times [s].
        snapshot_every, sample_every, equilibration: replace the scenario's [s].
        force: go past the soft limits of :mod:`taichi_seg.limits` (the cost is estimated, and
            a run past a limit refused, before any list of replicas or events is built).

    Raises:
        ConfigError: one line; ``argument`` names the argument at fault where there is one.
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    all_overrides = _overrides_in_force(sc, variant, overrides)
    seconds = _driven_seconds(sc.seconds if seconds is None else seconds)
    replicas = _replica_count(sc.replicas if replicas is None else replicas)
    _check_seed(seed)
    base_groups, grouped = _base_groups(sc, groups, n_smooth, n_rough)
    snapshot_every = _interval_seconds(snapshot_every, sc.snapshot_every, "snapshot_every")
    sample_every = _interval_seconds(sample_every, sc.sample_every, "sample_every")
    if sample_every == 0:
        raise ConfigError("sample_every must be positive", argument="sample_every")
    equilibration = _interval_seconds(equilibration, sc.equilibration, "equilibration")
    times = sc.snapshot_times if snapshot_times is None else tuple(snapshot_times)
    times = tuple(sorted({float(t) for t in times if 0 <= t <= seconds}))

    params = _run_params(sc.config, all_overrides, overrides or {})
    # the cost, from the inputs alone, before any per-replica list, lattice or schedule exists
    limits.estimate_and_check(
        params, force=force, replicas=float(min(len(base_groups) * replicas, 10**300)),
        n_slots=max(g.n_smooth + g.n_rough for g in base_groups), seconds=float(seconds),
        equilibration=equilibration, sample_every=sample_every, snapshot_every=snapshot_every,
        n_snapshot_times=len(times), spacing=1.01,
        start_fraction=(sc.start_x[1] - sc.start_x[0]) * (sc.start_y[1] - sc.start_y[0]))

    reps = [g for g in base_groups for _ in range(replicas)]
    labels = [g.label if grouped else {} for g in base_groups for _ in range(replicas)]
    plan = RunPlan(
        scenario=sc.name, variant=variant, config=sc.config, overrides=all_overrides,
        seconds=float(seconds), equilibration=equilibration, groups=tuple(reps),
        group_labels=tuple(labels), seeds=tuple(seed + r for r in range(len(reps))),
        arrangement=sc.arrangement, start_x=sc.start_x, start_y=sc.start_y, fill=sc.fill,
        spacing=sc.spacing, speed_rms=sc.speed_rms, snapshot_times=times,
        snapshot_every=snapshot_every, sample_every=sample_every, resolved=params,
    )
    _check_fit(plan, params, sc.source)
    return plan


def _overrides_in_force(sc: Scenario, variant: str | None, overrides: Mapping[str, Any] | None) -> dict:
    """The scenario's overrides, then the variant's, then the caller's (the later win)."""
    merged = dict(sc.overrides)
    if variant is not None:
        if variant not in sc.variants:
            known = ", ".join(sc.variants) or "none"
            raise ConfigError(f"scenario '{sc.name}' has no variant '{variant}' (variants: {known})",
                              argument="variant")
        merged.update(sc.variants[variant].overrides)
    merged.update(overrides or {})
    return merged


def _driven_seconds(value) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (value > 0) \
            or not math.isfinite(value):
        raise ConfigError(f"seconds must be a positive number (got {value!r})", argument="seconds")
    return value


def _replica_count(value) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise ConfigError(f"replicas must be a positive integer (got {value!r})", argument="replicas")
    return value


def _check_seed(value) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or value < 0:
        raise ConfigError(f"seed must be a non-negative integer (got {value!r})", argument="seed")


def _base_groups(sc: Scenario, groups: Sequence | None, n_smooth: int | None,
                 n_rough: int | None) -> tuple[list[Group], bool]:
    """The sphere counts of one replica per group, and whether the run has groups (labels).

    ``groups`` (the caller's) replace the scenario's; a scenario without groups has one, of its
    counts or the caller's ``n_smooth``, ``n_rough``.
    """
    src = sc.source
    if groups is not None:
        base_groups = []
        for g in groups:
            pair = (g, 0) if isinstance(g, int) else tuple(g)
            if len(pair) != 2 or any(isinstance(v, bool) or not isinstance(v, int) or v < 0 for v in pair):
                raise ConfigError(f"groups must be sphere counts (got {g!r})", argument="groups")
            base_groups.append(Group(*pair))
        grouped = True
    elif sc.groups:
        if n_smooth is not None or n_rough is not None:
            raise ConfigError(f"scenario '{sc.name}' has replica groups; give their sizes as groups, "
                              f"not as n_smooth/n_rough")
        base_groups, grouped = list(sc.groups), True
    else:
        base_groups = [Group(sc.n_smooth if n_smooth is None else n_smooth,
                             sc.n_rough if n_rough is None else n_rough)]
        grouped = False
    for g in base_groups:
        for name, value in (("n_smooth", g.n_smooth), ("n_rough", g.n_rough)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ConfigError(f"{name} must be a non-negative integer (got {value!r})", argument=name)
        if g.n_smooth + g.n_rough == 0:
            raise ConfigError(f"{src}: a replica must hold at least one sphere")
    if not base_groups:
        raise ConfigError(f"{src}: groups must not be empty")
    return base_groups, grouped


def _interval_seconds(value, default, name: str) -> float:
    return checks.non_negative_seconds(default if value is None else value, name)


def _run_params(config: str, all_overrides: Mapping[str, Any], overrides: Mapping[str, Any]) -> Params:
    """The run's parameters: the config with the scenario's and the variant's overrides, then the
    caller's; a bad one of the caller's is named as such (``overrides: <key> ...``), not as the
    config file's."""
    params = load_params(config, {k: v for k, v in all_overrides.items() if k not in overrides})
    if not overrides:
        return params
    try:
        return params.with_overrides(overrides, origin="overrides")
    except ConfigError as exc:
        raise ConfigError(str(exc), argument="overrides") from None


def _check_fit(plan: RunPlan, params: Params, source: str) -> None:
    """Every group's spheres fit the start region on a lattice of spacing >= 1.01 d."""
    from .builders import lattice_sites  # local: builders imports scipy, which importing this package need not

    for g in set(plan.groups):
        n = g.n_smooth + g.n_rough
        sites, spacing = lattice_sites(params, plan.start_x, plan.start_y, plan.spacing, n)
        if spacing is None:
            raise ConfigError(f"{source}: {n} spheres do not fit in the start region x = {plan.start_x}, "
                              f"y = {plan.start_y} (box fractions) at a lattice spacing >= 1.01 d "
                              f"({len(sites)} sites); enlarge the region or use fewer spheres")


__all__ = ["RunPlan", "resolve"]
