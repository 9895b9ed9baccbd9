"""The read stage of a fleet's step: every row's state in one batched read, and SUMO's leaders in one more.

:class:`Reader` reads the odometer and speed of every controlled vehicle (x = depart position + odometer), the
lanes of the vehicles taken over from traffic, and SUMO's leader of every vehicle that looks ahead (a platoon's
radar, an automated vehicle) with the bumper gap to it.  A vehicle SUMO no longer knows leaves the fleet first.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from .layout import Layout


class Reading(NamedTuple):
    """The read stage's result: every row's x [m] and speed [m/s]; the automated vehicles' lane codes (None: no
    automated vehicle); SUMO's leader of each row that looks ahead (the platoons' radars, then the automated
    vehicles) and the bumper gap to it [m] (NaN: none)."""

    x: np.ndarray
    y: np.ndarray
    codes: np.ndarray | None
    seen: list | None
    gap: np.ndarray | None
    traffic: int   # rows of automated vehicles (the last rows)


class Reader:
    """The read stage of a fleet of ``kernel``."""

    def __init__(self, kernel):
        self.kernel = kernel

    def read(self, fleet, time: float) -> Reading | None:
        """Route positions [m] and speeds [m/s] of every row, one batched read; the automated vehicles' lanes;
        SUMO's leaders of every row that looks ahead, one read.

        Vehicles SUMO no longer knows (a script that stepped SUMO more than once since the last step) leave
        (:meth:`~.fleet.Fleet.vanished`); None once no row is left.
        """
        k, rows, traffic = self.kernel, fleet.rows, fleet.traffic
        if traffic is not None:
            traffic.routes.follow_routes()   # a new route: a new route coordinate, before x
        while rows.n:
            lay = fleet.layout
            m = rows.n - rows.fixed
            try:
                dist, y = k.read_motion(rows.ids)
                codes = k.read_lanes(traffic.rows.ids) if m else None
                ids, ranges = self._lookers(lay, rows, traffic, m)
                seen, gap = k.leader_gaps(ids, ranges) if ids else (None, None)
            except k.errors:
                present = set(k.vehicle_ids())
                gone = [v for v in rows.ids if v not in present]
                if not gone:
                    raise
                fleet.vanished(time, gone)
                continue
            if m:
                traffic.routes.follow_lanes(codes)
                traffic.profiles.watch(k)   # the stack holds the profiles rebuilt after a limit changed
            if gap is not None:
                gap = gap + self._min_gaps(lay, rows, m)
            return Reading(rows["depart_x"] + dist, y, codes, seen, gap, m)
        return None

    @staticmethod
    def _lookers(lay: Layout, rows, traffic, m: int):
        """The ids of the rows that read SUMO's leader (radar members, then automated vehicles) and their ranges."""
        if not lay.radar:
            return (traffic.rows.ids, traffic.policy.sensor_range) if m else (None, None)
        ids = [i for _, r in lay.radar for i in rows.ids[r]]
        ranges = np.concatenate([np.full(r.stop - r.start, p.driver.leader.sensor_range) for p, r in lay.radar])
        if m:
            ids += traffic.rows.ids
            ranges = np.concatenate((ranges, np.full(m, traffic.policy.sensor_range)))
        return ids, ranges

    @staticmethod
    def _min_gaps(lay: Layout, rows, m: int):
        """The minGap SUMO measures each looker's gap from (added back: the gap is bumper to bumper)."""
        gaps = rows.arrays["min_gap"]
        if not lay.radar:
            return gaps[rows.fixed:rows.n]
        parts = [gaps[r] for _, r in lay.radar] + ([gaps[rows.fixed:rows.n]] if m else [])
        return np.concatenate(parts)
