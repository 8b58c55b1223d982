"""CUDA against the CPU (issue 13 item 5): skipped where Taichi finds no CUDA device.

The engine tests themselves run on CUDA through TAICHI_SEG_TEST_ARCH (tests/conftest.py); this
file adds the direct comparison: the same dense, driven C1 pack stepped in mode "particles" on
the CPU and on CUDA agrees to 1e-9 m (the tolerance of the CPU's own mode comparison, since the
force summation order differs), and CUDA's contact set equals the all-pairs search.
"""

import numpy as np
import pytest

import taichi_seg as ts
from taichi_seg import runtime
from test_engine import D, _brute_contacts, _dense


def _cuda():
    try:
        return runtime.cuda_available()
    except Exception:  # noqa: BLE001 - no taichi CUDA build, no driver: not available
        return False


pytestmark = pytest.mark.skipif(not _cuda(), reason="no CUDA device (Taichi finds none here)")


def _run(arch, p, pos, vel, spin, species, seconds):
    sim = ts.Simulation(p, species, arch=arch, mode="particles")
    sim.set_state(position=pos, velocity=vel, angular_velocity=spin)
    sim.run(seconds)
    snap = sim.snapshot()
    out = {"position": snap.position.copy(), "velocity": snap.velocity.copy(),
           "normal": float(np.sum(snap.dissipation["normal"])), "contacts": sim.contact_pairs()[0]}
    return out


@pytest.mark.parametrize("profile", ["reference", "fast"])
def test_cuda_particles_matches_cpu(profile):
    p = ts.load_params("c1", {"numerics.profile": profile})
    pos, vel, spin, species = _dense(600, 5, p, speed=0.1, replicas=2, spacing=1.0)
    cpu = _run("cpu", p, pos, vel, spin, species, 0.01)
    gpu = _run("cuda", p, pos, vel, spin, species, 0.01)
    runtime.ensure("cpu")
    assert np.abs(cpu["position"] - gpu["position"]).max() < 1e-9
    assert np.abs(cpu["velocity"] - gpu["velocity"]).max() < 1e-6
    assert gpu["normal"] == pytest.approx(cpu["normal"], rel=1e-6)
    assert gpu["contacts"] == _brute_contacts(gpu["position"][0], D)
    assert len(gpu["contacts"]) > 100
