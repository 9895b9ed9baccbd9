"""Platoon sizes and lifetimes from a run's ``platoon_sizes.csv`` (pure numpy)."""
from __future__ import annotations

import numpy as np


def lifetimes(time, platoon, size) -> dict:
    """Each platoon's life as a platoon of two or more: from the first to the last second it was seen
    (``platoon``, ``start``, ``end``, ``lifetime`` [s], ``largest`` size)."""
    time, platoon, size = (np.asarray(a) for a in (time, platoon, size))
    if not time.size:
        empty = np.empty(0)
        return {"platoon": empty.astype(np.int64), "start": empty, "end": empty, "lifetime": empty,
                "largest": empty.astype(np.int64)}
    order = np.lexsort((time, platoon))
    p, t, n = platoon[order], time[order].astype(float), size[order].astype(np.int64)
    first = np.r_[True, p[1:] != p[:-1]]
    last = np.r_[p[1:] != p[:-1], True]
    start, end = t[first], t[last]
    largest = np.maximum.reduceat(n, np.flatnonzero(first))
    return {"platoon": p[first], "start": start, "end": end, "lifetime": end - start, "largest": largest}


def size_counts(size) -> dict:
    """How many platoon-seconds each size of two or more was seen, as {size: count} (JSON-ready keys)."""
    size = np.asarray(size, dtype=np.int64)
    if not size.size:
        return {}
    counts = np.bincount(size)
    return {str(k): int(c) for k, c in enumerate(counts) if k >= 2 and c}


def vehicles_by_size(time, size, period: float = 1.0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The vehicles in platoons of each size over time, from ``platoon_sizes.csv``'s ``time`` and ``size``.

    Parameters
    ----------
    time, size : array_like
        One row per platoon of two or more and per record (every ``period`` [s]).
    period : float
        [s] the time between two records.

    Returns
    -------
    grid : ndarray
        [s] one time per record from the first to the last; a record with no platoon of two or more (no row)
        is a time of the grid too.
    sizes : ndarray of int
        The sizes seen, ascending.
    vehicles : ndarray
        ``vehicles[t, j]``: the vehicles in platoons of size ``sizes[j]`` at ``grid[t]`` (size times the number
        of such platoons; the mean of two records that fall on one time of the grid).
    """
    time, size = np.asarray(time, dtype=float), np.asarray(size, dtype=np.int64)
    if not time.size:
        return np.empty(0), np.empty(0, dtype=np.int64), np.empty((0, 0))
    t0 = float(time.min())
    slot = np.rint((time - t0) / period).astype(np.int64)
    grid = t0 + period * np.arange(int(slot.max()) + 1)
    sizes = np.unique(size)
    vehicles = np.zeros((grid.size, sizes.size))
    np.add.at(vehicles, (slot, np.searchsorted(sizes, size)), size)
    records = np.bincount(slot[np.unique(time, return_index=True)[1]], minlength=grid.size)
    return grid, sizes, vehicles / np.maximum(records, 1)[:, None]


def on_road(event_time, event, grid) -> np.ndarray:
    """How many automated vehicles were on the road at each time of ``grid`` [s], from ``platoons.csv``'s
    ``time`` and ``event`` (``enter`` and ``leave``; the others do not change it)."""
    event_time, event = np.asarray(event_time, dtype=float), np.asarray(event, dtype=object)
    entered = np.sort(event_time[event == "enter"])
    left = np.sort(event_time[event == "leave"])
    grid = np.asarray(grid, dtype=float)
    return (np.searchsorted(entered, grid, side="right") - np.searchsorted(left, grid, side="right")).astype(np.int64)


def size_groups(sizes, most: int = 10) -> list[tuple[int, int]]:
    """Ranges ``(lo, hi)`` of platoon sizes to draw as one colour each: every size alone when there are at most
    ``most`` of them, else about ``most`` ranges of growing width."""
    sizes = sorted({int(s) for s in sizes})
    if len(sizes) <= most:
        return [(s, s) for s in sizes]
    edges = np.unique(np.rint(np.geomspace(sizes[0], sizes[-1] + 1, most + 1)).astype(np.int64))
    return [(int(a), int(b) - 1) for a, b in zip(edges[:-1], edges[1:]) if b > a]
