"""Speed limits that change during a run: variable speed signs and ``lane.setMaxSpeed``.

v_d(x) is built from the limits of the platoon's lanes.  When SUMO changes
one of them (a VSS step from the scenario's additional files, or anybody's
``lane.setMaxSpeed``), :class:`LimitWatcher` sees it on its next poll and
rebuilds v_d with the same ramp rule, so the new profile is Lipschitz with
M = (largest limit change) / ramp_length again.  v_d becomes piecewise
constant in time: each change starts the theorem afresh from the state the
platoon is in at that moment (see README, "Speed limits that change").

:func:`read_speed_signs` parses ``<variableSpeedSign>`` elements so that a
scenario can be checked before SUMO starts (pure, no SUMO import).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .network import RouteGeometry
from .profile import ProfileError, SpeedProfile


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


@dataclass
class LimitChange:
    time: float          # [s]
    lane: str
    old: float           # [m/s]
    new: float           # [m/s]
    lipschitz: float     # M of the rebuilt profile [1/s]


class LimitWatcher:
    """Rebuilds v_d when a lane limit along the platoon's route changes.

    Parameters
    ----------
    geometry : RouteGeometry
        The platoon's lanes (``lane_ids``) and where they lie on the route.
    ramp_length : float
        [m], as for the initial profile.
    time_headway : float
        T [s]: a rebuilt profile must keep M < 1/T.
    limits : array_like, optional
        The limits the current profile was built from (default: the network's).
    """

    def __init__(self, geometry: RouteGeometry, ramp_length: float, time_headway: float, limits=None):
        self.geometry = geometry
        self.ramp_length = float(ramp_length)
        self.time_headway = float(time_headway)
        self.limits = np.array(geometry.speed_limit if limits is None else limits, dtype=float)
        self.changes: list[LimitChange] = []
        self.rebuilt: list[tuple[float, SpeedProfile]] = []   # (time [s], the profile built then)

    def profile_for(self, limits) -> SpeedProfile:
        g = self.geometry
        profile = SpeedProfile.from_limits(g.start, g.end, limits, self.ramp_length)
        profile.check_theorem(self.time_headway)
        return profile

    def update(self, time: float, limits) -> SpeedProfile | None:
        """The new profile if ``limits`` differ from the last ones, else None.

        Raises :class:`ProfileError` if the new limits break M < 1/T.
        """
        limits = np.asarray(limits, dtype=float)
        changed = np.flatnonzero(limits != self.limits)
        if changed.size == 0:
            return None
        try:
            profile = self.profile_for(limits)
        except ProfileError as exc:
            lanes = ", ".join(self.geometry.lane_ids[k] for k in changed)
            raise ProfileError(f"at t = {time:.2f} s the limit of lane(s) {lanes} changed: {exc}") from None
        for k in changed:
            self.changes.append(LimitChange(time, self.geometry.lane_ids[k], float(self.limits[k]),
                                            float(limits[k]), profile.lipschitz))
        self.limits = limits.copy()
        self.rebuilt.append((float(time), profile))
        return profile


class BlendedProfile:
    """v_d(x, t) moving from one profile to another over ``duration`` [s] from ``t0`` [s].

    v_d = (1 - w) * old(x) + w * new(x) with w = (t - t0)/duration clipped to
    [0, 1].  A convex mix of two functions with slope at most M has slope at
    most M: the ramp rule holds at every instant.  ``time_derivative`` is
    dv_d/dt [m/s^2], for the feedforward that keeps e1' = -e1 while v_d moves.
    """

    def __init__(self, old, new: SpeedProfile, t0: float, duration: float):
        self.old, self.new = old, new
        self.t0, self.duration = float(t0), float(duration)
        self.w = 0.0
        self.held = False

    def at(self, time: float) -> bool:
        """Set the time; True once the blend has reached the new profile."""
        if self.held:
            return False
        self.w = min(max((time - self.t0) / self.duration, 0.0), 1.0)
        return self.w >= 1.0

    def __call__(self, x):
        return (1.0 - self.w) * self.old(x) + self.w * self.new(x)

    def derivative(self, x):
        return (1.0 - self.w) * self.old.derivative(x) + self.w * self.new.derivative(x)

    def time_derivative(self, x):
        if self.held or self.w >= 1.0:
            return np.zeros_like(np.asarray(x, dtype=float))
        return (self.new(x) - self.old(x)) / self.duration

    def frozen(self) -> "BlendedProfile":
        """This blend held at its current w (the start of a newer blend)."""
        f = BlendedProfile(self.old, self.new, self.t0, self.duration)
        f.w, f.held = self.w, True
        return f

    @property
    def lipschitz(self) -> float:
        return max(self.old.lipschitz, self.new.lipschitz)

    @property
    def v_min(self) -> float:
        return min(self.old.v_min, self.new.v_min)
