"""The study scripts under docs/results: the parts that decide which runs a study makes.

docs/results/c2-matched/match.py (issue 21, MODEL.md section 13's matched-light comparison): a
screen whose best light match sits on its Gamma grid's edge goes on past that edge, and a rerun
continues the extensions it already made instead of naming a new one after its loop counter.
docs/results/c1-mixing/rank.py (issue 20): a Ctrl-C stops it cleanly, the run checkpointed and logged.
"""

import importlib.util
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]


def _script(study: str, name: str):
    """docs/results/<study>/<name>.py, imported."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "docs" / "results" / study / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _match():
    return _script("c2-matched", "match")


def _points(gammas, rate_per_gamma):
    """Screen points whose light fraction decays at rate_per_gamma * (Gamma - 0.10) per second."""
    t = np.arange(0.0, 301.0, 5.0)
    pts = []
    for g in gammas:
        f = np.exp(-rate_per_gamma * (g - 0.10) * t)[None, :].repeat(2, 0)
        pts.append({"gamma": g, "time": t, "light": f, "dark": f})
    return pts


def test_a_best_match_on_an_edge_extends_the_screen_past_that_edge():
    m = _match()
    grid = [0.14, 0.15, 0.16, 0.17]
    assert m.extension(_points(grid, 0.02)) == ("up", "0.18000,0.19000,0.20000")  # light too slow everywhere
    assert m.extension(_points(grid, 1.0)) == ("down", "0.11000,0.12000,0.13000")  # light too fast everywhere
    inner = _points([0.12, 0.14, 0.16, 0.18, 0.20], 0.08)  # light misfit least at 0.18, inside the grid
    assert int(np.argmin([m.misfit(p) for p in inner])) == 3
    assert m.extension(inner) is None
    assert m.extension(_points([0.28, 0.29, 0.30], 0.001)) is None  # GAMMA_RANGE's edge: no further


def test_extensions_are_numbered_after_the_finished_ones(tmp_path):
    m = _match()
    option = tmp_path / "opt"
    (option / "stage1" / "points").mkdir(parents=True)
    assert m.extension_folder(option, "up") == option / "stage1-up1"
    (option / "stage1-up1" / "points").mkdir(parents=True)  # started, no finished point: run it again
    assert m.extension_folder(option, "up") == option / "stage1-up1"
    (option / "stage1-up1" / "points" / "a.json").write_text(json.dumps({}))
    assert m.extension_folder(option, "up") == option / "stage1-up2"
    for k in (2, 3):
        (option / f"stage1-up{k}" / "points").mkdir(parents=True)
        (option / f"stage1-up{k}" / "points" / "a.json").write_text("{}")
    assert m.extension_folder(option, "up") is None  # MAX_EXTENSIONS reached


def test_rank_stopped_with_ctrl_c_lets_the_run_checkpoint_logs_it_and_starts_no_further_option(tmp_path, monkeypatch):
    """docs/results/c1-mixing/rank.py (issue 20): Ctrl-C while a run goes is passed on to the run
    (it checkpoints on SIGINT), the launch is logged in runs.log with its wall time, and the next
    option is not started."""
    rank = _script("c1-mixing", "rank")
    said = tmp_path / "child-was-interrupted"
    child = [sys.executable, "-c", "import signal, sys, time\n"
             f"signal.signal(signal.SIGINT, lambda *a: (open({str(said)!r}, 'w').close(), sys.exit(130)))\n"
             "print('up', flush=True)\ntime.sleep(60)"]
    real_popen = subprocess.Popen

    def popen(cmd, **kw):  # the child, up and waiting, before rank.py's first poll
        proc = real_popen(child, stdout=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "up"
        return proc

    def ctrl_c(seconds):
        raise KeyboardInterrupt

    monkeypatch.setattr(rank.subprocess, "Popen", popen)
    monkeypatch.setattr(rank.time, "sleep", ctrl_c)
    with pytest.raises(SystemExit) as stop:
        rank.main(["run", "--out", str(tmp_path / "out"), "--only", "vf,tilt-x"])
    assert stop.value.code == 130 and said.exists()  # the run was told, and went
    log = [json.loads(line) for line in (tmp_path / "out" / "runs.log").read_text().splitlines()]
    assert [(e["option"], e["rc"]) for e in log] == [("vf", 130)]  # logged; tilt-x never started


def test_rank_runs_the_base_seed_check_at_seeds_2_and_3_and_the_options_at_0_and_1(tmp_path, monkeypatch):
    """docs/results/c1-mixing/rank.py (issue 20): the base's seed-spread row (``base-s2``) is the
    ideal plate with no override at seeds 2 and 3; an option keeps the base's seeds 0 and 1."""
    rank = _script("c1-mixing", "rank")
    launched, real_popen = [], subprocess.Popen

    def popen(cmd, **kw):  # a child that exits at once, as a completed run would
        launched.append(cmd)
        return real_popen([sys.executable, "-c", "pass"])

    monkeypatch.setattr(rank.subprocess, "Popen", popen)
    monkeypatch.setattr(rank.time, "sleep", lambda s: None)
    rank.main(["run", "--out", str(tmp_path / "out"), "--only", "base-s2,vf"])
    (base, vf) = launched
    assert base[base.index("--seed") + 1] == "2" and base[base.index("--replicas") + 1] == "2"
    assert "--set" not in base
    assert vf[vf.index("--seed") + 1] == "0" and "contact.vertical_friction=true" in vf


def test_rank_pools_two_seed_pairs_into_the_four_seed_mean_and_se():
    """docs/results/c1-mixing/rank.py (issue 20): the 4-seed base row is the mean and standard error
    of the four seeds' values, from the two 2-seed rows alone."""
    rank = _script("c1-mixing", "rank")
    import numpy as np

    x, y = np.array([0.9, 0.5]), np.array([0.7, 0.4])
    se = lambda v: v.std(ddof=1) / np.sqrt(len(v))  # noqa: E731
    a = {"msd_rate_120_360": (x.mean(), se(x)), "mixing_at": {"360": 0.2}, "reached": 960.0, "folder": "base"}
    b = {"msd_rate_120_360": (y.mean(), se(y)), "mixing_at": {"360": 0.1}, "reached": 360.0}
    got = rank.pooled(a, b)
    xy = np.concatenate([x, y])
    assert got["msd_rate_120_360"] == pytest.approx((xy.mean(), se(xy)), rel=1e-12)
    assert got["mixing_at"] == {"360": pytest.approx(0.15)} and got["reached"] == 360.0
    assert "folder" not in got
    z = np.array([1.1, 0.2])  # a third pair pools on to the six seeds' mean and se
    c = {"msd_rate_120_360": (z.mean(), se(z)), "mixing_at": {"360": 0.3}, "reached": 360.0}
    got = rank.pooled(got, c, 4, 2)
    xyz = np.concatenate([x, y, z])
    assert got["msd_rate_120_360"] == pytest.approx((xyz.mean(), se(xyz)), rel=1e-12)
    assert got["mixing_at"]["360"] == pytest.approx(0.2)


def test_mean_and_se_are_written_as_numbers_a_reader_can_take_in():
    """benchmarks/convergence/summarize.py's mean ± se (every table of the C1 studies): one
    significant figure of the se, a se of 10 or more as a whole number (not 1e+01), none if unknown."""
    rank = _script("c1-mixing", "rank")
    fmt = rank.fmt_mean_se
    assert fmt((155.66, 11.2)) == "156 ± 11" and fmt((144.0, 2.1)) == "144 ± 2"
    assert fmt((0.00051, 0.00021)) == "0.00051 ± 0.0002" and fmt((0.5, math.nan)) == "0.5"
    assert fmt((math.nan, math.nan)) == "–"


def test_rank_gives_each_seed_of_the_ideal_plate_its_own_row_and_time_to_mix():
    """docs/results/c1-mixing/rank.py (issue 20 item 4b): each seed of the base pairs gets its
    mixing index at 240 / 360 s and when a line through its mixing index reaches 0.9; a pair run
    past 360 s also gets the line through all of it; a pair not yet at 360 s is left out."""
    rank = _script("c1-mixing", "rank")
    t = [0.0, 30.0, 60.0, 120.0, 240.0, 360.0, 600.0, 960.0]
    fast = [0.1 + 0.001 * x for x in t]                         # reaches 0.9 at 800 s
    bent = [0.0 if x < 360 else 0.002 * (x - 360) for x in t]  # flat to 360 s, then rising
    rows = {"base": {"reached": 960.0, "times": t, "mixing_by_replica": [fast, bent], "seeds": [0, 1]},
            "base-s2": {"reached": 360.0, "times": t[:6], "mixing_by_replica": [fast[:6], fast[:6]]},
            "base-s4": {"reached": 240.0, "times": t[:5], "mixing_by_replica": [fast[:5], fast[:5]]}}
    got = rank.seed_rows(rows)
    assert [(e["row"], e["seed"]) for e in got] == [("base", 0), ("base", 1), ("base-s2", 2), ("base-s2", 3)]
    assert got[0]["line_120_360_min"] == pytest.approx(800 / 60) and got[0]["mixing_360"] == pytest.approx(0.46)
    assert got[0]["line_120_end_min"] == pytest.approx(800 / 60) and got[0]["mixing_end"] == pytest.approx(1.06)
    assert got[1]["line_120_360_min"] == math.inf and math.isfinite(got[1]["line_120_end_min"])
    assert "line_120_end_min" not in got[2]


def test_rank_reads_each_seed_of_a_row_at_360_s():
    """docs/results/c1-mixing/rank.py (issue 20): a row's per-seed mixing index at 360 s and its
    slope over 120-360 s, only once the row has reached 360 s."""
    rank = _script("c1-mixing", "rank")
    t = [0.0, 60.0, 120.0, 240.0, 360.0]
    v = {"reached": 360.0, "times": t, "seeds": [4, 5],
         "mixing_by_replica": [[0, 0, 0.1, 0.2, 0.34], [0, 0, 0.05, 0.1, 0.11]]}
    e = rank.by_seed(v)
    assert e["seeds"] == [4, 5] and e["mixing_360"] == [0.34, 0.11]
    assert e["slope_120_360"] == pytest.approx([0.001, 0.00025])
    assert rank.by_seed(v | {"reached": 240.0}) is None and rank.by_seed({"reached": 360.0}) is None
