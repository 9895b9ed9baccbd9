"""Run metrics as pure numpy/pandas functions (no SUMO, no files).

:class:`RunningStats` keeps per-vehicle extremes while the run streams, so
the summary costs no second pass over the trajectories; it needs numpy only.
The other functions work on a trajectories DataFrame (the ``trajectories``
schema).
"""
from __future__ import annotations

import numpy as np

from .table import Table


class RunningStats:
    """Per-vehicle running extremes over a run, updated once per step.

    A step's rows are copied into a block of recent steps; the extremes fold
    a whole block in at once (a few reductions every ``block`` steps instead
    of a dozen small array operations every step).  Extremes of floats do not
    depend on the order they are taken in, so the figures are the same as
    step by step.  Read them through :meth:`frame`, or call :meth:`fold` first.
    """

    #: Floats a block holds (4 per vehicle and step): about 2 MiB.
    BLOCK_FLOATS = 2 ** 18

    #: Each per-vehicle figure and the value it starts from.
    _FILLS = (("headway_min", np.inf), ("headway_max", -np.inf), ("speed_error_max", 0.0), ("accel_abs_max", 0.0),
              ("accel_min", np.inf), ("gap_min", np.inf), ("headway_last", np.nan))

    def __init__(self, n: int, block: int | None = None):
        self.n = n   # vehicles (the arrays may have room for more: see grow)
        self.headway_min = np.full(n, np.inf)
        self.headway_max = np.full(n, -np.inf)
        self.speed_error_max = np.zeros(n)
        self.accel_abs_max = np.zeros(n)
        self.accel_min = np.full(n, np.inf)
        self.gap_min = np.full(n, np.inf)
        self.headway_last = np.full(n, np.nan)
        self.samples = np.zeros(n, dtype=np.int64)
        self.block = block if block is not None else int(min(64, max(1, self.BLOCK_FLOATS // (4 * max(n, 1)))))
        self._buf = np.empty((self.block, 4, n))
        self._rows = 0
        self._key: slice | None = None

    def grow(self, n: int) -> None:
        """Room for n vehicles (vehicles taken over during a run); the figures so far are kept.

        The arrays grow by doubling, so that a vehicle taken over costs the same however many came before it.
        """
        if n <= self.n:
            return
        room = self.headway_min.size
        if n > room:
            self.fold()
            more = max(n, 2 * room) - room
            for name, fill in self._FILLS:
                setattr(self, name, np.concatenate((getattr(self, name), np.full(more, fill))))
            self.samples = np.concatenate((self.samples, np.zeros(more, dtype=np.int64)))
            self._buf = np.empty((self.block, 4, room + more))
        self.n = n

    def update(self, idx, headway, speed_error, accel, gap) -> None:
        """Fold one step in; ``idx`` are the rows' 0-based platoon indices, sorted and distinct.

        NaN headways and gaps (a vehicle with nobody ahead) leave that
        vehicle's extremes unchanged.  The members still driving are
        usually a contiguous block (a slice); a step with another set of
        members than the buffered ones folds the buffer in first.
        """
        key = _as_slice(idx)
        if not isinstance(key, slice):
            self.fold()
            self._update_indexed(key, headway, speed_error, accel, gap)
            return
        if self._rows and (key != self._key or self._rows == self.block):
            self.fold()
        if not self._rows:
            self._key = key
        row = self._buf[self._rows, :, : key.stop - key.start]
        row[0], row[1], row[2], row[3] = headway, speed_error, accel, gap
        self._rows += 1

    def update_at(self, idx, headway, speed_error, accel, gap) -> None:
        """Fold one step in for vehicles ``idx`` in any order (distinct): vehicles that come and go."""
        self.fold()
        self._update_indexed(np.asarray(idx), headway, speed_error, accel, gap)

    def fold(self) -> None:
        """Fold the buffered steps into the extremes."""
        r, key = self._rows, self._key
        if not r:
            return
        self._rows = 0
        b = self._buf[:r, :, : key.stop - key.start]
        h, e1, a, g = b[:, 0], b[:, 1], b[:, 2], b[:, 3]
        for target, ufunc, values in ((self.headway_min, np.fmin, h), (self.headway_max, np.fmax, h),
                                      (self.gap_min, np.fmin, g), (self.accel_min, np.minimum, a),
                                      (self.speed_error_max, np.maximum, np.abs(e1)),
                                      (self.accel_abs_max, np.maximum, np.abs(a))):
            view = target[key]
            ufunc(view, ufunc.reduce(values, axis=0), out=view)
        seen = h == h   # not NaN
        last = r - 1 - np.argmax(seen[::-1], axis=0)   # the last step with a headway, per vehicle
        np.copyto(self.headway_last[key], h[last, np.arange(h.shape[1])], where=seen.any(axis=0))
        self.samples[key] += r

    def _update_indexed(self, key, headway, speed_error, accel, gap) -> None:
        self.headway_min[key] = np.fmin(self.headway_min[key], headway)
        self.headway_max[key] = np.fmax(self.headway_max[key], headway)
        self.headway_last[key] = np.where(np.isnan(headway), self.headway_last[key], headway)
        self.gap_min[key] = np.fmin(self.gap_min[key], gap)
        self.speed_error_max[key] = np.maximum(self.speed_error_max[key], np.abs(speed_error))
        self.accel_abs_max[key] = np.maximum(self.accel_abs_max[key], np.abs(accel))
        self.accel_min[key] = np.minimum(self.accel_min[key], accel)
        self.samples[key] += 1

    def table(self, ids) -> Table:
        """One row per vehicle (``vehicles.csv``)."""
        self.fold()

        def nan_inf(a):
            return np.where(np.isfinite(a), a, np.nan)

        n = self.n
        # copies: a table taken at the first collision must not move on with the run
        return Table({
            "vehicle": np.array(list(ids), dtype=object), "index": np.arange(1, len(ids) + 1),
            "headway_min": nan_inf(self.headway_min[:n]), "headway_max": nan_inf(self.headway_max[:n]),
            "headway_final": self.headway_last[:n].copy(), "max_speed_error": self.speed_error_max[:n].copy(),
            "max_abs_accel": self.accel_abs_max[:n].copy(), "min_accel": nan_inf(self.accel_min[:n]),
            "min_gap": nan_inf(self.gap_min[:n]), "steps": self.samples[:n].copy(),
        })

    def frame(self, ids):
        """:meth:`table` as a pandas DataFrame."""
        return self.table(ids).to_frame()

    @staticmethod
    def summary(per_vehicle) -> dict:
        """Platoon-wide figures for ``summary.json`` (``per_vehicle``: a :meth:`table`, or its DataFrame)."""
        t = Table.of(per_vehicle)
        return {
            "headway_min": _nanmin(t["headway_min"]),
            "headway_max": _nanmax(t["headway_max"]),
            "max_speed_error": _nanmax(t["max_speed_error"]),
            "max_abs_accel": _nanmax(t["max_abs_accel"]),
            "min_gap": _nanmin(t["min_gap"]),
            "last_vehicle": {
                "index": int(t["index"][-1]), "max_speed_error": float(t["max_speed_error"][-1]),
                "headway_min": float(t["headway_min"][-1]), "headway_max": float(t["headway_max"][-1]),
                "headway_final": float(t["headway_final"][-1]),
            },
        }


def _as_slice(idx):
    """Sorted, distinct indices ``idx`` as a slice when they are consecutive, else unchanged."""
    if isinstance(idx, slice):
        return idx
    idx = np.asarray(idx)
    n = idx.size
    if n:
        first, last = int(idx[0]), int(idx[-1])
        if last - first + 1 == n:
            return slice(first, last + 1)
    return idx


def _nanmin(s) -> float:
    s = _present(s)
    return float(s.min()) if len(s) else float("nan")


def _nanmax(s) -> float:
    s = _present(s)
    return float(s.max()) if len(s) else float("nan")


def _present(s) -> np.ndarray:
    s = np.asarray(s, dtype=float)
    return s[~np.isnan(s)]


def decay_envelope_ratio(time, delta, t0=None, rate: float = 1.0):
    """delta(t) / (delta(t0) * exp(-rate*(t - t0))) for one vehicle.

    The theorem (item 1, Lemma 1) says the ratio is 1 while the active error
    is the larger one.  Returns (t, ratio) from ``t0`` (default the first sample).
    """
    time = np.asarray(time, dtype=float)
    delta = np.asarray(delta, dtype=float)
    if t0 is None:
        t0 = time[0]
    sel = time >= t0
    t, d = time[sel], delta[sel]
    envelope = d[0] * np.exp(-rate * (t - t[0]))
    with np.errstate(divide="ignore", invalid="ignore"):
        return t, d / envelope


def headway_band(traj, vehicles=None, t_from: float | None = None) -> tuple[float, float]:
    """Smallest and largest follower headway [s] in a trajectories frame."""
    sel = traj["headway"].notna()
    if vehicles is not None:
        sel &= traj["index"].isin(list(vehicles))
    if t_from is not None:
        sel &= traj["time"] >= t_from
    h = traj.loc[sel, "headway"]
    return float(h.min()), float(h.max())
