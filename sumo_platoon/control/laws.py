"""Example laws for ``[controller] law``: the signature of :func:`~.law.switched_feedback`, arrays in and out.

:func:`linear_acc` is the textbook linear adaptive cruise control with a constant time headway
(Rajamani, *Vehicle Dynamics and Control*, 2nd ed., section 6.5; the ACC of Plexe): cruise
control on v_d(x) when nothing is close ahead, and the constant-time-headway spacing law

    u_follow = (y_ahead - y + lambda*e2) / T,     e2 = x_ahead - x - T*y,

otherwise, the smaller of the two commands winning, as an ACC does.  It differs from the paper's
law in two ways: the switch (the smaller command, not the larger error) and the spacing gain
(lambda = 0.1 1/s by default, a tenth of the paper's k2 = 1).  Use it as

    [controller]
    law = "sumo_platoon.control.laws:linear_acc"

and ``sumo-platoon compare`` runs it as a row beside the paper's law and SUMO's models.

:func:`spacing_first` is the paper's switched feedback with one change: a vehicle closer than its
time headway (e2 < 0) always takes the spacing branch.  In a queue a vehicle drives below v_d
(e1 < 0); the paper's switch then lets it come up to |e1| metres closer than T*y before the
spacing branch takes over (docs/capacity.md measures it).  This law keeps T there.
"""
from __future__ import annotations

import numpy as np

from .law import Feedback, predecessor_states

#: [1/s] lambda of the constant-time-headway spacing law (Plexe's ACC default); ``spacing_gain`` scales it
ACC_LAMBDA = 0.1


def _errors(x, y, v_d, time_headway, x_ahead, y_ahead):
    """y and y_ahead as float arrays (the platoon order where nothing else is ahead), T, e1 and e2."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x_ahead is None or y_ahead is None:
        x_ahead, y_ahead = predecessor_states(x, y)
    T = np.asarray(time_headway, dtype=float)
    e1 = y - np.asarray(v_d, dtype=float)
    e2 = np.asarray(x_ahead, dtype=float) - x - T * y
    return y, np.asarray(y_ahead, dtype=float), T, e1, e2


def linear_acc(x, y, v_d, dv_d, time_headway, x_ahead=None, y_ahead=None, speed_gain=1.0, spacing_gain=1.0):
    """Linear constant-time-headway ACC: the smaller of a cruise and a spacing command.

    * cruise: ``u = y*v_d'(x) - k1*(y - v_d(x))`` with ``k1 = speed_gain`` [1/s];
    * spacing (where something is ahead): ``u = (y_ahead - y + lambda*e2)/T`` with
      ``lambda = ACC_LAMBDA*spacing_gain`` [1/s] and ``e2 = x_ahead - x - T*y`` [m].

    Parameters and return value as :func:`~sumo_platoon.control.law.switched_feedback`: positions [m]
    and speeds [m/s] leader first, v_d [m/s] and v_d' [1/s] at each member, T [s]; the mode is
    ``SPACING`` where the spacing command is the smaller one.
    """
    y, y_ahead, T, e1, e2 = _errors(x, y, v_d, time_headway, x_ahead, y_ahead)
    u_cruise = y * np.asarray(dv_d, dtype=float) - speed_gain * e1
    u_follow = (y_ahead - y + ACC_LAMBDA * np.asarray(spacing_gain) * e2) / T
    following = u_follow < u_cruise   # NaN (nothing ahead) compares False: cruise
    return Feedback(np.where(following, u_follow, u_cruise), following.astype(np.int8), e1, e2)


def spacing_first(x, y, v_d, dv_d, time_headway, x_ahead=None, y_ahead=None, speed_gain=1.0, spacing_gain=1.0):
    """The paper's switched feedback, except that a negative spacing error always takes the spacing branch.

    With ``e1 = y - v_d(x)`` and ``e2 = x_ahead - x - T*y``: the spacing branch
    ``u = (k2*e2 + y_ahead - y)/T`` where ``|e1| < |e2|`` (the paper's switch) or ``e2 < 0`` (closer than
    T*y); else the speed branch ``u = y*v_d'(x) - k1*e1``.  Arguments, units and return value as
    :func:`~sumo_platoon.control.law.switched_feedback`.
    """
    y, y_ahead, T, e1, e2 = _errors(x, y, v_d, time_headway, x_ahead, y_ahead)
    spacing = (np.abs(e1) < np.abs(e2)) | (e2 < 0)   # NaN (nothing ahead) compares False: the speed branch
    u_speed = y * np.asarray(dv_d, dtype=float) - np.asarray(speed_gain) * e1
    u_spacing = (np.asarray(spacing_gain) * e2 + y_ahead - y) / T
    return Feedback(np.where(spacing, u_spacing, u_speed), spacing.astype(np.int8), e1, e2)
