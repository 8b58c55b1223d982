"""The one run loop (taichi_seg/run/driver.py, issue 24): where it stops, who sees what, signals.

The unit tests drive a stand-in Simulation (no Taichi): the stops are the schedule's events, the
writers of the state come before the signal check and the writers of every event after it, a
swallowed signal is acted on at the next stop, and :meth:`Schedule.periodic` stops where
:meth:`taichi_seg.Simulation.run` calls back. The last test runs the engine: one tiny C2 config as
a sweep point (``sweep.batch``), as a row of ``reproduce`` and as a plain ``run`` gives the same
records (docs/CONTRACT.md, "The run driver"; the one start protocol of MODEL.md §9,
then the one driver), bit for bit.
"""

from __future__ import annotations

import os
import signal
import time

import numpy as np
import pytest

from taichi_seg import signals
from taichi_seg.errors import Terminated
from taichi_seg.run.driver import Driver
from taichi_seg.run.schedule import Schedule
from taichi_seg.run.writers import Writer


class FakeSim:
    """What the driver needs of a Simulation: step(n), step_count, time, dt, snapshot()."""

    def __init__(self, dt=0.01, step_count=0, on_step=None):
        self.dt, self.step_count, self.on_step = dt, step_count, on_step
        self.calls, self.snapshots = [], 0

    @property
    def time(self):
        return self.step_count * self.dt

    def step(self, n):
        self.calls.append(n)
        self.step_count += n
        if self.on_step is not None:
            self.on_step(self)

    def snapshot(self):
        self.snapshots += 1
        return ("snapshot", self.step_count)


class Log(Writer):
    def __init__(self, name, trigger, log):
        self.name, self.trigger, self.log = name, trigger, log

    def start(self, event):
        self.log.append((self.name, "start", event.step))

    def write(self, event):
        self.log.append((self.name, event.step, event.snapshot()))

    def close(self, event):
        self.log.append((self.name, "close", event.step))

    def abort(self):
        self.log.append((self.name, "abort"))


def _plan(seconds, sample_every, snapshot_every=0.0, snapshot_times=()):
    from types import SimpleNamespace

    return SimpleNamespace(seconds=seconds, sample_every=sample_every, snapshot_every=snapshot_every,
                           snapshot_times=tuple(snapshot_times))


def test_the_driver_stops_at_the_events_and_shows_each_writer_its_trigger():
    schedule = Schedule.of(_plan(1.0, 0.25, snapshot_times=[0.5]), 0.01)
    log, sim = [], FakeSim()
    writers = [Log("rows", "samples", log), Log("snaps", "snapshots", log), Log("ckpt", "events", log)]
    driver = Driver(sim, schedule, writers)
    driver.run()
    driver.close()
    assert sim.calls == [25, 25, 25, 25] and sim.step_count == 100
    assert [e for e in log if e[0] == "rows"][:-1] == [("rows", "start", 0)] + [("rows", k, ("snapshot", k))
                                                                                for k in (0, 25, 50, 75, 100)]
    assert [e[1] for e in log if e[0] == "snaps"][1:-1] == [0, 50, 100]
    assert [e[1] for e in log if e[0] == "ckpt"][1:-1] == [25, 50, 75, 100]  # never at the start
    # at each stop: the writers of the state, then those of every event
    assert log[log.index(("snaps", 50, ("snapshot", 50))) + 1] == ("ckpt", 50, ("snapshot", 50))
    assert log[-3:] == [("ckpt", "close", 100), ("snaps", "close", 100), ("rows", "close", 100)]  # reversed
    assert sim.snapshots == 5  # one per stop, shared by the writers of the stop


def test_a_resumed_driver_starts_at_its_step_and_sees_no_step_0():
    schedule = Schedule.of(_plan(1.0, 0.25), 0.01)
    log, sim = [], FakeSim(step_count=40)
    Driver(sim, schedule, [Log("rows", "samples", log)]).run()
    assert sim.calls == [10, 25, 25] and [e[1] for e in log] == ["start", 50, 75, 100]


@pytest.mark.parametrize("seconds, every, dt", [(0.25, 0.05, 9.0e-6), (1.0, 0.3, 0.01), (0.5, None, 0.01),
                                                (0.0, 0.1, 0.01), (0.1, 0.05, 0.003)])
def test_periodic_stops_where_simulation_run_calls_back(seconds, every, dt):
    """The sweep's rule (batch, threshold): the callbacks of Simulation.run, step for step."""
    from taichi_seg.simulation import Simulation

    ran = FakeSim(dt=dt)
    called = []
    Simulation.run(ran, seconds, callback=lambda s: called.append(s.step_count), every=every)
    driven = FakeSim(dt=dt)
    log = []
    Driver(driven, Schedule.periodic(seconds, every, dt, start=False), [Log("n", "samples", log)]).run()
    assert driven.calls == ran.calls and [e[1] for e in log[1:]] == called
    with_start = Schedule.periodic(seconds, every, dt)
    assert with_start.samples == frozenset(called) | {0}


def test_a_swallowed_signal_stops_the_driver_after_the_records_and_before_the_checkpoint():
    """Taichi's bare ``except:`` can swallow the KeyboardInterrupt of a signal during a step; the
    driver acts on it at the stop: the state reached is recorded, no checkpoint is written past it."""

    def swallow(sim):
        if sim.step_count == 50:
            try:
                os.kill(os.getpid(), signal.SIGTERM)
                time.sleep(2.0)
            except BaseException:  # noqa: BLE001 - as Taichi's bare except: clauses do
                pass

    log = []
    sim = FakeSim(on_step=swallow)
    driver = Driver(sim, Schedule.of(_plan(1.0, 0.25), 0.01), [Log("rows", "samples", log),
                                                             Log("ckpt", "events", log)])
    with signals.catching():
        with pytest.raises(Terminated):
            driver.run()
    assert log[-2:] == [("ckpt", 25, ("snapshot", 25)), ("rows", 50, ("snapshot", 50))]
    assert sim.step_count == 50


def test_a_writer_with_an_unknown_trigger_is_refused():
    from taichi_seg.errors import ConfigError

    with pytest.raises(ConfigError, match="trigger 'often'"):
        Driver(FakeSim(), Schedule.of(_plan(1.0, 0.5), 0.01), [Log("x", "often", [])])


def test_a_sweep_point_a_reproduce_row_and_a_run_give_the_same_records(tmp_path, monkeypatch):
    """MODEL.md §9 (one start protocol) and docs/CONTRACT.md "The run driver": a tiny C2
    config (3 + 3 spheres, 0.2 s, seed 0) run as a sweep batch's point, as the c2 row of
    ``reproduce`` and with ``run_scenario`` samples the same steps and gives the same counts,
    the same timeseries rows (every column but the run's identity) and the same end state.
    dt = 1e-5 s puts the run's samples (the step nearest k T) and the batch's (every round(T/dt)
    steps) on the same steps."""
    pytest.importorskip("taichi")
    from taichi_seg.recording import run_scenario
    from taichi_seg.runfolder import RunFolder
    from taichi_seg.sweep import batch, reproduce

    config = dict(seconds=0.2, sample_every=0.05, equilibration=0.02, n_smooth=3, n_rough=3)
    dt = {"numerics.dt": 1.0e-5}
    run = RunFolder.open(run_scenario("c2", replicas=1, seed=0, overrides=dt, snapshot_times=[], snapshot_every=0,
                                      threads=1, checkpoint_every=0, out=tmp_path / "run", **config))
    monkeypatch.setitem(reproduce.PLANS, "tiny", (reproduce.RunSpec("c2", "c2", kwargs=dict(
        replicas=1, overrides=dt, snapshot_times=[], snapshot_every=0, **config)),))
    reproduce.reproduce(tmp_path / "rep", size="tiny", speed=reproduce.Speed({"c2": 1e6}), log=lambda m: None,
                        formats=("png",))
    row = RunFolder.open(tmp_path / "rep" / "paper" / "c2")
    point = batch.run_batch(batch.task("c2", [{"point": "p", "overrides": {}, "seed": 0}], overrides=dt,
                                       keep_state=True, **config))

    rows = [r[:-1] for r in run.read_timeseries()]  # the last column: the run's own identity
    assert len(rows) == 5 and rows == [r[:-1] for r in row.read_timeseries()]
    assert point["error"] is None and point["dt"] == run.manifest["dt"] == row.manifest["dt"] == 1.0e-5
    assert point["time"] == [r[0] for r in rows]
    assert list(zip(*point["replicas"][0]["n_left"])) == [(float(r[2]), float(r[3])) for r in rows]
    end, row_end = run.read_snapshots()[-1], row.read_snapshots()[-1]
    for key in ("position", "velocity", "angular_velocity", "rolling"):
        np.testing.assert_array_equal(end[key], row_end[key])
    np.testing.assert_array_equal(end["position"][0], np.asarray(point["position"])[0])
    np.testing.assert_array_equal(end["velocity"][0], np.asarray(point["velocity"])[0])
    np.testing.assert_array_equal(run.anatomy()["reach_hist"], row.anatomy()["reach_hist"])
