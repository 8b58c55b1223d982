"""Analysis of one run folder: read manifest/timeseries/snapshots, write figures and analysis.json.

A run folder (docs/CONTRACT.md; read through :mod:`taichi_seg.runfolder`) holds the manifest, the
timeseries (one row per time and replica) and the snapshots. What is analysed follows the plate:

- a hill (``params.hill.height > 0``, C2 and its variants): escape curves per replica group
  (``manifest.groups``, e.g. ``{"n0": 25}`` for the light-only runs) and species, their mean and
  std, the EPL fit to the mean and to every replica, an exponential fit beside it, the fraction
  left at the end and the separation N_d/N_d0 - N_l/N_l0; for several light-only groups also one
  shared (b, c) as in the EPL's Fig. 4.
- a flat plate (C1): neighbour-colour statistics of every snapshot (mixing index, chi-square),
  and at three panel times (1, 6 and 16 min, or the same fractions of a shorter run) the
  colour-shuffle test and the EPL Fig. 2 style panels.

Figures are written as PNG and PDF next to the data; ``analysis.json`` holds every number (NaN
written as null).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..runfolder import ANALYSIS, SNAPSHOTS, RunFolder, atomic_write_text, jsonable
from .escape import PAPER, fit_curvature, fit_ensemble, fit_escape_shared
from .neighbours import NeighbourStats

#: Version of the layout of analysis.json (2: C1's relative MSD, bonds kept and interface profile;
#: 3: the interface's levels).
ANALYSIS_VERSION = 3
#: Times of the EPL's C1 panels [s] (Fig. 2: 1, 6, 16 min).
C1_PANEL_TIMES = (60.0, 360.0, 960.0)
#: Permutations of the colour-shuffle test at each panel.
SHUFFLE_PERMUTATIONS = 199
#: At most this many snapshots enter the mixing-index time series (evenly subsampled).
MAX_MIXING_SNAPSHOTS = 120

SPECIES_KEYS = ("light", "dark")


@dataclass(frozen=True)
class RunData:
    """The contents of a run folder.

    Attributes:
        path: the folder; manifest: manifest.json as a dict.
        time: (T,) [s] sample times of timeseries.csv.
        series: column -> (R, T) float (NaN where a replica has no row at that time).
        n_left: (R, T, 2) [spheres] light and dark counts left of the crest.
    """

    path: Path
    manifest: dict
    time: np.ndarray
    series: dict
    n_left: np.ndarray

    @property
    def n_replicas(self) -> int:
        return int(self.n_left.shape[0])

    @property
    def params(self) -> dict:
        return self.manifest.get("params", {})

    @property
    def box(self) -> tuple[float, float] | None:
        box = self.manifest.get("box") or self.params.get("box")
        if not box:
            return None
        return float(box["length"]), float(box["width"])

    @property
    def diameter(self) -> float | None:
        d = self.params.get("spheres", {}).get("diameter")
        return None if d is None else float(d)

    @property
    def has_hill(self) -> bool:
        return float(self.params.get("hill", {}).get("height", 0.0) or 0.0) > 0.0

    @property
    def folder(self) -> RunFolder:
        return RunFolder(self.path, self.manifest)

    def anatomy(self) -> dict | None:
        """The engine's escape anatomy (MODEL.md §13) as a dict, or None when the run has none."""
        return self.folder.anatomy()

    def climb_ratio(self) -> float:
        """a_d / a_l of the run's parameters (MODEL.md §13), nan when they cannot be read."""
        from .anatomy import climb_ratio

        try:
            return climb_ratio(self.folder.params()[0])
        except Exception:  # noqa: BLE001 - an old or partial manifest: no ratio, no regime
            return float("nan")

    def snapshots(self):
        """The snapshot arrays as a dict, or None when the run has recorded none."""
        folder = self.folder
        return folder.snapshot_arrays() if folder.has_snapshots() else None


def read_run(run_dir) -> RunData:
    """Read a run folder's manifest and timeseries (raises TaichiSegError naming what is missing)."""
    folder = RunFolder.open(Path(run_dir), check=False)
    time, series = folder.timeseries_table()
    n_left = np.stack([series["n_left_smooth"], series["n_left_rough"]], axis=-1)
    return RunData(path=folder.path, manifest=folder.manifest, time=time, series=series, n_left=n_left)


# ---- helpers ------------------------------------------------------------------------------------


def _group_replicas(manifest: dict, n_rep: int) -> list[tuple[dict, list[int]]]:
    """[(label, replica indices)] in first-seen order; one group when the manifest has none."""
    labels = manifest.get("groups") or [{}] * n_rep
    if len(labels) != n_rep:
        labels = [{}] * n_rep
    out: dict[str, tuple[dict, list[int]]] = {}
    for r, lab in enumerate(labels):
        key = json.dumps(lab or {}, sort_keys=True)
        out.setdefault(key, (lab or {}, []))[1].append(r)
    return list(out.values())


def _label_text(label: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in label.items()) or "all replicas"


# ---- C2: escape ---------------------------------------------------------------------------------
def analyze_escape(run: RunData, anatomies: list | None = None):
    """Escape analysis of a hill run; ``anatomies``: :func:`group_anatomies` of it, if already made.

    Returns (json-ready dict, {group key: {species: EnsembleFit}}, SharedEscapeFit or None).
    """
    t = run.time
    groups_out, fits = [], {}
    anatomies = group_anatomies(run) if anatomies is None else anatomies
    for i, (label, reps) in enumerate(_group_replicas(run.manifest, run.n_replicas)):
        per_species = {}
        entry = {"label": label, "replicas": reps, "species": {}}
        if anatomies:
            entry["anatomy"] = anatomies[i].to_dict()
        for s in (0, 1):
            counts = run.n_left[reps, :, s]
            if not np.any(np.nan_to_num(counts[:, 0]) > 0):
                continue
            ens = fit_ensemble(t, counts)
            per_species[s] = ens
            entry["species"][SPECIES_KEYS[s]] = ens.to_dict()
        if 0 in per_species and 1 in per_species:
            sep = _separation(per_species[0], per_species[1])
            entry["separation"] = {"end": float(sep[-1]), "max": float(np.nanmax(sep)),
                                   "time_of_max": float(t[int(np.nanargmax(sep))])}
        groups_out.append(entry)
        fits[json.dumps(label, sort_keys=True)] = per_species
    out = {"time_end": float(t[-1]), "n_times": int(len(t)), "groups": groups_out}
    # several light-only groups (different N0): one shared (b, c), the EPL's Fig. 4
    light = [f[0] for f in fits.values() if 0 in f and 1 not in f]
    shared = None
    if len(light) >= 2:
        try:
            shared = fit_escape_shared([(e.time, e.mean, None) for e in light])
            out["light_only_shared_fit"] = shared.to_dict()
        except ValueError as exc:
            out["light_only_shared_fit"] = {"error": str(exc)}
        # curvature c N0/b per N0 with b held at the shared value (EPL: grows with N)
        curv = []
        for e in sorted(light, key=lambda e: e.n0):
            try:
                curv.append((e.n0, *fit_curvature(e.time, e.mean, e.n0, shared.b)))
            except (ValueError, AttributeError):
                curv.append((e.n0, np.nan, np.nan))
        values = [c[1] for c in curv]
        out["light_only_curvature"] = {
            "n0": [c[0] for c in curv], "c_n0_over_b": values, "err": [c[2] for c in curv],
            "b_fixed": None if shared is None else shared.b,
            "increasing": bool(np.all(np.isfinite(values)) and np.all(np.diff(values) > 0))}
    return out, fits, shared


def _separation(light, dark) -> np.ndarray:
    """N_d/N_d0 - N_l/N_l0 of the ensemble means, (T,)."""
    with np.errstate(invalid="ignore", divide="ignore"):
        return dark.mean / dark.mean[0] - light.mean / light.mean[0]


def _escape_figures(run: RunData, fits: dict, shared, formats, anatomies: list = ()) -> list[str]:
    from .plots import new_figure, plot_escape_ensemble, plot_light_only, plot_paper_curve, save_figure

    written = []
    name = run.manifest.get("scenario", run.path.name)
    light_only = {k: f for k, f in fits.items() if 0 in f and 1 not in f}
    if len(light_only) >= 2:
        groups = {f[0].n0: f[0] for f in light_only.values()}
        fig, ax = new_figure(6, 4)
        p = PAPER["c2-light"]
        plot_light_only(groups, shared=shared, ax=ax, paper=(p["b"], p["c"]))
        written += save_figure(fig, run.path / "fig_light_only", formats)
    for i, (key, per_species) in enumerate(fits.items()):
        if key in light_only and len(light_only) >= 2:
            continue
        fig, ax = new_figure(6, 4)
        label = json.loads(key)
        plot_escape_ensemble(per_species, ax=ax, title=f"{name} ({_label_text(label)}, "
                                                        f"{len(next(iter(per_species.values())).counts)} replicas)")
        if 0 in per_species:
            p = PAPER["c2"] if 1 in per_species else PAPER["c2-light"]
            plot_paper_curve(p["b"], p["c"], per_species[0].n0, float(run.time[-1]), ax=ax)
        suffix = "" if len(fits) == 1 else f"_{i}"
        written += save_figure(fig, run.path / f"fig_escape{suffix}", formats)
    written += _reach_figures(run, anatomies, formats)
    return [p.name for p in written]


def group_anatomies(run: RunData) -> list:
    """The escape anatomy (MODEL.md §13) of each replica group of ``run``, in the order of its
    groups; [] when the run has no (matching) ``anatomy.npz``."""
    from .anatomy import compute as compute_anatomy

    record = run.anatomy()
    if record is None or np.shape(record["reach_hist"])[0] != run.n_replicas:
        return []
    climb = run.climb_ratio()
    return [compute_anatomy(record, replicas=reps, climb=climb, diameter=run.diameter)
            for _, reps in _group_replicas(run.manifest, run.n_replicas)]


def _reach_figures(run: RunData, anatomies: list, formats) -> list:
    """fig_reach[_i]: the reach distributions of each replica group (MODEL.md §13)."""
    from .plots import new_figure, plot_reach, save_figure

    if not anatomies:
        return []
    record = run.anatomy()
    groups = _group_replicas(run.manifest, run.n_replicas)
    written = []
    for i, ((label, reps), res) in enumerate(zip(groups, anatomies)):
        if res.light.excursions + res.dark.excursions == 0:
            continue
        fig, ax = new_figure(6, 4)
        plot_reach(np.asarray(record["reach_hist"])[reps], float(record["bin_width"]), res, ax=ax,
                   title=f"excursions out of the wall layer ({_label_text(label)}, {len(reps)} replicas)")
        suffix = "" if len(groups) == 1 else f"_{i}"
        written += save_figure(fig, run.path / f"fig_reach{suffix}", formats)
    return written


# ---- C1: mixing ---------------------------------------------------------------------------------
def panel_times(available, targets=C1_PANEL_TIMES) -> tuple[list[int], bool]:
    """Indices of the snapshots nearest the EPL's panel times, and whether they were scaled.

    If the run is shorter than the last target, the targets are scaled by t_end / 960 s (a quick
    run then shows 1/16, 6/16 and 16/16 of its length).
    """
    available = np.asarray(available, float)
    t_end = available.max()
    scaled = t_end < 0.98 * targets[-1]
    want = np.array(targets) * (t_end / targets[-1] if scaled else 1.0)
    idx = [int(np.argmin(np.abs(available - w))) for w in want]
    return sorted(dict.fromkeys(idx)), bool(scaled)


def analyze_mixing(run: RunData, k: int = 6, n_perm: int = SHUFFLE_PERMUTATIONS, seed: int = 0, snaps=None):
    """Neighbour statistics of a flat-plate run's snapshots (``snaps``: the run's snapshot arrays
    when the caller has them already). Returns (json dict, panel list)."""
    snaps = run.snapshots() if snaps is None else snaps
    if snaps is None:
        return {"error": f"no {SNAPSHOTS}"}, []
    times = np.asarray(snaps["time"], float)
    pos_all, spc_all = snaps["position"], snaps["species"]
    active = snaps.get("active")
    box = run.box
    n_s, n_rep = pos_all.shape[0], pos_all.shape[1]

    def stats_at(i, r):
        spc = spc_all[i, r].astype(int)
        if active is not None:
            spc = np.where(active[i, r], spc, -1)
        return NeighbourStats(k).compute(pos_all[i, r], spc, box=box), spc

    sel = np.unique(np.linspace(0, n_s - 1, min(n_s, MAX_MIXING_SNAPSHOTS)).round().astype(int))
    mix = np.full((n_rep, len(sel)), np.nan)
    pchi = np.full((n_rep, len(sel)), np.nan)
    for j, i in enumerate(sel):
        for r in range(n_rep):
            try:
                st, _ = stats_at(i, r)
            except ValueError:
                continue
            mix[r, j], pchi[r, j] = st.mixing_index, st.p_value
    idx, scaled = panel_times(times)
    panels, panel_out = [], []
    for i in idx:
        entry = {"time": float(times[i]), "snapshot": int(i), "replicas": []}
        for r in range(n_rep):
            try:
                st, spc = stats_at(i, r)
            except ValueError as exc:
                entry["replicas"].append({"replica": r, "error": str(exc)})
                continue
            sh = st.shuffle_test(n_perm=n_perm, seed=seed + r)
            entry["replicas"].append({"replica": r, **st.to_dict(), "shuffle": sh.to_dict()})
            if r == 0:
                panels.append((float(times[i]), pos_all[i, r][spc >= 0], spc[spc >= 0], st))
        ps = [e["shuffle"]["p_value"] for e in entry["replicas"] if "shuffle" in e]
        entry["shuffle_p_min"] = float(min(ps)) if ps else None
        entry["mixing_index_mean"] = float(np.mean([e["mixing_index"] for e in entry["replicas"]
                                                    if "mixing_index" in e])) if ps else None
        panel_out.append(entry)
    out = {"k": k, "wall_margin": "auto (median k-th neighbour distance)",
           "times": times[sel], "mixing_index": mix, "chi2_p_value": pchi,
           "panels": panel_out, "panel_times_scaled": scaled,
           "panel_targets": list(C1_PANEL_TIMES)}
    return out, panels


def _mixing_figures(run: RunData, out: dict, panels, formats, struct: dict | None = None) -> list[str]:
    from .plots import new_figure, plot_c1_panels, plot_c1_structure, plot_mixing_index, save_figure

    written = []
    if panels:
        axes = plot_c1_panels(panels, box=run.box, diameter=run.diameter)
        written += save_figure(axes[0, 0].figure, run.path / "fig_c1_panels", formats)
    if len(out.get("times", [])):
        fig, ax = new_figure(5.0, 3.2)
        plot_mixing_index(out["times"], out["mixing_index"], ax=ax)
        written += save_figure(fig, run.path / "fig_mixing_index", formats)
    if struct is not None and len(struct.get("times", [])) > 1:
        axes = plot_c1_structure(struct)
        written += save_figure(axes[0, 0].figure, run.path / "fig_c1_structure", formats)
    return [p.name for p in written]


def analysis_is_current(run_dir) -> bool:
    """Whether ``run_dir`` holds an analysis.json written by this :data:`ANALYSIS_VERSION`."""
    try:
        return json.loads((Path(run_dir) / ANALYSIS).read_text()).get("analysis_version") == ANALYSIS_VERSION
    except (OSError, ValueError, AttributeError):
        return False


# ---- entry point --------------------------------------------------------------------------------
def analyze_run(run_dir, k: int = 6, figures: bool = True, formats=("png", "pdf"),
                n_perm: int = SHUFFLE_PERMUTATIONS) -> dict:
    """Analyse a run folder; writes ``analysis.json`` and figures into it and returns the dict.

    Args:
        run_dir: the run folder (docs/CONTRACT.md layout).
        k: neighbours per centre in the C1 statistics.
        figures: also write the figures (PNG and PDF, ``formats``).
        n_perm: permutations of the colour-shuffle test at the C1 panel times.
    """
    run = read_run(run_dir)
    man = run.manifest
    result = {
        "analysis_version": ANALYSIS_VERSION, "run": run.path.name,
        "scenario": man.get("scenario"), "variant": man.get("variant"),
        "status": man.get("status"), "replicas": run.n_replicas, "n_slots": man.get("n_slots"),
        "seconds": man.get("seconds"), "time_end": float(run.time[-1]),
        "groups": man.get("groups"), "replica_params": man.get("replica_params"),
        "kind": "escape" if run.has_hill else "mixing", "figures": [],
    }
    if run.has_hill:
        anatomies = group_anatomies(run)
        esc, fits, shared = analyze_escape(run, anatomies)
        result["escape"] = esc
        if figures:
            result["figures"] += _escape_figures(run, fits, shared, formats, anatomies)
    else:
        snaps = run.snapshots()
        mixing, panels = analyze_mixing(run, k=k, n_perm=n_perm, snaps=snaps)
        result["mixing"] = mixing
        if snaps is not None and run.diameter:
            from .structure import structure_series

            result["structure"] = structure_series(snaps, run.diameter, box=run.box)
        if figures:
            result["figures"] += _mixing_figures(run, mixing, panels, formats, result.get("structure"))
    result = jsonable(result)
    atomic_write_text(run.path / ANALYSIS, json.dumps(result, indent=1, allow_nan=False))
    return result
