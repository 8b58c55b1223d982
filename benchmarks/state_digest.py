"""State digests of a short driven run in every CPU mode: has a change moved any bit?

Builds two small systems that touch every stage of the step (pairs with spin, all four walls,
the hill and its slope, the drive, rolling and sliding): a C2 pack of 2 x 60 spheres and a
dense flat C1 patch of 2 x 150 spheres, each with random velocities and random spins about all
three axes. Each runs ``--steps`` steps in modes "serial", "replicas" and "particles", and the
SHA-256 of its state arrays (positions, velocities, spins, rolling flags and, where the mode sums
them in a fixed order, the energy books) is printed as JSON. Mode "particles" adds the books
with parallel atomics, so only its state arrays are digested.

    python benchmarks/state_digest.py --out before.json       # on the old engine
    python benchmarks/state_digest.py --compare before.json   # on the new one: exit 1 if any differ

``--systems c2`` runs one system only. ``--set key=value`` applies overrides (e.g.
``contact.vertical_friction=false``). The JIT targets the host CPU, so digests are comparable only
on one machine (recorded as ``host``). tests/test_vertical_friction.py compares the C2 digests of
400 steps with those of the engine before issue 22 (tests/data).
"""

from __future__ import annotations

import argparse
import hashlib
import json
import platform
import sys
from pathlib import Path

import numpy as np

MODES = ("serial", "replicas", "particles")
SYSTEMS = ("c2", "c1")
STATE_ARRAYS = ("x", "v", "w", "rolling")


def host_id() -> str:
    """CPU model and a hash of its flags (what the JIT targets), from /proc/cpuinfo."""
    model, flags = platform.processor() or platform.machine(), ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and model in ("", platform.machine(), platform.processor()):
                model = value.strip()
            if key.strip() == "flags" and not flags:
                flags = hashlib.sha256(value.strip().encode()).hexdigest()[:12]
    except OSError:
        pass
    return f"{model} flags:{flags}"


def initial_state(system: str, params, replicas: int = 2):
    """Positions, velocities, spins and species of a small ``system`` ("c2" or "c1"), seed 0."""
    rng = np.random.default_rng(0)
    d = params.spheres.diameter
    n, fill, speed = (60, 0.25, 0.08) if system == "c2" else (150, 0.12, 0.05)
    sites = []
    spacing = 1.02 * d
    rows = int((params.box.width - d) / (spacing * np.sqrt(3) / 2)) + 1
    for c in range(int((fill * params.box.length - d) / spacing) + 1):
        for r in range(rows):
            sites.append((0.51 * d + c * spacing + (0.5 * spacing if r % 2 else 0.0),
                          0.51 * d + r * spacing * np.sqrt(3) / 2))
    sites = np.array(sites)
    pos = np.stack([sites[rng.choice(len(sites), n, replace=False)] for _ in range(replicas)])
    vel = rng.normal(0.0, speed, (replicas, n, 2))
    spin = rng.normal(0.0, speed / (0.5 * d), (replicas, n, 3))
    species = rng.integers(0, 2, (replicas, n))
    return pos, vel, spin, species


def digest(system: str, mode: str, steps: int, overrides: dict) -> dict:
    import taichi_seg as ts

    params = ts.load_params(system, overrides)
    pos, vel, spin, species = initial_state(system, params)
    sim = ts.Simulation(params, species, mode=mode)
    sim.set_state(position=pos, velocity=vel, angular_velocity=spin)
    sim.reset_energy_books()
    sim.step(steps)
    state = sim.get_state()
    names = STATE_ARRAYS + (() if mode == "particles" else ("books",))
    h = hashlib.sha256()
    for name in names:
        h.update(np.ascontiguousarray(state[name]).tobytes())
    return {"sha256": h.hexdigest(), "arrays": list(names), "steps": steps}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--systems", default=",".join(SYSTEMS), help="comma-separated subset of c2,c1")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--out", type=Path)
    ap.add_argument("--compare", type=Path)
    args = ap.parse_args(argv)
    from taichi_seg.params import parse_override

    overrides = dict(parse_override(s) for s in args.set)
    result = {"host": host_id(), "overrides": overrides, "digests": {}}
    for system in args.systems.split(","):
        for mode in MODES:
            result["digests"][f"{system}/{mode}"] = digest(system, mode, args.steps, overrides)
    text = json.dumps(result, indent=1)
    print(text)
    if args.out:
        args.out.write_text(text + "\n")
    if args.compare:
        ref = json.loads(args.compare.read_text())
        if ref["host"] != result["host"]:
            print(f"note: reference recorded on another host ({ref['host']})", file=sys.stderr)
        bad = [k for k, v in ref["digests"].items() if result["digests"].get(k, {}).get("sha256") != v["sha256"]]
        for k in bad:
            print(f"DIFFERS: {k}", file=sys.stderr)
        print("all digests equal" if not bad else f"{len(bad)} digests differ", file=sys.stderr)
        return 1 if bad else 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
