"""The fleet's members as arrays: where each platoon's rows lie, and which stages act on which rows.

A :class:`Layout` is formed from the platoons that still have members driving, when members joined or
left, or a road changed.  :class:`~sumo_platoon.sumo.step.fleet.Fleet` steps over one layout at a time.
Forming it is the only cost of a change of members; a step over a layout costs the same however it was
formed.
"""
from __future__ import annotations

import numpy as np

from .drivers import ChainPass


class Layout:
    """The arrays of the platoons driving (``live``), platoon after platoon, and the stage lists over their rows.

    Every list of (platoon, rows) pairs names the platoons a stage acts on, with their rows (a ``slice``) in
    the fleet's arrays: ``actuated`` (an actuator model), ``capping`` (the safety cap or lane moves),
    ``observed`` (SUMO's model drives), ``committing`` (a driver with state per member), ``following`` (a road
    that watches closures or plans lane moves).  ``passes`` holds (pass, rows, platoons): consecutive
    platoons under the paper's law share one :class:`~sumo_platoon.sumo.step.drivers.ChainPass`.
    ``profiles`` holds (profile, rows) for each set of platoons with the same v_d, ``limit_polls`` one poll
    of lane limits per set of lanes: [lanes, roads, the last limits read].

    ``previous``: the layout this one replaces; its limit polls (and the limits they last read) are kept
    while the same single platoon drives.
    """

    def __init__(self, platoons, merge: bool, previous: Layout | None = None):
        self.merge = merge
        self.live = [p for p in platoons if p.slots.size]
        self.id_list: list = []
        self.ids = np.empty(0, dtype=object)   # no platoon driving (or none: [automation] alone): nobody to leave
        self.limit_polls: list = previous.limit_polls if previous is not None else []
        self.polled_for: tuple = previous.polled_for if previous is not None else ()
        if len(self.live) == 1:
            self._form_one(self.live[0])
        elif self.live:
            self._form_many(self.live)

    def _form_many(self, live) -> None:
        self.id_list = [i for p in live for i in p.ids[p.slots].tolist()]
        sizes = [p.slots.size for p in live]
        self.bounds = np.concatenate(([0], np.cumsum(sizes))).astype(np.int64)
        self.rows = [slice(int(a), int(b)) for a, b in zip(self.bounds[:-1], self.bounds[1:])]
        self.ids = np.concatenate([p.ids[p.slots] for p in live])
        self.index = np.concatenate([p.slots + 1 for p in live])
        self.number = np.concatenate([p.slots + 1 + p.first_number for p in live])
        self.depart_x = np.concatenate([p.depart_x[p.slots] for p in live])
        self.length_ahead = np.concatenate([np.concatenate(([0.0], p.member_lengths[:-1])) for p in live])
        self.commanded = all(p.driver.commands for p in live)
        self.number_span = self._span()
        pairs = list(zip(live, self.rows))
        self.actuated = [(p, r) for p, r in pairs if p.driver.actuator is not None]
        self.capping = [(p, r) for p, r in pairs if p.driver.commands
                        and (p.driver.safety_decel > 0 or p.road.lane_moves)]
        self.observed = [(p, r) for p, r in pairs if not p.driver.commands]
        self.committing = [(p, r) for p, r in pairs if p.driver.keeps_state]
        self.following = [(p, r) for p, r in pairs if p.road.watches]
        self.passes = self._passes(live)
        self.group_profiles()
        self.group_limit_polls()
        self.polled_for = tuple(live)

    def _form_one(self, p) -> None:
        """The same arrays for one platoon driving, in fewer operations: a platoon whose members change every
        step pays this once a step."""
        slots = p.slots
        ids = p.ids[slots]
        n = ids.size
        self.id_list = ids.tolist()
        self.bounds = np.array([0, n], dtype=np.int64)
        rows = slice(0, n)
        self.rows = [rows]
        self.ids = ids
        self.index = slots + 1
        self.number = self.index + p.first_number
        self.depart_x = p.depart_x[slots]
        length_ahead = np.empty(n)
        length_ahead[0] = 0.0
        length_ahead[1:] = p.lengths[slots[:-1]]
        self.length_ahead = length_ahead
        driver, road = p.driver, p.road
        self.commanded = driver.commands
        self.number_span = self._span()
        pair = [(p, rows)]
        self.actuated = pair if driver.actuator is not None else []
        self.capping = pair if driver.commands and (driver.safety_decel > 0 or road.lane_moves) else []
        self.observed = [] if driver.commands else pair
        self.committing = pair if driver.keeps_state else []
        self.following = pair if road.watches else []
        if self.merge and driver.chain:
            self.passes = [(ChainPass(np.zeros(1, dtype=np.int64), driver.time_headway, length_ahead), rows, [p])]
        else:
            self.passes = [(driver, rows, [p])]
        self.profiles = [(road.profile, slice(None))]
        self.feedforward = [(road, rows)] if road.blending else []
        if self.polled_for != (p,):   # the limit polls depend on the platoons driving, not on their members
            self.group_limit_polls()
            self.polled_for = (p,)

    def _span(self):
        """Where the rows' statistics go: one slice while the fleet's numbers are consecutive."""
        first, last = int(self.number[0]), int(self.number[-1])
        return slice(first - 1, last) if last - first + 1 == self.number.size else self.number - 1

    def _passes(self, live) -> list:
        """(pass, rows, platoons): consecutive chain platoons share one :class:`ChainPass`, the others their own."""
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
                    np.repeat([p.driver.time_headway for p in platoons], [p.slots.size for p in platoons])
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
            groups = [(groups[0][0], slice(None))]
        self.profiles = groups
        self.feedforward = [(p.road, rows) for p, rows in zip(self.live, self.rows) if p.road.blending]

    def group_limit_polls(self) -> None:
        """Platoons on the same lanes read one poll of their limits: [lanes, roads, last poll] per set."""
        groups: dict[tuple, list] = {}
        for p in self.live:
            if p.road.limits is not None:
                groups.setdefault(tuple(p.road.geometry.lane_ids), []).append(p.road)
        self.limit_polls = [[list(lanes), roads, None] for lanes, roads in groups.items()]
