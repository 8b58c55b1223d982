"""Faults in parameter files and run inputs (issue 11 items 8-10, issue 23 cases 8-9): each is one
line naming the file or the option, before any run folder exists."""


import pytest

from taichi_seg import cli
from taichi_seg.errors import ConfigError
from taichi_seg.params import load_params
from cli_helpers import one_line as _one_line
from fault_helpers import SHORT, c2_text as _c2_text, fake_run as _fake_run
from fault_helpers import scenario_with_config as _scenario_with_config


@pytest.fixture
def main():
    return cli.main


# ---- item 9: bad files are one line naming the file -----------------------------------------------
@pytest.mark.parametrize("text, needle", [
    (b"[drive]\namplitude = 0.018\x00\xff\xfe\n", "not UTF-8"),
    (None, "digits"),  # a 400-digit integer
    ("[species]\nsmooth = 5\n", "species.smooth must be a table"),
])
def test_bad_parameter_files_are_one_line(main, capsys, tmp_path, text, needle):
    if text is None:
        text = _c2_text().replace("cell_capacity = 8", "cell_capacity = " + "9" * 400)
    cfg, scen = _scenario_with_config(tmp_path, text)
    _one_line(main, ["run", str(scen), "--out", str(tmp_path / "run"), *SHORT], capsys, str(cfg), needle)
    assert not (tmp_path / "run").exists()


def test_huge_integer_in_an_override_is_one_line(main, capsys, tmp_path):
    _one_line(main, ["run", "c2", "--set", "numerics.cell_capacity=" + "7" * 400, "--out", str(tmp_path / "r"),
                     *SHORT], capsys, "numerics.cell_capacity", "64-bit")


# ---- item 10: no silent defaults; mu_s >= mu_k -------------------------------------------------------
def test_empty_or_partial_parameter_file_is_an_error(main, capsys, tmp_path):
    cfg, scen = _scenario_with_config(tmp_path, "")
    _one_line(main, ["run", str(scen), "--out", str(tmp_path / "run"), *SHORT], capsys, str(cfg), "sets no parameters")
    partial = _c2_text().split("[hill]")[0]  # everything up to the hill: the plate would be flat
    cfg.write_text(partial)
    with pytest.raises(ConfigError, match=r"does not set hill\.height"):
        load_params(cfg)
    cfg.write_text(_c2_text())
    assert load_params(cfg).hill.height == 0.0022  # the complete file loads
    assert not (tmp_path / "run").exists()


def test_static_friction_below_kinetic_is_rejected():
    with pytest.raises(ConfigError, match=r"species\.rough\.mu_s.*species\.rough\.mu_k"):
        load_params("c2", {"species.rough.mu_s": 0.05})


@pytest.mark.parametrize("amplitude", ["1e308", "1e10"])
def test_a_drive_that_overflows_is_refused_before_any_folder(main, capsys, tmp_path, amplitude):
    """Case 8: Gamma = inf (1e308 m), or a drive that moves a resting sphere through the overlap
    guard in one step (1e10 m): the run would fail at step 1; refused like other unphysical values."""
    _one_line(main, ["run", "c2", "--set", f"drive.amplitude={amplitude}", "--out", str(tmp_path / "run"), *SHORT],
              capsys, "--set: drive.amplitude", "in one step", "numerics.max_overlap")
    assert list(tmp_path.iterdir()) == []


def test_smaller_inputs_of_case_9(main, capsys, tmp_path):
    never = str(tmp_path / "never")
    # snapshot times outside the run are an error, not dropped without a word
    _one_line(main, ["run", "c2", "--snapshot-times", "0.05,5", "--out", never, *SHORT], capsys,
              "--snapshot-times: 5 s is outside the run (0 to 0.1 s driven)")
    _one_line(main, ["run", "c2", "--snapshot-times", "-1", "--out", never, *SHORT], capsys, "-1 s is outside")
    # an --out that is a file, or a symlink loop
    (tmp_path / "file").write_text("")
    _one_line(main, ["run", "c2", "--out", str(tmp_path / "file"), *SHORT], capsys, "is a file, not a folder")
    (tmp_path / "loop").symlink_to(tmp_path / "loop")
    _one_line(main, ["run", "c2", "--out", str(tmp_path / "loop"), *SHORT], capsys, "symlink that leads nowhere")
    _one_line(main, ["run", "c2", "--out", str(tmp_path / "loop" / "sub"), *SHORT], capsys, "leads nowhere")
    # --set errors name --set, not the config file they are applied to
    err = _one_line(main, ["run", "c2", "--set", "drive.amplitude=a", "--out", never, *SHORT], capsys,
                    "--set: drive.amplitude must be a number (got 'a')")
    assert "c2.toml" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["file", "loop"]
    # render --fps 0 (it was taken as "real time")
    run = _fake_run(tmp_path / "r", status="completed")
    _one_line(main, ["render", str(run), "--fps", "0", "--format", "gif"], capsys, "--fps must be a positive")
    assert not list(run.glob("movie*"))
