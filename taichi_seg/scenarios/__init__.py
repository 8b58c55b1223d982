"""Scenarios: the paper's experiments as data (TOML) plus pure-numpy initial-state builders.

A scenario file (``c1.toml``, ``c2.toml``, ``c2-light.toml`` here, or any user file) names a base
parameter config, the sphere counts, the start region, the snapshot times and the default length
of a run; it may ``extends`` another scenario and define named ``variants`` (dotted parameter
overrides, e.g. the ablations ``no-sliding`` and ``no-rolling-friction``). :func:`load_scenario`
reads and validates one into a frozen :class:`Scenario`; :func:`resolve` turns a scenario plus the
user's choices (seconds, replicas, seed, counts, overrides) into a :class:`RunPlan` that holds
everything a run needs and can be stored in a manifest and rebuilt from it.

The builders (:mod:`.builders`) and the protocol (:mod:`.protocol`) do no I/O; running and
recording live in :mod:`taichi_seg.recording`.
"""

from __future__ import annotations

import copy
import math
from dataclasses import asdict, dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Mapping, Sequence

from ..errors import ConfigError
from ..params import Params, load_params, read_toml

_TOP_KEYS = {
    "description", "config", "extends", "seconds", "replicas", "equilibration", "snapshot_times",
    "snapshot_every", "sample_every", "spheres", "start", "overrides", "variants", "groups",
}
_SPHERES_KEYS = {"n_smooth", "n_rough", "arrangement"}
_START_KEYS = {"x", "y", "fill", "spacing", "speed_rms"}
ARRANGEMENTS = ("segregated", "mixed")
FILLS = ("random", "compact", "disordered")


@dataclass(frozen=True)
class Group:
    """One replica group: how many spheres of each species its replicas hold."""

    n_smooth: int
    n_rough: int

    @property
    def label(self) -> dict[str, int]:
        """Manifest label: ``{"n0": total, "n_smooth": ..., "n_rough": ...}``."""
        return {"n0": self.n_smooth + self.n_rough, "n_smooth": self.n_smooth, "n_rough": self.n_rough}


@dataclass(frozen=True)
class Variant:
    """A named set of dotted parameter overrides (an ablation)."""

    name: str
    description: str
    overrides: dict


@dataclass(frozen=True)
class Scenario:
    """A validated scenario file. Times in seconds, the start region in box fractions.

    Attributes:
        name: scenario name (file stem), e.g. ``"c2"``.
        description: one line for ``taichi-seg list``.
        config: base parameter config (shipped name or resolved path).
        seconds: default driven time [s].
        replicas: default number of seeds (per group when there are groups).
        equilibration: frictionless, undriven settling time before t = 0 [s].
        snapshot_times: requested snapshot times [s] (t = 0 and the end are always added).
        snapshot_every: movie-frame interval [s]; 0 for none.
        sample_every: timeseries interval [s].
        n_smooth, n_rough: sphere counts (of one replica when there are no groups).
        arrangement: "segregated" (smooth right, rough left) or "mixed" (random species).
        start_x, start_y: start region (lo, hi) as fractions of the box length and width.
        fill: "random" (a random subset of the lattice sites), "compact" (the sites nearest x = 0) or
            "disordered" (no lattice: random positions with the overlaps pushed apart,
            :func:`~taichi_seg.scenarios.builders.disordered_pack`).
        spacing: lattice spacing [d], the largest used; shrunk down to 1.01 d to fit the spheres.
        speed_rms: rms initial speed [sqrt(g d)].
        overrides: dotted parameter overrides applied on top of ``config``.
        variants: name -> :class:`Variant`.
        groups: replica groups (empty: one group of n_smooth + n_rough).
        source: the file it came from.
    """

    name: str
    description: str
    config: str
    seconds: float
    replicas: int
    equilibration: float
    snapshot_times: tuple
    snapshot_every: float
    sample_every: float
    n_smooth: int
    n_rough: int
    arrangement: str
    start_x: tuple
    start_y: tuple
    fill: str
    spacing: float
    speed_rms: float
    overrides: dict = field(default_factory=dict)
    variants: dict = field(default_factory=dict)
    groups: tuple = ()
    source: str = "<dict>"


def scenario_folder() -> Path:
    """Folder of the shipped scenario files."""
    return Path(str(resources.files("taichi_seg") / "scenarios"))


def shipped_scenarios() -> list[str]:
    """Names of the shipped scenarios (``["c1", "c2", "c2-light"]``)."""
    return sorted(p.stem for p in scenario_folder().glob("*.toml"))


def _scenario_path(name_or_path: str | Path, relative_to: Path | None = None) -> Path:
    text = str(name_or_path)
    if isinstance(name_or_path, Path) or text.endswith(".toml") or "/" in text:
        path = Path(text)
        if not path.is_absolute() and relative_to is not None and not path.exists():
            path = relative_to / path
        return path
    if text not in shipped_scenarios():
        raise ConfigError(f"unknown scenario '{text}' (shipped: {', '.join(shipped_scenarios())}; "
                          f"or give a path to a scenario .toml file)")
    return scenario_folder() / f"{text}.toml"


def _merge(base: Mapping[str, Any], child: Mapping[str, Any]) -> dict[str, Any]:
    """Recursive merge of TOML tables, the child winning; arrays are replaced, not merged."""
    out = copy.deepcopy(dict(base))
    for key, value in child.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = _merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def _read_tree(path: Path, seen: tuple = ()) -> dict[str, Any]:
    if path.resolve() in seen:
        raise ConfigError(f"{path}: 'extends' forms a cycle")
    tree = read_toml(path)
    parent = tree.pop("extends", None)
    if parent is None:
        return _resolve_config_path(tree, path)
    if not isinstance(parent, str):
        raise ConfigError(f"{path}: extends must be a scenario name or path (got {parent!r})")
    base = _read_tree(_scenario_path(parent, path.parent), seen + (path.resolve(),))
    base.pop("description", None)
    return _merge(base, _resolve_config_path(tree, path))


def _resolve_config_path(tree: dict, path: Path) -> dict:
    """Make a relative ``config = "x.toml"`` relative to the scenario file that names it."""
    cfg = tree.get("config")
    if isinstance(cfg, str) and (cfg.endswith(".toml") or "/" in cfg):
        p = Path(cfg)
        if not p.is_absolute():
            tree = dict(tree, config=str((path.parent / p).resolve()))
    return tree


def _number(tree: Mapping, key: str, source: str, *, positive: bool = False, default=None) -> float:
    value = tree.get(key, default)
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ConfigError(f"{source}: {key} must be a number (got {value!r})")
    if value < 0 or (positive and value == 0):
        raise ConfigError(f"{source}: {key} must be {'positive' if positive else 'non-negative'} (got {value!r})")
    return float(value)


def _count(tree: Mapping, key: str, source: str, default=None, minimum: int = 0) -> int:
    value = tree.get(key, default)
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ConfigError(f"{source}: {key} must be an integer >= {minimum} (got {value!r})")
    return int(value)


def _interval(tree: Mapping, key: str, source: str) -> tuple[float, float]:
    value = tree.get(key, [0.0, 1.0])
    ok = (isinstance(value, list) and len(value) == 2
          and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value))
    if not ok or not (0.0 <= value[0] < value[1] <= 1.0):
        raise ConfigError(f"{source}: start.{key} must be [lo, hi] with 0 <= lo < hi <= 1 "
                          f"(fractions of the box; got {value!r})")
    return (float(value[0]), float(value[1]))


def scenario_from_dict(tree: Mapping[str, Any], name: str, source: str = "<dict>") -> Scenario:
    """Validate a scenario tree (the TOML layout, ``extends`` already merged)."""
    unknown = set(tree) - _TOP_KEYS
    if unknown:
        raise ConfigError(f"{source}: unknown key '{sorted(unknown)[0]}' (known: {', '.join(sorted(_TOP_KEYS))})")
    for table, known in (("spheres", _SPHERES_KEYS), ("start", _START_KEYS)):
        raw = tree.get(table, {})
        if not isinstance(raw, Mapping):
            raise ConfigError(f"{source}: [{table}] must be a table")
        bad = set(raw) - known
        if bad:
            raise ConfigError(f"{source}: unknown key '{table}.{sorted(bad)[0]}' (known: {', '.join(sorted(known))})")
    spheres, start = tree.get("spheres", {}), tree.get("start", {})
    config = tree.get("config")
    if not isinstance(config, str) or not config:
        raise ConfigError(f"{source}: config must name a parameter config (e.g. \"c2\" or a .toml path)")
    times = tree.get("snapshot_times", [])
    if not isinstance(times, list) or any(isinstance(t, bool) or not isinstance(t, (int, float)) or t < 0
                                          for t in times):
        raise ConfigError(f"{source}: snapshot_times must be a list of non-negative seconds (got {times!r})")
    arrangement = spheres.get("arrangement", "mixed")
    if arrangement not in ARRANGEMENTS:
        raise ConfigError(f"{source}: spheres.arrangement must be one of {', '.join(ARRANGEMENTS)} "
                          f"(got {arrangement!r})")
    fill = start.get("fill", "random")
    if fill not in FILLS:
        raise ConfigError(f"{source}: start.fill must be one of {', '.join(FILLS)} (got {fill!r})")
    overrides = tree.get("overrides", {})
    if not isinstance(overrides, Mapping):
        raise ConfigError(f"{source}: [overrides] must be a table of dotted keys")
    variants = {}
    raw_variants = tree.get("variants", {})
    if not isinstance(raw_variants, Mapping):
        raise ConfigError(f"{source}: [variants] must be a table")
    for vname, raw in raw_variants.items():
        if not isinstance(raw, Mapping) or set(raw) - {"description", "overrides"}:
            raise ConfigError(f"{source}: variants.{vname} must hold only 'description' and 'overrides'")
        vo = raw.get("overrides", {})
        if not isinstance(vo, Mapping):
            raise ConfigError(f"{source}: variants.{vname}.overrides must be a table of dotted keys")
        variants[vname] = Variant(vname, str(raw.get("description", "")), _flat_overrides(vo))
    n_smooth = _count(spheres, "n_smooth", source, 0)
    n_rough = _count(spheres, "n_rough", source, 0)
    groups = []
    raw_groups = tree.get("groups", [])
    if not isinstance(raw_groups, list):
        raise ConfigError(f"{source}: groups must be an array of tables ([[groups]])")
    for i, g in enumerate(raw_groups):
        if not isinstance(g, Mapping) or set(g) - {"n_smooth", "n_rough"}:
            raise ConfigError(f"{source}: groups[{i}] may hold only n_smooth and n_rough")
        groups.append(Group(_count(g, "n_smooth", source, n_smooth), _count(g, "n_rough", source, n_rough)))
    scenario = Scenario(
        name=name,
        description=str(tree.get("description", "")),
        config=config,
        seconds=_number(tree, "seconds", source, positive=True, default=60.0),
        replicas=_count(tree, "replicas", source, 1, minimum=1),
        equilibration=_number(tree, "equilibration", source, default=1.5),
        snapshot_times=tuple(float(t) for t in times),
        snapshot_every=_number(tree, "snapshot_every", source, default=0.0),
        sample_every=_number(tree, "sample_every", source, positive=True, default=1.0),
        n_smooth=n_smooth,
        n_rough=n_rough,
        arrangement=arrangement,
        start_x=_interval(start, "x", source),
        start_y=_interval(start, "y", source),
        fill=fill,
        spacing=_number(start, "spacing", source, positive=True, default=1.05),
        speed_rms=_number(start, "speed_rms", source, default=0.25),
        overrides=_flat_overrides(overrides),
        variants=variants,
        groups=tuple(groups),
        source=source,
    )
    if scenario.spacing < 1.01:
        raise ConfigError(f"{source}: start.spacing must be >= 1.01 (diameters; got {scenario.spacing})")
    return scenario


def _flat_overrides(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Accept both ``{"drive.amplitude" = 0.02}`` and nested ``[overrides.drive] amplitude = 0.02``."""
    out = {}
    for key, value in tree.items():
        if isinstance(value, Mapping):
            out.update(_flat_overrides(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


def load_scenario(name_or_path: str | Path) -> Scenario:
    """Read a shipped scenario (``"c1"``, ``"c2"``, ``"c2-light"``) or a scenario TOML file.

    Raises:
        ConfigError: unknown name, missing file, bad TOML, unknown key or bad value (one line).
    """
    path = _scenario_path(name_or_path)
    tree = _read_tree(path)
    return scenario_from_dict(tree, name=path.stem, source=str(path))


def list_scenarios() -> list[tuple[str, str, list[tuple[str, str]]]]:
    """``[(name, description, [(variant, description), ...]), ...]`` for the shipped scenarios."""
    out = []
    for name in shipped_scenarios():
        sc = load_scenario(name)
        out.append((name, sc.description, [(v.name, v.description) for v in sc.variants.values()]))
    return out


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

    @property
    def n_replicas(self) -> int:
        return len(self.groups)

    @property
    def n_slots(self) -> int:
        """N: the largest sphere count of any replica."""
        return max(g.n_smooth + g.n_rough for g in self.groups)

    def params(self) -> Params:
        """The driven run's parameters (base config plus :attr:`overrides`)."""
        return load_params(self.config, self.overrides)

    def to_dict(self) -> dict[str, Any]:
        d = asdict(self)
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
    override fails before anything is written.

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
    """
    sc = scenario if isinstance(scenario, Scenario) else load_scenario(scenario)
    src = sc.source
    all_overrides = dict(sc.overrides)
    if variant is not None:
        if variant not in sc.variants:
            known = ", ".join(sc.variants) or "none"
            raise ConfigError(f"scenario '{sc.name}' has no variant '{variant}' (variants: {known})")
        all_overrides.update(sc.variants[variant].overrides)
    all_overrides.update(overrides or {})

    seconds = sc.seconds if seconds is None else seconds
    if isinstance(seconds, bool) or not isinstance(seconds, (int, float)) or not (seconds > 0) \
            or not math.isfinite(seconds):
        raise ConfigError(f"--seconds must be a positive number (got {seconds!r})")
    replicas = sc.replicas if replicas is None else replicas
    if isinstance(replicas, bool) or not isinstance(replicas, int) or replicas < 1:
        raise ConfigError(f"--replicas must be a positive integer (got {replicas!r})")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ConfigError(f"--seed must be a non-negative integer (got {seed!r})")

    if groups is not None:
        base_groups = []
        for g in groups:
            pair = (g, 0) if isinstance(g, int) else tuple(g)
            if len(pair) != 2 or any(isinstance(v, bool) or not isinstance(v, int) or v < 0 for v in pair):
                raise ConfigError(f"groups must be sphere counts (got {g!r})")
            base_groups.append(Group(*pair))
        grouped = True
    elif sc.groups:
        if n_smooth is not None or n_rough is not None:
            raise ConfigError(f"scenario '{sc.name}' has replica groups; set their sizes with --groups, "
                              f"not --n-smooth/--n-rough")
        base_groups, grouped = list(sc.groups), True
    else:
        base_groups = [Group(sc.n_smooth if n_smooth is None else n_smooth,
                             sc.n_rough if n_rough is None else n_rough)]
        grouped = False
    for g in base_groups:
        for name, value in (("n-smooth", g.n_smooth), ("n-rough", g.n_rough)):
            if isinstance(value, bool) or not isinstance(value, int) or value < 0:
                raise ConfigError(f"--{name} must be a non-negative integer (got {value!r})")
        if g.n_smooth + g.n_rough == 0:
            raise ConfigError(f"{src}: a replica must hold at least one sphere")
    if not base_groups:
        raise ConfigError(f"{src}: groups must not be empty")

    def _interval_seconds(value, default, name):
        value = default if value is None else value
        if isinstance(value, bool) or not isinstance(value, (int, float)) or value < 0 or not math.isfinite(value):
            raise ConfigError(f"--{name} must be a non-negative number of seconds (got {value!r})")
        return float(value)

    snapshot_every = _interval_seconds(snapshot_every, sc.snapshot_every, "snapshot-every")
    sample_every = _interval_seconds(sample_every, sc.sample_every, "sample-every")
    if sample_every == 0:
        raise ConfigError("--sample-every must be positive")
    equilibration = _interval_seconds(equilibration, sc.equilibration, "equilibration")
    times = sc.snapshot_times if snapshot_times is None else tuple(snapshot_times)
    times = tuple(sorted({float(t) for t in times if 0 <= t <= seconds}))

    # the cost, from the inputs alone, before any per-replica list, lattice or schedule exists
    from .. import limits

    # a bad override raises ConfigError naming the key, and the caller's overrides as its source
    params = load_params(sc.config, {k: v for k, v in all_overrides.items() if k not in (overrides or {})})
    if overrides:
        params = params.with_overrides(overrides, origin="--set")
    n_slots = max(g.n_smooth + g.n_rough for g in base_groups)
    cost = limits.estimate(params, replicas=float(min(len(base_groups) * replicas, 10**300)), n_slots=n_slots,
                           seconds=float(seconds), equilibration=equilibration, sample_every=sample_every,
                           snapshot_every=snapshot_every, n_snapshot_times=len(times),
                           start_fraction=(sc.start_x[1] - sc.start_x[0]) * (sc.start_y[1] - sc.start_y[0]),
                           spacing=1.01)
    limits.check(cost, params, force=force, seconds=float(seconds))

    reps = [g for g in base_groups for _ in range(replicas)]
    labels = [g.label if grouped else {} for g in base_groups for _ in range(replicas)]

    plan = RunPlan(
        scenario=sc.name, variant=variant, config=sc.config, overrides=all_overrides,
        seconds=float(seconds), equilibration=equilibration, groups=tuple(reps),
        group_labels=tuple(labels), seeds=tuple(seed + r for r in range(len(reps))),
        arrangement=sc.arrangement, start_x=sc.start_x, start_y=sc.start_y, fill=sc.fill,
        spacing=sc.spacing, speed_rms=sc.speed_rms, snapshot_times=times,
        snapshot_every=snapshot_every, sample_every=sample_every,
    )
    from .builders import lattice_sites  # local: builders imports scipy, which importing this package need not

    for g in set(plan.groups):
        n = g.n_smooth + g.n_rough
        sites, spacing = lattice_sites(params, plan.start_x, plan.start_y, plan.spacing, n)
        if spacing is None:
            raise ConfigError(f"{src}: {n} spheres do not fit in the start region x = {plan.start_x}, "
                              f"y = {plan.start_y} (box fractions) at a lattice spacing >= 1.01 d "
                              f"({len(sites)} sites); enlarge the region or use fewer spheres")
    return plan


__all__ = [
    "ARRANGEMENTS", "FILLS", "Group", "RunPlan", "Scenario", "Variant", "list_scenarios",
    "load_scenario", "resolve", "scenario_folder", "scenario_from_dict", "shipped_scenarios",
]
