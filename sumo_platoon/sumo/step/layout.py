"""What the stages need of the platoons' blocks of rows: which stages act on which rows.

A :class:`Layout` is formed from the platoons that still have members driving, when members joined or
left, or a road changed.  :class:`~sumo_platoon.sumo.step.fleet.Fleet` steps over one layout at a time; the
automated vehicles' rows after the platoons' come and go without one.  Forming it is the only cost of a change of
members; a step over a layout costs the same however it was formed.
"""
from __future__ import annotations

import numpy as np

from .drivers import ChainPass


class Layout:
    """The platoons driving (``live``), their blocks of the fleet's rows, and the stage lists over them.

    Every list of (platoon, rows) pairs names the platoons a stage acts on, with their rows (a ``slice``) in
    the fleet's arrays: ``actuated`` (an actuator model), ``capping`` (the safety cap), ``moving`` (planned lane
    moves), ``observed`` (SUMO's model drives), ``committing`` (a driver with state per member), ``following`` (a road that watches closures
    or plans lane moves), ``radar`` (members that read SUMO's leader).  ``passes`` holds (pass, rows,
    platoons): consecutive platoons under the paper's law share one
    :class:`~sumo_platoon.sumo.step.drivers.ChainPass`.  ``profiles`` holds (profile, rows) for each set of
    platoons with the same v_d, ``limit_polls`` one poll of lane limits per set of lanes: [lanes, roads, the
    last limits read].  ``traffic``: the automated vehicles after the platoons' rows, or None.

    ``previous``: the layout this one replaces; its limit polls (and the limits they last read) are kept
    while the same platoons drive.
    """

    def __init__(self, rows, platoons, merge: bool, traffic=None, previous: Layout | None = None):
        self.merge = merge
        self.store = rows
        self.traffic = traffic
        self.fixed = rows.fixed
        self.live = [p for p in platoons if p.stop > p.start]
        self.limit_polls: list = previous.limit_polls if previous is not None else []
        self.polled_for: tuple = previous.polled_for if previous is not None else ()
        F = self.fixed
        self.bounds = np.array([p.start for p in self.live] + [F], dtype=np.int64)
        self.rows = [p.block for p in self.live]
        # the state's arrays of the platoons' rows (not changed afterwards: a log may keep them)
        self.ids = rows["ids"][:F].copy()
        self.index = rows["index"][:F].copy()
        self.number = rows["number"][:F].copy()
        self.commanded = all(p.driver.commands for p in self.live)
        self.number_span = self._span()
        pairs = list(zip(self.live, self.rows))
        self.actuated = [(p, r) for p, r in pairs if p.driver.actuator is not None]
        self.group_moves()
        self.observed = [(p, r) for p, r in pairs if not p.driver.commands]
        self.committing = [(p, r) for p, r in pairs if p.driver.keeps_state]
        self.following = [(p, r) for p, r in pairs if p.road.watches]
        self.radar = [(p, r) for p, r in pairs if p.driver.leader.sensor_range is not None]
        self.capping = [(p, r) for p, r in pairs if p.driver.commands and p.driver.safety_decel > 0]
        self.caps = bool(self.capping)   # some platoon's rows have the safety cap on
        self.length_ahead = self._lengths_ahead(rows)
        self.passes = self._passes()
        self.group_profiles()
        if self.polled_for != tuple(self.live):   # the polls depend on the platoons driving, not on their members
            self.group_limit_polls()
            self.polled_for = tuple(self.live)

    def _lengths_ahead(self, rows) -> np.ndarray:
        """The length [m] of the member ahead of each platoon row (0 at the leaders)."""
        length = rows["length"]
        ahead = np.empty(self.fixed)
        ahead[1:] = length[:self.fixed - 1]
        ahead[self.bounds[:-1]] = 0.0
        return ahead

    def _span(self):
        """Where the rows' statistics go: one slice while the fleet's numbers are consecutive."""
        if not self.number.size:
            return slice(0, 0)
        first, last = int(self.number[0]), int(self.number[-1])
        return slice(first - 1, last) if last - first + 1 == self.number.size else self.number - 1

    def _passes(self) -> list:
        """(pass, rows, platoons): consecutive chain platoons share one :class:`ChainPass`, the others their own."""
        live = self.live
        runs: list[list] = []
        for k, p in enumerate(live):
            if self.merge and p.driver.chain and runs and live[runs[-1][0]].driver.chain:
                runs[-1].append(k)
            else:
                runs.append([k])
        out = []
        for run in runs:
            first, last = run[0], run[-1]
            rows = slice(int(self.bounds[first]), int(self.bounds[last + 1]))
            platoons = [live[k] for k in run]
            if self.merge and platoons[0].driver.chain:
                leaders = self.bounds[run] - self.bounds[first]
                headways = {p.driver.time_headway for p in platoons}
                T = headways.pop() if len(headways) == 1 else \
                    np.repeat([p.driver.time_headway for p in platoons], [p.stop - p.start for p in platoons])
                out.append((ChainPass(leaders, T, self.length_ahead[rows]), rows, platoons))
            else:
                out.append((platoons[0].driver, rows, platoons))
        return out

    def group_profiles(self) -> None:
        """(profile, rows) for each set of platoons whose profiles are equal (one v_d evaluation each)."""
        groups: list[tuple] = []
        for p, rows in zip(self.live, self.rows):
            prof = p.road.profile
            r = np.arange(rows.start, rows.stop)
            for j, (q, qr) in enumerate(groups):
                if q is prof or (hasattr(q, "knots_x") and hasattr(prof, "knots_x")
                                 and np.array_equal(q.knots_x, prof.knots_x)
                                 and np.array_equal(q.knots_v, prof.knots_v)):
                    groups[j] = (q, np.concatenate((qr, r)))
                    break
            else:
                groups.append((prof, r))
        if len(groups) == 1:
            groups = [(groups[0][0], slice(0, self.fixed))]
        self.profiles = groups
        self.feedforward = [(p.road, rows) for p, rows in zip(self.live, self.rows) if p.road.blending]

    def group_moves(self) -> None:
        """(platoon, rows) of the commanded platoons with planned lane moves (again when a closure replans)."""
        self.moving = [(p, r) for p, r in zip(self.live, self.rows) if p.driver.commands and p.road.lane_moves]

    def group_limit_polls(self) -> None:
        """Platoons on the same lanes read one poll of their limits: [lanes, roads, last poll] per set."""
        groups: dict[tuple, list] = {}
        for p in self.live:
            if p.road.limits is not None:
                groups.setdefault(tuple(p.road.geometry.lane_ids), []).append(p.road)
        self.limit_polls = [[list(lanes), roads, None] for lanes, roads in groups.items()]
