"""What a run measures of every controlled vehicle while it goes: the running statistics and the safety measures.

:class:`FleetMeasures` folds each step's state into one :class:`~sumo_platoon.analysis.metrics.RunningStats` and
one :class:`~sumo_platoon.analysis.safety.SafetyAccumulator` over every vehicle of the fleet, by its number: the
scenario's platoons and the vehicles taken over from traffic alike.  ``vehicles.csv``'s tables come from them.
"""
from __future__ import annotations

import numpy as np

from ...analysis.metrics import RunningStats
from ...analysis.safety import RssParameters, SafetyAccumulator


class FleetMeasures:
    """The statistics and the safety measures of a fleet's vehicles (``fleet``), under the scenario's ``[safety]``
    (``safety``) and a step of ``dt`` [s]; SUMO's leader of a platoon's head is read with ``kernel``."""

    def __init__(self, fleet, kernel, safety, dt: float):
        self.fleet = fleet
        self.kernel = kernel
        self.stats = RunningStats(fleet.vehicles)
        self.safety = SafetyAccumulator(fleet.vehicles, RssParameters(
            safety.response_time, safety.accel_max, safety.brake_min, safety.brake_max), safety.ttc_threshold, dt)
        self.look_ahead = float(safety.look_ahead)
        self.min_gap: dict[str, float] = {}   # each head's minGap [m], read once

    def update(self, st) -> None:
        """Fold one step in: every vehicle at its number (a slice while the fleet's numbers are consecutive)."""
        fleet = self.fleet
        span = fleet.number_span
        fb = st.feedback
        if isinstance(span, slice):
            self.stats.update(span, st.headway, fb.speed_error, fb.accel, st.gap)
        else:
            span = st.number - 1
            self.stats.grow(len(fleet.names))
            self.stats.update_at(span, st.headway, fb.speed_error, fb.accel, st.gap)
        gap, speed_ahead = self.ahead_of_heads(st)
        self.safety.grow(len(fleet.names))
        # the T each vehicle is held to (below T/2 counts against it): the fleet's rows are the state's still
        self.safety.update(span, gap, st.speed, speed_ahead, st.headway, fleet.rows["time_headway"],
                           fb.speed_error, fb.spacing_error)

    def ahead_of_heads(self, st):
        """The bumper gap [m] and speed [m/s] of what is ahead of each vehicle for the safety measures: what the
        step saw ahead, and for a platoon's head (a member with nothing ahead in the platoon) SUMO's leader within
        ``[safety] look_ahead``."""
        gap = st.gap if st.ahead_gap is None else st.ahead_gap
        speed_ahead = st.ahead_speed if st.ahead_speed is not None else np.full(gap.size, np.nan)
        fixed = gap[:st.fixed]
        free = np.flatnonzero(fixed != fixed)   # nothing ahead in the platoon: the heads
        copied = False
        for row in free.tolist():   # a few heads a step: one SUMO call each, no array work
            vid = st.ids[row]
            leader, dist, speed = self.kernel.leader_of(vid, self.look_ahead)   # from the front plus the minGap
            if leader:
                if not copied:
                    gap, speed_ahead, copied = gap.copy(), speed_ahead.copy(), True
                gap[row] = dist + self._min_gap(vid)
                speed_ahead[row] = speed
        return gap, speed_ahead

    def _min_gap(self, vid: str) -> float:
        """A head's minGap [m], read from SUMO once."""
        if vid not in self.min_gap:
            self.min_gap[vid] = float(self.kernel.min_gaps([vid])[0])
        return self.min_gap[vid]

    def tables(self) -> list:
        """Each platoon's ``vehicles.csv`` rows, then the automated vehicles' (when there are any)."""
        fleet = self.fleet
        names = fleet.names
        self.stats.grow(len(names))
        self.safety.grow(len(names))
        table = self.stats.table(names)
        for name, column in self.safety.vehicle_table().items():
            table[name] = column[:len(names)]
        parts = [slice(p.first_number, p.first_number + p.ids.size) for p in fleet.platoons]
        if fleet.traffic is not None:
            parts.append(slice(fleet.vehicles, len(names)))
        out = []
        for rows in parts:
            part = table.where(rows)
            part["index"] = np.arange(1, rows.stop - rows.start + 1)
            out.append(part)
        return out
