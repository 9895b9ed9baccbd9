"""Rows of vehicles that come and go: one set of arrays with room to grow, and a place for each row's models.

:class:`Rows` holds one array per column (``name -> (dtype, fill)``).  A vehicle that comes gets the next row;
one that goes is replaced by the last row (swap-remove), so a vehicle coming or going costs the same whatever
the number of rows.  Columns that hold row numbers (``refs``: who follows whom) follow the move.

Models that keep state per vehicle from step to step (the sensor's delay line, the predictor's rings, the V2V
channel, the actuator's lag) do not move with the rows: each row holds a **place** in them (the column
``place``), given when the vehicle comes and given back when it goes.  A place given again is cleared
(:meth:`Rows.add` returns it), and ``on_grow(n)`` is called when the models need room for ``n`` places.
"""
from __future__ import annotations

import numpy as np


class Rows:
    """Vehicles as rows of arrays (see the module doc); ``ids[r]`` and ``slot[vehicle id]`` map both ways."""

    def __init__(self, columns: dict, refs=(), capacity: int = 64, on_grow=None):
        self.columns = dict(columns, place=(np.int64, -1))
        self.refs = tuple(refs)
        self.arrays = {name: np.full(capacity, fill, dtype=dtype) for name, (dtype, fill) in self.columns.items()}
        self.n = 0
        self.ids: list[str] = []
        self.slot: dict[str, int] = {}
        self.places = 0                    # places handed out so far (the models have room for them)
        self._free: list[int] = []         # places given back
        self.on_grow = on_grow

    def __getitem__(self, name: str) -> np.ndarray:
        """The column ``name`` for the rows present (a view)."""
        return self.arrays[name][:self.n]

    def add(self, vid: str) -> tuple[int, int]:
        """A new row for vehicle ``vid``: its row and its place in the models (cleared by the caller)."""
        if self.n == self.arrays["place"].size:
            for name, (dtype, fill) in self.columns.items():
                a = self.arrays[name]
                self.arrays[name] = np.concatenate((a, np.full(a.size, fill, dtype=dtype)))
        r = self.n
        self.n += 1
        if self._free:
            place = self._free.pop()
        else:
            place = self.places
            self.places += 1
            if self.on_grow is not None:
                self.on_grow(self.places)
        self.arrays["place"][r] = place
        self.ids.append(vid)
        self.slot[vid] = r
        return r, place

    def remove(self, r: int) -> None:
        """Row ``r`` goes: the last row takes its place (and the row references to it follow)."""
        vid = self.ids[r]
        del self.slot[vid]
        self._free.append(int(self.arrays["place"][r]))
        last = self.n - 1
        if r != last:
            for name in self.columns:
                self.arrays[name][r] = self.arrays[name][last]
            for name in self.refs:
                ref = self.arrays[name][:self.n]
                ref[ref == last] = r
            moved = self.ids[last]
            self.ids[r] = moved
            self.slot[moved] = r
        self.ids.pop()
        for name, (_, fill) in self.columns.items():
            self.arrays[name][last] = fill
        self.n -= 1
