"""Faults met by a resume (issue 11 item 1): damaged records stop it before it writes, and a
checkpoint that has seen more rows than the records hold is passed over for one they cover."""

import json

import numpy as np
import pytest

from taichi_seg import cli
from taichi_seg.runfolder import CHECKPOINTS, LOCK, MANIFEST, TIMESERIES, RunFolder
from cli_helpers import one_line as _one_line
from fault_helpers import fake_run as _fake_run


@pytest.fixture
def main():
    return cli.main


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
