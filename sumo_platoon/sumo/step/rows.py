"""Every controlled vehicle as a row of one set of arrays, and the places of the models that keep state per vehicle.

:class:`Rows` holds one array per column (``name -> (dtype, fill)``) with room to grow: the columns of one dtype
are the lines of one 2-D block, so that a row that moves is one copy per block.  Its rows come in two regions:

- rows ``[0, fixed)`` are the **fixed groups**, the scenario's platoons: each a contiguous block, leader first,
  in the fleet's order, so that the paper's chain kernel runs on blocks.  A vehicle that joins a block or leaves
  it moves the rows behind it (:meth:`Rows.insert`, :meth:`Rows.remove`): the order is kept.
- rows ``[fixed, n)`` are the vehicles taken over from traffic.  One that comes gets the next row
  (:meth:`Rows.add`); one that goes is replaced by the last row (swap-remove), so a vehicle coming or going
  costs the same whatever the number of rows.

Columns that hold row numbers (``refs``: who follows whom among the vehicles of traffic) count from the first
row of the second region, and follow every swap.  :class:`Region` is that region numbered from 0.

The models that keep state per vehicle from step to step (the sensor's delay line, the predictor's rings, the V2V
channel, the actuator's lag) do not move with the rows: each row holds a **place** in its group's models.
:class:`Places` gives places out and takes them back; a place given again is cleared by its caller.
"""
from __future__ import annotations

import numpy as np


class Rows:
    """Vehicles as rows of arrays (see the module doc).  ``ids[r]`` is row r's vehicle; ``slot[vehicle id]`` the row
    of a vehicle of the second region (a fixed row is found by :meth:`fixed_row`: its rows move when one ahead
    goes, and a map of them would be rewritten each time)."""

    def __init__(self, columns: dict, refs=(), capacity: int = 64):
        self.columns = dict(columns)
        self.refs = tuple(refs)
        # the columns of one dtype are the lines of one 2-D block: a row moves with one copy per block
        kinds: dict = {}
        for name, (dtype, _) in self.columns.items():
            kinds.setdefault(np.dtype(dtype), []).append(name)
        self._kinds = [(names, np.array([self.columns[c][1] for c in names], dtype=dtype))
                       for dtype, names in kinds.items()]
        self.blocks = [np.repeat(fill[:, None], capacity, axis=1) for _, fill in self._kinds]
        self.arrays: dict[str, np.ndarray] = {}
        self._views()
        self.n = 0
        self.fixed = 0                     # rows of the fixed groups, at the front
        self.ids: list[str] = []
        self.slot: dict[str, int] = {}

    def __getitem__(self, name: str) -> np.ndarray:
        """The column ``name`` for the rows present (a view)."""
        return self.arrays[name][:self.n]

    def _views(self) -> None:
        """Each column as its line of its block (in the order of ``columns``)."""
        lines = {name: block[j] for (names, _), block in zip(self._kinds, self.blocks) for j, name in enumerate(names)}
        self.arrays.update((name, lines[name]) for name in self.columns)

    def _room(self, more: int) -> None:
        size = self.blocks[0].shape[1]
        if self.n + more <= size:
            return
        extra = max(size, self.n + more - size)
        self.blocks = [np.concatenate((block, np.repeat(fill[:, None], extra, axis=1)), axis=1)
                       for block, (_, fill) in zip(self.blocks, self._kinds)]
        self._views()

    def add(self, vid: str) -> int:
        """A new row at the end for vehicle ``vid`` (a vehicle that comes and goes); its row."""
        self._room(1)
        r = self.n
        self.n += 1
        self.ids.append(vid)
        self.slot[vid] = r
        return r

    def insert(self, at: int, vids) -> slice:
        """Rows for the vehicles ``vids`` at row ``at`` of the fixed region (``at <= fixed``): the rows from ``at``
        on move back, the fixed region grows.  Returns the new rows (their columns hold the fills)."""
        vids = list(vids)
        k = len(vids)
        if not k:
            return slice(at, at)
        self._room(k)
        n = self.n
        if at < n:   # rows behind move back (at the end, the rows beyond n hold the fills already)
            for block, (_, fill) in zip(self.blocks, self._kinds):
                block[:, at + k:n + k] = block[:, at:n]
                block[:, at:at + k] = fill[:, None]
        self.ids[at:at] = vids
        self.n = n + k
        self.fixed += k
        if self.n > self.fixed:   # the second region moved back
            self.slot.update(zip(self.ids[self.fixed:], range(self.fixed, self.n)))
        return slice(at, at + k)

    def fixed_row(self, vid: str) -> int | None:
        """The row of vehicle ``vid`` in the fixed region (None: not there)."""
        try:
            return self.ids.index(vid, 0, self.fixed)
        except ValueError:
            return None

    def remove(self, r: int) -> None:
        """Row ``r`` goes.  In the fixed region the rows behind it move up; else the last row takes its place (row
        references to ``r`` itself must be cleared by the caller first; those to the last row follow it)."""
        last = self.n - 1
        if r < self.fixed:
            for block, (_, fill) in zip(self.blocks, self._kinds):
                block[:, r:last] = block[:, r + 1:last + 1]
                block[:, last] = fill
            del self.ids[r]
            self.fixed -= 1
            if last > self.fixed:   # the second region moved up
                self.slot.update(zip(self.ids[self.fixed:], range(self.fixed, last)))
        else:
            del self.slot[self.ids[r]]
            if r != last:
                for block in self.blocks:
                    block[:, r] = block[:, last]
                first = self.fixed
                for name in self.refs:
                    ref = self.arrays[name][first:self.n]
                    ref[ref == last - first] = r - first
                moved = self.ids[last]
                self.ids[r] = moved
                self.slot[moved] = r
            self.ids.pop()
            for block, (_, fill) in zip(self.blocks, self._kinds):
                block[:, last] = fill
        self.n = last


class Region:
    """The rows ``[fixed, n)`` of a :class:`Rows`, numbered from 0: the vehicles taken over from traffic."""

    def __init__(self, rows: Rows):
        self.rows = rows

    @property
    def n(self) -> int:
        return self.rows.n - self.rows.fixed

    @property
    def first(self) -> int:
        """The region's first row in the whole store."""
        return self.rows.fixed

    def __getitem__(self, name: str) -> np.ndarray:
        """The column ``name`` for the region's rows (a view)."""
        rows = self.rows
        return rows.arrays[name][rows.fixed:rows.n]

    def col(self, name: str) -> np.ndarray:
        """The column ``name`` from the region's first row on, room included (a view: index it by region row)."""
        return self.rows.arrays[name][self.rows.fixed:]

    @property
    def ids(self) -> list:
        """The region's vehicle ids (the store's own list when the region is the whole store)."""
        rows = self.rows
        return rows.ids[rows.fixed:] if rows.fixed else rows.ids

    def id(self, r: int) -> str:
        return self.rows.ids[self.rows.fixed + r]

    def row(self, vid: str) -> int | None:
        """The region row of vehicle ``vid`` (None: not in the region)."""
        r = self.rows.slot.get(vid)
        return None if r is None or r < self.rows.fixed else r - self.rows.fixed

    def add(self, vid: str) -> int:
        """A row for vehicle ``vid``; its region row."""
        return self.rows.add(vid) - self.rows.fixed

    def remove(self, r: int) -> None:
        """Region row ``r`` goes (the last takes its place)."""
        self.rows.remove(self.rows.fixed + r)


class Places:
    """Places in the models that keep state per vehicle: the last one given back first, else a new one.

    ``on_grow(n)`` is called when the models need room for ``n`` places.
    """

    def __init__(self, on_grow=None):
        self.count = 0                     # places handed out so far (the models have room for them)
        self._free: list[int] = []         # places given back
        self.on_grow = on_grow

    def take(self) -> int:
        """A place for a vehicle that comes (its models must clear it)."""
        if self._free:
            return self._free.pop()
        place = self.count
        self.count += 1
        if self.on_grow is not None:
            self.on_grow(self.count)
        return place

    def give(self, place: int) -> None:
        """A vehicle that goes gives its place back."""
        self._free.append(int(place))
