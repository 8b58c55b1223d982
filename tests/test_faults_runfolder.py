"""Faults in run folders (issue 11 items 2, 7, 9; issue 23 case 7): damaged records and manifests are
one line naming the file (info, analyze, export, render), a damaged newest checkpoint falls back to
the one before, and the run-folder lock keeps a second writer out."""

import json
import os
import socket
import subprocess
import sys

import numpy as np
import pytest

from taichi_seg import cli
from taichi_seg.analysis.synthetic import synthetic_c2_run
from taichi_seg.errors import TaichiSegError
from taichi_seg.runfolder import LOCK, MANIFEST, SNAPSHOTS, TIMESERIES, RunFolder, RunLock
from cli_helpers import one_line as _one_line
from fault_helpers import commands as _commands, dead_pid as _dead_pid, fake_run as _fake_run
from fault_helpers import snapshots as _snapshots


@pytest.fixture
def main():
    return cli.main


@pytest.mark.parametrize("content", [None, b"\x8b\x00\xfa\x93 random bytes \xff\x00\n" * 20])
def test_damaged_timeseries_is_one_line(main, capsys, tmp_path, monkeypatch, content):
    _commands(monkeypatch)
    run = synthetic_c2_run(tmp_path / "run", replicas=2, seconds=20.0)
    ts = run / TIMESERIES
    if content is None:  # one bad number
        lines = ts.read_text().splitlines()
        lines[3] = lines[3].replace(",", ",1.2.3", 1)
        ts.write_text("\n".join(lines) + "\n")
    else:
        ts.write_bytes(content)
    for cmd in ("info", "analyze"):
        _one_line(main, [cmd, str(run)], capsys, str(ts))


@pytest.mark.parametrize("damage", ["truncated", "bitflip", "empty", "no-velocity"])
def test_damaged_snapshots_are_one_line(main, capsys, tmp_path, monkeypatch, damage):
    _commands(monkeypatch)
    run = synthetic_c2_run(tmp_path / "run", replicas=1, seconds=20.0)
    snap = run / SNAPSHOTS
    np.savez(snap, **_snapshots(drop=("velocity",) if damage == "no-velocity" else ()))
    data = snap.read_bytes()
    if damage == "truncated":
        snap.write_bytes(data[: len(data) // 2])
    elif damage == "bitflip":
        snap.write_bytes(data[:40] + bytes([data[40] ^ 0xFF]) + data[41:200] + bytes(len(data) - 200))
    elif damage == "empty":
        snap.write_bytes(b"")
    commands = ["export"] if damage == "no-velocity" else ["info", "export", "render"]
    for cmd in commands:
        err = _one_line(main, [cmd, str(run)], capsys, str(snap))
        if damage == "no-velocity":
            assert "velocity" in err


# ---- issue 23, cases 7-9: the remaining inputs -----------------------------------------------------
def test_info_on_a_manifest_with_a_wrong_type_names_the_file(main, capsys, tmp_path):
    run = _fake_run(tmp_path, status="completed")
    m = json.loads((run / MANIFEST).read_text())
    m["seconds"] = "abc"
    (run / MANIFEST).write_text(json.dumps(m))
    _one_line(main, ["info", str(run)], capsys, str(run / MANIFEST), "'seconds' must be a number (got 'abc')")


@pytest.mark.parametrize("damage", ["truncated", "bitflip", "empty", "no-array"])
def test_damaged_newest_checkpoint_falls_back_to_the_one_before(tmp_path, damage):
    """Issue 11, item 2 (the file level; tests/test_cli.py resumes through one)."""
    folder = RunFolder.create(tmp_path / "run", {"scenario": "x", "status": "running"})
    state = {"x": np.arange(1000.0), "shape": np.array([1, 2, 3])}
    for step in (10, 20):
        folder.write_checkpoint({**state, "x": state["x"] + step},
                                {"step": step, "time": step * 1e-3, "n_rows": step, "n_snapshots": 1})
    newest = folder.checkpoints()[-1]
    data = newest.read_bytes()
    if damage == "truncated":
        newest.write_bytes(data[: len(data) // 3])
    elif damage == "bitflip":
        k = data.index(np.float64(510.0).tobytes())  # inside the array's data: only the CRC can tell
        newest.write_bytes(data[:k] + bytes([data[k] ^ 0x01]) + data[k + 1:])
    elif damage == "empty":
        newest.write_bytes(b"")
    else:
        np.savez(newest, **{"state.shape": state["shape"], "meta": np.asarray(json.dumps(
            {"step": 20, "time": 0.02, "n_rows": 20, "n_snapshots": 1}))})
    with pytest.raises(TaichiSegError, match="damaged|incomplete"):
        RunFolder.read_checkpoint(newest, required=("x", "shape"))
    got_state, meta = folder.latest_checkpoint(required=("x", "shape"))
    assert meta["step"] == 10 and got_state["x"][0] == 10.0


def test_lock_is_exclusive_and_info_tells_running_from_stale(main, capsys, tmp_path):
    run = _fake_run(tmp_path)
    folder = RunFolder.open(run)
    folder.acquire()
    folder.write_manifest()  # the heartbeat
    try:
        assert main(["info", str(run)]) == 0
        assert f"status       running (pid {os.getpid()}, last heartbeat" in capsys.readouterr().out
        # a second process cannot take the folder (a resume stops before it writes anything)
        code = f"from taichi_seg.runfolder import RunLock; RunLock.acquire({str(run)!r})"
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
        assert out.returncode != 0 and "is in use" in out.stderr
    finally:
        folder.release()
    assert not (run / LOCK).exists()  # released on exit
    # a lock left by a process that died (kill -9) is stale, and the next session takes it over
    (run / LOCK).write_text(json.dumps({"pid": _dead_pid(), "host": socket.gethostname(), "since": "x"}))
    assert main(["info", str(run)]) == 0
    assert "stale: the process is gone" in capsys.readouterr().out
    lock = RunLock.acquire(run)
    assert "taking over the stale lock" in capsys.readouterr().err
    lock.release()
    # another host's lock cannot be checked from here: refused unless --force
    (run / LOCK).write_text(json.dumps({"pid": 1, "host": "elsewhere.example", "since": "x"}))
    with pytest.raises(TaichiSegError, match="resume --force"):
        RunLock.acquire(run)
    RunLock.acquire(run, force=True).release()


def test_resume_of_a_locked_folder_is_one_line_and_writes_nothing(main, capsys, tmp_path):
    run = _fake_run(tmp_path)
    before = (run / MANIFEST).read_bytes(), (run / TIMESERIES).read_bytes()
    holder = RunLock.acquire(run)
    try:
        code = ("import sys; from taichi_seg import cli; cli.GROUPS = (cli.runs,); "
                f"sys.exit(cli.main(['resume', {str(run)!r}]))")
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    finally:
        holder.release()
    assert out.returncode == 2 and "is in use" in out.stderr and len(out.stderr.strip().splitlines()) == 1
    assert ((run / MANIFEST).read_bytes(), (run / TIMESERIES).read_bytes()) == before
