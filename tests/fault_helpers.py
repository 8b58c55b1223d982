"""Helpers of the fault tests (tests/test_faults_*.py): hostile files, fake run folders, dead PIDs."""

import json
import subprocess
import sys

import numpy as np

from taichi_seg import cli
from taichi_seg.analysis.synthetic import synthetic_c2_run
from taichi_seg.runfolder import MANIFEST

SHORT = ["--seconds", "0.1", "--quiet"]


def scenario_with_config(tmp_path, config_text: bytes | str, name="bad.toml"):
    cfg = tmp_path / name
    cfg.write_bytes(config_text if isinstance(config_text, bytes) else config_text.encode())
    scen = tmp_path / "scen.toml"
    scen.write_text(f'extends = "c2"\nconfig = "{cfg}"\n')
    return cfg, scen


def c2_text() -> str:
    from taichi_seg.params import config_path

    return config_path("c2").read_text()


def commands(monkeypatch):
    monkeypatch.setattr(cli, "GROUPS", (cli.runs, cli.analysis, cli.interop, cli.render))


def snapshots(n=2, r=1, slots=3, drop=()):
    arrays = {"time": np.arange(n, dtype=float), "step": np.arange(n), "position": np.full((n, r, slots, 2), 0.05),
              "velocity": np.zeros((n, r, slots, 2)), "angular_velocity": np.zeros((n, r, slots, 3)),
              "species": np.zeros((n, r, slots), np.int8), "active": np.ones((n, r, slots), bool),
              "rolling": np.zeros((n, r, slots), bool)}
    return {k: v for k, v in arrays.items() if k not in drop}


def fake_run(tmp_path, status="running"):
    run = synthetic_c2_run(tmp_path / "run", replicas=1, seconds=5.0)
    from taichi_seg.scenarios import resolve

    m = json.loads((run / MANIFEST).read_text())
    plan = resolve("c2", seconds=5.0, sample_every=5.0, replicas=1)  # the synthetic rows: t = 0 and 5 s
    m.update(status=status, reason=None, arch="cpu", plan=plan.to_dict())
    (run / MANIFEST).write_text(json.dumps(m))
    return run


def dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid
