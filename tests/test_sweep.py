"""Sweeps (issue 7): grids, batching, per-replica parameters, the sweep folder, resume, dask, CLI.

Every simulation here is tiny (3 + 3 spheres, tenths of a second) so the file runs in well under a
minute on two cores; the physics of the outcome is not tested here, only the machinery.
"""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np
import pytest

from taichi_seg import runfolder
from taichi_seg.errors import ConfigError, TaichiSegError
from taichi_seg.params import load_params
from taichi_seg.sweep import batch
from taichi_seg.sweep.core import SweepSpec, plan_sweep, run_sweep
from taichi_seg.sweep.executors import DaskExecutor, LocalExecutor, dask_available
from taichi_seg.sweep.grid import batches, expand, parse_axis, point_id, resolve_point
from taichi_seg.sweep.summary import crossings

TINY = dict(seconds=0.2, sample_every=0.05, equilibration=0.02, n_smooth=3, n_rough=3)


def tiny_spec(**kw):
    axes = kw.pop("axes", (parse_axis("drive.gamma=0.12,0.14"), parse_axis("species.rough.mu_r=0.003,0.005")))
    return SweepSpec("c2", axes=axes, seeds=kw.pop("seeds", 2), **{**TINY, **kw})


class CountingExecutor(LocalExecutor):
    """In-process executor that remembers how many replicas it was given."""

    def __init__(self):
        super().__init__(1)
        self.replicas = 0

    def map(self, fn, tasks):
        self.replicas += sum(len(t["replicas"]) for t in tasks)
        yield from super().map(fn, tasks)


# ---- grids (no Taichi) ---------------------------------------------------------------------------
def test_fixed_gamma_override_sets_the_amplitude():
    """--set drive.gamma=G: every point runs at Gamma G (through the amplitude), the spec keeps G."""
    spec = tiny_spec(axes=(parse_axis("species.rough.mu_r=0.003,0.005"),), overrides={"drive.gamma": 0.14})
    plan = plan_sweep(spec)
    assert [p.drive.gamma for p in plan.params] == pytest.approx([0.14, 0.14], rel=1e-12)
    assert "drive.gamma" not in plan.common and plan.common["drive.amplitude"] > 0
    assert [p.species[1].mu_r for p in plan.params] == [0.003, 0.005]
    with pytest.raises(ConfigError, match="drive.frequency"):
        plan_sweep(tiny_spec(axes=(parse_axis("drive.frequency=1.2,1.4"),), overrides={"drive.gamma": 0.14}))


def test_parse_axis_forms():
    a = parse_axis("drive.amplitude=0.010:0.030:5")
    assert a.key == "drive.amplitude" and np.allclose(a.values, [0.01, 0.015, 0.02, 0.025, 0.03])
    assert parse_axis("substrate.rolling_friction=force,deceleration").values == ("force", "deceleration")
    assert parse_axis("hill.absorbing_right_wall=true,false").values == (True, False)
    assert parse_axis("contact.restitution=0.9").values == (0.9,)
    for bad in ("drive.amplitude", "drive.amplitude=1:2:x", "=1:2:3", "drive.amplitude=1:2:0"):
        with pytest.raises(ConfigError):
            parse_axis(bad)


def test_grid_and_calibrate_errors_name_arguments_and_the_cli_its_flags(tmp_path):
    """Library errors name the argument (axis, axes, points, target); cli_flags words each as the
    command's option (--grid, --points, --target), so the CLI's lines are what they were."""
    from taichi_seg.cli.flags import in_flags
    from taichi_seg.sweep.calibrate import calibrate

    cases = [(lambda: parse_axis("drive.amplitude"), "axis 'drive.amplitude' must look like", "axis"),
             (lambda: expand([parse_axis("drive.amplitude=1,2")] * 2), "axes: a key is named twice", "axes"),
             (lambda: calibrate("c2", tmp_path / "cal", points=1), "points must be at least 2", "points"),
             (lambda: calibrate("c2", tmp_path / "cal", target="x"), "target must be one of", "target")]
    for call, library, argument in cases:
        with pytest.raises(ConfigError) as info:
            call()
        assert str(info.value).startswith(library) and info.value.argument == argument
        assert "--" not in str(info.value)
        flag = {"axis": "--grid", "axes": "--grid"}.get(argument, "--" + argument)
        assert in_flags(info.value, {"axis": "--grid", "axes": "--grid"}).startswith(flag + library[len(argument):])
    assert not (tmp_path / "cal").exists()


def test_gamma_pseudo_key_and_ids():
    base = load_params("c2")
    o = resolve_point({"drive.gamma": 0.13}, base)
    assert set(o) == {"drive.amplitude"}
    assert base.with_overrides(o).drive.gamma == pytest.approx(0.13, rel=1e-12)
    pts = expand([parse_axis("drive.gamma=0.12,0.13"), parse_axis("species.rough.mu_r=1e-3,2e-3,3e-3")])
    assert len(pts) == 6 and pts[0] == {"drive.gamma": 0.12, "species.rough.mu_r": 1e-3}
    assert point_id({"a": 1, "b": 2}) == point_id({"b": 2, "a": 1}) != point_id({"a": 1, "b": 3})


def test_batches_keep_incompatible_points_apart():
    base = load_params("c2")
    ps = [base.with_overrides(o) for o in (
        {"drive.amplitude": 0.017}, {"drive.amplitude": 0.019},
        {"substrate.rolling_friction": "force"}, {"contact.sphere_friction": 0.3})]
    groups = batches(ps, seeds=2, max_replicas=32)
    assert sorted(map(sorted, groups)) == [[0, 1], [2], [3]]
    # at most max_replicas replicas per batch, and at least min_batches batches
    assert all(len(g) * 2 <= 2 for g in batches(ps[:2], seeds=2, max_replicas=2))
    assert len(batches(ps[:2], seeds=1, max_replicas=32, min_batches=2)) == 2


def test_crossings_interpolate_with_seed_errors():
    c = crossings([0.10, 0.12, 0.14, 0.16], [0.0, 1.0, 1.0, 0.0], [0.1, 0.1, 0.1, 0.1])
    assert c["lo"] == pytest.approx(0.11) and c["hi"] == pytest.approx(0.15)
    assert c["lo_min"] < c["lo"] < c["lo_max"] and c["hi_min"] < c["hi"] < c["hi_max"]
    assert not crossings([1, 2], [0.1, 0.2], [0, 0])["found"]


# ---- batches on the engine ------------------------------------------------------------------------
def test_replica_with_own_parameters_equals_separate_run():
    """Replica 1 of a batch (other drive, mu, e, wall e than replica 0) evolves bit for bit as a
    batch that holds only it: per-replica parameters leak nothing between replicas."""
    dt = {"numerics.dt": 9.0e-6}
    a = {"point": "a", "overrides": {"drive.amplitude": 0.017, "contact.wall_restitution": 0.9}, "seed": 3}
    b = {"point": "b", "seed": 3, "overrides": {
        "drive.amplitude": 0.020, "species.smooth.mu_r": 1.6e-3, "species.rough.mu_k": 0.14,
        "contact.restitution": 0.93, "contact.wall_restitution": 0.5, "hill.right_slope_factor": 8.0}}
    kw = dict(seconds=0.25, sample_every=0.05, equilibration=0.02, overrides=dt, n_smooth=3, n_rough=3,
              keep_state=True)
    together = batch.run_batch(batch.task("c2", [a, b], **kw))
    alone = batch.run_batch(batch.task("c2", [b], **kw))
    assert together["error"] is None and alone["error"] is None
    assert together["replicas"][1]["n_left"] == alone["replicas"][0]["n_left"]
    np.testing.assert_array_equal(np.asarray(together["position"])[1], np.asarray(alone["position"])[0])
    np.testing.assert_array_equal(np.asarray(together["velocity"])[1], np.asarray(alone["velocity"])[0])
    # and the parameters did matter: replica 0 moved differently
    assert not np.array_equal(np.asarray(together["position"])[0], np.asarray(together["position"])[1])


def test_sweep_batch_replica_equals_run_scenario(tmp_path):
    """One start protocol (MODEL.md §9, scenarios.protocol.prepare): replica 1 of a sweep batch
    (its own seed and overrides, beside another point) takes bit for bit the path of
    ``taichi-seg run`` with that seed and those overrides: the same counts at every sample, the
    same positions and velocities at the end."""
    from taichi_seg.recording import run_scenario
    from taichi_seg.runfolder import RunFolder

    common = {"numerics.dt": 9.0e-6}
    own = {"drive.amplitude": 0.020, "species.smooth.mu_r": 1.6e-3, "contact.restitution": 0.93}
    a = {"point": "a", "overrides": {"drive.amplitude": 0.017}, "seed": 3}
    b = {"point": "b", "overrides": own, "seed": 5}
    kw = dict(seconds=0.25, sample_every=0.05, equilibration=0.02, n_smooth=3, n_rough=3)
    swept = batch.run_batch(batch.task("c2", [a, b], overrides=common, keep_state=True, **kw))
    path = run_scenario("c2", replicas=1, seed=5, overrides={**common, **own}, snapshot_times=[], snapshot_every=0,
                        threads=1, checkpoint_every=0, out=tmp_path / "run", **kw)
    folder = RunFolder.open(path)
    assert swept["error"] is None and folder.manifest["dt"] == swept["dt"]
    counts = [(float(r[2]), float(r[3])) for r in folder.read_timeseries()]
    assert counts == list(zip(*swept["replicas"][1]["n_left"]))
    end = folder.read_snapshots()[-1]
    np.testing.assert_array_equal(end["position"][0], np.asarray(swept["position"])[1])
    np.testing.assert_array_equal(end["velocity"][0], np.asarray(swept["velocity"])[1])


def test_tiny_sweep_end_to_end_and_resume(tmp_path):
    spec = tiny_spec()
    ex = CountingExecutor()
    out = run_sweep(spec, tmp_path / "sw", ex, log=lambda s: None)
    assert ex.replicas == 8
    rows = list(csv.DictReader(open(out / "sweep.csv")))
    assert len(rows) == 4
    for col in ("drive.gamma", "species.rough.mu_r", "gamma", "b", "b_err", "c", "c_err",
                "light_end_mean", "dark_end_mean", "S_mean", "S_std"):
        assert col in rows[0]
    assert float(rows[0]["gamma"]) == pytest.approx(0.12)
    for f in ("fig_heatmap.png", "fig_escape_panels.png", "report.md", "report.json"):
        assert (out / f).exists(), f
    assert "Gamma window" in (out / "report.md").read_text()
    manifest = json.loads((out / "sweep.json").read_text())
    assert manifest["status"] == "completed" and len(manifest["points"]) == 4

    # resume: nothing left to run
    ex2 = CountingExecutor()
    run_sweep(spec, out, ex2, log=lambda s: None)
    assert ex2.replicas == 0
    # lose one point: only its seeds run again, and the table is whole again
    plan = plan_sweep(spec)
    (out / "points" / f"{plan.ids[2]}.json").unlink()
    ex3 = CountingExecutor()
    run_sweep(spec, out, ex3, log=lambda s: None, figures=False)
    assert ex3.replicas == 2
    assert len(list(csv.DictReader(open(out / "sweep.csv")))) == 4
    # a folder with other run settings is refused
    with pytest.raises(Exception, match="other settings"):
        run_sweep(tiny_spec(seconds=0.3), out, CountingExecutor(), log=lambda s: None)


def test_a_stopped_batch_goes_on_from_its_checkpoint_bit_for_bit(tmp_path, capsys, monkeypatch):
    """A batch with a checkpoint path (sweep/batch.py) started again goes on from its checkpoint
    and ends as the batch that never stopped: the same counts at every sample, the same positions
    and velocities. A checkpoint of another task (another seed) or a damaged one is not used; one
    this engine cannot load, or a disk too full to checkpoint on, does not stop the batch."""
    ckpt = tmp_path / "batch.npz"
    a = {"point": "a", "overrides": {"drive.amplitude": 0.017}, "seed": 3}
    b = {"point": "b", "overrides": {"drive.amplitude": 0.020, "contact.restitution": 0.93}, "seed": 5}
    kw = dict(seconds=0.25, sample_every=0.05, equilibration=0.02, overrides={"numerics.dt": 9.0e-6},
              n_smooth=3, n_rough=3, keep_state=True, checkpoint=ckpt, checkpoint_every=1e-9)
    t = batch.task("c2", [a, b], **kw)
    whole = batch.run_batch(t)  # checkpoints at every sample but the last: the file holds t = 0.2 s
    assert whole["error"] is None and whole["resumed_from"] is None and ckpt.is_file()
    progress = re.findall(r"sweep: batch of 2 replicas at ([0-9.]+) of ([0-9.]+) simulated s, \d+ s wall, "
                          r"~\d+ s to go \(checkpoint batch.npz\)", capsys.readouterr().err)
    assert progress and progress[-1][0] == "0.2", progress  # each checkpoint says where the batch is
    assert float(progress[-1][1]) == pytest.approx(0.25, abs=0.051)  # of the run's 0.25 s
    again = batch.run_batch(t)
    assert again["resumed_from"]["time"] == pytest.approx(0.2, abs=1e-4) and again["resumed_from"]["step"] > 0
    assert again["time"] == whole["time"]
    assert [r["n_left"] for r in again["replicas"]] == [r["n_left"] for r in whole["replicas"]]
    assert [r["anatomy"] for r in again["replicas"]] == [r["anatomy"] for r in whole["replicas"]]
    np.testing.assert_array_equal(np.asarray(again["position"]), np.asarray(whole["position"]))
    np.testing.assert_array_equal(np.asarray(again["velocity"]), np.asarray(whole["velocity"]))
    assert again["wall_seconds"] > whole["wall_seconds"] * 0.5  # the first session's wall is counted
    # whose checkpoint it is: the task's identity (every setting, replica and seed), read before use
    other = batch.task("c2", [a, {**b, "seed": 6}], **kw)
    assert batch.BatchCheckpoint(ckpt, t, 1.0).load() is not None
    assert batch.BatchCheckpoint(ckpt, other, 1.0).load() is None  # another task's: it starts afresh
    assert batch.BatchCheckpoint(ckpt, {**t, "checkpoint_every": 5.0}, 1.0).load() is not None  # not what runs
    ckpt.write_bytes(b"PK\x03\x04 not a checkpoint")
    assert batch.BatchCheckpoint(ckpt, t, 1.0).load() is None  # damaged: afresh too
    # readable and of this task, but not an engine state this engine can load (keys missing), and
    # the disk full for the checkpoints written on: the batch starts afresh, runs on, and ends as
    # the batch that never stopped
    np.savez(ckpt, meta=np.asarray(json.dumps({"identity": batch.identity(t), "task": {}, "step": 5, "time": 0.1})),
             **{"state.species": np.zeros((2, 6), np.int32), "counts.times": np.zeros(1),
                "counts.counts": np.zeros((1, 2, 2)), "counts.n0": np.zeros((2, 2), np.int64)})

    def full_disk(path, arrays):
        raise TaichiSegError(f"cannot write {path}: no space left on device")

    monkeypatch.setattr(runfolder, "atomic_savez", full_disk)
    capsys.readouterr()
    afresh = batch.run_batch(t)
    err = capsys.readouterr().err
    assert afresh["resumed_from"] is None and "cannot be used" in err and "starts afresh" in err, err
    assert err.count("runs on without checkpoints") == 1, err  # said once, then no more tries
    assert [r["n_left"] for r in afresh["replicas"]] == [r["n_left"] for r in whole["replicas"]]
    np.testing.assert_array_equal(np.asarray(afresh["position"]), np.asarray(whole["position"]))


def test_a_checkpoint_belongs_to_the_parameters_resolved_now(tmp_path):
    """identity() covers each replica's parameters as resolved from the scenario file, so a
    checkpoint taken before the file was edited is not used (sweep/batch.py)."""
    scenario = tmp_path / "mine.toml"
    text = 'config = "c2"\n[spheres]\nn_smooth = 3\nn_rough = 3\n[overrides]\n"contact.restitution" = 0.9\n'
    scenario.write_text(text)
    kw = dict(seconds=0.25, sample_every=0.05, equilibration=0.02)
    reps = [{"point": "a", "overrides": {}, "seed": 0}]
    before = batch.identity(batch.task(str(scenario), reps, **kw))
    assert batch.identity(batch.task(str(scenario), reps, **kw)) == before  # the same file: the same
    scenario.write_text(text.replace("0.9", "0.8"))
    assert batch.identity(batch.task(str(scenario), reps, **kw)) != before


def test_only_checkpoints_of_no_further_use_are_removed(tmp_path):
    """At a sweep's end, batches/ keeps the checkpoint of a stopped batch whose points are not yet
    written (another grid's, in the same folder) and drops those whose points are all written,
    unreadable ones and partial writes (sweep/core.py)."""
    from taichi_seg.sweep import core

    where = tmp_path / core.BATCHES
    where.mkdir()

    def ckpt(name, points):
        meta = {"identity": name, "task": {"replicas": [{"point": p, "seed": 0} for p in points]}, "step": 1, "time": 1.0}
        np.savez(where / f"{name}.npz", meta=np.asarray(json.dumps(meta)))

    ckpt("written", ["p1", "p2"])
    ckpt("stopped", ["p2", "q9"])  # q9 not written yet
    (where / "damaged.npz").write_bytes(b"not a zip")
    (where / "partial.npz.tmp").write_bytes(b"half")

    class Folder:
        path = tmp_path

        @staticmethod
        def done():
            return {"p1", "p2"}

    core._drop_checkpoints(Folder)
    assert sorted(p.name for p in where.iterdir()) == ["stopped.npz"]
    (where / "stopped.npz").unlink()
    ckpt("written", ["p1"])
    core._drop_checkpoints(Folder)
    assert not where.exists()  # nothing left of use: the folder goes too


def test_a_stopped_sweep_goes_on_from_its_batches_checkpoints(tmp_path, monkeypatch):
    """Stopped (here: Ctrl-C after its second checkpoint) and run again, a sweep's batch goes on
    from its checkpoint in batches/ and the table is the one of a sweep that never stopped; the
    checkpoint is gone once its points are written."""
    spec = tiny_spec(axes=(parse_axis("drive.gamma=0.12,0.14"),), seeds=1, checkpoint_every=1e-9)
    saves, save = [], batch.BatchCheckpoint.save

    def stop_after_two(self, sim):
        save(self, sim)
        saves.append(sim.time)
        if len(saves) == 2:
            raise KeyboardInterrupt

    monkeypatch.setattr(batch.BatchCheckpoint, "save", stop_after_two)
    out = tmp_path / "sw"
    with pytest.raises(KeyboardInterrupt):
        run_sweep(spec, out, LocalExecutor(1), log=lambda s: None, figures=False)
    assert len(list((out / "batches").glob("*.npz"))) == 1 and not list((out / "points").glob("*.json"))
    monkeypatch.setattr(batch.BatchCheckpoint, "save", save)
    said = []
    run_sweep(spec, out, LocalExecutor(1), log=said.append, figures=False)
    assert any("go on from their batch's checkpoint at 0.1 s" in m for m in said), said
    assert not (out / "batches").exists()
    never = run_sweep(spec, tmp_path / "never", LocalExecutor(1), log=lambda s: None, figures=False)
    rows = lambda f: [{k: v for k, v in r.items()} for r in csv.DictReader(open(f / "sweep.csv"))]  # noqa: E731
    assert rows(out) == rows(never)


@pytest.mark.slow  # ~55 s: starts a dask LocalCluster (CI runs it in the slow pass)
@pytest.mark.skipif(not dask_available(),
                    reason="dask.distributed is not installed (pip install 'taichi-seg[cluster]')")
def test_dask_local_cluster_two_workers(tmp_path):
    spec = tiny_spec(axes=(parse_axis("drive.gamma=0.12,0.14"),), seeds=1)
    out = run_sweep(spec, tmp_path / "dask", DaskExecutor(None, workers=2), log=lambda s: None, figures=False)
    ref = run_sweep(spec, tmp_path / "local", LocalExecutor(1), log=lambda s: None, figures=False)
    got = list(csv.DictReader(open(out / "sweep.csv")))
    want = list(csv.DictReader(open(ref / "sweep.csv")))
    assert len(got) == 2 and got == want  # the same numbers, whoever ran them
    hosts = {json.loads(p.read_text())["host"] for p in (out / "points").glob("*.json")}
    assert hosts  # recorded where each point ran


# ---- CLI --------------------------------------------------------------------------------------------
def test_cli_sweep_threshold_calibrate(tmp_path, capsys):
    from taichi_seg.cli import main

    tiny = ["--n-smooth", "3", "--n-rough", "3", "--equilibration", "0.02", "--sample-every", "0.05", "--workers", "1"]
    assert main(["sweep", "c2", "--grid", "drive.gamma=0.12,0.14", "--seeds", "1", "--seconds", "0.1",
                 "--out", str(tmp_path / "s"), *tiny]) == 0
    assert (tmp_path / "s" / "sweep.csv").exists()
    assert main(["threshold", "c2", "--gamma", "0.12,0.14", "--seconds", "0.1", "--json",
                 str(tmp_path / "t.json")]) == 0
    th = json.loads((tmp_path / "t.json").read_text())
    assert set(th["threshold"]) == {"smooth", "rough"} and len(th["gammas"]) == 2
    assert main(["calibrate", "c2", "--points", "2", "--seconds", "0.1", "--coarse-seconds", "0.1", "--seeds", "1",
                 "--choices", "substrate.rolling_friction=deceleration",
                 "--choices", "substrate.rolling_friction_while_sliding=false",
                 "--choices", "hill.absorbing_right_wall=false",
                 "--out", str(tmp_path / "c"), "--result", str(tmp_path / "c.json"), *tiny]) == 0
    res = json.loads((tmp_path / "c.json").read_text())
    assert {"name", "how", "overrides", "misfit", "verdict"} <= set(res)
    assert main(["sweep", "c2", "--seconds", "0.1"]) == 2  # no --grid: one-line error


# ---- issue 23, case 6: every axis value is checked as --set checks it, before anything runs -------
_SWEEP = ["sweep", "c2", "--seeds", "1", "--seconds", "0.1", "--workers", "1", "--no-figures"]
_CALIBRATE = ["calibrate", "c2", "--points", "2", "--seconds", "0.1", "--workers", "1"]


@pytest.mark.parametrize("argv, needles", [
    # the reproduction: words for a number, and a key that drive.gamma (the default box) overrides
    (_CALIBRATE + ["--choices", "drive.amplitude=a,b"], ("drive.amplitude (in --choices)", "drive.gamma")),
    (_CALIBRATE + ["--fix", "drive.amplitude=0.02"], ("drive.amplitude (in --fix)", "drive.gamma")),
    (_CALIBRATE + ["--choices", "species.smooth.mu_r=a,b"], ("--choices: species.smooth.mu_r must be a number",)),
    (_CALIBRATE + ["--range", "species.smooth.mu_r=nan:0.02"], ("--range", "finite")),
    (_CALIBRATE + ["--range", "species.smooth.mu_r=0.003:0.001"], ("--range", "reversed")),
    (_CALIBRATE + ["--range", "species.smooth.mu_r=1e-3:2e-3", "--range", "species.smooth.mu_r=1e-3:3e-3"],
     ("--range gives species.smooth.mu_r twice",)),
    (_CALIBRATE + ["--fix", "hill.right_slope_factor=6", "--range", "hill.right_slope_factor=5:9"],
     ("hill.right_slope_factor is given twice (in --fix and in --range)",)),
    (_CALIBRATE + ["--range", "substrate.rolling_friction=0:1"], ("--range: substrate.rolling_friction",)),
    (_SWEEP + ["--grid", "drive.amplitude=a,b"], ("--grid: drive.amplitude must be a number",)),
    (_SWEEP + ["--grid", "drive.amplitude=nan,0.02"], ("--grid: drive.amplitude = nan", "finite")),
    (_SWEEP + ["--grid", "drive.amplitude=0.03:0.01:3"], ("reversed",)),
    (_SWEEP + ["--grid", "drive.gamma=0.12,0.14", "--set", "drive.amplitude=0.02"],
     ("drive.amplitude (in --set) and drive.gamma (in --grid)",)),
    (_SWEEP + ["--grid", "species.rough.mu_r=3e-3,5e-3", "--set", "species.rough.mu_r=4e-3"],
     ("species.rough.mu_r is given twice (in --set and in --grid)",)),
    (_SWEEP + ["--grid", "drive.gamma=0.12,0.14", "--set", "hill.height=1", "--set", "hill.height=2"],
     ("--set gives hill.height twice",)),
])
def test_sweep_and_calibrate_check_every_axis_value(tmp_path, capsys, argv, needles):
    from taichi_seg.cli import main

    out = tmp_path / "out"
    assert main([*argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("taichi-seg: error:") and len(err.strip().splitlines()) == 1, err
    assert all(n in err for n in needles), err
    assert not out.exists()  # refused before any folder or table.csv


def test_a_point_with_amplitude_and_gamma_is_refused():
    with pytest.raises(ConfigError, match="drive.gamma overrides the amplitude"):
        resolve_point({"drive.gamma": 0.13, "drive.amplitude": 0.01}, load_params("c2"))


# ---- issue 23, case 7: damaged sweep files are named, never an internal error ----------------------
def test_damaged_sweep_files_are_named(tmp_path, capsys):
    from taichi_seg.errors import TaichiSegError

    spec = tiny_spec(axes=(parse_axis("drive.gamma=0.12,0.14"),), seeds=1)
    out = run_sweep(spec, tmp_path / "sw", LocalExecutor(1), log=lambda s: None, figures=False)
    npz = out / "points" / f"{plan_sweep(spec).ids[0]}.npz"
    npz.write_bytes(npz.read_bytes()[:100])  # a truncated point: on a rerun it runs again, with a note
    capsys.readouterr()
    ex = CountingExecutor()
    run_sweep(spec, out, ex, log=lambda s: None, figures=False)
    err = capsys.readouterr().err
    assert ex.replicas == 1 and f"note: {npz}: unreadable" in err and "runs again" in err
    assert len(list(csv.DictReader(open(out / "sweep.csv")))) == 2
    for text in ('{"kind": "sw', "[1, 2]"):  # a corrupt sweep.json, or not a sweep's
        (out / "sweep.json").write_text(text)
        named = re.escape(str(out / "sweep.json")) + ": (unreadable|not a taichi-seg)"
        with pytest.raises(TaichiSegError, match=named):
            run_sweep(spec, out, CountingExecutor(), log=lambda s: None, figures=False)


def test_a_point_is_strict_json_and_its_nan_comes_back(tmp_path):
    """A fit that failed is NaN in the row: written null (strict JSON), read back as NaN."""
    import math

    from taichi_seg.sweep.folder import SweepFolder

    folder = SweepFolder(tmp_path / "sw")
    arrays = {"time": np.arange(3.0), "n_left": np.zeros((1, 2, 3)), "n0": np.ones((1, 2))}
    folder.write_point("p0", {"status": "completed", "row": {"S_mean": math.nan, "b": np.float64(0.5),
                                                             "regime": ""}}, arrays)
    text = (folder.points / "p0.json").read_text()
    assert "NaN" not in text and json.loads(text)["row"]["S_mean"] is None
    meta, _ = folder.read_point("p0")
    assert math.isnan(meta["row"]["S_mean"]) and meta["row"]["b"] == 0.5 and meta["row"]["regime"] == ""
    assert folder.done() == {"p0"}
