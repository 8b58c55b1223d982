"""The engine-test options of tests/conftest.py reach the engine (what benchmarks/gpu_check.sh uses)."""

import os

import numpy as np

import taichi_seg as ts
from taichi_seg import runtime
from conftest import TEST_ARCH, TEST_MODE


def test_simulations_built_by_tests_use_the_test_arch_and_mode():
    sim = ts.Simulation(ts.load_params("c1"), np.zeros((2, 3), int))
    assert sim.arch == (TEST_ARCH or "cpu")
    threads = runtime.current().threads or os.cpu_count() or 1
    auto = "particles" if sim.arch == "cuda" else ("replicas" if threads >= 2 else "serial")
    assert sim.mode == (TEST_MODE or auto)
    assert ts.Simulation(ts.load_params("c1"), np.zeros((2, 3), int), mode="serial").mode == "serial"
