"""A platoon's road: its lanes along the route and v_d on them, kept up to date while SUMO changes them.

Three watchers may change a road during a run, and each returns what it found:

- the :class:`~sumo_platoon.sumo.step.limits.LimitWatcher` a new v_d when a lane limit changed
  (variable speed signs, ``lane.setMaxSpeed``);
- the :class:`~sumo_platoon.sumo.step.closures.ClosureWatcher` a
  :class:`~sumo_platoon.sumo.step.closures.Replan` when SUMO closed or opened a lane;
- each planned :class:`~sumo_platoon.sumo.route.lane_moves.LaneMove` the lane-change requests to send.

:class:`Road` applies the first two to itself and hands the requests on; the fleet sends them with its
speed commands.
"""
from __future__ import annotations

from ...control.profile import BlendedProfile, ProfileError, SpeedProfile
from ..kernel import SumoError
from ..route.network import RouteGeometry


class Road:
    """The lanes a platoon drives (``geometry``), v_d on them (``profile``) and what may change them.

    Parameters
    ----------
    geometry : RouteGeometry
        The platoon's lanes along its route.
    profile : SpeedProfile
        v_d(x) on those lanes.
    time_headway : float
        T [s] (a rebuilt v_d must keep M < 1/T).
    limits : LimitWatcher, optional
        Rebuilds v_d when a lane limit of the route changes.
    limit_change_time : float
        [s] over which v_d moves from the old to the rebuilt profile (0: at once).
    lane_moves : sequence of LaneMove
        Planned moves of the whole platoon off a closed lane.
    closures : ClosureWatcher, optional
        Plans the lanes again when SUMO closes one during the run.
    route_length : float, optional
        [m] the route's end, when there is no geometry (a road known only by its v_d).
    """

    def __init__(self, geometry: RouteGeometry | None, profile: SpeedProfile, time_headway: float, *, limits=None,
                 limit_change_time: float = 0.0, lane_moves=(), closures=None, route_length: float | None = None):
        self.geometry = geometry
        self.route_length = float(route_length) if route_length is not None else geometry.length
        self.profile = profile
        self.time_headway = float(time_headway)
        self.limits = limits
        self.limit_change_time = float(limit_change_time)
        self.lane_moves = list(lane_moves)
        self.closures = closures

    @property
    def length(self) -> float:
        """[m] the route's end: a member that vanishes earlier is lost, not arrived."""
        return self.geometry.length if self.geometry is not None else self.route_length

    @property
    def blending(self) -> bool:
        """True while v_d moves in time from an old profile to a rebuilt one."""
        return isinstance(self.profile, BlendedProfile)

    @property
    def watches(self) -> bool:
        """True if something may change this road during the run (then the fleet asks it every step)."""
        return self.closures is not None or bool(self.lane_moves)

    def watch_limits(self, time: float, limits) -> bool:
        """Take the limits of the road's lanes polled now; True if v_d changed (rebuilt, or a blend moved on)."""
        if self.limits is None:
            return False
        try:
            new = self.limits.update(time, limits)
        except ProfileError as exc:
            raise SumoError(str(exc)) from None
        changed = new is not None
        if changed:
            if self.limit_change_time > 0:
                old = self.profile.frozen() if self.blending else self.profile
                self.profile = BlendedProfile(old, new, time, self.limit_change_time)
            else:
                self.profile = new
        if self.blending and self.profile.at(time):
            self.profile = self.profile.new
            changed = True
        return changed

    def follow(self, kernel, time: float, ids, x, y, lengths, step_length: float, last) -> tuple[bool, list]:
        """What SUMO's closures and the planned lane moves ask of the platoon now, before its law is computed.

        ``ids``, ``x``, ``y``, ``lengths``: the members, leader first; ``last``: their (x, speed) at the last
        step, or None.  Returns whether the road changed (new lanes and v_d) and the lane-change requests.
        """
        replanned = False
        if self.closures is not None and len(ids):
            last_x, last_speed = last if last is not None else (None, None)
            plan = self.closures.update(kernel, time, self, ids[0], last_x, last_speed, step_length)
            if plan is not None:
                self.geometry, self.lane_moves, self.profile = plan.geometry, plan.lane_moves, plan.profile
                if self.limits is not None:
                    self.limits.follow(time, plan.geometry, plan.limits, plan.profile)
                replanned = True
        requests = []
        for move in self.lane_moves:
            requests += move.update(kernel, time, self.geometry, ids, x, y, lengths, self.time_headway, step_length)
        return replanned, requests

    def records(self) -> tuple[list, list, list]:
        """Limit changes, rebuilt profiles and SUMO's lane closures seen so far."""
        w = self.limits
        return (list(w.changes) if w else [], list(w.rebuilt) if w else [],
                list(self.closures.records) if self.closures is not None else [])
