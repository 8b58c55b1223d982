"""Test-session options.

``TAICHI_SEG_TEST_ARCH`` (e.g. ``cuda``) and ``TAICHI_SEG_TEST_MODE`` (e.g. ``particles``) make
every ``Simulation`` a test builds without naming an arch / mode use those instead of the defaults
(cpu, auto), so the engine tests (test_substrate T1-T5, test_contact T6-T11, test_engine T12 and
the contacts-vs-brute-force checks) run unchanged, with their CPU tolerances, on a GPU:

    TAICHI_SEG_TEST_ARCH=cuda TAICHI_SEG_TEST_MODE=particles pytest tests/test_engine.py

(benchmarks/gpu_check.sh does this). Unset, nothing changes.
"""

import os

import pytest

TEST_ARCH = os.environ.get("TAICHI_SEG_TEST_ARCH") or None
TEST_MODE = os.environ.get("TAICHI_SEG_TEST_MODE") or None


def pytest_report_header(config):
    if TEST_ARCH or TEST_MODE:
        return [f"taichi-seg engine tests: arch={TEST_ARCH or 'cpu (default)'}, mode={TEST_MODE or 'auto (default)'} "
                f"(TAICHI_SEG_TEST_ARCH / TAICHI_SEG_TEST_MODE)"]
    return []


def pytest_configure(config):
    if TEST_ARCH == "cuda":
        from taichi_seg import runtime

        if not runtime.cuda_available():
            pytest.exit("TAICHI_SEG_TEST_ARCH=cuda but Taichi finds no CUDA device here", returncode=3)


@pytest.fixture(autouse=True)
def _engine_arch_and_mode(monkeypatch):
    if not (TEST_ARCH or TEST_MODE):
        yield
        return
    import taichi_seg.simulation as simulation

    original = simulation.Simulation.__init__

    def init(self, params, species, *args, **kwargs):
        if TEST_ARCH and not args:
            kwargs.setdefault("arch", TEST_ARCH)
        if TEST_MODE:
            kwargs.setdefault("mode", TEST_MODE)
        original(self, params, species, *args, **kwargs)

    monkeypatch.setattr(simulation.Simulation, "__init__", init)
    yield
