"""The reproduction report: our numbers beside the paper's, for the paper's and calibrated parameters.

:func:`write_report` takes run folders that already exist (analysing any that lack
``analysis.json``) and writes ``report.md``: the protocol actually run (read from the manifests),
a table with, per quantity, the paper's value, ours with its uncertainty and "agree" / "differ"
for each parameter set, a plain list of where we differ, and the figures.
:func:`reproduce` runs the study first, through a runner with the keyword interface of
``taichi_seg.recording.run_scenario``, then calls :func:`write_report`.

Agreement rules (stated in the report too; the paper gives no uncertainties, so a relative
tolerance stands in for them):

- fitted b, c: |ours - paper| <= max(2 sigma, 25 % of the paper value), sigma the replica spread
  (the fit's standard error when there is one replica or a shared fit); "n/a" when fewer than
  5 % of the spheres escaped (no decay to fit) or the standard error is undetermined; "differ"
  with "the paper's model does not describe this curve" when the fit (held to b, c >= 0,
  b - c N0 >= 0) is poor (analysis/escape.py's verdict);
- C1 at 16 min: the colour-shuffle p-value >= 0.05 / R in every replica (binomial-consistent);
  at 1 min: p < 0.01 in every replica (not binomial);
- C2 light left at the end: N_l/N_l0 <= (paper curve at that time) + 0.3; dark left >= 0.8;
  separation N_d/N_d0 - N_l/N_l0 >= 0.5 (the MODEL.md section 10 band);
- light only, curvature: c N0 / b increases with N0;
- ablation (i), no sliding: both species <= 0.05 left at the end;
- ablation (ii), mu_r = 0: largest separation over time < 0.5 ("no high degree of segregation").
"""

from __future__ import annotations

import json
import math
import signal
import threading
import time
from dataclasses import dataclass, field, replace
from datetime import datetime, timezone
from pathlib import Path
from typing import Callable, Mapping

import numpy as np

from ..errors import TaichiSegError
from ..runfolder import ANALYSIS, MANIFEST
from .escape import CHI2_MAX, NOT_DESCRIBED, PAPER, escape_curve
from .run import SHUFFLE_PERMUTATIONS, analyze_run

#: Keys of the runs in a reproduction, in report order.
RUN_KEYS = ("c1", "c2", "c2-light", "c2-no-sliding", "c2-no-rolling-friction")

REL_TOL = 0.25          # relative tolerance on fitted b, c
LIGHT_BAND = 0.3        # allowed excess of N_l/N_l0 over the paper's curve at the end
DARK_MIN = 0.8          # N_d/N_d0 at the end, "very few d cross"
SEPARATION_MIN = 0.5    # strong segregation
ALL_GONE = 0.05         # "all the particles escape"
P_MIXED = 0.05          # shuffle p at 16 min (divided by the number of replicas)
P_SEGREGATED = 0.01     # shuffle p at 1 min


@dataclass(frozen=True)
class RunSpec:
    """One run of the study: runner keywords for a given size."""

    key: str
    scenario: str
    variant: str | None = None
    kwargs: dict = field(default_factory=dict)


def _c1_quick_box(scale_area: float) -> dict:
    """Box overrides that keep C1's 80 % area fraction for scale_area x the spheres."""
    s = math.sqrt(scale_area)
    return {"box.length": round(0.2873 * s, 5), "box.width": round(0.1123 * s, 5)}


#: What each size runs (keywords of the runner). ``full`` is the paper's protocol (the scenario
#: files' defaults); ``quick`` is meant to finish in ~15 min on 2 CPU cores; ``tiny`` is a smoke test.
PLANS: dict[str, tuple[RunSpec, ...]] = {
    "full": (
        # two seeds (the paper shows one run); a snapshot a minute to watch the structure
        RunSpec("c1", "c1", kwargs=dict(replicas=2, snapshot_times=[30.0] + [60.0 * i for i in range(1, 17)])),
        RunSpec("c2", "c2"),
        RunSpec("c2-light", "c2-light"),
        RunSpec("c2-no-sliding", "c2", "no-sliding"),
        RunSpec("c2-no-rolling-friction", "c2", "no-rolling-friction"),
    ),
    "quick": (
        RunSpec("c1", "c1", kwargs=dict(seconds=80.0, n_smooth=200, n_rough=200,
                                        overrides=_c1_quick_box(0.2),
                                        snapshot_times=[5.0, 30.0, 80.0])),
        RunSpec("c2", "c2", kwargs=dict(seconds=200.0, replicas=4)),
        RunSpec("c2-light", "c2-light", kwargs=dict(seconds=200.0, replicas=1, groups=[25, 50, 100])),
        RunSpec("c2-no-sliding", "c2", "no-sliding", kwargs=dict(seconds=100.0, replicas=2)),
        RunSpec("c2-no-rolling-friction", "c2", "no-rolling-friction",
                kwargs=dict(seconds=100.0, replicas=2)),
    ),
    "tiny": (
        RunSpec("c1", "c1", kwargs=dict(seconds=0.5, n_smooth=20, n_rough=20,
                                        overrides=_c1_quick_box(0.05), equilibration=0.05,
                                        snapshot_times=[0.1, 0.3, 0.5])),
        RunSpec("c2", "c2", kwargs=dict(seconds=0.5, replicas=1, n_smooth=5, n_rough=5,
                                        equilibration=0.05, sample_every=0.05)),
        RunSpec("c2-light", "c2-light", kwargs=dict(seconds=0.5, replicas=1, groups=[3, 6],
                                                    equilibration=0.05, sample_every=0.05)),
        RunSpec("c2-no-sliding", "c2", "no-sliding",
                kwargs=dict(seconds=0.5, replicas=1, n_smooth=5, n_rough=5, equilibration=0.05,
                            sample_every=0.05)),
        RunSpec("c2-no-rolling-friction", "c2", "no-rolling-friction",
                kwargs=dict(seconds=0.5, replicas=1, n_smooth=5, n_rough=5, equilibration=0.05,
                            sample_every=0.05)),
    ),
}


# ---- reading analyses -------------------------------------------------------------------------
def _analysis(run_dir) -> dict:
    path = Path(run_dir) / ANALYSIS
    if path.exists():
        return json.loads(path.read_text())
    return analyze_run(run_dir)


def _num(x, fmt=".4g") -> str:
    return "n/a" if x is None or (isinstance(x, float) and not math.isfinite(x)) else format(x, fmt)


def _pm(mean, std, fmt=".3g") -> str:
    if mean is None:
        return "n/a"
    return f"{format(mean, fmt)} ± {_num(std, fmt)}" if std is not None else format(mean, fmt)


def _get(d, *keys):
    for k in keys:
        if d is None:
            return None
        d = d.get(k) if isinstance(d, dict) else (d[k] if isinstance(d, list) and len(d) > k else None)
    return d


@dataclass(frozen=True)
class Row:
    quantity: str
    paper: str
    values: tuple   # one (text, verdict) per parameter set; verdict "agree" | "differ" | "n/a"


def _verdict(ok) -> str:
    return "n/a" if ok is None else ("agree" if ok else "differ")


#: Below this fraction escaped by the end (1 - N/N0), a fitted b, c is not determined.
MIN_ESCAPED = 0.05


def _compare_fit(value, err, spread, paper, left=None, fit=None) -> tuple[str, str]:
    if value is None:
        return "no fit", "n/a"
    if left is not None and left > 1 - MIN_ESCAPED:
        return f"not determined: N/N0 = {left:.2f} left at the end", "n/a"
    if isinstance(fit, dict) and fit.get("describes") is False:
        verdict = fit.get("verdict") or NOT_DESCRIBED
        # too few escapes: nothing to judge; a poor fit: our curve's shape is not the paper's
        return (f"{value:.4g}, but {verdict}",
                "n/a" if "too few escapes" in verdict else "differ")
    sigma = spread if spread not in (None, 0.0) else err
    if sigma is None or not math.isfinite(sigma):
        return f"{value:.4g} (standard error not determined)", "n/a"
    tol = max(2 * sigma if sigma is not None else 0.0, REL_TOL * abs(paper))
    text = f"{value:.4g} ± {_num(sigma, '.2g')}"
    return text, _verdict(abs(value - paper) <= tol)


def _escape_group(an: dict, index: int = 0) -> dict | None:
    return _get(an, "escape", "groups", index)


def _fraction(group, species) -> tuple[float | None, float | None]:
    f = _get(group, "species", species, "fraction_left_end")
    return (None, None) if f is None else (f.get("mean"), f.get("std"))


def _rows_for(an: Mapping[str, dict]) -> dict[str, tuple[str, str]]:
    """Quantity id -> (our value text, verdict) for one parameter set's analyses."""
    out: dict[str, tuple[str, str]] = {}
    c1 = an.get("c1")
    panels = _get(c1, "mixing", "panels") or []
    if panels:
        scaled = _get(c1, "mixing", "panel_times_scaled")
        for qid, panel, want_mixed in (("c1_late", panels[-1], True), ("c1_early", panels[0], False)):
            ps = [_get(r, "shuffle", "p_value") for r in panel["replicas"] if "shuffle" in r]
            mix = panel.get("mixing_index_mean")
            if not ps:
                out[qid] = ("no statistics", "n/a")
                continue
            when = f"t = {panel['time']:.4g} s" + (" (run shortened)" if scaled else "")
            if want_mixed:
                ok = min(ps) >= P_MIXED / len(ps)
                text = f"p = {min(ps):.3g} (min of {len(ps)}), mixing index {_num(mix, '.2f')}, {when}"
            else:
                ok = max(ps) < P_SEGREGATED
                text = f"p = {max(ps):.3g} (max of {len(ps)}), mixing index {_num(mix, '.2f')}, {when}"
            out[qid] = (text, _verdict(ok))
    c2 = _escape_group(an.get("c2"))
    if c2 is not None:
        light = _get(c2, "species", "light")
        fit = _get(light, "fit")
        left = _fraction(c2, "light")[0]
        for p in ("b", "c"):
            spread = _get(light, f"replica_{p}", "std")
            out[f"c2_{p}"] = _compare_fit(_get(fit, p), _get(fit, f"{p}_err"), spread, PAPER["c2"][p], left,
                                          fit)
        dec = _get(fit, "decays")
        if left is not None and left > 1 - MIN_ESCAPED:
            out["c2_decays"] = ("not determined (no escape to fit)", "n/a")
        elif isinstance(fit, dict) and fit.get("describes") is False:
            out["c2_decays"] = (fit.get("verdict") or NOT_DESCRIBED, "n/a")
        else:
            out["c2_decays"] = (("yes" if dec else "no") if dec is not None else "no fit",
                                _verdict(None if dec is None else bool(dec)))
        fits = [(name, _get(light, key)) for name, key in (("model", "fit"), ("exponential", "exponential"))]
        fits = [(name, f) for name, f in fits if isinstance(f, dict)]
        if fits:
            out["c2_fit_quality"] = ("; ".join(f"{name}: rms {_num(f.get('rms', f.get('residual')), '.2g')} spheres, "
                                               f"{f.get('verdict') or 'no verdict'}" for name, f in fits), "n/a")
        t_end = _get(an.get("c2"), "escape", "time_end")
        n0 = _get(light, "n0") or 50.0
        paper_frac = float(escape_curve([t_end], PAPER["c2"]["b"], PAPER["c2"]["c"], n0)[0] / n0)
        m, s = _fraction(c2, "light")
        out["c2_light_left"] = (f"{_pm(m, s)} at {t_end:.4g} s (paper curve there: {paper_frac:.2f})",
                                _verdict(None if m is None else m <= paper_frac + LIGHT_BAND))
        m, s = _fraction(c2, "dark")
        out["c2_dark_left"] = (f"{_pm(m, s)} at {t_end:.4g} s", _verdict(None if m is None else m >= DARK_MIN))
        sep = _get(c2, "separation")
        if sep:
            out["c2_separation"] = (f"{sep['end']:.2f} at the end (max {sep['max']:.2f} at "
                                    f"{sep['time_of_max']:.4g} s)", _verdict(sep["end"] >= SEPARATION_MIN))
    light_run = _get(an.get("c2-light"), "escape")
    shared = _get(light_run, "light_only_shared_fit")
    lefts = [_fraction(g, "light")[0] for g in (_get(light_run, "groups") or [])]
    lefts = [x for x in lefts if x is not None]
    light_left = min(lefts) if lefts else None   # the group that escaped most
    if shared and "b" in shared:
        for p in ("b", "c"):
            out[f"light_{p}"] = _compare_fit(shared[p], shared[f"{p}_err"], None, PAPER["c2-light"][p],
                                             light_left, shared)
    curv = _get(light_run, "light_only_curvature")
    if curv and light_left is not None and light_left > 1 - MIN_ESCAPED:
        out["light_curvature"] = (f"not determined: N/N0 >= {light_left:.2f} left at the end", "n/a")
    elif curv:
        pairs = ", ".join(f"{n0:g}: {_num(v, '.2f')}" for n0, v in zip(curv["n0"], curv["c_n0_over_b"]))
        out["light_curvature"] = (f"c N0/b (b fixed at the shared fit) = {pairs}", _verdict(curv["increasing"]))
    g = _escape_group(an.get("c2-no-sliding"))
    if g is not None:
        (ml, sl), (md, sd) = _fraction(g, "light"), _fraction(g, "dark")
        t_end = _get(an.get("c2-no-sliding"), "escape", "time_end")
        ok = None if ml is None or md is None else (ml <= ALL_GONE and md <= ALL_GONE)
        out["abl_sliding"] = (f"left at {t_end:.4g} s: light {_pm(ml, sl)}, dark {_pm(md, sd)}", _verdict(ok))
    g = _escape_group(an.get("c2-no-rolling-friction"))
    if g is not None:
        sep = _get(g, "separation")
        base = _get(c2, "separation", "max") if c2 is not None else None
        if sep:
            out["abl_rolling"] = (f"max separation {sep['max']:.2f} (baseline C2: {_num(base, '.2f')})",
                                  _verdict(sep["max"] < SEPARATION_MIN))
    return out


QUANTITIES = (
    ("c1_early", "C1 at 1 min: P(n) unlike the binomial (shuffle test)", "rejected: nearly segregated"),
    ("c1_late", "C1 at 16 min: P(n) follows the binomial (shuffle test)", "yes: completely mixed"),
    ("c2_b", "C2 fitted b [1/s] (fit to the mean; ± replica spread)", f"{PAPER['c2']['b']}"),
    ("c2_c", "C2 fitted c [1/s]", f"{PAPER['c2']['c']}"),
    ("c2_decays", "C2 fit decays (b - c N0 > 0)", "yes"),
    ("c2_fit_quality", "C2 light: does the model (and an exponential) describe our curve?",
     "the model, with initial curvature"),
    ("c2_light_left", "C2 light left, N_l/N_l0 at the end", "≈ 0 (all l cross)"),
    ("c2_dark_left", "C2 dark left, N_d/N_d0 at the end", f"most (≥ {DARK_MIN}; very few d cross)"),
    ("c2_separation", "C2 separation N_d/N_d0 - N_l/N_l0", f"strong (≥ {SEPARATION_MIN})"),
    ("light_b", "Light only: shared b [1/s]", f"{PAPER['c2-light']['b']}"),
    ("light_c", "Light only: shared c [1/s]", f"{PAPER['c2-light']['c']}"),
    ("light_curvature", "Light only: curvature grows with N0", "yes"),
    ("abl_sliding", "Ablation (i) no sliding friction", "all spheres escape"),
    ("abl_rolling", "Ablation (ii) mu_r = 0", "no high degree of segregation"),
)


def _protocol_lines(label: str, runs: Mapping[str, Path], analyses: Mapping[str, dict]) -> list[str]:
    lines = [f"| {label} run | scenario / variant | replicas | spheres (slots) | simulated s | status | "
             f"wall s | folder |", "|---|---|---|---|---|---|---|---|"]
    for key in RUN_KEYS:
        if key not in runs:
            continue
        path = Path(runs[key])
        try:
            man = json.loads((path / MANIFEST).read_text())
        except (OSError, json.JSONDecodeError):
            lines.append(f"| {key} | - | - | - | - | unreadable manifest | - | {path} |")
            continue
        groups = man.get("groups") or []
        sizes = sorted({g.get("n0") for g in groups if isinstance(g, dict) and g.get("n0") is not None})
        sph = f"{man.get('n_slots')}" + (f" (N0 = {', '.join(map(str, sizes))})" if sizes else "")
        failed = man.get("status") == "failed" and man.get("reason")
        status = man.get("status", "?") + (f": {man['reason']}" if failed else "")
        lines.append(f"| {key} | {man.get('scenario')} / {man.get('variant') or '-'} | {man.get('replicas')} | "
                     f"{sph} | {_num(man.get('seconds'), 'g')} | {status} | {_num(man.get('wall_seconds'), '.0f')} | "
                     f"`{path}` |")
    return lines


#: The run each quantity of the table comes from.
ROW_RUN = {"c1_early": "c1", "c1_late": "c1", "c2_b": "c2", "c2_c": "c2", "c2_decays": "c2", "c2_light_left": "c2",
           "c2_dark_left": "c2", "c2_separation": "c2", "light_b": "c2-light", "light_c": "c2-light",
           "light_curvature": "c2-light", "abl_sliding": "c2-no-sliding", "abl_rolling": "c2-no-rolling-friction"}


def _anatomy_lines(sets, analyses) -> list[str]:
    """The escape anatomy of every hill run (MODEL.md section 13): excursion rate, crossing
    probability, tail length and kappa = ln P_d / ln P_l with its regime."""
    rows = []
    for (lab, _), an in zip(sets, analyses):
        for key, result in an.items():
            for g in (result.get("escape") or {}).get("groups", []):
                a = g.get("anatomy")
                if not a:
                    continue
                li, da = a["light"], a["dark"]

                def f(x, fmt=".3g"):
                    return "n/a" if x is None else format(x, fmt)

                rows.append(f"| {lab} | {key} | {f(li['rate'])} / {f(da['rate'])} | {f(li['probability'])} / "
                            f"{f(da['probability'])} | {f(li['tail_length_d'])} / {f(da['tail_length_d'])} | "
                            f"{f(a['kappa'])} [{f(a['kappa_low'])}-{f(a['kappa_high'])}] | {f(a['climb_ratio'])} | "
                            f"{a['regime']} |")
    if not rows:
        return []
    return ["## Escape anatomy (MODEL.md section 13)", "",
            "Per excursion out of the wall layer: rate f [1/s], crossing probability P, tail length lambda [d] "
            "(light / dark), kappa = ln P_d / ln P_l [16-84 %] against the climb ratio a_d/a_l (thermal escape "
            "gives kappa near it; the paper's outcome needs about 2). See docs/results/c2-mechanism/.", "",
            "| parameters | run | f l / d | P l / d | lambda l / d | kappa | climb ratio | regime |",
            "|---|---|---|---|---|---|---|---|", *rows, ""]


def write_report(out_dir, runs: Mapping[str, str | Path], calibrated_runs: Mapping[str, str | Path] | None = None,
                 calibration: Mapping | None = None, notes=(), failures: Mapping[str, str] | None = None,
                 missing: Mapping[str, str] | None = None) -> Path:
    """Write ``out_dir/report.md`` from existing run folders; returns its path.

    Args:
        runs: key (:data:`RUN_KEYS`) -> run folder made with the paper's parameters.
        calibrated_runs: the same with the calibrated parameter set, or None (column "not run").
        calibration: ``{"name", "how", "overrides"}`` describing the calibrated set.
        notes: lines printed under the title (e.g. what ``--quick`` shortened).
        failures: key -> reason for runs that could not be made (listed, not silently dropped).
        missing: ``"paper/<key>"`` or ``"calibrated/<key>"`` -> why that run is not there yet (an
            interrupted reproduction): the report is marked partial, names the runs and the rows
            they feed, and those cells say "missing".
    """
    missing = dict(missing or {})
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    sets = [("paper parameters", dict(runs))]
    if calibrated_runs or any(k.startswith("calibrated/") for k in missing):
        name = (calibration or {}).get("name", "calibrated")
        kind = (calibration or {}).get("kind", "calibrated")
        sets.append((f"{kind}: {name}", dict(calibrated_runs or {})))
    analyses, errors = [], []
    for label, rs in sets:
        an = {}
        for key, path in rs.items():
            try:
                an[key] = _analysis(path)
            except (TaichiSegError, OSError, ValueError) as exc:
                errors.append(f"{label} / {key}: analysis failed: {exc}")
        analyses.append(an)
    values = [_rows_for(an) for an in analyses]

    lines = ["# Reproduction of Kondic et al., \"Segregation by friction\" (EPL 2003)", "",
             f"Generated {datetime.now(timezone.utc).strftime('%Y-%m-%d %H:%M UTC')} by `taichi-seg reproduce`."
             " Times in seconds (the paper's time unit is not stated; seconds is the most plausible"
             " reading, MODEL.md section 10).", ""]
    if missing:
        lines += ["## Partial report: the reproduction was interrupted", "",
                  f"{len(missing)} run(s) did not finish; the rows they feed say \"missing\". Run the same "
                  "command again with the same `--out`: finished runs are reused, interrupted ones resume from "
                  "their checkpoints.", ""]
        for jid, why in missing.items():
            key = jid.split("/", 1)[-1]
            rows = [text for qid, text, _ in QUANTITIES if ROW_RUN.get(qid) == key]
            lines.append(f"- `{jid}` ({why}); missing rows: " + ("; ".join(rows) or "none"))
        lines.append("")
    lines += [f"- {n}" for n in notes]
    if notes:
        lines.append("")
    header = "| quantity | paper | " + " | ".join(f"ours ({lab}) | verdict" for lab, _ in sets)
    if len(sets) == 1:
        header += " | ours (calibrated) | verdict"
    lines += ["## Results", "", header + " |", "|" + "---|" * header.count("|")]
    differ = []
    for qid, text, paper in QUANTITIES:
        cells = []
        for i, ((lab, _), vals) in enumerate(zip(sets, values)):
            jid = f"{'paper' if i == 0 else 'calibrated'}/{ROW_RUN.get(qid)}"
            v, verdict = vals.get(qid, (f"missing (run {jid} unfinished)" if jid in missing else "not measured",
                                        "n/a"))
            cells += [v, f"**{verdict}**" if verdict == "differ" else verdict]
            if verdict == "differ":
                differ.append(f"{text} ({lab}): paper {paper}, ours {v}.")
        if len(sets) == 1:
            cells += ["not run", "n/a"]
        lines.append(f"| {text} | {paper} | " + " | ".join(cells) + " |")
    lines += ["", "Verdicts: fitted b, c agree when within max(2 sigma, 25 %) of the paper (the paper "
              "states no uncertainty); sigma is the replica spread, or the fit's standard error; not judged when "
              "fewer than 5 % escaped. Fits are held to the model's domain (b >= 0, c >= 0, b - c N0 >= 0); "
              f"where the constrained fit is poor (reduced chi2 against the counting noise above "
              f"{CHI2_MAX:g}) the row says \"{NOT_DESCRIBED}\" and differs; with too few escapes it is not "
              "judged. C1 uses "
              f"the colour-shuffle test ({SHUFFLE_PERMUTATIONS} permutations): binomial-consistent when p ≥ 0.05/R in "
              "every replica, not binomial when p < 0.01. C2 bands: light left ≤ paper curve + 0.3, dark "
              "left ≥ 0.8, separation ≥ 0.5 (MODEL.md section 10). Ablation (i): both species ≤ 0.05 left; "
              "(ii): largest separation < 0.5. 'n/a': not measured or not applicable.", ""]
    lines += ["## Where we differ from the paper", ""]
    lines += [f"- {d}" for d in differ] or ["- Nowhere, by the rules above."]
    for e in errors:
        lines.append(f"- {e}")
    for key, reason in (failures or {}).items():
        lines.append(f"- run {key} could not be made: {reason}")
    lines.append("")
    if calibrated_runs or len(sets) > 1:
        cal = calibration or {}
        lines += [f"## Second column: {cal.get('kind', 'calibrated')} set", "",
                  f"Name: {cal.get('name', 'calibrated')}.",
                  f"How it was found: {cal.get('how', 'not stated')}.", "",
                  "Overrides (dotted keys, SI units): `" + json.dumps(cal.get("overrides", {}), sort_keys=True) + "`",
                  ""]
        if cal.get("scenarios"):
            lines += ["Scenarios run instead of the paper's: " + ", ".join(
                f"`{a}` -> `{b}`" for a, b in sorted(cal["scenarios"].items())) + "", ""]
    else:
        lines += ["## Calibrated parameter set", "", "None given (`--calibrated FILE`); only the paper's "
                  "stated parameters were run.", ""]
    lines += _anatomy_lines(sets, analyses)
    lines += ["## Protocol actually run", ""]
    for (lab, rs) in sets:
        lines += _protocol_lines(lab, rs, {}) + [""]
    lines += ["## Figures", ""]
    for i, (lab, rs) in enumerate(sets):
        fig = _ablation_figure(out_dir, f"ablations_{i}", rs)
        if fig is not None:
            lines.append(f"![{lab}: C2 baseline and ablations, N/N0]({fig.name})")
    for (lab, rs), an in zip(sets, analyses):
        for key in RUN_KEYS:
            if key not in an:
                continue
            for fig in an[key].get("figures", []):
                if fig.endswith(".png"):
                    rel = _relative(Path(rs[key]) / fig, out_dir)
                    lines.append(f"![{lab}: {key} ({fig})]({rel})")
        lines.append("")
    path = out_dir / "report.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def _ablation_figure(out_dir: Path, stem: str, runs: Mapping[str, Path]) -> Path | None:
    """Baseline C2 and both ablations on the same axes (N/N0 against t); None without them."""
    from .plots import new_figure, plot_ablations, save_figure
    from .run import analyze_escape, read_run

    curves = {}
    for key in ("c2", "c2-no-sliding", "c2-no-rolling-friction"):
        if key not in runs:
            continue
        try:
            run = read_run(runs[key])
        except TaichiSegError:
            continue
        if not run.has_hill:
            continue
        _, fits, _ = analyze_escape(run)
        if fits:
            curves[key] = next(iter(fits.values()))
    if len(curves) < 2:
        return None
    fig, ax = new_figure(6, 4)
    plot_ablations(curves, ax=ax)
    return save_figure(fig, out_dir / f"fig_{stem}")[0]


def _relative(target: Path, start: Path) -> str:
    import os

    try:
        return os.path.relpath(target.resolve(), start.resolve())
    except ValueError:  # different drives
        return str(target)


# ---- running the study ------------------------------------------------------------------------
def load_calibration(path) -> dict:
    """Read a second-column file: JSON ``{"name", "how", "overrides": {dotted key: value},
    "scenarios": {paper scenario: scenario to run instead}, "only": [run keys]}`` ("scenarios"
    optional, e.g. ``{"c2": "c2-dilute"}`` runs the C2 rows, variants included, on that scenario;
    "only" optional: the runs of the column, the others say "not measured").

    A JSON object without "overrides" is taken as the overrides themselves.
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as exc:
        raise TaichiSegError(f"{path}: cannot read calibration ({exc})") from None
    if not isinstance(data, dict):
        raise TaichiSegError(f"{path}: calibration must be a JSON object")
    if "overrides" not in data:
        data = {"name": path.stem, "how": "not stated in the file", "overrides": data}
    if not isinstance(data["overrides"], dict):
        raise TaichiSegError(f"{path}: 'overrides' must be an object of dotted keys")
    swaps = data.get("scenarios", {})
    if not isinstance(swaps, dict) or not all(isinstance(v, str) for v in swaps.values()):
        raise TaichiSegError(f"{path}: 'scenarios' must map scenario names to scenario names")
    only = data.get("only")
    known = {spec.key for plan in PLANS.values() for spec in plan}
    if only is not None and (not isinstance(only, list) or not set(only) <= known):
        raise TaichiSegError(f"{path}: 'only' must list runs among {', '.join(sorted(known))}")
    data.setdefault("name", path.stem)
    data.setdefault("how", "not stated in the file")
    return data


def _describe(spec: RunSpec) -> str:
    kw = ", ".join(f"{k}={v}" for k, v in spec.kwargs.items() if k != "overrides")
    ov = spec.kwargs.get("overrides")
    return f"{spec.key}: {spec.scenario}" + (f" / {spec.variant}" if spec.variant else "") + \
        (f" ({kw})" if kw else " (scenario defaults)") + (f", overrides {ov}" if ov else "")


# ---- how long a reproduction takes ----------------------------------------------------------------
#: Keywords of a RunSpec that :func:`taichi_seg.scenarios.resolve` takes (the rest go to the runner).
_RESOLVE_KEYS = ("seconds", "replicas", "seed", "n_smooth", "n_rough", "groups", "overrides",
                 "snapshot_times", "snapshot_every", "sample_every", "equilibration")
#: Wall seconds per run outside stepping that the estimate adds (analysis, figures, I/O).
ANALYSIS_SECONDS = 5.0


@dataclass(frozen=True)
class Work:
    """The engine work of one run: replicas x slots x steps (equilibration plus driven time)."""

    kind: str       #: base config of the run ("c1": dense flat plate, "c2": small hill replicas)
    replicas: int
    n_slots: int
    steps: int
    dt: float       #: time step [s]

    @property
    def sphere_steps(self) -> float:
        return float(self.replicas) * self.n_slots * self.steps


def _plan_of(spec: RunSpec, kwargs: Mapping):
    from ..scenarios import resolve

    return resolve(spec.scenario, variant=spec.variant, **{k: v for k, v in kwargs.items() if k in _RESOLVE_KEYS})


def planned_work(spec: RunSpec, kwargs: Mapping) -> Work:
    """Replicas, slots and steps of one run of the study (resolved as the runner would; no Taichi)."""
    plan = _plan_of(spec, kwargs)
    params = plan.params()
    steps = int(math.ceil((plan.equilibration + plan.seconds) / params.dt))
    return Work(Path(str(plan.config)).stem, plan.n_replicas, plan.n_slots, steps, float(params.dt))


@dataclass(frozen=True)
class Speed:
    """This machine's measured speed: sphere-steps per wall second for each kind of run."""

    rates: Mapping[str, float]   #: kind -> sphere-steps per wall second
    setup: float = 0.0           #: wall seconds per run besides stepping (kernel compilation, analysis)
    calibration_seconds: float = 0.0  #: how long the measurement took

    def seconds(self, work: Work) -> float:
        """Estimated wall seconds of ``work``."""
        rate = self.rates.get(work.kind) or min(self.rates.values())
        return self.setup + work.sphere_steps / rate

    def describe(self) -> str:
        rates = ", ".join(f"{k} {v:.3g}" for k, v in sorted(self.rates.items()))
        return f"{rates} sphere-steps/s, {self.setup:.0f} s set-up per run"


def measure_speed(items, arch: str = "cpu", seconds: float = 3.0, threads=None) -> Speed:
    """Time this machine on the largest system of each kind in ``items`` ((RunSpec, kwargs) pairs).

    Builds the run's start state (lattice, random velocities) with its driven parameters, steps a
    few times to compile, then steps for about ``seconds`` / (number of kinds) wall seconds.
    The driven pack is a little costlier than the start lattice; the ETA printed while the study
    goes corrects the estimate with the runs' real times.
    """
    from ..scenarios.builders import initial_state
    from ..scenarios.protocol import new_simulation

    t_start = time.perf_counter()
    largest: dict[str, tuple] = {}
    for spec, kwargs in items:
        work = planned_work(spec, kwargs)
        if work.kind not in largest or work.sphere_steps > largest[work.kind][0].sphere_steps:
            largest[work.kind] = (work, spec, kwargs)
    rates, setups = {}, []
    per_kind = max(0.2, seconds / max(1, len(largest)))
    for kind, (work, spec, kwargs) in largest.items():
        plan = _plan_of(spec, kwargs)
        params = plan.params()
        t0 = time.perf_counter()
        start = initial_state(plan, params)
        R, N = start.species.shape
        sim = new_simulation(params, start.species, arch=arch, seed=plan.seeds[0], threads=threads)
        sim.set_state(position=start.position, velocity=start.velocity, angular_velocity=np.zeros((R, N, 3)),
                      rolling=np.zeros((R, N), dtype=bool))
        sim.step(10)  # compiles the kernels
        setups.append(time.perf_counter() - t0)
        n = 100
        while True:
            t0 = time.perf_counter()
            sim.step(n)
            elapsed = time.perf_counter() - t0
            if elapsed >= 0.5 * per_kind or n >= 10_000_000:
                break
            n = int(n * min(100.0, max(2.0, per_kind / max(elapsed, 1e-4))))
        rates[kind] = R * N * n / elapsed
        del sim
    setup = 2 * max(setups, default=0.0) + ANALYSIS_SECONDS   # two Simulations per run (equilibration, drive)
    return Speed(rates, setup, time.perf_counter() - t_start)


def schedule_seconds(durations, workers: int = 1) -> float:
    """Wall time of ``durations`` run longest first on ``workers`` parallel slots."""
    loads = [0.0] * max(1, int(workers))
    for d in sorted(durations, reverse=True):
        i = loads.index(min(loads))
        loads[i] += d
    return max(loads)


def _minutes(seconds: float) -> str:
    if seconds < 90:
        return f"{seconds:.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.1f} min"
    return f"{seconds / 3600:.1f} h"


def _clock_at(seconds_from_now: float) -> str:
    return datetime.fromtimestamp(time.time() + seconds_from_now, timezone.utc).strftime("%H:%M UTC")


class _Tracker:
    """Overall progress: one line per finished run with the elapsed time and an ETA."""

    def __init__(self, estimates: Mapping[str, float | None], workers: int, log):
        self.estimates = dict(estimates)
        self.workers = workers
        self.log = log
        self.start = time.perf_counter()
        self.finished: dict[str, tuple[float, str]] = {}

    def done(self, job: str, wall: float, how: str) -> None:
        self.finished[job] = (wall, how)
        n, total = len(self.finished), len(self.estimates)
        elapsed = time.perf_counter() - self.start
        line = f"reproduce: [{n}/{total}] {job} {how}" + (f" in {_minutes(wall)}" if how != "reused" else "") + \
            f"; elapsed {_minutes(elapsed)}"
        remaining = [self.estimates[j] for j in self.estimates if j not in self.finished]
        if n < total and all(e is not None for e in remaining):
            ran = [(w, self.estimates[j]) for j, (w, h) in self.finished.items()
                   if h in ("done", "resumed") and self.estimates[j]]
            est_sum = sum(e for _, e in ran)
            ratio = sum(w for w, _ in ran) / est_sum if est_sum > 0 else 1.0
            eta = ratio * schedule_seconds(remaining, self.workers)
            line += f", ETA {_minutes(eta)} (~{_clock_at(eta)})" + \
                (f"; runs take {ratio:.2f}x the estimate so far" if ran else "")
        self.log(line)


# ---- reusing and resuming the runs of an earlier attempt ------------------------------------------
#: The settings of a reproduction, kept in its folder so that a rerun reuses only matching runs.
SETTINGS_FILE = "reproduce.json"


def _check_settings(out_dir: Path, settings: dict) -> None:
    path = out_dir / SETTINGS_FILE
    settings = json.loads(json.dumps(settings))
    if path.exists():
        try:
            old = json.loads(path.read_text())
        except (OSError, ValueError):
            old = None
        if old != settings:
            diff = sorted(k for k in set(settings) | set(old or {}) if (old or {}).get(k) != settings.get(k))
            raise TaichiSegError(f"{out_dir} holds a reproduction made with other settings "
                                 f"({', '.join(diff) or 'unreadable ' + SETTINGS_FILE}); rerun with the same "
                                 f"options, or choose another --out")
        return
    path.write_text(json.dumps(settings, indent=1) + "\n")


def job_state(folder: Path) -> tuple[str, str | None, float]:
    """What an earlier attempt left in ``folder``: (state, reason, fraction already simulated).

    state: "new" (no run there), "reuse" (completed), "resume" (interrupted, killed or still marked
    running: it goes on from its latest checkpoint), "failed" (failed for another reason; left as
    it is, its reason reported).
    """
    mpath = Path(folder) / MANIFEST
    if not mpath.is_file():
        return "new", None, 0.0
    try:
        m = json.loads(mpath.read_text())
    except (OSError, ValueError) as exc:
        return "failed", f"unreadable manifest ({exc}); delete {folder} to run it again", 0.0
    status, reason = m.get("status"), m.get("reason") or ""
    if status == "completed":
        return "reuse", None, 1.0
    try:
        frac = min(1.0, max(0.0, float(m.get("progress_time") or 0.0) / float(m.get("seconds"))))
    except (TypeError, ValueError, ZeroDivisionError):
        frac = 0.0
    if status == "running" or reason.startswith("interrupted"):
        return "resume", None, frac if m.get("checkpoint") else 0.0
    return "failed", f"failed in an earlier attempt: {reason or status}; delete {folder} to run it again", frac


def _install_stop_signals():
    """SIGTERM and SIGHUP raise KeyboardInterrupt, so a stopped reproduction still writes its report."""
    if threading.current_thread() is not threading.main_thread():
        return {}

    def handler(signum, frame):
        raise KeyboardInterrupt()

    old = {}
    for name in ("SIGTERM", "SIGHUP"):
        sig = getattr(signal, name, None)
        if sig is not None:
            old[sig] = signal.signal(sig, handler)
    return old


def reproduce(out_dir, size: str = "quick", arch: str = "cpu", runner: Callable | None = None,
              calibration: Mapping | None = None, progress: bool = False, log=print,
              formats=("png", "pdf"), workers: int = 1, profile: str | None = None,
              resumer: Callable | None = None, speed: Speed | None = None) -> Path:
    """Run c1, c2, c2-light and both ablations, analyse them and write ``report.md``.

    Before starting it prints an estimate of the wall time (``speed``, or a few seconds' measurement
    of this machine with the default runner) and, after each run, one line with the overall
    progress and an ETA. Rerun with the same ``out_dir``, it reuses the runs that completed and
    resumes the interrupted ones from their checkpoints. Interrupted (Ctrl-C, SIGTERM, SIGHUP), it
    writes a partial report.md that names the missing runs and rows, then re-raises
    KeyboardInterrupt.

    Args:
        out_dir: folder for the runs (``paper/<key>``, ``calibrated/<key>``) and the report.
        size: "full" (the paper's protocol), "quick" or "tiny" (:data:`PLANS`).
        runner: callable with the keywords of ``taichi_seg.recording.run_scenario``
            (``scenario, variant=, out=, arch=, progress=, overrides=, seconds=, replicas=, ...``)
            returning the run folder; None imports that function.
        calibration: ``{"name", "how", "overrides"}`` for the second column, or None. Its
            ``hill.*`` overrides are not applied to C1 (a flat plate).
        formats: figure formats written by the analyses.
        workers: run that many scenario runs at once in separate processes (only with the
            default runner); 1 runs them one after another in this process.
        profile: numerics profile ("reference", "fast") for every run, or None (the configs').
        resumer: callable ``(folder, progress=)`` continuing an interrupted run; None imports
            ``taichi_seg.recording.resume_run``.
        speed: this machine's speed for the estimate; None measures it (default runner only;
            with another runner no estimate is made).
    Returns:
        Path of report.md.
    """
    if size not in PLANS:
        raise TaichiSegError(f"unknown size {size!r} (choose from {', '.join(PLANS)})")
    default_runner = runner is None
    if default_runner:
        load_runner()  # fail early, with a clear message, if the runner is missing
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    notes = [f"Size: `{size}`" + {"full": " (the paper's protocol: the scenario files' defaults).",
                                  "quick": " (shortened; numbers are indicative only, the paper's protocol is "
                                           "`--full`).",
                                  "tiny": " (smoke test: the numbers mean nothing)."}[size],
             f"Arch: `{arch}`."]
    if profile is not None:
        notes.append(f"Numerics profile: `{profile}` (each run's manifest records its resolved k and dt).")
    notes += [f"Run {_describe(s)}" for s in PLANS[size]]
    sets = [("paper", {})] + ([("calibrated", dict(calibration.get("overrides", {})))] if calibration else [])
    swaps = dict((calibration or {}).get("scenarios", {}))
    only = (calibration or {}).get("only")
    jobs = []
    for label, cal_overrides in sets:
        for spec in PLANS[size]:
            if label == "calibrated" and only is not None and spec.key not in only:
                continue
            if label == "calibrated" and spec.scenario in swaps:
                spec = replace(spec, scenario=swaps[spec.scenario])
            kwargs = dict(spec.kwargs)
            extra = {k: v for k, v in cal_overrides.items() if not (spec.key == "c1" and k.startswith("hill."))}
            if profile is not None:
                extra = {"numerics.profile": profile, **extra}
            if extra:
                kwargs["overrides"] = {**kwargs.get("overrides", {}), **extra}
            jobs.append((f"{label}/{spec.key}", label, spec, kwargs, out_dir / label / spec.key))
    _check_settings(out_dir, {"size": size, "arch": arch, "profile": profile,
                              "runs": {jid: kwargs for jid, _, _, kwargs, _ in jobs},
                              **({"scenarios": swaps} if swaps else {})})
    made: dict[str, dict[str, Path]] = {label: {} for label, _ in sets}
    failures: dict[str, str] = {}
    states = {jid: job_state(folder) for jid, _, _, _, folder in jobs}

    # the estimate, before anything runs
    estimates: dict[str, float | None] = {jid: None for jid, *_ in jobs}
    try:
        if speed is None and default_runner:
            log("reproduce: measuring this machine's speed (a few seconds, plus compiling)...")
            speed = measure_speed([(spec, kw) for jid, _, spec, kw, _ in jobs if states[jid][0] != "reuse"]
                                  or [(jobs[0][2], jobs[0][3])], arch=arch)
        if speed is not None:
            for jid, _, spec, kwargs, _ in jobs:
                state, _, frac = states[jid]
                estimates[jid] = 0.0 if state in ("reuse", "failed") else \
                    speed.setup + (1.0 - frac) * (speed.seconds(planned_work(spec, kwargs)) - speed.setup)
    except Exception as exc:  # noqa: BLE001 - a failed estimate must not stop the study
        log(f"reproduce: no time estimate ({type(exc).__name__}: {exc})")
        speed = None
    counts = {s: sum(1 for st, _, _ in states.values() if st == s) for s in ("new", "reuse", "resume", "failed")}
    summary = (f"reproduce: {len(jobs)} runs: {counts['new']} to run, {counts['resume']} to resume, "
               f"{counts['reuse']} finished earlier (reused), {counts['failed']} failed earlier (left as they are)")
    log(summary)
    n_workers = workers if (workers > 1 and default_runner) else 1
    if speed is not None:
        total = schedule_seconds([e for e in estimates.values() if e], n_workers)
        work = sum(planned_work(spec, kw).sphere_steps for jid, _, spec, kw, _ in jobs
                   if states[jid][0] in ("new", "resume"))
        log(f"reproduce: estimated wall time {_minutes(total)} (~{_clock_at(total)}) for {work:.3g} sphere-steps "
            f"on {n_workers} worker{'s' if n_workers > 1 else ''}, from this machine's speed now "
            f"({speed.describe()}; measured in {speed.calibration_seconds:.0f} s)")
        notes.append(f"Estimated wall time before starting: {_minutes(total)} ({speed.describe()}).")
    tracker = _Tracker(estimates, n_workers, log)

    def finish(jid, label, spec, folder, path, error, wall, how):
        if error == "interrupted":   # a worker stopped by the interrupt: missing, not failed
            tracker.done(jid, wall, "interrupted")
            return
        if error is not None:
            failures[jid] = error
            path = folder if (folder / MANIFEST).exists() else None
            how = "failed"
        if path is not None:
            try:
                if not (how == "reused" and (Path(path) / ANALYSIS).exists()):
                    analyze_run(path, formats=formats)
                made[label][spec.key] = Path(path)
            except TaichiSegError as exc:
                failures[jid] = f"analysis failed: {exc}"
        tracker.done(jid, wall, how)

    todo = []
    for job in jobs:
        jid, label, spec, kwargs, folder = job
        state, reason, _ = states[jid]
        if state == "reuse":
            finish(jid, label, spec, folder, folder, None, 0.0, "reused")
        elif state == "failed":
            finish(jid, label, spec, folder, None, reason, 0.0, "failed")
        else:
            todo.append(job)

    old_signals = _install_stop_signals()
    interrupted = False
    try:
        if n_workers > 1:
            _run_pool(todo, states, arch, n_workers, estimates, log, finish)
        else:
            runner = runner or load_runner()
            for jid, label, spec, kwargs, folder in todo:
                resume = states[jid][0] == "resume"
                log(f"reproduce: {'resuming' if resume else 'running'} {label} / {_describe(spec)}")
                t0 = time.perf_counter()
                try:
                    if resume:
                        path = (resumer or _load_resumer())(folder, progress=progress)
                    else:
                        path = runner(spec.scenario, variant=spec.variant, out=folder, arch=arch,
                                      progress=progress, **kwargs)
                    error = None
                except TaichiSegError as exc:
                    path, error = None, str(exc)
                finish(jid, label, spec, folder, path, error, time.perf_counter() - t0,
                       "resumed" if resume else "done")
    except KeyboardInterrupt:
        interrupted = True
    finally:
        for sig, handler in old_signals.items():
            signal.signal(sig, handler)
    missing = None
    if interrupted:
        missing = {jid: "interrupted: " + ("started, resumes from its checkpoint on a rerun"
                                           if (folder / MANIFEST).exists() else "not started")
                   for jid, label, spec, _, folder in jobs
                   if spec.key not in made[label] and jid not in failures}
    report = write_report(out_dir, made["paper"], made.get("calibrated"), calibration, notes=notes,
                          failures=failures, missing=missing)
    if interrupted:
        log(f"reproduce: interrupted; partial report {report} ({len(missing)} of {len(jobs)} runs missing). "
            f"Run the same command again (same --out) to reuse the finished runs and resume the others.")
        raise KeyboardInterrupt()
    return report


def _run_pool(todo, states, arch, workers, estimates, log, finish) -> None:
    """Run ``todo`` in worker processes, longest first; on an interrupt stop the workers."""
    # Taichi uses one core per process here (TAICHI_NOTES.md): spread the runs over processes.
    # Progress bars would interleave, so the workers run quietly.
    import concurrent.futures as cf
    import multiprocessing as mp

    pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"))
    try:
        futures = {}
        for job in sorted(todo, key=lambda j: -(estimates.get(j[0]) or _cost(j[3]))):
            jid, label, spec, kwargs, folder = job
            resume = states[jid][0] == "resume"
            log(f"reproduce: {'resuming' if resume else 'queued'} {label} / {_describe(spec)}")
            futures[pool.submit(_run_job, spec.scenario, spec.variant, str(folder), arch, kwargs, resume)] = job
        for fut in cf.as_completed(futures):
            jid, label, spec, kwargs, folder = futures[fut]
            path, error, wall = fut.result()
            finish(jid, label, spec, folder, Path(path) if path else None, error, wall,
                   "resumed" if states[jid][0] == "resume" else "done")
    except BaseException:
        # the workers got Ctrl-C too (same process group), but not a SIGTERM sent to this process:
        # give them a moment to mark their runs interrupted, then stop them (SIGTERM does the same)
        procs = list((getattr(pool, "_processes", None) or {}).values())
        pool.shutdown(wait=False, cancel_futures=True)
        deadline = time.perf_counter() + 10.0
        for p in procs:
            p.join(timeout=max(0.0, deadline - time.perf_counter()))
        for p in procs:
            if p.is_alive():
                p.terminate()
                p.join(timeout=10.0)
        raise
    pool.shutdown(wait=True)


def _cost(kwargs: Mapping) -> float:
    """Rough cost of a run for scheduling: simulated seconds x replicas."""
    return float(kwargs.get("seconds", 600.0)) * float(kwargs.get("replicas", 4))


def _run_job(scenario, variant, folder, arch, kwargs, resume=False):
    """One run in a worker process: (run folder or None, error message or None, wall seconds)."""
    t0 = time.perf_counter()
    try:
        if resume:
            return str(_load_resumer()(folder, progress=False)), None, time.perf_counter() - t0
        # one thread each: the workers already fill the cores
        kwargs = {"threads": 1, **kwargs} if arch == "cpu" else kwargs
        path = load_runner()(scenario, variant=variant, out=folder, arch=arch, progress=False, **kwargs)
        return str(path), None, time.perf_counter() - t0
    except TaichiSegError as exc:
        return None, str(exc), time.perf_counter() - t0
    except KeyboardInterrupt:   # the run marked its folder interrupted; a rerun resumes it
        return None, "interrupted", time.perf_counter() - t0


def _load_resumer() -> Callable:
    """``taichi_seg.recording.resume_run``, imported on first use."""
    try:
        from ..recording import resume_run
    except ImportError as exc:
        raise TaichiSegError(f"reproduce: run resumer not available (taichi_seg.recording.resume_run: {exc})") \
            from None
    return resume_run


def load_runner() -> Callable:
    """The scenario runner (``taichi_seg.recording.run_scenario``), imported on first use."""
    try:
        from ..recording import run_scenario
    except ImportError as exc:
        raise TaichiSegError(f"reproduce: scenario runner not available "
                             f"(taichi_seg.recording.run_scenario: {exc})") from None
    return run_scenario
