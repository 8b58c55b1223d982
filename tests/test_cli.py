"""The run, resume, list and info subcommands, in process and as real subprocesses.

Includes the kill-and-resume equality: a run killed with SIGKILL mid-way and resumed from its
checkpoint ends bit-identical (CPU, engine serial mode, one thread) to an uninterrupted run.
"""

import json
import os
import shutil
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from taichi_seg import cli
from taichi_seg.recording import _Progress
from taichi_seg.runfolder import IDENTITY, MANIFEST, SNAPSHOTS, TIMESERIES, RunFolder

pytest.importorskip("taichi")

#: Only the run group's subcommands (taichi_seg.cli.runs), so these tests do not depend on the other groups.
_CLI = "import sys; from taichi_seg import cli; cli.GROUPS = (cli.runs,); sys.exit(cli.main())"

TINY = ["--n-smooth", "5", "--n-rough", "5", "--replicas", "2", "--equilibration", "0.01", "--threads", "1",
        "--sample-every", "0.2", "--snapshot-every", "2", "--set", "drive.amplitude=0.03", "--quiet"]


@pytest.fixture
def main(monkeypatch):
    monkeypatch.setattr(cli, "GROUPS", (cli.runs,))
    return cli.main


def _spawn(args, **kw):
    return subprocess.Popen([sys.executable, "-c", _CLI, *args], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, **kw)


def test_list(main, capsys):
    assert main(["list"]) == 0
    out = capsys.readouterr().out
    assert "c1 " in out and "c2-light" in out and "--variant no-sliding" in out and "no-rolling-friction" in out


@pytest.mark.parametrize("argv", [["list"], ["--help"], ["list", "--help"]])
def test_list_into_a_closed_pipe_is_quiet(argv):
    """`taichi-seg list | head -1`: the reader leaves early; no error line, exit 0. In a user's
    environment (issue 23, case 10): stdout block-buffered, no PYTHONUNBUFFERED, so the output is
    still buffered when the command returns."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONUNBUFFERED", "PYTHONIOENCODING")}
    proc = _spawn(argv, env=env)
    proc.stdout.close()   # the reader goes away before the first line is written
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 0 and err == "", err  # no "Exception ignored ... BrokenPipeError"


def test_the_parser_is_every_group_and_loads_no_engine_or_plots():
    """``taichi-seg --help`` builds the parser from the groups of cli.GROUPS (the viewer's by name,
    cli.VIEWER) and imports none of Taichi, scipy, matplotlib: they load inside the commands."""
    code = ("import sys; from taichi_seg import cli; p = cli.build_parser(); "
            "print(sorted(p._subparsers._group_actions[0].choices)); "
            "print(sorted({m.split('.')[0] for m in sys.modules} & {'taichi', 'scipy', 'matplotlib'}))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True).stdout
    commands, heavy = out.splitlines()
    assert commands == str(sorted(["run", "resume", "list", "info", "demo", "analyze", "render", "view", "export",
                                   "sweep", "calibrate", "threshold", "reproduce"]))
    assert heavy == "[]"
    assert cli.VIEWER in cli.GROUPS and all(isinstance(g, str) or g.__name__.startswith("taichi_seg.cli.")
                                           for g in cli.GROUPS)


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


def _wait_for_checkpoint(proc, folder, timeout=120.0, count=1):
    """Poll until ``count`` mid-run checkpoints exist; returns the step of the newest (the run must
    still be going)."""
    deadline = time.time() + timeout
    while time.time() < deadline:
        if proc.poll() is not None:
            pytest.fail(f"run ended before it could be killed: {proc.communicate()[1][-500:]}")
        ckpts = sorted((folder / "checkpoints").glob("ckpt-*.npz")) if folder.exists() else []
        if len(ckpts) >= count:
            return int(ckpts[-1].stem.split("-")[1])
        time.sleep(0.02)
    pytest.fail("no checkpoint appeared")


KILL_ARGS = ["run", "c2", *TINY, "--seconds", "30", "--checkpoint-every", "0.1"]


@pytest.fixture(scope="module")
def killed_and_ref(tmp_path_factory):
    """A run killed with SIGKILL after two mid-run checkpoints, and the same run uninterrupted."""
    root = tmp_path_factory.mktemp("kill")
    killed, ref = root / "killed", root / "ref"
    proc = _spawn([*KILL_ARGS, "--out", str(killed)])
    _wait_for_checkpoint(proc, killed, count=2)
    proc.send_signal(signal.SIGKILL)  # at once: the run must not reach its end first
    proc.wait()
    proc.stdout.close()
    proc.stderr.close()
    assert cli.main([*KILL_ARGS, "--out", str(ref)]) == 0
    return killed, ref


def _assert_same_run(a_path, b_path):
    a, b = RunFolder.open(a_path), RunFolder.open(b_path)
    (sa, ma), (sb, mb) = a.latest_checkpoint(), b.latest_checkpoint()
    assert ma["step"] == mb["step"] and ma["n_rows"] == mb["n_rows"]
    for key in sb:
        assert np.array_equal(sa[key], sb[key]), key  # bitwise
    # bitwise, but for the run identity each record carries (two runs: two run ids)
    assert _without_identity(a_path) == _without_identity(b_path)
    za, zb = np.load(a_path / SNAPSHOTS), np.load(b_path / SNAPSHOTS)
    assert str(za[IDENTITY]) == a.token and str(zb[IDENTITY]) == b.token
    assert za.files == zb.files and all(np.array_equal(za[k], zb[k]) for k in zb.files if k != IDENTITY)


def _without_identity(path) -> bytes:
    """timeseries.csv without its last column (the run's identity), byte for byte."""
    token = RunFolder.open(path).token
    lines = (path / TIMESERIES).read_bytes().splitlines(keepends=True)
    assert lines[0].endswith(b",run\n") and all(line.endswith(f",{token}\n".encode()) for line in lines[1:])
    return b"".join(line.rsplit(b",", 1)[0] + b"\n" for line in lines)


def test_kill_and_resume_is_bit_identical(main, capsys, tmp_path, killed_and_ref):
    killed = tmp_path / "killed"
    shutil.copytree(killed_and_ref[0], killed)
    # what the killed run left is complete and readable, and marked as still running
    folder = RunFolder.open(killed)
    assert folder.manifest["status"] == "running" and folder.checkpoints()
    assert folder.read_timeseries() and folder.read_snapshots()  # (a write the kill cut leaves a .tmp)
    t_killed = folder.latest_checkpoint()[1]["time"]
    assert 0 < t_killed < 30
    assert main(["info", str(killed)]) == 0
    assert "stale: the process is gone" in capsys.readouterr().out  # its run.lock outlived it

    assert main(["resume", str(killed), "--quiet"]) == 0
    capsys.readouterr()
    a = RunFolder.open(killed)
    assert a.manifest["status"] == "completed" and a.manifest["resumes"] == 1
    assert not (killed / "run.lock").exists() and not list(killed.rglob("*.tmp"))
    _assert_same_run(killed, killed_and_ref[1])


#: A resume whose start-up is interrupted by a real SIGINT; with "swallow", inside a bare
#: ``except:`` as Taichi's import and kernel decoration have, so the KeyboardInterrupt is lost.
_INTERRUPT_STARTUP = """
import os, signal, sys, time
from taichi_seg import cli
from taichi_seg.scenarios import protocol
real = protocol.new_simulation
def interrupted(*args, **kwargs):
    if sys.argv[1] == "swallow":
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(0.5)
        except BaseException:
            pass
    else:
        os.kill(os.getpid(), signal.SIGINT)
        time.sleep(0.5)
    return real(*args, **kwargs)
protocol.new_simulation = interrupted
cli.GROUPS = (cli.runs,)
sys.exit(cli.main(sys.argv[2:]))
"""


def test_resume_never_shortens_the_records(main, capsys, tmp_path, killed_and_ref):
    """Issue 11, items 1-3: a resume that fails or is interrupted during start-up keeps every row and
    the progress; a damaged newest checkpoint falls back to the one before; the run still ends
    bit-identical to an uninterrupted one."""
    run = tmp_path / "run"
    shutil.copytree(killed_and_ref[0], run)
    rows = (run / TIMESERIES).read_bytes()
    n_rows = len(rows.splitlines())
    progress = json.loads((run / MANIFEST).read_text())["progress_time"]
    assert n_rows > 1 and progress > 0

    def unchanged():
        m = json.loads((run / MANIFEST).read_text())
        assert (run / TIMESERIES).read_bytes() == rows
        assert m["progress_time"] >= progress  # never reset (it may catch up with the newest checkpoint)
        return m

    # the reproduction: the manifest asks for CUDA where there is none
    text = (run / MANIFEST).read_text()
    (run / MANIFEST).write_text(text.replace('"arch": "cpu"', '"arch": "cuda"'))
    from taichi_seg import runtime

    if not runtime.cuda_available():
        assert main(["resume", str(run), "--quiet"]) == 2
        err = capsys.readouterr().err  # resume has no --arch: the line says where the run can go on
        assert "runs on CUDA" in err and "on a machine with one" in err and "--arch" not in err, err
        unchanged()
    (run / MANIFEST).write_text(text)
    # Ctrl-C during the start-up, raised or swallowed by library code: rc 130 both times, nothing lost
    for how in ("raise", "swallow"):
        out = subprocess.run([sys.executable, "-c", _INTERRUPT_STARTUP, how, "resume", str(run), "--quiet"],
                             capture_output=True, text=True, timeout=300)
        assert out.returncode == 130, (how, out.stderr[-800:])
        m = unchanged()
        assert m["status"] == "failed" and "interrupt" in m["reason"], m["reason"]
    # a damaged newest checkpoint: a note, then the one before
    ckpts = sorted((run / "checkpoints").glob("ckpt-*.npz"))
    assert len(ckpts) == 2
    ckpts[-1].write_bytes(ckpts[-1].read_bytes()[:1000])
    assert main(["resume", str(run), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert f"{ckpts[-1].name} is damaged" in err and len([e for e in err.splitlines() if "note:" in e]) == 1
    assert json.loads((run / MANIFEST).read_text())["status"] == "completed"
    _assert_same_run(run, killed_and_ref[1])


def test_run_options_errors_name_the_flag_in_the_cli_and_the_argument_in_the_library(tmp_path):
    """docs/CONTRACT.md *Parameters*: a library error names the argument; the CLI words it as its flag."""
    import pytest

    from taichi_seg.errors import ConfigError
    from taichi_seg.run.session import _check_run_options

    with pytest.raises(ConfigError) as exc:
        _check_run_options(-1.0, None)
    assert str(exc.value).startswith("checkpoint_every ") and exc.value.argument == "checkpoint_every"
    with pytest.raises(ConfigError) as exc:
        _check_run_options(60.0, 0)
    assert str(exc.value).startswith("threads ") and exc.value.argument == "threads"
    from taichi_seg.cli.flags import in_flags

    assert in_flags(exc.value).startswith("--threads must be a positive integer")


def _library_errors(tmp_path):
    """(call, the command's flag table, what the CLI says) for library errors that quote arguments
    mid-sentence (TaichiSegError.arguments), or start with one (ConfigError.argument)."""
    from taichi_seg.cli.flags import DEFAULT_FLAGS
    from taichi_seg.cli.sweep import cmd_calibrate, cmd_sweep, cmd_threshold
    from taichi_seg.params import parse_overrides
    from taichi_seg.render.movie import render_run
    from taichi_seg.sweep.calibrate import calibrate, check_search
    from taichi_seg.sweep.core import SweepSpec, plan_sweep
    from taichi_seg.sweep.executors import LocalExecutor, make_executor
    from taichi_seg.sweep.folder import read_manifest
    from taichi_seg.sweep.grid import parse_axis
    from taichi_seg.sweep.threshold import lone_sphere_thresholds, parse_gammas

    gamma = (parse_axis("drive.gamma=0.12,0.14"),)
    sweep, cal, threshold = cmd_sweep.flags, cmd_calibrate.flags, cmd_threshold.flags  # the commands' own tables
    (tmp_path / "sweep.json").write_text("[1, 2]")
    return [
        (lambda: plan_sweep(SweepSpec("c2", axes=gamma, seeds=1, seconds=0.1, overrides={"drive.amplitude": 0.02})),
         sweep, "drive.amplitude (in --set) and drive.gamma (in --grid) both set drive.amplitude"),
        (lambda: plan_sweep(SweepSpec("c2", axes=(parse_axis("drive.amplitude=nan,0.02"),), seeds=1, seconds=0.1)),
         sweep, "--grid: drive.amplitude = nan is not a finite number"),
        (lambda: plan_sweep(SweepSpec("c2", axes=gamma, seeds=0)), sweep, "--seeds must be >= 1 (got 0)"),
        (lambda: plan_sweep(SweepSpec("c2", axes=gamma, checkpoint_every=-1.0)), sweep,
         "--checkpoint-every must be a non-negative number of seconds (got -1.0)"),
        (lambda: plan_sweep(SweepSpec("c2", axes=gamma, checkpoint_every=True)), sweep,
         "--checkpoint-every must be a non-negative number of seconds (got True)"),
        (lambda: make_executor("local", 2, "tcp://host:8786"), sweep,
         "--scheduler goes with the dask executor (--executor dask)"),
        (lambda: LocalExecutor(0), sweep, "--workers must be >= 1 (got 0)"),
        (lambda: check_search("c2", {"species.smooth.mu_r": (3e-3, 1e-3)}, {}, {}),
         cal, "--range: species.smooth.mu_r = 0.003:0.001 is reversed"),
        (lambda: check_search("c2", {"species.smooth.mu_r": (3e-3, 3e-3)}, {}, {}),
         cal, "is empty (lo = hi); give it in --fix: species.smooth.mu_r=0.003"),
        (lambda: check_search("c2", {}, {}, {"drive.gamma": 0.13, "drive.amplitude": 0.02}),
         cal, "drive.amplitude (in --fix) and drive.gamma (in --fix)"),
        (lambda: parse_overrides(["hill.height=1", "hill.height=2"], "fixed"), cal,
         "--fix gives hill.height twice"),
        (lambda: calibrate("c2", tmp_path / "cal", coarse_seeds=0), cal, "--coarse-seeds must be an integer >= 1"),
        (lambda: calibrate("c2", tmp_path / "cal", coarse_seconds=-3.0), cal,
         "--coarse-seconds must be a finite number > 0 (got -3.0)"),
        (lambda: parse_gammas("0.1:0.2:x"), threshold, "--gamma '0.1:0.2:x': lo:hi:n needs two numbers"),
        (lambda: parse_gammas("0.12,high"), threshold, "--gamma '0.12,high': each Gamma must be a positive"),
        (lambda: lone_sphere_thresholds("c2", (0.12,), starts=0), threshold, "--starts must be an integer >= 1"),
        (lambda: lone_sphere_thresholds("c2", (0.12,), seconds=-1.0), threshold,
         "--seconds must be a finite number > 0 (got -1.0)"),
        (lambda: read_manifest(tmp_path / "sweep.json"), DEFAULT_FLAGS, "not a taichi-seg sweep manifest; move it "
                                                                       "aside or use another --out"),
        (lambda: render_run(tmp_path / "no-run", fps=0.0), DEFAULT_FLAGS, "--fps must be a positive number"),
        (lambda: render_run(tmp_path / "no-run", stride=0), DEFAULT_FLAGS, "--stride must be >= 1 (got 0)"),
    ]


def test_library_errors_quote_arguments_and_the_cli_names_its_flags(tmp_path):
    """docs/CONTRACT.md *Parameters*: a library error names the argument (first word, or quoted as
    `name` anywhere), never a flag; the command line puts its option in each place."""
    import pytest

    from taichi_seg.cli.flags import in_flags
    from taichi_seg.errors import TaichiSegError

    for call, table, cli_words in _library_errors(tmp_path):
        with pytest.raises(TaichiSegError) as exc:
            call()
        library = str(exc.value)
        assert "--" not in library, library  # the library's words: arguments, not flags
        assert all(f"`{name}`" in library for name in exc.value.arguments), library
        assert exc.value.arguments or getattr(exc.value, "argument", None), library
        assert cli_words in in_flags(exc.value, table), (library, cli_words)
