#!/usr/bin/env python3
"""Try many kinds of bad input and print the one-line error each gives.

Usage: python tests/bad_inputs.py

Each case is a variant of ``tests/data/short.toml`` (or raw text), or a
command line (:class:`Cli`: bad arguments, a bad ``--out``, a bad sweep file,
a broken run folder for ``validate``, a locked folder); the tool runs the
command in-process and prints the exit status and the error lines.
``tests/test_cli_errors.py`` runs the same cases and asserts exit status 2,
only ``error:`` lines, one naming the file (or folder) and the expected words,
and that no run folder was left where none was before.
"""
from __future__ import annotations

import contextlib
import io
import os
import sys
import tempfile
from pathlib import Path
from typing import Callable

from conftest import SHORT, apply_changes, dump_toml, scenario_dict

GARBAGE_NET = "<net><edge id='a'"

#: (kind of mistake, change to the short scenario or raw TOML text, words the error must contain)
CASES = [
    ("required key missing", {"platoon": {"time_headway": None}}, "[platoon].time_headway: missing"),
    ("wrong type: text for an integer", {"platoon": {"vehicles": "ten"}},
     "[platoon].vehicles: must be an integer, got 'ten'"),
    ("wrong type: boolean for a number", {"platoon": {"time_headway": True}}, "[platoon].time_headway: must be a number"),
    ("negative time headway", {"platoon": {"time_headway": -1.0}},
     "[platoon].time_headway: must be a number >= 0.01 and <= 100 [s], got -1.0"),
    ("RSS braking of zero", {"safety": {"brake_min": 0.0}},
     "[safety].brake_min: must be a number > 0 and <= 1000 [m/s^2], got 0.0"),
    ("RSS response time out of range", {"safety": {"response_time": -0.5}},
     "[safety].response_time: must be a number >= 0 and <= 10 [s], got -0.5"),
    ("zero step length", {"simulation": {"step_length": 0}},
     "[simulation].step_length: must be a number > 0 and <= 60 [s], got 0.0"),
    ("step length finer than SUMO's millisecond", {"simulation": {"step_length": 0.0005}},
     "whole number of milliseconds"),
    ("end not a whole number of steps", {"simulation": {"end": 10.05}}, "[simulation].end: must be a whole number of steps"),
    ("end beyond 1e7 s", {"simulation": {"end": 1e12}}, "[simulation].end: must be between"),
    ("unknown integrator", {"simulation": {"integrator": "rk4"}},
     '[simulation].integrator: must be one of "euler", "ballistic"'),
    ("unknown on_collision", {"simulation": {"on_collision": "ignore"}}, "[simulation].on_collision: must be one of"),
    ("misspelt key", {"platoon": {"time_headwy": 1.0}}, "[platoon].time_headwy: unknown key (did you mean 'time_headway'?)"),
    ("misspelt table", {"simulaton": {"end": 10.0}}, "[simulaton]: unknown table (did you mean [simulation]?)"),
    ("a table that is not a table", lambda t: "controller = 5\n" + t.replace("[controller]", "[controller_x]"),
     "[controller] must be a table"),
    ("unknown edge", {"route": {"edges": ["up", "zoen"]}}, "edge 'zoen' is not in the network"),
    ("route not connected", {"route": {"edges": ["up", "down"]}}, "route is not connected"),
    ("empty route", {"route": {"edges": []}}, "[route].edges: must list at least one edge id"),
    ("lane missing on the route", {"platoon": {"lane": 1}}, "lane 1 does not exist"),
    ("platoon longer than the road behind the leader", {"platoon": {"vehicles": 60}},
     "[platoon]: the last vehicle's rear is"),
    ("leader beyond the route's end", {"platoon": {"leader_position": 99999.0}}, "beyond the route's end"),
    ("leader position not a number (nan)", lambda t: t.replace("leader_position = 700.0", "leader_position = nan"),
     "[platoon].leader_position: must be a finite number"),
    ("too many vehicles", {"platoon": {"vehicles": 10**6}}, "[platoon].vehicles: must be between 1 and 100000"),
    ("no vehicles", {"platoon": {"vehicles": 0}}, "[platoon].vehicles: must be between 1 and 100000"),
    ("platoon id SUMO cannot use", {"platoon": {"id": "my platoon"}}, "[platoon].id: must be a non-empty ASCII name"),
    ("ramp too steep for the theorem (M >= 1/T)", {"profile": {"ramp_length": 5.0}},
     "[profile].ramp_length: speed profile slope M = 2 1/s is not below 1/T"),
    ("speed drop without a ramp", {"profile": {"ramp_length": 0.0}}, "ramp_length must be > 0 m"),
    ("perturbation of a vehicle that does not exist", {"platoon": {"perturbations": [{"vehicle": 11, "dx": 1.0}]}},
     "perturbations[0].vehicle: must name a vehicle 1..10"),
    ("perturbation that reorders the platoon", {"platoon": {"perturbations": [{"vehicle": 2, "dx": 30.0}]}},
     "perturbations reorder the platoon"),
    ("perturbation that makes a speed negative", {"platoon": {"perturbations": [{"vehicle": 2, "dv": -30.0}]}},
     "initial speeds must be >= 0"),
    ("perturbation with an unknown key", {"platoon": {"perturbations": [{"vehicle": 2, "dz": 1.0}]}},
     "perturbations[0].dz: unknown key (allowed: vehicle, dx, dv)"),
    ("network file missing", {"network": {"nodes": "missing.nod.xml"}}, "[network].nodes: file not found"),
    ("network given twice", {"network": {"net": str(SHORT)}}, "give 'net' or 'nodes' + 'edges', not both"),
    ("no network", {"network": {"nodes": None, "edges": None}}, "give either 'net'"),
    ("network file that is not a SUMO network", "garbage-net", "not a readable SUMO network"),
    ("per-vehicle override of a vehicle that does not exist",
     {"controller": {"overrides": [{"vehicle": 11, "speed_gain": 2.0}]}},
     "[controller].overrides[0].vehicle: must name a vehicle 1..10"),
    ("unknown decay law", {"controller": {"speed_law": "cubic"}}, "[controller].speed_law: must be one of"),
    ("unknown controller model", {"controller": {"model": "pid"}}, "[controller].model: must be one of"),
    ("detector beyond the route's end", {"detectors": {"list": [{"position": 99999.0, "kind": "E1"}]}},
     "beyond"),
    ("delay compensation with the radar leader",
     {"sensor": {"compensation": "predictor", "delay": 0.2}, "platoon": {"leader": "radar"}},
     '[sensor].compensation: "predictor" needs [platoon] leader = "platoon"'),
    ("V2V without the predictor", {"v2v": {"enabled": True}}, "[v2v].enabled: the received commands feed the predictor"),
    ("V2V loss too high for its bursts", {"v2v": {"loss_rate": 0.9, "burst_length": 2.0}},
     "[v2v].loss_rate: 0.9 with bursts of 2.0 messages"),
    ("SUMO configuration missing", {"network": {"sumocfg": "missing.sumocfg"}},
     "SUMO configuration file not found"),
    ("SUMO option the run sets itself", {"sumo": {"options": ["--end", "5"]}},
     "[sumo].options: --end is set by the run (use [simulation] end)"),
    ("SUMO option that copies the platoon", {"sumo": {"options": ["--scale", "2"]}},
     "[sumo].options: --scale is set by the run"),
    ("end before begin", {"simulation": {"begin": 100.0}}, "[simulation].end: must be at least one step_length"),
    ("own law that cannot be imported", {"controller": {"law": "no_such_module:law"}},
     "[controller].law: cannot import 'no_such_module:law'"),
    ("own law not named as module:function", {"controller": {"law": "linear_acc"}},
     '[controller].law: must name a function as "package.module:function"'),
    ("own law with the paper's settings", {"controller": {"law": "sumo_platoon.control.laws:linear_acc",
                                                          "spacing_policy": "standstill"}},
     "[controller].spacing_policy: is a setting of the paper's law"),
    ("unknown fcd output", {"output": {"fcd": "some"}}, '[output].fcd: must be one of "none", "platoon", "all"'),
    ("not TOML at all", lambda t: t.replace("[platoon]", "[platoon"), "not valid TOML"),
    ("scenario file missing", None, "scenario file not found"),
]


class Cli:
    """A bad command line: ``args`` with ``{scenario}``, ``{out}`` and ``{dir}`` filled in.

    ``scenario`` changes the short scenario as the cases above do; ``setup(folder)``
    writes what the command is to find and may return a function that undoes
    it; ``names`` is what the error line must name (default: the scenario file).
    """

    def __init__(self, args: list[str], scenario=None, setup: Callable | None = None, names: str = ".toml"):
        self.args, self.scenario, self.setup, self.names = args, scenario or {}, setup, names

    def __repr__(self) -> str:
        return " ".join(self.args)


def _file(name: str, text: str | bytes):
    """A setup writing one file into the case's folder."""
    def setup(folder: Path):
        path = folder / name
        path.parent.mkdir(parents=True, exist_ok=True)
        (path.write_bytes if isinstance(text, bytes) else path.write_text)(text)
    return setup


def _run_folder(broken: str | None = None, text: str = "{ not json"):
    """A setup making ``{dir}/old`` look like a finished run folder of the short scenario (no SUMO needed:
    what the commands read first), with ``broken`` overwritten by ``text``."""
    def setup(folder: Path):
        from sumo_platoon.io.files import write_json
        from sumo_platoon.scenario import load_scenario

        old = folder / "old"
        old.mkdir()
        write_json(old / "scenario.json", load_scenario(folder / "scenario.toml").to_dict())
        write_json(old / "summary.json", {"status": "completed", "cause": "", "steps": 49, "time_end": 4.9})
        write_json(old / "detectors.json", {"detectors": [], "platoon_ids": [], "platoon_x0": [], "platoons": []})
        (old / "profile.csv").write_text("x,v_desired\n0.0,20.0\n")
        if broken:
            (old / broken).write_text(text)
    return setup


def _locked(folder: Path):
    """A setup holding the lock of ``{out}`` as a run writing it would."""
    from sumo_platoon.io.transaction import FolderLock

    lock = FolderLock(folder / "out")
    lock.acquire()
    return lock.release


def _no_display(folder: Path):
    saved = {k: os.environ.pop(k) for k in ("DISPLAY", "WAYLAND_DISPLAY") if k in os.environ}
    return lambda: os.environ.update(saved)


def _sweep(text: str) -> Callable:
    return _file("sweep.toml", f'scenario = "scenario.toml"\n{text}\n')


NO_LANE_NET = "no-lane-net"
EDGES_NEGATIVE = ('<edges>\n  <edge id="up" from="a" to="b" numLanes="1" speed="20"/>\n'
                  '  <edge id="zone" from="b" to="c" numLanes="1" speed="-10"/>\n'
                  '  <edge id="down" from="c" to="d" numLanes="1" speed="20"/>\n</edges>\n')
NODES_NO_POSITION = '<nodes>\n  <node id="a" y="0"/>\n  <node id="b" x="1500" y="0"/>\n' \
                    '  <node id="c" x="3000" y="0"/>\n  <node id="d" x="3500" y="0"/>\n</nodes>\n'
SIGN_TO_ZERO = '<additional>\n  <variableSpeedSign id="to_zero" lanes="up_0">\n' \
               '    <step time="5" speed="0"/>\n  </variableSpeedSign>\n</additional>\n'
SIGN_STEEP = '<additional>\n  <variableSpeedSign id="steep" lanes="up_0">\n' \
             '    <step time="5" speed="100"/>\n  </variableSpeedSign>\n</additional>\n'
RUN = ["run", "{scenario}", "--out", "{out}", "--no-progress"]

#: Bad inputs beyond scenario keys (issue 12): arguments, folders, sweep files, run folders, SUMO's limits.
CASES += [
    ("sensor seed below 0", {"sensor": {"seed": -1}}, "[sensor].seed: must be >= 0, got -1"),
    ("sensor delay of 1e300 s", {"sensor": {"delay": 1e300}}, "[sensor].delay: must be a number >= 0 and <= 60"),
    ("gains of 1e308", {"controller": {"speed_gain": 1e308}}, "[controller].speed_gain: must be a number > 0 and <= 1000"),
    ("SUMO seed beyond its C int", {"simulation": {"seed": 3_000_000_000}},
     "[simulation].seed: must be between -2147483648 and 2147483647"),
    ("detector period of 1e-9 s", {"detectors": {"list": [{"position": 800.0, "period": 1e-9}]}},
     "[detectors].list[0].period: must be a number >= 0.001"),
    ("detector id SUMO writes unescaped", {"detectors": {"list": [{"position": 800.0, "id": "a&b"}]}},
     "[detectors].list[0].id: must be a non-empty ASCII name"),
    ("initial speed beyond any road vehicle", {"platoon": {"speed": 250.0}},
     "[platoon].speed: must be a number >= 0 and <= 200"),
    ("perturbation to a speed beyond any road vehicle", {"platoon": {"perturbations": [{"vehicle": 2, "dv": 1e308}]}},
     "[platoon].perturbations: vehicle 2 starts at 1e+308 m/s: an initial speed must be <= 200 m/s"),
    ("collision-avoidance braking of 1e308 (an overflow in the cap)", {"platoon": {"safety_decel": 1e308}},
     "[platoon].safety_decel: must be a number >= 0 and <= 1000"),
    ("a reaction time of 1.8e308 s (an overflow counting its steps)",
     {"controller": {"model": "krauss", "action_step_length": 1.7976931348623157e308}},
     "[controller].action_step_length: must be a number > 0 and <= 60"),
    ("time headway too small for SUMO's millisecond steps", {"platoon": {"time_headway": 1e-300}},
     "[platoon].time_headway: must be a number >= 0.01 and <= 100"),
    ("speed sign stepping a route lane to 0", ("file", "signs.add.xml", SIGN_TO_ZERO),
     "variableSpeedSign 'to_zero' steps lane 'up_0' of the platoon's route to speed 0"),
    ("speed sign step too steep for the theorem", ("file", "signs.add.xml", SIGN_STEEP, {"profile": {"ramp_length": 50.0}}),
     "variableSpeedSign 'steep' at t = 5 s (lane 'up_0' to 100 m/s): speed profile slope M = 1.8"),
    ("edge with a negative speed (netconvert drops it silently)", ("edges", EDGES_NEGATIVE),
     "edge 'zone': speed must be a number > 0 [m/s], got '-10'"),
    ("netconvert's own reason (a node without a position)", ("nodes", NODES_NO_POSITION),
     "netconvert failed on"),
    (".net.xml whose route edge has no lane", NO_LANE_NET, "edge 'zone' has 0 lane(s)"),
    ("--set through a number (simulation.end.x)", Cli(RUN + ["--set", "simulation.end.x=1"]),
     "'simulation.end' is 90.0, not a table"),
    ("--set a table to a number, then a key in it", Cli(RUN + ["--set", "platoon=5", "--set", "platoon.vehicles=3"]),
     "'platoon' is 5, not a table"),
    ("--out naming an existing file", Cli(RUN, setup=_file("out", "x"), names="out"),
     "exists and is a file, not a folder"),
    ("--out inside a file (cannot be created)", Cli(["run", "{scenario}", "--out", "{dir}/afile/out"],
                                                    setup=_file("afile", "x"), names="afile"),
     "cannot create the folder it goes in"),
    ("--out empty", Cli(["run", "{scenario}", "--out", ""], names="--out"), "--out '': must name a folder"),
    ("--out with a comma (SUMO splits file lists there)", Cli(["run", "{scenario}", "--out", "{dir}/a,b"],
                                                              names="a,b"), "must not contain ','"),
    ("--out an existing run folder, without --force", Cli(["run", "{scenario}", "--out", "{dir}/old"],
                                                          setup=_run_folder(), names="old"),
     "holds a run folder already; --force replaces it whole"),
    ("--out a folder that is not a run folder, even with --force",
     Cli(["run", "{scenario}", "--out", "{dir}/mine", "--force"], setup=_file("mine/notes.txt", "keep"),
         names="mine"), "exists and is not a run folder (no summary.json)"),
    ("--out a folder another run is writing (locked)", Cli(RUN, setup=_locked, names="out"),
     "another run (pid"),
    ("--gui without a display", Cli(RUN + ["--gui"], setup=_no_display, names="DISPLAY"),
     "sumo-gui needs an X display and DISPLAY is not set"),
    ("compare --out naming an existing file", Cli(["compare", "{scenario}", "--out", "{out}", "--no-progress"],
                                                  setup=_file("out", "x"), names="out"),
     "exists and is a file, not a folder"),
    ("sweep --out naming an existing file", Cli(["sweep", "{dir}/sweep.toml", "--out", "{out}", "--no-progress"],
                                                setup=lambda f: (_sweep("")(f), _file("out", "x")(f))[0],
                                                names="out"), "exists and is a file, not a folder"),
    ("sweep file that is a folder", Cli(["sweep", "{dir}/sweepdir", "--out", "{out}"],
                                        setup=_file("sweepdir/x", ""), names="sweepdir"), "is a folder, not a sweep file"),
    ("sweep file that is binary", Cli(["sweep", "{dir}/sweep.bin", "--out", "{out}"],
                                      setup=_file("sweep.bin", bytes(range(256))), names="sweep.bin"),
     "cannot read sweep file"),
    ("sweep: misspelt [grid] key", Cli(["sweep", "{dir}/sweep.toml", "--out", "{out}"],
                                       setup=_sweep("[grid]\nplatoon.time_headwy = [1.0, 1.2]"), names="sweep.toml"),
     "[grid].platoon.time_headwy: unknown key (did you mean 'time_headway'?)"),
    ("sweep: misspelt [[cases]] key", Cli(["sweep", "{dir}/sweep.toml", "--out", "{out}"],
                                          setup=_sweep("[[cases]]\nprofile.ramp_lenght = 300.0"), names="sweep.toml"),
     "[[cases]][0].profile.ramp_lenght: unknown key (did you mean 'ramp_length'?)"),
    ("sweep: [grid] value of the wrong type", Cli(["sweep", "{dir}/sweep.toml", "--out", "{out}"],
                                                  setup=_sweep('[grid]\nplatoon.time_headway = [1.0, "fast"]'),
                                                  names="sweep.toml"),
     "[grid].platoon.time_headway: must be a number, got 'fast'"),
    ("validate: summary.json that is not JSON", Cli(["validate", "{dir}/old"], setup=_run_folder("summary.json"),
                                                    names="summary.json"), "not readable as JSON"),
    ("validate: scenario.json that is not JSON", Cli(["validate", "{dir}/old"], setup=_run_folder("scenario.json"),
                                                     names="scenario.json"), "not readable as JSON"),
    ("validate: detectors.json that is not JSON", Cli(["validate", "{dir}/old"],
                                                      setup=_run_folder("detectors.json"), names="detectors.json"),
     "not readable as JSON"),
    ("validate: detectors.json of another layout", Cli(["validate", "{dir}/old"],
                                                       setup=_run_folder("detectors.json", '{"detectors": 5}'),
                                                       names="old"), "does not have this version's layout"),
    ("scenario file named with a comma", Cli(["run", "{dir}/a,b.toml", "--out", "{out}"],
                                             setup=lambda f: _copy_net(f, "a,b"), names="a,b"),
     "a path with ',' cannot be given to SUMO"),
]


def _copy_net(folder: Path, name: str) -> None:
    """Network files named with a comma next to a scenario naming them."""
    import shutil

    data = scenario_dict()
    for key in ("nodes", "edges"):
        src = Path(data["network"][key])
        dst = folder / f"{name}{src.suffixes[0]}{src.suffixes[-1]}"
        shutil.copy(src, dst)
        data["network"][key] = str(dst)
    (folder / f"{name}.toml").write_text(dump_toml(data), encoding="utf-8")


def write_case(change, folder: Path) -> Path:
    """Write one case's scenario file into ``folder``."""
    path = folder / "scenario.toml"
    data = scenario_dict()
    if change is None:
        return folder / "missing.toml"
    if change == "garbage-net":
        bad = folder / "bad.net.xml"
        bad.write_text(GARBAGE_NET)
        data["network"] = {"net": str(bad)}
    elif change == NO_LANE_NET:
        data["network"] = {"net": str(_no_lane_network(folder))}
    elif isinstance(change, tuple) and change[0] in ("nodes", "edges"):
        (folder / f"bad.{change[0]}.xml").write_text(change[1])
        data["network"][change[0]] = str(folder / f"bad.{change[0]}.xml")
    elif isinstance(change, tuple) and change[0] == "file":
        (folder / change[1]).write_text(change[2])
        data["traffic"] = {"additional": [str(folder / change[1])]}
        apply_changes(data, change[3] if len(change) > 3 else {})
    elif callable(change):
        # a change of the text itself, for what a dict cannot say
        path.write_text(change(dump_toml(data)), encoding="utf-8")
        return path
    else:
        apply_changes(data, change)
    path.write_text(dump_toml(data), encoding="utf-8")
    return path


def _no_lane_network(folder: Path) -> Path:
    """The short road's network with the lanes of edge 'zone' taken out."""
    import re

    from sumo_platoon.sumo.prepare.network import build_network

    data = scenario_dict()
    net = build_network(Path(data["network"]["nodes"]), Path(data["network"]["edges"]), folder / "built.net.xml")
    text = re.sub(r'(<edge id="zone"[^>]*>)\s*<lane [^>]*/>', r"\1", net.read_text())
    path = folder / "nolane.net.xml"
    path.write_text(text)
    return path


def command_of(change, folder: Path) -> tuple[list[str], Callable | None]:
    """The command line of one case, with its files written; and what undoes its setup."""
    if not isinstance(change, Cli):
        return ["run", str(write_case(change, folder)), "--out", str(folder / "out"), "--no-progress"], None
    scenario = write_case(change.scenario, folder)
    undo = change.setup(folder) if change.setup else None
    fill = {"scenario": str(scenario), "out": str(folder / "out"), "dir": str(folder)}
    return [a.format(**fill) for a in change.args], undo


def run_case(change, folder: Path) -> tuple[int, list[str]]:
    """Exit status and stderr lines of the command of one case."""
    from sumo_platoon.cli import main

    args, undo = command_of(change, folder)
    err = io.StringIO()
    try:
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            code = main(args)
    finally:
        if callable(undo):
            undo()
    return code, [ln for ln in err.getvalue().splitlines() if ln.strip()]


def names_of(change) -> str:
    """What the error line of a case must name."""
    return change.names if isinstance(change, Cli) else ".toml"


def main(argv=None) -> int:
    print("| # | kind of bad input | exit | error (file path shortened) |")
    print("|---|---|---|---|")
    worst = 0
    for n, (kind, change, _expected) in enumerate(CASES, 1):
        with tempfile.TemporaryDirectory() as tmp:
            code, lines = run_case(change, Path(tmp))
            shown = " / ".join(ln.replace(tmp + "/", "") for ln in lines)
        worst = max(worst, 0 if code == 2 else 1)
        print(f"| {n} | {kind} | {code} | `{shown}` |")
    return worst


if __name__ == "__main__":
    sys.exit(main())
