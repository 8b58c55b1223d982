"""Figures in the style of the EPL's: C1 snapshots with P(n), escape curves, light-only curves.

Every helper takes ``ax=None`` and returns the ``Axes`` it drew on; none calls ``show()``. When
``ax`` is None a new :class:`matplotlib.figure.Figure` is made directly (not through pyplot), with
an Agg canvas, so nothing here changes the global backend or needs a display, and figures are not
kept alive by pyplot's registry. Save with :func:`save_figure` (PNG and PDF).

Species styling follows the paper: light (smooth, species 0) spheres pale, dark (rough, species 1)
spheres dark; in curves N_l uses open circles, N_d filled squares. Times on axes are in seconds.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import EllipseCollection
from matplotlib.figure import Figure

#: Face colours of light and dark spheres in snapshots.
SPHERE_COLOURS = ("#ece6d2", "#3b3b3b")
#: Line colours of the light and dark species in curves.
CURVE_COLOURS = ("#d08a1e", "#2b2b2b")
#: Markers (open circle for light, filled square for dark).
MARKERS = (dict(marker="o", mfc="white"), dict(marker="s"))
SPECIES_LABELS = ("light $N_l$", "dark $N_d$")


def new_figure(width: float = 6.0, height: float = 4.0, nrows: int = 1, ncols: int = 1, **kw):
    """A pyplot-free Figure with an Agg canvas and its axes (as ``subplots`` would return them)."""
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(nrows, ncols, squeeze=True, **kw)
    return fig, axes


def _axes(ax, width=6.0, height=4.0):
    if ax is None:
        _, ax = new_figure(width, height)
    return ax


def save_figure(fig, stem, formats=("png", "pdf"), dpi: int = 150) -> list[Path]:
    """Write ``stem.png`` and ``stem.pdf`` (``formats``); returns the paths written."""
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    if fig.canvas is None or not hasattr(fig.canvas, "print_figure"):
        FigureCanvasAgg(fig)
    out = []
    for fmt in formats:
        path = stem.with_suffix(f".{fmt}")
        fig.savefig(path, dpi=dpi)
        out.append(path)
    return out


# ---- C1: snapshots and neighbour statistics ------------------------------------------------------
def plot_snapshot(position, species, box=None, diameter: float | None = None, ax=None,
                  title: str | None = None):
    """Spheres as discs coloured light/dark; ``position`` (N, 2) [m], species -1 skipped.

    Args:
        box: (L, W) [m] drawn as the frame and used as limits; None: the spheres' extent.
        diameter: [m] disc diameter; None: the median nearest-neighbour distance.
    """
    ax = _axes(ax, 7.0, 3.0)
    position = np.asarray(position, float)
    species = np.asarray(species).astype(int)
    ok = species >= 0
    pos, spc = position[ok], species[ok]
    if diameter is None:
        from scipy.spatial import cKDTree

        diameter = float(np.median(cKDTree(pos).query(pos, k=2)[0][:, 1])) if len(pos) > 1 else 1.0
    for s in (0, 1):
        sel = spc == s
        if not sel.any():
            continue
        ax.add_collection(EllipseCollection(
            widths=diameter, heights=diameter, angles=0.0, units="xy", offsets=pos[sel],
            offset_transform=ax.transData, facecolors=SPHERE_COLOURS[s], edgecolors="0.35",
            linewidths=0.3))
    if box is not None:
        L, W = float(box[0]), float(box[1])
        ax.plot([0, L, L, 0, 0], [0, 0, W, W, 0], color="k", lw=0.8)
        ax.set_xlim(-0.01 * L, 1.01 * L)
        ax.set_ylim(-0.01 * W - 0.01 * L, 1.01 * W + 0.01 * L)
    elif len(pos):
        lo, hi = pos.min(axis=0) - diameter, pos.max(axis=0) + diameter
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
    ax.set_aspect("equal")
    ax.set_xticks([])
    ax.set_yticks([])
    if title:
        ax.set_title(title, fontsize=9)
    return ax


def plot_neighbour_histogram(stats, ax=None, row: int = 2, title: str | None = None):
    """P(n) of same-species neighbours (bars; row 0 light, 1 dark, 2 all) against the binomial."""
    ax = _axes(ax, 3.5, 3.0)
    k = stats.k
    n = np.arange(k + 1)
    if row == 2:
        width = 0.4
        for s in (0, 1):
            ax.bar(n + (s - 0.5) * width, stats.histogram[s], width=width,
                   color=SPHERE_COLOURS[s], edgecolor="k", lw=0.5,
                   label=f"{('light', 'dark')[s]} ({stats.n_centres[s]})")
    else:
        ax.bar(n, stats.histogram[row], width=0.7, color=SPHERE_COLOURS[row], edgecolor="k", lw=0.5,
               label=f"{('light', 'dark')[row]} ({stats.n_centres[row]})")
    ax.plot(n, stats.binomial[row], "o--", color="tab:red", ms=4, lw=1, label="binomial")
    ax.set_xlabel(f"same-species neighbours $n$ (of {k})")
    ax.set_ylabel("$P(n)$")
    ax.set_xticks(n)
    ax.legend(fontsize=7, frameon=False)
    ax.set_title(title if title is not None else f"mixing index {stats.mixing_index:.2f}", fontsize=9)
    return ax


def plot_c1_panels(panels, box=None, diameter=None, k: int = 6, fig=None, wall_margin="auto"):
    """Rows of (snapshot, P(n)) panels, one per time, like the EPL's Fig. 2.

    Args:
        panels: sequence of (time [s], position (N, 2) [m], species (N,)); or of
            (time, position, species, NeighbourStats) to reuse computed statistics.
    Returns:
        (n_rows, 2) array of Axes.
    """
    from .neighbours import NeighbourStats

    rows = len(panels)
    if fig is None:
        fig, axes = new_figure(9.0, 2.6 * rows, nrows=rows, ncols=2, width_ratios=[2.6, 1.0])
    else:
        axes = fig.subplots(rows, 2, width_ratios=[2.6, 1.0])
    axes = np.atleast_2d(axes)
    for i, panel in enumerate(panels):
        t, pos, spc = panel[:3]
        stats = panel[3] if len(panel) > 3 else NeighbourStats(k, wall_margin).compute(pos, spc, box=box)
        plot_snapshot(pos, spc, box=box, diameter=diameter, ax=axes[i, 0],
                      title=f"t = {t / 60:.3g} min ({t:.0f} s)")
        plot_neighbour_histogram(stats, ax=axes[i, 1])
    return axes


def plot_mixing_index(time, index, ax=None, label=None):
    """Mixing index against time [s]; ``index`` (T,) or (R, T) (mean and std over replicas)."""
    ax = _axes(ax, 5.0, 3.2)
    time = np.asarray(time, float)
    index = np.atleast_2d(np.asarray(index, float))
    if index.shape[0] > 1:
        mean, std = np.nanmean(index, axis=0), np.nanstd(index, axis=0, ddof=1)
        ax.errorbar(time, mean, yerr=std, fmt="o-", ms=3, capsize=2, label=label)
    else:
        ax.plot(time, index[0], "o-", ms=3, label=label)
    ax.axhline(1.0, color="tab:red", ls="--", lw=1, label="random (binomial)")
    ax.set_xlabel("t [s]")
    ax.set_ylabel("mixing index")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=8, frameon=False)
    return ax


def plot_c1_structure(struct: dict, fig=None):
    """How a C1 pack mixes, from :func:`taichi_seg.analysis.structure.structure_series`'s dict: the
    light fraction along x at up to six snapshot times (replica mean), psi6, the bonds kept, the relative MSD
    per species, the interface width and the defect fraction against time. Returns the (2, 3) Axes."""
    if fig is None:
        fig, axes = new_figure(12.0, 6.0, nrows=2, ncols=3)
    else:
        axes = fig.subplots(2, 3)
    t = np.asarray(struct["times"], float)

    def band(ax, key, label, colour=None, fmt="o-"):
        """Replica mean ± std of ``struct[key]`` (or of the (R, T) array ``key``) against time."""
        mean, std = replica_mean_std(struct[key] if isinstance(key, str) else key)
        ax.errorbar(t, mean, yerr=std, fmt=fmt, ms=3, capsize=2, label=label, color=colour)

    ax = axes[0, 0]
    if "light_fraction_x" in struct:
        edges = np.asarray(struct["profile_edges"], float)
        mid = 0.5 * (edges[1:] + edges[:-1]) * 100.0
        prof = replica_mean_std(struct["light_fraction_x"])[0]
        shown = np.unique(np.linspace(0, len(t) - 1, min(len(t), 6)).round().astype(int))   # <= 6 curves
        for colour, i in zip(_colours("viridis", len(shown)), shown):
            ax.plot(mid, prof[i], "-", color=colour, label=f"{t[i]:.0f} s")
        ax.axhline(0.5, color="tab:red", ls="--", lw=1)
        ax.set_xlabel("x [cm]")
        ax.set_ylabel("light fraction")
        ax.legend(fontsize=7, frameon=False, ncol=2)
    ax = axes[0, 1]
    band(ax, "psi6_local", r"local $|\psi_6|$")
    band(ax, "psi6_global", r"global $|\langle\psi_6\rangle|$", fmt="s--")
    ax.set_ylim(0, 1.05)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("bond-orientational order")
    ax.legend(fontsize=8, frameon=False)
    ax = axes[1, 0]
    band(ax, "bonds_kept", "neighbour pairs of t = 0 kept")
    ax.set_ylim(0, 1.05)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("bonds kept")
    ax.legend(fontsize=8, frameon=False)
    ax = axes[1, 1]
    band(ax, "msd_relative_light", "light", CURVE_COLOURS[0])
    band(ax, "msd_relative_dark", "dark", CURVE_COLOURS[1], fmt="s-")
    ax.set_xlabel("t [s]")
    ax.set_ylabel(r"relative MSD [$d^2$]")
    ax.legend(fontsize=8, frameon=False)
    ax = axes[0, 2]
    if "interface_width" in struct:
        band(ax, "interface_width", r"width $\sigma$ (left axis)")
        ax.set_ylim(bottom=0)
        ax.set_xlabel("t [s]")
        ax.set_ylabel(r"interface width $\sigma$ [$d$]")
        if "interface_levels" in struct:     # the other colour deep in each half (right axis)
            lev = np.asarray(struct["interface_levels"], float)
            twin = ax.twinx()
            band(twin, lev[..., 0], "far left: light share", CURVE_COLOURS[0], "s:")
            band(twin, 1.0 - lev[..., 1], "far right: dark share", CURVE_COLOURS[1], "^:")
            twin.set_ylim(0, 0.6)
            twin.set_ylabel("other colour beyond the step")
            twin.legend(fontsize=7, frameon=False, loc="upper right")
        ax.legend(fontsize=8, frameon=False, loc="upper left")
    ax = axes[1, 2]
    band(ax, "defect_fraction", "not six-coordinated")
    ax.set_ylim(bottom=0)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("defect fraction")
    ax.legend(fontsize=8, frameon=False)
    return axes


def replica_mean_std(values) -> tuple[np.ndarray, np.ndarray | None]:
    """Mean and sample std over replicas (axis 0) of an (R, T) array, ignoring nan, without warnings:
    nan where no replica has a value; std None for one replica, nan where fewer than two have one."""
    v = np.atleast_2d(np.asarray(values, float))
    ok = np.isfinite(v)
    n = ok.sum(axis=0)
    total = np.where(ok, v, 0.0).sum(axis=0)
    mean = np.where(n > 0, total / np.maximum(n, 1), np.nan)
    if v.shape[0] < 2:
        return mean, None
    dev = np.where(ok, v - mean, 0.0)
    std = np.where(n > 1, np.sqrt((dev ** 2).sum(axis=0) / np.maximum(n - 1, 1)), np.nan)
    return mean, std


def _colours(name: str, n: int) -> list:
    """``n`` colours evenly spaced along a matplotlib colormap."""
    from matplotlib import colormaps

    cmap = colormaps[name]
    return [cmap(x) for x in np.linspace(0.1, 0.9, max(n, 1))]


# ---- C2: escape curves ------------------------------------------------------------------------
def _pm(value, err, fmt=".3g") -> str:
    if err is None or not np.isfinite(err) or err <= 0:
        return f"{value:{fmt}}"
    return f"{value:{fmt}}±{err:.1g}"


def fit_label(fit) -> str:
    """Legend text of an EscapeFit / ExponentialFit / SharedEscapeFit: values with standard
    errors and rms when the model describes the curve; otherwise the values, then the verdict
    (":data:`~taichi_seg.analysis.escape.NOT_DESCRIBED`" and why) on a second line."""
    from .escape import NOT_DESCRIBED

    bound = getattr(fit, "at_bound", "")
    if hasattr(fit, "b"):
        c_text = "0 (bound)" if bound.startswith("c = 0") else _pm(fit.c, fit.c_err, ".2g")
        text = f"fit b={_pm(fit.b, fit.b_err)}, c={c_text} 1/s"
        who = "the paper's model"
    else:
        text = f"exp. fit rate={_pm(fit.rate, fit.rate_err)} 1/s"
        who = "the exponential"
    rms = getattr(fit, "residual", float("nan"))
    if not hasattr(fit, "describes"):
        return text
    if fit.describes:
        text += f", rms {rms:.2g} spheres"
        if bound and not bound.startswith("c = 0"):
            text += f" (at bound {bound.split(' (')[0]})"
        return text
    verdict = fit.verdict or NOT_DESCRIBED
    why = verdict.split(": ", 1)[1].split(" (")[0] if ": " in verdict else ""
    head = NOT_DESCRIBED.replace("the paper's model", who)
    return f"{text}\n{head}" + (f" ({why})" if why else "")


def plot_escape(time, mean, std=None, fit=None, ax=None, species: int = 0, label=None,
                colour=None, marker=None, every: int | None = None):
    """Mean count left of the crest with error bars (std), and the fitted curve (EPL Figs. 3, 5).

    Args:
        time: (T,) [s]; mean, std: (T,) [spheres]; fit: an EscapeFit/ExponentialFit, a list of
            them (the first solid, the others dash-dotted), or None. A fit whose model does not
            describe the curve is drawn dotted and says so in the legend (:func:`fit_label`).
        species: 0 light or 1 dark (sets marker and colour); every: plot every n-th point
            (None: about 40 points).
    """
    ax = _axes(ax)
    time = np.asarray(time, float)
    mean = np.asarray(mean, float)
    every = every or max(1, len(time) // 40)
    sl = slice(None, None, every)
    colour = colour or CURVE_COLOURS[species]
    style = dict(MARKERS[species]) if marker is None else dict(marker=marker)
    ax.errorbar(time[sl], mean[sl], yerr=None if std is None else np.asarray(std)[sl], ls="none",
                color=colour, ms=4, capsize=2, elinewidth=0.8,
                label=label if label is not None else SPECIES_LABELS[species], **style)
    for i, f in enumerate(fit if isinstance(fit, (list, tuple)) else [fit]):
        if f is None:
            continue
        tt = np.linspace(0.0, time.max(), 300)
        good = getattr(f, "describes", True)
        ls = ("-" if i == 0 else "-.") if good else ":"
        ax.plot(tt, f.predict(tt), ls, color=colour, lw=1.2 if i == 0 else 0.9, label=fit_label(f))
    ax.set_xlabel("t [s]")
    ax.set_ylabel("N left of crest")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=7, frameon=False)
    return ax


def plot_escape_ensemble(ensembles, ax=None, title=None):
    """Both species of one C2 run: ``ensembles`` maps species (0, 1) -> EnsembleFit."""
    ax = _axes(ax)
    for s, ens in sorted(ensembles.items()):
        plot_escape(ens.time, ens.mean, ens.std, fit=[ens.fit, ens.exponential] if s == 0 else None,
                    ax=ax, species=s)
    if title:
        ax.set_title(title, fontsize=9)
    return ax


def plot_paper_curve(b: float, c: float, n0: float, t_end: float, ax=None, label=None, **kw):
    """The EPL's fitted curve for given (b, c, N0), dashed, for comparison."""
    from .escape import escape_curve

    ax = _axes(ax)
    tt = np.linspace(0.0, t_end, 300)
    kw.setdefault("color", "0.5")
    ax.plot(tt, escape_curve(tt, b, c, n0), "--", lw=1, label=label or f"paper b={b}, c={c}", **kw)
    ax.legend(fontsize=7, frameon=False)
    return ax


def plot_light_only(groups, shared=None, ax=None, paper=None):
    """Light-only curves for several N0 with fits (EPL Fig. 4).

    Args:
        groups: mapping N0 -> EnsembleFit (light species).
        shared: optional SharedEscapeFit drawn for every N0 (solid); otherwise each curve's own fit.
        paper: optional (b, c) drawn dashed for every N0.
    """
    ax = _axes(ax)
    import matplotlib

    cmap = matplotlib.colormaps["viridis"]
    keys = sorted(groups)
    for i, key in enumerate(keys):
        ens = groups[key]
        col = cmap(i / max(len(keys) - 1, 1) * 0.85)
        every = max(1, len(ens.time) // 40)
        ax.errorbar(ens.time[::every], ens.mean[::every], yerr=ens.std[::every], ls="none",
                    marker="o", mfc="white", ms=4, color=col, capsize=2, elinewidth=0.8,
                    label=f"$N_0$ = {key:g}")
        tt = np.linspace(0.0, ens.time.max(), 300)
        if shared is not None:
            ax.plot(tt, shared.predict(tt, ens.n0), "-", color=col, lw=1.2)
        elif ens.fit is not None:
            ax.plot(tt, ens.fit.predict(tt), "-", color=col, lw=1.2)
        if paper is not None:
            from .escape import escape_curve

            ax.plot(tt, escape_curve(tt, paper[0], paper[1], ens.n0), "--", color=col, lw=0.8)
    note = []
    if shared is not None:
        note.append("lines: shared " + fit_label(shared).replace("\n", "; "))
    if paper is not None:
        note.append(f"dashed: paper b={paper[0]}, c={paper[1]}")
    if note:
        ax.set_title("\n".join(note), fontsize=8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("$N_l$ left of crest")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=7, frameon=False)
    return ax


def plot_ablations(curves, ax=None, normalise: bool = True):
    """Several runs on the same axes: ``curves`` maps label -> {species: EnsembleFit}.

    Light solid, dark dashed, one colour per run; ``normalise`` plots N/N0.
    """
    ax = _axes(ax)
    import matplotlib

    cmap = matplotlib.colormaps["tab10"]
    for i, (label, ens_by_species) in enumerate(curves.items()):
        col = cmap(i % 10)
        for s, ens in sorted(ens_by_species.items()):
            scale = ens.n0 if (normalise and ens.n0 > 0) else 1.0
            ax.plot(ens.time, ens.mean / scale, ("-", "--")[s], color=col, lw=1.3,
                    label=f"{label}: {('light', 'dark')[s]}")
            if ens.counts.shape[0] > 1:
                ax.fill_between(ens.time, (ens.mean - ens.std) / scale, (ens.mean + ens.std) / scale,
                                color=col, alpha=0.12, lw=0)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("$N/N_0$ left of crest" if normalise else "N left of crest")
    ax.set_ylim(bottom=0)
    ax.legend(fontsize=7, frameon=False)
    return ax


def plot_reach(hist, bin_width: float, anatomy=None, ax=None, title=None):
    """Reach distributions of the excursions out of the wall layer (MODEL.md section 13): for each
    species the fraction of excursions reaching beyond x, log scale, x in sphere diameters, with
    the fitted exponential tail and the crest; returns the axes.

    ``hist`` is (2, B) or (R, 2, B) (summed over replicas), the engine's reach histogram (last bin:
    crossings); ``anatomy`` an :class:`taichi_seg.analysis.anatomy.EscapeAnatomy` for the fits.
    """
    ax = _axes(ax)
    h = np.asarray(hist)
    if h.ndim == 3:
        h = h.sum(axis=0)
    d = anatomy.diameter if anatomy is not None else 4.0 * bin_width
    nb = h.shape[-1]
    edges = np.arange(nb) * bin_width / d  # lower edge of each bin [d]; the last is the crest
    crest_d = (nb - 1) * bin_width / d
    for s in (0, 1):
        total = h[s].sum()
        if total == 0:
            continue
        survive = 1.0 - np.concatenate([[0.0], np.cumsum(h[s][:-1])]) / total  # P(reach >= x)
        keep = survive > 0
        ax.step(edges[keep], survive[keep], where="post", color=CURVE_COLOURS[s],
                label=f"{SPECIES_LABELS[s]}: {int(total)} excursions, {int(h[s][-1])} crossed")
        sa = None if anatomy is None else (anatomy.light, anatomy.dark)[s]
        if sa is not None and np.isfinite(sa.tail_length):
            x0 = anatomy.tail_start / d
            i0 = min(int(round(x0 * d / bin_width)), nb - 1)
            xs = np.linspace(x0, crest_d, 50)
            ax.plot(xs, survive[i0] * np.exp(-(xs - x0) / sa.tail_length_d), ls="--", color=CURVE_COLOURS[s],
                    lw=1, label=f"tail $\\lambda$ = {sa.tail_length_d:.2f} d")
    ax.axvline(crest_d, color="0.5", lw=0.8, ls=":")
    ax.set_yscale("log")
    ax.set_xlabel("largest x reached on an excursion [d]")
    ax.set_ylabel("fraction of excursions reaching beyond x")
    if anatomy is not None and np.isfinite(anatomy.kappa):
        ax.text(0.02, 0.03, f"$\\kappa$ = ln P_d / ln P_l = {anatomy.kappa:.2f} ({anatomy.regime}; "
                f"climb ratio {anatomy.climb_ratio:.2f})", transform=ax.transAxes, fontsize=8)
    if title:
        ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper right")
    return ax
