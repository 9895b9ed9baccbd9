"""A run's figures beside the theorem's bounds (pure: the run loop passes what it measured)."""
from __future__ import annotations

import numpy as np
import pandas as pd

from ..control.law import delta
from ..control.theorem import Guarantees

#: Trajectory columns :func:`delta_by_vehicle` reads.
DELTA_COLUMNS = ["vehicle", "index", "e1", "e2", "mode"]


def delta_by_vehicle(chunks) -> pd.DataFrame:
    """Lemma 1 vehicle by vehicle: delta_i at its first logged sample and at its largest, and its branches.

    ``chunks`` are dicts of :data:`DELTA_COLUMNS` arrays in time order
    (``io.iter_trajectory_columns``).  Returns one row per SUMO vehicle id,
    in the order first seen: ``index``, ``delta0`` (first sample), ``delta_max``,
    ``speed_branch`` and ``spacing_branch`` (whether it ever used each), sorted
    by ``index``; empty when nothing was logged.
    """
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


def lemma_1(per_vehicle: pd.DataFrame, tolerance: float) -> dict:
    """Lemma 1's check per vehicle, for ``summary.json``: who let delta grow beyond ``tolerance``, and how.

    A vehicle whose delta grew while it used both branches of the law slid
    along |e1| = |e2| (where the lemma's proof does not apply); one that grew
    on a single branch contradicts the lemma.
    """
    grown = per_vehicle[per_vehicle["delta_max"] > per_vehicle["delta0"] + tolerance]
    sliding = grown["speed_branch"].astype(bool) & grown["spacing_branch"].astype(bool)
    out = {"vehicles": int(len(per_vehicle)), "tolerance": float(tolerance), "grew": int(len(grown)),
           "grew_on_one_branch": [str(v) for v in grown.index[~sliding.to_numpy()][:20]],
           "law_drives": bool((per_vehicle["speed_branch"] | per_vehicle["spacing_branch"]).any())}
    if len(grown):
        worst = (grown["delta_max"] - grown["delta0"]).idxmax()
        out["largest"] = {"vehicle": str(worst), "index": int(grown.at[worst, "index"]),
                          "delta0": float(grown.at[worst, "delta0"]), "delta_max": float(grown.at[worst, "delta_max"])}
    return out


def observed(summary: dict, g: Guarantees, per_vehicle: pd.DataFrame | None = None,
             step_length: float | None = None) -> dict:
    """The run's figures (from its summary) beside the bounds of :class:`Guarantees`.

    ``per_vehicle`` is :func:`delta_by_vehicle` over the logged trajectories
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
        logged_max_delta = float(per_vehicle["delta_max"].max())
        out["max_delta"] = logged_max_delta
        out["max_delta0"] = g.max_delta0
        out["delta_grew"] = bool(logged_max_delta > g.max_delta0 * (1 + 1e-9) + 1e-9)
        out["lemma_1"] = lemma_1(per_vehicle, step_tolerance(step_length or 0.0, g.v_sup, g.lipschitz))
        # speed signs moved v_d during the run: the lemma is about a v_d fixed in time
        out["lemma_1"]["v_d_moved"] = bool(summary.get("limit_changes"))
    return out
