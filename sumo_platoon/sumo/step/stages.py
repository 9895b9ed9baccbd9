"""The stages of a fleet's step, each once over all the fleet's rows (:class:`~.layout.Layout` says which stage acts
on which platoon's block; the automated vehicles are the rows after the platoons').

:meth:`~sumo_platoon.sumo.step.fleet.Fleet.step` runs them in one visible sequence: read
(:class:`~.reading.Reader`), road, links and ahead, v_d, estimate and law, feedforward (:class:`Stages`), actuator
and caps (:class:`~.commands.Commands`), apply and the step's state (:class:`Stages`).  No stage writes into
another object: each returns what it found, and the fleet passes it on.  Where the law differs (the chain kernel
on the platoons' blocks, a platoon's own driver, the automated vehicles' law) a stage runs each pass over its
rows; what is the same for every vehicle (the read, SUMO's leaders, the commanded speed, the safety cap, the
apply) runs once over all of them.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ...control.law import SPEED, Feedback
from .drivers import ChainPass, LawOut
from .layout import Layout
from .reading import Reading
from .state import StepState


class Ahead(NamedTuple):
    """The ahead stage's result: each radar platoon's :class:`~.leaders.Ahead` (by platoon), and the automated
    vehicles' links, heads, places in their platoons and what is ahead of them (None: none)."""

    radar: dict
    traffic: tuple | None


class Stages:
    """The road, ahead, v_d, law, feedforward, apply and state stages of a fleet of ``kernel``, for a step of
    ``step_length`` [s] (the read stage is :class:`~.reading.Reader`'s, the actuator and caps
    :class:`~.commands.Commands`')."""

    def __init__(self, kernel, step_length: float):
        self.kernel = kernel
        self.step_length = float(step_length)

    # --- road, ahead, v_d ---------------------------------------------------------------------------------
    def follow_roads(self, lay: Layout, time: float, read: Reading, state_of) -> list:
        """The road stage: limits polled, closures and lane moves asked; the lane-change requests to send."""
        x, y = read.x, read.y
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
            lay.group_moves()
        return requests

    def ahead(self, lay: Layout, time: float, read: Reading, traffic) -> Ahead:
        """The links and ahead stages: what each radar sees, and the automated vehicles' links and what is ahead of
        them (the member ahead from the arrays, anything else from SUMO's leader)."""
        radar, start = {}, 0
        for p, r in lay.radar:
            k = r.stop - r.start
            radar[p] = p.driver.leader.ahead(self.kernel, read.x[r], read.y[r], read.seen[start:start + k],
                                             read.gap[start:start + k])
            start += k
        if not read.traffic:
            return Ahead(radar, None)
        t = slice(lay.fixed, None)
        return Ahead(radar, traffic.ahead(time, read.x[t], read.y[t], read.seen[start:], read.gap[start:]))

    def desired(self, lay: Layout, read: Reading):
        """v_d(x) [m/s] and v_d'(x) [1/s], once for each group of platoons with the same profile, and for the
        automated vehicles on their own profiles."""
        x, F = read.x, lay.fixed
        if not read.traffic and len(lay.profiles) == 1:
            profile = lay.profiles[0][0]
            return profile(x), profile.derivative(x)
        if not F:
            t = lay.traffic.rows
            return lay.traffic.profiles.stack.evaluate(x, t["key"])
        v_d, dv_d = np.empty(x.size), np.empty(x.size)
        for profile, rows in lay.profiles:
            v_d[rows], dv_d[rows] = profile(x[rows]), profile.derivative(x[rows])
        if read.traffic:
            v_d[F:], dv_d[F:] = lay.traffic.profiles.stack.evaluate(x[F:], lay.traffic.rows["key"])
        return v_d, dv_d

    # --- estimate and law ------------------------------------------------------------------------------
    def compute(self, lay: Layout, time: float, read: Reading, v_d, dv_d, ahead: Ahead) -> LawOut:
        """Each pass's estimate and law over its rows: the chain kernel on the blocks of consecutive platoons under
        the paper's law, each other platoon's driver, the automated vehicles' law."""
        x, y = read.x, read.y
        outs = []
        for drive, rows, platoons in lay.passes:
            if isinstance(drive, ChainPass):
                outs.append(drive.compute(x[rows], y[rows], v_d[rows], dv_d[rows]))
                continue
            p = platoons[0]
            seen = ahead.radar.get(p) or p.driver.leader.ahead(self.kernel, x[rows], y[rows])
            outs.append(drive.compute(self.kernel, lay.ids[rows], p.slots, x[rows], y[rows], v_d[rows], dv_d[rows],
                                      p.road.profile, lay.length_ahead[rows], seen))
        if read.traffic:
            t = slice(lay.fixed, None)
            outs.append(lay.traffic.compute(time, x[t], y[t], v_d[t], dv_d[t], ahead.traffic[3], ahead.traffic[0]))
        return outs[0] if len(outs) == 1 else joined(outs)

    def feedforward(self, lay: Layout, fb: Feedback, x) -> Feedback:
        """While a platoon's v_d moves in time, its speed branch adds dv_d/dt (so e1 still decays like exp(-t))."""
        if not lay.feedforward:
            return fb
        accel = fb.accel.copy()
        for road, rows in lay.feedforward:
            accel[rows] += np.where(fb.mode[rows] == SPEED, road.profile.time_derivative(x[rows]), 0.0)
        return fb._replace(accel=accel)

    # --- apply and the state ------------------------------------------------------------------------
    def apply(self, lay: Layout, read: Reading, command, accel, requests, v_d, ahead: Ahead, time: float) -> None:
        """setSpeed for every commanded row; the lane-change requests; each driver's record of the step."""
        kernel, F = self.kernel, lay.fixed
        if read.traffic:
            lay.traffic.guard(read.y[F:], command[F:], ahead.traffic[3])
        if lay.commanded:
            kernel.set_speeds(lay.store.ids, command)
        else:
            for p, rows in zip(lay.live, lay.rows):
                if p.driver.commands:
                    kernel.set_speeds(lay.ids[rows].tolist(), command[rows])
            if read.traffic:
                kernel.set_speeds(lay.traffic.rows.ids, command[F:])
        for ids, lane, duration in requests:
            kernel.change_lanes(ids, lane, duration)
        y = read.y
        for p, rows in lay.committing:
            p.driver.commit(kernel, lay.ids[rows], p.slots, command[rows], y[rows], accel[rows])
        if read.traffic:
            link, head, _, _ = ahead.traffic
            lay.traffic.after(time, y[F:], v_d[F:], command[F:], accel[F:], read.codes, link, head)

    # --- the step's state ---------------------------------------------------------------------------------
    def state(self, lay: Layout, time: float, read: Reading, v_d, fb: Feedback, command, out: LawOut, capped,
              ahead: Ahead) -> StepState:
        """What the step produced, over every row: the platoons' blocks, then the automated vehicles."""
        if not read.traffic:
            return StepState(time, lay.ids, lay.index, read.x, read.y, v_d, fb, command, out.headway, out.gap,
                             out.estimate, capped, lay.number, lay.bounds, tuple(lay.live),
                             ahead_speed=out.speed_ahead)
        F, store = lay.fixed, lay.store
        place = ahead.traffic[2]
        t_ahead = ahead.traffic[3]
        if F:
            index = np.concatenate((lay.index, place))
            codes = np.concatenate((np.full(F, -1, dtype=read.codes.dtype), read.codes))
            ahead_gap = np.concatenate((out.gap[:F], t_ahead.gap))
        else:
            index, codes, ahead_gap = place, read.codes, t_ahead.gap
        return StepState(time, store["ids"].copy(), index, read.x, read.y, v_d, fb, command, out.headway, out.gap,
                         out.estimate, capped, store["number"].copy(), lay.bounds, tuple(lay.live), codes,
                         store["platoon"].copy(), out.speed_ahead, ahead_gap)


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
