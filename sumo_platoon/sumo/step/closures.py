"""SUMO's own lane closures during a run: a rerouter's ``closingLaneReroute`` and ``lane.setDisallowed``.

Both change a lane's permissions while the run goes: ``lane.getDisallowed`` then lists the
platoon's vehicle class.  The network's connections stay as they were, but SUMO drives no
vehicle into a lane that forbids it; a member that cannot leave its lane before stops at the
lane's end (measured: an emergency stop at the end of the edge before).  So a platoon that may
change lanes (``[platoon] change_lanes = true``) has a :class:`ClosureWatcher`: every step it
reads the permissions of the lanes the platoon will drive and of the lanes its planned moves
lead to; when one closes (or opens again) it plans the platoon's lanes again with every closed
lane of the route left out (:func:`~sumo_platoon.sumo.route.network.route_geometry` with ``closed``),
so the whole platoon moves off, on the edge before the closed lane, exactly as it leaves a lane
that ends (:class:`~sumo_platoon.sumo.route.lane_moves.LaneMove`).  v_d is rebuilt for the new lanes.

Each change is recorded (:class:`LaneClosure`), with whether the leader could still stop before
the end of the lane it has to leave: a closure announced too late for that is not a move in time.
"""
from __future__ import annotations

from dataclasses import dataclass

from ...control.profile import ProfileError, SpeedProfile
from ..kernel import SumoError
from ..route.network import Network, NetworkError, RouteGeometry, route_geometry
from ..route.lane_moves import LaneMove, check_can_stop, plan_moves


@dataclass
class LaneClosure:
    """A lane of the platoon's route that SUMO closed (or opened again) for the platoon's vehicle class."""

    time: float                 # [s]
    lane: str
    closed: bool                # True: closed now; False: opened again
    replanned: bool             # the platoon's lanes changed (False: the closure is not on them)
    move_edges: list            # route edges on which the platoon will move as a whole
    in_time: bool               # the leader can still stop before each new move's lane end at move_decel
    note: str = ""


@dataclass
class Replan:
    """A platoon's road planned again around SUMO's closed lanes: what its road takes over."""

    geometry: RouteGeometry
    lane_moves: list[LaneMove]   # the moves already started, then the new ones
    profile: SpeedProfile        # v_d on the new lanes
    limits: list                 # [m/s] the limits of the new lanes now (for the limit watcher)


class ClosureWatcher:
    """Watches the permissions of a platoon's lanes and plans its lanes again when SUMO closes one.

    Parameters
    ----------
    net : Network
        The network the route lies on.
    edges : list of str
        The platoon's route.
    lane : int
        Its lane index on the route's first edge.
    move_before, move_decel, ramp_length, time_headway
        As the ``[platoon]`` and ``[profile]`` keys: for the planned moves and the rebuilt v_d.
    """

    def __init__(self, net: Network, edges, lane: int, move_before: float, move_decel: float, ramp_length: float,
                 time_headway: float):
        self.net = net
        self.edges = list(edges)
        self.lane = int(lane)
        self.move_before, self.move_decel = float(move_before), float(move_decel)
        self.ramp_length, self.time_headway = float(ramp_length), float(time_headway)
        self.vclass: str | None = None
        self.closed: frozenset = frozenset()
        self.records: list[LaneClosure] = []
        self._watched: list[str] = []
        self._seen: list | None = None
        self._route_lanes = [ln.id for e in self.edges for ln in net.lanes[e]]

    def watch(self, geometry: RouteGeometry) -> None:
        """Poll, from now on, the lanes of ``geometry`` and the first lane of each move's target."""
        self._watched = list(dict.fromkeys(geometry.lane_ids + [lanes[0][0] for lanes in geometry.move_lanes]))
        self._seen = None

    def update(self, kernel, time: float, road, first_member: str, last_x, last_speed,
               step_length: float) -> "Replan | None":
        """Called every step before the lane moves: the road planned again if a watched lane changed (else None).

        ``road`` is the platoon's :class:`~sumo_platoon.sumo.step.road.Road` (its geometry, lane moves and
        limit watcher are read, not changed); ``first_member`` the id of its first member; ``last_x``,
        ``last_speed`` the members' route positions [m] and speeds [m/s] at the last step (None before the first).
        """
        if self.vclass is None:
            self.vclass = kernel.vehicle_classes([first_member])[0]
            # what the network itself forbids is in the planned lanes already
            self.closed = frozenset(ln.id for e in self.edges for ln in self.net.lanes[e] if ln.forbids(self.vclass))
            self.watch(road.geometry)
        seen = kernel.disallowed(self._watched)
        if seen == self._seen:
            return None
        self._seen = seen
        closed = frozenset(lane for lane, d in zip(self._route_lanes, kernel.disallowed(self._route_lanes))
                           if self.vclass in d)
        if closed == self.closed:
            return None
        changed = sorted(closed ^ self.closed)
        self.closed = closed
        return self.replan(kernel, time, changed, road, last_x, last_speed, step_length)

    def replan(self, kernel, time: float, changed: list[str], road, last_x, last_speed,
               step_length: float) -> "Replan | None":
        """The platoon's lanes with every closed lane left out, its moves and v_d (None: nothing to change)."""
        try:
            geometry = route_geometry(self.net, self.edges, self.lane, True, closed=self.closed)
        except NetworkError as exc:
            self._record(time, changed, False, [], False, f"cannot avoid the closure: {exc}")
            return None
        old = road.geometry
        if geometry.lane_ids == old.lane_ids and geometry.moves == old.moves:
            self._record(time, changed, False, [], True, "the platoon's lanes stay open")
            self.watch(geometry)
            self._seen = kernel.disallowed(self._watched)
            return None
        started = [m for m in road.lane_moves if m.time is not None]
        new = [m for m in plan_moves(geometry, self.move_before, self.move_decel)
               if m.edge_index not in {s.edge_index for s in started}]
        late = check_can_stop(new, last_x, last_speed, step_length) if last_x is not None else []
        limits = kernel.lane_limits(geometry.lane_ids)
        profile = self.profile_for(time, geometry, limits)
        self.watch(geometry)
        self._seen = kernel.disallowed(self._watched)
        self._record(time, changed, True, [geometry.edges[m.edge_index] for m in new], not late,
                     late[0] if late else "")
        return Replan(geometry, started + new, profile, limits)

    def profile_for(self, time: float, geometry: RouteGeometry, limits) -> SpeedProfile:
        """v_d on the new lanes (their limits now)."""
        try:
            profile = SpeedProfile.from_limits(geometry.start, geometry.end, limits, self.ramp_length)
            profile.check_theorem(self.time_headway)
        except ProfileError as exc:
            raise SumoError(f"at t = {time:.2f} s a lane closure moved the platoon to lanes whose limits "
                            f"break the theorem: {exc}") from None
        return profile

    def _record(self, time, changed, replanned, move_edges, in_time, note) -> None:
        for lane in changed:
            self.records.append(LaneClosure(float(time), lane, lane in self.closed, replanned, move_edges,
                                            in_time, note))
