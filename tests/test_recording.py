"""Run folders: manifest contents, records that agree with the snapshots, failures, atomic files.

Runs are tiny (a few spheres, ~0.1 s) on the CPU with one thread; each costs two kernel compiles.
"""

import csv
import json

import numpy as np
import pytest

from taichi_seg.errors import SimulationError, TaichiSegError
from taichi_seg.params import load_params
from taichi_seg.recording import Schedule, run_scenario
from taichi_seg.runfolder import MANIFEST, SNAPSHOTS, TIMESERIES, TIMESERIES_HEADER, RunFolder
from taichi_seg.scenarios import resolve

pytest.importorskip("taichi")

#: Keys docs/CONTRACT.md promises in every manifest.
CONTRACT_KEYS = {"scenario", "variant", "params", "replica_params", "groups", "seeds", "replicas", "n_slots", "arch",
                 "precision", "versions", "git_revision", "start_time", "end_time", "wall_seconds", "seconds",
                 "status", "reason", "crest_x", "box", "command"}

TINY = dict(seconds=0.1, sample_every=0.01, snapshot_times=[0.05], snapshot_every=0.02, equilibration=0.01,
            arch="cpu", threads=1, checkpoint_every=0)


@pytest.fixture(scope="module")
def spread_run(tmp_path_factory):
    """C2 with 6 + 6 spheres spread over the whole plate (both sides of the crest), 2 replicas."""
    root = tmp_path_factory.mktemp("rec")
    (root / "spread.toml").write_text('extends = "c2"\ndescription = "c2 over the whole plate"\n'
                                      '[start]\nx = [0.0, 1.0]\nfill = "random"\n')
    path = run_scenario(root / "spread.toml", n_smooth=6, n_rough=6, replicas=2, seed=3,
                        overrides={"drive.amplitude": 0.03}, out=root / "run", command=["test"], **TINY)
    return path


def test_manifest_contents(spread_run):
    m = json.loads((spread_run / MANIFEST).read_text())
    assert CONTRACT_KEYS <= set(m)
    assert (m["scenario"], m["variant"], m["status"], m["reason"]) == ("spread", None, "completed", None)
    assert m["seeds"] == [3, 4] and m["replicas"] == 2 and m["n_slots"] == 12
    assert m["replica_params"] == [{}, {}] and m["groups"] == [{}, {}]
    p = load_params("c2", {"drive.amplitude": 0.03})
    assert m["params"] == json.loads(json.dumps(p.to_dict()))
    assert m["crest_x"] == pytest.approx(p.crest_x) and m["box"] == {"length": 0.2873, "width": 0.1123}
    assert (m["arch"], m["precision"], m["mode"], m["threads"]) == ("cpu", "f64", "serial", 1)
    assert set(m["versions"]) == {"taichi", "numpy", "python", "taichi_seg"}
    assert m["seconds"] == 0.1 and m["wall_seconds"] > 0 and m["end_time"] and m["command"] == ["test"]
    assert m["equilibration"]["max_overlap_after"][0] < p.numerics.max_overlap
    assert not list(spread_run.rglob("*.tmp"))


def test_counts_equal_recount_from_snapshots(spread_run):
    with open(spread_run / TIMESERIES, newline="") as fh:
        rows = list(csv.DictReader(fh))
    assert tuple(rows[0]) == TIMESERIES_HEADER  # the data columns, then the run's identity
    times = sorted({float(r["time"]) for r in rows})
    assert len(times) == 11 and len(rows) == 22  # t = 0, 0.01, ..., 0.1 for 2 replicas
    z = np.load(spread_run / SNAPSHOTS)
    assert list(z["time"]) == pytest.approx([0.0, 0.02, 0.04, 0.05, 0.06, 0.08, 0.1], abs=1e-5)
    crest = json.loads((spread_run / MANIFEST).read_text())["crest_x"]
    both_sides = False
    for k, t in enumerate(z["time"]):
        x, sp = z["position"][k][..., 0], z["species"][k]
        for r in range(2):
            row = next(row for row in rows if float(row["time"]) == t and int(row["replica"]) == r)
            smooth = int(np.sum((x[r] < crest) & (sp[r] == 0)))
            rough = int(np.sum((x[r] < crest) & (sp[r] == 1)))
            assert (int(row["n_left_smooth"]), int(row["n_left_rough"])) == (smooth, rough)
            both_sides |= 0 < smooth + rough < 12
    assert both_sides  # the recount is not trivially "everything on the left"


def test_c2_light_groups_recorded(tmp_path):
    path = run_scenario("c2-light", groups=[2, 3], replicas=2, out=tmp_path / "light", **TINY)
    m = json.loads((path / MANIFEST).read_text())
    assert [g["n0"] for g in m["groups"]] == [2, 2, 3, 3] and m["n_slots"] == 3 and m["seeds"] == [0, 1, 2, 3]
    z = np.load(path / SNAPSHOTS)
    assert list((z["species"][0] == 0).sum(axis=1)) == [2, 2, 3, 3]
    assert list(z["active"][0].sum(axis=1)) == [2, 2, 3, 3]


def test_failed_run_is_marked_with_reason(tmp_path):
    with pytest.raises(SimulationError, match="marked failed"):
        run_scenario("c2", n_smooth=20, n_rough=20, replicas=1, out=tmp_path / "bad",
                     overrides={"numerics.max_overlap": 1e-6, "drive.amplitude": 0.05}, **{**TINY, "equilibration": 0})
    m = json.loads((tmp_path / "bad" / MANIFEST).read_text())
    assert m["status"] == "failed" and "overlap" in m["reason"]
    assert (tmp_path / "bad" / TIMESERIES).exists()  # the rows before the failure are kept


@pytest.mark.parametrize("kwargs, message", [
    ({"scenario": "c9"}, "unknown scenario"),
    ({"variant": "nope"}, "no variant"),
    ({"overrides": {"drive.amplitudee": 1.0}}, "unknown parameter"),
    ({"overrides": {"drive.amplitude": -1.0}}, "drive.amplitude"),
    ({"n_smooth": 4000}, "do not fit"),
    ({"seconds": -1.0}, "seconds"),
    ({"arch": "tpu"}, "unknown arch"),
    ({"checkpoint_every": -1}, "checkpoint_every"),  # the argument (CLI: test_cli)
    ({"arch": "cuda"}, "CUDA was requested"),  # where there is no GPU (issue 11, item 11)
    ({"overrides": {"numerics.cell_capacity": 200_000_000}}, "memory"),
    ({"seconds": 1e12}, "time steps"),
])
def test_bad_inputs_leave_no_folder(tmp_path, kwargs, message):
    if kwargs.get("arch") == "cuda":
        from taichi_seg import runtime

        if runtime.cuda_available():
            pytest.skip("this machine has a GPU")
    kwargs = {"scenario": "c2", **kwargs}
    with pytest.raises(TaichiSegError, match=message):
        run_scenario(kwargs.pop("scenario"), out=tmp_path / "x", base=tmp_path / "rec", **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_unwritable_folder_is_one_clean_error(tmp_path):
    (tmp_path / "file").write_text("")
    with pytest.raises(TaichiSegError, match="cannot create run folder"):
        run_scenario("c2", out=tmp_path / "file" / "run")
    with pytest.raises(TaichiSegError, match="not empty"):
        run_scenario("c2", out=tmp_path)
    assert [p.name for p in tmp_path.iterdir()] == ["file"]


def test_schedule_puts_events_on_whole_steps():
    plan = resolve("c2", seconds=1.0, snapshot_times=[0.25, 5.0], snapshot_every=0.5, sample_every=0.1)
    s = Schedule.of(plan, 0.001)
    assert s.total == 1000 and len(s.samples) == 11 and s.snapshots == {0, 250, 500, 1000}
    events, step = [], 0
    while step < s.total:
        step = s.next_event(step)
        events.append(step)
    assert events == [100, 200, 250, 300, 400, 500, 600, 700, 800, 900, 1000]
    assert [e for e in events if s.is_snapshot(e)] == [250, 500, 1000]


def test_input_the_engine_rejects_leaves_no_folder(tmp_path, monkeypatch):
    # a ConfigError from the engine while preparing a fresh run is a bad input: no folder stays
    from taichi_seg.errors import ConfigError
    from taichi_seg.scenarios import protocol

    def reject(*args, **kwargs):
        raise ConfigError("engine says no")

    monkeypatch.setattr(protocol, "new_simulation", reject)
    with pytest.raises(ConfigError, match="engine says no"):
        run_scenario("c2", out=tmp_path / "run", **TINY)
    assert list(tmp_path.iterdir()) == []


def test_dense_start_beyond_the_engine_default_lattice(tmp_path):
    # 200 spheres at 80 % of a small box: the scenario lattice shrinks to fit, the engine's
    # default lattice would not (protocol.new_simulation works around it)
    small = {"box.length": 0.2873 / 5, "box.width": 0.1123 / 2}
    path = run_scenario("c1", n_smooth=100, n_rough=100, overrides=small, out=tmp_path / "run",
                        **{**TINY, "seconds": 0.02})
    m = json.loads((path / MANIFEST).read_text())
    assert m["status"] == "completed" and m["equilibration"]["lattice_spacing"][0] < 1.05


def test_movie_without_renderer_is_a_clean_error(tmp_path, monkeypatch, capsys):
    import sys

    from taichi_seg import cli

    monkeypatch.setitem(sys.modules, "taichi_seg.render", None)  # import fails as if not installed
    monkeypatch.setattr(cli, "GROUPS", (cli.runs,))
    assert cli.main(["run", "c2", "--movie", "--out", str(tmp_path / "run")]) == 2
    assert "--movie needs taichi_seg.render" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


class _Counter:
    """An observer that counts what it is shown (trigger: samples)."""
    trigger = "samples"

    def __init__(self, log):
        self.log = log

    def __call__(self, snap):
        self.log.append(("seen", snap.step))

    def close(self):
        self.log.append(("close",))

    def abort(self):
        self.log.append(("abort",))


def test_observers_see_their_trigger_and_are_closed(tmp_path):
    log, contexts = [], []

    def factory(context):
        contexts.append(context)
        return _Counter(log)

    path = run_scenario("c2", out=tmp_path / "run", observers=[factory], **TINY)
    rows = RunFolder.open(path).read_timeseries()
    n_samples = len({r[0] for r in rows})
    assert len(contexts) == 1 and contexts[0].folder == path and contexts[0].dt > 0
    assert [e[0] for e in log] == ["seen"] * n_samples + ["close"]
