"""SUMO's own lane closures during a run: a rerouter's ``closingLaneReroute`` and ``lane.setDisallowed``.

Both change a lane's permissions while the run goes: ``lane.getDisallowed`` then lists the
platoon's vehicle class.  The network's connections stay as they were, but SUMO drives no
vehicle into a lane that forbids it; a member that cannot leave its lane before stops at the
lane's end (measured: an emergency stop at the end of the edge before).  So a platoon that may
change lanes (``[platoon] change_lanes = true``) has a :class:`ClosureWatcher`: every step it
reads the permissions of the lanes the platoon will drive and of the lanes its planned moves
lead to; when one closes (or opens again) it plans the platoon's lanes again with every closed
lane of the route left out (:func:`~sumo_platoon.sumo.network.route_geometry` with ``closed``),
so the whole platoon moves off, on the edge before the closed lane, exactly as it leaves a lane
that ends (:class:`~sumo_platoon.sumo.closure.LaneMove`).  v_d is rebuilt for the new lanes.

Each change is recorded (:class:`LaneClosure`), with whether the leader could still stop before
the end of the lane it has to leave: a closure announced too late for that is not a move in time.
"""
from __future__ import annotations

from dataclasses import dataclass

from ..control.profile import ProfileError, SpeedProfile
from .closure import check_can_stop, plan_moves
from .kernel import SumoError
from .network import Network, NetworkError, RouteGeometry, route_geometry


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

    def update(self, platoon, time: float) -> None:
        """Called by the platoon every step before its lane moves: replan if a watched lane changed."""
        kernel = platoon.kernel
        if self.vclass is None:
            if not len(platoon.members):
                return
            self.vclass = kernel.vehicle_classes(list(platoon.members[:1]))[0]
            # what the network itself forbids is in the planned lanes already
            self.closed = frozenset(ln.id for e in self.edges for ln in self.net.lanes[e] if ln.forbids(self.vclass))
            self.watch(platoon.geometry)
        seen = kernel.disallowed(self._watched)
        if seen == self._seen:
            return
        self._seen = seen
        closed = frozenset(lane for lane, d in zip(self._route_lanes, kernel.disallowed(self._route_lanes))
                           if self.vclass in d)
        if closed == self.closed:
            return
        changed = sorted(closed ^ self.closed)
        self.closed = closed
        self.replan(platoon, time, changed)

    def replan(self, platoon, time: float, changed: list[str]) -> None:
        """The platoon's lanes with every closed lane left out; its moves and v_d follow."""
        try:
            geometry = route_geometry(self.net, self.edges, self.lane, True, closed=self.closed)
        except NetworkError as exc:
            self._record(time, changed, False, [], False, f"cannot avoid the closure: {exc}")
            return
        old = platoon.geometry
        if geometry.lane_ids == old.lane_ids and geometry.moves == old.moves:
            self._record(time, changed, False, [], True, "the platoon's lanes stay open")
            self.watch(geometry)
            self._seen = platoon.kernel.disallowed(self._watched)
            return
        started = [m for m in platoon.lane_moves if m.time is not None]
        new = [m for m in plan_moves(geometry, self.move_before, self.move_decel)
               if m.edge_index not in {s.edge_index for s in started}]
        st = platoon.last_state
        late = check_can_stop(new, st.x, st.speed, platoon.step_length) if st is not None else []
        platoon.geometry = geometry
        platoon.lane_moves = started + new
        platoon.profile = self.profile_for(platoon, time, geometry)
        self.watch(geometry)
        self._seen = platoon.kernel.disallowed(self._watched)
        self._record(time, changed, True, [geometry.edges[m.edge_index] for m in new], not late,
                     late[0] if late else "")

    def profile_for(self, platoon, time: float, geometry: RouteGeometry) -> SpeedProfile:
        """v_d on the new lanes (their limits now); the limit watcher follows the new lanes from here."""
        limits = platoon.kernel.lane_limits(geometry.lane_ids)
        try:
            profile = SpeedProfile.from_limits(geometry.start, geometry.end, limits, self.ramp_length)
            profile.check_theorem(self.time_headway)
        except ProfileError as exc:
            raise SumoError(f"at t = {time:.2f} s a lane closure moved the platoon to lanes whose limits "
                            f"break the theorem: {exc}") from None
        if platoon.limits is not None:
            platoon.limits.follow(time, geometry, limits, profile)
        return profile

    def _record(self, time, changed, replanned, move_edges, in_time, note) -> None:
        for lane in changed:
            self.records.append(LaneClosure(float(time), lane, lane in self.closed, replanned, move_edges,
                                            in_time, note))
