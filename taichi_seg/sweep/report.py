"""report.md of a sweep: the Gamma window where S > 0.5 and the smallest mu_r ratio that segregates.

Both answers come from :mod:`.summary` with their seed uncertainty (the crossing of S_mean +- one
standard error of the seed mean). When the grid does not sweep the needed key, the report says so.
"""

from __future__ import annotations

import json
from pathlib import Path

from .summary import SEGREGATED, gamma_windows, mu_r_thresholds


def _b(v, fmt=".4g", open_text="edge") -> str:
    return open_text if v is None else format(v, fmt)


def _window_text(w) -> str:
    if not w["found"]:
        return f"S never exceeds {SEGREGATED} on the swept Gamma values ({_b(min(w['grid']))}-{_b(max(w['grid']))})"
    lo = "below the grid (S > 0.5 at its lowest Gamma)" if w["lo"] is None else \
        f"{w['lo']:.4g} (seed range {_b(w['lo_min'])} to {_b(w['lo_max'], open_text='none')})"
    hi = "above the grid (S > 0.5 at its highest Gamma)" if w["hi"] is None else \
        f"{w['hi']:.4g} (seed range {_b(w['hi_min'], open_text='none')} to {_b(w['hi_max'])})"
    return f"S > {SEGREGATED} for Gamma from {lo} to {hi}"


def _ratio_text(m) -> str:
    if not m["found"]:
        return f"no swept ratio segregates (ratios {_b(min(m['grid']), '.3g')}-{_b(max(m['grid']), '.3g')})"
    if m["smallest_ratio"] is None:
        return f"every swept ratio from {min(m['grid']):.3g} segregates (threshold at or below the grid)"
    lo, hi = m["ratio_range"]
    return (f"smallest mu_r(rough)/mu_r(smooth) with S > {SEGREGATED}: {m['smallest_ratio']:.3g} "
            f"(seed range {_b(lo, '.3g')} to {_b(hi, '.3g', 'none')})")


def write_report(folder, plan, rows) -> Path:
    """Write report.md and report.json into the sweep folder."""
    keys = plan.axis_keys
    windows = gamma_windows(rows, keys)
    ratios = mu_r_thresholds(rows, keys)
    spec = plan.spec
    lines = [f"# Sweep of {spec.scenario}", "",
             f"{len(rows)} of {len(plan.ids)} points finished, {spec.seeds} seeds each, {spec.seconds:g} s driven, "
             f"dt = {plan.common['numerics.dt']:.4g} s. Swept: {', '.join(keys) or 'nothing'}. "
             f"Fixed overrides: {json.dumps(spec.overrides) if spec.overrides else 'none'}.", "",
             f"Segregation index S = N_d/N_d0 - N_l/N_l0 at t = {spec.seconds:g} s; 'segregates' means "
             f"S > {SEGREGATED}. Uncertainties: the crossing moves by one standard error of the seed mean.", "",
             "## Gamma window with S > 0.5", ""]
    if not windows:
        lines.append("Not answered: the grid does not hold two Gamma values (sweep drive.amplitude or drive.gamma).")
    for w in windows:
        fixed = ", ".join(f"{k}={v}" for k, v in w["fixed"].items()) or "all points"
        lines.append(f"- {fixed}: {_window_text(w)}.")
    lines += ["", "## Smallest rough/smooth mu_r ratio that segregates (at fixed mu_k)", ""]
    if not ratios:
        lines.append("Not answered: the grid does not hold two mu_r ratios (sweep species.rough.mu_r).")
    for m in ratios:
        fixed = ", ".join(f"{k}={v}" for k, v in m["fixed"].items()) or "all points"
        lines.append(f"- {fixed}: {_ratio_text(m)}.")
    lines += ["", "## Figures", "", "- `fig_heatmap.png`: S over two swept keys (if two are swept).",
              "- `fig_escape_panels.png`: fractions left of the crest for a few points, with the paper's fit.",
              "", "Table: `sweep.csv`.", ""]
    path = Path(folder.path) / "report.md"
    path.write_text("\n".join(lines))
    (Path(folder.path) / "report.json").write_text(json.dumps({"gamma_windows": windows, "mu_r_thresholds": ratios},
                                                              indent=1))
    return path


__all__ = ["write_report"]
