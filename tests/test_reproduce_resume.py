"""reproduce respects a user's time (issue 13, item 6): estimate, ETA, reuse, resume, partial report.

Driven by the fake runner of test_analysis_run (synthetic run folders, no simulation), except
test_measure_speed_on_the_engine, which times the real engine for a fraction of a second.
"""

import json
import os
import signal

import pytest

from taichi_seg.sweep.reproduce import (PLANS, Speed, _minutes, job_state, measure_speed, planned_work,
                                      reproduce, schedule_seconds)
from taichi_seg.analysis.run import ANALYSIS_VERSION
from taichi_seg.errors import TaichiSegError
from test_analysis_run import fake_runner

SPEED = Speed({"c1": 2.0e6, "c2": 1.0e6}, setup=3.0)


def _interrupting_runner(at_key: str, calls, how="keyboard"):
    """Fake runner that, at scenario key ``at_key``, leaves an interrupted run folder and stops."""
    base = fake_runner(True, calls)

    def run(scenario, *, variant=None, out=None, **kw):
        if out.name == at_key:
            path = base(scenario, variant=variant, out=out, **kw)
            man = json.loads((path / "manifest.json").read_text())
            man.update(status="failed", reason=f"interrupted by interrupt (Ctrl-C); continue with: "
                                               f"taichi-seg resume {path}", checkpoint="checkpoints/ckpt-1.npz",
                       progress_time=0.25)
            (path / "manifest.json").write_text(json.dumps(man))
            if how == "sigterm":
                os.kill(os.getpid(), signal.SIGTERM)   # raises Terminated (a KeyboardInterrupt) here
            raise KeyboardInterrupt()
        return base(scenario, variant=variant, out=out, **kw)
    return run


def test_reproduce_prints_the_estimate_first_and_one_eta_line_per_run(tmp_path):
    lines = []
    reproduce(tmp_path / "rep", size="tiny", runner=fake_runner(True), speed=SPEED, log=lines.append,
              formats=("png",))
    expected = schedule_seconds([SPEED.seconds(planned_work(s, s.kwargs)) for s in PLANS["tiny"]], 1)
    est = [i for i, line in enumerate(lines) if "estimated wall time" in line]
    assert len(est) == 1 and f"estimated wall time {_minutes(expected)}" in lines[est[0]]
    first_run = next(i for i, line in enumerate(lines) if line.startswith("reproduce: running"))
    assert est[0] < first_run
    done = [line for line in lines if line.startswith("reproduce: [")]
    n = len(PLANS["tiny"])
    assert [line.split("]")[0] for line in done] == [f"reproduce: [{i}/{n}" for i in range(1, n + 1)]
    assert all("ETA" in line for line in done[:-1]) and "ETA" not in done[-1]
    report = (tmp_path / "rep" / "report.md").read_text()
    assert "Estimated wall time before starting" in report and "Partial report" not in report


def test_planned_work_counts_equilibration_and_driven_steps():
    spec = PLANS["quick"][1]                              # c2: 4 replicas of 100 spheres, 200 s
    work = planned_work(spec, spec.kwargs)
    assert (work.kind, work.replicas, work.n_slots) == ("c2", 4, 100)
    assert work.steps * work.dt == pytest.approx(200.0 + 1.5, abs=2 * work.dt)
    assert SPEED.seconds(work) == pytest.approx(3.0 + work.sphere_steps / 1.0e6)
    assert schedule_seconds([5, 4, 3, 3], 2) == 8 and schedule_seconds([5, 4], 1) == 9


def test_rerun_with_the_same_out_reuses_finished_runs(tmp_path):
    calls = []
    reproduce(tmp_path / "rep", size="tiny", runner=fake_runner(True, calls), speed=SPEED, log=lambda m: None,
              formats=("png",))
    assert len(calls) == len(PLANS["tiny"])
    calls.clear()
    lines = []
    report = reproduce(tmp_path / "rep", size="tiny", runner=fake_runner(True, calls), speed=SPEED,
                       log=lines.append, formats=("png",))
    assert calls == []                                   # nothing ran again
    assert sum("reused" in line for line in lines if line.startswith("reproduce: [")) == len(PLANS["tiny"])
    assert "| quantity | paper |" in report.read_text()
    # a reused run whose analysis.json has an older layout is analysed again; a current one is not
    old = next((tmp_path / "rep" / "paper").glob("*/analysis.json"))
    current = [p for p in (tmp_path / "rep" / "paper").glob("*/analysis.json") if p != old][0]
    stale = json.loads(old.read_text())
    stale["analysis_version"] = 1
    old.write_text(json.dumps(stale))
    before = current.stat().st_mtime_ns
    reproduce(tmp_path / "rep", size="tiny", runner=fake_runner(True, calls), speed=SPEED, log=lambda m: None,
              formats=("png",))
    assert json.loads(old.read_text())["analysis_version"] == ANALYSIS_VERSION
    assert current.stat().st_mtime_ns == before and calls == []


def test_rerun_with_other_settings_is_refused(tmp_path):
    reproduce(tmp_path / "rep", size="tiny", runner=fake_runner(True), speed=SPEED, log=lambda m: None,
              formats=("png",))
    with pytest.raises(TaichiSegError, match="other settings"):
        reproduce(tmp_path / "rep", size="quick", runner=fake_runner(True), speed=SPEED, log=lambda m: None)


@pytest.mark.parametrize("how", ["keyboard", "sigterm"])
def test_interrupted_reproduce_writes_a_partial_report_and_a_rerun_resumes(tmp_path, how):
    calls, lines = [], []
    out = tmp_path / "rep"
    with pytest.raises(KeyboardInterrupt):
        reproduce(out, size="tiny", runner=_interrupting_runner("c2", calls, how), speed=SPEED,
                  log=lines.append, formats=("png",))
    assert [c[0] for c in calls] == ["c1", "c2"]        # stopped in the second run
    text = (out / "report.md").read_text()
    assert "## Partial report: runs are missing" in text
    assert "`paper/c2` (interrupted: started, resumes from its checkpoint on a rerun)" in text
    assert "`paper/c2-light` (interrupted: not started)" in text
    row = next(line for line in text.splitlines() if line.startswith("| C2 fitted b"))
    assert "missing (run paper/c2 unfinished)" in row
    row = next(line for line in text.splitlines() if line.startswith("| C1 at 16 min"))
    assert "missing" not in row and "p = " in row        # the finished run is in the partial report
    assert any("partial report" in line for line in lines)
    assert job_state(out / "paper" / "c2")[0] == "resume"
    assert job_state(out / "paper" / "c1")[0] == "reuse"
    assert signal.getsignal(signal.SIGTERM) in (signal.SIG_DFL, signal.default_int_handler) or \
        signal.getsignal(signal.SIGTERM).__name__ != "handler"   # reproduce put the old handler back

    # the rerun: c1 reused, c2 resumed (not rerun), the rest run
    calls.clear()
    resumed = []

    def resumer(folder, progress=False):
        resumed.append(folder)
        man = json.loads((folder / "manifest.json").read_text())
        man.update(status="completed", reason=None)
        (folder / "manifest.json").write_text(json.dumps(man))
        return folder

    lines.clear()
    report = reproduce(out, size="tiny", runner=fake_runner(True, calls), resumer=resumer, speed=SPEED,
                       log=lines.append, formats=("png",))
    assert resumed == [out / "paper" / "c2"]
    assert [c[0] for c in calls] == [s.scenario for s in PLANS["tiny"][2:]]
    assert "3 to run, 1 to resume, 1 finished earlier" in "\n".join(lines)
    text = report.read_text()
    assert "Partial report" not in text and "missing (run" not in text


def test_a_run_that_failed_for_a_reason_is_reported_not_rerun(tmp_path):
    calls = []
    out = tmp_path / "rep"
    reproduce(out, size="tiny", runner=fake_runner(True, calls), speed=SPEED, log=lambda m: None, formats=("png",))
    mpath = out / "paper" / "c2-light" / "manifest.json"
    man = json.loads(mpath.read_text())
    man.update(status="failed", reason="stability guard: overlap 0.2 d")
    mpath.write_text(json.dumps(man))
    calls.clear()
    text = reproduce(out, size="tiny", runner=fake_runner(True, calls), speed=SPEED, log=lambda m: None,
                     formats=("png",)).read_text()
    assert calls == []
    assert "run paper/c2-light could not be made: failed in an earlier attempt: stability guard" in text


@pytest.mark.slow  # ~25 s: compiles and times both scenarios (CI runs it in the slow pass)
def test_measure_speed_on_the_engine():
    pytest.importorskip("taichi")
    items = [(s, s.kwargs) for s in PLANS["tiny"][:2]]
    speed = measure_speed(items, seconds=0.4)
    assert set(speed.rates) == {"c1", "c2"} and all(r > 1e3 for r in speed.rates.values())
    assert speed.setup > 0 and speed.calibration_seconds >= 0.2


def test_only_runs_the_rows_named_and_a_later_call_adds_the_rest(tmp_path):
    calls = []
    out = tmp_path / "rep"
    reproduce(out, size="tiny", runner=fake_runner(True, calls), speed=SPEED, log=lambda m: None,
              formats=("png",), only=["c2", "c2-light"])
    assert sorted(c[0] for c in calls) == ["c2", "c2-light"]
    text = (out / "report.md").read_text()
    assert "`paper/c1` (not run in this call (--only)" in text
    row = next(line for line in text.splitlines() if line.startswith("| C1 at 16 min"))
    assert "missing (run paper/c1 unfinished)" in row
    calls.clear()
    reproduce(out, size="tiny", runner=fake_runner(True, calls), speed=SPEED, log=lambda m: None,
              formats=("png",), only=["c1"])              # same folder, another row: allowed
    assert [c[0] for c in calls] == ["c1"]
    calls.clear()
    text = reproduce(out, size="tiny", runner=fake_runner(True, calls), speed=SPEED, log=lambda m: None,
                     formats=("png",)).read_text()
    assert len(calls) == len(PLANS["tiny"]) - 3 and "Partial report" not in text


def test_only_with_an_unknown_row_is_one_line(tmp_path):
    from taichi_seg.cli.flags import lift_in_flags

    with pytest.raises(TaichiSegError, match=r"^`only`: unknown row c3 \(choose from c1, c2, ") as exc:
        reproduce(tmp_path / "rep", size="tiny", runner=fake_runner(True), speed=SPEED, log=lambda m: None,
                  only=["c3"])
    assert lift_in_flags(exc.value).startswith("--only: unknown row c3")  # the command line's words


def test_the_estimate_counts_only_the_rows_that_run(tmp_path):
    lines_all, lines_c1 = [], []
    reproduce(tmp_path / "a", size="tiny", runner=fake_runner(True), speed=SPEED, log=lines_all.append,
              formats=("png",))
    reproduce(tmp_path / "b", size="tiny", runner=fake_runner(True), speed=SPEED, log=lines_c1.append,
              formats=("png",), only=["c1"])
    c1 = next(s for s in PLANS["tiny"] if s.key == "c1")
    expected = _minutes(SPEED.seconds(planned_work(c1, c1.kwargs)))
    est = next(line for line in lines_c1 if "estimated wall time" in line)
    assert f"estimated wall time {expected} " in est
    assert next(line for line in lines_all if "estimated wall time" in line) != est
