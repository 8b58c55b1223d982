"""Figures of a sweep: a heat map of the segregation index, and escape curves of a few points.

Both take the sweep folder, its :class:`~taichi_seg.sweep.core.Plan` and the table rows, write
PNGs into the folder and return their paths (None when the sweep has nothing to show).
"""

from __future__ import annotations

import itertools
import math
from pathlib import Path

import numpy as np

from ..analysis.escape import PAPER, escape_curve
from ..analysis.plots import CURVE_COLOURS, new_figure, save_figure

_LABELS = {"drive.amplitude": "A [m]", "drive.gamma": r"$\Gamma$", "drive.frequency": "f [Hz]"}


def _label(key: str) -> str:
    return _LABELS.get(key, key)


def _numeric_axes(plan, rows):
    out = []
    for k in plan.axis_keys:
        vals = sorted({r[k] for r in rows if isinstance(r.get(k), (int, float)) and not isinstance(r.get(k), bool)})
        if len(vals) > 1:
            out.append((k, vals))
    return out


def heatmap(folder, plan, rows, stem: str = "fig_heatmap") -> Path | None:
    """S_mean over the first two multi-valued numeric swept keys; one panel per value of the rest."""
    axes = _numeric_axes(plan, rows)
    if len(axes) < 2 or not rows:
        return None
    (kx, xs), (ky, ys) = axes[0], axes[1]
    rest = [k for k in plan.axis_keys if k not in (kx, ky)]
    combos = sorted({tuple((k, str(r.get(k))) for k in rest) for r in rows})[:6]
    fig, axs = new_figure(4.2 * len(combos), 3.6, 1, len(combos))
    axs = np.atleast_1d(axs)
    for ax, combo in zip(axs, combos):
        grid = np.full((len(ys), len(xs)), np.nan)
        for r in rows:
            if tuple((k, str(r.get(k))) for k in rest) != combo:
                continue
            if r.get(kx) in xs and r.get(ky) in ys:
                grid[ys.index(r[ky]), xs.index(r[kx])] = r["S_mean"]
        # cells on the index grid, labelled with the values (the grid need not be evenly spaced)
        im = ax.imshow(grid, origin="lower", aspect="auto", cmap="RdBu_r", vmin=-1, vmax=1)
        for iy, ix in itertools.product(range(len(ys)), range(len(xs))):
            if np.isfinite(grid[iy, ix]):
                ax.text(ix, iy, f"{grid[iy, ix]:.2f}", ha="center", va="center", fontsize=7)
        ax.set_xticks(range(len(xs)), [f"{v:.4g}" for v in xs], fontsize=7, rotation=45)
        ax.set_yticks(range(len(ys)), [f"{v:.4g}" for v in ys], fontsize=7)
        ax.set_xlabel(_label(kx))
        ax.set_ylabel(_label(ky))
        if combo:
            ax.set_title(", ".join(f"{k}={v}" for k, v in combo), fontsize=7)
    fig.colorbar(im, ax=list(axs), label=r"$S = N_d/N_{d0} - N_l/N_{l0}$ at the end")
    return save_figure(fig, Path(folder.path) / stem, formats=("png",))[0]


def chosen_points(rows, n: int = 6) -> list[dict]:
    """Up to ``n`` rows spread over the range of S (the extremes included)."""
    good = sorted((r for r in rows if math.isfinite(r.get("S_mean", math.nan))), key=lambda r: r["S_mean"])
    if len(good) <= n:
        return good
    return [good[int(round(i))] for i in np.linspace(0, len(good) - 1, n)]


def escape_panels(folder, plan, rows, stem: str = "fig_escape_panels", n: int = 6) -> Path | None:
    """Fractions left of the crest (mean +- std over seeds) for a few points, with the paper's curve."""
    from .folder import point_curves

    pick = chosen_points(rows, n)
    if not pick:
        return None
    cols = min(3, len(pick))
    nrows = math.ceil(len(pick) / cols)
    fig, axs = new_figure(3.6 * cols, 2.8 * nrows, nrows, cols, sharey=True)
    axs = np.atleast_1d(axs).ravel()
    for ax, row in zip(axs, pick):
        c = point_curves(folder, row["id"])
        t = c["time"]
        for s in (0, 1):
            f = c["fraction"][:, s, :]
            m = np.nanmean(f, axis=0)
            sd = np.nanstd(f, axis=0, ddof=1) if f.shape[0] > 1 else np.zeros_like(m)
            ax.plot(t, m, color=CURVE_COLOURS[s], label=("light" if s == 0 else "dark"))
            ax.fill_between(t, m - sd, m + sd, color=CURVE_COLOURS[s], alpha=0.2, lw=0)
        n0 = float(row["n0_light"])
        ax.plot(t, escape_curve(t, PAPER["c2"]["b"], PAPER["c2"]["c"], n0) / n0, "--", color="0.5", lw=1,
                label="paper fit (light)")
        title = ", ".join(f"{k.split('.')[-1]}={_short(row.get(k))}" for k in plan.axis_keys)
        ax.set_title(f"{title}\nS = {row['S_mean']:.2f} ± {row['S_std']:.2f}", fontsize=7)
        ax.set_xlabel("t [s]")
        ax.set_ylim(0, 1.05)
    axs[0].set_ylabel("fraction left of crest")
    axs[0].legend(fontsize=6, frameon=False)
    for ax in axs[len(pick):]:
        ax.set_visible(False)
    return save_figure(fig, Path(folder.path) / stem, formats=("png",))[0]


def _short(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v)


__all__ = ["chosen_points", "escape_panels", "heatmap"]
