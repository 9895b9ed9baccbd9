"""The actuator and caps stages of a fleet's step, once over all its rows: the commanded speeds.

:class:`Commands` turns the law's accelerations into the speeds sent to SUMO: each actuator model's response
(an automated vehicle's command bounded first), v + a*dt, then the caps: the automated vehicles' catch-up cap,
the collision-avoidance cap of every vehicle (per row its braking and the gap it keeps; off where the braking is
0), each planned lane move's cap.  The logged acceleration becomes the one applied.
"""
from __future__ import annotations

import numpy as np

from ...control.law import Feedback
from ...control.safety import safety_cap
from .drivers import LawOut
from .layout import Layout
from .reading import Reading


class Commands:
    """The actuator and caps stages for a step of ``step_length`` [s]."""

    def __init__(self, step_length: float):
        self.step_length = float(step_length)

    def actuate(self, lay: Layout, read: Reading, fb: Feedback):
        """The commanded speeds [m/s]: v + a*dt (not below 0), a what the actuator models apply (an automated
        vehicle's command bounded first); NaN where SUMO's model drives.  Returns them with the feedback whose
        acceleration is the bounded one."""
        accel = applied = fb.accel
        if read.traffic:
            F = lay.fixed
            bounded, moved = lay.traffic.driver.actuate(lay.traffic.rows["place"], accel[F:])
            if F:
                accel, applied = accel.copy(), accel.copy()
                accel[F:], applied[F:] = bounded, moved
            else:
                accel, applied = bounded, moved
            fb = fb._replace(accel=accel)
        if lay.actuated:
            applied = applied.copy() if applied is fb.accel else applied
            for p, rows in lay.actuated:
                applied[rows] = p.driver.actuate(p.slots, accel[rows])
        command = np.maximum(read.y + applied * self.step_length, 0.0)
        for p, rows in lay.observed:
            command[rows] = np.nan
        return command, fb

    def cap(self, lay: Layout, read: Reading, command, fb: Feedback, out: LawOut, v_d):
        """The automated vehicles' catch-up cap, then the safety cap of every vehicle (per row its braking and the
        gap it keeps; off where the braking is 0), then each lane move's cap; the logged acceleration becomes the
        one applied.  Returns the commands, the feedback and which commands a safety cap lowered (None: none)."""
        y, dt, F = read.y, self.step_length, lay.fixed
        accel = fb.accel
        if read.traffic:
            mine = command[F:]
            c, a = lay.traffic.driver.catch_up(mine, y[F:], accel[F:], v_d[F:])
            if not F:
                command, accel = c, a
            elif c is not mine:
                command, accel = np.concatenate((command[:F], c)), np.concatenate((accel[:F], a))
        before = command
        theirs = read.traffic and lay.traffic.policy.safety_decel > 0
        if lay.caps or theirs:
            command, accel = self._safety(lay, read, command, accel, out)
        for p, r in lay.moving:
            c0 = command[r]
            c, a = c0, accel[r]
            for move in p.road.lane_moves:
                c, a, _ = move.limit(lay.ids[r], read.x[r], y[r], c, a, p.member_lengths, dt)
            if c is not c0:
                command, accel = (command.copy(), accel.copy()) if command is before else (command, accel)
                command[r], accel[r] = c, a
        capped = command < before if command is not before else None
        return command, fb._replace(accel=accel) if accel is not fb.accel else fb, capped

    def _safety(self, lay: Layout, read: Reading, command, accel, out: LawOut):
        """The collision-avoidance cap: each command lowered to the speed from which the vehicle still stops its
        ``cap_min_gap`` behind what is ahead, both braking at its ``safety_decel``, one step late
        (:func:`~sumo_platoon.control.safety.stopping_speed`); the lowered ones counted per platoon and for the
        automated vehicles."""
        store = lay.store
        n = read.x.size
        decel = store.arrays["safety_decel"][:n]
        command, accel, over = safety_cap(command, read.y, accel, out.cap_gap, out.speed_ahead, decel, self.step_length,
                                          store.arrays["cap_min_gap"][:n], where=decel > 0)   # a braking of 0: off
        if over is None:
            return command, accel
        for p, r in lay.capping:
            p.capped_steps += int(np.count_nonzero(over[r]))
        if read.traffic:
            lay.traffic.driver.capped_steps += int(np.count_nonzero(over[lay.fixed:]))
        return command, accel
