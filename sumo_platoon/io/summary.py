"""``summary.json``: a run's status and figures, one typed object, one writer and one reader.

:class:`Summary` declares every entry once, as a field with its meaning (and, for entries only some runs
write, when).  The run builds one (:func:`~sumo_platoon.sumo.run.summary.build_summary`), a run hook may add
to it, :func:`write_summary` writes it, and :func:`read_summary` is the one way a command reads it back: a
file of an older version, or not a summary at all, is one line (:class:`SummaryError`).  The run folder's
reference page is generated from the declarations (``tools/docs_reference.py``).

A :class:`Summary` reads like the mapping it is written as (``summary["status"]``, ``summary.get(...)``), so
scripts that read ``summary.json`` with ``json`` and those that get a summary from
:func:`~sumo_platoon.run_scenario` read the same names.
"""
from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass, field, fields
from pathlib import Path

#: The first version of the package whose ``summary.json`` this reader reads.
FIRST_VERSION = (0, 2)


def entry(doc: str, when: str | None = None, default=None):
    """A field declaring one entry of ``summary.json``: its meaning, and when a run writes it (None: always)."""
    return field(default=default, metadata={"doc": doc, "when": when})


class SummaryError(ValueError):
    """A ``summary.json`` that cannot be read as one of this version's: one line that says why."""


@dataclass
class Summary(Mapping):
    """One run's ``summary.json``.  An entry that is None is not written."""

    status: str | None = entry("completed, failed or interrupted; running while the run goes (or after a hard "
                               "kill)")
    cause: str | None = entry("why the run did not complete, in one line; empty when it completed")
    reason: str | None = entry("a run that did not complete: collision, vehicle_lost, sumo_error, plugin_error, "
                               "non_finite, output_error, crashed, error, sigint or sigterm",
                               "the run did not complete")
    phase: str | None = entry("the phase the run was in when it ended (or is in while it runs): prepare, "
                              "insertion, loop or outputs", "the run did not complete, or it runs")
    detail: str | None = entry("a step inside the phase the run is in", "the run runs")
    law: str | None = entry("what drove the platoon: paper (the paper's law), a [controller] law as "
                            "module:function, or the name of SUMO's car-following model")
    vehicles: int | None = entry("platoon vehicles (with [automation]: those and the automated ones)")
    steps: int | None = entry("SUMO steps run")
    time_end: float | None = entry("steps * step length, s")
    time_reached: float | None = entry("SUMO's time when the run stopped, s")
    step_length: float | None = entry("s")
    time_headway: float | None = entry("T of the first platoon (or of [automation]), s")
    headway_min: float | None = entry("smallest follower time headway, s")
    headway_max: float | None = entry("largest follower time headway, s")
    max_speed_error: float | None = entry("largest |v - v_d(x)| of any vehicle, m/s")
    max_abs_accel: float | None = entry("largest |u| applied, m/s^2")
    min_gap: float | None = entry("smallest bumper-to-bumper gap, m")
    last_vehicle: dict | None = entry({"index": "its index", "max_speed_error": "m/s", "headway_min": "s",
                                       "headway_max": "s", "headway_final": "s"})
    collisions: int | None = entry("distinct colliding pairs SUMO reported (any vehicles)")
    platoon_collisions: int | None = entry("of those, pairs with a platoon vehicle (or an automated one)")
    collision_events: list | None = entry("the first 100 contacts: time, collider, victim, lane, position")
    faults: list | None = entry("the first 100 platoon vehicles lost before their route's end: time, vehicle")
    background_vehicles: int | None = entry("vehicles SUMO drove that were not in a platoon")
    profile_lipschitz: float | None = entry("M of v_d, 1/s")
    profile_v_min: float | None = entry("inf v_d, m/s")
    sumo_version: str | None = entry("SUMO's version")
    package_version: str | None = entry("sumo_platoon's version")
    sumo_warnings: int | None = entry("warnings in sumo.log")
    sumo_command: list | None = entry("the SUMO command, paths inside the run folder relative to it")
    trajectory_rows: int | None = entry("rows written to the trajectories")
    trajectory_sha256: dict | None = entry("the SHA-256 of each trajectory file, checked by every reader")
    loop_seconds: float | None = entry("wall time of the stepping loop, s")
    step_seconds: float | None = entry("loop_seconds per step, s")
    loop_cpu_seconds: float | None = entry("CPU time of the stepping loop, s")
    wall_seconds: float | None = entry("wall time of the whole run, s")
    theorem: dict | None = entry({
        "time_headway": "T, s", "lipschitz": "M, 1/s", "v_inf": "inf v_d, m/s", "v_sup": "sup v_d, m/s",
        "distance": "distance of the initial state from the target curve",
        "noncollision_bound": "the theorem's bound on that distance, T inf v_d / (max(2+T, 1+M)(1+T))",
        "max_delta0": "max_i delta_i(t0), delta = max(|e1|, |e2|)",
        "delta_bound": "the proof's sharper bound on max_delta0, T inf v_d / (1+T)",
        "spacing_floor": "the smallest spacing (minus the policy's offset) Lemma 1 implies, m",
        "control_bound": "the bound on |u| of eq. (18) and (20), m/s^2",
        "spacing_offset": "vehicle length + s0 (standstill policy) or 0, m",
        "contact_floor": "the spacing below which SUMO sees a contact, m",
        "warnings": "guarantees that do not hold for this scenario", "notes": "approximations that weaken them",
        "observed": "the run's figures beside the bounds: max_abs_accel, control_bound, min_spacing, "
                    "spacing_floor, collisions, max_delta, max_delta0, delta_grew",
    })
    validation: dict | None = entry({
        "detectors": "rows checked",
        "verdict": "fails if a detector fails; else not reached (or not applicable) if none was judged; else "
                   "predicted if one is; else holds (see verdicts.md)",
        "passed": "the verdict is holds or predicted",
        "failed": "the detectors whose verdict is fails", "predicted": "those whose verdict is predicted",
        "not_reached": "those the platoon had not passed completely when the run ended",
        "not_applicable": "with [automation]: those the theory predicts nothing for",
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
        "max_inside_flow_error": "with [automation]: largest relative error of the flow inside platoons",
        "max_inside_flow_error_at": "with [automation]: that loop",
    }, "[detectors] enabled = true")
    safety: dict | None = entry({
        "verdict": "the one-line safety verdict (collisions with a controlled vehicle, time gap, TTC, RSS, strings)",
        "vehicle_time_s": "vehicle-time of every controlled vehicle, s (the shares' denominator)",
        "share_with_leader": "share of it with something ahead",
        "share_closing": "share of it closing in on the vehicle ahead (faster than it)",
        "share_time_gap_below_0_5": "share with gap / v below 0.5 s",
        "share_time_gap_below_0_8": "share with gap / v below 0.8 s (ISO 15622's smallest time gap)",
        "share_headway_below_half_t": "share of platoon members' time with the paper's headway below T/2",
        "time_gap_min_s": "smallest gap / v, s",
        "gap_min_m": "smallest bumper gap to whatever is ahead (a platoon head's: SUMO's leader), m",
        "ttc_min_s": "smallest time to collision, s (empty: never closing)",
        "ttc_p1_s": "1st percentile of TTC over the closing vehicle-steps, s",
        "time_ttc_below_s": "vehicle-seconds with TTC below ttc_threshold_s",
        "ttc_threshold_s": "[safety] ttc_threshold, s",
        "drac_max_mps2": "largest deceleration rate to avoid a crash, m/s^2",
        "drac_p99_mps2": "99th percentile of DRAC over the closing vehicle-steps, m/s^2",
        "share_rss_violation": "share of vehicle-time with the gap below RSS's safe distance",
        "rss_margin_min_m": "smallest gap - d_RSS, m (negative: below it)",
        "rss": "RSS's assumptions: response_time_s, accel_max, brake_min, brake_max ([safety])",
    })
    string_stability: dict | None = entry(
        "per scenario platoon (its id): verdict (string stable, string unstable, no disturbance), max_ratio, "
        "max_ratio_spacing, max_ratio_speed, growth_spacing, growth_speed (factors per vehicle), pairs",
        "a scenario platoon of two or more")
    metrics_until: dict | None = entry("after a platoon collision: the time and pair from which figures are frozen",
                                       "a platoon vehicle collided")
    platoons: dict | None = entry("several platoons: the per-platoon figures", "several platoons")
    theorem_platoons: dict | None = entry("several platoons: the theorem's figures of each", "several platoons")
    limit_changes: list | None = entry("the first 100 limit changes (as limit_changes.csv)", "a limit changed")
    lane_moves: list | None = entry("every lane move: edge, lanes, time, leader position and speed, waits",
                                    "a lane move")
    equilibrium: dict | None = entry("per platoon, the steady state a SUMO model started on (as equilibrium.json)",
                                     "initial_state = equilibrium")
    safety_capped_steps: int | None = entry("member-steps in which the radar's safety cap lowered the command",
                                            "leader = \"radar\" or safety_decel set")
    law_clipped_steps: int | None = entry("member-steps whose command the law's guard clipped to what the vehicle "
                                          "can do", "a [controller] law asked for more")
    lane_closures: list | None = entry("SUMO's own closures of the platoon's lanes seen during the run (rerouters, "
                                       "setDisallowed)", "SUMO closed a lane of the route during the run")
    after_run: str | None = entry("why the detectors' check was left out", "run --gui-keep")
    automation: dict | None = entry({
        "vehicles": "vehicles the law drove", "human_vehicles": "departed vehicles left to SUMO's models",
        "time_headway": "T inside platoons, s", "head_headway": "a head's time headway, s",
        "max_size": "the size cap", "cut_ins": "splits because a vehicle not automated came in between",
        "refused_joins": "joins the size cap refused", "joins": "joins", "splits": "splits",
        "max_speed_over_limit": "largest speed above the limit of the lane driven, once at or below v_d, m/s",
        "hardest_braking": "hardest braking applied, m/s^2",
        "safety_capped_steps": "vehicle-steps the safety cap lowered a command",
        "catch_up_capped_steps": "vehicle-steps the catch-up cap (v_d + catch_up_speed) lowered a command",
        "platoon_sizes": "platoon-seconds of each size of two or more",
        "largest_platoon": "the largest platoon seen", "platoons_formed": "platoons of two or more",
        "lifetime_median": "median time a platoon of two or more lived, s",
        "v2v_degraded_steps": "member-steps driven on the radar with head_headway because V2V messages were "
                              "missing ([v2v] enabled)",
    }, "[automation]")
    scripted: dict | None = entry(
        "per [[scripted]] vehicle (its id): lane_change_start_s (when its lane change started, s), lane_entry (the "
        "first step on its new lane: time s, gap_m to gap_to, speed_mps, other_speed_mps of gap_to, ttc_s while "
        "gap_to closes in), gap_to", "[[scripted]]")
    #: entries a run hook of a user's added, by name (written as entries of their own)
    extra: dict = field(default_factory=dict)

    # --- read like the mapping it is written as ----------------------------------------------------------
    def __getitem__(self, name: str):
        value = self.extra[name] if name in self.extra else getattr(self, name, None) if name in _NAMES else None
        if value is None:
            raise KeyError(name)
        return value

    def __iter__(self):
        return iter(self.to_dict())

    def __len__(self) -> int:
        return len(self.to_dict())

    def __setitem__(self, name: str, value) -> None:
        """An entry by name: a declared one, or one a run hook adds (kept in :attr:`extra`)."""
        if name in _NAMES:
            setattr(self, name, value)
        else:
            self.extra[name] = value

    def __or__(self, other: Mapping) -> dict:
        """The entries with ``other``'s over them, as a plain dict (as ``dict | dict``)."""
        return self.to_dict() | dict(other)

    def update(self, entries: Mapping) -> None:
        for k, v in entries.items():
            self[k] = v

    def to_dict(self) -> dict:
        """The entries that are set, as ``summary.json`` holds them (declared ones first, then a hook's)."""
        out = {name: getattr(self, name) for name in _NAMES if getattr(self, name) is not None}
        return out | self.extra

    @classmethod
    def from_dict(cls, data: Mapping) -> "Summary":
        """A summary of its entries (names that are not declared go to :attr:`extra`)."""
        s = cls()
        for k, v in data.items():
            s[k] = v
        return s


_NAMES = tuple(f.name for f in fields(Summary) if f.name != "extra")


def declared() -> dict:
    """Every entry with its meaning (a nested object's: its entries'), for the reference page."""
    return {f.name: f.metadata["doc"] for f in fields(Summary) if f.name != "extra"}


def conditional() -> dict:
    """The entries only some runs write, with when."""
    return {f.name: f.metadata["when"] for f in fields(Summary) if f.name != "extra" and f.metadata["when"]}


def write_summary(path: Path, summary: Summary | Mapping) -> None:
    """Write ``summary.json`` (atomically, as every file of a run folder)."""
    from .files import write_json

    write_json(Path(path), summary.to_dict() if isinstance(summary, Summary) else dict(summary))


def version_of(text: str | None) -> tuple[int, ...]:
    """``"0.3.0"`` -> (0, 3, 0); () for what is not a version."""
    try:
        return tuple(int(p) for p in str(text).split("."))
    except ValueError:
        return ()


def read_summary(path: Path) -> Summary:
    """The one reader of ``summary.json``: :class:`SummaryError` (one line) for a file that is not readable, not
    an object, or from a version before this reader's (:data:`FIRST_VERSION`)."""
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise SummaryError(f"{path}: not readable as JSON ({exc}): not a run folder of this version") from None
    if not isinstance(data, dict):
        raise SummaryError(f"{path}: not a JSON object: not a run folder of this version")
    version = data.get("package_version")
    if version is not None and version_of(version)[:2] < FIRST_VERSION:
        raise SummaryError(f"{path}: is from an older version (sumo_platoon {version}): run the scenario again "
                           "with this one")
    return Summary.from_dict(data)
