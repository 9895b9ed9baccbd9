"""The replica kernel as the unit tests' fake: the real controller on SUMO's position update, without SUMO.

:class:`~sumo_platoon.experiments.replica.ReplicaKernel` (in the package, where
the studies use it too) has just the kernel calls the controller makes.  Unit
tests build a platoon on it here (:func:`replica_platoon`) and check the
controller's step (read, compute, apply) in milliseconds; a SUMO test checks
that it matches SUMO.
"""
from __future__ import annotations

import numpy as np

from sumo_platoon.control import initial_state
from sumo_platoon.experiments.replica import ReplicaError, ReplicaKernel, drive
from sumo_platoon.sumo.plugin import drive_platoon

__all__ = ["ReplicaError", "ReplicaKernel", "drive", "replica_platoon"]


def replica_platoon(profile, n: int, time_headway: float, dt: float, leader_position: float,
                    perturbations=(), options=None, ballistic: bool = False, route_end: float = np.inf):
    """A platoon of n on Gamma* (plus perturbations) under the real controller, on a replica kernel."""
    x0, y0 = initial_state(profile, n, time_headway, leader_position, None, perturbations)
    ids = [f"p.{i + 1}" for i in range(n)]
    kernel = ReplicaKernel(ids, x0, y0, dt, ballistic, route_end)
    ctl = drive_platoon(kernel, ids, profile, time_headway, dt, x0, 5.0, options=options, route_length=route_end)
    return kernel, ctl
