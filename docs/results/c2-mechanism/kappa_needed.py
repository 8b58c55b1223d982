"""The kappa the paper's C2 outcome needs (MODEL.md section 13, "The bound"); no simulation.

Along the paper's fitted light curve dN/dt = -(b - cN) N (b = 0.01737, c = 0.0003117 /s, N0 = 50)
the per-sphere light rate is r_l(t) = b - c N_l(t), starting at b - c N0 = 0.0018 /s. With thermal
launches at excursion rate f, P_l = r_l / f and P_d = P_l^kappa, so the dark's per-sphere rate is
r_d(t) = f (r_l(t) / f)^kappa and the dark left is exp(-int r_d dt). Prints the smallest kappa that
keeps 0.8 of the dark up to a time T, for the measured f, and the dark left at given kappa.

    python docs/results/c2-mechanism/kappa_needed.py
"""

import numpy as np

B, C, N0 = 0.01737, 0.0003117, 50.0
DARK_MIN = 0.8
t = np.linspace(0.0, 600.0, 600001)
n_light = B / (C + ((B - C * N0) / N0) * np.exp(B * t))
r_light = B - C * n_light


def dark_left(kappa: float, f: float, until: float) -> float:
    m = t <= until
    return float(np.exp(-np.trapezoid(f * (r_light[m] / f) ** kappa, t[m])))


def kappa_needed(f: float, until: float) -> float:
    lo, hi = 1.0, 5.0
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        lo, hi = (lo, mid) if dark_left(mid, f, until) >= DARK_MIN else (mid, hi)
    return hi


if __name__ == "__main__":
    print(f"initial light rate b - c N0 = {B - C * N0:.5f} /s")
    for until in (300.0, 400.0, 600.0):
        left = float(np.interp(until, t, n_light)) / N0
        ks = ", ".join(f"f = {f}: {kappa_needed(f, until):.2f}" for f in (0.54, 0.87))
        print(f"dark >= {DARK_MIN} up to {until:.0f} s (light left {left:.4f}): kappa >= {ks}")
    for kappa in (1.05, 1.18, 1.26):
        for f in (0.54, 0.87):
            print(f"kappa {kappa}, f {f}: r_d/r_l at the start {((B - C * N0) / f) ** (kappa - 1):.2f}, "
                  f"dark left at 300 / 600 s {dark_left(kappa, f, 300):.3f} / {dark_left(kappa, f, 600):.3f}")
