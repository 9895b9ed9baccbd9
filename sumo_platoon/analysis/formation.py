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
