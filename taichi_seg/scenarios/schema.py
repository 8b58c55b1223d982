"""The schema of scenario files: their data types, their validation and their loading.

A scenario file (``c1.toml``, ``c2.toml``, ``c2-light.toml`` here, or any user file) names a base
parameter config, the sphere counts, the start region, the snapshot times and the default length
of a run; it may ``extends`` another scenario and define named ``variants`` (dotted parameter
overrides, e.g. the ablations ``no-sliding`` and ``no-rolling-friction``). :func:`load_scenario`
reads one (``extends`` merged) and :func:`scenario_from_dict` validates it into a frozen
:class:`Scenario`. Turning a scenario and the user's choices into a run is
:mod:`.resolution`'s job; this module reads files and checks their layout, nothing else.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Any, Mapping

from ..errors import ConfigError
from ..params import read_toml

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




def _check_layout(tree: Mapping[str, Any], source: str) -> None:
    """Unknown keys at the top and in ``[spheres]``, ``[start]``; those two must be tables."""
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


def _config(tree: Mapping[str, Any], source: str) -> str:
    config = tree.get("config")
    if not isinstance(config, str) or not config:
        raise ConfigError(f"{source}: config must name a parameter config (e.g. \"c2\" or a .toml path)")
    return config


def _snapshot_times(tree: Mapping[str, Any], source: str) -> tuple[float, ...]:
    times = tree.get("snapshot_times", [])
    if not isinstance(times, list) or any(isinstance(t, bool) or not isinstance(t, (int, float)) or t < 0
                                          for t in times):
        raise ConfigError(f"{source}: snapshot_times must be a list of non-negative seconds (got {times!r})")
    return tuple(float(t) for t in times)


def _choice(table: Mapping[str, Any], key: str, where: str, default: str, allowed: tuple, source: str) -> str:
    value = table.get(key, default)
    if value not in allowed:
        raise ConfigError(f"{source}: {where}.{key} must be one of {', '.join(allowed)} (got {value!r})")
    return value


def _variants(tree: Mapping[str, Any], source: str) -> dict[str, Variant]:
    """``[variants.NAME]`` tables: a description and dotted overrides each."""
    raw_variants = tree.get("variants", {})
    if not isinstance(raw_variants, Mapping):
        raise ConfigError(f"{source}: [variants] must be a table")
    variants = {}
    for vname, raw in raw_variants.items():
        if not isinstance(raw, Mapping) or set(raw) - {"description", "overrides"}:
            raise ConfigError(f"{source}: variants.{vname} must hold only 'description' and 'overrides'")
        vo = raw.get("overrides", {})
        if not isinstance(vo, Mapping):
            raise ConfigError(f"{source}: variants.{vname}.overrides must be a table of dotted keys")
        variants[vname] = Variant(vname, str(raw.get("description", "")), _flat_overrides(vo))
    return variants


def _groups(tree: Mapping[str, Any], source: str, n_smooth: int, n_rough: int) -> tuple[Group, ...]:
    """``[[groups]]``: each group's counts, the scenario's ``[spheres]`` counts where it gives none."""
    raw_groups = tree.get("groups", [])
    if not isinstance(raw_groups, list):
        raise ConfigError(f"{source}: groups must be an array of tables ([[groups]])")
    groups = []
    for i, g in enumerate(raw_groups):
        if not isinstance(g, Mapping) or set(g) - {"n_smooth", "n_rough"}:
            raise ConfigError(f"{source}: groups[{i}] may hold only n_smooth and n_rough")
        groups.append(Group(_count(g, "n_smooth", source, n_smooth), _count(g, "n_rough", source, n_rough)))
    return tuple(groups)


def scenario_from_dict(tree: Mapping[str, Any], name: str, source: str = "<dict>") -> Scenario:
    """Validate a scenario tree (the TOML layout, ``extends`` already merged)."""
    _check_layout(tree, source)
    spheres, start = tree.get("spheres", {}), tree.get("start", {})
    config = _config(tree, source)
    times = _snapshot_times(tree, source)
    arrangement = _choice(spheres, "arrangement", "spheres", "mixed", ARRANGEMENTS, source)
    fill = _choice(start, "fill", "start", "random", FILLS, source)
    overrides = tree.get("overrides", {})
    if not isinstance(overrides, Mapping):
        raise ConfigError(f"{source}: [overrides] must be a table of dotted keys")
    variants = _variants(tree, source)
    n_smooth = _count(spheres, "n_smooth", source, 0)
    n_rough = _count(spheres, "n_rough", source, 0)
    groups = _groups(tree, source, n_smooth, n_rough)
    scenario = Scenario(
        name=name,
        description=str(tree.get("description", "")),
        config=config,
        seconds=_number(tree, "seconds", source, positive=True, default=60.0),
        replicas=_count(tree, "replicas", source, 1, minimum=1),
        equilibration=_number(tree, "equilibration", source, default=1.5),
        snapshot_times=times,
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
        groups=groups,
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



__all__ = [
    "ARRANGEMENTS", "FILLS", "Group", "Scenario", "Variant", "list_scenarios", "load_scenario",
    "scenario_folder", "scenario_from_dict", "shipped_scenarios",
]
