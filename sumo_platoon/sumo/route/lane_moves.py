"""Lane closures: the platoon leaves a closed lane as a whole, before the taper, safely.

A lane that has no connection to the next route edge (a work zone lane
closed with ``disallow="all"``, a lane drop) ends the platoon's lane.  With
``[platoon] change_lanes = true`` :func:`~sumo_platoon.sumo.route.network.route_geometry`
plans a move to the nearest connected lane on that edge; :class:`LaneMove`
carries it out:

* once the leader is ``move_before`` metres before the end of the edge, every
  step it checks whether the target lane has a gap for the whole platoon: no
  other vehicle alongside it, and each neighbour (the first vehicle ahead of
  the leader, the first behind the last member) at a distance from which the
  one behind can stop behind the one ahead if both brake at ``move_decel``
  (one step of reaction, at least ``MIN_GAP`` metres left); the vehicle ahead
  also at least ``T*v`` ahead of the leader (front to front), so that the
  leader does not start out on the spacing branch behind it;
* as soon as it has one, every member on that edge moves at the same step (a
  lateral move at one instant keeps every spacing, so the platoon's errors do
  not jump); members still on an edge before move when they reach it;
* until then no member may be faster than the speed from which it stops,
  braking at ``move_decel``, ``MIN_GAP`` metres before the closed lane's end
  (the leader) or behind the stopped members ahead of it (the others).
  Far away that cap does nothing; near the end it slows the platoon down (the
  traffic of the target lane passes it and a gap comes by), at worst to a
  stop at the end of the lane, where it waits.  A move is never forced into
  a lane that has no gap.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from ...control.safety import cap_speeds, stopping_speed
from .network import RouteGeometry

#: [m] bumper gap left at a stop before the lane's end, and the least gap accepted in the target lane
MIN_GAP = 2.0
#: [m] how far behind the platoon's rear and ahead of its leader the target lane is searched
#: (within the lanes :func:`~sumo_platoon.sumo.route.network.route_geometry` found, 300 m upstream of the
#: edge): a car at 50 m/s (180 km/h) stops in 278 m at 4.5 m/s^2
LOOK_BEHIND = 300.0
LOOK_AHEAD = 300.0


@dataclass
class LaneMove:
    """One planned move of a whole platoon from ``from_lane`` to ``to_lane`` on route edge ``edge_index``."""

    edge_index: int
    from_lane: int
    to_lane: int
    trigger_x: float            # [m] leader's route position from which the move may start
    end_x: float                # [m] end of the edge (the closed lane ends here)
    move_decel: float           # [m/s^2] braking used to wait for a gap and assumed in the gap check
    time: float | None = None   # [s] when the members were asked to move
    leader_x: float | None = None
    leader_speed: float | None = None   # [m/s] at the move
    waited_steps: int = 0       # steps spent waiting for a gap in the target lane
    slowed_steps: int = 0       # member-steps where the stop-before-the-end cap lowered a command
    min_speed: float | None = None      # [m/s] lowest member speed between the trigger and the move
    forced: bool = False        # always False: a move waits for a gap (kept for the summary's schema)
    pending: set | None = None  # members not yet on the target lane
    lanes: list = field(default_factory=list)   # (lane id, route position of its start [m]) of the target lane

    @property
    def done(self) -> bool:
        return self.time is not None and not self.pending

    def update(self, kernel, time: float, geometry: RouteGeometry, live, x, y, lengths, time_headway: float,
               step_length: float) -> list:
        """Called every step before the law is computed; returns the lane-change requests to send.

        ``live``: the members' ids (leader first), ``x``, ``y``: their route positions [m] and speeds [m/s],
        ``lengths``: their lengths [m].  A request is ``(ids, lane index, duration [s])``.
        """
        if self.done or len(live) == 0:
            return []
        if self.time is None:
            if x[0] < self.trigger_x:
                return []
            lowest = float(y.min())
            self.min_speed = lowest if self.min_speed is None else min(self.min_speed, lowest)
            if not self.gap_in_target_lane(kernel, live, x, y, lengths, time_headway, step_length):
                self.waited_steps += 1
                return []
            self.time, self.leader_x, self.leader_speed = time, float(x[0]), float(y[0])
            self.pending = set(live)
        # ask every member still before the closure's end and not yet on the target lane;
        # a one-step request, repeated, so nobody is held on that lane index after the edge
        edges, lanes = kernel.read_location(live)
        edge = geometry.edges[self.edge_index]
        moved = {v for v, e, ln, xi in zip(live, edges, lanes, x)
                 if (e == edge and ln == self.to_lane) or xi >= self.end_x}
        self.pending = {v for v in self.pending if v in set(live)} - moved
        # members behind, on an edge before (or a junction lane), are asked when they reach this edge,
        # whose lane index is the one meant; until then the stop-before-the-end cap holds them
        ask = [v for v, e in zip(live, edges) if v in self.pending and e == edge]
        return [(ask, self.to_lane, step_length)] if ask else []

    def target_lane_traffic(self, kernel, members, lo: float, hi: float) -> tuple[list, np.ndarray]:
        """Other vehicles on the target lane between route positions ``lo`` and ``hi`` [m]: ids, positions.

        The target lane is every lane in ``lanes``: this edge's, those that lead
        into it (on the route or merging into it) and the one it leads to.
        """
        ids, xs = [], []
        for lane_id, x0 in self.lanes:
            found, pos = kernel.lane_vehicles(lane_id)
            for v, p in zip(found, pos.tolist()):
                if v not in members and lo <= x0 + p <= hi:
                    ids.append(v)
                    xs.append(x0 + p)
        return ids, np.array(xs, dtype=float)

    def gap_in_target_lane(self, kernel, live, x, y, lengths, time_headway: float, dt: float) -> bool:
        """True if the whole platoon fits into the target lane now (see the module's docstring)."""
        b = self.move_decel
        length_last = float(lengths[-1])
        front, rear = float(x[0]), float(x[-1]) - length_last
        others, xo = self.target_lane_traffic(kernel, set(live), rear - LOOK_BEHIND, front + LOOK_AHEAD)
        if not others:
            return True
        length_o = kernel.lengths(others)
        speed_o = kernel.speeds(others)
        if np.any((xo > rear) & (xo - length_o < front)):   # somebody alongside the platoon
            return False
        ahead = xo >= front
        if ahead.any():
            j = int(np.argmin(np.where(ahead, xo, np.inf)))
            gap = xo[j] - length_o[j] - front
            if gap < MIN_GAP or y[0] > stopping_speed(gap - MIN_GAP, speed_o[j], b, dt):
                return False
            if xo[j] - front < time_headway * y[0]:
                # the leader would start behind it with e2 < 0, and the spacing branch
                # (e2 + v_ahead - v)/T would chase a faster car (+11 m/s^2 measured on a merge)
                return False
        behind = xo <= rear
        if behind.any():
            j = int(np.argmax(np.where(behind, xo, -np.inf)))
            gap = rear - xo[j]
            if gap < MIN_GAP or speed_o[j] > stopping_speed(gap - MIN_GAP, y[-1], b, dt):
                return False
        return True

    def limit(self, ids, x, speed, command, accel, lengths, step_length: float):
        """Until it has moved, no member before the lane's end faster than it can stop ``MIN_GAP`` before it.

        Returns the commands and accelerations, lowered where the cap acts, and how many it lowered.
        """
        if self.done:
            return command, accel, 0
        waiting = x < self.end_x
        if self.time is not None:   # the move has started: only members still on the closed lane
            waiting &= np.isin(ids, list(self.pending))
        if not waiting.any():
            return command, accel, 0
        # each member's stop: MIN_GAP before the end, or behind the stopped members ahead of it
        queue = np.concatenate(([0.0], np.cumsum(lengths[:-1] + MIN_GAP)))
        stop_x = self.end_x - MIN_GAP - queue
        safe = stopping_speed(stop_x - x, 0.0, self.move_decel, step_length)
        command, accel, slowed = cap_speeds(command, speed, accel, safe, step_length, where=waiting)
        self.slowed_steps += slowed
        return command, accel, slowed

    def record(self) -> dict:
        """The move as a summary entry (``pending`` and ``lanes`` left out)."""
        r = asdict(self)
        r.pop("pending")
        r.pop("lanes")
        return r


def check_can_stop(moves: list[LaneMove], x0, y0, step_length: float) -> list[str]:
    """Problems of an initial state whose members could not stop before a closed lane's end at ``move_decel``."""
    problems = []
    for m in moves:
        need = y0 ** 2 / (2 * m.move_decel) + y0 * step_length + MIN_GAP
        short = (x0 < m.end_x) & (m.end_x - x0 < need)
        if short.any():
            i = int(np.argmax(short))
            problems.append(f"vehicle {i + 1} starts {m.end_x - x0[i]:.1f} m before the end of the closed lane "
                            f"{m.from_lane} (x = {m.end_x:.1f} m) at {y0[i]:.2f} m/s: it needs {need[i]:.1f} m "
                            f"to stop there at move_decel = {m.move_decel:g} m/s^2 if no gap comes; start "
                            f"the platoon farther back or raise move_decel")
    return problems


def plan_moves(geometry: RouteGeometry, move_before: float, move_decel: float) -> list[LaneMove]:
    """A :class:`LaneMove` for every move the geometry plans, starting ``move_before`` [m] before the edge's end."""
    moves = []
    for (k, a, b), lanes in zip(geometry.moves, geometry.move_lanes):
        end = float(geometry.end[k])
        moves.append(LaneMove(k, a, b, max(end - move_before, float(geometry.start[k])), end, float(move_decel),
                              lanes=[(lane, float(x0)) for lane, x0 in lanes]))
    return moves
