"""How close to a crash: surrogate safety measures and string stability, as pure numpy.

Every function takes arrays, one entry per vehicle, of what is ahead of each
vehicle: the bumper gap [m] (NaN: nothing ahead), the vehicle's speed and the
speed of the vehicle ahead [m/s].  No SUMO, no pandas, no files: a run folds
each step's arrays into a :class:`SafetyAccumulator` and a falsifier or a
test calls the same functions on its own arrays.

- :func:`time_gap` and its shares below 0.5 s and 0.8 s (ISO 15622), :func:`time_gap_shares`;
- :func:`time_to_collision` (Hayward 1972) and :func:`drac` (Cooper and Ferguson 1976);
- :func:`rss_safe_distance` and :func:`rss_margin` (Shalev-Shwartz, Shammah and Shashua 2017);
- :class:`SafetyAccumulator`: all of them over a whole run, per vehicle and fleet-wide, in one pass;
- :func:`string_stability`: whether a disturbance grows down a platoon (Ploeg et al. 2014; Feng et al. 2019).

References
----------
.. [1] J. C. Hayward, "Near-miss determination through use of a scale of danger", Highway Research
   Record 384, 1972 (time to collision).
.. [2] D. F. Cooper and N. Ferguson, "Traffic studies at T-junctions. A conflict simulation model",
   Traffic Engineering and Control 17, 1976 (deceleration rate to avoid a crash).
.. [3] ISO 15622, "Intelligent transport systems - Adaptive cruise control systems - Performance
   requirements and test procedures" (smallest selectable time gap 0.8 s).
.. [4] S. Shalev-Shwartz, S. Shammah, A. Shashua, "On a formal model of safe and scalable self-driving
   cars", arXiv:1708.06374, 2017, Definition 1 (safe longitudinal distance).
.. [5] J. Ploeg, N. van de Wouw, H. Nijmeijer, "Lp string stability of cascaded systems: application to
   vehicle platooning", IEEE Trans. Control Systems Technology 22(2), 2014.
.. [6] S. Feng, Y. Zhang, S. E. Li, Z. Cao, H. X. Liu, L. Li, "String stability for vehicular platoon
   control: definitions and analysis methods", Annual Reviews in Control 47, 2019.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from .string_stability import peak_ratios

#: [s] ISO 15622's smallest time gap an ACC may offer.
ISO_15622_TIME_GAP_S = 0.8
#: [s] the time-gap thresholds whose shares of vehicle-time a run reports.
TIME_GAP_THRESHOLDS_S = (0.5, ISO_15622_TIME_GAP_S)
#: The percentiles a run reports: of TTC (the 1st, low is bad) and of DRAC (the 99th, high is bad), both
#: over the closing vehicle-steps.
TTC_PERCENTILE = 1.0
DRAC_PERCENTILE = 99.0
#: Histogram bins per decade for the percentiles (a relative resolution of 10**(1/100) - 1 = 2.3 %), and
#: the decades they span: TTC 0.01 to 1000 s, DRAC 1e-4 to 100 m/s^2 (values outside go in the end bins).
BINS_PER_DECADE = 100
TTC_DECADES = (-2, 3)
DRAC_DECADES = (-4, 2)
#: String stability: the noise floors below which a peak is not a disturbance (spacing error [m], speed
#: deviation [m/s]), and the tolerance on a ratio (1 + tolerance still counts as not growing).
SPACING_FLOOR_M = 0.05
SPEED_FLOOR_MPS = 0.05
#: A peak below this share of the platoon's largest peak is not part of the disturbance either: it is what the
#: road makes every member do by itself (the ramps of v_d, a step's sampling), not what the one ahead passed on.
RELATIVE_FLOOR = 0.1
STRING_TOLERANCE = 0.01
STRING_STABLE = "string stable"
STRING_UNSTABLE = "string unstable"
NO_DISTURBANCE = "no disturbance"


# --- the measures, vehicle by vehicle ---------------------------------------------------------------------
def _arrays(*values):
    return [np.asarray(v, dtype=float) for v in values]


def time_gap(gap_m, speed_mps):
    """Time gap gap / v [s]: how long until the vehicle reaches where the rear of the one ahead is now.

    ISO 15622 calls the bumper gap over the speed the time gap (the paper's time headway T counts the
    spacing front to front, so it also holds the length of the vehicle ahead).

    Parameters
    ----------
    gap_m : array_like
        Bumper gap to the vehicle ahead [m]; NaN where nothing is ahead.
    speed_mps : array_like
        The vehicle's speed [m/s].

    Returns
    -------
    ndarray
        [s]; inf where nothing is ahead or the vehicle stands (it closes no gap).
    """
    gap, v = _arrays(gap_m, speed_mps)
    gap, v = np.broadcast_arrays(gap, v)
    out = np.full(gap.shape, np.inf)
    ok = (v > 0) & ~np.isnan(gap)
    np.divide(gap, v, out=out, where=ok)
    return out


def time_gap_shares(gap_m, speed_mps, thresholds_s=TIME_GAP_THRESHOLDS_S) -> dict:
    """The share of the vehicle-steps given whose time gap gap/v is below each threshold [s].

    Every vehicle-step counts in the denominator, also one with nothing ahead (its time gap is infinite).
    Returns ``{threshold: share}``; NaN shares for no vehicle-step at all.
    """
    tg = time_gap(gap_m, speed_mps).ravel()
    return {float(t): float((tg < t).mean()) if tg.size else math.nan for t in thresholds_s}


def time_to_collision(gap_m, speed_mps, speed_ahead_mps):
    """Time to collision gap / (v - v_ahead) [s] while closing in (Hayward 1972).

    Both vehicles are taken to keep their speeds.  A vehicle that is not faster than the one ahead never
    reaches it.

    Parameters
    ----------
    gap_m : array_like
        Bumper gap [m]; NaN where nothing is ahead.
    speed_mps, speed_ahead_mps : array_like
        Speeds of the vehicle and of the one ahead [m/s].

    Returns
    -------
    ndarray
        [s]; inf where not closing (v <= v_ahead) or nothing is ahead; 0 where closing at a gap <= 0
        (in contact).
    """
    gap, v, va = np.broadcast_arrays(*_arrays(gap_m, speed_mps, speed_ahead_mps))
    closing = _closing(gap, v, va)
    out = np.full(gap.shape, np.inf)
    np.divide(np.maximum(gap, 0.0), v - va, out=out, where=closing)
    return out


def drac(gap_m, speed_mps, speed_ahead_mps):
    """Deceleration rate to avoid a crash (v - v_ahead)^2 / (2 gap) [m/s^2] (Cooper and Ferguson 1976).

    The braking the follower needs, at a constant rate, to come down to the speed of the vehicle ahead
    (which keeps its speed) just as it reaches it.  Parameters are those of :func:`time_to_collision`.

    Returns
    -------
    ndarray
        [m/s^2]; 0 where not closing or nothing is ahead; inf where closing at a gap <= 0.
    """
    gap, v, va = np.broadcast_arrays(*_arrays(gap_m, speed_mps, speed_ahead_mps))
    closing = _closing(gap, v, va)
    out = np.zeros(gap.shape)
    dv = v - va
    with np.errstate(divide="ignore"):
        np.divide(dv * dv, 2.0 * gap, out=out, where=closing & (gap > 0))
    out[closing & (gap <= 0)] = np.inf
    return out


def _closing(gap, v, va):
    """True where something is ahead and the vehicle is faster than it (NaN compares False)."""
    with np.errstate(invalid="ignore"):
        return (v > va) & (gap == gap)


def rss_safe_distance(speed_mps, speed_ahead_mps, response_time_s, accel_max, brake_min, brake_max):
    """RSS's safe longitudinal distance [m] (Shalev-Shwartz, Shammah and Shashua 2017, Definition 1).

    The rear vehicle (speed v) accelerates at most ``accel_max`` during its response time rho, then brakes
    at least ``brake_min``; the front vehicle (speed v_f) brakes at most ``brake_max``.  The gap is safe
    when both can stop without touching::

        d = v rho + accel_max rho^2 / 2 + (v + rho accel_max)^2 / (2 brake_min) - v_f^2 / (2 brake_max)

    clipped at 0.

    Parameters
    ----------
    speed_mps, speed_ahead_mps : array_like
        Speeds of the rear and the front vehicle [m/s].
    response_time_s : float or array_like
        rho [s].
    accel_max : float or array_like
        The rear vehicle's largest acceleration during rho [m/s^2].
    brake_min : float or array_like
        The braking the rear vehicle applies at least after rho [m/s^2] (> 0).
    brake_max : float or array_like
        The front vehicle's hardest braking [m/s^2] (> 0).

    Returns
    -------
    ndarray
        [m]; NaN where a speed is NaN (nothing ahead).
    """
    v, vf = _arrays(speed_mps, speed_ahead_mps)
    rho = np.asarray(response_time_s, dtype=float)
    a = np.asarray(accel_max, dtype=float)
    v_rho = v + rho * a
    d = v * rho + 0.5 * a * rho * rho + v_rho * v_rho / (2.0 * np.asarray(brake_min, dtype=float)) \
        - vf * vf / (2.0 * np.asarray(brake_max, dtype=float))
    return np.maximum(d, 0.0)   # NaN stays NaN


def rss_margin(gap_m, speed_mps, speed_ahead_mps, response_time_s, accel_max, brake_min, brake_max):
    """gap - d_RSS [m]: signed, negative where the gap is below RSS's safe distance; NaN where nothing is ahead.

    Parameters are those of :func:`rss_safe_distance`, and the bumper gap [m].
    """
    return np.asarray(gap_m, dtype=float) - rss_safe_distance(speed_mps, speed_ahead_mps, response_time_s,
                                                              accel_max, brake_min, brake_max)


class RssParameters(NamedTuple):
    """The assumptions of RSS's safe distance (:func:`rss_safe_distance`); the scenario's ``[safety]`` sets them."""

    response_time_s: float   # rho [s]
    accel_max: float         # [m/s^2] the rear vehicle's largest acceleration during rho
    brake_min: float         # [m/s^2] the rear vehicle's braking at least, after rho
    brake_max: float         # [m/s^2] the front vehicle's hardest braking

    def distance(self, speed_mps, speed_ahead_mps):
        """d_RSS [m] (:func:`rss_safe_distance`)."""
        return rss_safe_distance(speed_mps, speed_ahead_mps, *self)


# --- a whole run, in one pass -----------------------------------------------------------------------------
#: The columns of :meth:`SafetyAccumulator.vehicle_table` (``vehicles.csv``), with their units and meanings.
VEHICLE_COLUMNS = {
    "gap_min_m": "smallest bumper gap to whatever is ahead (the head's too: SUMO's leader), m; empty: never "
                 "anything ahead",
    "time_gap_min_s": "smallest time gap gap/v to whatever is ahead, s; empty: never anything ahead",
    "share_time_gap_below_0_5": "share of its vehicle-time with gap/v below 0.5 s",
    "share_time_gap_below_0_8": "share of its vehicle-time with gap/v below 0.8 s (ISO 15622)",
    "share_headway_below_half_t": "share of its vehicle-time with the paper's headway below T/2 (platoon members)",
    "ttc_min_s": "smallest time to collision, s; empty: never closing in",
    "time_ttc_below_s": "seconds with the time to collision below [safety] ttc_threshold",
    "drac_max_mps2": "largest deceleration rate to avoid a crash, m/s^2",
    "share_rss_violation": "share of its vehicle-time with the gap below RSS's safe distance",
    "rss_margin_min_m": "smallest gap - d_RSS, m (negative: below it)",
    "max_spacing_error": "largest |e2|, m (string stability)",
}

#: Per-vehicle counts (vehicle-steps) and extremes an accumulator keeps, and the value each starts from.
_COUNTS = ("steps", "seen_steps", "closing_steps", "gap_below_0_5_steps", "gap_below_0_8_steps",
           "headway_below_half_t_steps", "ttc_below_steps", "rss_violation_steps")
_EXTREMES = (("ttc_min", np.inf, np.fmin), ("drac_max", 0.0, np.fmax), ("rss_margin_min", np.inf, np.fmin),
             ("time_gap_min", np.inf, np.fmin), ("gap_min", np.inf, np.fmin), ("peak_speed_error", 0.0, np.fmax),
             ("peak_spacing_error", 0.0, np.fmax))


class _LogHistogram:
    """Counts of positive values in log-spaced bins (``BINS_PER_DECADE``), for a percentile in one pass."""

    def __init__(self, decades):
        self.lo, hi = decades
        self.bins = (hi - self.lo) * BINS_PER_DECADE
        self.counts = np.zeros(self.bins, dtype=np.int64)

    def add(self, values) -> None:
        if not values.size:
            return
        with np.errstate(divide="ignore", invalid="ignore"):
            k = np.floor((np.log10(values) - self.lo) * BINS_PER_DECADE)
        k = np.clip(np.nan_to_num(k, nan=0.0, posinf=self.bins - 1, neginf=0.0), 0, self.bins - 1)
        self.counts += np.bincount(k.astype(np.int64), minlength=self.bins)

    def percentile(self, q: float) -> float:
        """The q-th percentile (0..100), interpolated in log space inside its bin; NaN with no value."""
        total = int(self.counts.sum())
        if not total:
            return math.nan
        cum = np.cumsum(self.counts)
        rank = q / 100.0 * total
        k = int(np.searchsorted(cum, rank, side="left"))
        k = min(k, self.bins - 1)
        before = cum[k] - self.counts[k]
        frac = (rank - before) / self.counts[k] if self.counts[k] else 0.0
        return float(10.0 ** (self.lo + (k + min(max(frac, 0.0), 1.0)) / BINS_PER_DECADE))


class _StepBlock:
    """The vehicle-steps not folded yet: gap, v, v_ahead, headway, T, e1, e2 of recent steps, one after another,
    with each one's row; ``key`` is the rows of every buffered step while they are one slice (else None)."""

    def __init__(self, samples: int):
        self.samples = samples
        self.buf = np.empty((7, samples))
        self.rows = np.empty(samples, dtype=np.int64)
        self.used = 0
        self.key: slice | None = None
        self.steps = 0

    def room(self, m: int) -> bool:
        """True if ``m`` more vehicle-steps fit."""
        return self.used + m <= self.samples

    def add(self, rows, arrays) -> None:
        """One step of ``m`` vehicles at ``rows`` (a slice or row numbers): its seven arrays (or numbers) copied."""
        m = len(arrays[0])
        at = slice(self.used, self.used + m)
        if isinstance(rows, slice):
            if rows.stop - rows.start != m:
                raise ValueError(f"rows {rows} do not match {m} vehicles")
            self.rows[at] = np.arange(rows.start, rows.stop)
            if self.steps == 0:
                self.key = rows
            elif self.key != rows:
                self.key = None
        else:
            self.rows[at] = rows
            self.key = None
        buf = self.buf[:, at]
        for j, a in enumerate(arrays):
            buf[j] = a
        self.used += m
        self.steps += 1

    def take(self):
        """The buffered columns (shaped (7, steps, vehicles) while ``key`` is a slice), the key, the steps and the
        rows; the block is empty afterwards.  None when it is empty."""
        used, key, steps = self.used, self.key, self.steps
        if not steps:
            return None
        self.used = self.steps = 0
        self.key = None
        columns = self.buf[:, :used]
        if key is not None:   # the same vehicles every step: a (steps, vehicles) block reduced along the steps
            columns = columns.reshape(7, steps, used // steps)
        return columns, key, steps, self.rows[:used]


def step_measures(gap, v, va, headway, T, e1, e2, rss_constants, ttc_threshold_s: float):
    """The measures of vehicle-steps (arrays of any shape): the masks to count, the values whose extremes are kept
    (with the ufunc that keeps them), and TTC, DRAC and the closing mask.  ``rss_constants``: rho, a rho^2/2,
    rho a, 1/(2 b_min), 1/(2 b_max) of RSS's distance."""
    rho, c0, c1, k_min, k_max = rss_constants
    with np.errstate(divide="ignore", invalid="ignore"):
        seen = gap == gap
        dv = v - va
        closing = dv > 0   # False where nothing is ahead (NaN)
        closing &= seen
        ttc = np.divide(np.maximum(gap, 0.0), dv, out=np.full(gap.shape, np.inf), where=closing)
        need = np.divide(dv * dv, 2.0 * gap, out=np.zeros(gap.shape), where=closing)
        contact = closing & (gap <= 0)
        if contact.any():
            need[contact] = np.inf
        tg = np.divide(gap, v, out=np.full(gap.shape, np.inf), where=seen & (v > 0))
        reach = v + c1
        d = v * rho + c0 + reach * reach * k_min - va * va * k_max
        margin = gap - np.maximum(d, 0.0)   # NaN where nothing is ahead
        counts = {"steps": None, "seen_steps": seen, "closing_steps": closing,
                  "gap_below_0_5_steps": tg < TIME_GAP_THRESHOLDS_S[0],
                  "gap_below_0_8_steps": tg < TIME_GAP_THRESHOLDS_S[1],
                  "headway_below_half_t_steps": headway < 0.5 * T,
                  "ttc_below_steps": ttc < ttc_threshold_s, "rss_violation_steps": margin < 0}
    extremes = {"ttc_min": (np.fmin, ttc), "drac_max": (np.fmax, need), "rss_margin_min": (np.fmin, margin),
                "time_gap_min": (np.fmin, tg), "gap_min": (np.fmin, gap), "peak_speed_error": (np.fmax, np.abs(e1)),
                "peak_spacing_error": (np.fmax, np.abs(e2))}
    return counts, extremes, ttc, need, closing


class SafetyAccumulator:
    """The safety measures of every controlled vehicle over a run, folded in step by step.

    One :meth:`update` per step takes that step's arrays for the vehicles driving (any subset, by their
    0-based rows); no second pass over the trajectories and no Python loop over vehicles.  It keeps, per
    vehicle, counts of vehicle-steps (below each threshold, closing, inside RSS's distance) and extremes
    (smallest TTC, time gap and RSS margin, largest DRAC, peak errors), and fleet-wide histograms of TTC
    and DRAC over the closing vehicle-steps for their percentiles.

    A step's arrays are copied into a block of recent steps; the measures are computed and folded for a
    whole block at once (a few dozen array operations per block, not per step).  Counts and extremes do
    not depend on the order they are folded in, so the figures are those of a step-by-step fold.  The
    readers (:meth:`vehicle_table`, :meth:`totals`, :meth:`peaks`) fold what is buffered first.

    Parameters
    ----------
    n : int
        Vehicles (rows); :meth:`grow` makes room for more.
    rss : RssParameters
        RSS's assumptions.
    ttc_threshold_s : float
        [s] the TTC below which a vehicle-step counts as a conflict (1.5 s in most studies).
    step_s : float
        [s] the step length: a vehicle-step is this much vehicle-time.

    Notes
    -----
    Shares are of all vehicle-time of the controlled vehicles, also while nothing is ahead (nothing ahead
    counts as safe: infinite time gap and TTC, no RSS distance to keep).  The TTC percentile and the DRAC
    percentile are of the closing vehicle-steps only (v > v_ahead); ``closing_steps`` says how many.
    """

    #: A block holds at most this many vehicle-steps (about 4 MiB of buffered floats).
    BLOCK_SAMPLES = 2 ** 16

    def __init__(self, n: int, rss: RssParameters, ttc_threshold_s: float, step_s: float):
        self.rss = RssParameters(*map(float, rss))
        rho, a, b_min, b_max = self.rss
        # d_RSS = v rho + a rho^2/2 + (v + rho a)^2 / (2 b_min) - v_f^2 / (2 b_max), its constants once
        self._rss = (rho, 0.5 * a * rho * rho, rho * a, 0.5 / b_min, 0.5 / b_max)
        self.ttc_threshold_s = float(ttc_threshold_s)
        self.step_s = float(step_s)
        self.n = 0
        for name in _COUNTS:
            setattr(self, name, np.zeros(0, dtype=np.int64))
        for name, fill, _ in _EXTREMES:
            setattr(self, name, np.full(0, fill))
        self.ttc_histogram = _LogHistogram(TTC_DECADES)
        self.drac_histogram = _LogHistogram(DRAC_DECADES)
        self._block = _StepBlock(self.BLOCK_SAMPLES)   # the steps not folded yet
        self.grow(n)

    def grow(self, n: int) -> None:
        """Room for n vehicles (vehicles taken over during a run); the arrays double, the figures are kept."""
        if n <= self.n:
            return
        room = self.steps.size
        if n > room:
            self.fold()
            more = max(n, 2 * room) - room
            for name in _COUNTS:
                setattr(self, name, np.concatenate((getattr(self, name), np.zeros(more, dtype=np.int64))))
            for name, fill, _ in _EXTREMES:
                setattr(self, name, np.concatenate((getattr(self, name), np.full(more, fill))))
        self.n = n

    def update(self, rows, gap_m, speed_mps, speed_ahead_mps, headway_s=None, time_headway_s=None,
               speed_error=None, spacing_error=None) -> None:
        """Fold one step in (copied into the block: the caller may reuse its arrays).

        Parameters
        ----------
        rows : slice or array_like of int
            The vehicles' 0-based rows, distinct (a slice when they are consecutive: the cheapest).
        gap_m : ndarray
            Bumper gap to whatever is ahead [m]; NaN: nothing.
        speed_mps, speed_ahead_mps : ndarray
            Speeds of each vehicle and of what is ahead of it [m/s].
        headway_s, time_headway_s : ndarray or float, optional
            The paper's time headway (front-to-front spacing / v) [s] and each vehicle's T [s]: a
            vehicle-step counts as below T/2 where headway < T/2 (NaN: not below).
        speed_error, spacing_error : ndarray, optional
            e1 [m/s] and e2 [m] for the string-stability peaks.
        """
        m = len(gap_m)
        if m > self.BLOCK_SAMPLES:   # more vehicles than a block holds: in parts
            for k in range(0, m, self.BLOCK_SAMPLES):
                part = slice(k, k + self.BLOCK_SAMPLES)
                sub = slice(rows.start + k, min(rows.stop, rows.start + k + self.BLOCK_SAMPLES)) \
                    if isinstance(rows, slice) else np.asarray(rows)[part]
                self.update(sub, *(None if a is None else np.broadcast_to(a, (m,))[part] for a in (
                    gap_m, speed_mps, speed_ahead_mps, headway_s, time_headway_s, speed_error, spacing_error)))
            return
        if not self._block.room(m):
            self.fold()
        if headway_s is None or time_headway_s is None:
            headway_s = time_headway_s = np.nan
        self._block.add(rows, (gap_m, speed_mps, speed_ahead_mps, headway_s, time_headway_s,
                               np.nan if speed_error is None else speed_error,
                               np.nan if spacing_error is None else spacing_error))

    def fold(self) -> None:
        """Compute the buffered steps' measures and fold them into the counts, extremes and histograms."""
        taken = self._block.take()
        if taken is None:
            return
        columns, key, steps, rows = taken
        counts, extremes, ttc, need, closing = step_measures(*columns, self._rss, self.ttc_threshold_s)
        if key is not None:
            for name, mask in counts.items():
                view = getattr(self, name)[key]
                view += mask.sum(axis=0) if mask is not None else steps
            for name, (ufunc, values) in extremes.items():
                view = getattr(self, name)[key]
                ufunc(view, ufunc.reduce(values, axis=0), out=view)
        else:
            n = self.n
            for name, mask in counts.items():
                add = np.bincount(rows, weights=mask, minlength=n) if mask is not None else \
                    np.bincount(rows, minlength=n)
                getattr(self, name)[:n] += add[:n].astype(np.int64)
            for name, (ufunc, values) in extremes.items():
                ufunc.at(getattr(self, name), rows, values)
        if closing.any():
            self.ttc_histogram.add(ttc[closing])
            self.drac_histogram.add(need[closing])

    def vehicle_table(self) -> dict:
        """One entry per vehicle (``vehicles.csv``'s safety columns): shares of its vehicle-time, seconds below
        the TTC threshold, its extremes (NaN where it never had anything ahead), its peak |e2| [m]."""
        self.fold()
        n = self.n
        steps = self.steps[:n]
        with np.errstate(divide="ignore", invalid="ignore"):
            def share(name):
                return np.where(steps > 0, getattr(self, name)[:n] / steps, np.nan)

            def finite(name):
                a = getattr(self, name)[:n]
                return np.where(np.isfinite(a), a, np.nan)

            return {
                "gap_min_m": finite("gap_min"),
                "time_gap_min_s": finite("time_gap_min"),
                "share_time_gap_below_0_5": share("gap_below_0_5_steps"),
                "share_time_gap_below_0_8": share("gap_below_0_8_steps"),
                "share_headway_below_half_t": share("headway_below_half_t_steps"),
                "ttc_min_s": finite("ttc_min"),
                "time_ttc_below_s": self.ttc_below_steps[:n] * self.step_s,
                "drac_max_mps2": np.where(self.seen_steps[:n] > 0, self.drac_max[:n], np.nan),
                "share_rss_violation": share("rss_violation_steps"),
                "rss_margin_min_m": finite("rss_margin_min"),
                "max_spacing_error": self.peak_spacing_error[:n].copy(),
            }

    def peaks(self) -> tuple[np.ndarray, np.ndarray]:
        """Each vehicle's peak |e1| [m/s] and peak |e2| [m] so far (the input of :func:`string_stability`)."""
        self.fold()
        return self.peak_speed_error[:self.n].copy(), self.peak_spacing_error[:self.n].copy()

    def totals(self, rows=None) -> "SafetyTotals":
        """The fleet's figures over the vehicles ``rows`` (default: all); percentiles are always of all."""
        self.fold()
        sel = slice(0, self.n) if rows is None else np.asarray(rows, dtype=np.int64)

        def total(name) -> int:
            return int(getattr(self, name)[sel].sum())

        def extreme(name, reduce) -> float:
            a = getattr(self, name)[sel]
            value = float(reduce(a)) if a.size else math.nan
            return value if math.isfinite(value) else math.nan

        steps = total("steps")

        def share(name) -> float:
            return total(name) / steps if steps else math.nan

        return SafetyTotals(
            vehicle_time_s=steps * self.step_s, share_with_leader=share("seen_steps"),
            share_closing=share("closing_steps"),
            share_time_gap_below_0_5=share("gap_below_0_5_steps"), share_time_gap_below_0_8=share("gap_below_0_8_steps"),
            share_headway_below_half_t=share("headway_below_half_t_steps"),
            time_gap_min_s=extreme("time_gap_min", np.min), gap_min_m=extreme("gap_min", np.min),
            ttc_min_s=extreme("ttc_min", np.min), ttc_p1_s=self.ttc_histogram.percentile(TTC_PERCENTILE),
            time_ttc_below_s=total("ttc_below_steps") * self.step_s, ttc_threshold_s=self.ttc_threshold_s,
            drac_max_mps2=extreme("drac_max", np.max) if total("seen_steps") else math.nan,
            drac_p99_mps2=self.drac_histogram.percentile(DRAC_PERCENTILE),
            share_rss_violation=share("rss_violation_steps"), rss_margin_min_m=extreme("rss_margin_min", np.min))


#: How a group of vehicles' figures come from each vehicle's (:meth:`SafetyAccumulator.vehicle_table`): shares
#: weighted by each vehicle's steps, seconds summed, extremes taken.
_SHARES = ("share_time_gap_below_0_5", "share_time_gap_below_0_8", "share_headway_below_half_t",
           "share_rss_violation")
_LOWEST = ("gap_min_m", "time_gap_min_s", "ttc_min_s", "rss_margin_min_m")


def group_totals(vehicles, steps) -> dict:
    """The figures of a group of vehicles (one platoon's rows of ``vehicles.csv``) from each vehicle's.

    Parameters
    ----------
    vehicles : mapping of column -> array_like
        The columns of :meth:`SafetyAccumulator.vehicle_table` for the group's vehicles.
    steps : array_like
        Each vehicle's steps (``vehicles.csv``'s ``steps``): the weights of its shares.

    Returns
    -------
    dict
        The shares, ``time_ttc_below_s``, ``drac_max_mps2`` and the smallest of ``time_gap_min_s``,
        ``ttc_min_s``, ``rss_margin_min_m`` (NaN where no vehicle has one).  The percentiles need the
        run's histograms: they are not here.
    """
    w = np.asarray(steps, dtype=float)

    def column(name):
        return np.asarray(vehicles[name], dtype=float)

    def share(name):
        a = column(name)
        ok = ~np.isnan(a) & (w > 0)
        return float((a[ok] * w[ok]).sum() / w[ok].sum()) if ok.any() else math.nan

    def reduce(name, fn):
        if name not in vehicles:   # a run folder written before the column
            return math.nan
        a = column(name)
        a = a[~np.isnan(a)]
        return float(fn(a)) if a.size else math.nan

    out = {name: share(name) for name in _SHARES}
    out |= {name: reduce(name, np.min) for name in _LOWEST}
    out["time_ttc_below_s"] = float(np.nansum(column("time_ttc_below_s")))
    out["drac_max_mps2"] = reduce("drac_max_mps2", np.max)
    return out


class SafetyTotals(NamedTuple):
    """A run's safety figures over its controlled vehicles (``summary.json``'s ``safety``)."""

    vehicle_time_s: float              # [s] vehicle-time measured (every controlled vehicle, every step)
    share_with_leader: float           # share of it with something ahead
    share_closing: float               # share of it closing in on the vehicle ahead (v > v_ahead)
    share_time_gap_below_0_5: float    # share with gap / v < 0.5 s
    share_time_gap_below_0_8: float    # share with gap / v < 0.8 s (ISO 15622)
    share_headway_below_half_t: float  # share with the paper's headway below T/2
    time_gap_min_s: float              # [s] smallest gap / v
    gap_min_m: float                   # [m] smallest bumper gap to whatever is ahead
    ttc_min_s: float                   # [s] smallest TTC (NaN: never closing)
    ttc_p1_s: float                    # [s] 1st percentile of TTC over the closing vehicle-steps
    time_ttc_below_s: float            # [s] vehicle-seconds with TTC below the threshold
    ttc_threshold_s: float             # [s] that threshold
    drac_max_mps2: float               # [m/s^2] largest DRAC
    drac_p99_mps2: float               # [m/s^2] 99th percentile of DRAC over the closing vehicle-steps
    share_rss_violation: float         # share with the gap below RSS's safe distance
    rss_margin_min_m: float            # [m] smallest gap - d_RSS (negative: below it)

    def as_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in self._asdict().items()}


def safety_verdict(collisions: int, totals: SafetyTotals, string: str | None = None) -> str:
    """The one line a traffic engineer reads beside the collision count, for example
    ``margin: 0 collisions; 3.1 % of vehicle-time below 0.8 s; min TTC 2.4 s; RSS gap violated 0.5 % of the
    time; string stable``."""
    def pct(share):
        return "n/a" if share is None or not math.isfinite(share) else f"{100.0 * share:.1f} %"

    ttc = "- (nobody closed in)" if not math.isfinite(totals.ttc_min_s) else f"{totals.ttc_min_s:.2f} s"
    parts = [f"{collisions} collision{'s' if collisions != 1 else ''}",
             f"{pct(totals.share_time_gap_below_0_8)} of vehicle-time below {ISO_15622_TIME_GAP_S} s",
             f"min TTC {ttc}", f"RSS gap violated {pct(totals.share_rss_violation)} of the time"]
    if string:
        parts.append(string)
    return "margin: " + "; ".join(parts)


def display_rows(safety: dict | None) -> list[tuple[str, str]]:
    """The rows a run's table (``sumo-platoon run``) and its report show of ``summary.json``'s ``safety``: (label,
    text); none for a summary written before the safety measures."""
    if not safety:
        return []

    def num(v, digits):
        return "-" if v is None else f"{v:.{digits}f}"

    def pct(name):
        return num(None if safety.get(name) is None else 100.0 * safety[name], 2)

    return [   # labels no longer than the run table's others (32 characters)
        ("time gap < 0.5 s / < 0.8 s [%]", f"{pct('share_time_gap_below_0_5')} / {pct('share_time_gap_below_0_8')}"),
        ("min TTC / 1st percentile [s]", f"{num(safety.get('ttc_min_s'), 2)} / {num(safety.get('ttc_p1_s'), 2)}"),
        (f"TTC < {safety.get('ttc_threshold_s', 0):g} s [vehicle-s]", num(safety.get("time_ttc_below_s"), 1)),
        ("max DRAC [m/s^2]", num(safety.get("drac_max_mps2"), 2)),
        ("gap < RSS [%]; min margin [m]", f"{pct('share_rss_violation')}; {num(safety.get('rss_margin_min_m'), 2)}"),
    ]


# --- string stability ---------------------------------------------------------------------------------------
class StringStability(NamedTuple):
    """How a disturbance's peaks grow down one platoon (:func:`string_stability`)."""

    verdict: str                  # STRING_STABLE, STRING_UNSTABLE or NO_DISTURBANCE
    max_ratio: float              # largest consecutive ratio, spacing error and speed deviation together
    max_ratio_spacing: float      # largest peak|e2|_i / peak|e2|_{i-1}
    max_ratio_speed: float        # largest peak|e1|_i / peak|e1|_{i-1}
    growth_spacing: float         # fitted factor per vehicle of peak|e2| (exp of the log-linear slope)
    growth_speed: float           # the same of peak|e1|
    pairs: int                    # consecutive pairs that gave a ratio (predecessor above the noise floor)

    def as_dict(self) -> dict:
        return {k: (None if isinstance(v, float) and math.isnan(v) else v) for k, v in self._asdict().items()}


def growth_per_vehicle(peaks, floor: float) -> float:
    """exp(slope) of log(peak) against the vehicle index, from the first peak above ``floor`` on (needs 3).

    A factor above 1: the peaks grow down the string, on average, by that much per vehicle.
    """
    p = np.asarray(peaks, dtype=float)
    with np.errstate(invalid="ignore"):
        above = np.flatnonzero(p > floor)
    if not above.size:
        return math.nan
    idx = np.arange(above[0], p.size)
    vals = p[idx]
    ok = vals > 0
    if ok.sum() < 3:
        return math.nan
    slope = np.polyfit(idx[ok].astype(float), np.log(vals[ok]), 1)[0]
    return float(math.exp(slope))


def string_stability(peak_spacing_error, peak_speed_error, spacing_floor_m: float = SPACING_FLOOR_M,
                     speed_floor_mps: float = SPEED_FLOOR_MPS, tolerance: float = STRING_TOLERANCE,
                     relative_floor: float = RELATIVE_FLOOR) -> StringStability:
    """The verdict on one platoon from each member's peaks over the disturbance window, leader first.

    The definition is the L-infinity one (Ploeg et al. 2014; Feng et al. 2019, "strict" string stability):
    the platoon is string stable when no member's peak error exceeds its predecessor's,
    ``max_t |z_i(t)| <= max_t |z_{i-1}(t)|`` for the spacing error e2 and for the speed deviation
    e1 = v - v_d(x).  Here that is checked pair by pair on the peaks:

    - the leader has no spacing error (it follows nobody): spacing ratios start at the second follower;
      its speed deviation is the first of the speed ratios;
    - a pair counts only where the predecessor's peak is above the noise floor: the larger of
      ``spacing_floor_m`` (``speed_floor_mps``) and ``relative_floor`` times the platoon's largest peak.  A
      disturbance too small to measure is no disturbance; members ahead of where one starts (ahead of a
      perturbed vehicle) are left out, and so are the small peaks every member makes by itself (the ramps
      of v_d);
    - a ratio up to ``1 + tolerance`` still counts as not growing (peaks sampled once a step).

    Parameters
    ----------
    peak_spacing_error : array_like
        max_t |e2_i| [m] per member, leader first (the leader's NaN).
    peak_speed_error : array_like
        max_t |e1_i| [m/s] per member, leader first.

    Returns
    -------
    StringStability
        ``NO_DISTURBANCE`` where no pair gives a ratio.
    """
    spacing = np.asarray(peak_spacing_error, dtype=float).copy()
    if spacing.size:
        spacing[0] = np.nan   # the leader follows nobody
    speed = np.asarray(peak_speed_error, dtype=float)
    spacing_floor = _floor(spacing, spacing_floor_m, relative_floor)
    speed_floor = _floor(speed, speed_floor_mps, relative_floor)
    r_spacing = peak_ratios(spacing, spacing_floor)
    r_speed = peak_ratios(speed, speed_floor)

    def largest(r) -> float:
        r = r[~np.isnan(r)]
        return float(r.max()) if r.size else math.nan

    pairs = int((~np.isnan(r_spacing)).sum() + (~np.isnan(r_speed)).sum())
    m_spacing, m_speed = largest(r_spacing), largest(r_speed)
    both = [m for m in (m_spacing, m_speed) if not math.isnan(m)]
    top = max(both) if both else math.nan
    if not pairs:
        verdict = NO_DISTURBANCE
    else:
        verdict = STRING_UNSTABLE if top > 1.0 + tolerance else STRING_STABLE
    return StringStability(verdict, top, m_spacing, m_speed, growth_per_vehicle(spacing, spacing_floor),
                           growth_per_vehicle(speed, speed_floor), pairs)


def _floor(peaks, absolute: float, relative: float) -> float:
    """The noise floor of one platoon's peaks: ``absolute``, or ``relative`` times the largest if higher."""
    finite = peaks[np.isfinite(peaks)]
    return max(absolute, relative * float(finite.max())) if finite.size else absolute


def speed_amplitudes(time_s, speed_mps, window_s) -> float:
    """Half the peak-to-peak speed [m/s] of one vehicle over ``window_s`` = (begin, end) [s] (NaN: no sample)."""
    t, v = _arrays(time_s, speed_mps)
    inside = (t >= window_s[0]) & (t <= window_s[1])
    return float(0.5 * (v[inside].max() - v[inside].min())) if inside.any() else math.nan


def oscillation_string_stability(amplitudes_mps, floor_mps: float = SPEED_FLOOR_MPS,
                                 tolerance: float = STRING_TOLERANCE) -> StringStability:
    """String stability at one frequency: whether a leader's steady oscillation grows down the platoon.

    The frequency-domain definition (Ploeg et al. 2014; Feng et al. 2019): the gain |Gamma(j omega)| from a
    member's speed to its follower's is at most 1.  At the one frequency a sinusoidal leader forces, that gain
    is the ratio of consecutive members' speed amplitudes once the oscillation is steady (half its
    peak-to-peak, :func:`speed_amplitudes`).  A ratio up to ``1 + tolerance`` counts as not growing; a
    predecessor's amplitude at or below ``floor_mps`` gives no ratio.

    Parameters
    ----------
    amplitudes_mps : array_like
        Each member's speed amplitude [m/s], leader first.

    Returns
    -------
    StringStability
        ``max_ratio`` and ``max_ratio_speed`` the largest ratio, ``growth_speed`` the fitted factor per vehicle,
        ``pairs`` the ratios measured; no spacing figures (NaN).
    """
    a = np.asarray(amplitudes_mps, dtype=float)
    r = peak_ratios(a, floor_mps)
    r = r[~np.isnan(r)]
    top = float(r.max()) if r.size else math.nan
    verdict = NO_DISTURBANCE if not r.size else STRING_UNSTABLE if top > 1.0 + tolerance else STRING_STABLE
    return StringStability(verdict, top, math.nan, top, math.nan, growth_per_vehicle(a, floor_mps), int(r.size))
