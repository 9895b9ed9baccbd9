"""A lane-drop work zone: lanes before, in and after the zone, a taper and a speed drop, as plain SUMO files.

``sumo-platoon init DIR --lane-drop 2:1`` writes what :func:`lane_drop_files`
returns: plain nodes and edges for netconvert and a capacity study of the road
(``sumo-platoon capacity``).  The road runs along the x axis in four edges:

- ``approach``: the lanes before the zone at the speed before it, long enough
  to hold the queue that forms at the closure;
- ``taper``: the same lanes at the zone's speed (the work zone's signs stand
  at its start); its rightmost lanes end at its end (netconvert keeps the
  leftmost lanes where an edge has fewer), so the merge happens here;
- ``zone``: the lanes left open, at the zone's speed;
- ``exit``: the lanes after the zone at the speed after it.

A taper of length 0 leaves it out: the lanes end where the zone begins.
Pure: nothing here touches the disk or SUMO.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

#: Edge ids of the road, in driving order (``taper`` only when its length is > 0).
APPROACH, TAPER, ZONE, EXIT = "approach", "taper", "zone", "exit"
NODES_FILE, EDGES_FILE, STUDY_FILE = "road.nod.xml", "road.edg.xml", "study.toml"


class LaneDropError(ValueError):
    """A lane-drop road that cannot be built as asked; the message says what to change."""


@dataclass(frozen=True)
class LaneDropRoad:
    """A lane drop: lanes [count], speeds [m/s] and lengths [m] of each part; ``None`` after: as before."""

    lanes_before: int = 2
    lanes_in: int = 1
    lanes_after: int | None = None
    speed_before: float = 33.33
    speed_in: float = 22.22
    speed_after: float | None = None
    approach_length: float = 2000.0
    taper_length: float = 250.0
    zone_length: float = 1000.0
    exit_length: float = 1000.0

    @property
    def lanes_out(self) -> int:
        return self.lanes_before if self.lanes_after is None else self.lanes_after

    @property
    def speed_out(self) -> float:
        return self.speed_before if self.speed_after is None else self.speed_after

    def edges(self) -> list[tuple[str, int, float, float]]:
        """(edge id, lanes, speed [m/s], length [m]) in driving order."""
        parts = [(APPROACH, self.lanes_before, self.speed_before, self.approach_length)]
        if self.taper_length > 0:
            parts.append((TAPER, self.lanes_before, self.speed_in, self.taper_length))
        parts += [(ZONE, self.lanes_in, self.speed_in, self.zone_length),
                  (EXIT, self.lanes_out, self.speed_out, self.exit_length)]
        return parts


def parse_lane_drop(text: str) -> tuple[int, int, int | None]:
    """``BEFORE:IN`` or ``BEFORE:IN:AFTER`` lanes, as written on the command line (``2:1``, ``3:2:3``)."""
    parts = text.split(":")
    try:
        counts = [int(p) for p in parts]
    except ValueError:
        counts = []
    if len(counts) not in (2, 3) or any(c < 1 for c in counts):
        raise LaneDropError(f"--lane-drop {text!r}: give BEFORE:IN or BEFORE:IN:AFTER lane counts >= 1, e.g. 2:1")
    return counts[0], counts[1], counts[2] if len(counts) == 3 else None


def check_road(road: LaneDropRoad) -> None:
    """A :class:`LaneDropError` for a road that is not a lane drop or has a part that cannot exist."""
    if road.lanes_in >= road.lanes_before:
        raise LaneDropError(f"--lane-drop {road.lanes_before}:{road.lanes_in}: the zone must have fewer lanes "
                            "than the road before it")
    for name, v in (("speed before", road.speed_before), ("speed in the zone", road.speed_in),
                    ("speed after", road.speed_out)):
        if not (v > 0 and math.isfinite(v)):
            raise LaneDropError(f"the {name} must be a number > 0 (m/s), got {v!r}")
    for name, v in (("approach", road.approach_length), ("zone", road.zone_length), ("exit", road.exit_length)):
        if not (v >= 10 and math.isfinite(v)):
            raise LaneDropError(f"the {name} must be at least 10 m long, got {v!r}")
    if not (road.taper_length >= 0 and math.isfinite(road.taper_length)):
        raise LaneDropError(f"--taper must be a length >= 0 (m), got {road.taper_length!r}")


def _num(v: float) -> str:
    text = f"{float(v):.10g}"
    return text if "." in text or "e" in text else text + ".0"


def nodes_xml(road: LaneDropRoad) -> str:
    """The nodes: one at each end of each part, along the x axis."""
    xs = [0.0]
    for *_, length in road.edges():
        xs.append(xs[-1] + length)
    lines = [f"<!-- A lane drop {road.lanes_before} -> {road.lanes_in} lanes along the x axis, x in metres "
             "(sumo-platoon init with a lane drop). -->", "<nodes>"]
    lines += [f'  <node id="n{k}" x="{_num(x)}" y="0"/>' for k, x in enumerate(xs)]
    return "\n".join(lines + ["</nodes>"]) + "\n"


def edges_xml(road: LaneDropRoad) -> str:
    """The edges: approach, taper (the closed lanes end at its end), zone, exit."""
    lines = [f"<!-- {road.lanes_before} lanes at {_num(road.speed_before)} m/s; the work zone's signs at the taper "
             f"({_num(road.speed_in)} m/s), whose {road.lanes_before - road.lanes_in} rightmost lane(s) end at its "
             f"end; {road.lanes_in} lane(s) through the zone; {road.lanes_out} after it. -->", "<edges>"]
    for k, (eid, lanes, speed, _) in enumerate(road.edges()):
        lines.append(f'  <edge id="{eid}" from="n{k}" to="n{k + 1}" numLanes="{lanes}" speed="{_num(speed)}"/>')
    return "\n".join(lines + ["</edges>"]) + "\n"


def study_toml(road: LaneDropRoad, command: str = "") -> str:
    """A capacity study of the road: a demand that rises above the closure's capacity, human drivers, SUMO's
    CACC and ACC at shares 0 to 1."""
    per_lane = 2600.0   # veh/h per open lane: above the capacities SUMO's models give there, so that a queue forms
    peak = round(per_lane * road.lanes_in / 100.0) * 100.0
    low = round(0.4 * peak / 100.0) * 100.0
    head = [f"# A capacity study of a lane drop {road.lanes_before} -> {road.lanes_in}.",
            f"# Written by: {command}" if command else "# Written by sumo-platoon init --lane-drop.",
            f"# Run it:     sumo-platoon capacity {STUDY_FILE} --out capacity", ""]
    body = f"""[base]
nodes = "{NODES_FILE}"
edges = "{EDGES_FILE}"

[demand]
# veh/h over all lanes, linear between the times [s]: it rises above the closure's capacity and stays there
times = [0.0, 900.0, 2700.0, 3000.0]
flows = [{_num(low)}, {_num(peak)}, {_num(peak)}, {_num(low)}]

[study]
controllers = ["human", "cacc", "acc", "paper"]
shares = [0.0, 0.25, 0.5, 0.75, 1.0]
seeds = 5
"""
    return "\n".join(head) + body


def lane_drop_files(road: LaneDropRoad, command: str = "") -> dict[str, str]:
    """File name -> text: the road's nodes and edges and a capacity study of it."""
    check_road(road)
    return {NODES_FILE: nodes_xml(road), EDGES_FILE: edges_xml(road), STUDY_FILE: study_toml(road, command)}
