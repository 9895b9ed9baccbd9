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

from ...analysis.validation import TRAFFIC_COLUMNS, VALIDATION_COLUMNS
from ...io.trajectories import OPTIONAL_COLUMNS, TRAJECTORY_COLUMNS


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
    RunFile("vehicles.csv", ALWAYS, "one row per platoon vehicle: its extremes over the run", "vehicles"),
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
                 "event": "enter (taken over), join, split, refused (a join the size cap refused) or leave",
                 "reason": "closed up; cut-in, lane change, gap, routes, ahead left (a split); size cap; arrived, "
                           "teleport, vanished (a leave)"},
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

#: Entries of ``summary.json``: name -> meaning; a dict value is a nested object's entries.
SUMMARY: dict[str, str | dict] = {
    "status": "completed, running (a run still going, or killed hard), interrupted, collision, vehicle_lost, "
              "sumo_error, plugin_error or error",
    "cause": "why the run stopped early, in one line; empty when it completed",
    "law": "what drove the platoon: paper (the paper's law), a [controller] law as module:function, or the name "
           "of SUMO's car-following model",
    "vehicles": "platoon vehicles", "steps": "SUMO steps run", "time_end": "steps * step length, s",
    "time_reached": "SUMO's time when the run stopped, s", "step_length": "s",
    "time_headway": "T of the first platoon, s",
    "headway_min": "smallest follower time headway, s", "headway_max": "largest follower time headway, s",
    "max_speed_error": "largest |v - v_d(x)| of any vehicle, m/s", "max_abs_accel": "largest |u| applied, m/s^2",
    "min_gap": "smallest bumper-to-bumper gap, m",
    "last_vehicle": {"index": "its index", "max_speed_error": "m/s", "headway_min": "s", "headway_max": "s",
                     "headway_final": "s"},
    "collisions": "distinct colliding pairs SUMO reported (any vehicles)",
    "platoon_collisions": "of those, pairs with a platoon vehicle",
    "collision_events": "the first 100 contacts: time, collider, victim, lane, position",
    "faults": "the first 100 platoon vehicles lost before their route's end: time, vehicle",
    "background_vehicles": "vehicles SUMO drove that were not in a platoon",
    "profile_lipschitz": "M of v_d, 1/s", "profile_v_min": "inf v_d, m/s",
    "sumo_version": "SUMO's version", "package_version": "sumo_platoon's version",
    "sumo_warnings": "warnings in sumo.log",
    "sumo_command": "the SUMO command, paths inside the run folder relative to it",
    "trajectory_rows": "rows written to the trajectories",
    "trajectory_sha256": "the SHA-256 of each trajectory file, by name: the commands that read it check it",
    "loop_seconds": "wall time of the stepping loop, s", "step_seconds": "loop_seconds per step, s",
    "loop_cpu_seconds": "CPU time of the stepping loop, s", "wall_seconds": "wall time of the whole run, s",
    "theorem": {
        "time_headway": "T, s", "lipschitz": "M, 1/s", "v_inf": "inf v_d, m/s", "v_sup": "sup v_d, m/s",
        "distance": "distance of the initial state from the target curve",
        "noncollision_bound": "the theorem's bound on that distance, T inf v_d / (max(2+T, 1+M)(1+T))",
        "max_delta0": "max_i delta_i(t0), delta = max(|e1|, |e2|)",
        "delta_bound": "the proof's sharper bound on max_delta0, T inf v_d / (1+T)",
        "spacing_floor": "the smallest spacing (minus the policy's offset) Lemma 1 implies, m",
        "control_bound": "the bound on |u| of eq. (18) and (20), m/s^2",
        "spacing_offset": "vehicle length + s0 (standstill policy) or 0, m",
        "contact_floor": "the spacing below which SUMO sees a contact, m",
        "warnings": "guarantees that do not hold for this scenario",
        "notes": "approximations that weaken them",
        "observed": "the run's figures beside the bounds: max_abs_accel, control_bound, min_spacing, "
                    "spacing_floor, collisions, max_delta, max_delta0, delta_grew",
    },
    "validation": {
        "detectors": "rows checked",
        "verdict": "fails if a detector fails; else not reached if none was judged; else predicted if one is; "
                   "else holds (see verdicts.md)",
        "passed": "the verdict is holds or predicted",
        "failed": "the detectors whose verdict is fails", "predicted": "those whose verdict is predicted",
        "not_reached": "those the platoon had not passed completely when the run ended",
        "verdicts": "each detector's verdict",
        "max_flow_target_error": "largest relative flow error against the target curve's prediction at a loop",
        "max_flow_target_error_at": "that loop",
        "max_density_target_error": "largest relative density error against the target curve's prediction",
        "max_density_target_error_at": "that detector",
        "max_flow_rel_error": "largest relative flow error against the paper's 1/T at a loop",
        "max_flow_rel_error_at": "that loop",
        "max_density_rel_error": "largest relative density error at an area detector",
        "max_density_rel_error_at": "that detector",
        "max_wardrop_rel_error": "largest relative error of q = k v at an area detector",
        "max_wardrop_rel_error_at": "that detector",
    },
    "metrics_until": "after a platoon collision: the time and pair from which figures are frozen",
    "platoons": "several platoons: the per-platoon figures",
    "theorem_platoons": "several platoons: the theorem's figures of each",
    "limit_changes": "the first 100 limit changes (as limit_changes.csv)",
    "lane_moves": "every lane move: edge, lanes, time, leader position and speed, waits",
    "equilibrium": "per platoon, the steady state a SUMO model started on (as equilibrium.json)",
    "safety_capped_steps": "member-steps in which the radar's safety cap lowered the command",
    "law_clipped_steps": "member-steps in which a user's law asked for more than the vehicle can do "
                         "(bounded to the vType's accel and decel, or the [actuator] limits)",
    "lane_closures": "SUMO's own closures of the platoon's lanes seen during the run (rerouters, setDisallowed)",
    "automation": {
        "vehicles": "vehicles the law drove", "human_vehicles": "departed vehicles left to SUMO's models",
        "time_headway": "T inside platoons, s", "head_headway": "a head's time headway, s",
        "max_size": "the size cap", "cut_ins": "splits because a vehicle not automated came in between",
        "refused_joins": "joins the size cap refused", "joins": "joins", "splits": "splits",
        "max_speed_over_limit": "largest speed above the limit of the lane driven, once at or below v_d, m/s",
        "hardest_braking": "hardest braking applied, m/s^2",
        "safety_capped_steps": "vehicle-steps the safety cap (min_gap, lane ends) lowered a command",
        "catch_up_capped_steps": "vehicle-steps the catch-up cap (v_d + catch_up_speed) lowered a command",
        "platoon_sizes": "platoon-seconds of each size of two or more",
        "largest_platoon": "the largest platoon seen", "platoons_formed": "platoons of two or more",
        "lifetime_median": "median time a platoon of two or more lived, s",
    },
}

#: ``summary.json`` entries that only some runs write: name -> when.
CONDITIONAL_SUMMARY: dict[str, str] = {
    "validation": "[detectors] enabled = true", "metrics_until": "a platoon vehicle collided",
    "platoons": "several platoons", "theorem_platoons": "several platoons",
    "limit_changes": "a limit changed", "lane_moves": "a lane move", "equilibrium": "initial_state = equilibrium",
    "safety_capped_steps": "leader = \"radar\" or safety_decel set",
    "law_clipped_steps": "[controller] law asked for more than the vehicle can do",
    "lane_closures": "SUMO closed a lane of the route during the run",
    "automation": "[automation]",
}
