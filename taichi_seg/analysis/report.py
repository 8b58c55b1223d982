"""The reproduction report: our numbers beside the paper's, for the paper's and calibrated parameters.

:func:`write_report` takes run folders that already exist (analysing any that lack
``analysis.json``) and writes ``report.md``: the protocol actually run (read from the manifests),
a table with, per quantity, the paper's value, ours with its uncertainty and "agree" / "differ" /
"inconclusive" for each parameter set, a plain list of where we differ, and the figures.
:func:`taichi_seg.sweep.reproduce.reproduce` runs the study first (on the sweep's executor), then
calls :func:`write_report`; this module only reads run folders and writes the report.

Agreement rules (stated in the report too; the paper gives no uncertainties, so a relative
tolerance stands in for them):

- fitted b, c: |ours - paper| <= max(2 sigma, 25 % of the paper value), sigma the replica spread
  (the fit's standard error when there is one replica or a shared fit); "n/a" when fewer than
  5 % of the spheres escaped (no decay to fit) or the standard error is undetermined; "differ"
  with "the paper's model does not describe this curve" when the fit (held to b, c >= 0,
  b - c N0 >= 0) is poor (analysis/escape.py's verdict); "inconclusive" instead of "agree" when
  2 sigma >= |value| (the 2-sigma interval the test itself uses covers zero: the spread cannot tell
  our value from zero, so it would agree with almost any paper value; a value that misses the paper
  even so still differs);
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
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Mapping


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
    values: tuple   # one (text, verdict) per parameter set; verdict "agree" | "differ" | "inconclusive" | "n/a"


#: The verdict of a fitted value that lies within the tolerance of the paper's but whose 2-sigma
#: interval (the one the agreement test uses) covers zero, 2 sigma >= |value|: not "agree".
INCONCLUSIVE = "inconclusive"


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
    agrees = abs(value - paper) <= tol
    if agrees and 2 * sigma >= abs(value):
        return f"{text} (2 sigma >= value: covers zero)", INCONCLUSIVE
    return text, _verdict(agrees)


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
            "gives kappa near or below it; the paper's outcome needs about 1.6-2.0, MODEL.md section 13). "
            "See docs/results/c2-mechanism/.", "",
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
        lines += ["## Partial report: runs are missing", "",
                  f"{len(missing)} run(s) are not there (interrupted, or left out with `--only`); the rows they "
                  "feed say \"missing\". Run the command again with the same `--out`: finished runs are reused, "
                  "interrupted ones resume from their checkpoints.", ""]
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
    differ, undecided = [], []
    for qid, text, paper in QUANTITIES:
        cells = []
        for i, ((lab, _), vals) in enumerate(zip(sets, values)):
            jid = f"{'paper' if i == 0 else 'calibrated'}/{ROW_RUN.get(qid)}"
            v, verdict = vals.get(qid, (f"missing (run {jid} unfinished)" if jid in missing else "not measured",
                                        "n/a"))
            cells += [v, f"**{verdict}**" if verdict == "differ" else verdict]
            if verdict == "differ":
                differ.append(f"{text} ({lab}): paper {paper}, ours {v}.")
            elif verdict == INCONCLUSIVE:
                undecided.append(f"{INCONCLUSIVE}, not agreement: {text} ({lab}): paper {paper}, ours {v}.")
        if len(sets) == 1:
            cells += ["not run", "n/a"]
        lines.append(f"| {text} | {paper} | " + " | ".join(cells) + " |")
    lines += ["", "Verdicts: fitted b, c agree when within max(2 sigma, 25 %) of the paper (the paper "
              "states no uncertainty); sigma is the replica spread, or the fit's standard error; "
              f"\"{INCONCLUSIVE}\" instead of agree when 2 sigma >= |value| (value ± 2 sigma covers zero, so the "
              "spread cannot tell our value from zero; a value outside the tolerance still differs); "
              "not judged when fewer than 5 % escaped. Fits are held to the model's domain "
              "(b >= 0, c >= 0, b - c N0 >= 0); "
              f"where the constrained fit is poor (reduced chi2 against the counting noise above "
              f"{CHI2_MAX:g}) the row says \"{NOT_DESCRIBED}\" and differs; with too few escapes it is not "
              "judged. C1 uses "
              f"the colour-shuffle test ({SHUFFLE_PERMUTATIONS} permutations): binomial-consistent when p ≥ 0.05/R in "
              "every replica, not binomial when p < 0.01. C2 bands: light left ≤ paper curve + 0.3, dark "
              "left ≥ 0.8, separation ≥ 0.5 (MODEL.md section 10). Ablation (i): both species ≤ 0.05 left; "
              "(ii): largest separation < 0.5. 'n/a': not measured or not applicable.", ""]
    lines += ["## Where we differ from the paper", ""]
    lines += [f"- {d}" for d in differ] or ["- Nowhere, by the rules above."]
    lines += [f"- {d}" for d in undecided]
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
