"""The run-folder format (taichi_seg/runfolder.py, docs/CONTRACT.md "Run folders"): atomic writes,
strict JSON, the run's identity, and records that round-trip and refuse another run's parts.

numpy and the standard library only (no Taichi): the folders are written by the module itself.
"""

import errno
import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

import taichi_seg.runfolder as rf
from taichi_seg.errors import TaichiSegError
from taichi_seg.runfolder import (IDENTITY, MANIFEST, TIMESERIES, TIMESERIES_COLUMNS, RunFolder, atomic_write_text,
                                  identity_token, jsonable, new_identity, write_json)


def _strict(text: str):
    def refuse(name):
        raise ValueError(f"not strict JSON: {name}")

    return json.loads(text, parse_constant=refuse)


def test_jsonable_gives_plain_python_and_no_nan():
    data = {1: (np.float32(0.5), np.int64(3), np.bool_(True)), "a": np.arange(3), "nan": math.nan,
            "inf": [np.float64(np.inf)], "path": Path("x/y")}
    assert jsonable(data) == {"1": [0.5, 3, True], "a": [0, 1, 2], "nan": None, "inf": [None], "path": "x/y"}
    assert type(jsonable(np.int64(3))) is int and type(jsonable(np.bool_(False))) is bool


def test_write_json_is_strict_and_atomic(tmp_path):
    path = tmp_path / "sweep.json"
    write_json(path, {"S": np.float64("nan"), "n": np.int32(4), "xs": np.array([1.5, np.inf])})
    text = path.read_text()
    assert _strict(text) == {"S": None, "n": 4, "xs": [1.5, None]} and text.endswith("\n")
    assert [p.name for p in tmp_path.iterdir()] == ["sweep.json"]  # no temporary left


def test_atomic_write_and_open(tmp_path):
    atomic_write_text(tmp_path / "a.txt", "one")
    atomic_write_text(tmp_path / "a.txt", "two")
    assert (tmp_path / "a.txt").read_text() == "two" and [p.name for p in tmp_path.iterdir()] == ["a.txt"]
    with pytest.raises(TaichiSegError, match="not a run folder"):
        RunFolder.open(tmp_path)
    (tmp_path / MANIFEST).write_text("{")
    with pytest.raises(TaichiSegError, match="unreadable manifest"):
        RunFolder.open(tmp_path)


@pytest.mark.parametrize("code, where", [(errno.ENOSPC, "write"), (errno.EIO, "fsync")])
def test_write_errors_name_the_file(tmp_path, monkeypatch, code, where):
    target = tmp_path / "manifest.json"
    atomic_write_text(target, "old")

    def fail(*args, **kwargs):
        raise OSError(code, os.strerror(code))

    if where == "fsync":
        monkeypatch.setattr(os, "fsync", fail)
        with pytest.raises(TaichiSegError) as info:
            atomic_write_text(target, "new")
    else:
        with pytest.raises(TaichiSegError) as info:
            rf._atomic_write(target, fail)  # the disk fills while the file is written
    assert str(target) in str(info.value) and errno.errorcode[code] in str(info.value)
    assert target.read_text() == "old" and [p.name for p in tmp_path.iterdir()] == ["manifest.json"]


MANIFEST_KEYS = {"scenario": "c2", "variant": None, "params": {"drive": {"amplitude": 0.02}}, "seeds": [0, 1],
                 "replicas": 2, "n_slots": 10, "seconds": 5.0, "dt": 1e-5, "status": "running"}


def test_identity_digest_covers_the_physics_and_names_the_changed_key():
    a, b = new_identity(MANIFEST_KEYS), new_identity(MANIFEST_KEYS)
    assert a["run"] != b["run"] and a["digest"] == b["digest"]  # a new run id, the same physics
    assert identity_token(a) == f"{a['run']}:{a['digest']}"
    other = new_identity({**MANIFEST_KEYS, "params": {"drive": {"amplitude": 0.03}}})
    assert other["digest"] != a["digest"]
    assert [k for k in a["keys"] if a["keys"][k] != other["keys"][k]] == ["params"]
    assert new_identity({**MANIFEST_KEYS, "status": "failed"})["digest"] == a["digest"]  # not physics


def _folder(path) -> RunFolder:
    manifest = dict(MANIFEST_KEYS)
    manifest[IDENTITY] = new_identity(manifest)
    return RunFolder.create(path, manifest)


def _rows(n=3):
    extra = len(TIMESERIES_COLUMNS) - 4
    return [[0.5 * k, r, 5 - k, 5, *([0.25] * extra)] for k in range(n) for r in range(2)]


def test_timeseries_round_trip_and_another_runs_rows_are_refused(tmp_path):
    folder = _folder(tmp_path / "run")
    assert RunFolder.open(folder.path).manifest[IDENTITY] == folder.manifest[IDENTITY]
    folder.write_timeseries(_rows())
    assert RunFolder.open(folder.path).read_timeseries() == _rows()
    # a row of another run, pasted in: refused, naming the file and the line
    other = _folder(tmp_path / "other")
    other.write_timeseries(_rows(1))
    lines = (folder.path / TIMESERIES).read_text().splitlines()
    lines[3] = (other.path / TIMESERIES).read_text().splitlines()[1]
    (folder.path / TIMESERIES).write_text("\n".join(lines) + "\n")
    with pytest.raises(TaichiSegError, match=rf"{TIMESERIES}: line 4: a row that"):
        RunFolder.open(folder.path).read_timeseries()


def test_a_folder_that_exists_and_is_not_empty_is_refused(tmp_path):
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "x").write_text("")
    with pytest.raises(TaichiSegError, match="already exists and is not empty"):
        _folder(tmp_path / "run")
    (tmp_path / "file").write_text("")
    with pytest.raises(TaichiSegError, match="it is a file"):
        _folder(tmp_path / "file")
