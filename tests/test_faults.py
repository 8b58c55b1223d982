"""Faults and hostile inputs (issue 11): each gives one line naming the file, or the right behaviour.

Cheap tests first (no Taichi kernels): bad files, damaged records, locks. The engine tests build
tiny Simulations. Elsewhere: cost limits in tests/test_limits.py, write errors in
tests/test_runfolder.py, signals in tests/test_signals.py.
"""

import json
import os
import socket
import subprocess
import sys

import numpy as np
import pytest

from taichi_seg import cli
from taichi_seg.analysis.synthetic import synthetic_c2_run
from taichi_seg.errors import ConfigError, TaichiSegError
from taichi_seg.params import load_params
from taichi_seg.runfolder import CHECKPOINTS, LOCK, MANIFEST, SNAPSHOTS, TIMESERIES, RunFolder, RunLock
from cli_helpers import one_line as _one_line

SHORT = ["--seconds", "0.1", "--quiet"]




@pytest.fixture
def main():
    return cli.main


def _scenario_with_config(tmp_path, config_text: bytes | str, name="bad.toml"):
    cfg = tmp_path / name
    cfg.write_bytes(config_text if isinstance(config_text, bytes) else config_text.encode())
    scen = tmp_path / "scen.toml"
    scen.write_text(f'extends = "c2"\nconfig = "{cfg}"\n')
    return cfg, scen


def _c2_text() -> str:
    from taichi_seg.params import config_path

    return config_path("c2").read_text()


# ---- item 9: bad files are one line naming the file -----------------------------------------------
@pytest.mark.parametrize("text, needle", [
    (b"[drive]\namplitude = 0.018\x00\xff\xfe\n", "not UTF-8"),
    (None, "digits"),  # a 400-digit integer
    ("[species]\nsmooth = 5\n", "species.smooth must be a table"),
])
def test_bad_parameter_files_are_one_line(main, capsys, tmp_path, text, needle):
    if text is None:
        text = _c2_text().replace("cell_capacity = 8", "cell_capacity = " + "9" * 400)
    cfg, scen = _scenario_with_config(tmp_path, text)
    _one_line(main, ["run", str(scen), "--out", str(tmp_path / "run"), *SHORT], capsys, str(cfg), needle)
    assert not (tmp_path / "run").exists()


def test_huge_integer_in_an_override_is_one_line(main, capsys, tmp_path):
    _one_line(main, ["run", "c2", "--set", "numerics.cell_capacity=" + "7" * 400, "--out", str(tmp_path / "r"),
                     *SHORT], capsys, "numerics.cell_capacity", "64-bit")


# ---- item 10: no silent defaults; mu_s >= mu_k -------------------------------------------------------
def test_empty_or_partial_parameter_file_is_an_error(main, capsys, tmp_path):
    cfg, scen = _scenario_with_config(tmp_path, "")
    _one_line(main, ["run", str(scen), "--out", str(tmp_path / "run"), *SHORT], capsys, str(cfg), "sets no parameters")
    partial = _c2_text().split("[hill]")[0]  # everything up to the hill: the plate would be flat
    cfg.write_text(partial)
    with pytest.raises(ConfigError, match=r"does not set hill\.height"):
        load_params(cfg)
    cfg.write_text(_c2_text())
    assert load_params(cfg).hill.height == 0.0022  # the complete file loads
    assert not (tmp_path / "run").exists()


def test_static_friction_below_kinetic_is_rejected():
    with pytest.raises(ConfigError, match=r"species\.rough\.mu_s.*species\.rough\.mu_k"):
        load_params("c2", {"species.rough.mu_s": 0.05})


# ---- item 9: damaged records are one line naming the file (info, analyze, export, render) ------------
def _commands(monkeypatch):
    monkeypatch.setattr(cli, "COMMAND_MODULES", ("taichi_seg.commands", "taichi_seg.analysis.commands",
                                                 "taichi_seg.interop.commands", "taichi_seg.render.commands"))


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


def _snapshots(n=2, r=1, slots=3, drop=()):
    arrays = {"time": np.arange(n, dtype=float), "step": np.arange(n), "position": np.full((n, r, slots, 2), 0.05),
              "velocity": np.zeros((n, r, slots, 2)), "angular_velocity": np.zeros((n, r, slots, 3)),
              "species": np.zeros((n, r, slots), np.int8), "active": np.ones((n, r, slots), bool),
              "rolling": np.zeros((n, r, slots), bool)}
    return {k: v for k, v in arrays.items() if k not in drop}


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


def test_a_sweep_that_fails_is_not_left_running(tmp_path):
    from taichi_seg.sweep.core import SweepSpec, run_sweep

    class Broken:
        workers = 1

        def map(self, fn, tasks):
            raise TaichiSegError("the worker could not start")
            yield  # pragma: no cover

        def describe(self):
            return {"executor": "broken"}

    spec = SweepSpec("c2", points=({"drive.amplitude": 0.02},), seeds=1, seconds=1.0, sample_every=0.5)
    with pytest.raises(TaichiSegError, match="could not start"):
        run_sweep(spec, tmp_path / "sw", Broken(), log=lambda m: None)
    m = json.loads((tmp_path / "sw" / "sweep.json").read_text())
    assert m["status"] == "failed" and "could not start" in m["reason"]


# ---- item 7: the run-folder lock -------------------------------------------------------------------
def _fake_run(tmp_path, status="running"):
    run = synthetic_c2_run(tmp_path / "run", replicas=1, seconds=5.0)
    from taichi_seg.scenarios import resolve

    m = json.loads((run / MANIFEST).read_text())
    plan = resolve("c2", seconds=5.0, sample_every=5.0, replicas=1)  # the synthetic rows: t = 0 and 5 s
    m.update(status=status, reason=None, arch="cpu", plan=plan.to_dict())
    (run / MANIFEST).write_text(json.dumps(m))
    return run


def _dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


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
        code = ("import sys; from taichi_seg import cli; cli.COMMAND_MODULES = ('taichi_seg.commands',); "
                f"sys.exit(cli.main(['resume', {str(run)!r}]))")
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    finally:
        holder.release()
    assert out.returncode == 2 and "is in use" in out.stderr and len(out.stderr.strip().splitlines()) == 1
    assert ((run / MANIFEST).read_bytes(), (run / TIMESERIES).read_bytes()) == before


# ---- items 4, 5, 6, 12: the engine -------------------------------------------------------------------
def _frictionless():
    o = {f"species.{s}.{k}": 0.0 for s in ("smooth", "rough") for k in ("mu_s", "mu_k", "mu_r")}
    return load_params("c1", {**o, "drive.amplitude": 0.0})


def test_engine_faults():
    pytest.importorskip("taichi")
    import taichi_seg as ts
    from taichi_seg import runtime

    p = _frictionless()
    d = p.spheres.diameter
    sim = ts.Simulation(p, np.zeros((1, 3), int), threads=1, mode="serial")
    good = np.array([[(0.05, 0.05), (0.05 + 1.5 * d, 0.05), (0.1, 0.08)]])
    # item 4: coincident spheres are a clear error at set_state ...
    with pytest.raises(ConfigError, match="spheres 0 and 2 of replica 0 are at the same position"):
        sim.set_state(position=np.array([[(0.05, 0.05), (0.07, 0.05), (0.05, 0.05)]]))
    # ... and, reached any other way, an overlap of the whole diameter for the guard
    sim.set_state(position=good)
    sim.x.from_numpy(np.array([[(0.05, 0.05), (0.05, 0.05), (0.1, 0.08)]]))
    sim._invalidate_lists()
    with pytest.raises(ts.SimulationError, match="overlap 1 d") as info:
        sim.step(1)
    # item 12: dt = t_c / 50 is not the cause, so no dt hint
    assert "smaller numerics.dt" not in str(info.value) and "state given" in str(info.value)
    # item 5: the error is not sticky: a good state runs on
    sim.set_state(position=good, velocity=np.zeros((1, 3, 2)))
    t0 = sim.time
    sim.run(0.01)
    assert sim.time > t0 and np.allclose(sim.snapshot().position, good)
    # item 6: a failed CUDA request leaves the CPU runtime (and this Simulation) alive
    if not runtime.cuda_available():
        with pytest.raises(ConfigError, match="CUDA was requested"):
            ts.Simulation(p, np.zeros((1, 3), int), arch="cuda")
        sim.step(1)
    # item 8 (engine side): a field past the machine's memory is refused before Taichi allocates
    with pytest.raises(ConfigError, match="numerics.cell_capacity"):
        ts.Simulation(load_params("c2", {"numerics.cell_capacity": 200_000_000}), np.zeros((4, 100), int))


def test_resume_with_damaged_records_changes_nothing(main, capsys, tmp_path):
    """Issue 11, item 1: a bad row (or a damaged snapshots.npz) stops a resume before it writes."""
    run = _fake_run(tmp_path)
    ts = run / TIMESERIES
    lines = ts.read_text().splitlines()
    lines[2] = lines[2].replace(",", ",x", 1)
    ts.write_text("\n".join(lines) + "\n")
    before = (run / MANIFEST).read_bytes(), ts.read_bytes()
    _one_line(main, ["resume", str(run)], capsys, str(ts), "line 3")
    assert ((run / MANIFEST).read_bytes(), ts.read_bytes()) == before and not (run / LOCK).exists()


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


def test_resume_keeps_the_longer_consistent_history(tmp_path, capsys):
    """Issue 11, item 1: a checkpoint that has seen more rows than timeseries.csv holds is passed
    over (with a note) for one the rows cover, and the rows on disk beyond it are kept."""
    pytest.importorskip("taichi")
    from taichi_seg import recording
    from taichi_seg.scenarios import resolve
    from taichi_seg.simulation import STATE_KEYS

    run = _fake_run(tmp_path)
    folder = RunFolder.open(run)
    rows = folder.read_timeseries()
    assert len(rows) == 2
    state = {k: np.zeros(2) for k in STATE_KEYS}
    (run / CHECKPOINTS).mkdir(exist_ok=True)  # synthetic folders have one already
    for step, n_rows in ((10, 1), (20, 5)):  # the newest has seen 5 rows: more than the file holds
        folder.write_checkpoint(state, {"step": step, "time": step * 1e-5, "n_rows": n_rows, "n_snapshots": 0})
    folder.acquire()
    try:
        plan = resolve("c2", seconds=5.0, sample_every=5.0, replicas=1)  # the synthetic rows: t = 0 and 5 s
        session = recording._resume_session(folder, plan, plan.params(), 60.0, False)
        assert session.ckpt[1]["step"] == 10 and session.rows == rows[:1] and session.found_rows == rows
        assert "ckpt-000000000020.npz has seen 5 rows" in capsys.readouterr().err
        assert json.loads((run / MANIFEST).read_text())["resume_notes"]
        session.dirty = True
        session.flush()  # before the session has made the rows again: the ones on disk stay
        assert folder.read_timeseries() == rows
    finally:
        folder.release()


# ---- issue 23, cases 7-9: the remaining inputs -----------------------------------------------------
def test_info_on_a_manifest_with_a_wrong_type_names_the_file(main, capsys, tmp_path):
    run = _fake_run(tmp_path, status="completed")
    m = json.loads((run / MANIFEST).read_text())
    m["seconds"] = "abc"
    (run / MANIFEST).write_text(json.dumps(m))
    _one_line(main, ["info", str(run)], capsys, str(run / MANIFEST), "'seconds' must be a number (got 'abc')")


@pytest.mark.parametrize("amplitude", ["1e308", "1e10"])
def test_a_drive_that_overflows_is_refused_before_any_folder(main, capsys, tmp_path, amplitude):
    """Case 8: Gamma = inf (1e308 m), or a drive that moves a resting sphere through the overlap
    guard in one step (1e10 m): the run would fail at step 1; refused like other unphysical values."""
    _one_line(main, ["run", "c2", "--set", f"drive.amplitude={amplitude}", "--out", str(tmp_path / "run"), *SHORT],
              capsys, "--set: drive.amplitude", "in one step", "numerics.max_overlap")
    assert list(tmp_path.iterdir()) == []


def test_smaller_inputs_of_case_9(main, capsys, tmp_path):
    never = str(tmp_path / "never")
    # snapshot times outside the run are an error, not dropped without a word
    _one_line(main, ["run", "c2", "--snapshot-times", "0.05,5", "--out", never, *SHORT], capsys,
              "--snapshot-times: 5 s is outside the run (0 to 0.1 s driven)")
    _one_line(main, ["run", "c2", "--snapshot-times", "-1", "--out", never, *SHORT], capsys, "-1 s is outside")
    # an --out that is a file, or a symlink loop
    (tmp_path / "file").write_text("")
    _one_line(main, ["run", "c2", "--out", str(tmp_path / "file"), *SHORT], capsys, "is a file, not a folder")
    (tmp_path / "loop").symlink_to(tmp_path / "loop")
    _one_line(main, ["run", "c2", "--out", str(tmp_path / "loop"), *SHORT], capsys, "symlink that leads nowhere")
    _one_line(main, ["run", "c2", "--out", str(tmp_path / "loop" / "sub"), *SHORT], capsys, "leads nowhere")
    # --set errors name --set, not the config file they are applied to
    err = _one_line(main, ["run", "c2", "--set", "drive.amplitude=a", "--out", never, *SHORT], capsys,
                    "--set: drive.amplitude must be a number (got 'a')")
    assert "c2.toml" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "loop"]
    # render --fps 0 (it was taken as "real time")
    run = _fake_run(tmp_path / "r", status="completed")
    _one_line(main, ["render", str(run), "--fps", "0", "--format", "gif"], capsys, "--fps must be a positive")
    assert not list(run.glob("movie*"))
