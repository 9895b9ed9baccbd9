"""Lane closures: the platoon leaves a closed lane as a whole, before the taper.

A lane that has no connection to the next route edge (a work zone lane
closed with ``disallow="all"``, a lane drop) ends the platoon's lane.  With
``[platoon] change_lanes = true`` :func:`~sumo_platoon.network.route_geometry`
plans a move to the nearest connected lane on that edge; :class:`LaneMove`
carries it out: once the leader is ``move_before`` metres before the end of
the edge, and as soon as the target lane is clear alongside the whole
platoon (no other vehicle within ``T*v`` ahead of the leader or behind the
last member), every member moves at the same step.  A lateral move at the same
instant keeps every spacing, so the platoon's errors do not change.  If the
lane never clears, the move is made when the leader is one step of travel plus
``T*v`` before the lane's end, and recorded as forced.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

from .network import RouteGeometry


@dataclass
class LaneMove:
    """One planned move of a whole platoon from ``from_lane`` to ``to_lane`` on route edge ``edge_index``."""

    edge_index: int
    from_lane: int
    to_lane: int
    trigger_x: float            # [m] leader's route position from which the move may start
    end_x: float                # [m] end of the edge (the closed lane ends here)
    time: float | None = None   # [s] when the members were asked to move
    leader_x: float | None = None
    waited_steps: int = 0       # steps spent waiting for a clear target lane
    forced: bool = False
    pending: set | None = None  # members not yet on the target lane

    @property
    def done(self) -> bool:
        return self.time is not None and not self.pending

    def update(self, platoon, time: float, live, x) -> None:
        """Called by the platoon every step before the law is computed."""
        if self.done or len(live) == 0:
            return
        kernel = platoon.kernel
        geometry: RouteGeometry = platoon.geometry
        if self.time is None:
            if x[0] < self.trigger_x:
                return
            y = kernel.read_motion(live)[1]
            margin = platoon.time_headway * y.max()
            last_call = x[0] >= self.end_x - margin - y[0] * platoon.step_length
            if not self.target_clear(kernel, geometry, live, x, margin) and not last_call:
                self.waited_steps += 1
                return
            self.forced = not self.target_clear(kernel, geometry, live, x, margin)
            self.time, self.leader_x = time, float(x[0])
            self.pending = set(live)
        # ask every member still before the closure's end and not yet on the target lane;
        # a one-step request, repeated, so nobody is held on that lane index after the edge
        edges, lanes = kernel.read_location(live)
        edge = geometry.edges[self.edge_index]
        moved = {v for v, e, ln, xi in zip(live, edges, lanes, x)
                 if (e == edge and ln == self.to_lane) or xi >= self.end_x}
        self.pending = {v for v in self.pending if v in set(live)} - moved
        # members on a junction lane are asked on the next edge
        ask = [v for v, e in zip(live, edges) if v in self.pending and not e.startswith(":")]
        if ask:
            kernel.change_lanes(ask, self.to_lane, platoon.step_length)

    def target_clear(self, kernel, geometry: RouteGeometry, live, x, margin: float) -> bool:
        """No other vehicle on the target lane from ``margin`` behind the last member to ``margin`` ahead of the leader."""
        lo = x[-1] - margin - 10.0
        hi = x[0] + margin
        members = set(live)
        k = self.edge_index
        for j in range(max(k - 1, 0), k + 1):
            try:
                ids, pos = kernel.lane_vehicles(f"{geometry.edges[j]}_{self.to_lane}")
            except kernel.errors:   # the edge before has no lane with that index
                continue
            xs = geometry.start[j] + pos
            if any(v not in members and lo <= xv <= hi for v, xv in zip(ids, xs)):
                return False
        return True

    def record(self) -> dict:
        """The move as a summary entry (``pending`` left out)."""
        r = asdict(self)
        r.pop("pending")
        return r


def plan_moves(geometry: RouteGeometry, move_before: float) -> list[LaneMove]:
    """A :class:`LaneMove` for every move the geometry plans, starting ``move_before`` [m] before the edge's end."""
    moves = []
    for k, a, b in geometry.moves:
        end = float(geometry.end[k])
        moves.append(LaneMove(k, a, b, max(end - move_before, float(geometry.start[k])), end))
    return moves
