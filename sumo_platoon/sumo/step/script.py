"""A platoon leader that drives a speed profile in time (``[script]``), not its driver's command.

The fleet computes every member's command as usual; :meth:`LeaderScript.override` then replaces the leader's
commanded speed by the profile's speed at the end of the step and its acceleration by the one that takes it
there, before the apply stage.  So the leader's followers, its driver's records (an actuator's state, the
V2V message its follower receives) and the logs all see the motion the leader really drives.  Under one of
SUMO's models (which commands nothing) the script sets the leader's speed itself, with SUMO's checks off.
"""
from __future__ import annotations

import numpy as np

from ...control.law import Feedback
from ...control.script import Motions


class LeaderScript:
    """The leader ``vehicle`` drives ``motion`` (:class:`~sumo_platoon.control.script.Motions` of one vehicle)."""

    def __init__(self, vehicle: str, motion: Motions, step_length: float):
        self.vehicle = str(vehicle)
        self.motion = motion
        self.step_length = float(step_length)
        self._ids = None        # the layout's ids the row below was found in
        self._row = np.empty(0, dtype=np.int64)
        self._taken = False

    def override(self, kernel, time: float, ids, y, command, fb: Feedback):
        """The commanded speeds [m/s] and the feedback with the leader's entries replaced (copies; the inputs
        are left as they were)."""
        if ids is not self._ids:
            self._ids, self._row = ids, np.flatnonzero(ids == self.vehicle)
        if not self._row.size:
            return command, fb
        if not self._taken:   # SUMO's model of a platoon it drives: its checks off for the leader
            kernel.take_control([self.vehicle])
            self._taken = True
        row = self._row
        v_next = self.motion.speed(time + self.step_length)
        command, accel = command.copy(), fb.accel.copy()
        if np.isnan(command[row]).any():   # SUMO's model drives the platoon: nobody else sets its speed
            kernel.set_speeds([self.vehicle], v_next)
        else:
            command[row] = v_next
        accel[row] = (v_next - y[row]) / self.step_length
        return command, fb._replace(accel=accel)
