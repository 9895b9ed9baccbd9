"""What the stages need of the platoons' blocks of rows: which stages act on which rows.

A :class:`Layout` is formed from the platoons that still have members driving, when members joined or
left, or a road changed.  :class:`~sumo_platoon.sumo.step.fleet.Fleet` steps over one layout at a time; the
automated vehicles' rows after the platoons' come and go without one.  Forming it is the only cost of a change of
members; a step over a layout costs the same however it was formed.

A layout is formed in two parts: **who** (which platoons each stage acts on: the stage lists' platoons, the runs of
platoons that share a pass, the sets of platoons with the same v_d, the polls of lane limits) and **where** (their
rows: the blocks' bounds, the state's arrays, the passes and the stage lists with their rows).  While the same
platoons drive, a change of members changes only the blocks' sizes: the new layout keeps the previous one's
who and forms only its where.
"""
from __future__ import annotations

import numpy as np

from .drivers import ChainPass

#: The stage lists of (platoon, rows) pairs, and who is in each (see :class:`Layout`).
STAGE_LISTS = {
    "actuated": lambda p: p.driver.actuator is not None,
    "moving": lambda p: p.driver.commands and bool(p.road.lane_moves),
    "observed": lambda p: not p.driver.commands,
    "committing": lambda p: p.driver.keeps_state,
    "following": lambda p: p.road.watches,
    "radar": lambda p: p.driver.leader.sensor_range is not None,
    "capping": lambda p: p.driver.commands and p.driver.safety_decel > 0,
}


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
    while the same platoons drive, and so is the rest of its who (``kept`` is then True).
    """

    def __init__(self, rows, platoons, merge: bool, traffic=None, previous: Layout | None = None):
        self.merge = merge
        self.store = rows
        self.traffic = traffic
        self.fixed = rows.fixed
        live = [p for p in platoons if p.stop > p.start]
        self.kept = previous is not None and previous.live == live
        if self.kept:   # the same platoons drive: only their blocks' sizes changed
            self.live, self.commanded, self.chosen = live, previous.commanded, dict(previous.chosen)
            self.runs, self.profile_sets = previous.runs, previous.profile_sets
            self.limit_polls, self.polled_for = previous.limit_polls, previous.polled_for
        else:
            self._choose(live, previous)
        self._place(rows, previous if self.kept else None)

    # --- who ------------------------------------------------------------------------------------------
    def _choose(self, live: list, previous: Layout | None) -> None:
        """Which platoons each stage acts on (by their places in ``live``)."""
        self.live = live
        self.commanded = all(p.driver.commands for p in live)
        self.chosen = {name: [k for k, p in enumerate(live) if wanted(p)] for name, wanted in STAGE_LISTS.items()}
        self.runs = self._runs()
        self._choose_profiles()
        self.limit_polls: list = previous.limit_polls if previous is not None else []
        self.polled_for: tuple = previous.polled_for if previous is not None else ()
        if self.polled_for != tuple(live):   # the polls depend on the platoons driving, not on their members
            self.group_limit_polls()
            self.polled_for = tuple(live)

    def _runs(self) -> list:
        """(first, last, headway) of each pass over consecutive platoons ``live[first..last]``: ``headway`` T [s]
        of a :class:`ChainPass` (None: one per platoon), or False for a platoon that its own driver steps."""
        live, runs = self.live, []
        for k, p in enumerate(live):
            if self.merge and p.driver.chain and runs and live[runs[-1][0]].driver.chain:
                runs[-1][1] = k
            else:
                runs.append([k, k])
        out = []
        for first, last in runs:
            if self.merge and live[first].driver.chain:
                headways = {p.driver.time_headway for p in live[first:last + 1]}
                out.append((first, last, headways.pop() if len(headways) == 1 else None))
            else:
                out.append((first, last, False))
        return out

    def _choose_profiles(self) -> None:
        """The sets of platoons whose profiles are equal (one v_d evaluation each): [profile, places in live]."""
        sets: list[list] = []
        for k, p in enumerate(self.live):
            prof = p.road.profile
            for s in sets:
                q = s[0]
                if q is prof or (hasattr(q, "knots_x") and hasattr(prof, "knots_x")
                                 and np.array_equal(q.knots_x, prof.knots_x)
                                 and np.array_equal(q.knots_v, prof.knots_v)):
                    s[1].append(k)
                    break
            else:
                sets.append([prof, [k]])
        self.profile_sets = sets
        self.chosen["feedforward"] = [k for k, p in enumerate(self.live) if p.road.blending]

    # --- where ----------------------------------------------------------------------------------------
    def _place(self, rows, kept: Layout | None) -> None:
        """The rows of the platoons chosen: bounds, the state's arrays, the stage lists, the passes, the profiles.
        ``kept``: the layout whose who this one kept; where its blocks are the same (as many members left a
        platoon as joined it), its bounds, stage lists and profiles are this one's too."""
        F, live = self.fixed, self.live
        self.starts = [p.start for p in live] + [F]   # the blocks' bounds, as ints
        if kept is not None and kept.starts == self.starts:
            self.bounds, self.rows, self.profiles, self.feedforward = kept.bounds, kept.rows, kept.profiles, \
                kept.feedforward
            for name in STAGE_LISTS:
                setattr(self, name, getattr(kept, name))
        else:
            self.bounds = np.array(self.starts, dtype=np.int64)
            self.rows = blocks = [slice(p.start, p.stop) for p in live]
            for name in STAGE_LISTS:
                ks = self.chosen[name]
                setattr(self, name, [(live[k], blocks[k]) for k in ks] if ks else [])
            self._place_profiles()
        # the state's arrays of the platoons' rows (not changed afterwards: a log may keep them)
        a = rows.arrays
        self.ids = a["ids"][:F].copy()
        self.index = a["index"][:F].copy()
        self.number = a["number"][:F].copy()
        self.number_span = self._span()
        self.caps = bool(self.capping)   # some platoon's rows have the safety cap on
        self.length_ahead = self._lengths_ahead(a["length"])
        self.passes = self._passes(self.starts)

    def _lengths_ahead(self, length) -> np.ndarray:
        """The length [m] of the member ahead of each platoon row (0 at the leaders), of the rows' ``length``."""
        ahead = np.empty(self.fixed)
        if self.fixed:
            ahead[1:] = length[:self.fixed - 1]
        ahead[self.bounds[:-1]] = 0.0
        return ahead

    def _span(self):
        """Where the rows' statistics go: one slice while the fleet's numbers are consecutive."""
        if not self.number.size:
            return slice(0, 0)
        first, last = self.number.item(0), self.number.item(-1)
        return slice(first - 1, last) if last - first + 1 == self.number.size else self.number - 1

    def _passes(self, starts: list) -> list:
        """(pass, rows, platoons): consecutive chain platoons share one :class:`ChainPass`, the others their own."""
        out = []
        for first, last, headway in self.runs:
            rows = slice(starts[first], starts[last + 1])
            platoons = self.live[first:last + 1]
            if headway is False:
                out.append((platoons[0].driver, rows, platoons))
                continue
            leaders = self.bounds[first:last + 1] - rows.start
            T = headway if headway is not None else \
                np.repeat([p.driver.time_headway for p in platoons], [p.stop - p.start for p in platoons])
            out.append((ChainPass(leaders, T, self.length_ahead[rows]), rows, platoons))
        return out

    def _place_profiles(self) -> None:
        """(profile, rows) of each set of platoons with the same profile; (road, rows) of the roads blending."""
        sets = self.profile_sets
        if len(sets) == 1:
            self.profiles = [(sets[0][0], slice(0, self.fixed))]
        else:
            blocks = self.rows
            self.profiles = [(prof, np.concatenate([np.arange(blocks[k].start, blocks[k].stop) for k in places]))
                             for prof, places in sets]
        self.feedforward = [(self.live[k].road, self.rows[k]) for k in self.chosen["feedforward"]]

    # --- again when a road changed ---------------------------------------------------------------------
    def group_profiles(self) -> None:
        """(profile, rows) for each set of platoons whose profiles are equal (one v_d evaluation each)."""
        self._choose_profiles()
        self._place_profiles()

    def group_moves(self) -> None:
        """(platoon, rows) of the commanded platoons with planned lane moves (again when a closure replans)."""
        self.chosen["moving"] = [k for k, p in enumerate(self.live) if STAGE_LISTS["moving"](p)]
        self.moving = [(self.live[k], self.rows[k]) for k in self.chosen["moving"]]

    def group_limit_polls(self) -> None:
        """Platoons on the same lanes read one poll of their limits: [lanes, roads, last poll] per set."""
        groups: dict[tuple, list] = {}
        for p in self.live:
            if p.road.limits is not None:
                groups.setdefault(tuple(p.road.geometry.lane_ids), []).append(p.road)
        self.limit_polls = [[list(lanes), roads, None] for lanes, roads in groups.items()]
