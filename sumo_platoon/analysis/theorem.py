"""A run's figures beside the theorem's bounds (pure: the run loop passes what it measured)."""
from __future__ import annotations

import numpy as np

from ..control.law import SPACING, SPEED, delta
from ..control.theorem import Guarantees
from .table import Table

#: Trajectory columns :func:`delta_by_vehicle` reads.
DELTA_COLUMNS = ["vehicle", "index", "e1", "e2", "mode"]


def delta_by_vehicle(chunks):
    """Lemma 1 vehicle by vehicle: delta_i at its first logged sample and at its largest, and its branches.

    ``chunks`` are dicts of :data:`DELTA_COLUMNS` arrays in time order
    (``io.iter_trajectory_columns``).  Returns one row per SUMO vehicle id,
    in the order first seen: ``index``, ``delta0`` (first sample), ``delta_max``,
    ``speed_branch`` and ``spacing_branch`` (whether it ever used each), sorted
    by ``index``; empty when nothing was logged.  (A run keeps the same figures
    while it logs, with :class:`DeltaByVehicle`.)
    """
    import pandas as pd

    parts = []
    for chunk in chunks:
        if not len(chunk["e1"]):
            continue
        mode = np.asarray(chunk["mode"]).astype(str)
        frame = pd.DataFrame({"vehicle": np.asarray(chunk["vehicle"]).astype(str), "index": chunk["index"],
                              "d": delta(chunk["e1"], np.asarray(chunk["e2"], dtype=float)),
                              "speed": mode == "speed", "spacing": mode == "spacing"})
        parts.append(frame.groupby("vehicle", sort=False).agg(
            index=("index", "first"), delta0=("d", "first"), delta_max=("d", "max"),
            speed_branch=("speed", "any"), spacing_branch=("spacing", "any")))
    if not parts:
        return pd.DataFrame(columns=["index", "delta0", "delta_max", "speed_branch", "spacing_branch"])
    both = pd.concat(parts).groupby(level=0, sort=False).agg(
        index=("index", "first"), delta0=("delta0", "first"), delta_max=("delta_max", "max"),
        speed_branch=("speed_branch", "any"), spacing_branch=("spacing_branch", "any"))
    return both.sort_values("index", kind="stable")


class DeltaByVehicle:
    """:func:`delta_by_vehicle` kept up chunk by chunk while a run logs, in numpy: no file read back, no pandas.

    ``add`` takes a chunk of logged rows in time order, vehicles and branches as
    the log's integer codes (``vehicle`` into ``names``, ``mode`` the law's
    :data:`~sumo_platoon.control.law.SPEED` / ``SPACING`` codes); rows later
    than ``until`` [s] (the first collision, once set) are left out.
    :meth:`table` gives the figures of :func:`delta_by_vehicle`, the vehicle
    ids in a column, in the same order.
    """

    def __init__(self, names: list[str]):
        self.names = names
        n = len(names)
        self.first_row = np.full(n, -1, dtype=np.int64)   # row number of each vehicle's first sample
        self.index = np.zeros(n, dtype=np.int64)
        self.delta0 = np.full(n, np.nan)
        self.delta_max = np.full(n, -np.inf)
        self.speed_branch = np.zeros(n, dtype=bool)
        self.spacing_branch = np.zeros(n, dtype=bool)
        self.rows = 0
        self.until: float | None = None

    def add(self, vehicle, index, e1, e2, mode, time) -> None:
        if self.until is not None:
            keep = time <= self.until + 1e-9
            vehicle, index, e1, e2, mode = (a[keep] for a in (vehicle, index, e1, e2, mode))
        if not len(vehicle):
            return
        d = delta(e1, np.asarray(e2, dtype=float))
        order = np.argsort(vehicle, kind="stable")   # each vehicle's first row (np.unique would import numpy.ma)
        step = np.r_[True, vehicle[order][1:] != vehicle[order][:-1]]
        seen, first = vehicle[order][step], order[step]
        new = self.first_row[seen] < 0
        fresh, at = seen[new], first[new]
        self.first_row[fresh] = self.rows + at
        self.index[fresh] = index[at]
        self.delta0[fresh] = d[at]
        np.maximum.at(self.delta_max, vehicle, d)
        self.speed_branch[vehicle[mode == SPEED]] = True
        self.spacing_branch[vehicle[mode == SPACING]] = True
        self.rows += len(vehicle)

    def table(self) -> Table:
        """One row per vehicle logged: ``vehicle``, ``index``, ``delta0``, ``delta_max``, ``speed_branch``,
        ``spacing_branch``, sorted by ``index`` (ties in the order first seen)."""
        logged = np.flatnonzero(self.first_row >= 0)
        logged = logged[np.lexsort((self.first_row[logged], self.index[logged]))]
        return Table({"vehicle": np.array(self.names, dtype=object)[logged], "index": self.index[logged],
                      "delta0": self.delta0[logged], "delta_max": self.delta_max[logged],
                      "speed_branch": self.speed_branch[logged], "spacing_branch": self.spacing_branch[logged]})


def _per_vehicle(per_vehicle) -> Table:
    """:func:`delta_by_vehicle`'s frame (vehicle ids as its index) or :meth:`DeltaByVehicle.table` as a Table."""
    if isinstance(per_vehicle, Table):
        return per_vehicle
    return Table({"vehicle": per_vehicle.index.to_numpy(dtype=object)} | dict(per_vehicle.items()))


#: What rounding alone adds to a delta of positions along kilometres of road [m or m/s].
ROUNDING = 1e-6


def step_tolerance(step_length: float, v_sup: float, lipschitz: float) -> float:
    """How much one step can add to delta at a kink of v_d: 2 M dt sup v_d [m/s], plus :data:`ROUNDING`.

    The feedforward y v_d'(x) is the slope at the start of the step; when the
    step crosses a kink the slope changes by at most 2M over at most dt sup v_d
    metres, so e1 picks up at most that much (the leader of scenario 1: 0.038
    against 2 * 0.02 * 0.1 * 20 = 0.08).
    """
    return 2.0 * float(lipschitz) * float(step_length) * float(v_sup) + ROUNDING


def lemma_1(per_vehicle, tolerance: float) -> dict:
    """Lemma 1's check per vehicle, for ``summary.json``: who let delta grow beyond ``tolerance``, and how.

    A vehicle whose delta grew while it used both branches of the law slid
    along |e1| = |e2| (where the lemma's proof does not apply); one that grew
    on a single branch contradicts the lemma.
    """
    t = _per_vehicle(per_vehicle)
    d0, dmax = t["delta0"].astype(float), t["delta_max"].astype(float)
    speed, spacing = t["speed_branch"].astype(bool), t["spacing_branch"].astype(bool)
    grown = np.flatnonzero(dmax > d0 + tolerance)
    sliding = speed[grown] & spacing[grown]
    out = {"vehicles": int(len(t)), "tolerance": float(tolerance), "grew": int(grown.size),
           "grew_on_one_branch": [str(v) for v in t["vehicle"][grown[~sliding]][:20]],
           "law_drives": bool((speed | spacing).any())}
    if grown.size:
        w = grown[np.argmax((dmax - d0)[grown])]
        out["largest"] = {"vehicle": str(t["vehicle"][w]), "index": int(t["index"][w]),
                          "delta0": float(d0[w]), "delta_max": float(dmax[w])}
    return out


def observed(summary: dict, g: Guarantees, per_vehicle=None,
             step_length: float | None = None) -> dict:
    """The run's figures (from its summary) beside the bounds of :class:`Guarantees`.

    ``per_vehicle`` is :func:`delta_by_vehicle` (or :meth:`DeltaByVehicle.table`) over the logged trajectories
    (None or empty: nothing logged, the Lemma 1 rows stay empty); ``step_length``
    [s] sets :func:`step_tolerance`.
    """
    out = {
        "max_abs_accel": summary.get("max_abs_accel"), "control_bound": g.control_bound,
        # min over the run of x_{i-1} - x_i - offset (min_gap is bumper to bumper)
        "min_spacing": (summary["min_gap"] + g.contact_floor) if summary.get("min_gap") is not None else None,
        "spacing_floor": g.spacing_floor, "collisions": summary.get("collisions"),
    }
    if per_vehicle is not None and len(per_vehicle):
        logged_max_delta = float(np.max(np.asarray(per_vehicle["delta_max"], dtype=float)))
        out["max_delta"] = logged_max_delta
        out["max_delta0"] = g.max_delta0
        out["delta_grew"] = bool(logged_max_delta > g.max_delta0 * (1 + 1e-9) + 1e-9)
        out["lemma_1"] = lemma_1(per_vehicle, step_tolerance(step_length or 0.0, g.v_sup, g.lipschitz))
        # speed signs moved v_d during the run: the lemma is about a v_d fixed in time
        out["lemma_1"]["v_d_moved"] = bool(summary.get("limit_changes"))
    return out
