"""Speed profiles in time for scripted vehicles (a test's braking leader, a cutter), as pure numpy.

A scripted vehicle's speed at SUMO time t is

    v(t) = max(0, v_base(t) + A sin(2 pi f (t - t_s)))      for t_s <= t <= t_s + cycles / f (else no sinusoid)

where v_base starts at the vehicle's start speed and integrates a piecewise-constant acceleration (the
``segments`` of :class:`~sumo_platoon.scenario.schema.MotionKeys`: from each entry's ``at`` on, its
``accel``), held at 0 once it reaches 0 while braking.  v_base is piecewise linear: its knots (each segment's
start and each stop) are found once, so a step evaluates every vehicle's speed by one interpolation over
padded arrays, with no loop over vehicles.

:class:`LaneChanges` says when each scripted vehicle starts its one lane change: at ``change_at`` at the
earliest, and where a ``change_gap`` is given, once its bumper gap to ``gap_to`` is at most that.
"""
from __future__ import annotations

import math

import numpy as np

#: [s] the last time a profile is laid out to (SUMO's longest run in the schema).
HORIZON_S = 1e7


def base_knots(start_time: float, start_speed: float, at, accel) -> tuple[np.ndarray, np.ndarray]:
    """The knots (times [s], speeds [m/s]) of v_base from ``start_time`` on: piecewise linear, held at 0 once
    braking reaches 0, extended to :data:`HORIZON_S`.

    Parameters
    ----------
    start_time : float
        [s] the time the vehicle has ``start_speed`` [m/s].
    at, accel : array_like
        Each segment's start [s] (increasing) and acceleration [m/s^2]; before the first, 0.
    """
    at = np.asarray(at, dtype=float)
    accel = np.asarray(accel, dtype=float)
    times, speeds = [float(start_time)], [max(float(start_speed), 0.0)]
    bounds = np.concatenate((at, [HORIZON_S]))
    # the acceleration between consecutive breakpoints: 0 before the first segment
    breaks = np.concatenate(([start_time], bounds[bounds > start_time]))
    for t0, t1 in zip(breaks[:-1], breaks[1:]):
        k = np.searchsorted(at, t0, side="right") - 1
        a = float(accel[k]) if k >= 0 else 0.0
        v0 = speeds[-1]
        if a < 0 and v0 + a * (t1 - t0) < 0:   # it stops inside: a knot where it reaches 0, then 0
            t_stop = t0 + v0 / -a
            if t_stop > times[-1]:
                times.append(t_stop)
                speeds.append(0.0)
            times.append(float(t1))
            speeds.append(0.0)
        else:
            times.append(float(t1))
            speeds.append(v0 + a * (t1 - t0))
    return np.asarray(times), np.asarray(speeds)


class Motions:
    """The speed profiles of several scripted vehicles, evaluated together.

    Parameters
    ----------
    start_time : float
        [s] the SUMO time every vehicle has its start speed.
    start_speeds : array_like
        [m/s], one per vehicle.
    segments : sequence of (at, accel) pairs of sequences
        Each vehicle's segment starts [s] and accelerations [m/s^2].
    sine : sequence of (amplitude [m/s], frequency [Hz], start [s], cycles or None)
        Each vehicle's sinusoid (amplitude 0: none).
    """

    def __init__(self, start_time: float, start_speeds, segments, sine):
        knots = [base_knots(start_time, v, at, a) for v, (at, a) in zip(start_speeds, segments)]
        n, m = len(knots), max((k[0].size for k in knots), default=1)
        self.times = np.full((n, m), HORIZON_S)
        self.speeds = np.zeros((n, m))
        for i, (t, v) in enumerate(knots):   # padded with the last knot repeated
            self.times[i, :t.size], self.times[i, t.size:] = t, t[-1]
            self.speeds[i, :v.size], self.speeds[i, v.size:] = v, v[-1]
        self.rows = np.arange(n)
        sine = list(sine)
        amp = np.array([s[0] for s in sine], dtype=float)
        freq = np.array([s[1] for s in sine], dtype=float)
        start = np.array([s[2] for s in sine], dtype=float)
        cycles = np.array([math.inf if s[3] is None else s[3] for s in sine], dtype=float)
        self.amplitude, self.frequency, self.sine_start = amp, freq, start
        with np.errstate(divide="ignore", invalid="ignore"):
            self.sine_end = np.where(amp > 0, start + cycles / np.where(freq > 0, freq, np.inf), -np.inf)

    @property
    def n(self) -> int:
        return self.rows.size

    def base(self, t: float) -> np.ndarray:
        """v_base [m/s] of every vehicle at time ``t`` [s]."""
        k = np.clip((self.times <= t).sum(axis=1) - 1, 0, self.times.shape[1] - 2)
        t0, t1 = self.times[self.rows, k], self.times[self.rows, k + 1]
        v0, v1 = self.speeds[self.rows, k], self.speeds[self.rows, k + 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.where(t1 > t0, (t - t0) / (t1 - t0), 0.0)
        return v0 + np.clip(w, 0.0, 1.0) * (v1 - v0)

    def speed(self, t: float) -> np.ndarray:
        """v(t) [m/s] of every vehicle: v_base plus the sinusoid while it lasts, never below 0."""
        v = self.base(t)
        if self.amplitude.size:
            on = (t >= self.sine_start) & (t <= self.sine_end)
            v = v + np.where(on, self.amplitude * np.sin(2.0 * np.pi * self.frequency * (t - self.sine_start)), 0.0)
        return np.maximum(v, 0.0)


def motions_of(tables, start_time: float, start_speeds) -> Motions:
    """:class:`Motions` of ``[script]`` / ``[[scripted]]`` tables (their :class:`~sumo_platoon.scenario.schema.MotionKeys`)."""
    return Motions(start_time, start_speeds, [([s.at for s in t.segments], [s.accel for s in t.segments])
                                              for t in tables],
                   [(t.sine_amplitude, t.sine_frequency, t.sine_start, t.sine_cycles) for t in tables])


class LaneChanges:
    """When each scripted vehicle starts its one lane change.

    Parameters
    ----------
    target : array_like of int
        The lane index each changes to; -1: none.
    change_at : array_like
        [s] the earliest time of each change.
    change_gap : array_like
        [m] the bumper gap to its ``gap_to`` at or below which it starts; NaN: no gap rule.
    """

    def __init__(self, target, change_at, change_gap):
        self.target = np.asarray(target, dtype=np.int64)
        self.change_at = np.asarray(change_at, dtype=float)
        self.change_gap = np.asarray(change_gap, dtype=float)
        self.started = self.target < 0   # nothing to start for those

    def due(self, t: float, gaps) -> np.ndarray:
        """Which changes start now, at time ``t`` [s] with these bumper gaps [m] (NaN where not measured); each
        is due once."""
        gaps = np.asarray(gaps, dtype=float)
        with np.errstate(invalid="ignore"):
            gap_ok = np.isnan(self.change_gap) | (gaps <= self.change_gap)
        now = ~self.started & (t >= self.change_at) & gap_ok
        self.started = self.started | now
        return now


def bumper_gap(x_a, len_a, x_b, len_b):
    """The bumper gap [m] between two vehicles on one route coordinate (fronts x [m], lengths [m]), whichever is
    ahead: the front one's rear minus the rear one's front."""
    x_a, x_b = np.asarray(x_a, dtype=float), np.asarray(x_b, dtype=float)
    return np.where(x_a >= x_b, x_a - np.asarray(len_a, dtype=float) - x_b, x_b - np.asarray(len_b, dtype=float) - x_a)
