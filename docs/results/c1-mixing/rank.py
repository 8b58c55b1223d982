"""C1 on the flat plate: what a real plate has that the ideal one lacks, ranked by how much faster
(or slower) each makes the pack rearrange (issue 20 item 3).

Every option is one named setting, off by default, run at matched conditions against the base:
the paper's 1000 + 1000 segregated pack (scenario ``c1``), seeds 0 and 1 (two replicas in one
launch), profile ``fast`` (k = 1e4 m g/d, dt = t_c/20), snapshots at the gallery's times (30, 60,
120, 180, ..., 360 s). The base is the gallery's own C1 run at the paper's length (960 s, the same
seeds, numerics and snapshot times: docs/results/paper), so it costs nothing here.

Observables (benchmarks/convergence/summarize.py ``c1_point``, the convergence study's estimators,
two-point between snapshots, mean ± se over the 2 seeds): the growth rate of the relative MSD
(both species, each replica's mean shift removed, counted from t = 0, as in the convergence study) [d^2/s], the
mixing-index slope [1/s], the bond decay time [s], per window 30-60, 60-120, 120-240, 120-360 s; the mixing
index at each snapshot; the cycle-averaged KE over 30-60 s [m g d].

Runs are planned to 360 s and may be stopped part-way (``--stop-at T``: Ctrl-C once the run has
passed T, which checkpoints it); ``run`` again continues them with ``taichi-seg resume``.

    python docs/results/c1-mixing/rank.py run --out DIR [--only vf,tilt-x] [--stop-at 125]
    python docs/results/c1-mixing/rank.py table --out DIR --base FOLDER [--extra NAME=FOLDER] \
        --results docs/results/c1-mixing
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[3]
sys.path.insert(0, str(ROOT / "benchmarks" / "convergence"))
from summarize import _fmt as fmt_mean_se, _load_json  # noqa: E402  (the convergence study's helpers)

#: the paper's drive: Gamma = A omega^2 / g = 0.130 +- 0.005 at f = 1.339 Hz
FREQUENCY, GRAVITY = 1.339, 9.81


def amplitude(gamma: float) -> float:
    """The drive amplitude [m] that gives ``gamma`` at the paper's frequency."""
    return gamma * GRAVITY / (2 * math.pi * FREQUENCY) ** 2


#: option -> (scenario, --set overrides, what it adds and why it is inside the paper's stated values)
OPTIONS = {
    "vf": ("c1", ["contact.vertical_friction=true"],
           "vertical contact friction (MODEL.md 4.3): real spheres' friction acts on the whole slip"),
    "tilt-x": ("c1", ["substrate.tilt_x=0.001"],
               "plate tilted 1e-3 rad along the drive (MODEL.md 3.5): a level plate's tolerance"),
    "tilt-y": ("c1", ["substrate.tilt_y=0.001"], "plate tilted 1e-3 rad across the drive (MODEL.md 3.5)"),
    "gamma0.135": ("c1", [f"drive.amplitude={amplitude(0.135)!r}"], "Gamma at the top of the paper's 0.130 +- 0.005"),
    "gamma0.125": ("c1", [f"drive.amplitude={amplitude(0.125)!r}"], "Gamma at the bottom of 0.130 +- 0.005"),
    "ew0.5": ("c1", ["contact.wall_restitution=0.5"], "softer, lossier side walls (e_w = 0.5; MODEL.md 5)"),
    "nuw0.3": ("c1", ["contact.wall_friction=0.3"], "rougher side walls (nu_w = 0.3 against mu_k = 0.10-0.12)"),
    "nuk0.5": ("c1", ["contact.sphere_friction=0.5"], "sphere-sphere friction nu_k = 0.5, the top of MODEL.md 4.2's range"),
    "base-s2": ("c1", [], "no option: the ideal plate at seeds 2 and 3, to measure the base's own seed spread"),
    "base-s4": ("c1", [], "no option: the ideal plate at seeds 4 and 5"),
    "nuk0.5-s2": ("c1", ["contact.sphere_friction=0.5"], "nu_k = 0.5 at seeds 2 and 3 (its seeds 0-1 mix above five of the base's six seeds)"),
    "nuk0.5-s4": ("c1", ["contact.sphere_friction=0.5"], "nu_k = 0.5 at seeds 4 and 5"),
}
#: the first seed of an option's two replicas (0 unless named here)
FIRST_SEED = {"base-s2": 2, "base-s4": 4, "nuk0.5-s2": 2, "nuk0.5-s4": 4}
#: the base's further seed pairs, pooled with it into one row (``base-<n>seeds``)
BASE_SEEDS = ("base-s2", "base-s4")
#: rows that are not options run here: the base and the existing disordered start (scenario c1-disordered)
OTHERS = {"base": "the paper's C1 on an ideal plate (the gallery's 960 s run)",
          "disordered": "a disordered start (scenario c1-disordered: random packing, same counts)"}
SEEDS, SECONDS = 2, 360.0
SNAPSHOT_TIMES = "30,60,120,180,240,300,360"
#: 120-240 s: the later window of a run stopped part-way (every option is planned to 360 s)
WINDOWS = ((30.0, 60.0), (60.0, 120.0), (120.0, 240.0), (120.0, 360.0))
TIMES = (60.0, 120.0, 180.0, 240.0, 300.0, 360.0)


def _exe() -> str:
    return str(Path(sys.executable).with_name("taichi-seg"))


def _manifest(folder: Path) -> dict:
    return _load_json(folder / "manifest.json") or {}


def _launch(cmd: list[str], folder: Path, stop_at: float | None) -> int:
    """Run ``cmd``; with ``stop_at``, interrupt it (SIGINT: checkpoint, exit 130) once the run's
    manifest says it has passed ``stop_at`` simulated seconds."""
    proc = subprocess.Popen(cmd)
    try:
        while proc.poll() is None:
            time.sleep(10)
            if stop_at is not None and (_manifest(folder).get("progress_time") or 0.0) >= stop_at:
                proc.send_signal(signal.SIGINT)
                return proc.wait()
    except KeyboardInterrupt:  # Ctrl-C reaches the run too (one process group): let it checkpoint
        if proc.poll() is None:
            proc.send_signal(signal.SIGINT)
        proc.wait()
        raise
    return proc.returncode


def cmd_run(args) -> None:
    out = Path(args.out)
    (out / "runs").mkdir(parents=True, exist_ok=True)
    only = args.only.split(",") if args.only else list(OPTIONS)
    for name in only:
        scenario, sets, _ = OPTIONS[name]
        folder = out / "runs" / name
        man = _manifest(folder)
        if man.get("status") == "completed" or (args.stop_at and (man.get("progress_time") or 0) >= args.stop_at):
            continue
        if folder.exists():
            cmd = [_exe(), "resume", str(folder), "--quiet"]
        else:
            cmd = [_exe(), "run", scenario, "--replicas", str(SEEDS), "--seed", str(FIRST_SEED.get(name, 0)), "--threads", "1",
                   "--profile", "fast", "--seconds", str(SECONDS), "--snapshot-times", SNAPSHOT_TIMES,
                   "--out", str(folder), "--quiet"]
            for s in sets:
                cmd += ["--set", s]
        t0, stopped = time.time(), False
        try:
            rc = _launch(cmd, folder, args.stop_at)
        except KeyboardInterrupt:  # logged like any launch (its wall counts), then no further option
            rc, stopped = 130, True
        man = _manifest(folder)
        with (out / "runs.log").open("a") as fh:
            fh.write(json.dumps({"option": name, "cmd": cmd, "rc": rc, "wall_s": round(time.time() - t0, 1),
                                 "progress_time": man.get("progress_time"),
                                 "at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}) + "\n")
        if stopped:
            print(f"rank.py: stopped during {name} (checkpointed; `run` again goes on)", file=sys.stderr)
            raise SystemExit(130)


def _walls(out: Path) -> dict:
    """option -> [wall seconds, simulated seconds reached] summed over its launches (runs.log)."""
    walls: dict = {}
    log = out / "runs.log"
    for line in log.read_text().splitlines() if log.exists() else []:
        e = json.loads(line)
        w = walls.setdefault(e["option"], [0.0, 0.0])
        w[0] += e["wall_s"]
        w[1] = max(w[1], e.get("progress_time") or 0.0)
    return walls


def _nearest(times, t: float) -> int:
    """The index of the snapshot nearest ``t``."""
    return min(range(len(times)), key=lambda i: abs(times[i] - t))


def _seeds(v: dict, name: str = "") -> list:
    """A row's seeds: as its run recorded them, else ``FIRST_SEED`` (0) + replica."""
    return v.get("seeds") or [FIRST_SEED.get(name, 0) + r for r in range(len(v["mixing_by_replica"]))]


def option_row(folder: Path) -> dict:
    """Every C1 observable of one run folder (complete or stopped part-way)."""
    from summarize import c1_point

    v = c1_point(folder, WINDOWS)
    t = v["times"]
    near = {tt: _nearest(t, tt) for tt in TIMES}
    v["mixing_at"] = {f"{tt:g}": v["mixing_series"][i] for tt, i in near.items() if abs(t[i] - tt) < 1.0}
    v["reached"] = max(t)
    v["seeds"] = _manifest(folder).get("seeds")  # replica r's seed, as the run recorded it
    return v


def mixing_time(folder: Path, target: float = 0.9) -> list[dict]:
    """Per replica, when the mixing index would reach ``target``, extrapolated from the run's
    mixing-index series (analysis.json): a straight line through every snapshot from 120 s on, and
    the slope of the last 300 s carried on from the last snapshot [min]."""
    import numpy as np

    m = json.loads((folder / "analysis.json").read_text())["mixing"]
    t, mix = np.asarray(m["times"], float), np.asarray(m["mixing_index"], float)
    out = []
    for r, y in enumerate(mix):
        late = t >= t[-1] - 300.0 - 1e-6
        s_late = (y[late][-1] - y[late][0]) / (t[late][-1] - t[late][0])
        out.append({"replica": r, "at_end": float(y[-1]), "t_end_min": float(t[-1] / 60),
                    "linear_fit_min": line_to(t, y, target),
                    "last_300s_slope": float(s_late),
                    "last_slope_min": float((t[-1] + (target - y[-1]) / s_late) / 60) if s_late > 0 else math.inf})
    return out


def pooled(a: dict, b: dict, n_a: int = SEEDS, n_b: int = SEEDS) -> dict:
    """One row over the seeds of two rows of the same physics (the base at seeds 0-1 and at 2-3;
    pooled again with a third pair, and so on):
    every (mean, se) both rows hold becomes the mean and se over all n_a + n_b seeds, exactly
    (sample variance from each group's se and the groups' means); the mixing index at each time
    is the seeds' mean."""
    out = {}
    for key, x in a.items():
        y = b.get(key)
        if not (isinstance(x, (list, tuple)) and isinstance(y, (list, tuple)) and len(x) == len(y) == 2
                and all(isinstance(v, (int, float)) for v in (*x, *y))):
            continue
        (ma, sa), (mb, sb) = x, y
        if not all(math.isfinite(v) for v in (ma, sa, mb, sb)):
            continue
        n = n_a + n_b
        m = (n_a * ma + n_b * mb) / n
        ss = (n_a - 1) * n_a * sa ** 2 + (n_b - 1) * n_b * sb ** 2 + n_a * n_b / n * (ma - mb) ** 2
        out[key] = (m, math.sqrt(ss / (n - 1) / n))
    out["mixing_at"] = {t: (n_a * a["mixing_at"][t] + n_b * b["mixing_at"][t]) / (n_a + n_b)
                        for t in a.get("mixing_at", {}) if t in b.get("mixing_at", {})}
    out["reached"] = min(a["reached"], b["reached"])
    return out


def line_to(times, mixing, target: float = 0.9, start: float = 120.0, until: float = math.inf) -> float:
    """When a straight line through one seed's mixing index over [start, until] reaches ``target``
    [min] (inf if it does not rise)."""
    import numpy as np

    t, y = np.asarray(times, float), np.asarray(mixing, float)
    sel = (t >= start - 1e-6) & (t <= until + 1e-6)
    slope, icpt = np.polyfit(t[sel], y[sel], 1)
    return float((target - icpt) / slope / 60) if slope > 0 else math.inf


def seed_rows(rows: dict) -> list[dict]:
    """The ideal plate seed by seed (base, base-s2, base-s4): the mixing index at 240 and 360 s,
    and when the line through 120-360 s reaches 0.9 [min]; for a seed run further (the base's
    960 s), the line through all of it from 120 s as well."""
    out = []
    for name in ("base", *BASE_SEEDS):
        v = rows.get(name)
        if not v or v["reached"] < SECONDS - 1.0:
            continue
        t = v["times"]
        i240, i360 = _nearest(t, 240.0), _nearest(t, SECONDS)
        for seed, y in zip(_seeds(v, name), v["mixing_by_replica"]):
            e = {"row": name, "seed": seed, "mixing_240": y[i240],
                 "mixing_360": y[i360], "line_120_360_min": line_to(t, y, until=SECONDS)}
            if t[-1] > SECONDS + 1.0:
                e |= {"t_end": t[-1], "mixing_end": y[-1], "line_120_end_min": line_to(t, y)}
            out.append(e)
    return out


def by_seed(v: dict, name: str = "") -> dict | None:
    """One row's seeds, each seed's mixing index at 360 s and its slope over 120-360 s [1/s]
    (None for a row without per-seed series or not yet at 360 s)."""
    if "mixing_by_replica" not in v or not v["mixing_by_replica"] or v["reached"] < SECONDS - 1.0:
        return None
    t = v["times"]
    i, j = _nearest(t, SECONDS), _nearest(t, 120.0)
    ys = v["mixing_by_replica"]
    return {"seeds": _seeds(v, name), "mixing_360": [y[i] for y in ys], "slope_120_360": [(y[i] - y[j]) / (t[i] - t[j]) for y in ys]}


def _fmt(ms, digits=2) -> str:
    """mean ± se (summarize's format), "–" where the value is missing."""
    return fmt_mean_se(ms if ms is not None else (math.nan, math.nan), digits)


def cmd_table(args) -> None:
    out, res = Path(args.out), Path(args.results)
    res.mkdir(parents=True, exist_ok=True)
    folders = {"base": Path(args.base)}
    # an option enters once its run has passed the first window (a run stopped part-way is resumable)
    folders.update({n: out / "runs" / n for n in OPTIONS
                    if (_manifest(out / "runs" / n).get("progress_time") or 0.0) >= WINDOWS[0][1]})
    folders.update(dict((k, Path(v)) for k, v in (e.split("=", 1) for e in args.extra)))
    walls = _walls(out)
    rows = {}
    for name, folder in folders.items():
        v = option_row(folder)
        man = _manifest(folder)
        v["wall_s"], v["status"] = walls.get(name, [man.get("wall_seconds"), None])[0], man.get("status")
        v["overrides"] = OPTIONS.get(name, (None, [], ""))[1]
        v["what"] = OPTIONS[name][2] if name in OPTIONS else OTHERS.get(name, "")
        rows[name] = {k: x for k, x in v.items() if not k.endswith("_series")} | {"mixing_series": v["mixing_series"]}
    extra = [n for n in BASE_SEEDS if n in rows and rows[n]["reached"] >= SECONDS - 1.0]
    if extra:  # the ideal plate over all its seeds (the pairs run to 360 s)
        pool, n_pool = rows["base"], SEEDS
        for n in extra:
            pool, n_pool = pooled(pool, rows[n], n_pool, SEEDS), n_pool + SEEDS
        rows[f"base-{n_pool}seeds"] = pool | {
            "wall_s": None, "status": None, "overrides": [], "mixing_series": [],
            "what": "the base (seeds 0-1) and " + ", ".join(extra) + f" together: {n_pool} seeds"}
    base = rows["base"]

    def rel(v, key):
        a, b = v.get(key), base.get(key)
        if not a or not b or not math.isfinite(a[0]) or not b[0]:
            return math.nan
        return a[0] / b[0] - 1.0

    for v in rows.values():
        v["rel_msd_30_120"] = rel(v, "msd_rate_30_60"), rel(v, "msd_rate_60_120")
        ok = [x for x in v["rel_msd_30_120"] if math.isfinite(x)]
        v["rank_key"] = sum(ok) / len(ok) if ok else math.nan
    bases = [n for n in rows if n == "base" or n.startswith("base-")]  # first, then the options by rank
    order = bases + sorted((n for n in rows if n not in bases),
                           key=lambda n: -(rows[n]["rank_key"] if math.isfinite(rows[n]["rank_key"]) else -9))
    mix_time = mixing_time(folders["base"])
    seeds = seed_rows(rows)
    (res / "summary.json").write_text(json.dumps({"rows": rows, "order": order, "windows": WINDOWS,
                                                   "snapshot_times": SNAPSHOT_TIMES, "base_mixing_time_0.9": mix_time,
                                                   "ideal_plate_by_seed": seeds},
                                                  indent=1, default=float) + "\n")
    head = ["option", "reached [s]"]
    for a, b in WINDOWS:
        head += [f"MSD rate {a:g}-{b:g} s [d²/s]", f"mixing slope {a:g}-{b:g} s [1/s]"]
    head += ["bond decay time 120-360 s [s]", "MSD rate vs base (30-60 / 60-120)", "KE 30-60 s [m g d]", "mixing index at 60 / 120 / 240 / 360 s", "wall [min]"]
    lines = ["| " + " | ".join(head) + " |", "|---" * len(head) + "|"]
    for n in order:
        v = rows[n]
        cells = [n, f"{v['reached']:.0f}"]
        for a, b in WINDOWS:
            key = f"{int(a)}_{int(b)}"
            cells += [_fmt(v.get(f"msd_rate_{key}")), _fmt(v.get(f"mixing_slope_{key}"))]
        cells.append(_fmt(v.get("bond_tau_120_360"), 3))
        r = v["rel_msd_30_120"]
        cells.append(" / ".join("–" if not math.isfinite(x) else f"{x:+.0%}" for x in r))
        cells.append(_fmt(v.get("ke_cycle"), 3))
        cells.append(" / ".join(f"{v['mixing_at'][t]:.3f}" if t in v["mixing_at"] else "–" for t in ("60", "120", "240", "360")))
        cells.append("–" if not v["wall_s"] else f"{v['wall_s'] / 60:.0f}")
        lines.append("| " + " | ".join(cells) + " |")
    lines += ["", "The base's mixing time (mixing index 0.9), extrapolated from its 960 s (`mixing_time`):", "",
              "| seed | mixing index at the end | line through 120-960 s reaches 0.9 at | last 300 s slope [1/s] | "
              "that slope reaches 0.9 at |", "|---|---|---|---|---|"]
    for e in mix_time:
        lines.append(f"| {e['replica']} | {e['at_end']:.3f} at {e['t_end_min']:.0f} min | {e['linear_fit_min']:.0f} min | "
                     f"{e['last_300s_slope']:.2g} | {e['last_slope_min']:.0f} min |")
    longer = [e for e in seeds if "t_end" in e]
    guide = "" if not longer else (
        "; the line's time from 360 s of data is a rough guide: for seeds "
        + " and ".join(str(e["seed"]) for e in longer) + " it gives "
        + " and ".join(f"{e['line_120_360_min']:.0f}" for e in longer) + " min where their "
        + f"{longer[0]['t_end']:.0f} s give " + " and ".join(f"{e['line_120_end_min']:.0f}" for e in longer) + " min")
    lines += ["", f"The ideal plate seed by seed (`seed_rows`{guide}):", "",
              "| row | seed | mixing index at 240 / 360 s | line through 120-360 s reaches 0.9 at | "
              "mixing index at the end | line through 120 s-end reaches 0.9 at |", "|---|---|---|---|---|---|"]
    for e in seeds:
        end = (f"{e['mixing_end']:.3f} at {e['t_end'] / 60:.0f} min", f"{e['line_120_end_min']:.0f} min") \
            if "t_end" in e else ("–", "–")
        lines.append(f"| {e['row']} | {e['seed']} | {e['mixing_240']:.3f} / {e['mixing_360']:.3f} | "
                     f"{e['line_120_360_min']:.0f} min | {end[0]} | {end[1]} |")
    lines += ["", "Every row run to 360 s, seed by seed (`by_seed`): the mixing index at 360 s and its slope over 120-360 s.", "",
              "| row | seeds | mixing index at 360 s | mixing slope 120-360 s [1e-4/s] |", "|---|---|---|---|"]
    for n in order:
        e = by_seed(rows[n], n)
        if e:
            lines.append(f"| {n} | {', '.join(map(str, e['seeds']))} | {' / '.join(f'{x:.3f}' for x in e['mixing_360'])} | "
                         f"{' / '.join(f'{1e4 * x:.1f}' for x in e['slope_120_360'])} |")
    (res / "table.md").write_text("\n".join(lines) + "\n")
    _figure(rows, order, res)
    print("\n".join(lines))


def _figure(rows: dict, order: list, res: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3.8))
    for j, (key, label) in enumerate((("msd_rate", "relative-MSD rate [d²/s]"), ("mixing_slope", "mixing-index slope [1/s]"))):
        ax = axes[j]
        for k, (a, b) in enumerate(WINDOWS):
            w = f"{int(a)}_{int(b)}"
            xs, ys, es = [], [], []
            for i, n in enumerate(order):
                v = rows[n].get(f"{key}_{w}")
                if v and math.isfinite(v[0]):
                    xs.append(i + 0.18 * (k - 1.5))
                    ys.append(v[0])
                    es.append(v[1] if math.isfinite(v[1]) else 0.0)
            ax.errorbar(xs, ys, yerr=es, fmt="o", ms=4, capsize=2, label=f"{a:g}-{b:g} s")
        pooled_base = [n for n in order if n.startswith("base-") and n.endswith("seeds")]
        ref = pooled_base[0] if pooled_base else "base"  # the ideal plate over all its seeds: 120-360 s
        band = rows[ref].get(f"{key}_120_360")
        if band and math.isfinite(band[0]):
            err = band[1] if math.isfinite(band[1]) else 0.0
            ax.axhspan(band[0] - err, band[0] + err, color="C3", alpha=0.12, lw=0)
            ax.axhline(band[0], color="C3", lw=0.8, ls="--", label=f"{ref} 120-360 s ± se")
        ax.set_xticks(range(len(order)), order, rotation=45, ha="right")
        ax.set_ylabel(label)
        ax.legend(fontsize=7)
    fig.suptitle("C1 (1000 + 1000, flat plate, Gamma 0.130, profile fast, seeds 0-1; base-s2, -s4: 2-3, 4-5): rates by option", fontsize=9)
    fig.tight_layout()
    fig.savefig(res / "fig_rates_by_option.png", dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    r = sub.add_parser("run")
    r.add_argument("--out", required=True)
    r.add_argument("--only", default="", help="options to run, comma-separated (default: all, in order)")
    r.add_argument("--stop-at", type=float, default=None, help="stop each run once past this simulated time [s]")
    t = sub.add_parser("table")
    t.add_argument("--out", required=True)
    t.add_argument("--base", required=True, help="the base run folder (the gallery's C1 run)")
    t.add_argument("--extra", action="append", default=[], metavar="NAME=FOLDER",
                   help="another run at the same numerics and seeds (e.g. disordered=wip/c1-disordered)")
    t.add_argument("--results", required=True)
    args = ap.parse_args(argv)
    cmd_run(args) if args.cmd == "run" else cmd_table(args)
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
