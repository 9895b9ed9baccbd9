"""The paper's switched state feedback, as a pure vectorized function.

Arefizadeh, Talebpour, Zelenko, "Platooning in the Presence of a Speed Drop:
A Generalized Control Model", eq. (1), (3), (4).  Vehicles are ordered leader
first; vehicle ``i`` follows vehicle ``i - 1``.  Positions are route
coordinates of the front bumper [m], speeds [m/s], accelerations [m/s^2].

No SUMO import here: the law is tested and reused without a simulator.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

#: Active branch codes returned in :attr:`Feedback.mode`.
SPEED = 0
SPACING = 1
#: Code of a vehicle driven by SUMO's own car-following model (nothing commanded).
SUMO_DRIVEN = 2
MODE_NAMES = np.array(["speed", "spacing", "sumo"])


class Feedback(NamedTuple):
    """Result of :func:`switched_feedback`, one entry per vehicle.

    Attributes
    ----------
    accel : ndarray
        Commanded acceleration u_i [m/s^2].
    mode : ndarray of int8
        Active branch: :data:`SPEED` (|e1| >= |e2|, or no vehicle ahead) or
        :data:`SPACING`.
    speed_error : ndarray
        e1_i = y_i - v_d(x_i) [m/s].
    spacing_error : ndarray
        e2_i = x_{i-1} - x_i - T*y_i [m]; NaN for a vehicle with nothing ahead.
    """

    accel: np.ndarray
    mode: np.ndarray
    speed_error: np.ndarray
    spacing_error: np.ndarray


def predecessor_states(x, y):
    """Position and speed of the vehicle ahead, NaN for the leader.

    Parameters
    ----------
    x, y : array_like
        Route positions [m] and speeds [m/s] ordered leader first.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    x_ahead = np.empty_like(x)
    y_ahead = np.empty_like(y)
    x_ahead[:1] = np.nan
    y_ahead[:1] = np.nan
    x_ahead[1:] = x[:-1]
    y_ahead[1:] = y[:-1]
    return x_ahead, y_ahead


def switched_feedback(x, y, v_d, dv_d, time_headway, x_ahead=None, y_ahead=None,
                      k_speed=1.0, k_spacing=1.0):
    """Switched feedback of the paper, eq. (1), for a whole platoon at once.

    With ``e1 = y - v_d(x)`` and ``e2 = x_ahead - x - T*y``:

    * if ``|e1| >= |e2|`` (a tie goes to the speed branch, as in eq. 1) or the
      vehicle has nothing ahead (the leader): ``u = y*v_d'(x) - k1*e1``,
      so that ``de1/dt = -k1*e1``;
    * otherwise: ``u = (k2*e2 + y_ahead - y) / T``, so that ``de2/dt = -k2*e2``.

    The paper's law is ``k1 = k2 = 1``.

    Parameters
    ----------
    x, y : array_like, shape (n,)
        Route positions [m] and speeds [m/s], leader first.
    v_d, dv_d : array_like, shape (n,)
        Desired speed v_d(x_i) [m/s] and its derivative v_d'(x_i) [1/s].
    time_headway : float or array_like
        Constant time headway T [s] (scalar or per vehicle).
    x_ahead, y_ahead : array_like, optional
        Position and speed of the vehicle each one follows; NaN where there is
        none.  By default the previous entry of ``x``/``y`` (the platoon order).
    k_speed, k_spacing : float or array_like
        Decay rates k1, k2 [1/s] of the two errors.

    Returns
    -------
    Feedback
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    v_d = np.asarray(v_d, dtype=float)
    dv_d = np.asarray(dv_d, dtype=float)
    T = np.asarray(time_headway, dtype=float)
    if x_ahead is None or y_ahead is None:
        x_ahead, y_ahead = predecessor_states(x, y)
    else:
        x_ahead = np.asarray(x_ahead, dtype=float)
        y_ahead = np.asarray(y_ahead, dtype=float)

    e1 = y - v_d
    e2 = x_ahead - x - T * y
    has_ahead = ~np.isnan(e2)
    use_spacing = has_ahead & (np.abs(e1) < np.abs(np.where(has_ahead, e2, 0.0)))

    u_speed = y * dv_d - k_speed * e1
    with np.errstate(invalid="ignore"):
        u_spacing = (k_spacing * e2 + y_ahead - y) / T
    accel = np.where(use_spacing, u_spacing, u_speed)
    mode = use_spacing.astype(np.int8)
    return Feedback(accel, mode, e1, e2)
