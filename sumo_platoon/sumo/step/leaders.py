"""Who each platoon member follows: the member ahead (the paper), or what an on-board radar sees.

A leader source gives, for the members still driving, an :class:`Ahead`: the
position and speed the law follows, and what is really ahead (for the logs
and the safety cap).  The radar's readings are the fleet's: one read of SUMO's leaders serves every vehicle
that looks ahead (:meth:`~sumo_platoon.sumo.step.fleet.Fleet.step`).
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ...control.law import closer_than_headway, predecessor_states

#: ``[platoon] leader`` values.
LEADER_MODES = ("platoon", "radar")


class Ahead(NamedTuple):
    """What is ahead of each member, leader first (NaN: nothing)."""

    x: np.ndarray        # route position [m] of the vehicle the law follows
    y: np.ndarray        # its speed [m/s]
    x_seen: np.ndarray   # route position [m] of the vehicle really ahead (logs, safety cap)
    y_seen: np.ndarray   # its speed [m/s]
    gap_seen: np.ndarray | None   # bumper gap [m] a radar measured; None: from the platoon order


class PlatoonOrder:
    """The paper's choice: each member follows the member ahead of it in the platoon."""

    mode = "platoon"
    sensor_range = None   # it reads no SUMO leader

    def ahead(self, kernel, x, y, seen=None, gap=None) -> Ahead:
        xa, ya = predecessor_states(x, y)
        return Ahead(xa, ya, xa, ya, None)


class Radar:
    """Each member follows whatever SUMO reports ahead of it on its lane within ``sensor_range`` [m].

    Its position is the member's x plus the bumper gap plus the leader's
    length, so both modes agree when the radar sees the member ahead.  A
    vehicle that is not a member counts only while it is closer than ``T*v``
    (:func:`~sumo_platoon.control.law.closer_than_headway`, the rule of the automated traffic's heads too).
    """

    mode = "radar"

    def __init__(self, members, time_headway: float, sensor_range: float):
        self.members = np.asarray(members, dtype=object)   # every member id, for "is this one of us"
        self.time_headway = float(time_headway)
        self.sensor_range = float(sensor_range)
        self.seen: np.ndarray | None = None   # id each member follows ("" for none), last step

    def ahead(self, kernel, x, y, seen, gap) -> Ahead:
        """What the radar sees: SUMO's leader of each member within ``sensor_range`` (``seen``, "" for none) and
        the bumper gap to it [m] (NaN for none)."""
        seen = np.array(seen, dtype=object)
        self.seen = seen
        x_ahead = np.full(x.shape, np.nan)
        y_ahead = np.full(y.shape, np.nan)
        hit = np.flatnonzero(seen != "")
        if hit.size:
            others = list(seen[hit])
            x_ahead[hit] = x[hit] + gap[hit] + kernel.lengths(others)
            y_ahead[hit] = kernel.speeds(others)
        x_seen, y_seen = x_ahead.copy(), y_ahead.copy()
        if hit.size:
            stranger = ~np.isin(seen[hit], self.members)
            far = hit[stranger & ~closer_than_headway(x[hit], y[hit], x_ahead[hit], self.time_headway)]
            x_ahead[far] = np.nan
            y_ahead[far] = np.nan
        return Ahead(x_ahead, y_ahead, x_seen, y_seen, gap)
