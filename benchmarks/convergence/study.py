"""Numerics convergence study (issue 13 item 1): k in {1e3, 3e3, 1e4} m g/d by dt in {t_c/50, /30, /20}.

Three parts, each resumable, then a summary:

    python benchmarks/convergence/study.py analytic  --out DIR   # MODEL.md 11 cases, minutes
    python benchmarks/convergence/study.py runs c2   --out DIR   # C2, 4 seeds, 300 s per combination
    python benchmarks/convergence/study.py runs c1   --out DIR   # C1 (2000 spheres), 2 seeds, 60 s
    python benchmarks/convergence/study.py summarize --out DIR --results docs/results/numerics-convergence

``runs`` drives ``taichi-seg run`` (one checkpointed run folder per combination, DIR/runs/<sys>-k<k>-dt<div>)
and ``taichi-seg resume`` for a folder left incomplete, so a cut-off study continues where it stopped.
The reference is k = 1e4 m g/d, dt = t_c/50 (numerics profile "reference"). Agreement test
(``summarize``): for every observable, |mean - mean_ref| <= 2 sqrt(se^2 + se_ref^2) (se: standard
error over seeds), i.e. the difference is within about two standard errors of seed noise; analytic
cases are compared with the closed forms of MODEL.md section 11 instead.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from taichi_seg.params import GRAVITY

K_MGD = (1.0e3, 3.0e3, 1.0e4, 3.0e4, 1.0e5)  #: stiffness in m g / d
DIVISORS = (50.0, 30.0, 20.0, 15.0, 10.0)  #: dt = t_c / divisor
REFERENCE = (1.0e4, 50.0)
#: run order: the reference, then the cheap points (k = 3e3 at t_c/20 first: C1 trips the overlap
#: guard at k = 1e3 m g/d, so the fast profile's candidates are the k = 3e3 points), the rest last
ORDER = [(1.0e4, 50.0), (3.0e3, 20.0), (1.0e3, 30.0), (1.0e3, 20.0), (3.0e3, 30.0), (1.0e3, 50.0),
         (3.0e3, 50.0), (1.0e4, 30.0), (1.0e4, 20.0),
         # issue 20: both edges of the grid, stiffer than the reference and coarser than t_c/20
         (1.0e5, 20.0), (3.0e4, 20.0), (1.0e4, 15.0), (1.0e4, 10.0)]
SYSTEMS = {
    # scenario, replicas, seconds, extra CLI arguments
    "c2": ("c2", 4, 300.0, []),
    "c1": ("c1", 2, 60.0, []),  # a snapshot every 5 s up to the driven time (``--seconds``)
}


def numerics(k_mgd: float, divisor: float, config: str = "c2") -> tuple[float, float]:
    """(k [N/m], dt [s]) of one grid point, resolved exactly as the numerics profiles do."""
    import taichi_seg as ts

    ref = ts.load_params(config, {})
    k = ref.stiffness * k_mgd / REFERENCE[0]
    p = ts.load_params(config, {"contact.stiffness": k})
    return k, p.collision_time / divisor


#: T1 (MODEL.md §11): a sphere sliding at T1_V0 [m/s] with mu_k = T1_MU_K starts rolling after T1_STAR [s]
T1_MU_K, T1_V0 = 0.10, 0.10
T1_STAR = 2 * T1_V0 / (7 * T1_MU_K * GRAVITY)  # 2 v0 / (7 mu_k g)


def tag(k_mgd: float, divisor: float) -> str:
    return f"k{k_mgd:.0e}-dt{int(divisor)}".replace("+0", "")


# ---------------------------------------------------------------------------------------------
# analytic cases (MODEL.md section 11)
# ---------------------------------------------------------------------------------------------
def _analytic_point(k_mgd: float, divisor: float) -> dict:
    sys.path.insert(0, str(Path(__file__).resolve().parents[2] / "tests"))
    import taichi_seg as ts
    from engine_helpers import flat, frictionless, impact_parameter_sweep, pair, rolling_spin, single

    k, _ = numerics(k_mgd, divisor, "c1")

    def with_numerics(over):
        o = dict(over)
        o["contact.stiffness"] = k
        p = ts.load_params("c1", {"drive.amplitude": 0.0, **o})
        o["numerics.dt"] = p.collision_time / divisor
        return o

    d = 4.05e-3
    out = {"k_mgd": k_mgd, "divisor": divisor, "stiffness": k}

    def run_apart(sim, max_steps=5000):
        gap = lambda: np.linalg.norm(np.subtract(*sim.snapshot().position[0]))  # noqa: E731
        n = 0
        while gap() >= d and n < max_steps:
            sim.step(1)
            n += 1
        while gap() < d and n < max_steps:
            sim.step(1)
            n += 1

    # T6: head-on pair, frictionless substrate
    e = 0.9
    p = frictionless(with_numerics({"contact.restitution": e}))
    out["dt"] = p.dt
    v = 0.05
    sim = pair(p, (0.1 - 0.5 * d - 1e-6, 0.05), (0.1 + 0.5 * d + 1e-6, 0.05), (v, 0.0), (-v, 0.0))
    run_apart(sim)
    vel = sim.snapshot().velocity[0]
    out["T6_restitution_rel_err"] = (-(vel[0, 0] - vel[1, 0]) / (2 * v)) / e - 1.0

    # T7: rolling sphere V into a resting one, head-on (e = 0.9)
    big_v = 0.10
    p = flat(with_numerics({"species.smooth.mu_r": 0.0, "contact.restitution": e}))
    r = p.spheres.radius
    sim = pair(p, (0.1 - d - 1e-5, 0.05), (0.1, 0.05), (big_v, 0.0), (0.0, 0.0),
               w1=rolling_spin((big_v, 0.0), r), rolling=(True, True))
    e0 = sim.snapshot().kinetic[0]
    sim.run(0.15)
    s = sim.snapshot()
    v1, v2 = s.velocity[0, :, 0]
    out["T7_v1_err_over_V"] = (v1 - (2 + 2.5 * (1 - e)) * big_v / 7) / big_v
    out["T7_v2_err_over_V"] = (v2 - 2.5 * (1 + e) * big_v / 7) / big_v
    out["T7_ke_kept"] = s.kinetic[0] / e0  # analytic 0.564

    # T8: rolling sphere into a wall, head-on
    length = p.box.length
    sim = single(p, (length - r - 1e-5, 0.05), v=(big_v, 0.0), w=rolling_spin((big_v, 0.0), r), rolling=True)
    sim.run(0.15)
    out["T8_vf_err_over_V"] = (sim.snapshot().velocity[0, 0, 0] - (2 - 5 * e) * big_v / 7) / big_v

    # T10: T7 averaged over the impact parameter (24 replicas, midpoint rule)
    p = flat(with_numerics({"species.smooth.mu_r": 0.0, "contact.sphere_friction": 0.0}))
    sim = impact_parameter_sweep(p, 24, big_v)
    e0 = sim.snapshot().kinetic
    sim.run(0.2)
    s = sim.snapshot()
    sliding, inelastic = s.dissipation["substrate"].sum(), s.dissipation["normal"].sum()
    out["T10_sliding_over_inelastic"] = sliding / inelastic  # analytic 5.4
    out["T10_total_loss"] = (sliding + inelastic) / e0.sum()  # analytic 0.29

    # T1: slide to roll at 5/7, t* = 2 v0 / (7 mu_k g)
    mu_k, v0 = T1_MU_K, T1_V0
    p = flat(with_numerics({"species.smooth.mu_k": mu_k, "species.smooth.mu_r": 0.0}))
    sim = single(p, (0.05, 0.05), v=(v0, 0.0))
    steps = 0
    while not sim.snapshot().rolling[0, 0] and steps < 10**6:
        sim.step(1)
        steps += 1
    out["T1_tstar_rel_err"] = steps * p.dt / T1_STAR - 1.0
    out["T1_vf_rel_err"] = sim.snapshot().velocity[0, 0, 0] / (5 / 7 * v0) - 1.0

    # T3: the 2/7 plate rule at Gamma = 0.13 (drift of v + 5/7 V_s over 1.5 s, relative to A omega)
    p = ts.load_params("c1", with_numerics(
        {"drive.amplitude": 0.018, "species.smooth.mu_s": 0.33, "species.smooth.mu_r": 0.0}))
    sim = single(p, (0.1, 0.05), rolling=True)
    a_om = p.drive.amplitude * p.drive.omega
    drift = []

    def obs(sm):
        sn = sm.snapshot()
        drift.append(abs(sn.velocity[0, 0, 0] + 5 / 7 * a_om * math.cos(p.drive.omega * sn.time) - 5 / 7 * a_om))

    sim.run(1.5, callback=obs, every=0.01)
    out["T3_drift_over_A_omega"] = max(drift) / a_om
    return out


def cmd_analytic(args) -> None:

    from taichi_seg import runtime

    runtime.ensure("cpu", "f64", threads=1)
    path = Path(args.out) / "analytic.json"
    rows = json.loads(path.read_text()) if path.exists() else []
    done = {(r["k_mgd"], r["divisor"]) for r in rows}
    for kd in ORDER:
        if kd in done:
            continue
        t0 = time.time()
        row = _analytic_point(*kd)
        row["wall_s"] = time.time() - t0
        rows.append(row)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(json.dumps(rows, indent=1))
        print(f"analytic {tag(*kd)}: {row['wall_s']:.0f} s", flush=True)


# ---------------------------------------------------------------------------------------------
# full-system runs through the CLI
# ---------------------------------------------------------------------------------------------
def _status(folder: Path) -> str | None:
    try:
        return json.loads((folder / "manifest.json").read_text()).get("status")
    except (OSError, ValueError):
        return None


def cmd_runs(args) -> None:
    scenario, reps, seconds, extra = SYSTEMS[args.system]
    seconds = args.seconds or seconds
    exe = str(Path(sys.executable).with_name("taichi-seg"))
    log = Path(args.out) / f"runs-{args.system}.log"
    log.parent.mkdir(parents=True, exist_ok=True)
    only = {tuple(map(float, s.split(":"))) for s in args.only.split(",")} if args.only else None
    for kd in ORDER:
        if only and kd not in only:
            continue
        folder = Path(args.out) / "runs" / f"{args.system}-{tag(*kd)}"
        st = _status(folder)
        if st == "completed":
            continue
        if folder.exists():
            cmd = [exe, "resume", str(folder), "--quiet"]
        else:
            k, dt = numerics(*kd, scenario)
            if args.system == "c1":
                extra = ["--snapshot-times", ",".join(str(t) for t in range(0, int(seconds) + 1, 5))]
            cmd = [exe, "run", scenario, "--replicas", str(reps), "--seconds", str(seconds), "--seed", "0",
                   "--threads", "1", "--set", f"contact.stiffness={k!r}", "--set", f"numerics.dt={dt!r}",
                   "--out", str(folder), "--quiet", *extra]
        t0 = time.time()
        rc = subprocess.call(cmd)
        with log.open("a") as fh:
            fh.write(json.dumps({"tag": tag(*kd), "cmd": cmd, "rc": rc, "wall_s": time.time() - t0,
                                 "at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}) + "\n")
        if rc == 0:
            subprocess.call([exe, "analyze", str(folder)], stdout=subprocess.DEVNULL)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = ap.add_subparsers(dest="cmd", required=True)
    a = sub.add_parser("analytic")
    a.add_argument("--out", required=True)
    r = sub.add_parser("runs")
    r.add_argument("system", choices=sorted(SYSTEMS))
    r.add_argument("--out", required=True)
    r.add_argument("--seconds", type=float, default=None, help="override the driven time (testing)")
    r.add_argument("--only", default="", help="k_mgd:divisor,... to run only these points")
    s = sub.add_parser("summarize")
    s.add_argument("--out", required=True)
    s.add_argument("--results", required=True)
    s.add_argument("--extend", action="append", default=[], metavar="TAG=FOLDER",
                   help="a longer C1 run of point TAG (same numerics and seeds) for the 60-120 s rates")
    s.add_argument("--partial", action="store_true",
                   help="include C1 runs stopped part-way that have passed 60 s (their rows say how far)")
    args = ap.parse_args(argv)
    if args.cmd == "analytic":
        cmd_analytic(args)
    elif args.cmd == "runs":
        cmd_runs(args)
    else:
        from summarize import summarize

        summarize(Path(args.out), Path(args.results), dict(e.split("=", 1) for e in args.extend), args.partial)
    return 0


if __name__ == "__main__":
    os.environ.setdefault("PYTHONUNBUFFERED", "1")
    sys.exit(main())
