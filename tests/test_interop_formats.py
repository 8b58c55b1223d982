"""Interop file formats: LAMMPS dump, extended XYZ and data files round-trip exactly; export command."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from taichi_seg.errors import ConfigError, TaichiSegError
from taichi_seg.cli import interop as commands
from taichi_seg.interop import formats
from taichi_seg.params import load_params

def main(argv):
    """``taichi-seg`` with only the interop subcommands (the suite tests this group, not the whole parser)."""
    import argparse

    parser = argparse.ArgumentParser(prog="taichi-seg")
    commands.add_subcommands(parser.add_subparsers(dest="command"))
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except TaichiSegError as exc:
        print(f"taichi-seg: error: {exc}", file=sys.stderr)
        return 2


REFERENCE = Path(__file__).resolve().parents[2] / "shared" / "reference" / "lammps"
if not REFERENCE.exists():
    REFERENCE = Path("/work/shared/reference/lammps")


def _state(n=7, seed=3):
    rng = np.random.default_rng(seed)
    pos = rng.uniform(0.01, 0.1, size=(n, 2))
    vel = rng.normal(0, 0.05, size=(n, 2))
    omg = rng.normal(0, 20.0, size=(n, 3))
    species = rng.integers(0, 2, size=n).astype(np.int8)
    species[2] = -1  # an empty slot is left out
    return pos, vel, omg, species


def test_lammps_dump_round_trip(tmp_path):
    pos, vel, omg, species = _state()
    path = tmp_path / "a.lammpstrj"
    with open(path, "w") as f:
        formats.write_lammps_dump(f, pos, vel, omg, species, radius=0.002025, box=(0.2873, 0.1123), step=5, time=0.25)
        formats.write_lammps_dump(f, pos[::-1], vel, omg, species, radius=0.002025, box=(0.2873, 0.1123), step=9)
    frames = formats.read_lammps_dump(path)
    assert [fr["step"] for fr in frames] == [5, 9]
    assert frames[0]["time"] == 0.25 and frames[1]["time"] is None
    a = frames[0]["atoms"]
    keep = species >= 0
    assert list(a) == list(formats.DUMP_COLUMNS)
    np.testing.assert_array_equal(a["id"], np.nonzero(keep)[0] + 1)
    np.testing.assert_array_equal(formats.type_to_species(a["type"]), species[keep])
    np.testing.assert_array_equal(np.column_stack([a["x"], a["y"]]), pos[keep])  # exact: 17 digits
    np.testing.assert_array_equal(np.column_stack([a["vx"], a["vy"]]), vel[keep])
    np.testing.assert_array_equal(np.column_stack([a["omegax"], a["omegay"], a["omegaz"]]), omg[keep])
    np.testing.assert_array_equal(a["z"], 0.002025)
    np.testing.assert_allclose(frames[0]["box"], [[0, 0.2873], [0, 0.1123], [0, 0.00405]])


def test_extxyz_round_trip(tmp_path):
    pos, vel, omg, species = _state()
    active = np.ones(len(pos), bool)
    active[4] = False
    path = tmp_path / "a.xyz"
    with open(path, "w") as f:
        formats.write_extxyz(f, pos, vel, omg, species, radius=0.002025, box=(0.2873, 0.1123), step=3, time=1.5,
                             active=active)
    (fr,) = formats.read_extxyz(path)
    keep = (species >= 0) & active
    at = fr["atoms"]
    assert fr["info"]["Time"] == "1.5" and fr["info"]["Step"] == "3"
    np.testing.assert_array_equal(at["species"], species[keep])
    np.testing.assert_array_equal(at["pos"][:, :2], pos[keep])
    np.testing.assert_array_equal(at["velo"][:, :2], vel[keep])
    np.testing.assert_array_equal(at["omega"], omg[keep])
    np.testing.assert_array_equal(at["id"], np.nonzero(keep)[0] + 1)


def test_lammps_data_round_trip(tmp_path):
    pos, vel, omg, species = _state()
    path = tmp_path / "init.data"
    formats.write_lammps_data(path, pos, species, diameter=4.05e-3, density=7850.0,
                              bounds=((0, 0.2873), (0, 0.1123), (0, 0.01)), velocity=vel, angular_velocity=omg)
    data = formats.read_lammps_data(path)
    keep = species >= 0
    np.testing.assert_array_equal(data["position"], pos[keep])
    np.testing.assert_array_equal(data["velocity"], vel[keep])
    np.testing.assert_array_equal(data["angular_velocity"], omg[keep])
    np.testing.assert_array_equal(data["species"], species[keep])
    assert data["has_velocities"] and data["position"].shape == (keep.sum(), 2)
    formats.check_initial_state(data, load_params("c1"))


def test_reads_reference_c1_data(tmp_path):
    """The shared reference generator's 2000-sphere file seeds a C1 run: type 2 rough on the left."""
    script = REFERENCE / "mk_c1_data.py"
    if not script.exists():
        pytest.skip(f"reference deck not found at {REFERENCE}")
    subprocess.run([sys.executable, str(script)], cwd=tmp_path, check=True)
    data = formats.read_lammps_data(tmp_path / "c1.data")
    assert data["position"].shape == (2000, 2) and not data["has_velocities"]
    left = data["position"][:, 0] < 0.2873 / 2
    assert (data["species"][left] == 1).all() and (data["species"][~left] == 0).all()
    np.testing.assert_array_equal(data["velocity"], 0.0)
    formats.check_initial_state(data, load_params("c1"))


def test_data_errors(tmp_path):
    bad = tmp_path / "bad.data"
    bad.write_text("t\n\n1 atoms\n3 atom types\n\nAtoms # sphere\n\n1 3 0.00405 7850 0.1 0.05 0.002\n")
    with pytest.raises(ConfigError, match="type 3"):
        formats.read_lammps_data(bad)
    bad.write_text("t\n\n1 atoms\n\nAtoms # atomic\n\n1 1 0.1 0.05 0.002\n")
    with pytest.raises(ConfigError, match="atom_style sphere"):
        formats.read_lammps_data(bad)
    with pytest.raises(ConfigError, match="cannot read"):
        formats.read_lammps_data(tmp_path / "missing.data")
    good = tmp_path / "g.data"
    formats.write_lammps_data(good, np.array([[0.001, 0.05]]), np.array([0]), diameter=4.05e-3, density=7850.0,
                              bounds=((0, 1), (0, 1), (0, 1)))
    with pytest.raises(ConfigError, match="not inside"):
        formats.check_initial_state(formats.read_lammps_data(good), load_params("c1"))


def _run_folder(tmp_path, s=3, r=2, n=5):
    p = load_params("c1")
    rng = np.random.default_rng(0)
    species = np.tile(np.array([0, 1, 0, -1, 1], np.int8), (s, r, 1))
    arrays = {
        "time": np.arange(s) * 10 * p.dt, "position": rng.uniform(0.01, 0.1, (s, r, n, 2)),
        "velocity": rng.normal(0, 0.1, (s, r, n, 2)), "angular_velocity": rng.normal(0, 10, (s, r, n, 3)),
        "species": species, "active": species >= 0, "rolling": np.zeros((s, r, n), bool),
    }
    run = tmp_path / "run"
    run.mkdir()
    np.savez(run / "snapshots.npz", **arrays)
    (run / "manifest.json").write_text(json.dumps({"scenario": "c1", "status": "completed", "params": p.to_dict()}))
    return run, arrays


@pytest.mark.parametrize("fmt", ["lammps-dump", "xyz"])
def test_export_command(tmp_path, capsys, fmt):
    run, arrays = _run_folder(tmp_path)
    assert main(["export", str(run), "--format", fmt]) == 0
    written = capsys.readouterr().out.split()
    assert len(written) == 2  # one file per replica
    reader = formats.read_lammps_dump if fmt == "lammps-dump" else formats.read_extxyz
    frames = reader(written[1])
    assert len(frames) == 3
    keep = arrays["species"][2, 1] >= 0
    if fmt == "lammps-dump":
        assert [f["step"] for f in frames] == [0, 10, 20]
        got = np.column_stack([frames[2]["atoms"]["x"], frames[2]["atoms"]["y"]])
    else:
        got = frames[2]["atoms"]["pos"][:, :2]
    np.testing.assert_array_equal(got, arrays["position"][2, 1][keep])


def test_export_errors(tmp_path, capsys):
    assert main(["export", str(tmp_path)]) == 2
    assert "no manifest.json" in capsys.readouterr().err
    (tmp_path / "manifest.json").write_text("{}")
    assert main(["export", str(tmp_path)]) == 2
    assert "no snapshots.npz" in capsys.readouterr().err
    assert main(["export", str(tmp_path / "missing")]) == 2
    assert "not a run folder" in capsys.readouterr().err
