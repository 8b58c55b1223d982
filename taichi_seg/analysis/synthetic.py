"""Synthetic data with known answers: packings, colourings and run folders in the contract format.

Used by the tests and for trying the analysis without the simulator. Escape counts follow the
EPL's closed form (so a fit must return the b, c put in); C1 colourings go from fully segregated
(light right, dark left) to random by swapping a growing fraction of spheres, so the mixing index
rises from ~0 to ~1. Folders are written through :mod:`taichi_seg.runfolder` (docs/CONTRACT.md).
Positions in metres, times in seconds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..params import load_params, params_from_dict
from ..runfolder import TIMESERIES_COLUMNS, RunFolder, manifest_for
from .escape import escape_curve


def triangular_lattice(nx: int, ny: int, spacing: float = 1.0, jitter: float = 0.0, seed: int = 0):
    """Centres of a triangular (hexagonal close-packed) lattice of nx x ny sites.

    Rows are ``spacing`` * sqrt(3)/2 apart, odd rows shifted by half a spacing; ``jitter`` is the
    std of a Gaussian displacement in units of ``spacing``. Returns ((nx*ny, 2) positions,
    (L, W) box with half a spacing of clearance between the outermost sites and each side).
    """
    i, j = np.meshgrid(np.arange(nx), np.arange(ny), indexing="ij")
    x = spacing * (i + 0.5 * (j % 2) + 0.5)
    y = spacing * (np.sqrt(3) / 2 * j + 0.5)
    pos = np.stack([x.ravel(), y.ravel()], axis=1)
    if jitter:
        pos = pos + np.random.default_rng(seed).normal(0.0, jitter * spacing, pos.shape)
    box = (spacing * (nx + (0.5 if ny > 1 else 0.0)), spacing * (np.sqrt(3) / 2 * (ny - 1) + 1.0))
    return pos, box


def random_species(n: int, fraction_light: float = 0.5, seed: int = 0) -> np.ndarray:
    """(n,) int8: round(n * fraction_light) light (0) spheres, the rest dark (1), in random order."""
    n_light = int(round(n * fraction_light))
    spc = np.r_[np.zeros(n_light, np.int8), np.ones(n - n_light, np.int8)]
    return np.random.default_rng(seed).permutation(spc)


def segregated_species(position) -> np.ndarray:
    """(n,) int8: the C1 start, dark (1) on the left half (by x rank), light (0) on the right."""
    position = np.asarray(position, float)
    order = np.argsort(position[:, 0], kind="stable")
    spc = np.zeros(len(position), np.int8)
    spc[order[: len(position) // 2]] = 1
    return spc


def partially_mixed(species, fraction: float, seed: int = 0) -> np.ndarray:
    """Shuffle the colours of a random ``fraction`` of the spheres (0: unchanged, 1: random)."""
    species = np.array(species, copy=True)
    rng = np.random.default_rng(seed)
    pick = rng.random(len(species)) < fraction
    species[pick] = rng.permutation(species[pick])
    return species


def _manifest(scenario: str, params, replicas: int, n_slots: int, seconds: float,
              groups=None, seeds=None, variant=None) -> dict:
    extra = {"groups": groups} if groups is not None else {}
    if seeds is not None:
        extra["seeds"] = seeds
    return manifest_for(scenario, params, replicas=replicas, n_slots=n_slots, seconds=seconds, variant=variant,
                        arch="synthetic", precision="f64", reason="synthetic data", command=["synthetic"],
                        versions={"taichi": None, "numpy": np.__version__, "python": None, "taichi_seg": None},
                        **extra)


def write_run(path, manifest: dict, time, n_left, snapshots: dict | None = None) -> Path:
    """Write a run folder through :class:`~taichi_seg.runfolder.RunFolder`: the manifest, the
    timeseries from (R, T, 2) counts (times rounded to 6 digits) and, if given, the snapshot
    arrays (``step`` is added from the times at the manifest's dt when absent).

    Energy columns are written as zeros (the analysis does not use them yet).
    """
    time = np.asarray(time, float)
    n_left = np.asarray(n_left)
    zeros = [0.0] * (len(TIMESERIES_COLUMNS) - 4)
    folder = RunFolder.create(Path(path), manifest)
    folder.write_timeseries([float(f"{t:.6g}"), r, int(n_left[r, ti, 0]), int(n_left[r, ti, 1]), *zeros]
                            for ti, t in enumerate(time) for r in range(n_left.shape[0]))
    if snapshots is not None:
        arrays = dict(snapshots)
        if "step" not in arrays:
            dt = params_from_dict(manifest["params"]).dt
            arrays["step"] = np.rint(np.asarray(arrays["time"], float) / dt).astype(np.int64)
        folder.write_snapshot_arrays(arrays)
    return folder.path


def synthetic_c2_run(path, b: float = 0.01737, c: float = 0.0003117, n0_light=50, n0_dark=50,
                     replicas: int = 4, seconds: float = 600.0, every: float = 5.0,
                     dark_rate: float = 2e-4, noise: float = 1.0, seed: int = 0,
                     scenario: str = "c2", groups=None, params_overrides=None) -> Path:
    """A C2-like run folder: light counts = round(closed form + noise), dark decays slowly.

    ``n0_light`` may be a list (one per replica) for light-only runs with several N0; set
    ``n0_dark=0`` for light only. ``noise`` is the std [spheres] of the Gaussian added per sample.
    """
    rng = np.random.default_rng(seed)
    params = load_params("c2", overrides=params_overrides or {})
    t = np.arange(0.0, seconds + 1e-9, every)
    n0s = list(n0_light) if np.ndim(n0_light) else [n0_light] * replicas
    counts = np.zeros((len(n0s), len(t), 2))
    for r, n0 in enumerate(n0s):
        light = escape_curve(t, b, c, n0) + rng.normal(0.0, noise, t.shape)
        dark = n0_dark * np.exp(-dark_rate * t) + rng.normal(0.0, noise, t.shape)
        # counts cannot grow back (spheres do not return) and stay within [0, N0]
        light = np.minimum.accumulate(np.clip(np.round(light), 0, n0))
        dark = np.minimum.accumulate(np.clip(np.round(dark), 0, n0_dark))
        light[0], dark[0] = n0, n0_dark
        counts[r, :, 0], counts[r, :, 1] = light, dark
    n_slots = int(max(n0s) + n0_dark)
    if groups is None and np.ndim(n0_light):
        groups = [{"n0": int(n)} for n in n0s]
    man = _manifest(scenario, params, len(n0s), n_slots, seconds, groups=groups)
    return write_run(path, man, t, counts)


def synthetic_c1_run(path, nx: int = 40, ny: int = 12, replicas: int = 1, seconds: float = 960.0,
                     snapshot_every: float = 60.0, mix_time: float = 400.0, seed: int = 0) -> Path:
    """A C1-like run folder on a jittered triangular packing filling the C1 box.

    Colours start segregated and a fraction 1 - exp(-t / mix_time) of the spheres is shuffled at
    time t, so by 960 s (mix_time = 400 s) 91 % are random.
    """
    params = load_params("c1")
    L, W = params.box.length, params.box.width
    d = params.spheres.diameter
    spacing = min(L / (nx + 0.5), W / (np.sqrt(3) / 2 * (ny - 1) + 1.0))
    if spacing < d:
        raise ValueError(f"{nx} x {ny} spheres of d = {d} m do not fit the C1 box")
    times = np.arange(0.0, seconds + 1e-9, snapshot_every)
    S, N = len(times), nx * ny
    position = np.zeros((S, replicas, N, 2))
    species = np.zeros((S, replicas, N), np.int8)
    for r in range(replicas):
        pos, _ = triangular_lattice(nx, ny, spacing, jitter=0.03, seed=seed + r)
        start = segregated_species(pos)
        for s, t in enumerate(times):
            position[s, r] = pos
            species[s, r] = partially_mixed(start, 1.0 - np.exp(-t / mix_time), seed=seed + 1000 * r + s)
    crest = params.crest_x
    n_left = np.stack([((position[..., 0] < crest) & (species == k)).sum(axis=-1) for k in (0, 1)],
                      axis=-1).transpose(1, 0, 2)  # (R, S, 2)
    snaps = {
        "time": times, "position": position, "velocity": np.zeros_like(position),
        "angular_velocity": np.zeros((S, replicas, N, 3)), "species": species,
        "active": np.ones((S, replicas, N), bool), "rolling": np.ones((S, replicas, N), bool),
    }
    man = _manifest("c1", params, replicas, N, seconds)
    return write_run(path, man, times, n_left, snaps)
