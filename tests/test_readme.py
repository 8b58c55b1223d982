"""README.md's code blocks, as a newcomer copies them (issue 23, case 11).

What runs and what is only checked:

- the Python API example runs as written, in a fresh interpreter (its own Taichi start);
- Quick start block 1 (install, then ``taichi-seg demo``, minutes) is checked with ``bash -n`` and
  its ``taichi-seg`` arguments with the CLI's own parser; ``tests/test_demo.py`` runs the demo;
- Quick start block 2 (README's test command) is checked with ``bash -n`` and must be, character
  for character, the command ``.ci/run`` runs in its clean environment (it would run this file);
- the Command line block: ``taichi-seg list`` runs; every other line (runs of minutes to hours,
  placeholder folders ``recordings/c2-...``) is parsed by the CLI's parser, and its scenario,
  variant and ``--set`` / ``--grid`` values are resolved as a run would before it starts.
"""

from __future__ import annotations

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text(encoding="utf-8")
BLOCKS = re.findall(r"^```(\w+)\n(.*?)^```", README, flags=re.S | re.M)


def _blocks(lang: str) -> list[str]:
    return [body for kind, body in BLOCKS if kind == lang]


def _commands(block: str) -> list[list[str]]:
    """The ``taichi-seg`` command lines of a shell block, as argv lists (comments dropped)."""
    out = []
    for line in block.splitlines():
        argv = shlex.split(line, comments=True)
        if argv:
            out.append(argv)
    return out


def test_readme_has_the_blocks_this_file_checks():
    assert len(_blocks("python")) == 1 and len(_blocks("bash")) == 3


def test_python_example_runs_as_written(tmp_path):
    (code,) = _blocks("python")
    out = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stderr[-2000:]


def test_quick_start_blocks_parse_and_match_ci():
    install_demo, tests = _blocks("bash")[:2]
    for block in (install_demo, tests):
        assert subprocess.run(["bash", "-n", "-c", block]).returncode == 0
    from taichi_seg.cli import build_parser

    demo = install_demo.strip().splitlines()[-1].split("&&")[-1].split()
    assert demo[0] == ".venv/bin/taichi-seg"
    build_parser().parse_args(demo[1:])
    command = tests.strip().splitlines()[-1]
    ci = (ROOT / ".ci" / "run").read_text()
    assert f"bash -c '{command}'" in ci, "README's test command and .ci/run's differ"
    assert 'env -i PATH="$PATH" HOME=' in ci  # run in a clean environment, as a user's shell is


def _check_arguments(args) -> None:
    """What the command checks before it starts, without running it (no Taichi)."""
    from taichi_seg.params import parse_overrides
    from taichi_seg.scenarios import resolve
    from taichi_seg.sweep.grid import parse_axis

    if args.command == "run":
        resolve(args.scenario, variant=args.variant, seconds=args.seconds, replicas=args.replicas,
                overrides=parse_overrides(args.set))
    elif args.command == "sweep":
        for g in args.grid:
            parse_axis(g)


@pytest.mark.parametrize("argv", _commands(_blocks("bash")[2]), ids=lambda a: " ".join(a[1:4]))
def test_command_line_block(argv, capsys):
    from taichi_seg import cli

    assert argv[0] == "taichi-seg"
    if argv[1:] == ["list"]:
        assert cli.main(argv[1:]) == 0 and "c2-dilute" in capsys.readouterr().out
        return
    args = cli.build_parser().parse_args(argv[1:])  # SystemExit (a failure here) on a bad argument
    _check_arguments(args)
