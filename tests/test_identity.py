"""Run identity (issue 23, cases 1-5): the parts of a run folder prove that they belong together.

Every record (manifest, checkpoints, timeseries.csv, snapshots.npz, anatomy.npz) carries the run's
identity. resume uses only the run's own parts: a checkpoint of another run is passed over with a
note; records of another run, records that are not continuous and a manifest edited after the run
began are refused with one line naming the file (and the line); a missing checkpoints/ is made
again. The runs are C2 with 5 + 5 spheres (3 + 3 for the other sphere count), one replica, 3 s, on
one CPU thread; the interrupted one stops at t = 1.6 s, and every resume that completes must end
bit-identical to the uninterrupted reference.
"""

import json
import shutil

import numpy as np
import pytest

from taichi_seg import cli
from taichi_seg.params import load_params
from taichi_seg.runfolder import (ANATOMY, CHECKPOINTS, IDENTITY, LOCK, MANIFEST, RUN_COLUMN, SNAPSHOTS, TIMESERIES,
                                  RunFolder, read_npz)

pytest.importorskip("taichi")

RUN = dict(n_smooth=5, n_rough=5, replicas=1, seconds=3.0, sample_every=0.2, snapshot_every=1.0,
           equilibration=0.01, threads=1, arch="cpu", overrides={"drive.amplitude": 0.03})


class _StopAt:
    """An observer that interrupts the run (as Ctrl-C does) at its first sample from ``t`` [s] on."""
    trigger = "samples"

    def __init__(self, t):
        self.t = t

    def __call__(self, snap):
        if snap.time >= self.t:
            raise KeyboardInterrupt()

    def close(self):
        pass

    def abort(self):
        pass


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The interrupted run (a checkpoint at every event), its uninterrupted reference, and runs
    with another seed and dt and with another sphere count (3 + 3), interrupted at t = 0.8 s."""
    from taichi_seg.recording import run_scenario

    root = tmp_path_factory.mktemp("identity")
    with pytest.raises(KeyboardInterrupt):
        run_scenario("c2", out=root / "interrupted", checkpoint_every=1e-9,
                     observers=[lambda context: _StopAt(1.6)], **RUN)
    run_scenario("c2", out=root / "ref", checkpoint_every=0, **RUN)
    # the other runs stop early: their checkpoints have seen fewer rows than the interrupted run's
    # files hold, so only the identity tells them apart (the reproduction)
    dt = load_params("c2").dt * 0.8
    for name, changes in (("other", {"seed": 1, "overrides": {**RUN["overrides"], "numerics.dt": dt}}),
                          ("small", {"n_smooth": 3, "n_rough": 3})):
        with pytest.raises(KeyboardInterrupt):
            run_scenario("c2", out=root / name, checkpoint_every=1e-9, observers=[lambda context: _StopAt(0.8)],
                         **{**RUN, **changes})
    return {name: root / name for name in ("interrupted", "ref", "other", "small")}


@pytest.fixture
def main(monkeypatch):
    monkeypatch.setattr(cli, "GROUPS", (cli.runs,))
    return cli.main


@pytest.fixture
def run(runs, tmp_path):
    """A fresh copy of the interrupted run."""
    path = tmp_path / "run"
    shutil.copytree(runs["interrupted"], path)
    folder = RunFolder.open(path)
    assert folder.manifest["status"] == "failed" and len(folder.checkpoints()) == 2
    return path


def _one_line(main, argv, capsys, *needles):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("taichi-seg: error:") and len(err.strip().splitlines()) == 1, err
    for needle in needles:
        assert needle in err, (needle, err)
    return err


def _files(path):
    """Every file of a run folder and its bytes (to see that a refused resume wrote nothing)."""
    return {p.relative_to(path): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}


def _refused(main, capsys, path, *needles):
    before = _files(path)
    err = _one_line(main, ["resume", str(path), "--quiet"], capsys, *needles)
    assert _files(path) == before and not (path / LOCK).exists()
    return err


def _same_run(path, ref):
    """The records of ``path`` (completed) are the reference's, bit for bit, and its own."""
    a, b = RunFolder.open(path), RunFolder.open(ref)
    assert a.manifest["status"] == "completed" and a.token != b.token
    assert a.read_timeseries() == b.read_timeseries()
    for sa, sb in zip(a.read_snapshots(), b.read_snapshots(), strict=True):
        assert all(np.array_equal(sa[k], sb[k]) for k in sb)
    anat_a, anat_b = a.anatomy(), b.anatomy()
    assert anat_a.keys() == anat_b.keys() and all(np.array_equal(anat_a[k], anat_b[k]) for k in anat_b)
    (state_a, meta_a), (state_b, meta_b) = a.latest_checkpoint(), b.latest_checkpoint()
    assert meta_a["step"] == meta_b["step"] and all(np.array_equal(state_a[k], state_b[k]) for k in state_b)


def test_every_record_carries_the_identity(runs):
    folder = RunFolder.open(runs["ref"])
    ident, token = folder.manifest[IDENTITY], folder.token
    assert token == f"{ident['run']}:{ident['digest']}" and not folder.changed_keys()
    lines = (runs["ref"] / TIMESERIES).read_text().splitlines()
    assert lines[0].endswith(f",{RUN_COLUMN}") and all(line.endswith(f",{token}") for line in lines[1:])
    assert str(read_npz(runs["ref"] / SNAPSHOTS)[IDENTITY]) == token
    assert str(read_npz(runs["ref"] / ANATOMY)[IDENTITY]) == token
    for ckpt in RunFolder.open(runs["interrupted"]).checkpoints():
        assert RunFolder.read_checkpoint(ckpt)[1][IDENTITY] == RunFolder.open(runs["interrupted"]).token
    other = RunFolder.open(runs["other"]).manifest[IDENTITY]
    assert other["digest"] != ident["digest"] and other["keys"]["params"] != ident["keys"]["params"]


def test_case1_a_checkpoint_of_another_run_is_passed_over(main, capsys, runs, run):
    """Checkpoints of a run with another seed and dt, and of one with 3 + 3 spheres, named as the
    newest: both passed over with a note naming them, the run continues from its own and ends
    bit-identical to the reference (with a foreign anatomy.npz too: made again, with a note)."""
    for name, src in (("ckpt-000009999998.npz", "small"), ("ckpt-000009999999.npz", "other")):
        shutil.copy(RunFolder.open(runs[src]).checkpoints()[-1], run / CHECKPOINTS / name)
    shutil.copy(runs["other"] / ANATOMY, run / ANATOMY)
    assert main(["resume", str(run), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "ckpt-000009999999.npz belongs to another run" in err, err
    other, small = RunFolder.open(runs["other"]).token, RunFolder.open(runs["small"]).token
    assert f"ckpt-000009999999.npz belongs to another run (run {other}; this folder is run" in err
    assert f"ckpt-000009999998.npz belongs to another run (run {small};" in err
    assert f"{ANATOMY} belongs to another run (run {other};" in err
    assert len(json.loads((run / MANIFEST).read_text())["resume_notes"]) == 3
    _same_run(run, runs["ref"])
    # the other runs' checkpoints are not the run's to delete, and did not push its own out
    names = [c.name for c in RunFolder.open(run).checkpoints()]
    assert len(names) == 4 and names[-2:] == ["ckpt-000009999998.npz", "ckpt-000009999999.npz"]


def test_case1_no_checkpoint_of_its_own_is_refused(main, capsys, runs, run):
    for ckpt in RunFolder.open(run).checkpoints():
        ckpt.unlink()
    shutil.copy(RunFolder.open(runs["other"]).checkpoints()[-1], run / CHECKPOINTS / "ckpt-000000000100.npz")
    _refused(main, capsys, run, str(run / CHECKPOINTS), "no checkpoint of this run is left",
             "ckpt-000000000100.npz", "move them aside")


@pytest.mark.parametrize("part", [SNAPSHOTS, TIMESERIES, "row"])
def test_case2_records_of_another_run_are_refused(main, capsys, runs, run, part):
    """snapshots.npz or timeseries.csv of a run with another seed (or one row of it spliced in)."""
    if part == "row":
        mine = (run / TIMESERIES).read_text().splitlines()
        mine[3] = (runs["other"] / TIMESERIES).read_text().splitlines()[3]
        (run / TIMESERIES).write_text("\n".join(mine) + "\n")
        err = _refused(main, capsys, run, f"{run / TIMESERIES}: line 4: a row that belongs to another run")
    else:
        shutil.copy(runs["other"] / part, run / part)
        where = f"{run / part}: line 2: a row that" if part == TIMESERIES else f"{run / part}:"
        err = _refused(main, capsys, run, where, "belongs to another run")
        _one_line(main, ["info", str(run)], capsys, str(run / part), "another run")  # info says so too
    assert f"(run {RunFolder.open(runs['other']).token}; this folder is run {RunFolder.open(run).token})" in err


@pytest.mark.parametrize("edit, needle", [
    ("delete", "line 5: a gap: the row of t = 0.6 s, replica 0 is missing"),
    ("repeat", "line 6: a repeat of t = 0.6 s, replica 0 (line 5)"),
    ("shift", "line 3: t = 0.3 s, replica 0 is not on this run's schedule (expected t = 0.2 s, replica 0)"),
])
def test_case3_rows_that_are_not_continuous_are_refused(main, capsys, run, edit, needle):
    lines = (run / TIMESERIES).read_text().splitlines()
    if edit == "delete":
        del lines[4]  # the issue's `sed -i 5d`
    elif edit == "repeat":
        lines.insert(5, lines[4])
    else:
        lines[2] = "0.3" + lines[2][lines[2].index(","):]
    (run / TIMESERIES).write_text("\n".join(lines) + "\n")
    _refused(main, capsys, run, str(run / TIMESERIES), needle, "restore the file, or move it aside")


def test_case4_an_edited_manifest_is_refused(main, capsys, run):
    m = json.loads((run / MANIFEST).read_text())
    assert m["params"]["drive"]["amplitude"] == 0.03
    m["params"]["drive"]["amplitude"] = 0.018
    (run / MANIFEST).write_text(json.dumps(m, indent=2))
    _refused(main, capsys, run, str(run / MANIFEST), "params changed since the run began", "--set")
    assert main(["info", str(run)]) == 0
    assert "the manifest's params changed since the run began" in capsys.readouterr().out


def test_case5_a_missing_checkpoints_folder_is_made_again(main, capsys, runs, run):
    shutil.rmtree(run / CHECKPOINTS)
    (run / CHECKPOINTS).write_text("not a folder")
    _refused(main, capsys, run, f"{run / CHECKPOINTS}: not a folder", "move it aside")
    (run / CHECKPOINTS).unlink()
    assert main(["resume", str(run), "--quiet"]) == 0
    assert f"{CHECKPOINTS}/ was missing (made again): starting over from the plan" in capsys.readouterr().err
    assert (run / CHECKPOINTS).is_dir()
    _same_run(run, runs["ref"])


def test_a_folder_from_before_run_identities_is_adopted(main, capsys, runs, run):
    """A folder written before run identities: resume takes its parts as its own (one note), gives
    it an identity, and ends bit-identical to the reference."""
    folder = RunFolder.open(run)
    token = folder.token
    m = folder.manifest
    del m[IDENTITY]
    (run / MANIFEST).write_text(json.dumps(m, indent=2))
    lines = (run / TIMESERIES).read_text().splitlines()
    (run / TIMESERIES).write_text("".join(line.rsplit(",", 1)[0] + "\n" for line in lines))
    for path in (run / SNAPSHOTS, run / ANATOMY, *folder.checkpoints()):
        arrays = read_npz(path)
        arrays.pop(IDENTITY, None)
        if "meta" in arrays:
            meta = json.loads(str(arrays["meta"]))
            assert meta.pop(IDENTITY) == token
            arrays["meta"] = np.asarray(json.dumps(meta))
        np.savez(path, **arrays)
    assert main(["resume", str(run), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert f"{MANIFEST} predates run identities" in err and len(err.strip().splitlines()) == 1
    after = RunFolder.open(run)
    assert after.identity["adopted"] and after.token != token and not after.changed_keys()
    _same_run(run, runs["ref"])
