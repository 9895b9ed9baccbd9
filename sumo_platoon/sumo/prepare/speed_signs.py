"""Variable speed signs in a scenario's additional files, checked before SUMO starts.

``[traffic] routes`` are ordinary SUMO route files (vehicles, flows, any SUMO
car-following model): SUMO drives them; the platoon controller never touches
them.  ``[traffic] additional`` are SUMO additional files (variable speed
signs, detectors, rerouters...).  :func:`read_speed_signs` parses their
``<variableSpeedSign>`` elements (no SUMO needed) so that a scenario can be
checked against the network and the platoon's route before SUMO starts
(:func:`check_additional`).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..route.network import Network


@dataclass
class SpeedSign:
    """One ``<variableSpeedSign>``: its lanes and its (time [s], speed [m/s]) steps."""

    id: str
    lanes: list[str]
    steps: list[tuple[float, float]] = field(default_factory=list)
    source: str = ""


def read_speed_signs(path: Path) -> list[SpeedSign]:
    """Every variable speed sign of an additional file."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise ValueError(f"{path}: not a readable SUMO additional file ({exc})") from None
    signs = []
    for el in root.iter("variableSpeedSign"):
        steps = []
        for st in el.iter("step"):
            speed = st.get("speed")
            # speed -1 (or none) restores the lane's own limit
            steps.append((float(st.get("time", 0)), float(speed) if speed not in (None, "") else -1.0))
        signs.append(SpeedSign(el.get("id", "?"), el.get("lanes", "").split(), steps, str(path)))
    return signs


def check_speed_signs(signs: list[SpeedSign], route_edges: list[str], known_lanes: set[str]) -> list[str]:
    """Problems with signs that cannot act on the route: unknown lanes, lanes off the route."""
    problems = []
    on_route = set(route_edges)
    for s in signs:
        for lane in s.lanes:
            if lane not in known_lanes:
                problems.append(f"{s.source}: variableSpeedSign '{s.id}': lane '{lane}' is not in the network")
            elif lane.rsplit("_", 1)[0] not in on_route:
                problems.append(f"{s.source}: variableSpeedSign '{s.id}': lane '{lane}' is off the platoon's "
                                f"route (route edges: {', '.join(route_edges)})")
    return problems


def check_additional(additional_files, net: Network, route_edges) -> list[str]:
    """Problems with the speed signs of the additional files: unreadable files, unknown lanes, lanes off the route."""
    known = {ln.id for lanes in net.lanes.values() for ln in lanes}
    try:
        signs = [s for path in additional_files for s in read_speed_signs(Path(path))]
    except ValueError as exc:
        return [f"[traffic].additional: {exc}"]
    return [f"[traffic].additional: {p}" for p in check_speed_signs(signs, list(route_edges), known)]


def limits_at(signs: list[SpeedSign], lane_ids, limits, time: float):
    """The limits [m/s] of ``lane_ids`` at ``time`` [s]: ``limits`` (the network's) where a sign shows nothing yet.

    A sign's step at or before ``time`` holds (its last one; speed -1 gives the lane its own limit
    back), so a work zone signed from the start is part of the initial v_d, not a change at the
    first step.
    """
    out = np.array(limits, dtype=float)
    index = {lane: k for k, lane in enumerate(lane_ids)}
    for sign in signs:
        shown = [speed for t, speed in sorted(sign.steps) if t <= time]
        if not shown:
            continue
        for lane in sign.lanes:
            if lane in index:
                out[index[lane]] = shown[-1] if shown[-1] >= 0 else limits[index[lane]]
    return out


def _steps_on(signs: list[SpeedSign], lane_ids: list[str]):
    """(time [s], route edge index, speed [m/s] or -1 for "back to the network's limit") of every sign step
    on one of ``lane_ids``, in time order."""
    where = {lane: k for k, lane in enumerate(lane_ids)}
    out = [(t, where[lane], v, s) for s in signs for t, v in s.steps for lane in s.lanes if lane in where]
    return sorted(out, key=lambda step: step[0])


def check_sign_profiles(signs: list[SpeedSign], platoons, ramp_length: float, begin: float = 0.0) -> list[str]:
    """Problems of the v_d(x) the signs' steps after ``begin`` [s] will make on each platoon's lanes,
    found before SUMO starts.

    A step to speed 0 (v_d must stay > 0) or a step that makes the rebuilt
    profile too steep (M >= 1/T) would stop the run midway; here it is a
    mistake in the scenario.  The platoons' limits are those at ``begin``
    (a step back to the lane's own limit, speed -1, is taken as back to them).
    """
    from ...control.profile import ProfileError, SpeedProfile

    problems = []
    for pp in platoons:
        g = pp.geometry
        limits = np.array(g.speed_limit, dtype=float)
        for t, k, v, sign in _steps_on(signs, list(g.lane_ids)):
            if t <= begin:
                continue   # part of the initial v_d already
            if 0 <= v < 1e-9 or not np.isfinite(v):
                problems.append(f"[traffic].additional: {sign.source}: variableSpeedSign '{sign.id}' steps lane "
                                f"'{g.lane_ids[k]}' of the platoon's route to speed {v:g} at t = {t:g} s: "
                                "a speed limit on the route must stay > 0 (v_d > 0)")
                break
            limits[k] = v if v > 0 else g.speed_limit[k]
            try:
                SpeedProfile.from_limits(g.start, g.end, limits, ramp_length).check_theorem(pp.config.time_headway)
            except ProfileError as exc:
                problems.append(f"[traffic].additional: {sign.source}: variableSpeedSign '{sign.id}' at t = {t:g} s "
                                f"(lane '{g.lane_ids[k]}' to {v:g} m/s): {exc}")
                break
    return problems


def top_sign_speed(signs: list[SpeedSign], lane_ids) -> float:
    """The highest speed [m/s] a sign sets on ``lane_ids`` (0 without signs)."""
    return max([v for _, _, v, _ in _steps_on(signs, list(lane_ids)) if np.isfinite(v)], default=0.0)
