"""The lane of every logged vehicle without asking SUMO for most of them.

The trajectory log's ``edge`` and ``lane`` columns are SUMO's, but asking
``getLaneID`` of every vehicle every step costs as much as reading its
odometer.  A platoon that makes no lane move drives its route's lanes one
after another, so a vehicle whose route position x lies well inside an
edge's stretch [start + margin, end - margin] is on that edge's lane of the
route: :class:`LaneTracker` takes its lane from the route and asks SUMO only
for the vehicles near an edge's end, on a junction, or of a platoon with
planned lane moves.  A lane is taken from the route only once SUMO has
reported a vehicle on it (so its code, edge and index are SUMO's own).

Each vehicle's stretch is kept from step to step with the interval of x in
which it stays on it: a step whose vehicles are all inside their intervals
costs two comparisons.
"""
from __future__ import annotations

import numpy as np

#: [m] distance to an edge's ends within which SUMO is asked (rounding of x against SUMO's lane
#: position is below a micrometre; a vehicle moves at most a few metres in a step)
MARGIN = 0.5


class LaneTracker:
    """Lane codes (the kernel's, see :meth:`~sumo_platoon.sumo.kernel.SumoKernel.read_lanes`) of the
    vehicles of a fleet.

    Parameters
    ----------
    kernel : SumoKernel
    geometries : list of RouteGeometry
        One per platoon of the fleet, in its order.
    sizes : list of int
        The platoons' sizes: vehicle ``number`` n (1-based, platoon after platoon) belongs to the
        platoon whose numbers include n.
    moving : list of bool, optional
        Platoons that may change lanes during the run (``[platoon] change_lanes``): SUMO is asked for
        all of their lanes.  A platoon with planned lane moves counts as moving whatever this says.
    """

    def __init__(self, kernel, geometries, sizes, moving=None):
        self.kernel = kernel
        moving = [bool(g.moves) or bool(m) for g, m in zip(geometries, moving or [False] * len(geometries))]
        shared: dict[tuple, int] = {}
        spans, shifts = [], []
        # every lane geometry's edge stretches in one sorted table: geometry g is shifted by g * stride
        stride = max(float(g.length) for g in geometries) + 1e4
        for g, m in zip(geometries, moving):
            key = (tuple(g.lane_ids), m)
            if key not in shared:
                shared[key] = len(shared)
                spans += [(len(shared) - 1, k, g, m) for k in range(len(g.edges))]
            shifts.append(shared[key] * stride)
        self._shift = np.repeat(shifts, sizes)
        self._start = np.array([s[2].start[s[1]] + s[0] * stride for s in spans])
        self._low = self._start + MARGIN
        self._high = np.array([s[2].end[s[1]] + s[0] * stride - MARGIN for s in spans])
        self._lane = [s[2].lane_ids[s[1]] for s in spans]
        # a stretch's lane code once SUMO has reported it; -1 (ask SUMO) before, and always for a platoon
        # that moves between lanes
        self._code = np.full(len(spans), -1, dtype=np.int64)
        self._moves = [s[3] for s in spans]
        # each vehicle's stretch (-1: not known yet); the rows of the last step: their numbers (the array itself),
        # stretches, trusted intervals and codes
        self._stretch = np.full(self._shift.size, -1, dtype=np.intp)
        self._numbers = None
        self._shifted = False
        self._row_shift = self._row_low = self._row_high = self._row_code = self._row_stretch = None

    def codes(self, numbers, ids, x) -> np.ndarray:
        """The lane codes of the vehicles ``numbers`` (1-based), ids ``ids`` (an array), route positions ``x``.

        The array returned is not changed afterwards (a log may keep it).
        """
        if numbers is not self._numbers:
            self._rows(numbers)
        shifted = x + self._row_shift if self._shifted else x
        out = (shifted <= self._row_low) | (shifted >= self._row_high)
        if not out.any():
            return self._row_code
        ask = np.flatnonzero(out)
        j = np.maximum(np.searchsorted(self._start, shifted[ask], side="right") - 1, 0)
        read = self.kernel.read_lanes(ids[ask].tolist())
        self._learn(j, read)
        # the stretches and intervals of the rows asked, from now on (new arrays: older steps keep theirs)
        self._stretch[numbers[ask] - 1] = j
        stretch = self._row_stretch.copy()
        stretch[ask] = j
        self._set_rows(stretch)
        codes = self._row_code.copy()
        codes[ask] = read
        return codes

    def _rows(self, numbers) -> None:
        """A new set of rows (the fleet's members changed): each keeps its stretch (a vehicle not seen yet is asked)."""
        self._numbers = numbers
        self._row_shift = self._shift[numbers - 1]
        self._shifted = bool(self._row_shift.any())
        stretch = self._stretch[numbers - 1]
        self._set_rows(np.maximum(stretch, 0))
        unseen = stretch < 0
        if unseen.any():
            self._row_low[unseen] = np.inf

    def _set_rows(self, stretch) -> None:
        """Rows on ``stretch``: trusted while strictly inside it (in the shifted coordinate) and once its code is
        known; asked otherwise."""
        self._row_stretch = stretch
        code = self._code[stretch]
        known = code >= 0
        self._row_code = code
        self._row_low = np.where(known, self._low[stretch], np.inf)
        self._row_high = np.where(known, self._high[stretch], -np.inf)

    def _learn(self, stretches, read) -> None:
        """Note the code SUMO reported on each stretch's own lane (the vehicle was on the route's lane)."""
        names = self.kernel.lane_names
        for k, code in zip(stretches.tolist(), read.tolist()):
            if self._code[k] < 0 and not self._moves[k] and names[code] == self._lane[k]:
                self._code[k] = code
