"""Cross-validation against LAMMPS: every case in both codes, printed as ours / LAMMPS / analytic.

    python benchmarks/lammps/compare.py                    # all cases, C1 tray 4000 steps
    python benchmarks/lammps/compare.py --no-tray          # single spheres and pairs only (~40 s)
    python benchmarks/lammps/compare.py --codes lammps     # LAMMPS against the analytic values only

Cases and tolerances: taichi_seg/interop/crosscheck.py; the parameter mapping and its limits:
taichi_seg/interop/lammps.py and benchmarks/lammps/README.md. Writes JSON (rows, C1 per-frame
statistics, versions) to benchmarks/results/lammps_compare.json unless --out says otherwise.
Exit status 1 if a row is outside its tolerance.
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import time
from pathlib import Path

from taichi_seg.interop import crosscheck as C
from taichi_seg.interop import lammps as L

ROOT = Path(__file__).resolve().parents[2]


def _fmt(v) -> str:
    return "-" if v is None else f"{v:.7g}"


def _tol(r) -> str:
    """The tolerance column: ``|ours - LAMMPS| <= tol``, or ``>= min_diff`` for a row that must differ."""
    return f"{r.tol:.2g}" if r.min_diff is None else f">= {r.min_diff:.2g}"


def print_table(rows, out=sys.stdout) -> None:
    """Rows as a Markdown table."""
    print("| case | quantity | unit | ours | LAMMPS | analytic | ours-LAMMPS | tol | ok |", file=out)
    print("|---|---|---|---|---|---|---|---|---|", file=out)
    for r in rows:
        diff = "-" if r.ours is None or r.lammps is None else f"{r.ours - r.lammps:.2e}"
        print(f"| {r.case} | {r.quantity} | {r.unit} | {_fmt(r.ours)} | {_fmt(r.lammps)} | {_fmt(r.analytic)} "
              f"| {diff} | {_tol(r)} | {'yes' if r.ok() else 'NO'} |", file=out)


def lammps_version() -> str:
    exe = L.lammps_executable()
    if not exe:
        return "not installed"
    text = subprocess.run([exe, "-h"], capture_output=True, text=True).stdout
    return next((ln.strip() for ln in text.splitlines() if "Large-scale" in ln), "unknown")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--codes", default="ours,lammps", help="comma list from: ours, lammps")
    ap.add_argument("--no-tray", action="store_true", help="skip the 2000-sphere C1 tray")
    ap.add_argument("--tray-steps", type=int, default=4000, help="C1 tray steps (default 4000)")
    ap.add_argument("--out", default=str(ROOT / "benchmarks/results/lammps_compare.json"))
    args = ap.parse_args(argv)
    codes = tuple(c.strip() for c in args.codes.split(",") if c.strip())
    if "lammps" in codes and L.lammps_executable() is None:
        print("lmp not found: run benchmarks/lammps/install.sh", file=sys.stderr)
        return 2
    rows, timing, tray = [], {}, {}
    cases = [(fn.__name__, fn) for fn in C.SMALL_CASES]
    cases.insert(1, ("rolling_deceleration_deceleration_convention",
                     lambda codes: C.rolling_deceleration(codes, convention="deceleration")))
    for name, fn in cases:
        t0 = time.perf_counter()
        rows += fn(codes=codes)
        timing[name] = time.perf_counter() - t0
        print(f"# {name}: {timing[name]:.1f} s", file=sys.stderr)
    if not args.no_tray:
        for label, nu, nu_w in (("c1_tray", "mean", "species"), ("c1_tray_no_tangential", 0.0, 0.0)):
            t0 = time.perf_counter()
            r, stats = C.c1_tray(codes, n_steps=args.tray_steps, sphere_friction=nu, wall_friction=nu_w)
            rows += r
            tray[label] = stats
            timing[label] = time.perf_counter() - t0
            print(f"# {label}: {timing[label]:.1f} s", file=sys.stderr)
    print_table(rows)
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    try:
        rev = subprocess.run(["git", "rev-parse", "HEAD"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
    except OSError:
        rev = ""
    out.write_text(json.dumps({
        "rows": [r.as_dict() for r in rows], "c1_tray": tray, "seconds": timing, "codes": list(codes),
        "tray_steps": None if args.no_tray else args.tray_steps, "lammps": lammps_version(),
        "python": platform.python_version(), "git_revision": rev,
    }, indent=1))
    print(f"wrote {out}", file=sys.stderr)
    return 0 if all(r.ok() for r in rows) else 1


if __name__ == "__main__":
    sys.exit(main())
