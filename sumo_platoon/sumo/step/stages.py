"""The law stages of the scenario's platoons, over the fleet's arrays (a :class:`~.layout.Layout`).

:class:`PlatoonStages` runs the road, v_d, law, feedforward, actuator, caps and apply stages of
:meth:`~sumo_platoon.sumo.step.fleet.Fleet.step` over the rows the layout gives each platoon: one visible
sequence, whose lists of (platoon, rows) say which platoons each stage acts on.  No stage writes into another
object: each returns what it found, and the fleet passes it on.
"""
from __future__ import annotations

import numpy as np

from ...control.law import SPEED, Feedback
from ...control.safety import safety_cap
from .drivers import ChainPass, LawOut
from .layout import Layout


class PlatoonStages:
    """The stages of the platoons' rows, for ``kernel`` and a step of ``step_length`` [s]."""

    def __init__(self, kernel, step_length: float):
        self.kernel = kernel
        self.step_length = float(step_length)

    def follow_roads(self, lay: Layout, time: float, x, y, state_of) -> list:
        """The road stage: limits polled, closures and lane moves asked; the lane-change requests to send."""
        changed = replanned = False
        for poll in lay.limit_polls:
            lanes, roads, last = poll
            limits = self.kernel.lane_limits(lanes)
            if limits != last:
                poll[2] = limits
                for road in roads:
                    changed |= road.watch_limits(time, limits)
            else:
                for road in roads:
                    if road.blending:
                        changed |= road.watch_limits(time, limits)
        requests: list = []
        for p, rows in lay.following:
            was = state_of(p)
            last = None if was is None else (was.x, was.speed)
            new_lanes, asked = p.road.follow(self.kernel, time, lay.ids[rows], x[rows], y[rows],
                                             p.member_lengths, self.step_length, last)
            replanned |= new_lanes
            requests += asked
        if changed or replanned:
            lay.group_profiles()
        if replanned:
            lay.group_limit_polls()
        return requests

    def compute(self, lay: Layout, x, y, v_d, dv_d) -> LawOut:
        """Each pass's ahead, estimate and law over its rows."""
        outs = []
        for drive, rows, platoons in lay.passes:
            if isinstance(drive, ChainPass):
                outs.append(drive.compute(x[rows], y[rows], v_d[rows], dv_d[rows]))
            else:
                p = platoons[0]
                outs.append(drive.compute(self.kernel, lay.ids[rows], p.slots, x[rows], y[rows], v_d[rows],
                                          dv_d[rows], p.road.profile, lay.length_ahead[rows]))
        return outs[0] if len(outs) == 1 else joined(outs)

    def desired(self, lay: Layout, x):
        """v_d(x) [m/s] and v_d'(x) [1/s], once for each group of platoons with the same profile."""
        if len(lay.profiles) == 1:
            profile = lay.profiles[0][0]
            return profile(x), profile.derivative(x)
        v_d, dv_d = np.empty(x.size), np.empty(x.size)
        for profile, rows in lay.profiles:
            v_d[rows], dv_d[rows] = profile(x[rows]), profile.derivative(x[rows])
        return v_d, dv_d

    def feedforward(self, lay: Layout, fb: Feedback, x) -> Feedback:
        """While a platoon's v_d moves in time, its speed branch adds dv_d/dt (so e1 still decays like exp(-t))."""
        if not lay.feedforward:
            return fb
        accel = fb.accel.copy()
        for road, rows in lay.feedforward:
            accel[rows] += np.where(fb.mode[rows] == SPEED, road.profile.time_derivative(x[rows]), 0.0)
        return fb._replace(accel=accel)

    def actuate(self, lay: Layout, y, accel):
        """The commanded speeds [m/s]: v + a*dt (not below 0), a the actuator model's response; NaN where SUMO's
        model drives."""
        applied = accel
        if lay.actuated:
            applied = accel.copy()
            for p, rows in lay.actuated:
                applied[rows] = p.driver.actuate(p.slots, accel[rows])
        command = np.maximum(y + applied * self.step_length, 0.0)
        for p, rows in lay.observed:
            command[rows] = np.nan
        return command

    def cap(self, lay: Layout, x, y, command, fb: Feedback, out: LawOut):
        """The safety cap, then each lane move's cap; the logged acceleration becomes the one applied."""
        capped = None
        dt = self.step_length
        for p, rows in lay.capping:
            b = p.driver.safety_decel
            c0 = c = command[rows]
            a = fb.accel[rows]
            if b > 0:
                c, a, n = safety_cap(c, y[rows], a, out.cap_gap[rows], out.speed_ahead[rows], b, dt)
                p.capped_steps += n
            for move in p.road.lane_moves:
                c, a, _ = move.limit(lay.ids[rows], x[rows], y[rows], c, a, p.member_lengths, dt)
            if c is not c0:
                lowered = c < c0
                if capped is None:
                    capped = np.zeros(command.size, dtype=bool)
                    command, fb = command.copy(), fb._replace(accel=fb.accel.copy())
                capped[rows] = lowered
                command[rows] = c
                fb.accel[rows] = a
        return command, fb, capped

    def apply(self, lay: Layout, command, y, accel, requests) -> None:
        """setSpeed for every commanded member; the lane-change requests; each driver's record of the step."""
        kernel = self.kernel
        if lay.commanded:
            kernel.set_speeds(lay.id_list, command)
        else:
            for p, rows in zip(lay.live, lay.rows):
                if p.driver.commands:
                    kernel.set_speeds(lay.ids[rows].tolist(), command[rows])
        for ids, lane, duration in requests:
            kernel.change_lanes(ids, lane, duration)
        for p, rows in lay.committing:
            p.driver.commit(kernel, lay.ids[rows], p.slots, command[rows], y[rows], accel[rows])


def joined(outs: list[LawOut]) -> LawOut:
    """The outputs of several passes, one after another, as one."""
    fb = Feedback(*(np.concatenate([o.feedback[j] for o in outs]) for j in range(4)))
    speed_ahead = None
    if any(o.speed_ahead is not None for o in outs):
        speed_ahead = np.concatenate([o.speed_ahead if o.speed_ahead is not None else np.full(o.gap.size, np.nan)
                                      for o in outs])
    estimate = None
    if any(o.estimate is not None for o in outs):
        estimate = np.concatenate([o.estimate if o.estimate is not None else np.zeros(o.gap.size, dtype=np.int8)
                                   for o in outs])
    return LawOut(fb, np.concatenate([o.headway for o in outs]), np.concatenate([o.gap for o in outs]),
                  np.concatenate([o.cap_gap for o in outs]), speed_ahead, estimate)
