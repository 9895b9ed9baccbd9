"""Speed caps that keep a vehicle able to stop in time (pure numpy).

Two parts of the controller lower the law's command to a safe speed: the
collision-avoidance cap (behind whatever the radar sees) and a lane move
waiting before a closed lane's end.  Both use :func:`stopping_speed` and
:func:`cap_speeds`.  A user's law is bounded by what the vehicle can do
(:func:`bound_accel`).
"""
from __future__ import annotations

import numpy as np

#: [m/s^2] the accel, decel and emergencyDecel of the paper's vType (``sumo.prepare.models.paper_vtype``): the
#: most a platoon vehicle may speed up or brake.  SUMO does not enforce them under speed mode 0, so a
#: user's law is bounded by them (:class:`~.user_law.LawGuard`).
VTYPE_ACCEL_LIMIT = 50.0


def bound_accel(accel: np.ndarray, max_accel: float, max_decel: float):
    """Accelerations [m/s^2] clipped to ``[-max_decel, max_accel]``, and how many were clipped.

    The array itself when none is outside (no copy).
    """
    outside = (accel > max_accel) | (accel < -max_decel)
    if not outside.any():
        return accel, 0
    return np.clip(accel, -max_decel, max_accel), int(outside.sum())


def stopping_speed(gap, speed_ahead, decel: float, dt: float):
    """Highest speed [m/s] from which a vehicle stops behind one driving ``speed_ahead`` ``gap`` metres ahead.

    Both brake at ``decel`` [m/s^2], the one behind one step ``dt`` [s] late:
    ``-b*dt + sqrt((b*dt)^2 + v_ahead^2 + 2*b*gap)``.  Its stopping distance
    (one step of reaction plus braking) then fits in the gap plus the
    stopping distance of the vehicle ahead.  A negative gap counts as 0; a
    NaN gap or speed (nothing ahead) gives NaN.  ``decel`` may be one number or one per vehicle.
    """
    b = float(decel) if np.ndim(decel) == 0 else np.asarray(decel, dtype=float)
    with np.errstate(invalid="ignore"):
        return -b * dt + np.sqrt((b * dt) ** 2 + np.asarray(speed_ahead) ** 2 + 2 * b * np.maximum(gap, 0.0))


def cap_speeds(command, speed, accel, safe, dt: float, where=None):
    """Commands lowered to ``safe`` where they exceed it; the acceleration that is then applied.

    Parameters
    ----------
    command, speed, accel : ndarray
        Commanded speed for the next step [m/s], current speed [m/s] and the
        law's acceleration [m/s^2], per vehicle.
    safe : ndarray
        The cap [m/s]; NaN caps nothing.
    dt : float
        Step length [s].
    where : ndarray of bool, optional
        Only these vehicles are capped.

    Returns
    -------
    command, accel : ndarray
        Unchanged arrays when nothing is capped.
    capped : int
        How many vehicles were capped.
    """
    command, accel, over = capped_speeds(command, speed, accel, safe, dt, where)
    return command, accel, 0 if over is None else int(over.sum())


def capped_speeds(command, speed, accel, safe, dt: float, where=None):
    """:func:`cap_speeds`, with which vehicles were capped: a mask, or None when none was."""
    over = np.isfinite(safe) & (command > safe)
    if where is not None:
        over &= where
    if not over.any():
        return command, accel, None
    command = np.where(over, np.maximum(safe, 0.0), command)
    accel = np.where(over, (command - speed) / dt, accel)
    return command, accel, over


def safety_cap(command, speed, accel, gap, speed_ahead, decel, dt: float, min_gap=0.0, where=None):
    """The collision-avoidance cap of every controlled vehicle: the command lowered to the speed from which it
    still stops ``min_gap`` [m] behind what is ahead (``gap`` [m] bumper to bumper, ``speed_ahead`` [m/s]), both
    braking at ``decel`` [m/s^2], one step ``dt`` [s] late (:func:`stopping_speed`, :func:`capped_speeds`).
    ``decel`` and ``min_gap`` may be one number or one per vehicle; ``where``: only these vehicles are capped.

    Returns the commands, the accelerations and which were lowered (a mask; None: none).
    """
    return capped_speeds(command, speed, accel, stopping_speed(gap - min_gap, speed_ahead, decel, dt), dt, where)
