"""A run's figures beside the theorem's bounds (pure: the run loop passes what it measured)."""
from __future__ import annotations

import numpy as np

from ..control.law import delta
from ..control.theorem import Guarantees


def max_delta(chunks) -> float | None:
    """Largest delta = max(|e1|, |e2|) over chunks of logged errors (dicts with ``e1``, ``e2``); None if empty."""
    best = None
    for chunk in chunks:
        e1, e2 = chunk["e1"], chunk["e2"]
        if len(e1):
            m = float(np.max(delta(e1, np.asarray(e2, dtype=float))))
            best = m if best is None else max(best, m)
    return best


def observed(summary: dict, g: Guarantees, logged_max_delta: float | None = None) -> dict:
    """The run's figures (from its summary) beside the bounds of :class:`Guarantees`.

    ``logged_max_delta`` is :func:`max_delta` over the logged trajectories
    (None: nothing logged, the Lemma 1 row stays empty).
    """
    out = {
        "max_abs_accel": summary.get("max_abs_accel"), "control_bound": g.control_bound,
        # min over the run of x_{i-1} - x_i - offset (min_gap is bumper to bumper)
        "min_spacing": (summary["min_gap"] + g.contact_floor) if summary.get("min_gap") is not None else None,
        "spacing_floor": g.spacing_floor, "collisions": summary.get("collisions"),
    }
    if logged_max_delta is not None:
        out["max_delta"] = logged_max_delta
        out["max_delta0"] = g.max_delta0
        out["delta_grew"] = bool(logged_max_delta > g.max_delta0 * (1 + 1e-9) + 1e-9)
    return out
