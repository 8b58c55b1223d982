"""The README's main job, ``taichi-seg demo``, end to end at its --quick size."""

import json
import subprocess
import sys

import imageio.v3 as iio
import pytest


@pytest.mark.slow  # ~50 s: the whole demo (CI runs it in the slow pass)
def test_demo_quick_writes_runs_movies_and_figures(tmp_path):
    out = tmp_path / "demo"
    proc = subprocess.run([sys.executable, "-m", "taichi_seg", "demo", "--quick", "--quiet", "--out", str(out)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == str(out)  # stdout carries only the result
    for name in ("c1", "c2"):
        manifest = json.loads((out / name / "manifest.json").read_text())
        assert manifest["status"] == "completed"
        assert (out / name / "analysis.json").is_file()
        assert list((out / name).glob("fig_*.png"))
        frames = iio.imread(out / f"{name}.mp4", index=None)
        assert frames.shape[0] >= 3 and frames.shape[-1] == 3
