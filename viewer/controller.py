"""The viewer's control logic, with no window: what every button and slider does.

:class:`ViewerController` drives either a live simulation (anything with the
``taichi_seg.Simulation`` interface of docs/CONTRACT.md: ``step``, ``snapshot``, ``get_state``,
``load_state``, ``set_replica_params``, ``params``, ``dt``, ``time``) or the replay of a run folder's
snapshots. The window (``viewer/app.py``) only maps keys and widgets to these methods and draws
what :meth:`ViewerController.tick` returns, so all of it is tested without a display.

Parameter changes build a new :class:`~taichi_seg.params.Params` from the slider values. Keys in
``PER_REPLICA_KEYS`` (drive, mu) reach the running simulation through ``set_replica_params``
without recompiling; any other key (``substrate.sliding``) needs a new simulation, which
``sim_factory(params, species)`` builds and which continues from the current state.
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import Callable

import numpy as np

from taichi_seg.errors import TaichiSegError
from taichi_seg.params import PER_REPLICA_KEYS, flat_dict
from taichi_seg.render.style import COLOUR_MODES
from taichi_seg.runfolder import RunFolder, manifest_for, snapshot_record, utc_now, utc_stamp

SPECIES = ("smooth", "rough")
MU_KEYS = ("mu_k", "mu_r")


class ViewerController:
    """Play/pause, step, reset, speed, parameters, colour mode, screenshots, recording, replay.

    Args:
        sim: a live simulation, or None for replay.
        replay: for replay, ``(params, replica_params, arrays)`` as from
            :func:`taichi_seg.render.load_run`.
        sim_factory: ``(params, species) -> simulation`` to rebuild after a non-per-replica change.
        render: ``(snapshot-or-frame, replica, params) -> (H, W, 3) uint8`` for screenshots and
            recordings (``params``: those in force, for the overlay).
        record_base: folder that receives screenshots and recordings.
        name: scenario name, for recording folders.
        frame_time: simulated time one frame advances at most (real time at 60 frames/s) [s].
        frame_budget: wall time the simulation may take per frame while the speed is automatic [s].
    """

    def __init__(self, sim=None, *, replay=None, sim_factory: Callable | None = None,
                 render: Callable | None = None, record_base="recordings", name: str = "view",
                 frame_time: float = 1.0 / 60.0, frame_budget: float = 0.04):
        if (sim is None) == (replay is None):
            raise TaichiSegError("give either a simulation or a replay")
        self.sim, self.sim_factory, self.render = sim, sim_factory, render
        self.record_base, self.name = Path(record_base), name
        self.playing = True
        self.replica = 0
        self.colour_mode = "species"
        self.message = ""
        self._recording = None
        if sim is not None:
            self.base_params = sim.params
            # automatic speed: as many steps per frame as fit in frame_budget, at most real time
            self.auto_speed, self.frame_budget = True, float(frame_budget)
            self.max_auto_substeps = max(1, int(round(frame_time / sim.dt)))
            self.substeps = min(self.max_auto_substeps, 64)
            self._initial = sim.get_state()
            self._initial_time = float(sim.time)
            p = sim.params
            self.amplitude, self.frequency = p.drive.amplitude, p.drive.frequency
            self.mu = {s: {k: getattr(getattr(p, s), k) for k in MU_KEYS} for s in SPECIES}
            self.sliding = p.substrate.sliding
            self.rolling_friction = True
            self._snapshot = sim.snapshot()
        else:
            self.base_params, self.replica_params, self.arrays = replay
            self.substeps = 1  # snapshots per frame
            self.auto_speed = False
            self.index = 0
            p = self.base_params
            self.amplitude, self.frequency = p.drive.amplitude, p.drive.frequency

    # ---- what is shown -----------------------------------------------------------------------------
    @property
    def live(self) -> bool:
        return self.sim is not None

    @property
    def n_replicas(self) -> int:
        return self.sim.n_replicas if self.live else int(self.arrays["position"].shape[1])

    @property
    def n_frames(self) -> int:
        """Snapshots of the replay (0 when live)."""
        return 0 if self.live else int(len(self.arrays["time"]))

    @property
    def gamma(self) -> float:
        """Gamma = A omega^2 / g of the current slider values [-]."""
        from taichi_seg.params import GRAVITY

        return self.amplitude * (2 * math.pi * self.frequency) ** 2 / GRAVITY

    @property
    def params(self):
        """The parameters in force (live) or of the shown replica (replay)."""
        if self.live:
            if getattr(self.sim, "replica_params", None):
                return self.sim.replica_params[self.replica]
            return self.sim.params
        if self.replica_params and self.replica < len(self.replica_params):
            return self.replica_params[self.replica]
        return self.base_params

    def current(self):
        """What to draw now: a Snapshot (live) or a dict of one snapshot's arrays (replay)."""
        if self.live:
            return self._snapshot
        from taichi_seg.render.movie import snapshot_frame

        return snapshot_frame(self.arrays, self.index)

    def readout(self) -> dict:
        """Time [s], Gamma, N_light/N_dark left of the crest, kinetic and total energy [J] (live)."""
        data = self.current()
        from taichi_seg.render.scene import Frame

        frame = Frame.of(data, self.replica)
        n_light, n_dark = frame.count_left_of(self.params.crest_x)
        out = {"time": frame.time, "gamma": self.gamma if self.live else self.params.drive.gamma,
               "n_light": n_light, "n_dark": n_dark, "kinetic": None, "energy": None}
        if self.live:
            out["kinetic"] = float(data.kinetic[self.replica])
            out["energy"] = float(data.energy[self.replica])
        return out

    # ---- time ------------------------------------------------------------------------------------
    def toggle_play(self) -> None:
        self.playing = not self.playing

    def tick(self):
        """Advance one frame if playing; returns what to draw (see :meth:`current`)."""
        if self.playing:
            self._advance()
        return self.current()

    def step_once(self) -> None:
        """Advance one frame while paused (``substeps`` steps, or one snapshot in replay)."""
        self.playing = False
        self._advance()

    def _advance(self) -> None:
        if not self.live:
            self.index = min(self.index + self.substeps, self.n_frames - 1)
            if self.index == self.n_frames - 1:
                self.playing = False
            return
        start = time.perf_counter()
        try:
            self.sim.step(self.substeps)
        except TaichiSegError as exc:  # SimulationError: stop and show it, keep the window
            self.playing = False
            self.message = str(exc).splitlines()[0]
            return
        elapsed = time.perf_counter() - start
        if self.auto_speed and elapsed > 0:
            target = self.substeps * self.frame_budget / elapsed
            self.substeps = int(np.clip(0.5 * (self.substeps + target), 1, self.max_auto_substeps))
        self._snapshot = self.sim.snapshot()
        if self._recording is not None:
            self._record_frame()

    def reset(self) -> None:
        """Back to the initial state (live) or the first snapshot (replay); parameters are kept."""
        if self.live:
            self.sim.load_state(self._initial)
            self._apply_params()
            self._snapshot = self.sim.snapshot()
        else:
            self.index = 0
        self.message = ""

    def set_substeps(self, n: int) -> None:
        """Time steps (live) or snapshots (replay) per frame, at least 1; ends the automatic speed."""
        self.substeps = max(1, int(n))
        self.auto_speed = False

    def set_auto_speed(self, on: bool) -> None:
        """Live: choose the steps per frame so that stepping takes about ``frame_budget`` of wall time."""
        self.auto_speed = bool(on) and self.live

    def faster(self) -> None:
        self.set_substeps(self.substeps * 2)

    def slower(self) -> None:
        self.set_substeps(self.substeps // 2)

    def scrub(self, index: int) -> None:
        """Replay: show snapshot ``index`` (clamped)."""
        if self.live:
            raise TaichiSegError("scrubbing needs a replay")
        self.index = int(np.clip(index, 0, self.n_frames - 1))

    def scrub_time(self, t: float) -> None:
        """Replay: show the last snapshot at or before time ``t`` [s]."""
        times = np.asarray(self.arrays["time"], dtype=float)
        self.scrub(max(int(np.searchsorted(times, t, side="right")) - 1, 0))

    # ---- parameters ------------------------------------------------------------------------------
    def set_drive(self, amplitude: float | None = None, frequency: float | None = None) -> None:
        """Amplitude A [m] and frequency f [Hz] of the plate, applied at once."""
        if amplitude is not None:
            self.amplitude = max(0.0, float(amplitude))
        if frequency is not None:
            self.frequency = max(0.0, float(frequency))
        self._apply_params()

    def set_mu(self, species: str, key: str, value: float) -> None:
        """``set_mu("rough", "mu_r", 5e-3)``: a friction coefficient of one species."""
        if species not in SPECIES or key not in MU_KEYS:
            raise TaichiSegError(f"unknown coefficient {species}.{key}")
        self.mu[species][key] = max(0.0, float(value))
        self._apply_params()

    def set_sliding(self, on: bool) -> None:
        """Sliding friction on (the default model) or off ("always rolling", a rebuild)."""
        self.sliding = bool(on)
        self._apply_params()

    def set_rolling_friction(self, on: bool) -> None:
        """Rolling friction on, or mu_r = 0 for both species while off (the slider values are kept)."""
        self.rolling_friction = bool(on)
        self._apply_params()

    def wanted_params(self):
        """The Params the sliders and toggles describe."""
        over = {"drive.amplitude": self.amplitude, "drive.frequency": self.frequency,
                "substrate.sliding": self.sliding}
        for s in SPECIES:
            over[f"species.{s}.mu_k"] = self.mu[s]["mu_k"]
            over[f"species.{s}.mu_r"] = self.mu[s]["mu_r"] if self.rolling_friction else 0.0
        return self.base_params.with_overrides(over, source=f"{self.base_params.source} (viewer)")

    def _apply_params(self) -> None:
        if not self.live:
            raise TaichiSegError("parameters can only be changed in a live simulation")
        want = self.wanted_params()
        have, new = flat_dict(self.sim.params), flat_dict(want)
        if any(new[k] != have[k] and k not in PER_REPLICA_KEYS for k in new):
            self._rebuild(want)
        for r in range(self.sim.n_replicas):
            self.sim.set_replica_params(r, want)

    def _rebuild(self, params) -> None:
        """A new simulation for ``params`` that continues from the current state."""
        if self.sim_factory is None:
            raise TaichiSegError("this change needs a new simulation, and the viewer has no factory for one")
        state = self.sim.get_state()
        self.sim = self.sim_factory(params, self._snapshot.species)
        self.sim.load_state(state)  # the initial state stays valid: same R, N and capacities
        self.base_params = self.sim.params

    # ---- looks -------------------------------------------------------------------------------------
    def cycle_colour_mode(self) -> str:
        self.colour_mode = COLOUR_MODES[(COLOUR_MODES.index(self.colour_mode) + 1) % len(COLOUR_MODES)]
        if not self.live and self.colour_mode == "rolling" and "rolling" not in self.arrays:
            self.colour_mode = COLOUR_MODES[0]
        return self.colour_mode

    def set_replica(self, r: int) -> None:
        self.replica = int(np.clip(r, 0, self.n_replicas - 1))

    # ---- files -------------------------------------------------------------------------------------
    def _image(self):
        if self.render is None:
            raise TaichiSegError("no renderer attached")
        return self.render(self.current(), self.replica, self.params)

    def screenshot(self, path=None) -> Path:
        """Write the current frame as a PNG (default ``record_base/screenshot-<UTC>.png``)."""
        from taichi_seg.render.movie import write_png

        path = Path(path) if path else self.record_base / f"screenshot-{self.name}-{utc_stamp()}.png"
        write_png(path, self._image())
        self.message = f"saved {path}"
        return path

    @property
    def recording(self) -> bool:
        return self._recording is not None

    def start_recording(self, fps: float = 30.0) -> Path:
        """Start recording to a new run folder ``record_base/<name>-view-<UTC>/`` (live only)."""
        from taichi_seg.render.movie import MovieWriter

        if not self.live:
            raise TaichiSegError("recording needs a live simulation (a replay is a recording already)")
        if self._recording is not None:
            return self._recording["folder"].path
        p = self.sim.params
        manifest = manifest_for(self.name, self.wanted_params(), replicas=self.sim.n_replicas,
                                n_slots=int(self._snapshot.position.shape[1]), seconds=0.0, variant="viewer",
                                status="running", start_time=utc_now(), reason="recorded from the live viewer",
                                command=["python", "-m", "viewer"], crest_x=p.crest_x,
                                box={"length": p.box.length, "width": p.box.width})
        folder = RunFolder.create(self.record_base / f"{self.name}-view-{utc_stamp()}", manifest)
        self._recording = {"folder": folder, "writer": MovieWriter(folder.path / "movie.mp4", fps), "snaps": []}
        self._record_frame()
        self.message = f"recording to {folder.path}"
        return folder.path

    def _record_frame(self) -> None:
        rec, snap = self._recording, self._snapshot
        rec["snaps"].append(snapshot_record(snap))
        if self.render is not None:
            rec["writer"].append(self.render(snap, self.replica, self.params))

    def stop_recording(self) -> Path | None:
        """Finish the recording: the movie, the snapshots and the manifest (docs/CONTRACT.md)."""
        rec, self._recording = self._recording, None
        if rec is None:
            return None
        folder, snaps = rec["folder"], rec["snaps"]
        rec["writer"].close()
        folder.write_snapshots(snaps)
        folder.write_manifest(status="completed", end_time=utc_now(),
                              seconds=float(snaps[-1]["time"] - snaps[0]["time"]))
        self.message = f"recorded {len(snaps)} frames to {folder.path}"
        return folder.path

    def toggle_recording(self) -> Path | None:
        return self.stop_recording() if self.recording else self.start_recording()
