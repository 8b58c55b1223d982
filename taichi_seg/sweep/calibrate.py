"""Calibration of C2: search the paper's uncertainties and the open choices for its outcome.

MODEL.md section 10a: with the defaults both species leave at Gamma = 0.13, whereas the paper has
all light spheres crossing (fitted N_l(t) = b/(c + ((b - c N0)/N0) e^{bt}), b = 0.01737 s^-1,
c = 0.0003117 s^-1, N0 = 50) and very few dark ones. ``taichi-seg calibrate c2`` searches a box:

- within the paper's stated uncertainties: Gamma = 0.130 +- 0.005 (through drive.amplitude at the
  paper's frequency), each species' mu_s, mu_k, mu_r within its error bar (MODEL.md section 8);
- over the open modelling choices of MODEL.md sections 10a and 12: pair restitution e (0.90 to
  sqrt 0.9), wall restitution, wall friction nu_w, sphere friction nu_k, the right-side slope
  factor (continuous, per replica), and the choices that cannot differ inside one Simulation
  (rolling-friction convention, rolling friction while sliding, absorbing right wall), which
  become separate batches.

Misfit of a point (seed means of the fractions left of the crest, samples after t = 0):
``rms_t(f_l(t) - f_paper(t)) + max(0, 0.8 - f_d(T))``, with f_paper the paper's fitted curve for
the point's N_l0 and f_d(T) the dark fraction left at the end ("very few d cross", MODEL.md 10:
N_d/N_d0 >= 0.8). A point "matches" when the light rms is <= 0.1 and f_d(T) >= 0.8, and is "near"
when the light rms is <= 0.15 and f_d(T) >= 0.7; otherwise nothing in the box comes close.

``target="anatomy"`` scores the escape anatomy instead (MODEL.md section 13): the misfit is
``|log2(r_l / b)| + max(0, KAPPA_TARGET - kappa)`` with r_l = f_l P_l the light escape rate per
sphere and b the paper's; fitting fractions alone cannot find a point that the thermal bound
rules out, while this misfit says how far kappa is from what the paper's outcome needs. Every
point's regime ("thermal", "ceiling", "undetermined") is reported either way.

Every evaluated point of every call is kept in ``table.csv`` / ``table.json`` of the calibration
folder; a later call with another ``seed`` samples new points into its own stage folders
(``seed<k>-stage1``, ...) and extends the table, so a search can grow over days.

Search, coarse to fine, each stage one batched sweep (so resumable, on any executor): stage 1 is a
scrambled Sobol sample of the box (discrete choices drawn from extra Sobol dimensions) at a short
time and few seeds; stage 2 re-runs the best stage-1 points with more seeds and a longer time,
together with points sampled in a box shrunk to ``shrink`` of the full width around each of them.
The best stage-2 point is the answer, with its misfit, its seed spread and the whole record.
"""

from __future__ import annotations

import json
import math
import sys
import time as _time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Callable, Mapping

import numpy as np

from .. import checks
from ..analysis.escape import PAPER, escape_curve
from ..errors import ConfigError, TaichiSegError
from ..runfolder import atomic_write_text, write_json
from .core import SweepFolder, SweepSpec, load_rows, plan_sweep, point_curves, run_sweep
from .grid import GAMMA_KEY, check_keys, check_value, quoted, resolve_point

#: Continuous dimensions (per-replica keys) and their ranges [SI]; drive.gamma is Gamma [-].
DEFAULT_BOX: dict[str, tuple[float, float]] = {
    "drive.gamma": (0.125, 0.135),
    "species.smooth.mu_s": (0.29, 0.37), "species.smooth.mu_k": (0.07, 0.13),
    "species.smooth.mu_r": (1.6e-3, 2.2e-3),
    "species.rough.mu_s": (0.37, 0.45), "species.rough.mu_k": (0.10, 0.14),
    "species.rough.mu_r": (3.6e-3, 4.8e-3),
    "contact.restitution": (0.90, 0.9487),
    "contact.wall_restitution": (0.3, 0.95),
    "contact.wall_friction": (0.05, 0.5),
    "contact.sphere_friction": (0.05, 0.5),
    "hill.right_slope_factor": (5.0, 20.0),
}
#: Discrete choices (not per replica: each combination is its own batch).
DEFAULT_CHOICES: dict[str, tuple] = {
    "substrate.rolling_friction": ("deceleration", "force"),
    "substrate.rolling_friction_while_sliding": (False, True),
    "hill.absorbing_right_wall": (False, True),
}
DARK_TARGET = 0.8  #: N_d/N_d0 at the end must be at least this ("very few d cross")
KAPPA_TARGET = 2.0  #: kappa the paper's outcome needs at its light rate (MODEL.md section 13)
TARGETS = ("fractions", "anatomy")
LIGHT_TOLERANCE = 0.1  #: rms of f_l(t) - f_paper(t) for a match


def misfit(time, fraction, n0_light: float) -> dict[str, float]:
    """Misfit of one point against the paper (module docstring).

    Args:
        time: (T,) [s]; fraction: (S, 2, T) fractions left of the crest per seed; n0_light: N_l0.
    """
    t = np.asarray(time, float)
    f = np.nanmean(np.asarray(fraction, float), axis=0)  # (2, T)
    paper = escape_curve(t, PAPER["c2"]["b"], PAPER["c2"]["c"], n0_light) / n0_light
    sel = t > 0
    light_rms = float(np.sqrt(np.mean((f[0, sel] - paper[sel]) ** 2)))
    dark_end = float(f[1, -1])
    penalty = max(0.0, DARK_TARGET - dark_end)
    return {"misfit": light_rms + penalty, "light_rms": light_rms, "dark_end": dark_end,
            "light_end": float(f[0, -1]), "paper_light_end": float(paper[-1]),
            "matches": bool(light_rms <= LIGHT_TOLERANCE and dark_end >= DARK_TARGET)}


def _sample(box: Mapping[str, tuple], choices: Mapping[str, tuple], n: int, seed: int,
            centre: Mapping[str, Any] | None = None, shrink: float = 1.0) -> list[dict]:
    """``n`` scrambled-Sobol points of the box (or of a box ``shrink`` wide around ``centre``)."""
    import warnings

    from scipy.stats import qmc

    keys, ckeys = list(box), [] if centre is not None else list(choices)
    dim = max(1, len(keys) + len(ckeys))
    with warnings.catch_warnings():  # balance needs n = 2^k; a prefix of the sequence is still well spread
        warnings.simplefilter("ignore", UserWarning)
        u = qmc.Sobol(d=dim, scramble=True, seed=seed).random(max(n, 1))[:n]
    out = []
    for row in u:
        p: dict[str, Any] = {}
        for j, k in enumerate(keys):
            lo, hi = box[k]
            if centre is not None:
                half = 0.5 * shrink * (hi - lo)
                lo, hi = max(lo, centre[k] - half), min(hi, centre[k] + half)
            p[k] = float(lo + row[j] * (hi - lo))
        for j, k in enumerate(ckeys):
            opts = choices[k]
            p[k] = opts[min(len(opts) - 1, int(row[len(keys) + j] * len(opts)))]
        if centre is not None:
            p.update({k: centre[k] for k in choices})
        out.append(p)
    return out


def anatomy_misfit(row: Mapping) -> dict[str, float]:
    """Misfit of a sweep row's escape anatomy (module docstring, ``target="anatomy"``)."""
    rate = row.get("f_light", math.nan) * row.get("P_light", math.nan)
    kappa = row.get("kappa", math.nan)
    b = PAPER["c2"]["b"]
    rate_term = abs(math.log2(rate / b)) if rate > 0 and math.isfinite(rate) else 10.0
    kappa_term = max(0.0, KAPPA_TARGET - kappa) if math.isfinite(kappa) else KAPPA_TARGET
    return {"anatomy_misfit": rate_term + kappa_term, "light_rate": rate, "kappa_term": kappa_term}


def _score(folder: Path, spec: SweepSpec, target: str = "fractions") -> list[dict]:
    plan = plan_sweep(spec)
    sf = SweepFolder(folder)
    scored = []
    for row in load_rows(sf, plan):
        values = plan.values[row["index"]]
        c = point_curves(sf, row["id"])
        m = misfit(c["time"], c["fraction"], row["n0_light"])
        per_seed = [misfit(c["time"], c["fraction"][s:s + 1], row["n0_light"])["misfit"]
                    for s in range(c["fraction"].shape[0])]
        m["misfit_seed_std"] = float(np.std(per_seed, ddof=1)) if len(per_seed) > 1 else math.nan
        am = anatomy_misfit(row)
        m["fractions_misfit"] = m["misfit"]
        if target == "anatomy":
            m["misfit"] = am["anatomy_misfit"]
            m["misfit_seed_std"] = math.nan
        scored.append({"values": values, "id": row["id"], "gamma": row["gamma"], **m, **am,
                       "S_mean": row["S_mean"], "S_std": row["S_std"], "light_end_std": row["light_end_std"],
                       "dark_end_std": row["dark_end_std"], "kappa": row.get("kappa", math.nan),
                       "kappa_low": row.get("kappa_low", math.nan), "kappa_high": row.get("kappa_high", math.nan),
                       "regime": row.get("regime", ""), "seconds": spec.seconds, "seeds": spec.seeds})
    return sorted(scored, key=lambda r: r["misfit"])


TABLE_COLUMNS = ("id", "stage", "seconds", "seeds", "gamma", "misfit", "fractions_misfit", "anatomy_misfit",
                 "light_end", "dark_end", "light_rate", "kappa", "kappa_low", "kappa_high", "regime", "values")


def extend_table(out: Path, stage: str, scored: list[dict]) -> list[dict]:
    """Add ``scored`` points of ``stage`` to ``table.json`` / ``table.csv`` in ``out`` (kept across
    calls; a point evaluated again in the same stage replaces its old row). Returns the table."""
    import csv
    import io

    path = Path(out) / "table.json"
    try:
        table = json.loads(path.read_text()) if path.exists() else []
        if not isinstance(table, list) or not all(isinstance(r, dict) for r in table):
            raise ValueError("not a list of rows")
    except (OSError, ValueError) as exc:
        raise TaichiSegError(f"{path}: unreadable calibration table ({exc}); move it aside to start a new one") \
            from None
    key = {(r["stage"], r["id"]): i for i, r in enumerate(table)}
    for r in scored:
        row = {k: r.get(k) for k in TABLE_COLUMNS if k != "stage"}
        row["stage"] = stage
        row = {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in row.items()}
        if (stage, r["id"]) in key:
            table[key[(stage, r["id"])]] = row
        else:
            table.append(row)
    table.sort(key=lambda r: math.inf if r["misfit"] is None else r["misfit"])
    write_json(path, table)
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(TABLE_COLUMNS)
    for r in table:
        w.writerow(["" if r.get(k) is None else (json.dumps(r[k], sort_keys=True) if k == "values" else r[k])
                    for k in TABLE_COLUMNS])
    atomic_write_text(Path(out) / "table.csv", buf.getvalue())
    return table


def _core_seconds(folder: Path) -> float:
    """Core-seconds spent on a stage: each point's share of its batch's wall time."""
    total = 0.0
    for f in Path(folder).glob("points/*.json"):
        m = json.loads(f.read_text())
        total += m["batch_wall_seconds"] * len(m["seeds"]) / max(1, m["batch_replicas"])
    return total


def _where(key: str, table: Mapping, default: Mapping, argument: str) -> str:
    """Where the search got ``key``: ```box```, or ``the default `box``` when it is the default's."""
    return f"the default `{argument}`" if key in default and table[key] == default[key] else f"`{argument}`"


def check_search(scenario: str, box: Mapping[str, tuple], choices: Mapping[str, tuple],
                 fixed: Mapping[str, Any]) -> None:
    """Every key of the search once, none beside a key that overrides it, every range a finite
    lo < hi, and every end of a range and every choice a value an override accepts (ConfigError,
    one line, before anything runs; it quotes ```box```, ```choices``` or ```fixed```)."""
    from ..scenarios import resolve

    where = {k: _where(k, box, DEFAULT_BOX, "box") for k in box}
    where.update({k: _where(k, choices, DEFAULT_CHOICES, "choices") for k in choices})
    check_keys([("`fixed`", k) for k in fixed] + [(where[k], k) for k in box] + [(where[k], k) for k in choices])
    plain = resolve(scenario, replicas=1).params()
    for k, v in fixed.items():
        check_value(k, v, plain, "`fixed`")
    base = resolve(scenario, replicas=1, overrides={k: v for k, v in fixed.items() if k != GAMMA_KEY}).params()
    if GAMMA_KEY in fixed:
        base = base.with_overrides(resolve_point({GAMMA_KEY: fixed[GAMMA_KEY]}, base))
    for k, rng in box.items():
        try:
            lo, hi = (float(x) for x in rng)
        except (TypeError, ValueError):
            raise ConfigError(f"{where[k]}: {k} must be a range lo:hi of two numbers (got {rng!r})",
                              arguments=quoted(where[k])) from None
        if not (math.isfinite(lo) and math.isfinite(hi)):
            raise ConfigError(f"{where[k]}: {k} = {lo!r}:{hi!r} is not a range of finite numbers",
                              arguments=quoted(where[k]))
        if not lo < hi:
            why = ("reversed (lo > hi); give it as lo:hi" if lo > hi
                   else f"empty (lo = hi); give it in `fixed`: {k}={lo!r}")
            raise ConfigError(f"{where[k]}: {k} = {lo!r}:{hi!r} is {why}", arguments=quoted(where[k], why))
        for v in (lo, hi):
            check_value(k, v, base, where[k])
    for k, opts in choices.items():
        if not opts:
            raise ConfigError(f"{where[k]}: {k} has no values", arguments=quoted(where[k]))
        for v in opts:
            check_value(k, v, base, where[k])


def calibrate(scenario: str = "c2", out: str | Path = "recordings/calibrate-c2", *, points: int = 24,
              seconds: float = 600.0, seeds: int = 4, coarse_seconds: float | None = None,
              coarse_seeds: int = 1, coarse_fraction: float = 2 / 3, refine: int = 2, shrink: float = 0.25,
              box: Mapping[str, tuple] | None = None, choices: Mapping[str, tuple] | None = None,
              fixed: Mapping[str, Any] | None = None, seed: int = 0, sample_every: float = 5.0,
              executor=None, max_replicas: int = 32, log: Callable[[str], None] | None = None,
              result_path: str | Path | None = None, command=None, n_smooth: int | None = None,
              n_rough: int | None = None, equilibration: float | None = None, target: str = "fractions",
              force: bool = False) -> dict:
    """Coarse-to-fine search (module docstring); returns the result dict (also in calibration.json).

    Args:
        points: total parameter points (stage 1 gets ``coarse_fraction`` of them).
        seconds, seeds: driven time [s] and seeds of stage 2; stage 1 uses ``coarse_seconds``
            (default seconds / 2) and ``coarse_seeds``.
        refine: how many stage-1 points stage 2 refines around.
        shrink: width of the refinement box as a fraction of the full box.
        box, choices: replace :data:`DEFAULT_BOX` / :data:`DEFAULT_CHOICES`; fixed: overrides
            for every point (a key fixed here is taken out of the box and the choices).
        n_smooth, n_rough, equilibration: replace the scenario's (small values for smoke tests).
        result_path: also write the small result JSON here (``{"name", "how", "overrides", ...}``,
            what ``taichi_seg.sweep.reproduce.load_calibration`` reads).
        target: "fractions" (the paper's curves) or "anatomy" (light rate and kappa, MODEL.md 13).
        force: go past the soft limits of :mod:`taichi_seg.limits`.

    Raises:
        ConfigError: before stage 1 runs, for an argument out of range (the message starts with
            its name) or either stage past the limits of :mod:`taichi_seg.limits`.
    """
    log = log or (lambda s: print(s, file=sys.stderr, flush=True))
    box, choices, fixed = _search_space(box, choices, fixed)
    check_search(scenario, box, choices, fixed)
    if points < 2:
        raise ConfigError("points must be at least 2 (one per stage)", argument="points")
    if target not in TARGETS:
        raise ConfigError(f"target must be one of {', '.join(TARGETS)} (got {target!r})", argument="target")
    checks.count(seeds, "seeds")
    checks.count(coarse_seeds, "coarse_seeds")
    for name, value in (("seconds", seconds), ("coarse_seconds", coarse_seconds)):
        if value is not None:
            checks.positive_number(value, name)
    prefix = "" if seed == 0 else f"seed{seed}-"  # seed 0 keeps the original layout
    stages = _Stages.of(points, coarse_fraction, refine, seconds, seeds, coarse_seconds, coarse_seeds)
    if "numerics.dt" not in fixed:
        fixed["numerics.dt"] = _one_dt(scenario, box, fixed)
    out = Path(out)
    t0 = _time.perf_counter()
    common = dict(scenario=scenario, seed=seed, sample_every=sample_every, overrides=fixed,
                  max_replicas=max_replicas, n_smooth=n_smooth, n_rough=n_rough, equilibration=equilibration,
                  force=force)
    spec1 = SweepSpec(points=tuple(_sample(box, choices, stages.n1, seed)), seeds=stages.coarse_seeds,
                      seconds=stages.coarse_seconds, **common)
    # either stage past a limit is refused now, not after stage 1 (stage 2's cost from as many points
    # drawn from the same box: the same dt and sphere counts)
    plan_sweep(spec1)
    plan_sweep(replace(spec1, points=tuple(_sample(box, choices, stages.n2, seed + 1)), seeds=seeds,
                       seconds=seconds))
    log(f"calibrate: stage 1 {stages.n1} points x {stages.coarse_seeds} seeds x {stages.coarse_seconds:g} s, "
        f"stage 2 {stages.n2} points x {seeds} seeds x {seconds:g} s ({stages.replica_seconds:.0f} "
        f"replica-seconds simulated)")
    scored1, _ = _run_stage(spec1, out, f"{prefix}stage1", executor, log, command, target)
    if not scored1:
        raise ConfigError("calibrate: stage 1 produced no finished point")
    spec2 = SweepSpec(points=tuple(_refined_points(scored1, box, choices, stages, seed, shrink)), seeds=seeds,
                      seconds=seconds, **common)
    scored2, table = _run_stage(spec2, out, f"{prefix}stage2", executor, log, command, target)
    best = scored2[0] if scored2 else scored1[0]
    wall = _time.perf_counter() - t0
    core_seconds = _core_seconds(out / f"{prefix}stage1") + _core_seconds(out / f"{prefix}stage2")
    best_plan = plan_sweep(spec2 if scored2 else spec1)
    result = _result(scenario, best, best_plan, stages, box=box, choices=choices, fixed=fixed, points=points,
                     shrink=shrink, seed=seed, sample_every=sample_every, core_seconds=core_seconds, wall=wall,
                     out=out, scored1=scored1, scored2=scored2, table=table, target=target)
    write_json(out / "calibration.json", result)
    if result_path is not None:
        write_json(Path(result_path), result)
    log(f"calibrate: best misfit {best['misfit']:.3f} (light rms {best['light_rms']:.3f}, dark left "
        f"{best['dark_end']:.2f}, kappa {best.get('kappa', math.nan):.2f}, {best.get('regime') or 'no'} regime) "
        f"-> {result['verdict']}; {wall:.0f} s wall; table.csv holds {len(table)} points")
    return result


def _search_space(box: Mapping[str, tuple] | None, choices: Mapping[str, tuple] | None,
                  fixed: Mapping[str, Any] | None) -> tuple[dict, dict, dict]:
    """The box and the choices (the defaults unless given), less the keys that ``fixed`` pins;
    a key both pinned and searched with a range of its own is an error."""
    box = dict(DEFAULT_BOX if box is None else box)
    choices = dict(DEFAULT_CHOICES if choices is None else choices)
    fixed = dict(fixed or {})
    for k in fixed:
        if k in box and box[k] != DEFAULT_BOX.get(k) or k in choices and choices[k] != DEFAULT_CHOICES.get(k):
            raise ConfigError(f"{k} is both fixed and searched; give it once")
        box.pop(k, None)
        choices.pop(k, None)
    return box, choices, fixed


@dataclass(frozen=True)
class _Stages:
    """How many points, seeds and driven seconds [s] each of the two stages gets."""

    n1: int
    n2: int
    refine: int  #: stage-1 points that stage 2 refines around
    coarse_seconds: float
    coarse_seeds: int
    seconds: float
    seeds: int

    @classmethod
    def of(cls, points: int, coarse_fraction: float, refine: int, seconds: float, seeds: int,
           coarse_seconds: float | None, coarse_seeds: int) -> "_Stages":
        n1 = max(1, min(points - 1, int(round(points * coarse_fraction))))
        n2 = points - n1
        return cls(n1, n2, max(1, min(refine, n1, n2)), coarse_seconds or seconds / 2.0, coarse_seeds, seconds, seeds)

    @property
    def replica_seconds(self) -> float:
        """Replica-seconds simulated by both stages."""
        return self.n1 * self.coarse_seeds * self.coarse_seconds + self.n2 * self.seeds * self.seconds


def _one_dt(scenario: str, box: Mapping[str, tuple], fixed: Mapping[str, Any]) -> float:
    """One dt [s] for both stages (it is baked into the kernels): t_c / 50 at the box's largest e."""
    from ..scenarios import resolve

    e_max = max(box.get("contact.restitution", (0.0, 0.0))[1], 0.0) or None
    base = resolve(scenario, replicas=1, overrides=fixed).params()
    if e_max is not None:
        base = base.with_overrides({"contact.restitution": max(e_max, base.contact.restitution)})
    return float(base.dt)


def _run_stage(spec: SweepSpec, out: Path, stage: str, executor, log, command, target: str) -> tuple[list, list]:
    """Run one stage's sweep into ``out/stage``, score its points and add them to the table;
    returns (scored points, best first; the whole table)."""
    run_sweep(spec, out / stage, executor, log=log, command=command)
    scored = _score(out / stage, spec, target)
    return scored, extend_table(out, stage, scored)


def _refined_points(scored1: list[dict], box: Mapping[str, tuple], choices: Mapping[str, tuple],
                    stages: _Stages, seed: int, shrink: float) -> list[dict]:
    """Stage 2's points: the best ``stages.refine`` of stage 1, each with points sampled in a box
    ``shrink`` as wide around it, ``stages.n2`` in all."""
    parents = [r["values"] for r in scored1[:stages.refine]]
    points: list[dict] = []
    per_parent = [stages.n2 // stages.refine + (1 if i < stages.n2 % stages.refine else 0)
                  for i in range(stages.refine)]
    for i, (parent, k) in enumerate(zip(parents, per_parent)):
        points.append(dict(parent))
        if k > 1:
            points += _sample(box, choices, k - 1, seed + 1 + i, centre=parent, shrink=shrink)
    return points


def _verdict(best: Mapping) -> str:
    near = best["light_rms"] <= 1.5 * LIGHT_TOLERANCE and best["dark_end"] >= DARK_TARGET - 0.1
    return ("matches the paper within the tolerance" if best["matches"] else
            "the best point is near but does not match the paper's outcome" if near else
            "no point in the box comes close to the paper's outcome")


def _result(scenario: str, best: dict, best_plan, stages: _Stages, *, box: Mapping, choices: Mapping,
            fixed: dict, points: int, shrink: float, seed: int, sample_every: float, core_seconds: float,
            wall: float, out: Path, scored1: list, scored2: list, table: list, target: str) -> dict:
    """The result record (calibration.json): the best point, its overrides and verdict, how it was found."""
    overrides = {k: v for k, v in fixed.items() if k != "numerics.dt"}  # dt: recorded, not shipped
    overrides.update(best_plan.overrides[best_plan.ids.index(best["id"])])
    st = stages
    return {
        "name": "calibrated" if best["matches"] else "best of the calibration search (does not match the paper)",
        "verdict": _verdict(best),
        "matches": best["matches"],
        "overrides": overrides,
        "values": best["values"],
        "gamma": best["gamma"],
        "misfit": best["misfit"], "misfit_seed_std": best["misfit_seed_std"],
        "light_rms": best["light_rms"], "dark_end": best["dark_end"], "dark_end_std": best["dark_end_std"],
        "light_end": best["light_end"], "light_end_std": best["light_end_std"],
        "paper_light_end": best["paper_light_end"], "S_mean": best["S_mean"], "S_std": best["S_std"],
        "how": (f"taichi-seg calibrate {scenario}: stage 1 scrambled Sobol sample of {st.n1} points "
                f"({st.coarse_seeds} seed(s), {st.coarse_seconds:g} s), stage 2 {st.n2} points ({st.seeds} seeds, "
                f"{st.seconds:g} s) = the best {st.refine} of stage 1 plus points in a box {shrink:g} as wide around "
                f"each; misfit = rms(f_l(t) - paper fit) + max(0, {DARK_TARGET} - f_d(T)); seeds from {seed}; "
                f"{core_seconds:.0f} core-seconds of batches"),
        "numerics_dt": fixed.get("numerics.dt"),
        "numerics": best_plan.params[0].numerics_record(),
        "search": {"box": {k: list(v) for k, v in box.items()}, "choices": {k: list(v) for k, v in choices.items()},
                   "fixed": fixed, "points": points, "stage1_points": st.n1, "stage2_points": st.n2,
                   "seconds": st.seconds, "coarse_seconds": st.coarse_seconds, "seeds": st.seeds,
                   "coarse_seeds": st.coarse_seeds, "refine": st.refine, "shrink": shrink, "seed": seed,
                   "sample_every": sample_every, "replica_seconds": st.replica_seconds, "core_seconds": core_seconds,
                   "wall_seconds_this_call": wall,
                   "folder": str(out)},
        "stage1_top": scored1[:5], "stage2": scored2,
        "target": target, "regime": best.get("regime", ""), "kappa": best.get("kappa"),
        "regimes": {k: sum(1 for r in table if r.get("regime") == k) for k in ("thermal", "ceiling", "undetermined")},
        "table_points": len(table),
        "paper": {"b": PAPER["c2"]["b"], "c": PAPER["c2"]["c"], "dark_target": DARK_TARGET,
                  "light_tolerance": LIGHT_TOLERANCE},
    }

__all__ = ["DEFAULT_BOX", "DEFAULT_CHOICES", "KAPPA_TARGET", "TARGETS", "anatomy_misfit", "calibrate", "check_search",
           "extend_table", "misfit"]
