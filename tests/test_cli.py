"""The run, resume, list and info subcommands, in process and as real subprocesses.

Includes the kill-and-resume equality: a run killed with SIGKILL mid-way and resumed from its
checkpoint ends bit-identical (CPU, engine serial mode, one thread) to an uninterrupted run.
"""

import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from taichi_seg import cli
from taichi_seg.recording import MANIFEST, SNAPSHOTS, TIMESERIES, RunFolder, _Progress

pytest.importorskip("taichi")

#: Only this module's subcommands, so these tests do not depend on the other command modules.
_CLI = ("import sys; from taichi_seg import cli; cli.COMMAND_MODULES = ('taichi_seg.commands',); "
        "sys.exit(cli.main())")

TINY = ["--n-smooth", "5", "--n-rough", "5", "--replicas", "2", "--equilibration", "0.01", "--threads", "1",
        "--sample-every", "0.2", "--snapshot-every", "2", "--set", "drive.amplitude=0.03", "--quiet"]


@pytest.fixture
def main(monkeypatch):
    monkeypatch.setattr(cli, "COMMAND_MODULES", ("taichi_seg.commands",))
    return cli.main


def _spawn(args, **kw):
    return subprocess.Popen([sys.executable, "-c", _CLI, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, **kw)


def test_list(main, capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "c1 " in out and "c2-light" in out and "--variant no-sliding" in out and "no-rolling-friction" in out


def test_run_info_and_errors(main, capsys, tmp_path):
    out = tmp_path / "run"
    assert main(["run", "c2", *TINY, "--seconds", "0.2", "--out", str(out)]) == 0
    captured = capsys.readouterr()
    assert captured.out.strip().splitlines()[-1] == str(out)
    assert "it/s" not in captured.err and "sim-s" not in captured.err  # no bar: stderr is not a terminal
    m = json.loads((out / MANIFEST).read_text())
    assert m["status"] == "completed" and m["command"][:3] == ["taichi-seg", *m["command"][1:3]]
    assert main(["info", str(out)]) == 0
    info = capsys.readouterr().out
    assert "status       completed" in info and "left of crest" in info
    # clean one-line errors, exit 2, no traceback, nothing left on disk
    for argv, message in [(["run", "c9"], "unknown scenario"),
                          (["run", "c2", "--set", "drive.amplitud=1"], "unknown parameter"),
                          (["run", "c2", "--set", "drive.amplitude"], "key=value"),
                          (["run", "c2", "--variant", "x"], "no variant"),
                          (["run", "c2-light", "--groups", "a,b"], "--groups"),
                          (["run", "c2", "--out", str(out)], "not empty"),
                          (["resume", str(out)], "already completed"),
                          (["info", str(tmp_path)], "not a run folder"),
                          (["resume", str(tmp_path / "nope")], "not a run folder")]:
        if argv[0] == "run" and "--out" not in argv:
            argv = [*argv, "--out", str(tmp_path / "never")]
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert err.startswith("taichi-seg: error:") and message in err and len(err.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_progress_bar_shows_rate_and_counts(capsys):
    class Snap:
        def count_left_of(self, x):
            return np.array([[3, 4], [5, 6]])

    bar = _Progress(True, total=10.0, initial=0.0, show_counts=True, label="c2")
    bar.update(2.5, Snap(), 0.1)
    bar.close()
    err = capsys.readouterr().err
    assert "2.5/10.0 sim-s" in err and "sim-s/s" in err and "smooth 4.0, rough 5.0" in err


def _wait_for_checkpoint(proc, folder, timeout=60.0):
    """Poll until a mid-run checkpoint exists; returns its step (the run must still be going)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        if proc.poll() is not None:
            pytest.fail(f"run ended before it could be killed: {proc.communicate()[1][-500:]}")
        ckpts = sorted((folder / "checkpoints").glob("ckpt-*.npz")) if folder.exists() else []
        if ckpts:
            return int(ckpts[-1].stem.split("-")[1])
        time.sleep(0.02)
    pytest.fail("no checkpoint appeared")


def test_kill_and_resume_is_bit_identical(main, capsys, tmp_path):
    args = ["run", "c2", *TINY, "--seconds", "30", "--checkpoint-every", "0.1"]
    killed, ref = tmp_path / "killed", tmp_path / "ref"
    proc = _spawn([*args, "--out", str(killed)])
    _wait_for_checkpoint(proc, killed)
    proc.send_signal(signal.SIGKILL)  # at once: the run must not reach its end first
    proc.wait()
    # what the killed run left is complete and readable, and marked as still running
    folder = RunFolder.open(killed)
    assert folder.manifest["status"] == "running" and folder.checkpoints()
    assert folder.read_timeseries() and folder.read_snapshots() and not list(killed.rglob("*.tmp"))
    t_killed = folder.latest_checkpoint()[1]["time"]
    assert 0 < t_killed < 30

    assert main(["resume", str(killed), "--quiet"]) == 0
    assert main([*args, "--out", str(ref)]) == 0
    capsys.readouterr()
    a, b = RunFolder.open(killed), RunFolder.open(ref)
    assert a.manifest["status"] == "completed" and a.manifest["resumes"] == 1
    (sa, ma), (sb, mb) = a.latest_checkpoint(), b.latest_checkpoint()
    assert ma["step"] == mb["step"] and ma["n_rows"] == mb["n_rows"]
    for key in sb:
        assert np.array_equal(sa[key], sb[key]), key  # bitwise
    assert (killed / TIMESERIES).read_bytes() == (ref / TIMESERIES).read_bytes()
    za, zb = np.load(killed / SNAPSHOTS), np.load(ref / SNAPSHOTS)
    assert za.files == zb.files and all(np.array_equal(za[k], zb[k]) for k in zb.files)


def test_sigterm_marks_failed_and_resumable(tmp_path):
    out = tmp_path / "term"
    proc = _spawn(["run", "c2", *TINY, "--seconds", "30", "--checkpoint-every", "0.1", "--out", str(out)])
    _wait_for_checkpoint(proc, out)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 130 and "interrupted" in err
    m = json.loads((out / MANIFEST).read_text())
    assert m["status"] == "failed" and "SIGTERM" in m["reason"] and "resume" in m["reason"]
