"""Compare C1 from the lattice start (scenario c1) with C1 from a disordered dense start
(scenario c1-disordered): mixing index, order, bonds kept and relative MSD at the snapshot times
both runs have. Reads each run folder's analysis.json (`taichi-seg analyze`), writes tables.md,
fig_c1_starts.png and summary.json into --out, and copies each run's manifest and analysis.json.
The share of the relative MSD carried by the blocks' mean displacements (``coherent_share``) is computed here from
each run's snapshots.npz, which is copied beside (positions as float32, NAME-snapshots.npz).

    python docs/results/c1-start/compare.py --run lattice=RUN_DIR --run disordered=RUN_DIR \
        --out docs/results/c1-start
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import numpy as np

from taichi_seg.analysis.plots import new_figure, replica_mean_std, save_figure
from taichi_seg.runfolder import jsonable

KEYS = (("mixing index", "mixing_index", ".3f"), ("psi6 local", "psi6_local", ".2f"),
        ("psi6 global", "psi6_global", ".2f"), ("defects", "defect_fraction", ".3f"),
        ("bonds kept", "bonds_kept", ".3f"), ("interface width [d]", "interface_width", ".1f"),
        ("light far left", "light_far_left", ".2f"), ("dark far right", "dark_far_right", ".2f"),
        ("relative MSD light [d²]", "msd_relative_light", ".0f"),
        ("relative MSD dark [d²]", "msd_relative_dark", ".0f"),
        ("share of the relative MSD in block motion (8 x 3 blocks)", "coherent_share", ".2f"))


def _series(an: dict) -> tuple[np.ndarray, dict]:
    """Snapshot times and (R, T) arrays of every key, on the structure's time axis."""
    st, mix = an.get("structure"), an.get("mixing")
    if not st or not mix:
        raise SystemExit(f"{an.get('run')}: analysis.json has no C1 structure (run `taichi-seg analyze` on it)")
    t = np.asarray(st["times"], float)
    out = {k: np.asarray(st[k], float) for _, k, _ in KEYS if k in st}
    tm = np.asarray(mix["times"], float)
    idx = np.asarray(mix["mixing_index"], float)
    at = [np.flatnonzero(np.abs(tm - ti) < 1e-6) for ti in t]        # the same snapshot, no interpolation
    out["mixing_index"] = np.array([[row[a[0]] if len(a) else np.nan for a in at] for row in idx])
    out["interface_state"] = np.asarray(st.get("interface_state") or [], object)
    if st.get("interface_levels") is not None:
        lev = np.asarray(st["interface_levels"], float)        # (R, T, 2): light far left, far right
        out["light_far_left"], out["dark_far_right"] = lev[..., 0], 1.0 - lev[..., 1]
    return t, out


def coherent_share(z: dict, cells=(8, 3)) -> np.ndarray:
    """(R, T) share of the relative MSD (from the first snapshot) carried by the mean displacement of
    the spheres that started in each of ``cells`` (nx, ny) blocks of the plate: 1 when every block
    moves as one, about n_blocks / N (24 / 2000 = 0.012) for independent random walks. It measures
    any displacement field smooth on the block scale (swirls, shear, blocks), not rigid blocks only.
    ``z``: the arrays of the run's snapshots.npz."""
    pos, spc = z["position"], z["species"]
    active = z["active"] if "active" in z else np.ones(spc.shape, bool)
    n_t, n_rep = pos.shape[:2]
    out = np.full((n_rep, n_t), np.nan)
    for r in range(n_rep):
        x0 = pos[0, r]
        lo, hi = x0.min(axis=0), x0.max(axis=0) + 1e-12
        cell = (np.clip(((x0 - lo) / (hi - lo) * cells).astype(int), 0, np.array(cells) - 1)
                @ np.array([1, cells[0]]))
        for i in range(1, n_t):
            ok = active[0, r] & active[i, r] & (spc[0, r] >= 0)
            dx = pos[i, r][ok] - x0[ok]
            dx -= dx.mean(axis=0)
            c = cell[ok]
            total = (dx ** 2).sum()
            if total <= 0:
                continue
            mean = np.stack([np.bincount(c, dx[:, k], minlength=cells[0] * cells[1]) for k in (0, 1)], axis=1)
            n = np.bincount(c, minlength=cells[0] * cells[1])
            out[r, i] = float(((mean ** 2).sum(axis=1) / np.maximum(n, 1)).sum() / total)
    return out


def _ms(v: np.ndarray, fmt: str) -> str:
    v = v[np.isfinite(v)]
    if not len(v):
        return "n/a"
    if len(v) == 1:
        return format(v[0], fmt)
    return f"{format(v.mean(), fmt)} ± {format(v.std(ddof=1), fmt)}"


def _rate(t: np.ndarray, v: np.ndarray, t_from: float) -> float:
    """Least-squares slope of the replica mean over t >= t_from [1/s]."""
    m = replica_mean_std(v)[0]
    ok = (t >= t_from) & np.isfinite(m)
    return float(np.polyfit(t[ok], m[ok], 1)[0]) if ok.sum() >= 2 else float("nan")


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", action="append", required=True, metavar="NAME=DIR")
    ap.add_argument("--out", required=True)
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    runs = {}
    for spec in args.run:
        name, _, path = spec.partition("=")
        folder = Path(path)
        an = json.loads((folder / "analysis.json").read_text())
        man = json.loads((folder / "manifest.json").read_text())
        t, series = _series(an)
        for f in ("analysis.json", "manifest.json"):
            shutil.copy2(folder / f, out / f"{name}-{f}")
        if (folder / "snapshots.npz").is_file():
            with np.load(folder / "snapshots.npz") as npz:
                z = {k: npz[k] for k in npz.files}
            series["coherent_share"] = coherent_share(z)
            keep = {k: z[k] for k in ("time", "step", "species", "active") if k in z}   # every snapshot, positions as float32
            np.savez_compressed(out / f"{name}-snapshots.npz", position=z["position"].astype(np.float32), **keep)
        runs[name] = (an, man, t, series)
    common = sorted(set.intersection(*(set(np.round(t, 3)) for *_, t, _ in runs.values())))
    if not common:
        raise SystemExit("the runs share no snapshot time")
    lines = ["| t [s] | start | " + " | ".join(label for label, _, _ in KEYS) + " |",
             "|---|---|" + "---|" * len(KEYS)]
    summary = {"runs": {}, "common_times": common}
    for tc in common:
        for name, (an, man, t, s) in runs.items():
            i = int(np.argmin(np.abs(t - tc)))
            def cell(k, f):
                if k not in s:
                    return "n/a"
                if k == "interface_width" and len(s["interface_state"]):
                    other = sorted({str(x) for x in s["interface_state"][:, i]} - {"fit"})
                    if other:   # a replica without a width: say why, beside the others' mean
                        text = _ms(s[k][:, i], f)
                        return " / ".join(other) if text == "n/a" else f"{text} ({', '.join(other)} in some)"
                return _ms(s[k][:, i], f)
            lines.append(f"| {tc:.0f} | {name} | " + " | ".join(cell(k, f) for _, k, f in KEYS) + " |")
    t_half = 0.5 * max(common)
    lines += ["", f"Rates over t >= {t_half:.0f} s (replica mean, least squares):", "",
              "| start | mixing index [1/s] | interface sigma² [d²/s] | relative MSD light / dark [d²/s] | seeds "
              "| seconds | wall [h] |",
              "|---|---|---|---|---|---|---|"]
    for name, (an, man, t, s) in runs.items():
        keep = t <= max(common) + 1e-6
        rate = {k: _rate(t[keep], s[k][:, keep], t_half) if k in s else float("nan")
                for k in ("mixing_index", "msd_relative_light", "msd_relative_dark")}
        rate["interface_sigma2"] = (_rate(t[keep], s["interface_width"][:, keep] ** 2, t_half)
                                    if "interface_width" in s else float("nan"))
        lines.append(f"| {name} | {rate['mixing_index']:.2e} | {rate['interface_sigma2']:.3f} | "
                     f"{rate['msd_relative_light']:.2f} / "
                     f"{rate['msd_relative_dark']:.2f} | {len(man.get('seeds') or [])} | {man.get('seconds')} | "
                     f"{float(man.get('wall_seconds') or 0) / 3600:.2f} |")
        summary["runs"][name] = {"scenario": man.get("scenario"), "seeds": man.get("seeds"),
                                 "git_revision": man.get("git_revision"), "status": man.get("status"),
                                 "numerics": man.get("numerics"), "wall_seconds": man.get("wall_seconds"),
                                 "rates": rate, "times": t, "series": s}
    (out / "tables.md").write_text("\n".join(lines) + "\n")
    (out / "summary.json").write_text(json.dumps(jsonable(summary), indent=1, allow_nan=False))

    fig, axes = new_figure(12.0, 6.0, nrows=2, ncols=3)
    panels = (("mixing_index", "mixing index"), ("interface_width", r"interface width $\sigma$ [$d$]"),
              ("psi6_local", r"local $|\psi_6|$"), ("bonds_kept", "bonds kept"),
              ("msd_relative_light", r"relative MSD light [$d^2$]"), ("defect_fraction", "defect fraction"))
    for (name, (an, man, t, s)), fmt in zip(runs.items(), ("o-", "s--")):
        for ax, (key, label) in zip(axes.flat, panels):
            if key not in s:
                continue
            mean, std = replica_mean_std(s[key])
            ax.errorbar(t, mean, yerr=std, fmt=fmt, ms=3, capsize=2, label=name)
            ax.set_xlabel("t [s]")
            ax.set_ylabel(label)
    axes[0, 0].axhline(1.0, color="tab:red", ls=":", lw=1)
    for ax in axes.flat:
        ax.legend(fontsize=8, frameon=False)
    save_figure(fig, out / "fig_c1_starts", ("png",))
    print((out / "tables.md").read_text())


if __name__ == "__main__":
    main()
