"""Tables of the C2 mechanism study from the probe's JSON files (data/*.json) and run folders.

Usage: python make_tables.py [DATA_DIR] > tables.md

For each probe file and each of its variants (replica sets differing in per-replica overrides):
fractions left of the crest (mean +- population std over seeds), the probe's excursion counts
(pack edge xpack, sampled every 0.02 s) and the engine's own escape anatomy (MODEL.md section 13,
exact, layer edge from the anatomy parameters) with kappa and its bootstrap interval. For the
light-only series: the paper's escape model fitted per N0, and half-times against the paper's.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

from taichi_seg.analysis import anatomy as an
from taichi_seg.analysis.escape import PAPER, escape_curve, fit_escape

D = 4.05e-3
TIMES = (60, 120, 300)


def _groups(res):
    labels = [r["label"] for r in res["reps"]]
    out = {}
    for i, lab in enumerate(labels):
        out.setdefault(lab, []).append(i)
    return out


def _frac(res, idx, t_target, species):
    t = np.asarray(res["counts_t"])
    if t_target > t[-1] + 2.0:
        return None
    j = int(np.argmin(np.abs(t - t_target)))
    c = np.asarray(res["counts"], float)  # (T, R, 2)
    sp = np.asarray(res["species"])
    vals = []
    for r in idx:
        n0 = int((sp[r] == species).sum())
        if n0 == 0:
            return None
        vals.append(c[j, r, species] / n0)
    return float(np.mean(vals)), float(np.std(vals))


def _fmt(x, nd=2):
    return "–" if x is None or (isinstance(x, float) and not math.isfinite(x)) else f"{x:.{nd}f}"


def _pm(v):
    return "–" if v is None else f"{v[0]:.2f}±{v[1]:.2f}"


def probe_record(res, idx):
    """The probe's excursions (pack edge xpack, 50 Hz samples) as an anatomy record: reaches binned
    like the engine's, exposure = the integral of the count left of the crest."""
    crest = 0.5 * 0.2873
    bw = D / 4
    nb = int(crest / bw) + 2
    t = np.asarray(res["counts_t"])
    c = np.asarray(res["counts"], float)  # (T, R, 2)
    hist = np.zeros((len(idx), 2, nb), dtype=np.int64)
    expo = np.zeros((len(idx), 2))
    for j, r in enumerate(idx):
        for k in (0, 1):
            ex = np.asarray(res["excursions"][r][k]) * D
            crossed = ex >= crest - 1e-12
            np.add.at(hist[j, k], np.minimum((ex[~crossed] / bw).astype(int), nb - 2), 1)
            hist[j, k, -1] = int(crossed.sum())
            expo[j, k] = float(np.trapezoid(c[:, r, k], t)) if hasattr(np, "trapezoid") else float(np.trapz(c[:, r, k], t))
    return {"reach_hist": hist, "exposure": expo, "bin_width": bw, "crest_x": crest, "edge_x0": 0.0, "edge_dx": 0.0}


def engine_anatomy(res, idx, climb):
    if "anatomy" not in res:
        return None
    rec = {k: np.asarray(v) for k, v in res["anatomy"].items()}
    return an.compute(rec, replicas=idx, climb=climb, diameter=D)


def climb_of(res):
    import taichi_seg

    ov = dict(res.get("global", {}))
    p = taichi_seg.load_params("c2", overrides=ov)
    return an.climb_ratio(p)


def mixed_table(files):
    rows = ["| run | variant | N (l+d) | seeds | light left 60 / 120 / 300 s | dark left 60 / 120 / 300 s | "
            "probe: excursions l / d, crossed l / d, kappa [16-84 %], tail lambda | engine: f l / d [1/s], P l / d, lambda l / d [d], "
            "kappa [16-84 %], regime | wall [s] |",
            "|---|---|---|---|---|---|---|---|---|"]
    for f in files:
        res = json.loads(Path(f).read_text())
        sp = np.asarray(res["species"])
        climb = climb_of(res)
        for lab, idx in _groups(res).items():
            nl, nd = int((sp[idx[0]] == 0).sum()), int((sp[idx[0]] == 1).sum())
            if nd == 0:
                continue
            fl = " / ".join(_pm(_frac(res, idx, t, 0)) for t in TIMES)
            fd = " / ".join(_pm(_frac(res, idx, t, 1)) for t in TIMES)
            pa = an.compute(probe_record(res, idx), climb=climb, diameter=D)
            probe = (f"{pa.light.excursions} / {pa.dark.excursions}, {pa.light.crossings} / {pa.dark.crossings}, "
                     f"{_fmt(pa.kappa)} [{_fmt(pa.kappa_low)}-{_fmt(pa.kappa_high)}], "
                     f"lambda {_fmt(pa.light.tail_length_d, 1)} / {_fmt(pa.dark.tail_length_d, 1)} d")
            ea = engine_anatomy(res, idx, climb)
            if ea is None:
                eng = "–"
            else:
                eng = (f"{_fmt(ea.light.rate)} / {_fmt(ea.dark.rate)}, {_fmt(ea.light.probability, 4)} / "
                       f"{_fmt(ea.dark.probability, 4)}, {_fmt(ea.light.tail_length_d, 1)} / "
                       f"{_fmt(ea.dark.tail_length_d, 1)}, {_fmt(ea.kappa)} [{_fmt(ea.kappa_low)}-"
                       f"{_fmt(ea.kappa_high)}], {ea.regime}")
            ov = res.get("global", {})
            k = "1e3" if abs(float(ov.get("contact.stiffness", 6613.0)) - 661.3) < 1 else "1e4"
            rows.append(f"| {res['name']} (k {k}) | {lab} | {nl}+{nd} | {len(idx)} | {fl} | {fd} | {probe} | {eng} | "
                        f"{res['wall']:.0f} |")
    return "\n".join(rows)


def half_time(t, mean):
    below = np.nonzero(np.asarray(mean) <= 0.5)[0]
    if not len(below):
        return math.nan
    j = below[0]
    if j == 0:
        return float(t[0])
    t0, t1, y0, y1 = t[j - 1], t[j], mean[j - 1], mean[j]
    return float(t0 + (0.5 - y0) * (t1 - t0) / (y1 - y0))


def paper_half_time(n0):
    b, c = PAPER["c2-light"]["b"], PAPER["c2-light"]["c"]
    t = np.linspace(0, 2000, 200001)
    return half_time(t, escape_curve(t, b, c, n0) / n0)


def light_table(files):
    rows = ["| N0 | e_w | seeds | left at 60 / 120 / 300 s | t_1/2 ours [s] | t_1/2 paper [s] | fit b [1/s] | "
            "fit c [1/s] | paper b - c N0 | ours b - c N0 | f [1/s], P, lambda [d] (engine anatomy, else probe) | wall [s] |",
            "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    pb, pc = PAPER["c2-light"]["b"], PAPER["c2-light"]["c"]
    for f in files:
        res = json.loads(Path(f).read_text())
        sp = np.asarray(res["species"])
        t = np.asarray(res["counts_t"])
        c = np.asarray(res["counts"], float)
        for lab, idx in _groups(res).items():
            n0 = int((sp[idx[0]] == 0).sum())
            mean = np.mean([c[:, r, 0] / n0 for r in idx], axis=0)
            th = half_time(t, mean)
            try:
                fit = fit_escape(t, mean * n0, n0)
                b, cc = fit.b, fit.c
            except Exception:  # noqa: BLE001 - no escapes: nothing to fit
                b, cc = math.nan, math.nan
            ea = engine_anatomy(res, idx, math.nan)
            if ea is None:  # the probe's own excursions
                ea = an.compute(probe_record(res, idx), diameter=D)
            eng = (f"{_fmt(ea.light.rate)}, {_fmt(ea.light.probability, 4)}, "
                   f"{_fmt(ea.light.tail_length_d, 1)}")
            left = " / ".join(_pm(_frac(res, idx, tt, 0)) for tt in TIMES)
            rows.append(f"| {n0} | {lab} | {len(idx)} | {left} | {_fmt(th, 0)} | {_fmt(paper_half_time(n0), 0)} | "
                        f"{b:.4g} | {cc:.3g} | {pb - pc * n0:.4f} | {b - cc * n0:.4f} | {eng} | {res['wall']:.0f} |")
    return "\n".join(rows)


ROWS = (("n100_base_e", "base", 0.1123), ("n100_W1.5x", "W1.5x", 0.16845), ("n100_W2x", "W2x", 0.2246),
        ("n100_wide", "W3x", 0.3369), ("n30_narrow", "W/3", 0.03743), ("n30_k1e3", "W", 0.1123),
        ("n40_ew0.82", "G0.13ew0.82", 0.1123))

RANK = (("n100_base_e", "base", "base (e = 0.90, nu = mean, walls, compact fill)"),
        ("n100_base_e", "e0.949", "sphere restitution e = sqrt(0.9)"),
        ("n100_nu", "nu0", "sphere friction nu = 0"), ("n100_nu", "nu0.3", "sphere friction nu = 0.3"),
        ("n100_wallfric", "nuw0", "wall friction nu_w = 0"), ("n100_wallfric", "nuw0.3", "wall friction nu_w = 0.3"),
        ("n100_rollslide", "roll_while_sliding", "rolling friction also while sliding"),
        ("n100_fill", "fill_random", "start fill random over the left half"),
        ("n100_periodic", "periodic", "periodic transverse boundaries"),
        ("n100_speed_lo", "v0.05", "start speed 0.05 sqrt(g d)"), ("n100_speed_hi", "v1.0", "start speed 1.0 sqrt(g d)"),
        ("n100_foot", "foot0.15", "hill.foot = 0.15 (flat approach)"),
        ("n100_foot30", "foot0.30", "hill.foot = 0.30 (flat approach)"),
        ("n100_base_k1e4", "base_k1e4", "base at the reference k = 1e4 m g/d"))


def _anat(res, idx):
    if "anatomy" in res:
        return engine_anatomy(res, idx, climb_of(res))
    return an.compute(probe_record(res, idx), climb=climb_of(res), diameter=D)


def rows_table(data):
    out = []
    for name, lab, width in ROWS:
        f = data / f"{name}.json"
        if not f.exists():
            out.append(f"| {name} | not run | | | | | | | |")
            continue
        res = json.loads(f.read_text())
        idx = _groups(res)[lab]
        n = int((np.asarray(res["species"])[idx[0]] >= 0).sum())
        a = _anat(res, idx)
        out.append(f"| {n} | {width * 100:.2f} cm ({width / 0.1123:.2g} W) | {n * D / width:.1f} | "
                   f"{_pm(_frac(res, idx, 120, 0))} | {_pm(_frac(res, idx, 120, 1))} | {_fmt(a.light.probability, 4)} | "
                   f"{_fmt(a.light.tail_length_d, 1)} | {_fmt(a.kappa)} [{_fmt(a.kappa_low)}-{_fmt(a.kappa_high)}] | "
                   f"{a.regime} |")
    return "\n".join(out)


def rank_table(data, prefix="n100"):
    """The open choices ranked by kappa, from data/<prefix>_<option>.json (n100: 50 + 50, n50: 25 + 25)."""
    head = ["| option | light left 120 s | dark left 120 s | light rate f_l P_l [1/s] | P_l / P_d | "
            "lambda l / d [d] | kappa [16-84 %] | regime | seeds |", "|---|---|---|---|---|---|---|---|---|"]
    rows, missing = [], []
    for name, lab, text in RANK:
        f = data / f"{name.replace('n100', prefix, 1)}.json"
        if not f.exists():
            missing.append(text)
            continue
        res = json.loads(f.read_text())
        idx = _groups(res).get(lab)
        if idx is None:
            missing.append(text)
            continue
        a = _anat(res, idx)
        rate = a.light.rate * a.light.probability
        rows.append((a.kappa if math.isfinite(a.kappa) else -1,
                     f"| {text} | {_pm(_frac(res, idx, 120, 0))} | {_pm(_frac(res, idx, 120, 1))} | {_fmt(rate, 4)} | "
                     f"{_fmt(a.light.probability, 4)} / {_fmt(a.dark.probability, 4)} | "
                     f"{_fmt(a.light.tail_length_d, 1)} / {_fmt(a.dark.tail_length_d, 1)} | {_fmt(a.kappa)} "
                     f"[{_fmt(a.kappa_low)}-{_fmt(a.kappa_high)}] | {a.regime} | {len(idx)} |"))
    rows.sort(key=lambda r: -r[0])
    text = "\n".join(head + [r[1] for r in rows])
    if missing:
        text += "\n\nNot run in this session (queued, the 2-core budget ran out): " + "; ".join(missing) + "."
    return text


def light_runs_table(data):
    """Rows of the light-only table from CLI run folders data/runs/c2-light-n<N>-ew<e> (finished or not)."""
    from taichi_seg.analysis.run import read_run as load_run

    rows = []
    pb, pc = PAPER["c2-light"]["b"], PAPER["c2-light"]["c"]
    def order(folder):
        n, ew = folder.name[len("c2-light-n"):].split("-ew")
        return int(n), -float(ew)

    for folder in sorted((data / "runs").glob("c2-light-n*-ew*"), key=order):
        try:
            run = load_run(folder)
        except Exception:  # noqa: BLE001 - a run that has not written its records yet
            continue
        status = run.manifest.get("status")
        n0 = int(np.nanmax(run.n_left[:, 0, 0]))
        t = run.time
        frac = run.n_left[:, :, 0] / n0  # (R, T)
        mean = np.nanmean(frac, axis=0)

        def at(tt):
            if tt > t[-1] + 1e-6:
                return "–"
            j = int(np.argmin(np.abs(t - tt)))
            return f"{np.nanmean(frac[:, j]):.2f}±{np.nanstd(frac[:, j]):.2f}"

        try:
            fit = fit_escape(t, mean * n0, n0)
            b, cc = fit.b, fit.c
        except Exception:  # noqa: BLE001
            b, cc = math.nan, math.nan
        rec = run.anatomy()
        eng = "–"
        if rec is not None:
            a = an.compute(rec, diameter=D)
            eng = f"{_fmt(a.light.rate)}, {_fmt(a.light.probability, 4)}, {_fmt(a.light.tail_length_d, 1)}"
        ew = folder.name.split("-ew")[1]
        note = "" if status == "completed" else f" ({status} at {t[-1]:.0f} s)"
        rows.append(f"| {n0} | ew{ew}{note} | {run.n_replicas} | {at(60)} / {at(120)} / {at(300)} | "
                    f"{_fmt(half_time(t, mean), 0)} | {_fmt(paper_half_time(n0), 0)} | {b:.4g} | {cc:.3g} | "
                    f"{pb - pc * n0:.4f} | {b - cc * n0:.4f} | {eng} | {run.manifest.get('wall_seconds', 0):.0f} |")
    return "\n".join(rows)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    data = Path(argv[0] if argv else Path(__file__).parent / "data")
    light = sorted(data.glob("light_n*.json"), key=lambda p: int(p.stem.split("_n")[1]))
    mixed = sorted(p for p in data.glob("*.json") if not p.name.startswith("light_"))
    print("## Light-only series (paper's Fig. 4)\n")
    print(light_table(light))
    extra = light_runs_table(data)
    if extra:
        print(extra)
    print("\n## Rows at the wall\n")
    print(rows_table(data))
    print("\n## Open choices ranked by kappa (N = 50 + 50)\n")
    print(rank_table(data))
    print("\n## Mixed runs: fractions left, excursions, kappa\n")
    print(mixed_table(mixed))


if __name__ == "__main__":
    main()
