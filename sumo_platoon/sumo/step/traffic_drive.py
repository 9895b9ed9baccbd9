"""The estimate, law, actuator and caps stages of the automated vehicles in traffic, and what each applied.

:class:`TrafficDriver` is to the automated vehicles what :class:`~sumo_platoon.sumo.step.drivers.LawDriver`
is to a platoon, with the same models of a real vehicle (``[sensor]``, ``[v2v]``, ``[actuator]``), kept per
vehicle place (:mod:`.rows`):

1. **estimate**: what the law sees (:class:`~sumo_platoon.control.estimate.Estimator`: the sensor's noise and
   delay, the predictor, V2V); a row whose vehicle ahead changed starts its estimate afresh;
2. **law**: the switched feedback with the policy's decay laws (or a user's law) on what it sees, with T for a
   member and ``head_headway`` for a head; a member whose V2V messages are missing (with ``[v2v]``) drives on
   its radar with ``head_headway``, as a CACC falls back to ACC (:meth:`TrafficDriver.compute`);
3. **actuator**: the law's command bounded (``max_accel``, ``cut_in_decel``), then the ``[actuator]`` model
   (saturation, lag) (:meth:`TrafficDriver.actuate`);
4. **caps**: v_d + ``catch_up_speed`` (:meth:`TrafficDriver.catch_up`); the fleet's safety cap, which keeps
   ``min_gap`` behind what is ahead, follows for every controlled vehicle;
5. **commit** (after the apply): the lag's state, the predictor's history, the V2V message.

The fleet runs each stage once over all its rows (:meth:`~sumo_platoon.sumo.step.fleet.Fleet.step`); these are
the automated vehicles' parts of them.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ...control.delay import SOURCE_V2V
from ...control.estimate import Estimator
from ...control.law import DecayLaws, Feedback, closer_than_headway, generalized_feedback, spacing_error
from ...control.options import Actuator, ControlOptions
from ...control.safety import cap_speeds
from .drivers import LawOut
from .sumo_safe_speed import FORGET_BEYOND

#: Numbers that name a vehicle ahead that is not automated (for the estimate's "a new vehicle ahead") start
#: here, above every automated vehicle's number.
_OTHERS = 1 << 40


class Numbering:
    """A number for each name, from ``first`` on, never given twice; :meth:`forget` drops the names whose number is
    no longer held (a name seen again later gets a new number)."""

    def __init__(self, first: int):
        self.of: dict[str, int] = {}
        self.next = int(first)

    def __len__(self) -> int:
        return len(self.of)

    def numbers(self, names) -> list[int]:
        """The number of each name: the one it has, else a new one."""
        of, out = self.of, []
        for name in names:
            k = of.get(name)
            if k is None:
                k = of[name] = self.next
                self.next += 1
            out.append(k)
        return out

    def forget(self, held) -> None:
        """Every name whose number is not in ``held`` (a set) is forgotten."""
        self.of = {name: k for name, k in self.of.items() if k in held}


class Ahead(NamedTuple):
    """What is ahead of each row: front position [m] on the row's own coordinate, speed [m/s], bumper gap [m],
    length [m] (NaN, NaN, NaN, 0: nothing within range); the row of an automated vehicle ahead (-1: none, or
    not ours) and SUMO's ids of what is ahead."""

    x: np.ndarray
    y: np.ndarray
    gap: np.ndarray
    length: np.ndarray
    row: np.ndarray
    ids: list


class TrafficDriver:
    """The law of the automated vehicles, with the realism ``options`` (a
    :class:`~sumo_platoon.control.options.ControlOptions` whose actuator, sensor and V2V settings apply; None:
    exact) and a user's ``law`` (a LawGuard, or None)."""

    def __init__(self, policy, stack, step_length: float, options: ControlOptions | None = None, law=None):
        self.policy = policy
        self.stack = stack
        self.dt = float(step_length)
        self.law = law
        self.laws = DecayLaws(policy.speed_law, policy.speed_gain, policy.speed_scale, policy.spacing_law,
                              policy.spacing_gain, policy.spacing_scale)
        exact = options is None or options.actuates_exactly
        self.actuator = None if exact else Actuator(0, options, self.dt)
        self.estimator = None if options is None or options.senses_exactly else Estimator(0, options, self.dt)
        self.v2v = self.estimator is not None and self.estimator.channel is not None
        self.offset = options.standstill_distance if options is not None and options.standstill else None
        self.capped_steps = 0          # vehicle-steps the safety cap lowered a command (counted by the fleet)
        self.speed_capped_steps = 0    # vehicle-steps the catch-up cap (v_d + catch_up_speed) lowered one
        self.degraded_steps = 0        # member-steps on the radar for want of V2V messages
        self._ahead = np.full(0, -1, dtype=np.int64)    # by place: who was ahead at the last step
        self._degraded = np.zeros(0, dtype=bool)        # by place: on the radar for want of V2V at the last step
        self._others = Numbering(_OTHERS)   # the vehicles seen ahead that are not automated

    @property
    def predicts(self) -> bool:
        """True if the law acts on the predictor's estimate of the present."""
        return self.estimator is not None and self.estimator.predictor is not None

    @property
    def source(self):
        """The predictor's source of the last step per row (``control.delay.SOURCE_*``), or None."""
        return self.estimator.source if self.predicts else None

    def grow(self, n: int) -> None:
        """Room for ``n`` vehicle places."""
        for model in (self.actuator, self.estimator):
            if model is not None:
                model.grow(n)
        more = n - self._ahead.size
        if more > 0:
            self._ahead = np.concatenate((self._ahead, np.full(more, -1, dtype=np.int64)))
            self._degraded = np.concatenate((self._degraded, np.zeros(more, dtype=bool)))

    def enter(self, place: int) -> None:
        """A vehicle takes place ``place``: its models start afresh."""
        for model in (self.actuator, self.estimator):
            if model is not None:
                model.clear([place])
        self._ahead[place] = -1
        self._degraded[place] = False

    # --- the stages ------------------------------------------------------------------------------------
    def compute(self, place, number, x, y, v_d, dv_d, key, ahead: Ahead, link, note_v2v) -> LawOut:
        """Estimate and law for the rows (their model ``place``, fleet ``number``, x, y, v_d, v_d' and profile
        ``key``): ``ahead`` what is ahead of each, ``link`` the row each follows as a platoon member (-1: a head);
        ``note_v2v(rows, degraded)`` is told of members whose V2V messages went missing (True) or came back."""
        p = self.policy
        T = np.where(link >= 0, p.time_headway, p.head_headway)
        offset = 0.0 if self.offset is None else ahead.length + self.offset
        seen = self._estimate(place, number, x, y, ahead, link) if self.estimator is not None else None
        if seen is None:
            xs, ys, xas, yas, v_ds, dv_ds = x, y, ahead.x, ahead.y, v_d, dv_d
        else:
            xs, ys, xas, yas = seen
            v_ds, dv_ds = self.stack.evaluate(xs, key)
            if self.v2v:
                T = np.where(self._degrade(place, link, note_v2v), p.head_headway, T)
        # a head follows what is ahead only while it is closer than its headway; a member its platoon
        follow = (link >= 0) | closer_than_headway(xs, ys, xas, p.head_headway, offset)
        xa_f, ya_f = np.where(follow, xas, np.nan), np.where(follow, yas, np.nan)
        fb = generalized_feedback(xs, ys, v_ds, dv_ds, T, xa_f, ya_f, self.laws, offset)
        if self.law is not None:
            fb = self._users_law(fb, xs, ys, v_ds, dv_ds, T, xa_f, ya_f)
        if seen is not None:   # the errors logged are the true ones
            fb = fb._replace(speed_error=y - v_d,
                             spacing_error=spacing_error(x, y, np.where(follow, ahead.x, np.nan), T, offset))
        member = link >= 0
        with np.errstate(divide="ignore", invalid="ignore"):
            headway = np.where(member, (ahead.x - x) / y, np.nan)
        return LawOut(fb, headway, np.where(member, ahead.gap, np.nan), ahead.gap, ahead.y, self.source)

    def actuate(self, place, accel):
        """The law's command bounded (``max_accel``, ``cut_in_decel``), and what the actuator model applies for
        it [m/s^2]."""
        p = self.policy
        accel = np.clip(accel, -p.max_decel, p.max_accel)
        return accel, (accel if self.actuator is None else self.actuator.apply(place, accel))

    def catch_up(self, command, y, accel, v_d):
        """The catch-up cap: never faster than v_d plus the catch-up speed (a member behind one that catches up
        itself would otherwise add its own margin on top), reached braking at most ``cut_in_decel``."""
        p, dt = self.policy, self.dt
        bound = np.maximum(v_d + p.catch_up_speed, y - p.max_decel * dt)
        command, accel, over = cap_speeds(command, y, accel, bound, dt)
        self.speed_capped_steps += over
        return command, accel

    def _estimate(self, place, number, x, y, ahead: Ahead, link):
        """What the law sees; rows whose vehicle ahead changed start afresh."""
        who = np.where(ahead.row >= 0, number[np.maximum(ahead.row, 0)], -1)
        others = np.flatnonzero((ahead.row < 0) & ~np.isnan(ahead.gap))
        if others.size:
            who[others] = self._others.numbers([ahead.ids[i] for i in others.tolist()])
        self.estimator.restart(place[who != self._ahead[place]])
        self._ahead[place] = who
        if len(self._others) > 2 * self._ahead.size + FORGET_BEYOND:
            self._others.forget(set(self._ahead.tolist()))   # a number no row holds is not compared again
        # V2V: a member hears the member ahead of it (its link); nothing is heard from other vehicles
        sender = np.where(link >= 0, place[np.maximum(link, 0)], -1)
        return self.estimator.estimate(place, x, y, ahead.x, ahead.y, who, sender)

    def _degrade(self, place, link, note_v2v) -> np.ndarray:
        """Members whose V2V messages are missing (radar with the head's headway); the changes recorded."""
        degraded = (link >= 0) & (self.estimator.source != SOURCE_V2V)
        self.degraded_steps += int(np.count_nonzero(degraded))
        turned = np.flatnonzero(degraded != self._degraded[place])
        if turned.size:
            note_v2v(turned, degraded[turned])
        self._degraded[place] = degraded
        return degraded

    def _users_law(self, fb: Feedback, x, y, v_d, dv_d, T, x_ahead, y_ahead) -> Feedback:
        """A user's law in place of the switched feedback: called once for the members (time headway T) and once
        for the heads (``head_headway``), as the law takes one time headway; the errors stay the paper's."""
        accel, mode = np.empty_like(x), np.empty(x.size, dtype=np.int8)
        p = self.policy
        for headway in dict.fromkeys((p.time_headway, p.head_headway)):
            group = np.flatnonzero(T == headway)
            if group.size:
                ones = np.ones(group.size)
                accel[group], mode[group] = self.law(x[group], y[group], v_d[group], dv_d[group], headway,
                                                     x_ahead[group], y_ahead[group], p.speed_gain * ones,
                                                     p.spacing_gain * ones)
        return Feedback(accel, mode, fb.speed_error, fb.spacing_error)

    @property
    def keeps_state(self) -> bool:
        """True if what was applied must be recorded every step (actuator lag, sensor, predictor, V2V)."""
        return self.actuator is not None or self.estimator is not None

    def commit(self, place, command, y, accel) -> None:
        """What was applied this step (``command`` [m/s] from speed ``y``, after the law's ``accel``): the lag's
        state, the predictor's history, the V2V message."""
        applied = (command - y) / self.dt
        if self.actuator is not None:
            self.actuator.commit(place, applied)
        if self.estimator is not None:
            self.estimator.commit(place, accel, applied)
