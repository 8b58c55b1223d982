"""Tables and figures of the numerics convergence study (``study.py summarize``).

Reads DIR/analytic.json and the run folders DIR/runs/<sys>-<tag>; writes into RESULTS:
summary.json (every number), tables.md (the README's tables) and fig_c2_escape.png,
fig_c1_mixing.png. Agreement with the reference (k = 1e4 m g/d, t_c/50), per observable:
|mean - mean_ref| <= 2 sqrt(se^2 + se_ref^2), se the standard error over seeds (C2: 4, C1: 2;
C1's per-seed values are time averages over 30-60 s, which tames the 2-seed se only partly).

A point whose run folder (or analytic.json) is not in DIR keeps the numbers RESULTS/summary.json
already holds for it, marked ``"carried": true``: the study's folders do not outlive a session, the
committed summary does, so a study continued in a later session adds its points to the earlier ones.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from study import ORDER, REFERENCE, T1_STAR, tag

#: analytic metric -> (closed form / target, tolerance the test suite uses, how to read it)
ANALYTIC = {
    "T6_restitution_rel_err": (0.0, 5e-3, "T6 e/e_target - 1"),
    "T7_v1_err_over_V": (0.0, 1.5e-2, "T7 (v1 - v1_th)/V"),
    "T7_v2_err_over_V": (0.0, 1.5e-2, "T7 (v2 - v2_th)/V"),
    "T7_ke_kept": (0.564, 1e-2, "T7 KE kept (0.564)"),
    "T8_vf_err_over_V": (0.0, 1.5e-2, "T8 (v_f - (2-5e)V/7)/V"),
    "T10_sliding_over_inelastic": (5.4, 0.27, "T10 sliding/inelastic (5.4)"),
    "T10_total_loss": (0.29, 1.5e-2, "T10 total loss (0.29)"),
    "T1_tstar_rel_err": (0.0, None, "T1 t*/t*_th - 1 (one step: dt/t*)"),
    "T1_vf_rel_err": (0.0, 1e-9, "T1 v_f/(5/7 v0) - 1"),
    "T3_drift_over_A_omega": (0.0, 1e-3, "T3 drift / (A omega)"),
}
C2_TIMES = (60.0, 120.0, 300.0)
C1_WINDOW = (30.0, 60.0)
#: rearrangement windows (issue 20): two-point rates between the snapshots at these times [s], the
#: same estimator for every run (the gallery's full-length run has snapshots at 30, 60, 120 s only)
C1_RATE_WINDOWS = ((30.0, 60.0), (60.0, 120.0))


def _load_json(path: Path):
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


def _mean_se(x) -> tuple[float, float]:
    x = np.asarray([v for v in np.ravel(x) if np.isfinite(v)], float)
    if len(x) == 0:
        return float("nan"), float("nan")
    return float(x.mean()), float(x.std(ddof=1) / math.sqrt(len(x))) if len(x) > 1 else float("nan")


def _agree(a, ref) -> bool | None:
    (m, s), (m0, s0) = a, ref
    if not all(math.isfinite(v) for v in (m, m0)):
        return None
    tol = 2.0 * math.sqrt((s if math.isfinite(s) else 0.0) ** 2 + (s0 if math.isfinite(s0) else 0.0) ** 2)
    return abs(m - m0) <= max(tol, 1e-12)


def _wall_s(out: Path, system: str) -> dict:
    walls = {}
    log = out / f"runs-{system}.log"
    if log.exists():
        for line in log.read_text().splitlines():
            e = json.loads(line)
            walls[e["tag"]] = walls.get(e["tag"], 0.0) + e["wall_s"]
    return walls


def _energy_residual(cols: dict) -> list[float]:
    """max |work in - (change in energy + dissipation)| over time relative to the largest
    |work done by the drive|, per replica (the books reset at t = 0)."""
    e = cols["kinetic"] + cols["elastic"]
    diss = sum(cols[c] for c in cols if c.startswith("diss_"))
    res = cols["work_drive"] + cols["work_gravity"] - (e - e[:, :1]) - diss
    scale = np.maximum(np.nanmax(np.abs(cols["work_drive"]), axis=1), 1e-300)
    return (np.nanmax(np.abs(res), axis=1) / scale).tolist()


def c2_point(folder: Path) -> dict:
    from taichi_seg.analysis.run import group_anatomies, read_run

    run = read_run(folder)
    t, cols = run.time, run.series
    out = {"folder": folder.name}
    frac = {name: cols[f"n_left_{s}"] / cols[f"n_left_{s}"][:, :1] for s, name in (("smooth", "light"), ("rough", "dark"))}
    for name, f in frac.items():
        for tt in C2_TIMES:
            j = int(np.argmin(np.abs(t - tt)))
            out[f"{name}_left_{int(tt)}"] = _mean_se(f[:, j]) if abs(t[j] - tt) < 1.0 else (float("nan"),) * 2
    a = json.loads((folder / "analysis.json").read_text())
    fit = a["escape"]["groups"][0]["species"]["light"]["fit"]
    out["fit_b"], out["fit_c"], out["fit_describes"] = fit["b"], fit["c"], fit["describes"]
    # per-seed fits give the seed spread of b
    rf = a["escape"]["groups"][0]["species"]["light"]["replica_fits"]
    out["fit_b_seeds"] = _mean_se([f["b"] for f in rf])
    an = group_anatomies(run)
    if an:
        out["kappa"] = (an[0].kappa, an[0].kappa_low, an[0].kappa_high)
        out["P_light"], out["P_dark"] = an[0].light.probability, an[0].dark.probability
        out["regime"] = an[0].regime
    out["energy_residual"] = max(_energy_residual(cols))
    out["curve"] = {name: [[float(tt), *_mean_se(f[:, j])] for j, tt in enumerate(t)] for name, f in frac.items()}
    return out


def c1_point(folder: Path, windows=C1_RATE_WINDOWS) -> dict:
    from taichi_seg.params import GRAVITY, params_from_dict
    from taichi_seg.analysis.neighbours import NeighbourStats
    from taichi_seg.analysis.run import read_run
    from taichi_seg.scenarios.builders import max_overlap

    run = read_run(folder)
    snaps = run.snapshots()
    man = run.manifest
    p = params_from_dict(run.params, str(folder / "manifest.json"))
    m, inertia = p.spheres.mass, p.spheres.inertia
    times = np.asarray(snaps["time"], float)
    pos, vel, w = snaps["position"], snaps["velocity"], snaps["angular_velocity"]
    spc, rolling, active = snaps["species"], snaps["rolling"], snaps["active"]
    n_s, n_rep = pos.shape[:2]
    series = {k: np.full((n_rep, n_s), np.nan) for k in ("ke_light", "ke_dark", "rolling", "mixing", "overlap")}
    for i in range(n_s):
        ov = max_overlap(pos[i], active[i], p)
        for r in range(n_rep):
            a = active[i, r]
            ke = 0.5 * m * (vel[i, r] ** 2).sum(-1) + 0.5 * inertia * (w[i, r] ** 2).sum(-1)
            for s, name in ((0, "ke_light"), (1, "ke_dark")):
                sel = a & (spc[i, r] == s)
                series[name][r, i] = ke[sel].mean() / (m * GRAVITY * p.spheres.diameter)
            series["rolling"][r, i] = rolling[i, r][a].mean()
            st = NeighbourStats(6).compute(pos[i, r], np.where(a, spc[i, r], -1), box=run.box)
            series["mixing"][r, i] = st.mixing_index
            series["overlap"][r, i] = ov[r]
    win = (times >= C1_WINDOW[0] - 1e-6) & (times <= C1_WINDOW[1] + 1e-6)
    if not win.any():  # a short (test) run: its second half
        win = times >= 0.5 * times[-1]
    out = {"folder": folder.name, "times": times.tolist(), "manifest_status": man.get("status")}
    for k, v in series.items():
        per_seed = np.nanmax(v[:, win], axis=1) if k == "overlap" else np.nanmean(v[:, win], axis=1)
        out[k] = _mean_se(per_seed)
        out[f"{k}_series"] = np.nanmean(v, axis=0).tolist()
    i60 = int(np.argmin(np.abs(times - C1_WINDOW[1])))  # the window's end, wherever the run stops
    out["mixing_end"] = _mean_se(series["mixing"][:, i60])
    out["mixing_by_replica"] = series["mixing"].tolist()  # (R, T): each seed's mixing index at each snapshot
    # cycle-averaged books from timeseries.csv (a row a second, every drive phase over 30-60 s):
    # kinetic energy per sphere, drive power per sphere, and the share of it each channel takes
    t, ts = run.time, run.series
    i0, i1 = int(np.argmin(np.abs(t - C1_WINDOW[0]))), int(np.argmin(np.abs(t - C1_WINDOW[1])))
    if i1 > i0:
        n_sph = active[0].sum(axis=-1).astype(float)  # (R,) active spheres per replica
        unit = m * GRAVITY * p.spheres.diameter
        out["ke_cycle"] = _mean_se(np.nanmean(ts["kinetic"][:, i0:i1 + 1], axis=1) / n_sph / unit)
        def rate(col):  # (R,) mean rate of a cumulative book over the window [W]
            return (ts[col][:, i1] - ts[col][:, i0]) / (t[i1] - t[i0])

        p_in = rate("work_drive")
        out["power_in"] = _mean_se(p_in / n_sph / unit)  # [m g d / s]
        for ch in ("normal", "tangential", "substrate", "walls"):
            out[f"share_{ch}"] = _mean_se(rate(f"diss_{ch}") / p_in)
    out["energy_residual"] = max(_energy_residual(run.series))
    out.update(c1_rates(times, snaps, series["mixing"], p.spheres.diameter, run.box, windows))
    return out


def c1_rates(times, snaps, mixing, diameter, box, windows=C1_RATE_WINDOWS) -> dict:
    """Rearrangement rates per window (default :data:`C1_RATE_WINDOWS`), mean ± se over seeds: the growth
    of the relative MSD (both species, the replica's mean shift removed) [d^2/s], the decay time of
    the bonds kept [s] (bonds ~ exp(-t/tau) between the two snapshots), the mixing-index slope [1/s].
    MSD and bonds are counted from the first snapshot; two-point estimates (MODEL.md §9)."""
    from taichi_seg.analysis.structure import structure_series

    st = structure_series({k: snaps[k] for k in ("position", "species", "active", "time")}, diameter, box=None)
    msd = 0.5 * (st["msd_relative_light"] + st["msd_relative_dark"])  # (R, T) [d^2]
    out = {}
    for a, b in windows:
        ia, ib = int(np.argmin(np.abs(times - a))), int(np.argmin(np.abs(times - b)))
        key = f"{int(a)}_{int(b)}"
        if abs(times[ia] - a) > 1.0 or abs(times[ib] - b) > 1.0:
            continue
        dt = times[ib] - times[ia]
        out[f"msd_rate_{key}"] = _mean_se((msd[:, ib] - msd[:, ia]) / dt)
        with np.errstate(divide="ignore", invalid="ignore"):
            out[f"bond_tau_{key}"] = _mean_se(-dt / np.log(st["bonds_kept"][:, ib] / st["bonds_kept"][:, ia]))
        out[f"mixing_slope_{key}"] = _mean_se((mixing[:, ib] - mixing[:, ia]) / dt)
        out[f"msd_{int(b)}"] = _mean_se(msd[:, ib])
        out[f"bonds_{int(b)}"] = _mean_se(st["bonds_kept"][:, ib])
        out[f"mixing_{int(b)}"] = _mean_se(mixing[:, ib])
    return out


def _fmt(ms, digits=3) -> str:
    m, s = ms
    if not math.isfinite(m):
        return "–"
    if not math.isfinite(s):
        return f"{m:.{digits}g}"
    return f"{m:.{digits}g} ± {s:.0f}" if s >= 9.5 else f"{m:.{digits}g} ± {s:.1g}"  # 11, not 1e+01


def summarize(out: Path, results: Path, extend: dict | None = None, partial: bool = False) -> None:
    """``extend`` maps a C1 point's tag to a longer run of the same numerics and seeds (e.g. the
    gallery's 960 s C1 at ``fast``, bitwise the study's 60 s run over its first minute): its
    rearrangement rates fill the windows the study's own run does not reach. ``partial``: a C1 run
    stopped part-way (interrupted, resumable) enters with what it has once it has passed the 30-60 s
    window; its row says how far it got."""
    results.mkdir(parents=True, exist_ok=True)
    earlier = _load_json(results / "summary.json") or {}
    summary = {"reference": {"k_mgd": REFERENCE[0], "divisor": REFERENCE[1]}, "analytic": [], "c2": {}, "c1": {}}
    lines = []
    a_path = out / "analytic.json"
    a_rows = json.loads(a_path.read_text()) if a_path.exists() else earlier.get("analytic", [])
    if a_rows:
        rows = {(r["k_mgd"], r["divisor"]): r for r in a_rows}
        summary["analytic"] = list(rows.values())
        lines += ["### Analytic cases (MODEL.md §11): value at each k [m g/d] and dt = t_c / divisor", "",
                  "| case | target | test tolerance | " + " | ".join(f"{k:.0e}, /{d:.0f}" for k, d in ORDER if (k, d) in rows) + " |",
                  "|---|---|---|" + "---|" * sum((k, d) in rows for k, d in ORDER)]
        for key, (target, tol, label) in ANALYTIC.items():
            cells = []
            for kd in ORDER:
                if kd not in rows:
                    continue
                v = rows[kd][key]
                if key == "T1_tstar_rel_err":
                    ok = abs(v) <= 1.01 * rows[kd]["dt"] / T1_STAR  # one step
                else:
                    ok = abs(v - target) <= tol
                cells.append(f"{v:.3g}{'' if ok else ' ✗'}")
            lines.append(f"| {label} | {target:g} | {'1 step' if tol is None else f'{tol:g}'} | " + " | ".join(cells) + " |")
        lines += ["", "✗: outside the tolerance the test suite holds the reference to.", ""]

    for system, point in (("c2", c2_point), ("c1", c1_point)):
        walls = _wall_s(out, system)
        pts = {}
        for kd in ORDER:
            f = out / "runs" / f"{system}-{tag(*kd)}"
            carried = earlier.get(system, {}).get(tag(*kd))
            if not f.exists() and carried is not None:
                pts[kd] = {**carried, "carried": True}
                continue
            man = _load_json(f / "manifest.json")
            if man is not None and man.get("status") == "failed" and not str(man.get("reason", "")).startswith("interrupted"):
                pts[kd] = {"error": f"run failed at t = {float(man.get('progress_time') or 0):.3g} s: "
                                    f"{str(man.get('reason'))[:120]}", "wall_s": walls.get(tag(*kd))}
                continue
            partial_ok = (partial and system == "c1" and man is not None and man.get("status") != "completed"
                          and float(man.get("progress_time") or 0.0) >= C1_WINDOW[1])
            if f.exists() and ((f / "analysis.json").exists() or partial_ok):
                try:
                    if man is None or (man.get("status") != "completed" and not partial_ok):
                        continue
                    pts[kd] = point(f)
                    pts[kd]["wall_s"] = walls.get(tag(*kd))
                    if man.get("status") != "completed":  # a C1 run stopped part-way (resumable)
                        pts[kd]["to_time"] = float(man["progress_time"])
                except Exception as exc:  # noqa: BLE001 - a broken folder is reported, not fatal
                    pts[kd] = {"error": repr(exc)}
        summary[system] = {tag(*kd): v for kd, v in pts.items()}
        if REFERENCE not in pts or "error" in pts[REFERENCE]:
            lines += [f"### {system.upper()}: reference not finished yet ({len(pts)} points done)", ""]
            continue
        ref = pts[REFERENCE]
        if system == "c2":
            keys = [f"{s}_left_{int(t)}" for s in ("light", "dark") for t in C2_TIMES] + ["fit_b_seeds"]
            lines += ["### C2 (paper's parameters, 50 + 50, 4 seeds, 300 s): mean ± se over seeds", "",
                      "| k [m g/d] | dt | " + " | ".join(keys) + " | kappa [16-84 %] | energy residual | wall [s] | agrees |",
                      "|---" * (len(keys) + 6) + "|"]
        else:
            keys = ["ke_light", "ke_dark", "rolling", "mixing", "mixing_end", "overlap", "ke_cycle", "power_in",
                    "share_normal", "share_tangential", "share_substrate"]
            lines += ["### C1 (2000 spheres, 2 seeds, 60 s): 30-60 s averages (overlap: max), mean ± se over seeds", "",
                      "KE light/dark, rolling, mixing: from the 7 snapshots at 30, 35, ..., 60 s (each at its own drive "
                      "phase); KE cycle, drive power and the dissipation shares: from timeseries.csv (a row a second, "
                      "every phase), per sphere.", "",
                      "| k [m g/d] | dt | KE light [m g d] | KE dark [m g d] | fraction rolling | mixing index | "
                      "mixing at 60 s | max overlap [d] | KE cycle [m g d] | drive power [m g d/s] | share normal | "
                      "share tangential | share substrate | energy residual | wall [s] | agrees |",
                      "|---" * 16 + "|"]
        for kd in ORDER:
            if kd not in pts:
                continue
            v = pts[kd]
            if "error" in v:
                lines.append(f"| {kd[0]:.0e} | t_c/{kd[1]:.0f} | error: {v['error']} |")
                continue
            agree = {k: _agree(v.get(k, (math.nan, math.nan)), ref.get(k, (math.nan, math.nan))) for k in keys if k != "overlap"}
            v["agrees"] = agree
            bad = [k for k, ok in agree.items() if ok is False]
            verdict = "reference" if kd == REFERENCE else ("yes" if not bad else "no: " + ", ".join(bad))
            cells = [_fmt(v.get(k, (math.nan, math.nan))) for k in keys]
            if system == "c2":
                kap = v.get("kappa")
                cells.append(f"{kap[0]:.2f} [{kap[1]:.2f}-{kap[2]:.2f}]" if kap else "–")
            cells += [f"{v['energy_residual']:.1e}", f"{v['wall_s']:.0f}" if v.get("wall_s") else "–", verdict]
            dt_cell = f"t_c/{kd[1]:.0f}" + (f" (to {v['to_time']:.0f} s)" if v.get("to_time") else "")
            lines.append(f"| {kd[0]:.0e} | {dt_cell} | " + " | ".join(cells) + " |")
        lines.append("")
        if system == "c1":
            lines += _c1_rate_table(pts, extend or {})
        _figure(system, pts, results)

    (results / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    (results / "tables.md").write_text("\n".join(lines) + "\n")
    readme = results / "README.md"
    if readme.exists() and "<!-- TABLES -->" in readme.read_text():
        text = readme.read_text()
        head, rest = text.split("<!-- TABLES -->", 1)
        tail = rest.split("<!-- /TABLES -->", 1)[1]
        readme.write_text(head + "<!-- TABLES -->\n" + "\n".join(lines) + "\n<!-- /TABLES -->" + tail)
    print("\n".join(lines))


RATE_KEYS = ("msd_rate", "bond_tau", "mixing_slope")


def _c1_rate_table(pts: dict, extend: dict) -> list[str]:
    """C1 rearrangement (issue 20): each window's rates against the reference (30-60 s) and against
    ``fast`` = (1e4, t_c/20) (60-120 s: the reference run is 60 s long)."""
    for kd, v in pts.items():
        ext = extend.get(tag(*kd))
        if ext and "error" not in v and "msd_rate_60_120" not in v:
            rates = c1_point(Path(ext))
            v.update({k: r for k, r in rates.items() if k.endswith("_120")})
            v["extended_from"] = str(ext)
    baselines = {"30_60": REFERENCE, "60_120": (1.0e4, 20.0)}
    head = []
    for w in ("30_60", "60_120"):
        a, b = w.split("_")
        head += [f"relative MSD rate {a}-{b} s [d²/s]", f"bond decay time {a}-{b} s [s]", f"mixing slope {a}-{b} s [1/s]"]
    lines = ["### C1 rearrangement (issue 20): two-point rates between snapshots, mean ± se over seeds", "",
             "Relative MSD: both species, each replica's mean shift removed, from t = 0; bond decay time: "
             "bonds kept ~ exp(-t/tau) between the two snapshots; agreement (2 se) with the reference "
             "(1e4, t_c/50) over 30-60 s and with `fast` (1e4, t_c/20) over 60-120 s (the reference ran 60 s).", "",
             "| k [m g/d] | dt | " + " | ".join(head) + " | mixing index at 120 s | agrees |", "|---" * (len(head) + 4) + "|"]
    for kd, v in pts.items():
        if "error" in v:
            continue
        cells, bad = [], []
        for w in ("30_60", "60_120"):
            base = pts.get(baselines[w], {})
            for k in RATE_KEYS:
                val = tuple(v.get(f"{k}_{w}", (math.nan, math.nan)))
                cells.append(_fmt(val))
                if kd != baselines[w] and k != "bond_tau":  # tau's se is too skewed for a 2-se test
                    ok = _agree(val, tuple(base.get(f"{k}_{w}", (math.nan, math.nan))))
                    if ok is False:
                        bad.append(f"{k}_{w}")
        cells.append(_fmt(tuple(v.get("mixing_120", (math.nan, math.nan)))))
        verdict = "yes" if not bad else "no: " + ", ".join(bad)
        if kd == REFERENCE:
            verdict = "reference (30-60)"
        elif kd == baselines["60_120"]:
            verdict = ("baseline 60-120; " + verdict) if v.get("msd_rate_60_120") else verdict
        lines.append(f"| {kd[0]:.0e} | t_c/{kd[1]:.0f} | " + " | ".join(cells) + f" | {verdict} |")
    return lines + [""]


def _figure(system: str, pts: dict, results: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 4), constrained_layout=True)
    for kd, v in pts.items():
        if "error" in v:
            continue
        style = dict(lw=2.5, color="k") if kd == REFERENCE else dict(lw=1)
        lab = f"k {kd[0]:.0e}, t_c/{kd[1]:.0f}"
        if system == "c2":
            for ax, name in zip(axes, ("light", "dark")):
                c = np.array(v["curve"][name])
                ax.plot(c[:, 0], c[:, 1], label=lab, **style)
                ax.set(xlabel="t [s]", ylabel=f"{name} fraction left", title=f"C2 {name}")
        else:
            t = np.array(v["times"])
            axes[0].plot(t, v["mixing_series"], label=lab, **style)
            axes[0].set(xlabel="t [s]", ylabel="mixing index", title="C1 mixing (seed mean)")
            axes[1].plot(t, v["ke_light_series"], label=lab, **style)
            axes[1].set(xlabel="t [s]", ylabel="KE per light sphere [m g d]", title="C1 light kinetic energy")
    axes[0].legend(fontsize=7)
    fig.savefig(results / f"fig_{system}_{'escape' if system == 'c2' else 'mixing'}.png", dpi=110)
    plt.close(fig)
