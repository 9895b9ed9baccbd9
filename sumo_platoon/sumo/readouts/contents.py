"""What a run folder holds: every file ``sumo-platoon run`` writes, when, and what is in it.

The declarations here are what the run-folder reference of the documentation
is generated from (``python tools/docs_reference.py``); a test runs a scenario
and fails when a file, a column or a ``summary.json`` entry is missing here,
or declared here but not written.  The column tables of the trajectories and
of the steady-state check are declared next to the code that writes them
(:data:`~sumo_platoon.io.trajectories.TRAJECTORY_COLUMNS`,
:data:`~sumo_platoon.analysis.validation.VALIDATION_COLUMNS`) and referred to
by name.
"""
from __future__ import annotations

from dataclasses import dataclass

from ...analysis.safety import VEHICLE_COLUMNS as SAFETY_COLUMNS
from ...analysis.validation import TRAFFIC_COLUMNS, VALIDATION_COLUMNS
from ...io.trajectories import OPTIONAL_COLUMNS, TRAJECTORY_COLUMNS
from ...io.summary import conditional, declared


@dataclass(frozen=True)
class RunFile:
    """One file of a run folder."""

    name: str
    when: str                 # "always", or the scenario setting / event that makes the run write it
    content: str
    columns: str | None = None  # the name of its column table in :data:`COLUMNS`, for CSV files


ALWAYS = "always"

#: The files of a run folder, in the order a reader meets them.
RUN_FILES: tuple[RunFile, ...] = (
    RunFile("summary.json", ALWAYS, "the run's status and figures (entries below); the run is written in a "
            "staging folder beside DIR and moved into place when it ends"),
    RunFile("scenario.json", ALWAYS, "the scenario as the run used it: every default filled in, paths absolute"),
    RunFile("trajectories.parquet", "[output] parquet = true (the default) and pyarrow installed",
            "one row per platoon vehicle per logged step, typed and compressed", "trajectories"),
    RunFile("trajectories.csv", "[output] csv = true (run --csv), or parquet = false, or no pyarrow; "
            "sumo-platoon export DIR --csv writes it afterwards",
            "the same rows as trajectories.parquet, as text", "trajectories"),
    RunFile("vehicles.csv", ALWAYS, "one row per platoon vehicle: its extremes over the run and its safety "
            "measures (docs/safety.md)", "vehicles"),
    RunFile("profile.csv", ALWAYS, "the knots of the first platoon's v_d(x) at the start", "profile"),
    RunFile("network.net.xml", "[network] nodes and edges", "the network netconvert built"),
    RunFile("platoon.rou.xml", ALWAYS, "the route file of the platoon vehicles (insertionChecks=\"none\")"),
    RunFile("sumo_command.txt", ALWAYS, "the exact SUMO command line of the run"),
    RunFile("sumo.log", ALWAYS, "SUMO's warnings and messages (one line per collision, for example)"),
    RunFile("collisions.xml", ALWAYS, "SUMO's collision output: every contact, with time, vehicles, lane"),
    RunFile("tripinfo.xml", ALWAYS, "SUMO's trip information of every vehicle that arrived (with [controller] "
            "model other than paper: emissions too)"),
    RunFile("detectors.add.xml", "[detectors] enabled = true (the default)",
            "the SUMO additional file of the detectors: each E1 with its instant twin, each E2 with an instant "
            "loop at either end"),
    RunFile("detectors.json", "[detectors] enabled = true",
            "where each detector is (route position, lane, lane position) and what the check needs of each "
            "platoon (ids, start, T, length, lanes, v_d knots)"),
    RunFile("e1.xml", "[detectors] enabled = true", "SUMO's E1 (induction loop) intervals"),
    RunFile("e1_instant.xml", "[detectors] enabled = true",
            "SUMO's instant induction loops: each vehicle's enter and leave time"),
    RunFile("e2.xml", "[detectors] enabled = true and an E2 placed", "SUMO's E2 (lane-area detector) intervals"),
    RunFile("detectors.csv", "[detectors] enabled = true", "SUMO's detector intervals, parsed", "detectors"),
    RunFile("passages.csv", "[detectors] enabled = true", "every vehicle passing an instant loop", "passages"),
    RunFile("validation.csv", "[detectors] enabled = true",
            "the steady-state check: each detector's flow and density against q = 1/T, k = 1/(T v_d)",
            "validation"),
    RunFile("limit_changes.csv", "a speed limit on the route changed during the run", "every change seen",
            "limit_changes"),
    RunFile("profile_changes.csv", "a speed limit on the route changed during the run",
            "the knots of every v_d rebuilt after a change", "profile_changes"),
    RunFile("equilibrium.json", "[controller] initial_state = \"equilibrium\" with a SUMO model",
            "per platoon, the steady state it started on: gap, speed, drift, settled"),
    RunFile("plugin_error.txt", "a run hook or a user's law raised an exception or broke its contract",
            "the hook's traceback; for a law, summary.json's cause (with the time), then its traceback or the "
            "contract it broke"),
    RunFile("platoons.csv", "[automation]", "every automated vehicle's enter, join, split, refused join and leave",
            "platoons"),
    RunFile("platoon_sizes.csv", "[automation]", "every platoon of two or more automated vehicles, each second",
            "platoon_sizes"),
    RunFile("fcd.xml", "[output] fcd = \"platoon\" or \"all\"", "SUMO's own fcd-output (floating car data)"),
    RunFile("scripted.rou.xml", "[[scripted]]", "the route file of the scripted vehicles (insertionChecks=\"none\")"),
    RunFile("scripted.csv", "[[scripted]]", "where each scripted vehicle was at every step", "scripted"),
    RunFile("report.html", "after sumo-platoon report DIR",
            "one self-contained page: summary, verdicts, the theorem's table, the figures (docs/report.md)"),
    RunFile("headway.png, speed.png, time_space.png, branch.png, lemma_1.png, flow_density.png",
            "after sumo-platoon plot DIR (those the folder has the data for)", "the report's figures as files"),
)

#: Column tables of the CSV files: column -> unit and meaning.
COLUMNS: dict[str, dict[str, str]] = {
    "trajectories": dict(TRAJECTORY_COLUMNS),
    "vehicles": {
        "platoon": "the platoon's id (only with several platoons)",
        "vehicle": "SUMO vehicle id", "index": "1 = leader",
        "headway_min": "smallest time headway (x_ahead - x)/v, s; empty for the leader",
        "headway_max": "largest time headway, s; empty for the leader",
        "headway_final": "time headway at the last step the vehicle was logged, s",
        "max_speed_error": "largest |v - v_d(x)|, m/s",
        "max_abs_accel": "largest |u| applied, m/s^2", "min_accel": "most negative u, m/s^2",
        "min_gap": "smallest bumper-to-bumper gap to the vehicle ahead, m; empty for the leader",
        "steps": "steps the vehicle was in the platoon",
        **SAFETY_COLUMNS,
    },
    "profile": {"x": "route position of a knot, m", "v_desired": "v_d at the knot, m/s"},
    "detectors": {
        "detector": "id", "kind": "E1 or E2", "x": "route position (E2: start), m", "x_end": "E2: end, m",
        "begin": "interval start, s", "end": "interval end, s",
        "vehicles": "E1: vehicles counted (nVehContrib); E2: vehicles seen (nVehSeen)",
        "flow": "veh/h", "density": "veh/km", "speed": "m/s (E1: harmonic mean)", "occupancy": "%",
        "mean_vehicles": "E2: mean number of vehicles on it",
    },
    "passages": {
        "detector": "id of the instant loop (an E2's ends: <id>.begin, <id>.end)", "vehicle": "SUMO vehicle id",
        "enter": "front reaches the loop, s", "leave": "rear leaves it, s", "speed": "m/s", "length": "m",
    },
    "validation": {**VALIDATION_COLUMNS, "platoon": "the platoon the row checks (its id)"},
    "validation_traffic": dict(TRAFFIC_COLUMNS),
    "platoons": {"time": "s", "platoon": "the platoon's id (an integer)", "vehicle": "SUMO vehicle id",
                 "event": "enter (taken over), join, split, refused (a join the size cap refused), leave; with "
                          "[v2v], degrade (a member drives on its radar with head_headway) and recover",
                 "reason": "closed up; cut-in, lane change, gap, routes, ahead left (a split); size cap; arrived, "
                           "teleport, vanished (a leave); v2v lost, v2v back"},
    "scripted": {"time": "s", "vehicle": "the scripted vehicle's id", "x": "front bumper along the route, m",
                 "speed": "m/s", "lane": "lane index", "lateral": "offset from the lane's centre, m (left +)"},
    "platoon_sizes": {"time": "s", "platoon": "the platoon's id", "size": "its vehicles then (2 or more)"},
    "limit_changes": {"time": "s", "lane": "SUMO lane id", "old": "limit before, m/s", "new": "limit after, m/s",
                      "lipschitz": "M of the rebuilt v_d, 1/s"},
    "profile_changes": {"platoon": "platoon id", "time": "when v_d was rebuilt, s", "x": "knot, m",
                        "v_desired": "v_d at the knot, m/s"},
}

#: Columns that only some runs write: (table, column) -> when.
CONDITIONAL_COLUMNS: dict[tuple[str, str], str] = {
    ("vehicles", "platoon"): "several platoons ([[platoons]])",
    **{("trajectories", name): when for name, (_, when) in OPTIONAL_COLUMNS.items()},
}
for _name, (_meaning, _when) in OPTIONAL_COLUMNS.items():
    COLUMNS["trajectories"][_name] = _meaning

#: Entries of ``summary.json``: name -> meaning (a dict value is a nested object's entries), and those only
#: some runs write: name -> when.  Both come from the declarations of :class:`~sumo_platoon.io.summary.Summary`.
SUMMARY: dict[str, str | dict] = declared()
CONDITIONAL_SUMMARY: dict[str, str] = conditional()
