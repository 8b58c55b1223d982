"""The walk of one ``--set`` value from ``cmd_run`` to the Simulation: rooms entered, moves between them.

Runs ``taichi-seg run c2 --set drive.amplitude=0.0173`` (issue 24 item 2) under a profiler and
follows the value: a call is on the walk when one of its arguments carries it (the ``--set``
string, the float, a mapping or dataclass holding it, a Params whose drive amplitude it is, or an
object holding one of these). The room of a call is its module; the walk is the sequence of rooms
of the innermost call on it, and a move is each change of that room (a call into another module,
or the return back to it). The walk ends where the driven Simulation is built (its ``__init__``
is replaced by a stop). Property getters (``plan.n_slots``, ``params.dt``) read data and are not
steps. Writing the run's records (``taichi_seg.runfolder`` and any function named ``*manifest*``,
with what they call) is a side branch, not the path to the kernels, and is left out. The equilibration still runs
(its parameters no longer carry the value), so this takes a few seconds.

    python benchmarks/param_walk.py           # the walk, one line per step, then rooms and moves
    python benchmarks/param_walk.py --json    # the same as JSON

Issue 24: 8 rooms, 25 moves before the split of ``scenarios/``; 8 rooms, 21 moves after it (one
call into ``limits`` instead of two; ``plan.params()`` hands back the Params ``resolve`` checked
instead of loading and validating the config a second time).
"""

from __future__ import annotations

import argparse
import dataclasses
import inspect
import json
import sys
import tempfile
from collections.abc import Mapping
from pathlib import Path

VALUE = 0.0173
SET = f"drive.amplitude={VALUE}"
SIDE_BRANCHES = ("taichi_seg.runfolder",)


def _is_side_branch(room: str, function: str) -> bool:
    return room.startswith(SIDE_BRANCHES) or "manifest" in function


def _is_property(frame) -> bool:
    """Whether ``frame`` runs a property getter (``Class.name`` with a property ``name``)."""
    parts = getattr(frame.f_code, "co_qualname", frame.f_code.co_name).split(".")
    if len(parts) != 2:
        return False
    cls = frame.f_globals.get(parts[0])
    return isinstance(cls, type) and isinstance(inspect.getattr_static(cls, parts[1], None), property)


class _Stop(BaseException):
    """Raised where the driven Simulation would be built: the walk's end."""


def carries(obj, depth: int = 0) -> bool:
    """Whether ``obj`` holds the value (see the module docstring); bounded depth, no numpy."""
    if depth > 3:
        return False
    if isinstance(obj, bool):
        return False
    if isinstance(obj, float):
        return obj == VALUE
    if isinstance(obj, str):
        return obj == SET
    if isinstance(obj, Mapping):
        return any(carries(v, depth + 1) for v in list(obj.values())[:200])
    if isinstance(obj, (list, tuple)):
        return any(carries(v, depth + 1) for v in obj[:200])
    if type(obj).__module__.startswith(("numpy", "builtins")):
        return False
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return any(carries(getattr(obj, f.name, None), depth + 1) for f in dataclasses.fields(obj))
    d = getattr(obj, "__dict__", None)
    if isinstance(d, dict) and type(obj).__module__.startswith(("taichi_seg", "argparse")):
        return any(carries(v, depth + 1) for v in d.values())
    return False


def walk() -> list[tuple[str, str, str]]:
    """Run the command; return the walk as (event, room, function) steps, event "call" or "return"."""
    import taichi_seg.simulation as simulation
    from taichi_seg.cli import main

    original = simulation.Simulation.__init__
    steps: list[tuple[str, str, str]] = []
    stack: list[tuple[object, str, str]] = []  # carrying frames: (frame, room, function)
    state = {"on": False, "side": 0}

    def stop_init(self, params, *args, **kwargs):
        if carries(params):
            state["on"] = False
            steps.append(("call", "taichi_seg.simulation", "Simulation.__init__"))
            raise _Stop
        return original(self, params, *args, **kwargs)

    def profile(frame, event, arg):
        if event not in ("call", "return"):
            return
        room = frame.f_globals.get("__name__", "")
        if event == "call" and frame.f_code.co_name == "cmd_run" and room == "taichi_seg.cli.runs":
            state["on"] = True
        if not state["on"] or not room.startswith("taichi_seg"):
            return
        code = frame.f_code
        name = getattr(code, "co_qualname", code.co_name)
        if event == "call":
            if state["side"] or _is_side_branch(room, name) or _is_property(frame):
                state["side"] += 1
                return
            n = code.co_argcount + code.co_kwonlyargcount
            args = [frame.f_locals.get(name) for name in code.co_varnames[:n]]
            if any(carries(a) for a in args):
                stack.append((frame, room, name))
                steps.append(("call", room, name))
        else:
            if state["side"]:
                state["side"] -= 1
                return
            if stack and stack[-1][0] is frame:
                stack.pop()
                if stack:
                    steps.append(("return", stack[-1][1], stack[-1][2]))

    simulation.Simulation.__init__ = stop_init
    with tempfile.TemporaryDirectory() as tmp:
        sys.setprofile(profile)
        try:
            main(["run", "c2", "--set", SET, "--seconds", "0.1", "--replicas", "1", "--threads", "1",
                  "--quiet", "--out", str(Path(tmp) / "run")])
        except _Stop:
            pass
        finally:
            sys.setprofile(None)
            simulation.Simulation.__init__ = original
    return steps


def moves(steps: list[tuple[str, str, str]]) -> list[tuple[str, str, str]]:
    """The steps at which the room changes (the first step included: entering the first room)."""
    out, room = [], None
    for step in steps:
        if step[1] != room:
            out.append(step)
            room = step[1]
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--json", action="store_true", help="print JSON")
    args = parser.parse_args(argv)
    changes = moves(walk())
    rooms = sorted({room for _, room, _ in changes})
    result = {"value": SET, "rooms": len(rooms), "moves": len(changes) - 1, "room_names": rooms,
              "walk": [f"{event} {room}:{name}" for event, room, name in changes]}
    if args.json:
        print(json.dumps(result, indent=1))
        return 0
    for i, line in enumerate(result["walk"]):
        print(f"{i:3d} {line}")
    print(f"{result['rooms']} rooms, {result['moves']} moves: {', '.join(rooms)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
