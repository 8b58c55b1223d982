"""Faults in a sweep (issue 11): a sweep whose executor fails is marked failed, not left running."""

import json

import pytest

from taichi_seg.errors import TaichiSegError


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
