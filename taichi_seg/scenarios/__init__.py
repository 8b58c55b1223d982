"""Scenarios: the paper's experiments as data (TOML), one resolver, and the start protocol.

Four layers, each passed once on the way from a scenario file to the kernels:

- :mod:`.schema`: the scenario files (``c1.toml``, ``c2.toml``, ... or any user file), their data
  types (:class:`Scenario`, :class:`Group`, :class:`Variant`) and loading (:func:`load_scenario`);
- :mod:`.resolution`: :func:`resolve`, the one resolver (merge of the overrides, validation, the
  cost and fit checks) -> a :class:`RunPlan` that a manifest stores and rebuilds;
- :mod:`.builders`: the initial state of a plan, pure numpy (MODEL.md section 9);
- :mod:`.protocol`: the start protocol on the engine (equilibrate, assign species, drive).

No I/O beyond reading the scenario files; running and recording live in
:mod:`taichi_seg.recording`. This module only re-exports the public names of the first two
(the builders and the protocol are imported by name: they pull in scipy and Taichi).
"""

from __future__ import annotations

from .resolution import RunPlan, resolve
from .schema import (ARRANGEMENTS, FILLS, Group, Scenario, Variant, list_scenarios, load_scenario, scenario_folder,
                     scenario_from_dict, shipped_scenarios)

__all__ = [
    "ARRANGEMENTS", "FILLS", "Group", "RunPlan", "Scenario", "Variant", "list_scenarios",
    "load_scenario", "resolve", "scenario_folder", "scenario_from_dict", "shipped_scenarios",
]
