#!/usr/bin/env python3
"""Try many kinds of bad scenario input and print the one-line error each gives.

Usage: python tools/bad_inputs.py [--markdown]

Each case is a variant of ``tests/data/short.toml`` (or raw text); the tool
runs ``sumo-platoon run`` on it in-process and prints the exit status and the
error lines.  ``tests/test_cli_errors.py`` runs the same cases and asserts
exit status 2, one ``error:`` line naming the file and the expected words.
"""
from __future__ import annotations

import contextlib
import io
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))

from conftest import SHORT, apply_changes, dump_toml, scenario_dict  # noqa: E402

GARBAGE_NET = "<net><edge id='a'"

#: (kind of mistake, change to the short scenario or raw TOML text, words the error must contain)
CASES = [
    ("required key missing", {"platoon": {"time_headway": None}}, "[platoon].time_headway: missing"),
    ("wrong type: text for an integer", {"platoon": {"vehicles": "ten"}},
     "[platoon].vehicles: must be an integer, got 'ten'"),
    ("wrong type: boolean for a number", {"platoon": {"time_headway": True}}, "[platoon].time_headway: must be a number"),
    ("negative time headway", {"platoon": {"time_headway": -1.0}},
     "[platoon].time_headway: must be a finite number > 0 [s], got -1.0"),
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


def write_case(change, folder: Path) -> Path:
    """Write one case's scenario file into ``folder``."""
    path = folder / "scenario.toml"
    if change is None:
        return folder / "missing.toml"
    if change == "garbage-net":
        bad = folder / "bad.net.xml"
        bad.write_text(GARBAGE_NET)
        data = scenario_dict()
        data["network"] = {"net": str(bad)}
        path.write_text(dump_toml(data), encoding="utf-8")
    elif callable(change):
        # a change of the text itself, for what a dict cannot say
        path.write_text(change(dump_toml(scenario_dict())), encoding="utf-8")
    else:
        path.write_text(dump_toml(apply_changes(scenario_dict(), change)), encoding="utf-8")
    return path


def run_case(change, folder: Path) -> tuple[int, list[str]]:
    """Exit status and stderr lines of ``sumo-platoon run`` on one case."""
    from sumo_platoon.cli import main

    scenario = write_case(change, folder)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["run", str(scenario), "--out", str(folder / "out"), "--no-progress"])
    return code, [ln for ln in err.getvalue().splitlines() if ln.strip()]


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
