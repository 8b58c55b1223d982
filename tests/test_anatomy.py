"""Escape anatomy (MODEL.md §13) and the hill's flat foot (MODEL.md §6.1).

Synthetic records with known answers check the statistics; engine tests check that a lone
sphere's excursions are counted exactly (against a host-side replay of its trajectory, step by
step), that the anatomy is the same in every execution mode and survives get_state/load_state,
and that the foot changes the slope where MODEL.md §6.1 says.
"""

import json
import math

import numpy as np
import pytest

import taichi_seg
from taichi_seg.analysis import anatomy as an
from taichi_seg.errors import ConfigError

D = 4.05e-3
BW = D / 4
CREST = 0.14365


# ---- statistics on synthetic records (MODEL.md §13) -------------------------------------------
def test_tail_length_and_probability_recovered():
    lam = np.array([[5.0 * D, 4.0 * D]] * 4)
    rec = an.synthetic_record(np.full((4, 2), 3000), lam, edge=8 * D, crest_x=CREST, bin_width=BW,
                              exposure=np.full((4, 2), 1000.0), seed=3)
    res = an.compute(rec, climb=1.18)
    assert res.light.tail_length_d == pytest.approx(5.0, rel=0.06)
    assert res.dark.tail_length_d == pytest.approx(4.0, rel=0.06)
    p_l = math.exp(-(CREST - 8 * D) / (5 * D))
    assert res.light.probability == pytest.approx(p_l, rel=0.25)
    assert res.light.rate == pytest.approx(3.0, rel=1e-12)  # 12000 excursions / 4000 s
    # thermal: P_i = exp(-B / lambda_i) so kappa = lambda_l / lambda_d = 1.25
    assert res.kappa == pytest.approx(1.25, abs=0.12)
    assert res.kappa_low <= res.kappa <= res.kappa_high
    assert res.kappa_method == "replicas"
    assert res.regime == "thermal"


def test_ceiling_regime_named():
    # dark tail much shorter than the climb ratio allows: kappa ~ 2 > 1.18 + 0.1
    lam = np.array([[6.0 * D, 3.0 * D]] * 4)
    rec = an.synthetic_record(np.full((4, 2), 4000), lam, edge=8 * D, crest_x=CREST, bin_width=BW,
                              exposure=np.full((4, 2), 1000.0), seed=5)
    res = an.compute(rec, climb=1.18)
    assert res.kappa == pytest.approx(2.0, abs=0.35)
    assert res.regime == "ceiling"


def test_undetermined_without_crossings_and_binomial_with_few_replicas():
    rec = an.synthetic_record(np.array([[200, 200]]), np.array([[1.0 * D, 1.0 * D]]), edge=8 * D,
                              crest_x=CREST, bin_width=BW, exposure=np.array([[100.0, 100.0]]), seed=1)
    res = an.compute(rec, climb=1.18)
    assert res.light.crossings == 0 and math.isnan(res.kappa)
    assert res.regime == "undetermined"
    assert res.to_dict()["kappa"] is None  # nan leaves as null in JSON
    rec2 = an.synthetic_record(np.array([[5000, 5000]]), np.array([[6.0 * D, 5.0 * D]]), edge=8 * D,
                               crest_x=CREST, bin_width=BW, exposure=np.array([[100.0, 100.0]]), seed=2)
    assert an.compute(rec2, climb=1.18).kappa_method == "binomial"


def test_kappa_of_and_climb_ratio():
    assert an.kappa_of(0.1, 0.01) == pytest.approx(2.0)
    assert math.isnan(an.kappa_of(0.0, 0.1)) and math.isnan(an.kappa_of(0.1, 1.0))
    p = taichi_seg.load_params("c2")
    # MODEL.md §13: (5/7 g sin + mu_r g) ratio with the paper's central mu_r = 1.18
    assert an.climb_ratio(p) == pytest.approx(1.18, abs=0.01)
    flat_ish = p.with_overrides({"hill.height": 1e-9})
    assert an.climb_ratio(flat_ish) == pytest.approx(4.2 / 1.9, rel=1e-3)


# ---- engine ---------------------------------------------------------------------------------------
def _lone(mode="serial", foot=0.0, n=1, speed=0.25, amplitude=0.018, dt="auto", margin=3.0):
    """One (or n, spread in y) light sphere(s) launched from near the left wall up the C2 slope, soft
    contacts so that a step-by-step replay stays cheap."""
    from taichi_seg.simulation import Simulation

    p = taichi_seg.load_params("c2", overrides={"contact.stiffness": 66.13, "numerics.max_overlap": 0.3,
                                              "hill.foot": foot, "drive.amplitude": amplitude,
                                              "numerics.dt": dt, "anatomy.edge_margin": margin})
    species = np.zeros((1, n), dtype=int)
    sim = Simulation(p, species, arch="cpu", seed=0, mode=mode)
    pos = np.zeros((1, n, 2))
    pos[0, :, 0] = 1.2 * D
    pos[0, :, 1] = 0.01 + 0.02 * np.arange(n)
    vel = np.zeros((1, n, 2))
    vel[0, :, 0] = speed * (1 + 0.1 * np.arange(n))
    # rolling without slip: v_x = R w_y
    spin = np.zeros((1, n, 3))
    spin[0, :, 1] = vel[0, :, 0] / p.spheres.radius
    sim.set_state(position=pos, velocity=vel, angular_velocity=spin, rolling=np.ones((1, n), bool))
    sim.reset_energy_books()
    return sim, p


def _replay(xs, edge, crest, bw):
    """Host replay of MODEL.md §13 for one sphere's x after each step."""
    nb = int(crest / bw) + 2
    hist = np.zeros(nb, dtype=int)
    on, mx, crossed = False, 0.0, False
    for x in xs:
        if crossed:
            continue
        if x > crest:
            hist[-1] += 1
            crossed, on = True, False
        elif on:
            if x < edge:
                hist[min(int(mx / bw), nb - 2)] += 1
                on = False
            else:
                mx = max(mx, x)
        elif x > edge:
            on, mx = True, x
    return hist


def test_lone_sphere_excursions_counted_exactly():
    # weak drive: out, back, off the wall, out again; a coarse step keeps the replay cheap
    sim, p = _lone(speed=0.12, amplitude=0.008, dt=2.5e-4, margin=1.5)
    xs = []
    sim.run(7.0, callback=lambda s: xs.append(float(s.x[0, 0][0])), every=sim.dt)
    rec = sim.anatomy()
    x0, dx = p.layer_edge
    expect = _replay(xs, x0 + dx * 1, p.crest_x, rec["bin_width"])
    assert expect.sum() >= 2, "the test needs at least two finished excursions"
    np.testing.assert_array_equal(rec["reach_hist"][0, 0], expect)
    in_play_steps = len(xs) if expect[-1] == 0 else int(np.argmax(np.asarray(xs) > p.crest_x)) + 1
    assert rec["exposure"][0, 0] == pytest.approx(in_play_steps * sim.dt, rel=1e-9)


def test_crossing_counted_once_and_out_of_play():
    sim, p = _lone(speed=0.35)
    sim.run(4.0)
    rec = sim.anatomy()
    assert rec["crossed"][0, 0] == 1 and rec["in_play"][0] == 0
    assert rec["reach_hist"][0, 0].sum() == 1  # the one excursion that crossed


def test_anatomy_same_in_every_mode_and_resumes_bitwise():
    # three Simulations (each compiles its kernels): a serial run cut in two, its resumed second
    # half, and the same steps in mode "particles"
    a, _ = _lone(n=4, speed=0.2)
    half = int(round(0.4 / a.dt))
    a.step(half)
    state = a.get_state()
    a.step(half)
    b, _ = _lone(n=4, speed=0.2)
    b.load_state(state)
    b.step(half)
    c, _ = _lone(mode="particles", n=4, speed=0.2)
    c.step(2 * half)
    assert a.anatomy()["reach_hist"].sum() >= 2, "the comparison needs finished excursions"
    for other in (b, c):
        for key in ("reach_hist", "exposure", "in_play"):
            np.testing.assert_array_equal(a.anatomy()[key], other.anatomy()[key])


# ---- hill foot (MODEL.md §6.1) --------------------------------------------------------------------
def test_foot_validation_and_geometry():
    p = taichi_seg.load_params("c2", overrides={"hill.foot": 0.2})
    assert p.foot_x == pytest.approx(0.2 * 0.2873)
    assert p.left_slope == pytest.approx(0.0022 / (0.5 * 0.2873 - 0.2 * 0.2873))
    with pytest.raises(ConfigError, match="hill.foot"):
        taichi_seg.load_params("c2", overrides={"hill.foot": 0.5})


def test_foot_flat_then_slope_deceleration():
    """T5-style: rolling on the flat foot the sphere decelerates at mu_r g only; on the slope at
    (5/7) g sin(theta_L) + mu_r g with the foot's steeper theta_L (deceleration convention)."""
    g = 9.81
    sim, p = _lone(foot=0.3, speed=0.3)
    sim.set_replica_params(0, p.with_overrides({"drive.amplitude": 0.0}))
    sim.set_state(position=np.array([[[0.03, 0.05]]]))
    v0 = float(sim.v.to_numpy()[0, 0, 0])
    sim.run(0.1)
    x1, v1 = float(sim.x.to_numpy()[0, 0, 0]), float(sim.v.to_numpy()[0, 0, 0])
    assert x1 < p.foot_x
    assert (v0 - v1) / 0.1 == pytest.approx(p.smooth.mu_r * g, rel=0.02)
    sim.set_state(position=np.array([[[p.foot_x + 0.005, 0.05]]]))
    v0 = float(sim.v.to_numpy()[0, 0, 0])
    sim.run(0.1)
    v1 = float(sim.v.to_numpy()[0, 0, 0])
    tan = p.left_slope
    a = 5 / 7 * g * tan / math.sqrt(1 + tan * tan) + p.smooth.mu_r * g
    assert (v0 - v1) / 0.1 == pytest.approx(a, rel=0.02)


# ---- calibration on the anatomy (MODEL.md §13) ----------------------------------------------------
def test_anatomy_misfit_and_growing_table(tmp_path):
    from taichi_seg.sweep.calibrate import KAPPA_TARGET, anatomy_misfit, extend_table

    b = 0.01737
    good = anatomy_misfit({"f_light": 0.5, "P_light": b / 0.5, "kappa": 2.5})
    assert good["anatomy_misfit"] == pytest.approx(0.0, abs=1e-12)
    thermal = anatomy_misfit({"f_light": 0.5, "P_light": 2 * b / 0.5, "kappa": 1.2})
    assert thermal["anatomy_misfit"] == pytest.approx(1.0 + (KAPPA_TARGET - 1.2))
    assert anatomy_misfit({"f_light": 0.5, "P_light": 0.0, "kappa": math.nan})["anatomy_misfit"] >= 10
    rows = [{"id": "p1", "misfit": 0.5, "regime": "thermal", "values": {"drive.gamma": 0.13}},
            {"id": "p2", "misfit": 0.2, "regime": "ceiling", "values": {"drive.gamma": 0.125}}]
    table = extend_table(tmp_path, "stage1", rows)
    assert [r["id"] for r in table] == ["p2", "p1"]
    table = extend_table(tmp_path, "seed1-stage1", [{"id": "p1", "misfit": 0.1, "values": {}}])
    assert len(table) == 3 and table[0]["stage"] == "seed1-stage1"
    again = extend_table(tmp_path, "stage1", [{"id": "p1", "misfit": 0.4, "values": {}}])
    assert len(again) == 3  # re-evaluated in the same stage: replaced, not duplicated
    assert (tmp_path / "table.csv").read_text().count("\n") == 4


# ---- anatomy in analyze and the report (MODEL.md §13) ---------------------------------------------
def test_analyze_and_report_show_the_anatomy(tmp_path):
    from taichi_seg.analysis.report import write_report
    from taichi_seg.analysis.run import analyze_run
    from taichi_seg.analysis.synthetic import synthetic_c2_run

    path = synthetic_c2_run(tmp_path / "c2", dark_rate=0.01, every=10.0)
    R = json.loads((path / "manifest.json").read_text())["replicas"]
    lam = np.array([[6.0 * D, 3.0 * D]] * R)
    rec = an.synthetic_record(np.full((R, 2), 4000), lam, edge=8 * D, crest_x=CREST, bin_width=BW,
                              exposure=np.full((R, 2), 1000.0), seed=4)
    np.savez(path / "anatomy.npz", **{k: np.asarray(v) for k, v in rec.items()})
    result = analyze_run(path)
    a = result["escape"]["groups"][0]["anatomy"]
    assert a["kappa"] == pytest.approx(2.0, abs=0.35) and a["regime"] == "ceiling"
    assert "fig_reach.png" in result["figures"]
    text = write_report(tmp_path / "out", {"c2": path}).read_text()
    section = text.split("## Escape anatomy")[1].split("##")[0]
    assert "ceiling" in section and f"{a['kappa']:.3g}" in section
