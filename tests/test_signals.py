"""The one owner of signals (taichi_seg/signals.py): Ctrl-C exits 130 and SIGTERM 143 through every
long command, and a signal swallowed or deferred is acted on afterwards.

The unit tests send real signals to this process. The command tests run ``taichi-seg`` as a
subprocess, send the signal once the command has started (a checkpoint on disk, or a line on
stderr), and check the exit status and what the command left: ``run`` and ``resume`` on a tiny
system of the real engine (one engine start each, ~20 s of CPU, mostly compiling; the resume ones
need a run first and are ``slow``); ``sweep`` and ``reproduce`` with the engine replaced by a
stand-in that waits (their signal path is the command's, not the engine's), a few seconds each.
"""

import json
import os
import pickle
import shutil
import signal
import subprocess
import sys
import time

import pytest

from taichi_seg import signals
from taichi_seg.errors import Terminated
from taichi_seg.runfolder import MANIFEST


# ---- the module itself ----------------------------------------------------------------------------
def test_exit_status_is_128_plus_the_signal():
    assert signals.exit_status(KeyboardInterrupt()) == (130, "interrupted")
    assert signals.exit_status(Terminated()) == (143, "terminated (SIGTERM)")
    assert signals.exit_status(Terminated(signal.SIGHUP)) == (129, "terminated (SIGHUP)")
    assert signals.describe(Terminated()) == "SIGTERM" and signals.describe(KeyboardInterrupt()) == \
        "interrupt (Ctrl-C)"
    back = pickle.loads(pickle.dumps(Terminated(signal.SIGHUP)))  # worker processes hand errors back
    assert isinstance(back, Terminated) and back.signum == signal.SIGHUP


def _wait_for_signal():
    time.sleep(2.0)  # the handler raises during the sleep
    pytest.fail("no signal arrived")


@pytest.mark.parametrize("sig, exc", [(signal.SIGINT, KeyboardInterrupt), (signal.SIGTERM, Terminated)])
def test_a_signal_raises_and_the_old_handlers_come_back(sig, exc):
    before = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    with pytest.raises(exc) as info:
        with signals.catching():
            with signals.catching():  # nested: one state
                os.kill(os.getpid(), sig)
                _wait_for_signal()
    assert type(info.value) is exc
    assert {s: signal.getsignal(s) for s in before} == before


def test_a_swallowed_signal_is_remembered():
    with signals.catching():
        try:
            os.kill(os.getpid(), signal.SIGTERM)
            _wait_for_signal()
        except BaseException:  # noqa: BLE001 - as Taichi's bare except: clauses do
            pass
        with pytest.raises(Terminated):
            signals.check()
    signals.check()  # a new block starts clean


def test_a_signal_during_a_deferred_block_acts_when_it_ends():
    done = []
    with signals.catching():
        with pytest.raises(KeyboardInterrupt):
            with signals.deferred():
                os.kill(os.getpid(), signal.SIGINT)
                time.sleep(0.2)
                done.append("checkpoint written")
        assert done == ["checkpoint written"]


# ---- through the commands -------------------------------------------------------------------------
#: ``taichi-seg`` with the engine of sweep and reproduce replaced by a stand-in that says it started
#: and waits (argv[1]: "sweep", "reproduce" or "engine" for none replaced).
_CLI = """
import sys, time
from taichi_seg import cli
def started(*args, **kwargs):
    print("STARTED", file=sys.stderr, flush=True)
    time.sleep(60)
    raise SystemExit("the signal never came")
if sys.argv[1] == "sweep":
    from taichi_seg.sweep import batch
    batch.run_batch = started
elif sys.argv[1] == "reproduce":
    from taichi_seg.sweep import reproduce
    reproduce.load_runner = lambda: started
    reproduce.measure_speed = lambda *a, **k: reproduce.Speed({"c1": 1e6, "c2": 1e6}, setup=1.0)
elif sys.argv[1] == "reproduce-engine":  # the real runs; only the speed measurement replaced
    from taichi_seg.sweep import reproduce
    reproduce.measure_speed = lambda *a, **k: reproduce.Speed({"c1": 1e6, "c2": 1e6}, setup=1.0)
sys.exit(cli.main(sys.argv[2:]))
"""

TINY_RUN = ["--n-smooth", "5", "--n-rough", "5", "--replicas", "1", "--equilibration", "0.01", "--threads", "1",
            "--sample-every", "0.2", "--snapshot-every", "0", "--set", "drive.amplitude=0.03", "--quiet",
            "--seconds", "60", "--checkpoint-every", "0.1"]

SIGNALS = [pytest.param(signal.SIGINT, 130, id="sigint"), pytest.param(signal.SIGTERM, 143, id="sigterm")]


def _signalled(stub: str, args, sig, ready, timeout: float = 60.0) -> tuple[int, str]:
    """Start the command, wait until ``ready()``, send ``sig``; (exit status, stderr)."""
    proc = subprocess.Popen([sys.executable, "-c", _CLI, stub, *map(str, args)], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + timeout
        while not ready(proc):
            if proc.poll() is not None:
                pytest.fail(f"the command ended before the signal: {proc.communicate()[1][-800:]}")
            if time.time() > deadline:
                pytest.fail("the command never started")
            time.sleep(0.02)
        proc.send_signal(sig)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    return proc.returncode, err


def _said_started(proc) -> bool:
    line = proc.stderr.readline()
    return "STARTED" in line


def _checkpoints(folder) -> set:
    return {p.name for p in (folder / "checkpoints").glob("ckpt-*.npz")} if folder.is_dir() else set()


def _checkpointed(folder):
    """Ready once a checkpoint not there now is written: the run is under way."""
    before = _checkpoints(folder)
    return lambda proc: bool(_checkpoints(folder) - before)


@pytest.mark.parametrize("sig, code", SIGNALS)
def test_sweep_exits_128_plus_the_signal(tmp_path, sig, code):
    out = tmp_path / "sweep"
    rc, err = _signalled("sweep", ["sweep", "c2", "--grid", "drive.gamma=0.1,0.2", "--seeds", "1", "--seconds",
                                   "1", "--workers", "1", "--n-smooth", "5", "--n-rough", "5", "--out", out],
                         sig, _said_started)
    assert rc == code, err[-800:]
    assert err.strip().splitlines()[-1] == ("taichi-seg: interrupted" if code == 130 else
                                            "taichi-seg: terminated (SIGTERM)")
    manifest = json.loads((out / "sweep.json").read_text())
    assert manifest["status"] == "failed" and manifest["reason"].startswith("interrupted")


@pytest.mark.parametrize("sig, code", SIGNALS)
def test_reproduce_exits_128_plus_the_signal_after_its_partial_report(tmp_path, sig, code):
    """SIGTERM used to become a bare KeyboardInterrupt here: exit 130, not 143."""
    out = tmp_path / "rep"
    rc, err = _signalled("reproduce", ["reproduce", "--tiny", "--no-calibrated", "--quiet", "--workers", "1",
                                       "--out", out],
                         sig, _said_started)
    assert rc == code, err[-800:]
    assert "partial report" in err and "## Partial report" in (out / "report.md").read_text()


@pytest.fixture(scope="module")
def interrupted_run(tmp_path_factory):
    """A tiny run of the engine stopped by Ctrl-C once it has written a checkpoint: (folder, rc, stderr)."""
    folder = tmp_path_factory.mktemp("signals") / "run"
    rc, err = _signalled("engine", ["run", "c2", *TINY_RUN, "--out", folder], signal.SIGINT, _checkpointed(folder))
    return folder, rc, err


def test_run_exits_130_on_ctrl_c(interrupted_run):
    folder, rc, err = interrupted_run
    assert rc == 130 and err.strip().splitlines()[-1] == "taichi-seg: interrupted", err[-800:]
    m = json.loads((folder / MANIFEST).read_text())
    assert m["status"] == "failed" and m["reason"].startswith("interrupted by interrupt (Ctrl-C)")


def test_run_exits_143_on_sigterm(tmp_path):
    folder = tmp_path / "run"
    rc, err = _signalled("engine", ["run", "c2", *TINY_RUN, "--out", folder], signal.SIGTERM, _checkpointed(folder))
    assert rc == 143 and err.strip().splitlines()[-1] == "taichi-seg: terminated (SIGTERM)", err[-800:]
    m = json.loads((folder / MANIFEST).read_text())
    assert m["status"] == "failed" and "SIGTERM" in m["reason"] and "resume" in m["reason"]


@pytest.mark.slow  # a run, then a resume of it: two starts of the engine (~20 s of CPU each)
@pytest.mark.parametrize("sig, code", SIGNALS)
def test_resume_exits_128_plus_the_signal(interrupted_run, tmp_path, sig, code):
    folder = tmp_path / "run"
    shutil.copytree(interrupted_run[0], folder)
    rc, err = _signalled("engine", ["resume", folder, "--quiet", "--checkpoint-every", "0.1"], sig,
                         _checkpointed(folder))
    assert rc == code, err[-800:]
    m = json.loads((folder / MANIFEST).read_text())
    what = "SIGTERM" if code == 143 else "interrupt (Ctrl-C)"
    assert m["status"] == "failed" and m["reason"].startswith(f"interrupted by {what}"), m["reason"]
    assert m["resumes"] == 1 and f"taichi-seg resume {folder}" in m["reason"]


# ---- issue 24: the one driver under the sweep and reproduce, and SIGHUP ------------------------------
_HUP_IGNORED = signal.getsignal(signal.SIGHUP) is signal.SIG_IGN  # e.g. under nohup: inherited, not caught


@pytest.mark.skipif(_HUP_IGNORED, reason="SIGHUP is ignored in this process (nohup), so in the command too")
def test_sweep_exits_129_on_sighup(tmp_path):
    out = tmp_path / "sweep"
    rc, err = _signalled("sweep", ["sweep", "c2", "--grid", "drive.gamma=0.1,0.2", "--seeds", "1", "--seconds",
                                   "1", "--workers", "1", "--n-smooth", "5", "--n-rough", "5", "--out", out],
                         signal.SIGHUP, _said_started)
    assert rc == 129 and err.strip().splitlines()[-1] == "taichi-seg: terminated (SIGHUP)", err[-800:]
    assert json.loads((out / "sweep.json").read_text())["status"] == "failed"


def _said(text: str, then: float = 0.0):
    """Ready once stderr has a line with ``text``, ``then`` seconds later (the engine under way)."""
    def ready(proc) -> bool:
        if text in proc.stderr.readline():
            time.sleep(then)
            return True
        return False
    return ready


@pytest.mark.slow  # one engine start (~20 s of CPU)
def test_sweep_on_the_engine_exits_143(tmp_path):
    """The batch runs in the run driver (run/driver.py), which acts on the signal at its next stop."""
    out = tmp_path / "sweep"
    rc, err = _signalled("engine", ["sweep", "c2", "--grid", "drive.gamma=0.12,0.14", "--seeds", "1", "--seconds",
                                    "30", "--workers", "1", "--n-smooth", "3", "--n-rough", "3", "--out", out],
                         signal.SIGTERM, _said("sweep: 2 points", then=8.0), timeout=120.0)
    assert rc == 143 and err.strip().splitlines()[-1] == "taichi-seg: terminated (SIGTERM)", err[-800:]
    manifest = json.loads((out / "sweep.json").read_text())
    assert manifest["status"] == "failed" and manifest["reason"].startswith("interrupted")


@pytest.mark.slow  # real runs of the tiny study, stopped during its first (~20 s of CPU)
@pytest.mark.parametrize("sig, code", SIGNALS)
def test_reproduce_on_the_engine_exits_128_plus_the_signal(tmp_path, sig, code):
    """The runs of reproduce are run_scenario's (the one driver); the signal stops the run, marks it
    failed and resumable, and reproduce still writes its partial report."""
    out = tmp_path / "rep"
    rc, err = _signalled("reproduce-engine", ["reproduce", "--tiny", "--no-calibrated", "--quiet", "--workers", "1",
                                              "--out", out],
                         sig, _said("reproduce: running paper", then=3.0), timeout=120.0)
    assert rc == code, err[-800:]
    assert "partial report" in err and "## Partial report" in (out / "report.md").read_text()
    what = "SIGTERM" if code == 143 else "interrupt (Ctrl-C)"
    stopped = [json.loads(m.read_text()) for m in out.glob("paper/*/manifest.json")]
    assert any(m["status"] == "failed" and m["reason"].startswith(f"interrupted by {what}") for m in stopped)
