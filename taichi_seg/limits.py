"""What a run will cost, estimated from its inputs before anything is built, and the limits.

A run is refused with one line naming the cause (and how to go past it) when its estimate is past
a limit, before a folder, a list or a Taichi field exists, so a typo such as ``seconds=1e12``
or ``contact.stiffness = 1e30`` neither hangs nor dies with MemoryError or a Taichi stack dump.

Soft limits (``force=True`` goes past them; the command line's ``--force``):

- :data:`MAX_STEPS` time steps in one run (equilibration + driven): 1e9, 9x the paper's 16-minute
  C1 at dt = 9.0 us;
- :data:`MAX_SPHERE_STEPS` sphere-steps (spheres x replicas x steps): 1e13, about 4-5 days at the
  2.2-2.8e7 sphere-steps/s measured on a 2-core CPU (README, *Status*);
- :data:`MAX_REPLICAS` replicas in one run, :data:`MAX_SWEEP_POINTS` points in one sweep;
- memory above :data:`MEMORY_FRACTION` of this machine's RAM.

Hard limits (no flag lifts them: the run cannot work): memory above the machine's RAM, a Taichi
field with 2^31 or more elements, more than :data:`MAX_AXIS_VALUES` values on one sweep axis.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass

from .errors import ConfigError

MAX_STEPS = 1e9
MAX_SPHERE_STEPS = 1e13
MAX_REPLICAS = 100_000
MAX_SWEEP_POINTS = 100_000
MAX_AXIS_VALUES = 1_000_000
MEMORY_FRACTION = 0.5
#: How a soft limit's message ends (``ConfigError.lifted_by`` is "force").
FORCE_HINT = "pass force=True to run it anyway (taichi_seg/limits.py)"
#: Taichi indexes a field with 32-bit integers.
MAX_FIELD_ELEMENTS = 2**31 - 1

#: Bytes held in Python per recorded item (measured order of magnitude, rounded up).
_ROW_BYTES = 600  # one timeseries row (14 numbers in a list)
_EVENT_BYTES = 100  # one step in the Schedule's sets
_SNAPSHOT_SPHERE_BYTES = 2 * 60  # one sphere of one snapshot, twice (list + the stacked copy on flush)
_SITE_BYTES = 64  # one start-lattice site (coordinates and meshgrid temporaries)


def physical_memory() -> int:
    """Bytes of RAM of this machine (16 GiB when it cannot be read)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE")) * int(os.sysconf("SC_PHYS_PAGES"))
    except (AttributeError, ValueError, OSError):
        return 16 << 30


def _grid(params) -> tuple[float, float]:
    cutoff = (1.0 + params.numerics.skin) * params.spheres.diameter
    return max(1.0, math.floor(params.box.length / cutoff)), max(1.0, math.floor(params.box.width / cutoff))


def engine_fields(params, R: float, N: float) -> dict[str, float]:
    """Element counts of the engine's largest fields (``Simulation._allocate``)."""
    ncx, ncy = _grid(params)
    return {"cell list (numerics.cell_capacity x box cells)": R * ncx * ncy * params.numerics.cell_capacity,
            "Verlet lists (numerics.neighbour_capacity)": R * N * params.numerics.neighbour_capacity}


def engine_bytes(params, R: float, N: float) -> float:
    """Bytes of the Taichi fields of a Simulation with R replicas of N slots."""
    fb = 8 if params.numerics.precision == "f64" else 4
    ncx, ncy = _grid(params)
    per_sphere = fb * 12 + 4 * (4 + params.numerics.neighbour_capacity)
    return R * N * per_sphere + R * ncx * ncy * (params.numerics.cell_capacity + 1) * 4 + R * 256


def check_engine(params, R: int, N: int) -> None:
    """Hard limits of one Simulation: ConfigError naming the key (never a Taichi stack dump)."""
    for what, count in engine_fields(params, R, N).items():
        if count > MAX_FIELD_ELEMENTS:
            raise ConfigError(f"{params.source}: the {what} would have {count:.3g} elements, past Taichi's "
                              f"limit of 2^31 per field (box {params.box.length:g} x {params.box.width:g} m, "
                              f"{R} replicas x {N} slots)")
    need, have = engine_bytes(params, R, N), physical_memory()
    if need > have:
        raise ConfigError(f"{params.source}: the engine would need {_gib(need)} of memory, more than this "
                          f"machine's {_gib(have)} (numerics.cell_capacity, numerics.neighbour_capacity, box)")


@dataclass(frozen=True)
class Cost:
    """Estimated cost of one run."""

    steps: float  #: time steps, equilibration + driven
    sphere_steps: float  #: spheres x replicas x steps
    replicas: float
    memory: float  #: bytes: engine fields, start lattice, records held in memory
    dt: float  #: [s]


def estimate(params, *, replicas: float, n_slots: float, seconds: float, equilibration: float,
             sample_every: float, snapshot_every: float, n_snapshot_times: int = 0,
             start_fraction: float = 1.0, spacing: float = 1.0) -> Cost:
    """Cost of a run from its inputs alone (floats throughout: nothing is built)."""
    dt = params.dt
    steps = (seconds + equilibration) / dt
    samples = seconds / sample_every + 2
    snaps = (seconds / snapshot_every + 2 if snapshot_every > 0 else 2) + n_snapshot_times
    d = params.spheres.diameter
    sites = start_fraction * params.box.length * params.box.width / (spacing * spacing * d * d * math.sqrt(3) / 2)
    memory = (engine_bytes(params, replicas, n_slots) + sites * _SITE_BYTES
              + (samples + snaps) * _EVENT_BYTES + samples * replicas * _ROW_BYTES
              + snaps * replicas * n_slots * _SNAPSHOT_SPHERE_BYTES)
    return Cost(steps, steps * replicas * n_slots, replicas, memory, dt)


def check(cost: Cost, params, *, force: bool = False, seconds: float | None = None) -> None:
    """ConfigError (one line) when ``cost`` is past a limit; ``force`` lifts the soft ones.

    A soft limit's ConfigError says ``pass force=True`` and carries ``lifted_by="force"``, so a
    front end can name its own option instead (``taichi_seg.cli.flags``). The counts are checked
    before the memory (the most specific cause first: ``seconds=1e12`` is "too many time steps",
    though its records would not fit in memory either).
    """
    have = physical_memory()
    hint = f"; {FORCE_HINT}"
    if not force:
        if cost.replicas > MAX_REPLICAS:
            raise ConfigError(f"this run would hold {cost.replicas:.3g} replicas, past the limit of "
                              f"{MAX_REPLICAS}{hint}", lifted_by="force")
        if cost.steps > MAX_STEPS:
            why = (f"dt = {cost.dt:.3g} s is collision_time / {params.profile.dt_divisor:g} from contact.stiffness = "
                   f"{params.stiffness:.3g} N/m" if params.numerics.dt == "auto"
                   else f"numerics.dt = {cost.dt:.3g} s")
            span = f"{seconds:.3g} s driven, " if seconds is not None else ""
            raise ConfigError(f"this run would take {cost.steps:.3g} time steps ({span}{why}), past the limit "
                              f"of {MAX_STEPS:.3g}{hint}", lifted_by="force")
        if cost.sphere_steps > MAX_SPHERE_STEPS:
            raise ConfigError(f"this run would take {cost.sphere_steps:.3g} sphere-steps (days of CPU time at "
                              f"~2.5e7/s), past the limit of {MAX_SPHERE_STEPS:.3g}{hint}", lifted_by="force")
    if cost.memory > have:
        raise ConfigError(f"this run would need about {_gib(cost.memory)} of memory, more than this machine's "
                          f"{_gib(have)} (box, sphere counts, replicas, numerics capacities, or the records of "
                          f"a very long run); it cannot run here")
    if not force and cost.memory > MEMORY_FRACTION * have:
        raise ConfigError(f"this run would need about {_gib(cost.memory)} of memory, more than "
                          f"{MEMORY_FRACTION:.0%} of this machine's {_gib(have)}{hint}", lifted_by="force")


def estimate_and_check(params, *, force: bool = False, **inputs) -> Cost:
    """:func:`estimate` from ``inputs`` (its keywords), then :func:`check` with the driven
    ``inputs["seconds"]``: the one call a resolver needs. Returns the cost."""
    cost = estimate(params, **inputs)
    check(cost, params, force=force, seconds=inputs.get("seconds"))
    return cost


def _gib(n: float) -> str:
    return f"{n / (1 << 30):.3g} GiB"


__all__ = ["Cost", "MAX_AXIS_VALUES", "MAX_REPLICAS", "MAX_SPHERE_STEPS", "MAX_STEPS", "MAX_SWEEP_POINTS",
           "MEMORY_FRACTION", "check", "check_engine", "engine_bytes", "estimate", "physical_memory"]
