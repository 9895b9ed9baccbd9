"""A starter scenario: a straight road of sections with their own speed limits, as SUMO files and a scenario.

``sumo-platoon init`` writes what :func:`starter_files` returns: plain SUMO
nodes and edges for netconvert and a scenario file that runs as written.  The
numbers a new user would otherwise work out by hand are computed here:

- ``leader_position`` = (n - 1)*T*v + L + a margin: the platoon starts on the
  target curve of the first section (speed v), its last vehicle's rear
  :data:`REAR_MARGIN` after the road's start;
- the first section's length: the platoon, room ahead of the leader for the
  upstream detectors, and the ramp of the first limit change;
- the ramp length: the schema's default, or longer so that T*M stays at or
  below :data:`MAX_TM`, the paper's value;
- ``[simulation] end``: the time the last vehicle needs, at v_d, to reach the
  road's end, with a margin.

Pure: nothing here touches the disk or SUMO.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..control.profile import SpeedProfile
from .schema import PlatoonTable, ProfileTable, SimulationTable, default

#: The last vehicle's rear starts this far after the road's start [m].
REAR_MARGIN = 10.0
#: The largest T*M a starter profile gets when the ramp length is not given: the paper's (20 -> 10 m/s over
#: 500 m at T = 1 s).  The theorem only needs T*M < 1, but the headway band that the kinks of v_d leave grows
#: about in proportion to M (docs/theory.md), so a larger drop or headway gets a longer ramp.
MAX_TM = 0.02
#: The shortest constant stretch of a section, and of the room ahead of the leader [m] ...
MIN_STRETCH = 100.0
#: ... or this many steady spacings T*v, if more (an E2 detector is up to ten of them long).
STRETCH_SPACINGS = 10
#: Default length of a section after the first when none is given [m].
DEFAULT_SECTION = 1000.0
#: The end time: this share more than the last vehicle's travel time at v_d, rounded up to ten seconds.
END_MARGIN = 0.05


class StarterError(ValueError):
    """A starter road that cannot be built as asked; the message says what to change."""


@dataclass(frozen=True)
class Section:
    """One stretch of road with one speed limit."""

    speed: float                 # [m/s]
    length: float | None = None  # [m]; None: computed


def parse_section(text: str) -> Section:
    """``SPEED`` or ``SPEED:LENGTH`` (m/s, m) as written on the command line."""
    speed, _, length = text.partition(":")
    try:
        sec = Section(float(speed), float(length) if length else None)
    except ValueError:
        raise StarterError(f"{text!r}: a section is SPEED or SPEED:LENGTH in m/s and m, e.g. 20:1500") from None
    if not (sec.speed > 0 and math.isfinite(sec.speed)):
        raise StarterError(f"{text!r}: the speed limit must be a number > 0 (m/s)")
    if sec.length is not None and not (sec.length > 0 and math.isfinite(sec.length)):
        raise StarterError(f"{text!r}: the length must be a number > 0 (m)")
    return sec


@dataclass(frozen=True)
class StarterRoad:
    """What ``sumo-platoon init`` is asked for.  ``None`` means: the schema's default, or computed."""

    sections: tuple[Section, ...]
    vehicles: int
    time_headway: float          # T [s]
    lanes: int = 1
    lane: int = 0
    vehicle_length: float | None = None
    ramp_length: float | None = None
    step_length: float | None = None


@dataclass(frozen=True)
class StarterPlan:
    """The computed road and platoon: section lengths [m], ramp [m], leader's start [m], end [s]."""

    road: StarterRoad
    lengths: tuple[float, ...]
    ramp_length: float
    vehicle_length: float
    step_length: float
    leader_position: float
    end: float
    profile: SpeedProfile

    @property
    def edge_ids(self) -> list[str]:
        return [f"s{k + 1}" for k in range(len(self.lengths))]


def _stretch(time_headway: float, speed: float) -> float:
    return max(MIN_STRETCH, STRETCH_SPACINGS * time_headway * speed)


def _ramp_length(road: StarterRoad) -> float:
    if road.ramp_length is not None:
        return float(road.ramp_length)
    speeds = [s.speed for s in road.sections]
    steepest = max((abs(b - a) for a, b in zip(speeds, speeds[1:])), default=0.0)
    needed = math.ceil(steepest * road.time_headway / MAX_TM / 50.0) * 50.0
    return max(float(default(ProfileTable, "ramp_length")), needed)


def _check(road: StarterRoad) -> None:
    if not road.sections:
        raise StarterError("give at least one section (--limits SPEED[:LENGTH] ...)")
    if road.vehicles < 1:
        raise StarterError("--vehicles must be at least 1")
    if not (road.time_headway > 0 and math.isfinite(road.time_headway)):
        raise StarterError("--headway must be a number > 0 (s)")
    if road.lanes < 1:
        raise StarterError("--lanes must be at least 1")
    if not 0 <= road.lane < road.lanes:
        raise StarterError(f"--lane {road.lane}: the road has lanes 0 to {road.lanes - 1} (0 is the rightmost)")


def _minimum_lengths(road: StarterRoad, ramp: float, leader_position: float) -> list[float]:
    """The shortest each section may be: its constant stretch, the ramps it holds, the platoon in the first."""
    v = [s.speed for s in road.sections]
    T = road.time_headway
    out = []
    for k, speed in enumerate(v):
        need = _stretch(T, speed)
        if k > 0 and v[k - 1] < speed:          # a rise starts where the lower limit ends: in this section
            need += ramp
        if k + 1 < len(v) and v[k + 1] < speed:  # a drop ends where the lower limit begins: in this section
            need += ramp
        if k == 0:
            need += leader_position
        out.append(need)
    return out


def plan(road: StarterRoad) -> StarterPlan:
    """Section lengths, ramp, the leader's start and the end time of a starter road (see the module)."""
    _check(road)
    T = float(road.time_headway)
    length = float(road.vehicle_length if road.vehicle_length is not None
                   else default(PlatoonTable, "vehicle_length"))
    step = float(road.step_length if road.step_length is not None else default(SimulationTable, "step_length"))
    ramp = _ramp_length(road)
    v1 = road.sections[0].speed
    leader = (road.vehicles - 1) * T * v1 + length + REAR_MARGIN
    minimum = _minimum_lengths(road, ramp, leader)
    lengths = []
    for k, (sec, need) in enumerate(zip(road.sections, minimum)):
        if sec.length is None:
            lengths.append(float(math.ceil(need / 50.0) * 50.0) if k == 0 else max(DEFAULT_SECTION, need))
        elif sec.length < need:
            raise StarterError(f"section {k + 1} ({sec.speed:g} m/s) is {sec.length:g} m long but needs at least "
                               f"{math.ceil(need)} m ({_why(k, road)}): make it longer or leave its length out")
        else:
            lengths.append(float(sec.length))
    ends = np.cumsum(lengths)
    profile = SpeedProfile.from_limits(ends - np.asarray(lengths), ends, [s.speed for s in road.sections], ramp)
    if profile.lipschitz * T >= 1.0:
        raise StarterError(f"the ramps are too steep for T = {T:g} s: M = {profile.lipschitz:.4g} 1/s is not below "
                           f"1/T; give a longer --ramp-length")
    return StarterPlan(road, tuple(lengths), ramp, length, step, round(leader, 3),
                       _end_time(profile, leader - (road.vehicles - 1) * T * v1, float(ends[-1])), profile)


def _why(k: int, road: StarterRoad) -> str:
    parts = ["its constant stretch for the detectors", "the ramps of the limit changes it holds"]
    if k == 0:
        parts.insert(0, f"the platoon of {road.vehicles} starting on it")
    return ", ".join(parts)


def _end_time(profile: SpeedProfile, x_last: float, road_end: float) -> float:
    """The last vehicle's time at v_d from its start to the road's end, with :data:`END_MARGIN`, in whole 10 s."""
    x = np.linspace(x_last, road_end, 2001)
    inv = 1.0 / profile(x)
    travel = float(np.sum(0.5 * (inv[1:] + inv[:-1]) * np.diff(x)))
    return float(math.ceil(travel * (1.0 + END_MARGIN) / 10.0) * 10.0)


# --- the files -----------------------------------------------------------------------------------
NODES_FILE, EDGES_FILE, SCENARIO_FILE = "road.nod.xml", "road.edg.xml", "scenario.toml"


def _num(v: float) -> str:
    """A float as TOML and XML read it back: 1.0, 0.1, 2400.5 (never 1e+03)."""
    text = f"{float(v):.10g}"
    if "e" in text:
        text = f"{float(v):.6f}".rstrip("0")
    return text if "." in text else text + ".0"


def nodes_xml(p: StarterPlan) -> str:
    """The nodes: a straight road along the x axis, one node at each end of each section."""
    xs = np.concatenate(([0.0], np.cumsum(p.lengths)))
    lines = [f"<!-- {len(p.lengths)} sections along the x axis, x in metres (sumo-platoon init). -->", "<nodes>"]
    lines += [f'  <node id="n{k}" x="{_num(x)}" y="0"/>' for k, x in enumerate(xs)]
    return "\n".join(lines + ["</nodes>"]) + "\n"


def edges_xml(p: StarterPlan) -> str:
    """The edges: one per section, with its lanes and its speed limit."""
    lines = ["<!-- One edge per section: its lanes and its speed limit in m/s (sumo-platoon init). -->", "<edges>"]
    for k, (eid, sec) in enumerate(zip(p.edge_ids, p.road.sections)):
        lines.append(f'  <edge id="{eid}" from="n{k}" to="n{k + 1}" numLanes="{p.road.lanes}" '
                     f'speed="{_num(sec.speed)}"/>')
    return "\n".join(lines + ["</edges>"]) + "\n"


def scenario_toml(p: StarterPlan, command: str = "") -> str:
    """The scenario file, with comments saying where each computed number comes from."""
    r = p.road
    v1 = r.sections[0].speed
    sections = ", ".join(f"{e} {_num(n)} m at {_num(s.speed)} m/s" for e, n, s in zip(p.edge_ids, p.lengths,
                                                                                      r.sections))
    head = [f"# A straight road of {len(p.lengths)} sections ({sections}), {r.lanes} lane(s).",
            f"# Written by: {command}" if command else "# Written by sumo-platoon init.",
            "# Run it:     sumo-platoon run scenario.toml --out run", ""]
    body = f"""[simulation]
step_length = {_num(p.step_length)}   # s
end = {_num(p.end)}   # s: the last vehicle reaches the road's end at v_d, plus {END_MARGIN:.0%}

[network]
nodes = "{NODES_FILE}"
edges = "{EDGES_FILE}"

[route]
edges = [{", ".join(f'"{e}"' for e in p.edge_ids)}]

[platoon]
vehicles = {r.vehicles}
time_headway = {_num(r.time_headway)}   # s
# (n-1)*T*v + L + {_num(REAR_MARGIN)} m = {r.vehicles - 1}*{_num(r.time_headway)}*{_num(v1)} + {_num(p.vehicle_length)} + \
{_num(REAR_MARGIN)}: the last vehicle's rear {_num(REAR_MARGIN)} m after the road's start
leader_position = {_num(p.leader_position)}   # m
lane = {r.lane}   # 0 is the rightmost lane
vehicle_length = {_num(p.vehicle_length)}   # m
# speed omitted: every vehicle starts on the target curve, at v_d(x)

[profile]
ramp_length = {_num(p.ramp_length)}   # m: M = {p.profile.lipschitz:.4g} 1/s, T*M = \
{p.profile.lipschitz * r.time_headway:.4g} < 1
"""
    return "\n".join(head) + body


def starter_files(road: StarterRoad, command: str = "") -> dict[str, str]:
    """File name -> text of a starter road: nodes, edges and the scenario that uses them."""
    p = plan(road)
    return {NODES_FILE: nodes_xml(p), EDGES_FILE: edges_xml(p), SCENARIO_FILE: scenario_toml(p, command)}
