"""analyze_run, plots, the report and the analyze/reproduce commands on synthetic run folders.

The run folders are written by taichi_seg.analysis.synthetic in the docs/CONTRACT.md layout with
known answers (closed-form escape counts, colourings going from segregated to random), so no
simulation is needed. ``reproduce`` is driven by a fake runner with the keyword interface of
taichi_seg.recording.run_scenario.
"""

import argparse
import json
import re
import sys

import numpy as np
import pytest

from taichi_seg.analysis import plots
from taichi_seg.cli import sweep as sweep_commands
from taichi_seg.cli.analysis import add_subcommands
from taichi_seg.analysis.escape import PAPER
from taichi_seg.sweep.reproduce import PLANS, reproduce
from taichi_seg.analysis.neighbours import NeighbourStats
from taichi_seg.analysis.report import write_report
from taichi_seg.analysis.run import analyze_run, panel_times, read_run
from taichi_seg.analysis.synthetic import (random_species, synthetic_c1_run, synthetic_c2_run,
                                           triangular_lattice)
from taichi_seg.errors import TaichiSegError

LIGHT_N0 = (25, 50, 100)


def _light_groups():
    return [{"n0": n, "n_smooth": n, "n_rough": 0} for n in LIGHT_N0]


def fake_runner(strong: bool = True, calls=None):
    """Runner stand-in: writes a synthetic folder for each scenario/variant.

    strong=False: dark escapes as fast as light (the paper's result is *not* reproduced).
    """
    def run(scenario, *, variant=None, out=None, arch="cpu", progress=False, **kw):
        if calls is not None:
            calls.append((scenario, variant, kw))
        if scenario == "c1":
            return synthetic_c1_run(out, nx=30, ny=10, mix_time=200.0)
        if scenario == "c2-light":
            return synthetic_c2_run(out, b=PAPER["c2-light"]["b"], c=PAPER["c2-light"]["c"],
                                    n0_light=list(LIGHT_N0), n0_dark=0, scenario="c2-light",
                                    groups=_light_groups(), every=10.0)
        if variant == "no-sliding":
            return synthetic_c2_run(out, b=0.1, c=0.0, dark_rate=0.1, seconds=150.0, replicas=2)
        if variant == "no-rolling-friction":
            return synthetic_c2_run(out, b=0.02, c=0.0, dark_rate=0.015, seconds=150.0, replicas=2)
        return synthetic_c2_run(out, dark_rate=2e-4 if strong else 0.01, every=10.0)
    return run


def test_analyze_c2_run_writes_fit_json_and_figures(tmp_path):
    folder = synthetic_c2_run(tmp_path / "c2", noise=0.5, seed=1)
    result = analyze_run(folder)
    data = json.loads((folder / "analysis.json").read_text())   # strict JSON (no NaN)
    assert data == result and data["kind"] == "escape"
    light = data["escape"]["groups"][0]["species"]["light"]
    # counts are rounded and kept monotone, so allow 10 % on the closed-form's b, c
    assert light["fit"]["b"] == pytest.approx(PAPER["c2"]["b"], rel=0.1)
    assert light["fit"]["c"] == pytest.approx(PAPER["c2"]["c"], rel=0.1)
    assert light["fit"]["decays"] and len(light["replica_fits"]) == 4
    # the closed form is described; an exponential is not (the paper's initial curvature)
    assert light["fit"]["describes"] and not light["exponential"]["describes"]
    assert light["fraction_left_end"]["mean"] < 0.02
    dark = data["escape"]["groups"][0]["species"]["dark"]
    assert dark["fraction_left_end"]["mean"] == pytest.approx(np.exp(-2e-4 * 600), abs=0.05)
    assert data["escape"]["groups"][0]["separation"]["end"] > 0.8
    for name in ("fig_escape.png", "fig_escape.pdf"):
        assert name in data["figures"] and (folder / name).stat().st_size > 1000


def test_analyze_light_only_groups(tmp_path):
    folder = synthetic_c2_run(tmp_path / "light", b=PAPER["c2-light"]["b"], c=PAPER["c2-light"]["c"],
                              n0_light=[25, 25, 50, 50, 100, 100], n0_dark=0, scenario="c2-light", noise=0.5)
    data = analyze_run(folder)
    groups = data["escape"]["groups"]
    assert [g["label"]["n0"] for g in groups] == [25, 50, 100]
    assert all(g["replicas"] == [2 * i, 2 * i + 1] for i, g in enumerate(groups))
    shared = data["escape"]["light_only_shared_fit"]
    assert shared["b"] == pytest.approx(PAPER["c2-light"]["b"], rel=0.1)
    assert shared["c"] == pytest.approx(PAPER["c2-light"]["c"], rel=0.1)
    assert data["escape"]["light_only_curvature"]["increasing"]
    assert shared["describes"] and shared["verdict"].startswith("describes the curve")
    assert (folder / "fig_light_only.png").exists() and (folder / "fig_light_only.pdf").exists()


def test_analyze_c1_run_mixing(tmp_path):
    folder = synthetic_c1_run(tmp_path / "c1", nx=30, ny=10, mix_time=200.0)
    data = analyze_run(folder, n_perm=99)
    mix = data["mixing"]
    assert [p["time"] for p in mix["panels"]] == [60.0, 360.0, 960.0] and not mix["panel_times_scaled"]
    early, late = mix["panels"][0], mix["panels"][-1]
    assert early["shuffle_p_min"] == pytest.approx(1 / 100)      # nearly segregated: rejected
    assert late["shuffle_p_min"] > 0.05                          # 99 % shuffled: binomial
    # 1 - exp(-60/200) = 26 % shuffled at 1 min: index ~ 1 - 0.74^2 = 0.45
    assert early["mixing_index_mean"] == pytest.approx(0.45, abs=0.1)
    assert late["mixing_index_mean"] == pytest.approx(1.0, abs=0.1)
    idx = np.array(mix["mixing_index"][0])
    assert idx[0] < 0.1 and np.all(np.diff(idx[:6]) > -0.1)
    for name in ("fig_c1_panels.png", "fig_c1_panels.pdf", "fig_mixing_index.png", "fig_c1_structure.png"):
        assert (folder / name).exists()
    # structure (analysis/structure.py): the synthetic pack is a lattice whose colours are swapped,
    # so its order stays while the colours mix
    st = data["structure"]
    assert np.shape(st["psi6_local"]) == np.shape(st["msd_light"]) == (1, len(st["times"]))
    assert np.nanmin(st["psi6_local"]) > 0.8
    # the spheres stay where they are: every bond kept, no displacement; the interface profile
    # (dark left, light right at t = 0) flattens to 0.5 as the colours are swapped
    assert np.allclose(st["bonds_kept"], 1.0) and np.allclose(st["msd_relative_light"], 0.0)
    prof = np.asarray(st["light_fraction_x"])[0]
    assert prof.shape == (len(st["times"]), len(st["profile_edges"]) - 1)
    assert prof[0, 0] < 0.1 and prof[0, -1] > 0.9
    assert np.all(np.abs(prof[-1] - 0.5) < 0.25)
    assert st["interface_state"][0][0] == "sharp" and st["interface_state"][0][-1] == "flat"
    assert st["interface_width"][0][-1] is None                  # no width once mixed (nan -> null)


def test_panel_times_scale_for_short_runs():
    idx, scaled = panel_times(np.arange(0.0, 121.0, 7.5))
    assert scaled and idx == [1, 6, 16]                          # 7.5, 45, 120 s = 1/16, 6/16, 1
    idx, scaled = panel_times(np.array([0, 60, 360, 960.0]))
    assert not scaled and idx == [1, 2, 3]


def test_read_run_errors(tmp_path):
    with pytest.raises(TaichiSegError, match="not a run folder"):
        read_run(tmp_path / "missing")
    (tmp_path / "r").mkdir()
    with pytest.raises(TaichiSegError, match="no manifest.json"):
        read_run(tmp_path / "r")
    (tmp_path / "r" / "manifest.json").write_text("{}")
    with pytest.raises(TaichiSegError, match="timeseries.csv missing"):
        read_run(tmp_path / "r")


def test_plot_helpers_return_axes_without_pyplot(tmp_path):
    from matplotlib.axes import Axes

    pos, box = triangular_lattice(20, 8)
    spc = random_species(len(pos), seed=0)
    stats = NeighbourStats().compute(pos, spc, box=box)
    assert isinstance(plots.plot_snapshot(pos, spc, box=box), Axes)
    assert isinstance(stats.plot(), Axes)
    axes = plots.plot_c1_panels([(60.0, pos, spc), (960.0, pos, spc, stats)], box=box)
    assert axes.shape == (2, 2)
    t = np.linspace(0, 600, 61)
    from taichi_seg.analysis.escape import escape_curve, fit_ensemble

    ens = fit_ensemble(t, np.array([escape_curve(t, 0.017, 3e-4, 50.0)] * 2))
    ax = plots.plot_escape(t, ens.mean, ens.std, fit=ens.fit)
    assert isinstance(ax, Axes) and len(ax.lines) >= 1
    ax = plots.plot_light_only({50: ens}, paper=(0.0288, 0.0002758))
    assert isinstance(plots.plot_ablations({"base": {0: ens}, "abl": {0: ens}}), Axes)
    written = plots.save_figure(ax.figure, tmp_path / "fig")
    assert [p.suffix for p in written] == [".png", ".pdf"] and all(p.stat().st_size > 0 for p in written)
    if "matplotlib.pyplot" in sys.modules:
        assert sys.modules["matplotlib.pyplot"].get_fignums() == []   # nothing left in pyplot


def test_reproduce_with_fake_runner_agrees(tmp_path):
    calls = []
    cal = {"name": "c", "how": "test", "overrides": {"drive.amplitude": 0.0185, "hill.height": 0.002}}
    report = reproduce(tmp_path / "rep", size="quick", runner=fake_runner(True, calls), calibration=cal,
                       log=lambda m: None, formats=("png",))
    text = report.read_text()
    # the calibrated set reruns everything with its overrides; a flat C1 gets no hill keys
    assert len(calls) == 2 * len(PLANS["quick"])
    c1_cal = calls[len(PLANS["quick"])][2]["overrides"]
    assert c1_cal["drive.amplitude"] == 0.0185 and "hill.height" not in c1_cal
    assert calls[len(PLANS["quick"]) + 1][2]["overrides"]["hill.height"] == 0.002
    calls = calls[: len(PLANS["quick"])]
    assert [(c[0], c[1]) for c in calls] == [(s.scenario, s.variant) for s in PLANS["quick"]]
    assert "| quantity | paper | ours (paper parameters) | verdict | ours (calibrated: c) | verdict |" in text
    assert "Nowhere, by the rules above." in text and "**differ**" not in text
    assert "0.01737" in text and "0.0002758" in text and "`quick`" in text
    assert (tmp_path / "rep" / "fig_ablations_0.png").exists()
    assert "paper/c2/fig_escape.png" in text


def test_shipped_second_column_runs_c2_rows_on_c2_dilute(tmp_path):
    """The shipped second column (scenarios/second_column.json) swaps the C2 rows, variants
    included, onto the c2-dilute scenario and names itself in the report (no 'calibrated')."""
    from taichi_seg.cli.sweep import SHIPPED_CALIBRATION
    from taichi_seg.sweep.reproduce import load_calibration

    cal = load_calibration(SHIPPED_CALIBRATION)
    assert cal["scenarios"] == {"c2": "c2-dilute"}
    calls = []
    text = reproduce(tmp_path / "rep", size="quick", runner=fake_runner(True, calls), calibration=cal,
                     log=lambda m: None, formats=("png",)).read_text()
    second = calls[len(PLANS["quick"]):]
    assert [(c[0], c[1]) for c in second] == [
        ("c2-dilute" if s.scenario == "c2" else s.scenario, s.variant) for s in PLANS["quick"] if s.key != "c1"]
    assert all(c[2]["overrides"]["contact.wall_restitution"] == 0.82 for c in second)
    assert "ours (dilute: c2-dilute" in text and "`c2` -> `c2-dilute`" in text
    c1_row = next(line for line in text.splitlines() if line.startswith("| C1 "))
    assert c1_row.rstrip(" |").endswith("not measured | n/a")


def test_second_column_file_with_bad_scenarios_is_a_clear_error(tmp_path):
    from taichi_seg.sweep.reproduce import load_calibration

    bad = tmp_path / "bad.json"
    bad.write_text('{"overrides": {}, "scenarios": {"c2": 3}}')
    with pytest.raises(TaichiSegError, match="'scenarios' must map"):
        load_calibration(bad)
    bad.write_text('{"overrides": {}, "only": ["c3"]}')
    with pytest.raises(TaichiSegError, match="'only' must list runs among c1, c2"):
        load_calibration(bad)


def test_gallery_walks_through_the_papers_figures_with_small_files(tmp_path):
    """reproduce --gallery (analysis/gallery.py): README in the paper's order with our figures, the
    report's verdict rows and provenance; only the small files of each run, C1 panels as float32."""
    from taichi_seg.analysis.gallery import write_gallery

    rep = tmp_path / "rep"
    reproduce(rep, size="quick", runner=fake_runner(True), log=lambda m: None, formats=("png",))
    readme = write_gallery(rep, tmp_path / "gallery", command="taichi-seg reproduce --quick --gallery g")
    text = readme.read_text()
    heads = [line for line in text.splitlines() if line.startswith("## ")]
    assert heads[0] == "## Verdicts (from report.md)"
    assert [h.split(":")[0] for h in heads[1:4]] == ["## Fig. 2 and C1", "## Fig. 3 and C2", "## Fig. 4"]
    assert "| C2 fitted b [1/s]" in text and "0.01737" in text and "`taichi-seg reproduce --quick --gallery g`" in text
    g = tmp_path / "gallery"
    assert (g / "paper" / "c2" / "fig_escape.png").exists() and not list(g.rglob("*.pdf"))
    assert not (g / "paper" / "c2" / "checkpoints").exists() and not list(g.rglob("snapshots.npz"))
    with np.load(g / "paper" / "c1" / "snapshots_panels.npz") as z:
        assert z["position"].dtype == np.float32 and len(z["time"]) == 3
    for link in re.findall(r"\]\(([^)]+\.png)\)", text):
        assert (g / link).exists(), link
    assert "NOTES.md" not in text
    # a hand-written NOTES.md in the gallery is carried at the end and survives a regeneration
    (g / "NOTES.md").write_text("### Why C1 mixes slowly\n\nblock motion.\n")
    for _ in range(2):
        text = write_gallery(rep, g).read_text()
        assert text.count("### Why C1 mixes slowly") == 1 and text.index("block motion") < text.index("## Files")


def test_report_says_where_we_differ(tmp_path):
    runs = {"c2": synthetic_c2_run(tmp_path / "c2", dark_rate=0.01, every=10.0)}   # dark escapes too
    text = write_report(tmp_path / "out", runs).read_text()
    differ = text.split("## Where we differ from the paper")[1].split("##")[0]
    assert "C2 dark left" in differ and "C2 separation" in differ
    assert "C2 fitted b" not in differ      # light still escapes as the paper's fit says


def test_report_with_calibrated_column(tmp_path):
    paper_runs = {"c2": synthetic_c2_run(tmp_path / "p" / "c2", dark_rate=0.01)}
    cal_runs = {"c2": synthetic_c2_run(tmp_path / "k" / "c2", dark_rate=2e-4)}
    cal = {"name": "walls-e0.5", "how": "grid search (test)", "overrides": {"contact.wall_restitution": 0.5}}
    text = write_report(tmp_path / "out", paper_runs, cal_runs, cal).read_text()
    row = next(line for line in text.splitlines() if line.startswith("| C2 dark left"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[3] == "**differ**" and cells[5] == "agree"
    assert "calibrated: walls-e0.5" in text and "grid search (test)" in text
    assert "contact.wall_restitution" in text


def test_reproduce_without_runner_fails_clearly(monkeypatch, tmp_path):
    monkeypatch.setitem(sys.modules, "taichi_seg.recording", None)   # import raises ImportError
    with pytest.raises(TaichiSegError, match="scenario runner not available"):
        reproduce(tmp_path / "rep", size="tiny")


def _parser():
    parser = argparse.ArgumentParser()
    sub = parser.add_subparsers()
    add_subcommands(sub)
    sweep_commands.add_subcommands(sub)
    return parser


def test_analyze_command(tmp_path, capsys):
    folder = synthetic_c2_run(tmp_path / "c2")
    args = _parser().parse_args(["analyze", str(folder), "--no-figures"])
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert "light: N0 = 50" in out and "analysis.json" in out
    assert not (folder / "fig_escape.png").exists()


def test_reproduce_command_with_fake_runner(monkeypatch, tmp_path, capsys):
    import taichi_seg.sweep.reproduce as report

    calls = []
    monkeypatch.setattr(report, "load_runner", lambda: fake_runner(True, calls))
    args = _parser().parse_args(["reproduce", "--tiny", "--out", str(tmp_path / "rep"), "--quiet",
                                 "--workers", "1", "--no-calibrated"])
    assert args.func(args) == 0
    assert [c[2] for c in calls] == [s.kwargs for s in PLANS["tiny"]]
    assert (tmp_path / "rep" / "report.md").exists()
    assert str(tmp_path / "rep" / "report.md") in capsys.readouterr().out


def test_load_calibration(tmp_path):
    from taichi_seg.sweep.reproduce import load_calibration

    plain = tmp_path / "best.json"
    plain.write_text(json.dumps({"drive.amplitude": 0.0185}))
    cal = load_calibration(plain)
    assert cal["name"] == "best" and cal["overrides"] == {"drive.amplitude": 0.0185}
    full = tmp_path / "full.json"
    full.write_text(json.dumps({"name": "x", "how": "sweep", "overrides": {"contact.restitution": 0.8}}))
    assert load_calibration(full)["how"] == "sweep"
    (tmp_path / "bad.json").write_text("[1]")
    with pytest.raises(TaichiSegError, match="JSON object"):
        load_calibration(tmp_path / "bad.json")


@pytest.mark.slow
def test_reproduce_tiny_with_the_real_runner(tmp_path):
    """Opt-in (pytest -m slow): the real scenario runner at the tiny size, end to end."""
    pytest.importorskip("taichi")
    from taichi_seg.sweep.reproduce import load_runner

    try:
        runner = load_runner()
    except TaichiSegError as exc:
        pytest.skip(str(exc))
    report = reproduce(tmp_path / "rep", size="tiny", runner=runner, log=lambda m: None)
    assert "| quantity | paper |" in report.read_text()


def test_report_does_not_judge_fits_without_escapes(tmp_path):
    runs = {"c2": synthetic_c2_run(tmp_path / "c2", b=1e-6, c=0.0, dark_rate=0.0, noise=0.0)}
    text = write_report(tmp_path / "out", runs).read_text()
    row = next(line for line in text.splitlines() if line.startswith("| C2 fitted b"))
    assert "not determined" in row and "| n/a |" in row
    assert "C2 light left" in text.split("## Where we differ")[1]   # nothing escaped: that differs


def test_report_says_when_the_model_does_not_describe_the_curve(tmp_path):
    # light spheres leave fast, then slowly: dN/dt = -k N^2 / N0 (b ~ 0, c < 0), outside the model
    runs = {"c2": synthetic_c2_run(tmp_path / "c2", b=1e-7, c=-4e-4, dark_rate=0.0, noise=0.5)}
    text = write_report(tmp_path / "out", runs).read_text()
    an = json.loads((runs["c2"] / "analysis.json").read_text())
    light = an["escape"]["groups"][0]["species"]["light"]
    assert light["fit"]["describes"] is False and light["fit"]["c"] >= 0 and light["fit"]["free_c"] < 0
    assert light["fit"]["verdict"].startswith("the paper's model does not describe this curve")
    assert light["exponential"]["describes"] is False
    row = next(line for line in text.splitlines() if line.startswith("| C2 fitted b"))
    assert "the paper's model does not describe this curve" in row and "**differ**" in row
    assert "C2 fitted b" in text.split("## Where we differ")[1]
    quality = next(line for line in text.splitlines() if line.startswith("| C2 light: does the model"))
    assert "the exponential does not describe this curve" in quality


# ---- the verdict of a fitted value whose 2-sigma interval covers zero (README "Command line",
# reproduce's verdicts; MODEL.md section 10; issue 21: the dilute b 0.0191 ± 0.019 was "agree") ------
def test_fitted_value_whose_spread_covers_zero_is_inconclusive_not_agree():
    from taichi_seg.analysis.report import INCONCLUSIVE, _compare_fit

    b, c = PAPER["c2"]["b"], PAPER["c2"]["c"]
    # the gallery's dilute column (docs/results/paper/calibrated/c2/analysis.json): b 0.01912, replica
    # spread 0.01888, within 2 sigma of the paper's 0.01737, but the spread is as large as the value
    text, verdict = _compare_fit(0.019116605, 0.00027, 0.018880406, b)
    assert verdict == INCONCLUSIVE and "covers zero" in text
    assert _compare_fit(0.00101794, 2.3e-05, 0.00149278, c)[1] == INCONCLUSIVE   # its c
    # the same value with a spread well below it agrees
    assert _compare_fit(0.019116605, 0.00027, 0.002, b)[1] == "agree"
    # the boundary: 2 sigma just below |value| agrees, 2 sigma equal to it does not
    assert _compare_fit(0.02, None, 0.0099, b)[1] == "agree"
    assert _compare_fit(0.02, None, 0.01, b)[1] == INCONCLUSIVE
    # with one replica (no spread) the fit's standard error is the sigma, and the rule holds for it too
    assert _compare_fit(0.001018, 0.0015, None, c)[1] == INCONCLUSIVE
    # a value outside the tolerance still differs, however wide its spread
    assert _compare_fit(0.001, None, 0.001, b)[1] == "differ"
    # and a value far from the paper with a tight spread differs as before
    assert _compare_fit(0.004586, None, 0.00067, b)[1] == "differ"


def test_report_calls_a_spread_as_large_as_the_value_inconclusive(tmp_path):
    folder = synthetic_c2_run(tmp_path / "c2", noise=0.5, seed=1)
    an = analyze_run(folder, figures=False)
    light = an["escape"]["groups"][0]["species"]["light"]
    b = light["fit"]["b"]
    assert light["replica_b"]["std"] < 0.5 * b          # the synthetic replicas agree closely
    light["replica_b"]["std"] = 0.6 * b                 # 2 sigma larger than the value itself
    (folder / "analysis.json").write_text(json.dumps(an))
    text = write_report(tmp_path / "out", {"c2": folder}).read_text()
    row = next(line for line in text.splitlines() if line.startswith("| C2 fitted b"))
    cells = [c.strip() for c in row.strip("|").split("|")]
    assert cells[3] == "inconclusive" and "covers zero" in cells[2]
    row_c = next(line for line in text.splitlines() if line.startswith("| C2 fitted c"))
    assert [c.strip() for c in row_c.strip("|").split("|")][3] == "agree"   # c's spread is small
    where = text.split("## Where we differ from the paper")[1].split("\n## ")[0]
    assert "inconclusive, not agreement: C2 fitted b" in where
    assert "C2 fitted c" not in where
    assert '"inconclusive" instead of agree when 2 sigma >= |value|' in text   # the rule is stated
