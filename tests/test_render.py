"""Renderer: colours at sphere centres, background elsewhere, size and orientation, backends agree,
movies and frame folders have the right frame count and size, outputs appear atomically."""

import json
from pathlib import Path

import numpy as np
import pytest

from taichi_seg import Snapshot, TaichiSegError, load_params
from taichi_seg.render import (MovieObserver, MovieWriter, Renderer, centre_colour, palette,
                               render_run, sample_movie)
from taichi_seg.render.movie import real_time_fps
from taichi_seg.render.scene import Layout, paint_background

WIDTH = 320  # small images keep the tests fast


@pytest.fixture(scope="module")
def c2():
    return load_params("c2")


@pytest.fixture(scope="module")
def c1():
    return load_params("c1")


def _rgb(img, layout, x, y):
    r, c = layout.pixel_of(x, y)
    return img[r, c].astype(int)


def _snapshot(position, species, active=None, velocity=None, rolling=None, time=1.25):
    """A one-replica Snapshot built from (N, 2) positions [m]."""
    position = np.asarray(position, dtype=np.float64)[None]
    n = position.shape[1]
    species = np.asarray(species, dtype=np.int8)[None]
    zeros = np.zeros(1)
    return Snapshot(
        time=time, step=0, position=position,
        velocity=np.zeros_like(position) if velocity is None else np.asarray(velocity, float)[None],
        angular_velocity=np.zeros((1, n, 3)), species=species,
        rolling=np.ones((1, n), bool) if rolling is None else np.asarray(rolling, bool)[None],
        active=(species >= 0) if active is None else np.asarray(active, bool)[None],
        kinetic=zeros, elastic=zeros, work_drive=zeros, work_gravity=zeros,
        dissipation={c: zeros for c in ("normal", "tangential", "walls", "substrate", "rolling", "absorbed")},
    )


# spheres well apart: two smooth, two rough, one in each quadrant of the box
POS = np.array([[0.03, 0.02], [0.25, 0.09], [0.06, 0.09], [0.22, 0.025]])
SPECIES = np.array([0, 0, 1, 1])


@pytest.fixture(scope="module")
def flat_renderer(c1):
    return Renderer(c1, width=WIDTH, shading=False, overlay=False, capacity=8)


def test_image_size_is_width_by_a_multiple_of_16(flat_renderer, c1):
    img = flat_renderer.render(_snapshot(POS, SPECIES))
    assert img.shape == (flat_renderer.height, WIDTH, 3) and img.dtype == np.uint8
    assert flat_renderer.height % 16 == 0
    box_aspect = c1.box.length / c1.box.width
    assert flat_renderer.width / flat_renderer.height == pytest.approx(box_aspect, rel=0.25)


def test_x_is_right_and_y_is_up(flat_renderer):
    """A sphere at small (x, y) lands bottom left in the image, one at large (x, y) top right."""
    rough = np.asarray(palette("paper").rough) * 255
    for (x, y), (top, left) in (((0.03, 0.02), (False, True)), ((0.25, 0.09), (True, False))):
        img = flat_renderer.render({"position": [[x, y]], "species": [1]})
        dark = np.argwhere(np.abs(img.astype(int) - rough).max(axis=2) <= 2)
        row, col = dark.mean(axis=0)
        assert (row < img.shape[0] / 2) == top
        assert (col < img.shape[1] / 2) == left


def test_flat_discs_have_the_species_colours_and_background_elsewhere(flat_renderer, c1):
    img = flat_renderer.render(_snapshot(POS, SPECIES))
    pal, lay = flat_renderer.style.palette, flat_renderer.layout
    for (x, y), s in zip(POS, SPECIES):
        want = np.rint(np.asarray(pal.species_colour(s)) * 255)
        assert np.abs(_rgb(img, lay, x, y) - want).max() <= 1
    bg = paint_background(lay, flat_renderer.style, c1.box.length, c1.box.width, c1.crest_x, 0.0)
    far = np.ones(img.shape[:2], bool)
    rows, cols = np.indices(img.shape[:2])
    for x, y in lay.to_pixels(POS):
        far &= np.hypot(cols + 0.5 - x, rows + 0.5 - y) > lay.radius + 1.0
    assert np.array_equal(img[far], bg[far])
    plate = np.rint(np.asarray(pal.plate) * 255)
    assert np.abs(_rgb(img, lay, 0.14, 0.056) - plate).max() <= 1  # empty middle of the plate


def test_shaded_spheres_keep_their_colour_at_the_centre(c2):
    r = Renderer(c2, width=WIDTH, overlay=False, capacity=8)
    lay = r.layout
    # put each centre on a pixel centre, where the shading is exactly centre_colour
    rows, cols = zip(*(lay.pixel_of(x, y) for x, y in POS))
    pos = np.column_stack([(np.add(cols, 0.5) - lay.x0) / lay.scale, (lay.y0 - np.add(rows, 0.5)) / lay.scale])
    img = r.render(_snapshot(pos, SPECIES))
    pal = r.style.palette
    for (x, y), s in zip(pos, SPECIES):
        want = np.rint(centre_colour(pal.species_colour(s)) * 255)
        assert np.abs(_rgb(img, r.layout, x, y) - want).max() <= 2
    light, dark = (_rgb(img, r.layout, *POS[i]).mean() for i in (0, 2))
    assert light > dark + 100


def test_taichi_kernel_matches_numpy_reference(c2):
    rng = np.random.default_rng(3)
    pos = np.column_stack([rng.uniform(0, c2.box.length, 200), rng.uniform(0, c2.box.width, 200)])
    species = rng.integers(0, 2, 200)
    a = Renderer(c2, width=WIDTH, capacity=256).render({"position": pos, "species": species, "time": 2.0})
    b = Renderer(c2, width=WIDTH, backend="numpy").render({"position": pos, "species": species, "time": 2.0})
    assert np.abs(a.astype(int) - b.astype(int)).max() <= 1


def test_inactive_and_empty_slots_are_not_drawn(flat_renderer):
    empty = flat_renderer.render({"position": POS[:0], "species": SPECIES[:0]})
    img = flat_renderer.render(_snapshot(POS, [0, -1, 1, 1], active=[True, True, False, True]))
    lay = flat_renderer.layout
    for i in (1, 2):
        assert np.array_equal(_rgb(img, lay, *POS[i]), _rgb(empty, lay, *POS[i]))
    assert not np.array_equal(_rgb(img, lay, *POS[3]), _rgb(empty, lay, *POS[3]))


def test_hill_is_shaded_only_in_c2(c1, c2):
    style = Renderer(c1, width=WIDTH, backend="numpy").style
    lay = Layout.for_box(c1.box.length, c1.box.width, c1.spheres.radius, style)
    flat = paint_background(lay, style, c1.box.length, c1.box.width, c1.crest_x, 0.0)
    hill = paint_background(lay, style, c2.box.length, c2.box.width, c2.crest_x, c2.hill.height)
    y = 0.5 * c1.box.width
    left, right = (0.25 * c1.box.length, y), (0.75 * c1.box.length, y)
    assert np.array_equal(flat[lay.pixel_of(*left)], flat[lay.pixel_of(*right)])
    # lit left slope, shaded right one: as much as hill_tone says (kept small for the contrast)
    from taichi_seg.render.scene import hill_tone

    tones = hill_tone([left[0], right[0]], c2.crest_x, c2.box.length)
    want = np.mean(style.palette.plate) * 255 * (tones[0] - tones[1])
    assert want > 3
    got = hill[lay.pixel_of(*left)].mean() - hill[lay.pixel_of(*right)].mean()
    assert got == pytest.approx(want, abs=1.5)


def test_overlay_writes_text_in_the_band(c2):
    on = Renderer(c2, width=WIDTH, backend="numpy")
    off = Renderer(c2, width=WIDTH, backend="numpy", overlay=False)
    band = on.style.band_px
    img = on.render(_snapshot(POS, SPECIES))
    assert (img[:band].mean(axis=2) < 100).sum() > 50  # dark glyph pixels
    assert off.style.band_px == 0 and off.height <= on.height


def test_overlay_fits_a_480_px_c2_frame(c2):
    """The whole line (time, Gamma, 3-digit counts, replica label) fits; nothing is cut at the right."""
    from taichi_seg.render.renderer import MIN_FONT_PX, overlay_pieces, overlay_width

    r = Renderer(c2, width=480, backend="numpy", capacity=100, label_hint="replica 3")
    img = r.render(_snapshot(POS, SPECIES, time=599.96), label="replica 3")
    band = img[:r.style.band_px].mean(axis=2)
    ink_cols = np.flatnonzero((band < 128).any(axis=0))
    margin = int(r.layout.x0)
    assert ink_cols.min() >= margin - 1 and ink_cols.max() < 480 - margin   # inside the frame's margins
    pieces = overlay_pieces(r.style, c2, 599.96, 100, 100, "replica 3")
    assert overlay_width(pieces, r.style.font_px) <= 480 - 2 * margin
    assert r.style.font_px >= 11 > MIN_FONT_PX      # and still legible
    # the label's text is there: ink reaches into the last fifth of the line
    assert ink_cols.max() > 0.8 * (480 - 2 * margin)
    # a label longer than the hint shrinks that frame's text (or, past 9 px, ends in "...")
    for label in ("replica 3 of 16, seed 12", "replica 3, a label far longer than any the hint allowed for"):
        img = r.render(_snapshot(POS, SPECIES, time=599.96), label=label)
        ink_cols = np.flatnonzero((img[:r.style.band_px].mean(axis=2) < 128).any(axis=0))
        assert ink_cols.max() < 480 - margin and ink_cols.max() > 0.8 * (480 - 2 * margin)


def test_default_font_grows_with_the_width(c2):
    small, big = (Renderer(c2, width=w, backend="numpy", capacity=100) for w in (480, 1280))
    assert big.style.font_px >= 18 and small.style.font_px <= 14 and big.style.band_px > small.style.band_px


def test_wcag_contrast_of_known_colours():
    from taichi_seg.render.style import contrast_ratio, relative_luminance

    assert relative_luminance((1, 1, 1)) == pytest.approx(1.0) and relative_luminance((0, 0, 0)) == 0.0
    assert relative_luminance((0.5, 0.5, 0.5)) == pytest.approx(0.2140, abs=1e-4)   # sRGB mid grey
    assert contrast_ratio((1, 1, 1), (0, 0, 0)) == pytest.approx(21.0)
    assert contrast_ratio((0, 0, 0), (1, 1, 1)) == contrast_ratio((1, 1, 1), (0, 0, 0))
    assert contrast_ratio((0.2, 0.4, 0.6), (0.2, 0.4, 0.6)) == pytest.approx(1.0)
    # the palette this replaced: light spheres 0.82 grey on a 0.93 plate, 1.5:1 at the centre
    assert contrast_ratio((0.82, 0.83, 0.85), (0.93, 0.92, 0.88)) < 1.5


@pytest.mark.parametrize("name", ["paper", "colorblind", "contrast"])
@pytest.mark.parametrize("shading", [True, False])
def test_species_stand_out_from_the_plate_and_the_hill(name, shading):
    from taichi_seg.render.scene import palette_contrast
    from taichi_seg.render.style import MIN_CONTRAST, RenderStyle

    got = palette_contrast(RenderStyle(palette=palette(name), shading=shading))
    for key in ("light_plate", "light_hill", "dark_plate", "dark_hill"):
        assert got[key] >= MIN_CONTRAST, (name, key, got[key])


def test_rendered_spheres_keep_the_contrast_on_the_hill(c2):
    """Measured on the image: a light and a dark sphere on the hill's brightest and darkest plate."""
    from taichi_seg.render.style import MIN_CONTRAST, contrast_ratio

    for name in ("paper", "colorblind"):
        r = Renderer(c2, width=WIDTH, overlay=False, backend="numpy", palette=name)
        lay, d = r.layout, c2.spheres.diameter
        y = 0.5 * c2.box.width
        xs = (c2.crest_x - 1.5 * d, c2.crest_x + 1.5 * d, 2 * d, c2.box.length - 2 * d)
        pos = [[x, y + dy] for x in xs for dy in (-1.2 * d, 1.2 * d)]
        img = r.render({"position": pos, "species": [0, 1] * len(xs)})
        for (x, yy), s in zip(pos, [0, 1] * len(xs)):
            sphere = _rgb(img, lay, x, yy) / 255.0
            plate = _rgb(img, lay, x, yy + (0.8 * d if yy > y else -0.8 * d)) / 255.0   # just outside it
            assert contrast_ratio(sphere, plate) >= MIN_CONTRAST, (name, s, x)


def test_colour_modes_speed_and_rolling(c1):
    r = Renderer(c1, width=WIDTH, shading=False, overlay=False, backend="numpy")
    vel = [[0.0, 0.0], [0.15, 0.0], [0.0, 0.0], [0.0, 0.0]]
    r.set_style(colour_mode="speed")
    img = r.render(_snapshot(POS, SPECIES, velocity=vel))
    slow, fast = _rgb(img, r.layout, *POS[0]), _rgb(img, r.layout, *POS[1])
    assert fast.mean() > slow.mean() + 100  # cividis runs dark blue -> bright yellow
    r.set_style(colour_mode="rolling")
    img = r.render(_snapshot(POS, SPECIES, rolling=[True, False, True, False]))
    pal = r.style.palette
    assert np.abs(_rgb(img, r.layout, *POS[0]) - np.rint(np.multiply(pal.rolling, 255))).max() <= 1
    assert np.abs(_rgb(img, r.layout, *POS[1]) - np.rint(np.multiply(pal.sliding, 255))).max() <= 1


def test_colourblind_palette_keeps_light_and_dark_apart():
    pal = palette("colorblind")
    lum = lambda c: 0.2126 * c[0] + 0.7152 * c[1] + 0.0722 * c[2]  # noqa: E731
    assert lum(pal.smooth) > lum(pal.rough) + 0.3
    with pytest.raises(TaichiSegError):
        palette("rainbow")


def test_ggui_falls_back_to_the_raster_kernel_with_one_line(c1, monkeypatch, capsys):
    from taichi_seg.render import ggui

    monkeypatch.setattr(ggui, "ggui_unavailable_reason", lambda: "no Vulkan driver found")
    r = Renderer(c1, width=WIDTH, backend="ggui", capacity=8)
    assert r.backend == "taichi"
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no Vulkan" in err[0] and "raster kernel" in err[0]


def _no_vulkan():
    from taichi_seg.render.ggui import ggui_unavailable_reason

    return ggui_unavailable_reason()


@pytest.mark.skipif(_no_vulkan() is not None, reason=f"GGUI offscreen needs Vulkan: {_no_vulkan()}")
def test_ggui_offscreen_backend_draws_the_spheres(c1, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # GGUI writes imgui.ini into the working directory
    r = Renderer(c1, width=WIDTH, backend="ggui", overlay=False, capacity=8)
    assert r.backend == "ggui"
    img = r.render(_snapshot(POS, SPECIES))
    pal = r.style.palette
    assert img.shape == (r.height, WIDTH, 3)
    for (x, y), s in zip(POS, SPECIES):  # flat discs of the species' colours, x right and y up
        assert np.abs(_rgb(img, r.layout, x, y) - np.multiply(pal.species_colour(s), 255)).max() <= 3
    assert np.abs(_rgb(img, r.layout, 0.14, 0.056) - np.multiply(pal.plate, 255)).max() <= 3


# ---- movies ---------------------------------------------------------------------------------------
def make_run(folder: Path, n_snapshots=6, n_replicas=2, n=20, name="c2") -> Path:
    """A synthetic run folder (manifest.json + snapshots.npz of docs/CONTRACT.md), 0.1 s apart."""
    p = load_params(name)
    folder.mkdir(parents=True, exist_ok=True)
    d = p.spheres.diameter
    base = np.stack(np.meshgrid(np.arange(5) * 1.5 * d + d, np.arange(4) * 1.5 * d + d), -1).reshape(-1, 2)[:n]
    t = np.arange(n_snapshots) * 0.1
    pos = np.broadcast_to(base, (n_snapshots, n_replicas, n, 2)).copy()
    pos[..., 0] += t[:, None, None] * 0.05
    shape = (n_snapshots, n_replicas, n)
    np.savez(folder / "snapshots.npz", time=t, position=pos, velocity=np.zeros_like(pos),
             angular_velocity=np.zeros(shape + (3,)), species=np.broadcast_to(np.arange(n) % 2, shape).astype(np.int8),
             active=np.ones(shape, bool), rolling=np.ones(shape, bool))
    (folder / "manifest.json").write_text(json.dumps({
        "scenario": name, "params": p.to_dict(), "replicas": n_replicas, "n_slots": n,
        "replica_params": [{}] + [{"drive.amplitude": 0.02}] * (n_replicas - 1)}))
    return folder


def _read_movie(path):
    import imageio.v2 as iio

    with iio.get_reader(path) as reader:
        return [np.asarray(f) for f in reader]


def test_render_run_mp4_has_every_snapshot_at_the_image_size(tmp_path):
    run = make_run(tmp_path / "run")
    out = render_run(run, fmt="mp4", width=WIDTH)
    assert out == run / "movie.mp4"
    frames = _read_movie(out)
    r = Renderer(load_params("c2"), width=WIDTH, backend="numpy")
    assert len(frames) == 6 and frames[0].shape == (r.height, WIDTH, 3)
    assert not list(run.glob(".*partial*"))


def test_render_run_gif_and_frames(tmp_path):
    run = make_run(tmp_path / "run")
    gif = render_run(run, fmt="gif", width=160, replica=1, stride=2, fps=5)
    assert gif.name == "movie-r1.gif"
    frames = _read_movie(gif)
    assert len(frames) == 3 and frames[0].shape[1] == 160
    folder = render_run(run, fmt="frames", width=160, palette="colorblind")
    assert sorted(p.name for p in folder.iterdir()) == [f"{i:06d}.png" for i in range(6)]
    assert real_time_fps(np.arange(6) * 0.1) == pytest.approx(10.0)


def test_sample_movie_fits_its_size_limit(tmp_path):
    run = make_run(tmp_path / "run", n_snapshots=12, n_replicas=1)
    out = sample_movie(run, tmp_path / "samples" / "c2.gif", max_frames=4, width=320, min_width=320,
                       max_bytes=40_000)
    frames = _read_movie(out)
    assert len(frames) <= 4 and out.stat().st_size <= 40_000 and frames[0].shape[1] == 320
    # the default keeps README samples at least 480 px wide: it drops frames, not width
    full = render_run(run, fmt="gif", width=480, out=tmp_path / "full.gif", backend="numpy").stat().st_size
    budget = int(0.75 * full)                       # below what 480 px with every frame takes
    out = sample_movie(run, tmp_path / "samples" / "c2b.gif", max_frames=12, max_bytes=budget)
    frames = _read_movie(out)
    assert frames[0].shape[1] == 480 and out.stat().st_size <= budget and 1 <= len(frames) < 12


def test_render_run_refuses_bad_input(tmp_path):
    with pytest.raises(TaichiSegError, match="not a run folder"):
        render_run(tmp_path / "missing")
    run = make_run(tmp_path / "run")
    with pytest.raises(TaichiSegError, match="replica 5"):
        render_run(run, replica=5, backend="numpy")
    with pytest.raises(TaichiSegError, match="format"):
        render_run(run, fmt="avi")


def test_writer_leaves_no_output_when_it_fails(tmp_path):
    img = np.zeros((32, 48, 3), np.uint8)
    target = tmp_path / "movie.mp4"
    with pytest.raises(RuntimeError):
        with MovieWriter(target, fps=10) as w:
            w.append(img)
            raise RuntimeError("the run crashed")
    assert list(tmp_path.iterdir()) == []
    with MovieWriter(tmp_path / "frames", fmt="frames") as w:
        w.append(img)
        assert not (tmp_path / "frames").exists()  # only under its final name once closed
    assert (tmp_path / "frames" / "000000.png").exists()


def test_observer_films_snapshots_or_a_simulation(tmp_path, c2):
    class FakeSim:
        def snapshot(self):
            return _snapshot(POS, SPECIES, time=0.5)

    obs = MovieObserver(tmp_path, c2, fps=10, fmt="gif", width=160, capacity=8)  # as recording.py calls it
    obs(_snapshot(POS, SPECIES))
    obs(FakeSim())
    assert not (tmp_path / "movie.gif").exists()
    assert obs.close() == tmp_path / "movie.gif"
    assert len(_read_movie(tmp_path / "movie.gif")) == 2


def test_render_command(tmp_path, capsys):
    import argparse

    from taichi_seg.cli import render as commands

    parser = argparse.ArgumentParser()
    commands.add_subcommands(parser.add_subparsers())
    run = make_run(tmp_path / "run")
    args = parser.parse_args(["render", str(run), "--format", "gif", "--width", "160", "--fps", "5"])
    assert args.func(args) == 0
    assert capsys.readouterr().out.strip() == str(run / "movie.gif")
    args = parser.parse_args(["render", str(tmp_path / "nothing")])
    with pytest.raises(TaichiSegError):
        args.func(args)


def test_mp4_quality_trades_size(tmp_path):
    run = make_run(tmp_path / "run", n_snapshots=12, n_replicas=1)
    hi = render_run(run, fmt="mp4", width=WIDTH, out=tmp_path / "hi.mp4", backend="numpy")
    lo = render_run(run, fmt="mp4", width=WIDTH, out=tmp_path / "lo.mp4", backend="numpy", quality=3.0)
    assert lo.stat().st_size < hi.stat().st_size and len(_read_movie(lo)) == 12
    with pytest.raises(TaichiSegError, match="quality"):
        MovieWriter(tmp_path / "x.mp4", quality=0.0)
