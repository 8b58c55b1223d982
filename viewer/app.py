"""The viewer window: a GGUI canvas showing the renderer's frame, and a control panel.

Keys: space play/pause, n single step, r reset, + / - speed, c colour mode, p screenshot,
v start/stop recording, [ / ] previous/next replica, left/right scrub (replay), Esc quit.
Everything a key or widget does is a :class:`~viewer.controller.ViewerController` method.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np

from taichi_seg.errors import TaichiSegError

PANEL_PX = 300  #: height of the control area below the picture [px]


def display_unavailable_reason() -> str | None:
    """None where a window can open (a display and a Vulkan driver), else why not."""
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return "no display (DISPLAY is not set)"
    from taichi_seg.render.ggui import ggui_unavailable_reason

    return ggui_unavailable_reason()


def build_controller(target: str, arch: str = "auto", seed: int = 0):
    """(params, replica_params, make) for a scenario name (live) or a run folder (replay), where
    ``make(render)`` builds the :class:`ViewerController` once the renderer exists."""
    from taichi_seg.runfolder import load_run

    from .controller import ViewerController

    path = Path(target)
    if path.is_dir():
        params, replica_params, arrays = load_run(path)
        return params, replica_params, lambda render: ViewerController(
            replay=(params, replica_params, arrays), render=render, name=path.name)
    from taichi_seg.scenarios import protocol, resolve

    plan = resolve(target, replicas=1, seed=seed)
    params = plan.params()
    print(f"viewer: preparing {plan.scenario} (settling for {plan.equilibration:g} simulated s) ...", file=sys.stderr)
    prepared = protocol.prepare(plan, params, arch=arch)

    def factory(p, species):
        return protocol.new_simulation(p, species, arch=arch, seed=seed)

    return params, None, lambda render: ViewerController(prepared.simulation, sim_factory=factory, render=render,
                                                         name=plan.scenario)


def main(target: str = "c2", arch: str = "auto", width: int = 1280, palette: str = "paper", seed: int = 0,
         max_frames: int | None = None, screenshot=None) -> int:
    """Open the viewer on ``target`` (c1, c2, another scenario, or a run folder)."""
    reason = display_unavailable_reason()
    if reason is not None:
        raise TaichiSegError(f"the viewer cannot open a window here ({reason}); "
                             f"film a run instead: taichi-seg render RUN_DIR")
    from taichi_seg.render import Renderer

    params, replica_params, make = build_controller(target, arch=arch, seed=seed)
    renderer = Renderer(params, width=width, palette=palette, replica_params=replica_params, arch=arch)
    ctl = make(lambda data, r, p: renderer.render(data, r, params=p))
    run_window(ctl, renderer, max_frames=max_frames, screenshot=screenshot)
    return 0


def run_window(ctl, renderer, max_frames: int | None = None, screenshot=None) -> None:
    """The GGUI loop. ``max_frames`` and ``screenshot`` (a PNG path written at the end) are for tests."""
    from taichi_seg.runtime import _taichi

    ti = _taichi()
    w, h = renderer.width, renderer.height
    window = ti.ui.Window("taichi-seg viewer", (w, h + PANEL_PX), vsync=True)
    canvas, gui = window.get_canvas(), window.get_gui()
    picture = np.zeros((w, h + PANEL_PX, 3), dtype=np.uint8)
    picture[:] = 40
    frames = 0
    while window.running:
        _keys(window, ctl)
        data = ctl.tick()
        if renderer.style.colour_mode != ctl.colour_mode:
            renderer.set_style(colour_mode=ctl.colour_mode)
        img = renderer.render(data, ctl.replica, params=ctl.params)
        picture[:, PANEL_PX:] = img[::-1].transpose(1, 0, 2)  # GGUI images are [x, y], y up
        canvas.set_image(picture)
        _panel(gui, ctl, PANEL_PX / (h + PANEL_PX))
        frames += 1
        if max_frames is not None and frames >= max_frames:
            if screenshot is not None:
                window.save_image(str(screenshot))
            break
        window.show()
    if ctl.recording:
        ctl.stop_recording()
    window.destroy()


def _keys(window, ctl) -> None:
    from taichi_seg.runtime import _taichi

    ti_ui = _taichi().ui
    for e in window.get_events(ti_ui.PRESS):
        key = e.key
        if key == ti_ui.SPACE:
            ctl.toggle_play()
        elif key == "n":
            ctl.step_once()
        elif key == "r":
            ctl.reset()
        elif key in ("+", "="):
            ctl.faster()
        elif key == "-":
            ctl.slower()
        elif key == "c":
            ctl.cycle_colour_mode()
        elif key == "p":
            ctl.screenshot()
        elif key == "v" and ctl.live:
            ctl.toggle_recording()
        elif key == "[":
            ctl.set_replica(ctl.replica - 1)
        elif key == "]":
            ctl.set_replica(ctl.replica + 1)
        elif key == ti_ui.LEFT and not ctl.live:
            ctl.scrub(ctl.index - 1)
        elif key == ti_ui.RIGHT and not ctl.live:
            ctl.scrub(ctl.index + 1)
        elif key == ti_ui.ESCAPE:
            window.running = False


def _moved(new: float, old: float) -> bool:
    """Whether a slider moved (GGUI sliders hand back float32: ignore the rounding)."""
    return abs(new - old) > 1e-6 * max(1.0, abs(old))


def _panel(gui, ctl, height: float) -> None:
    """The control panel, in the bottom ``height`` fraction of the window."""
    with gui.sub_window("controls", 0.0, 1.0 - height, 0.5, height) as g:
        r = ctl.readout()
        g.text(f"t = {r['time']:.2f} s   Gamma = {r['gamma']:.3f}   replica {ctl.replica}/{ctl.n_replicas - 1}")
        g.text(f"left of crest: N_light = {r['n_light']}, N_dark = {r['n_dark']}")
        if r["energy"] is not None:
            g.text(f"kinetic {r['kinetic'] * 1e6:.2f} uJ   kinetic+elastic {r['energy'] * 1e6:.2f} uJ")
        if g.button("pause" if ctl.playing else "play"):
            ctl.toggle_play()
        if g.button("step"):
            ctl.step_once()
        if g.button("reset"):
            ctl.reset()
        if g.button(f"colour: {ctl.colour_mode}"):
            ctl.cycle_colour_mode()
        if g.button("screenshot"):
            ctl.screenshot()
        if ctl.live:
            auto = g.checkbox("automatic speed", ctl.auto_speed)
            if auto != ctl.auto_speed:
                ctl.set_auto_speed(auto)
            n = g.slider_int("steps/frame", ctl.substeps, 1, 4000)
            if n != ctl.substeps:
                ctl.set_substeps(n)
            if g.button("stop recording" if ctl.recording else "start recording"):
                ctl.toggle_recording()
        else:
            i = g.slider_int("snapshot", ctl.index, 0, max(ctl.n_frames - 1, 0))
            if i != ctl.index:
                ctl.scrub(i)
        if ctl.message:
            g.text(ctl.message)
    if not ctl.live:
        return
    with gui.sub_window("parameters", 0.5, 1.0 - height, 0.5, height) as g:
        a = g.slider_float("A [cm]", ctl.amplitude * 100, 0.0, 5.0)
        f = g.slider_float("f [Hz]", ctl.frequency, 0.0, 5.0)
        if _moved(a, ctl.amplitude * 100) or _moved(f, ctl.frequency):
            ctl.set_drive(amplitude=a / 100, frequency=f)
        for s, label in (("smooth", "light"), ("rough", "dark")):
            mk = g.slider_float(f"mu_k {label}", ctl.mu[s]["mu_k"], 0.0, 1.0)
            if _moved(mk, ctl.mu[s]["mu_k"]):
                ctl.set_mu(s, "mu_k", mk)
            mr = g.slider_float(f"mu_r {label} [1e-3]", ctl.mu[s]["mu_r"] * 1e3, 0.0, 20.0)
            if _moved(mr, ctl.mu[s]["mu_r"] * 1e3):
                ctl.set_mu(s, "mu_r", mr / 1e3)
        sliding = g.checkbox("sliding friction", ctl.sliding)
        if sliding != ctl.sliding:
            ctl.set_sliding(sliding)
        rolling = g.checkbox("rolling friction", ctl.rolling_friction)
        if rolling != ctl.rolling_friction:
            ctl.set_rolling_friction(rolling)
