"""C2 compared at matched light escape (issue 21): for each layer option, the drive Gamma* at which
the light spheres leave as in the paper's Fig. 3, and how many dark spheres stay there.

Per option, two batched sweeps (``taichi-seg sweep``, each resumable):

1. ``stage1``: a coarse Gamma grid, 2 seeds x 300 s, to locate the light match. A best match on
   the grid's edge is not a bracketed one: the screen then goes on past that edge, three more
   points at the same spacing (``stage1-up1``, ``stage1-down1``, ...; at most :data:`MAX_EXTENSIONS`
   times, within :data:`GAMMA_RANGE`) until the best point has a neighbour on both sides;
2. ``stage2``: three Gamma values around the screen's match (half the screen's spacing apart),
   4 seeds x 600 s, the paper's length.

The match is measured on the light curve itself: misfit(Gamma) = RMS over t = 60, 120, ..., T of
(light fraction left, seed mean) - (the paper's fitted curve N_l(t)/N0, b = 0.01737 /s,
c = 3.117e-4 /s, N0 = 50). Gamma* minimises a parabola through the three stage-2 misfits (clipped
to their range); values at Gamma* are linear interpolations between the two stage-2 points around
it, and the stage-2 point nearest Gamma* is reported as run. A point "matches" when its fitted b is
within 25 % of 0.01737 and its light left at 120 s and 300 s are within the seed spread (std over
seeds, at least the binomial spread of 50 spheres) of the paper's curve.

    python docs/results/c2-matched/match.py run --out DIR [--only base,ew0.5]   # the sweeps
    python docs/results/c2-matched/match.py table --out DIR --results docs/results/c2-matched

Numerics: profile ``fast`` (k = 1e4 m g/d, dt = t_c/20), the gallery's C2 numerics, which the
convergence study supports for C2 (docs/results/numerics-convergence).
"""

from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

B_PAPER, C_PAPER, N0 = 0.01737, 0.0003117, 50.0

#: option name -> (its --set overrides, stage-1 Gamma grid lo:hi:n)
OPTIONS = {
    "base": ([], "0.136:0.156:6"),
    "ew0.5": (["contact.wall_restitution=0.5"], "0.14:0.20:7"),
    "vf": (["contact.vertical_friction=true"], "0.136:0.156:6"),  # MODEL.md 4.3 (issue 22)
    "mur-ends": (["species.smooth.mu_r=0.0016", "species.rough.mu_r=0.0048"], "0.136:0.166:6"),
    # e_w = 0.5 alone matched at 0.180; sphere restitution 0.5 on top cools the layer further
    "e0.5+ew0.5": (["contact.restitution=0.5", "contact.wall_restitution=0.5"], "0.16:0.22:7"),
    "ew0.7": (["contact.wall_restitution=0.7"], "0.14:0.18:5"),
    "foot0.30": (["hill.foot=0.30"], "0.14:0.18:5"),
    "e0.5": (["contact.restitution=0.5", "contact.wall_restitution=0.9"], "0.14:0.18:5"),
    "e0.7": (["contact.restitution=0.7", "contact.wall_restitution=0.9"], "0.14:0.17:4"),
    "foot0.15": (["hill.foot=0.15"], "0.14:0.17:4"),
}
STAGES = {"stage1": (2, 300.0), "stage2": (4, 600.0)}
#: how many times a screen goes on past an edge, and the Gamma it never leaves
MAX_EXTENSIONS, GAMMA_RANGE = 3, (0.10, 0.30)


def paper_light(t) -> np.ndarray:
    """The paper's fitted light fraction left, N_l(t)/N0 (EPL eq. for N_l(t))."""
    t = np.asarray(t, float)
    return B_PAPER / (C_PAPER * N0 + (B_PAPER - C_PAPER * N0) * np.exp(B_PAPER * t))


def _exe() -> str:
    return str(Path(sys.executable).with_name("taichi-seg"))


def _sweep(out: Path, sets: list[str], grid: str, seeds: int, seconds: float, log: Path) -> int:
    cmd = [_exe(), "sweep", "c2", "--grid", f"drive.gamma={grid}", "--seeds", str(seeds), "--seconds",
           str(seconds), "--profile", "fast", "--workers", "1", "--no-figures", "--out", str(out)]
    for s in sets:
        cmd += ["--set", s]
    t0 = time.time()
    rc = subprocess.call(cmd)
    with log.open("a") as fh:
        fh.write(json.dumps({"folder": str(out), "cmd": cmd, "rc": rc, "wall_s": time.time() - t0,
                             "at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}) + "\n")
    return rc


def points(folder: Path) -> list[dict]:
    """Every finished point of a sweep folder: Gamma, time, light/dark fractions left per seed."""
    from taichi_seg.sweep.folder import SweepFolder, point_curves

    sf = SweepFolder(folder)
    rows = []
    for pid in sorted(sf.done()):
        meta, _ = sf.read_point(pid)
        cur = point_curves(sf, pid)
        rows.append({"id": pid, "gamma": float(meta["row"]["gamma"]), "row": meta["row"], "time": cur["time"],
                     "light": cur["fraction"][:, 0], "dark": cur["fraction"][:, 1]})
    return sorted(rows, key=lambda r: r["gamma"])


def _at(p: dict, name: str, t: float) -> np.ndarray:
    j = int(np.argmin(np.abs(p["time"] - t)))
    return p[name][:, j] if abs(p["time"][j] - t) < 2.5 else np.full(p[name].shape[0], np.nan)


def misfit(p: dict) -> float:
    t_end = float(p["time"][-1])
    ts = np.arange(60.0, t_end + 1e-6, 60.0)
    light = np.array([np.nanmean(_at(p, "light", t)) for t in ts])
    return float(np.sqrt(np.nanmean((light - paper_light(ts)) ** 2)))


def gamma_star(pts: list[dict]) -> float:
    """Gamma minimising the light misfit: a parabola through the best point and its neighbours."""
    g = np.array([p["gamma"] for p in pts])
    m = np.array([misfit(p) for p in pts])
    i = int(np.argmin(m))
    if 0 < i < len(g) - 1:
        a, b, _ = np.polyfit(g[i - 1:i + 2], m[i - 1:i + 2], 2)
        if a > 0:
            return float(np.clip(-b / (2 * a), g[i - 1], g[i + 1]))
    return float(g[i])


def _step(stage1: list[dict]) -> float:
    g = np.array([p["gamma"] for p in stage1])
    return float(np.min(np.diff(g))) if len(g) > 1 else 0.004


def screen(folder: Path) -> list[dict]:
    """The screen's points: stage1 and every extension of it (stage1-up1, stage1-down1, ...)."""
    pts = []
    for d in sorted(folder.glob("stage1*")):
        if d.is_dir():
            pts += points(d)
    return sorted(pts, key=lambda r: r["gamma"])


def extension(stage1: list[dict]) -> tuple[str, str] | None:
    """(direction, grid) of the next three screen points past the edge the best match sits on,
    or None when the best point has a neighbour on both sides (or the edge is GAMMA_RANGE's)."""
    g = np.array([p["gamma"] for p in stage1])
    i = int(np.argmin([misfit(p) for p in stage1]))
    step = _step(stage1)
    if i == len(g) - 1 and g[-1] + step <= GAMMA_RANGE[1] + 1e-9:
        return "up", ",".join(f"{g[-1] + k * step:.5f}" for k in (1, 2, 3))
    if i == 0 and g[0] - step >= GAMMA_RANGE[0] - 1e-9:
        return "down", ",".join(f"{g[0] - k * step:.5f}" for k in (3, 2, 1))
    return None


def extension_folder(option: Path, where: str) -> Path | None:
    """The next extension's folder past the ``where`` ("up" / "down") edge, numbered after the
    extensions in ``option`` that finished points (so a rerun continues them, and one stopped before
    its batch finished runs again under its own name, with the same grid: the screen it extends
    has not changed), or None once MAX_EXTENSIONS ran."""
    done = [d for d in option.glob("stage1-*") if d.is_dir() and any((d / "points").glob("*.json"))]
    return option / f"stage1-{where}{len(done) + 1}" if len(done) < MAX_EXTENSIONS else None


def _extend_screen(option: Path, sets: list[str], log: Path) -> bool:
    """Run the screen's extensions until its best match is bracketed (or MAX_EXTENSIONS ran);
    False when a sweep failed."""
    while (ext := extension(screen(option))) is not None:
        where, grid = ext
        folder = extension_folder(option, where)
        if folder is None:
            break
        print(f"{option.name}: the screen's best match is on its {'upper' if where == 'up' else 'lower'} edge; "
              f"three more points {grid}", flush=True)
        if _sweep(folder, sets, grid, *STAGES["stage1"], log) != 0:
            return False
    return True


def stage2_grid(stage1: list[dict]) -> str:
    step = _step(stage1)
    gs = gamma_star(stage1)
    h = round(step / 2, 5)
    return f"{gs - h:.5f},{gs:.5f},{gs + h:.5f}"


def cmd_run(args) -> None:
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log = out / "runs.log"
    names = args.only.split(",") if args.only else list(OPTIONS)
    for name in names:
        sets, grid = OPTIONS[name]
        if _sweep(out / name / "stage1", sets, grid, *STAGES["stage1"], log) != 0:
            continue
        grid2 = out / name / "stage2-grid.txt"
        if not grid2.exists() and not _extend_screen(out / name, sets, log):
            continue
        if not grid2.exists():
            grid2.write_text(stage2_grid(screen(out / name)) + "\n")
        _sweep(out / name / "stage2", sets, grid2.read_text().strip(), *STAGES["stage2"], log)


def _interp(gs: float, g: np.ndarray, v: np.ndarray) -> float:
    ok = np.isfinite(v)
    return float(np.interp(gs, g[ok], v[ok])) if ok.sum() >= 2 else float("nan")


def option_result(folder: Path) -> dict | None:
    s2 = points(folder / "stage2")
    if len(s2) < 3:
        return None
    gs = gamma_star(s2)
    g = np.array([p["gamma"] for p in s2])
    rows = []
    for p in s2:
        r = p["row"]
        light = {t: _at(p, "light", t) for t in (120.0, 300.0, 600.0)}
        sep = np.nanmean(p["dark"], axis=0) - np.nanmean(p["light"], axis=0)
        j = int(np.nanargmax(sep))
        spread = {t: max(float(np.nanstd(light[t], ddof=1)),
                         math.sqrt(paper_light(t) * (1 - paper_light(t)) / N0)) for t in (120.0, 300.0)}
        b_ok = abs(r["b"] - B_PAPER) <= 0.25 * B_PAPER if r.get("b") is not None and math.isfinite(r["b"]) else False
        l_ok = all(abs(np.nanmean(light[t]) - paper_light(t)) <= spread[t] for t in (120.0, 300.0))
        rows.append({"gamma": p["gamma"], "misfit": misfit(p), "b": r.get("b"), "b_err": r.get("b_err"),
                     **{f"light_{int(t)}": float(np.nanmean(v)) for t, v in light.items()},
                     **{f"light_{int(t)}_std": float(np.nanstd(v, ddof=1)) for t, v in light.items()},
                     "dark_600": float(np.nanmean(_at(p, "dark", 600.0))),
                     "dark_600_std": float(np.nanstd(_at(p, "dark", 600.0), ddof=1)),
                     "sep_max": float(sep[j]), "sep_max_t": float(p["time"][j]),
                     "kappa": r.get("kappa"), "kappa_low": r.get("kappa_low"), "kappa_high": r.get("kappa_high"),
                     "f_light": r.get("f_light"), "f_dark": r.get("f_dark"), "P_light": r.get("P_light"),
                     "P_dark": r.get("P_dark"), "lambda_light_d": r.get("lambda_light_d"),
                     "lambda_dark_d": r.get("lambda_dark_d"), "regime": r.get("regime"),
                     "matched": bool(b_ok and l_ok), "seeds": r.get("seeds")})
    near = min(rows, key=lambda r: abs(r["gamma"] - gs))
    at = {k: _interp(gs, g, np.array([r[k] if r[k] is not None else np.nan for r in rows], float))
          for k in ("dark_600", "light_120", "light_300", "light_600", "b", "sep_max", "kappa")}
    climb, mu_ratio = _ratios(OPTIONS[folder.name][0]) if folder.name in OPTIONS else (math.nan, math.nan)
    return {"gamma_star": gs, "at_gamma_star": at, "nearest": near, "points": rows, "wall_s": wall_seconds(folder),
            "any_matched": any(r["matched"] for r in rows), "climb_ratio": climb, "mu_r_ratio": mu_ratio}


def wall_seconds(folder: Path) -> float:
    """An option's wall time: per sweep folder, runs.log's seconds for it or, where larger (a driver
    stopped before it logged), the sum of its batches' own wall times (the points' batch_wall_seconds)."""
    logged: dict[str, float] = {}
    log = folder.parent / "runs.log"
    if log.exists():
        for line in log.read_text().splitlines():
            e = json.loads(line)
            stage = Path(e["folder"])
            if stage.parent.name == folder.name:
                logged[stage.name] = logged.get(stage.name, 0.0) + e["wall_s"]
    total = 0.0
    for d in sorted(folder.glob("stage*")):
        if not d.is_dir():
            continue
        batches = {json.loads(f.read_text()).get("batch_wall_seconds") for f in (d / "points").glob("*.json")}
        total += max(logged.get(d.name, 0.0), sum(w for w in batches if w))
    return total


def _ratios(sets: list[str]) -> tuple[float, float]:
    """(climb ratio a_d / a_l, mu_r,d / mu_r,l) of C2 with an option's overrides (MODEL.md section 13)."""
    from taichi_seg.analysis.anatomy import climb_ratio
    from taichi_seg.params import parse_overrides
    from taichi_seg.scenarios import resolve

    params = resolve("c2", overrides=parse_overrides(sets)).params()
    return climb_ratio(params), params.species[1].mu_r / params.species[0].mu_r


def _f(v, fmt="{:.3g}") -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else fmt.format(v)


def cmd_table(args) -> None:
    out, res = Path(args.out), Path(args.results)
    res.mkdir(parents=True, exist_ok=True)
    summary = {}
    lines = ["| option | overrides | Gamma* | b at Gamma* [1/s] | light left 120 / 300 / 600 s at Gamma* | "
             "dark left 600 s at Gamma* | nearest point run: Gamma, b, dark 600 s ± std, max separation (t), "
             "kappa [16-84 %], matched | wall [min] |", "|---" * 8 + "|"]
    for name, (sets, _) in OPTIONS.items():
        if not (out / name).is_dir():
            continue
        r = option_result(out / name)
        if r is None:
            lines.append(f"| {name} | {' '.join(sets) or '(paper)'} | stage 2 not finished | | | | | |")
            continue
        summary[name] = {"overrides": sets, **r}
        a, n = r["at_gamma_star"], r["nearest"]
        kap = f"{_f(n['kappa'], '{:.2f}')} [{_f(n['kappa_low'], '{:.2f}')}-{_f(n['kappa_high'], '{:.2f}')}]"
        lines.append(
            f"| {name} | {' '.join(sets) or '(paper)'} | {r['gamma_star']:.4f} | {_f(a['b'])} | "
            f"{_f(a['light_120'], '{:.2f}')} / {_f(a['light_300'], '{:.2f}')} / {_f(a['light_600'], '{:.2f}')} | "
            f"**{_f(a['dark_600'], '{:.2f}')}** | {n['gamma']:.4f}, {_f(n['b'])}, {n['dark_600']:.2f} ± "
            f"{n['dark_600_std']:.2f}, {n['sep_max']:.2f} ({n['sep_max_t']:.0f} s), {kap}, "
            f"{'yes' if n['matched'] else 'no'} | {r['wall_s'] / 60:.0f} |")
    lines += ["", "Escape anatomy at the stage-2 point nearest Gamma* (4 seeds; MODEL.md section 13): attempt "
              "rate f, crossing probability per attempt P, reach-tail length lambda, per species (light / dark); "
              "kappa = ln P_d / ln P_l beside the climb ratio a_d / a_l it is expected at for thermal escape "
              "and the mu_r ratio (its value for paths that wander; the paper's outcome needs ~1.6-2.0):", "",
              "| option | Gamma | f light / dark [1/s] | P light / dark | lambda light / dark [d] | "
              "kappa [16-84 %] | climb ratio | mu_r ratio | regime |", "|---" * 9 + "|"]
    for name, r in summary.items():
        n = r["nearest"]
        lines.append(
            f"| {name} | {n['gamma']:.4f} | {_f(n['f_light'], '{:.2f}')} / {_f(n['f_dark'], '{:.2f}')} | "
            f"{_f(n['P_light'], '{:.2e}')} / {_f(n['P_dark'], '{:.2e}')} | "
            f"{_f(n['lambda_light_d'], '{:.1f}')} / {_f(n['lambda_dark_d'], '{:.1f}')} | "
            f"{_f(n['kappa'], '{:.2f}')} [{_f(n['kappa_low'], '{:.2f}')}-{_f(n['kappa_high'], '{:.2f}')}] | "
            f"{_f(r['climb_ratio'], '{:.2f}')} | {_f(r['mu_r_ratio'], '{:.2f}')} | {n['regime'] or '–'} |")
    lines += ["", "Stage 1 (the screen, with any extension past its edge: 2 seeds x 300 s; seed means):", "",
              "| option | Gamma | light left 120 s | light left 300 s | dark left 120 s | dark left 300 s | "
              "fitted b [1/s] | light misfit | kappa [16-84 %] |", "|---" * 9 + "|"]
    for name in OPTIONS:
        for p in screen(out / name) if (out / name).is_dir() else []:
            cells = [f"{np.nanmean(_at(p, sp, t)):.2f}" for sp in ("light", "dark") for t in (120.0, 300.0)]
            lines.append(f"| {name} | {p['gamma']:.4f} | " + " | ".join(cells)
                         + f" | {_f(p['row'].get('b'))} | {misfit(p):.3f} | {_f(p['row'].get('kappa'), '{:.2f}')} "
                         f"[{_f(p['row'].get('kappa_low'), '{:.2f}')}-{_f(p['row'].get('kappa_high'), '{:.2f}')}] |")
    paper = paper_light([120.0, 300.0, 600.0])
    lines += ["", f"The paper's light curve: {paper[0]:.2f} / {paper[1]:.2f} / {paper[2]:.3f} left at 120 / 300 / "
              "600 s (b = 0.01737, c = 3.117e-4, N0 = 50); its dark: >= 0.8 left at 600 s."]
    (res / "summary.json").write_text(json.dumps(summary, indent=1, default=float))
    (res / "table.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    _figure(summary, res)


def _figure(summary: dict, res: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    if not summary:
        return
    names = list(summary)
    fig, ax = plt.subplots(figsize=(7, 3.6), constrained_layout=True)
    y = [summary[n]["at_gamma_star"]["dark_600"] for n in names]
    err = [summary[n]["nearest"]["dark_600_std"] for n in names]
    ax.axhspan(0.8, 1.0, color="0.85", label="paper: dark >= 0.8 left")
    ax.errorbar(range(len(names)), y, yerr=err, fmt="o", color="k", capsize=3, label="ours at Gamma* (± seed std)")
    for i, n in enumerate(names):
        ax.annotate(f"Γ*={summary[n]['gamma_star']:.3f}", (i, y[i]), textcoords="offset points", xytext=(6, 4),
                    fontsize=7)
    ax.set_xticks(range(len(names)), names, rotation=20)
    ax.set(ylim=(0, 1.02), ylabel="dark fraction left at 600 s", title="C2 at matched light escape (50 + 50, 4 seeds)")
    ax.legend(fontsize=7, loc="upper left")
    fig.savefig(res / "fig_dark_at_matched_light.png", dpi=120)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--out", required=True)
    r.add_argument("--only", default="", help="option names, comma-separated (default: all, in order)")
    t = sub.add_parser("table")
    t.add_argument("--out", required=True)
    t.add_argument("--results", required=True)
    args = ap.parse_args(argv)
    cmd_run(args) if args.cmd == "run" else cmd_table(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
