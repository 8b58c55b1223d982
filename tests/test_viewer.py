"""Viewer: the control logic against a fake simulation (no window), replay of a run folder, the
no-display message, and one real window under Xvfb with lavapipe (skipped where those are missing)."""

import glob
import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from taichi_seg import Snapshot, TaichiSegError, load_params
from taichi_seg.params import check_replica_compatible
from taichi_seg.render import Renderer, load_run
from viewer.controller import ViewerController

sys.path.insert(0, str(Path(__file__).parent))
from test_render import make_run  # noqa: E402

CHANNELS = ("normal", "tangential", "walls", "substrate", "rolling", "absorbed")


class FakeSim:
    """The Simulation interface of docs/CONTRACT.md, moving every sphere at 1 cm/s in x."""

    def __init__(self, params, species=None, n=6):
        self.params = params
        self.n_replicas, self.dt, self.step_count = 1, 1e-3, 0
        self.replica_params = [params]
        self.species = np.array([[0, 1] * (n // 2)]) if species is None else np.asarray(species)
        n = self.species.shape[1]
        self.x = np.column_stack([np.linspace(0.02, 0.2, n), np.full(n, 0.05)])[None]
        self.applied = []

    @property
    def time(self):
        return self.step_count * self.dt

    def step(self, n=1):
        self.step_count += n
        self.x[..., 0] += n * self.dt * 0.01

    def snapshot(self):
        R, N = self.species.shape
        z = np.zeros(R)
        return Snapshot(time=self.time, step=self.step_count, position=self.x.copy(),
                        velocity=np.zeros((R, N, 2)), angular_velocity=np.zeros((R, N, 3)),
                        species=self.species.astype(np.int8), rolling=np.ones((R, N), bool),
                        active=self.species >= 0, kinetic=z + 1e-6, elastic=z, work_drive=z, work_gravity=z,
                        dissipation={c: z for c in CHANNELS})

    def get_state(self):
        return {"x": self.x.copy(), "step_count": self.step_count}

    def load_state(self, state):
        self.x, self.step_count = state["x"].copy(), int(state["step_count"])

    def set_replica_params(self, r, params):
        check_replica_compatible(self.params, params)
        self.replica_params[r] = params
        self.applied.append(params)


@pytest.fixture
def c2():
    return load_params("c2")


@pytest.fixture
def ctl(c2, tmp_path):
    renderer = Renderer(c2, width=160, backend="numpy")
    return ViewerController(FakeSim(c2), sim_factory=lambda p, s: FakeSim(p, s), record_base=tmp_path,
                            render=lambda data, r, p: renderer.render(data, r, params=p), name="c2")


def test_automatic_speed_stays_within_real_time(ctl):
    assert ctl.auto_speed
    for _ in range(30):
        ctl.tick()  # the fake steps take no time: the speed climbs to real time and stops there
    assert ctl.substeps == ctl.max_auto_substeps == round((1 / 60) / ctl.sim.dt)


def test_play_advances_and_pause_stops_time(ctl):
    ctl.set_substeps(10)
    assert not ctl.auto_speed
    ctl.tick()
    assert ctl.sim.time == pytest.approx(0.010)
    ctl.toggle_play()
    for _ in range(3):
        ctl.tick()
    assert ctl.sim.time == pytest.approx(0.010)
    ctl.step_once()
    assert ctl.sim.time == pytest.approx(0.020) and not ctl.playing
    ctl.faster()
    assert ctl.substeps == 20
    ctl.slower(), ctl.slower(), ctl.set_substeps(0)
    assert ctl.substeps == 1


def test_reset_goes_back_to_the_start(ctl):
    x0 = ctl.current().position.copy()
    ctl.set_substeps(100)
    ctl.tick()
    assert not np.allclose(ctl.current().position, x0)
    ctl.reset()
    assert ctl.sim.time == 0 and np.allclose(ctl.current().position, x0)


def test_drive_and_friction_reach_the_simulation_on_the_fly(ctl):
    sim = ctl.sim
    ctl.set_drive(amplitude=0.02, frequency=1.5)
    p = sim.replica_params[0]
    assert (p.drive.amplitude, p.drive.frequency) == (0.02, 1.5)
    assert ctl.gamma == pytest.approx(p.drive.gamma)
    ctl.set_mu("rough", "mu_r", 6e-3)
    ctl.set_mu("smooth", "mu_k", 0.2)
    p = sim.replica_params[0]
    assert p.rough.mu_r == 6e-3 and p.smooth.mu_k == 0.2
    ctl.set_rolling_friction(False)
    p = sim.replica_params[0]
    assert p.rough.mu_r == 0.0 and p.smooth.mu_r == 0.0
    ctl.set_rolling_friction(True)
    assert sim.replica_params[0].rough.mu_r == 6e-3  # the slider value came back
    assert ctl.sim is sim  # all of that without a new simulation
    with pytest.raises(TaichiSegError):
        ctl.set_mu("rough", "mu_x", 1.0)


def test_sliding_toggle_rebuilds_and_keeps_the_state(ctl):
    ctl.set_substeps(50)
    ctl.tick()
    old, x = ctl.sim, ctl.current().position.copy()
    ctl.set_drive(amplitude=0.021)
    ctl.set_sliding(False)
    assert ctl.sim is not old and ctl.sim.params.substrate.sliding is False
    assert ctl.sim.replica_params[0].drive.amplitude == 0.021
    assert ctl.sim.time == pytest.approx(0.05) and np.allclose(ctl.sim.snapshot().position, x)


def test_readout_colour_mode_screenshot_and_recording(ctl, tmp_path):
    r = ctl.readout()
    assert (r["n_light"], r["n_dark"]) == (2, 2)  # spheres 0-3 have x < crest_x = L/2
    assert r["energy"] == pytest.approx(1e-6)
    assert [ctl.cycle_colour_mode() for _ in range(3)] == ["speed", "rolling", "species"]
    shot = ctl.screenshot()
    assert shot.exists() and shot.parent == tmp_path
    folder = ctl.start_recording(fps=10)
    for _ in range(3):
        ctl.tick()
    assert ctl.stop_recording() == folder
    params, _, arrays = load_run(folder)
    assert arrays["position"].shape == (4, 1, 6, 2) and params.hill.height == ctl.base_params.hill.height
    assert (folder / "movie.mp4").exists()


def test_replay_scrubs_through_a_run_folder(tmp_path):
    run = make_run(tmp_path / "run", n_snapshots=6)
    params, rp, arrays = load_run(run)
    ctl = ViewerController(replay=(params, rp, arrays))
    assert ctl.n_frames == 6 and ctl.n_replicas == 2
    ctl.tick()
    assert ctl.index == 1
    ctl.scrub_time(0.35)
    assert ctl.index == 3 and ctl.current()["time"] == pytest.approx(0.3)
    ctl.scrub(99)
    assert ctl.index == 5
    ctl.reset()
    ctl.set_replica(1)
    assert ctl.readout()["gamma"] == pytest.approx(rp[1].drive.gamma)
    ctl.playing = True
    for _ in range(10):
        ctl.tick()
    assert ctl.index == 5 and not ctl.playing  # stops at the end
    with pytest.raises(TaichiSegError):
        ctl.set_drive(amplitude=0.01)
    with pytest.raises(TaichiSegError):
        ctl.start_recording()


def test_no_display_says_so_in_one_line(monkeypatch):
    from viewer.app import main

    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(TaichiSegError, match="taichi-seg render") as info:
        main("c2")
    assert "\n" not in str(info.value)


def _window_test_missing() -> str | None:
    if shutil.which("xvfb-run") is None or shutil.which("Xvfb") is None:
        return "Xvfb is not installed (Debian package xvfb)"
    icds = glob.glob("/usr/share/vulkan/icd.d/*.json") + glob.glob("/etc/vulkan/icd.d/*.json")
    if not icds and not os.environ.get("VK_ICD_FILENAMES"):
        return "no Vulkan driver (Debian packages mesa-vulkan-drivers libvulkan1 give lavapipe)"
    return None


@pytest.mark.skipif(_window_test_missing() is not None, reason=str(_window_test_missing()))
def test_real_window_under_xvfb_shows_spheres(tmp_path):
    run = make_run(tmp_path / "run", n=20)
    shot = tmp_path / "window.png"
    script = textwrap.dedent(f"""
        from viewer.app import main
        main({str(run)!r}, arch="cpu", width=640, max_frames=4, screenshot={str(shot)!r})
    """)
    env = dict(os.environ, PYTHONPATH=str(Path(__file__).parents[1]), ENABLE_TAICHI_HEADER_PRINT="0")
    proc = subprocess.run(["xvfb-run", "-a", "-s", "-screen 0 1280x1024x24", sys.executable, "-c", script],
                          cwd=tmp_path, env=env, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr[-2000:]
    import imageio.v2 as iio

    img = np.asarray(iio.imread(shot))[..., :3].astype(int)
    pal = Renderer(load_params("c2"), backend="numpy").style.palette
    lum = img.mean(axis=2)
    picture = img[: img.shape[0] - 300]  # the frame above the control panel
    plate = np.abs(picture - np.rint(np.multiply(pal.plate, 255))).max(axis=2) <= 12
    dark = picture.mean(axis=2) < 60
    assert plate.mean() > 0.3, "the plate is not shown"
    assert dark.sum() > 20 * 5, "no dark (rough) spheres in the window"
    assert lum.shape[1] == 640
