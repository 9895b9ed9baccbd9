"""Work-zone capacity from SUMO's detector readings: pure functions of arrays (docs/capacity.md).

The measures of one run, each from one of SUMO's own outputs:

- **breakdown flow** and **queue-discharge rate** [veh/h/lane], from the
  induction loops past the closure (the counts of each interval) and the
  lane-area detectors upstream of it (the jam length of each interval);
- **travel time** and **delay** [s] per vehicle, from ``tripinfo``;
- the **largest queue** [m], from the lane-area detectors;
- the **smallest TTC** [s] and the **conflicts** below a threshold, from the
  SSM device;
- **fuel** and **CO2** [g per vehicle-km], from SUMO's emission meandata.

The definitions, with the HCM's (capacity = the mean queue-discharge rate):

- an interval *has a queue* when the longest jam upstream of the closure,
  averaged over the interval, is at least ``queue_m``;
- the queue *forms* (breakdown) at the first interval that starts ``persist``
  intervals in a row with a queue;
- the **breakdown flow** is the highest mean flow over ``sustain`` intervals in a
  row before that one, per open lane (from the interval after the one in which
  the first vehicle reached the loops: the road filling up is not a flow it carries);
- the **queue-discharge rate** is the mean flow past the closure over the
  intervals from the breakdown on that have a queue, per open lane.

Also the mean and a Student-t confidence interval over seeds.  No SUMO here.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np


class Discharge(NamedTuple):
    """The closure's flows of one run (veh/h/lane) and when its queue formed."""

    breakdown_flow: float        # [veh/h/lane], NaN when no queue formed or no full window came before it
    discharge_rate: float        # [veh/h/lane], NaN when no queue formed
    breakdown_time: float        # [s] begin of the breakdown interval, NaN when no queue formed
    discharge_intervals: int     # intervals averaged for the discharge rate
    queue_intervals: int         # intervals with a queue, in all


def flows_vph(counts, begin_s, end_s) -> np.ndarray:
    """Flow [veh/h] of each interval from its vehicle count and its bounds [s]."""
    counts = np.asarray(counts, dtype=float)
    return 3600.0 * counts / (np.asarray(end_s, dtype=float) - np.asarray(begin_s, dtype=float))


def aggregate(counts, begin_s, end_s, k: int):
    """Counts and bounds of consecutive groups of ``k`` intervals (a last partial group is dropped)."""
    counts = np.asarray(counts, dtype=float)
    n = len(counts) // k
    c = counts[: n * k].reshape(n, k).sum(axis=1)
    return c, np.asarray(begin_s, dtype=float)[: n * k: k], np.asarray(end_s, dtype=float)[k - 1: n * k: k]


def queue_present(jam_m, queue_m: float) -> np.ndarray:
    """Which intervals have a queue: the longest jam upstream (mean over the interval) is at least ``queue_m``.

    ``jam_m`` is one value per interval, or one row per upstream lane (the longest of them counts).
    """
    jam = np.asarray(jam_m, dtype=float)
    if jam.ndim == 2:
        jam = jam.max(axis=0) if len(jam) else np.zeros(jam.shape[1])
    return jam >= queue_m


def breakdown_index(queue, persist: int) -> int | None:
    """The first interval that starts ``persist`` intervals in a row with a queue (None: the queue never forms)."""
    q = np.asarray(queue, dtype=bool)
    run = 0
    for k, present in enumerate(q):
        run = run + 1 if present else 0
        if run == persist:
            return k - persist + 1
    return None


def highest_sustained(flow, sustain: int) -> float:
    """The highest mean of ``sustain`` consecutive values (NaN when there are fewer)."""
    flow = np.asarray(flow, dtype=float)
    if len(flow) < sustain or sustain < 1:
        return math.nan
    window = np.convolve(flow, np.ones(sustain) / sustain, mode="valid")
    return float(window.max())


def discharge(flow_vph, queue, lanes: int, begin_s, sustain: int = 5, persist: int = 5) -> Discharge:
    """The breakdown flow and queue-discharge rate per open lane (see the module's definitions).

    ``flow_vph`` is the flow past the closure in each interval [veh/h] summed
    over its ``lanes`` open lanes, ``queue`` whether each interval has a queue
    upstream, ``begin_s`` each interval's begin [s].
    """
    flow = np.asarray(flow_vph, dtype=float) / lanes
    q = np.asarray(queue, dtype=bool)
    k = breakdown_index(q, persist)
    if k is None:
        return Discharge(math.nan, math.nan, math.nan, 0, int(q.sum()))
    during = np.flatnonzero(q[k:]) + k
    filled = first_full_interval(flow)
    return Discharge(highest_sustained(flow[filled:k], sustain), float(flow[during].mean()),
                     float(np.asarray(begin_s, dtype=float)[k]), int(len(during)), int(q.sum()))


def peak_flow(flow_vph, lanes: int, sustain: int = 5) -> float:
    """[veh/h/lane] the highest flow past the closure sustained over ``sustain`` intervals, queue or not, from the
    first full interval on.  Without a queue it is a lower bound of the capacity: the closure carried it."""
    flow = np.asarray(flow_vph, dtype=float) / lanes
    return highest_sustained(flow[first_full_interval(flow):], sustain)


def first_full_interval(flow) -> int:
    """The first interval after the one in which the first vehicle reached the loops (the road filling up
    before it is no flow the road could carry)."""
    seen = np.flatnonzero(np.asarray(flow, dtype=float) > 0)
    return int(seen[0]) + 1 if seen.size else 0


class Trips(NamedTuple):
    """Travel time and delay per vehicle [s], over the vehicles that arrived."""

    travel_time: float   # [s] mean of waiting to be inserted + driving the road
    delay: float         # [s] mean of waiting to be inserted + SUMO's time loss
    vehicles: int        # vehicles counted (arrived)


def trips(duration_s, time_loss_s, depart_delay_s, arrived) -> Trips:
    """Mean travel time and delay of the vehicles that arrived (``tripinfo``'s duration, timeLoss, departDelay)."""
    ok = np.asarray(arrived, dtype=bool)
    if not ok.any():
        return Trips(math.nan, math.nan, 0)
    wait = np.asarray(depart_delay_s, dtype=float)[ok]
    return Trips(float(np.mean(np.asarray(duration_s, dtype=float)[ok] + wait)),
                 float(np.mean(np.asarray(time_loss_s, dtype=float)[ok] + wait)), int(ok.sum()))


def largest_queue(max_jam_m) -> float:
    """The largest queue [m]: the longest jam any upstream lane-area detector saw in any interval (0: none)."""
    jam = np.asarray(max_jam_m, dtype=float)
    return float(jam.max()) if jam.size else 0.0


class Conflicts(NamedTuple):
    """Surrogate safety from the SSM device."""

    min_ttc: float      # [s] smallest TTC of any conflict, NaN when none was logged
    below: int          # conflicts whose smallest TTC is below the threshold


def conflicts(ego, foe, time_s, ttc_s, threshold_s: float = 1.5) -> Conflicts:
    """The smallest TTC and the conflicts below ``threshold_s``, each conflict counted once.

    The SSM device logs a conflict once for each of its two vehicles (ego and
    foe swapped, the same time and value of the smallest TTC): those pairs are
    one conflict.  Entries with no TTC (NaN) are not conflicts with a TTC.
    """
    ttc = np.asarray(ttc_s, dtype=float)
    seen: dict[tuple, float] = {}
    for a, b, t, v in zip(ego, foe, np.asarray(time_s, dtype=float), ttc):
        if math.isnan(v):
            continue
        seen[(min(a, b), max(a, b), round(float(t), 3))] = float(v)
    values = np.array(list(seen.values()))
    if not values.size:
        return Conflicts(math.nan, 0)
    return Conflicts(float(values.min()), int((values < threshold_s).sum()))


def per_vehicle_km(mass_mg, distance_m) -> float:
    """Grams per vehicle-kilometre from masses [mg] and the distances driven [m] (NaN for no distance)."""
    total = float(np.sum(np.asarray(distance_m, dtype=float)))
    return float(np.sum(np.asarray(mass_mg, dtype=float))) / total if total > 0 else math.nan


# --- over seeds ----------------------------------------------------------------------------------
def _beta_fraction(a: float, b: float, x: float) -> float:
    """The continued fraction of the regularized incomplete beta function (modified Lentz)."""
    tiny, c, d = 1e-300, 1.0, 1.0 - (a + b) * x / (a + 1.0)
    d = 1.0 / (d if abs(d) > tiny else tiny)
    h = d
    for m in range(1, 300):
        for num in (m * (b - m) * x / ((a + 2 * m - 1) * (a + 2 * m)),
                    -(a + m) * (a + b + m) * x / ((a + 2 * m) * (a + 2 * m + 1))):
            d = 1.0 + num * d
            d = 1.0 / (d if abs(d) > tiny else tiny)
            c = 1.0 + num / c
            c = c if abs(c) > tiny else tiny
            h *= d * c
        if abs(d * c - 1.0) < 1e-15:
            break
    return h


def incomplete_beta(a: float, b: float, x: float) -> float:
    """The regularized incomplete beta function I_x(a, b), 0 <= x <= 1."""
    if x <= 0.0:
        return 0.0
    if x >= 1.0:
        return 1.0
    front = math.exp(math.lgamma(a + b) - math.lgamma(a) - math.lgamma(b) + a * math.log(x) + b * math.log1p(-x))
    if x < (a + 1.0) / (a + b + 2.0):
        return front * _beta_fraction(a, b, x) / a
    return 1.0 - front * _beta_fraction(b, a, 1.0 - x) / b


def student_t_cdf(t: float, df: float) -> float:
    """P(T <= t) for Student's t with ``df`` degrees of freedom."""
    tail = 0.5 * incomplete_beta(df / 2.0, 0.5, df / (df + t * t))
    return 1.0 - tail if t >= 0 else tail


def student_t_quantile(p: float, df: float) -> float:
    """The t with P(T <= t) = p, 0.5 <= p < 1 (bisection on :func:`student_t_cdf`)."""
    lo, hi = 0.0, 1.0
    while student_t_cdf(hi, df) < p:
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if student_t_cdf(mid, df) < p else (lo, mid)
        if hi - lo < 1e-12 * max(1.0, hi):
            break
    return 0.5 * (lo + hi)


class Interval(NamedTuple):
    """The mean of a measure over seeds and its confidence interval (NaN bounds with fewer than 2 values)."""

    mean: float
    low: float
    high: float
    n: int


def mean_interval(values, level: float = 0.95) -> Interval:
    """Mean and the Student-t ``level`` confidence interval of the finite ``values`` (one per seed)."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v)]
    if not v.size:
        return Interval(math.nan, math.nan, math.nan, 0)
    mean = float(v.mean())
    if v.size < 2:
        return Interval(mean, math.nan, math.nan, 1)
    half = student_t_quantile(0.5 + level / 2.0, v.size - 1) * float(v.std(ddof=1)) / math.sqrt(v.size)
    return Interval(mean, mean - half, mean + half, int(v.size))
