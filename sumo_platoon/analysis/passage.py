"""What the target curve Gamma* predicts at a fixed place: the passage headway, the flow and the density.

Pure numpy on a :class:`~sumo_platoon.control.profile.SpeedProfile` (piecewise
linear v_d, constant beyond its first and last knot).

The passage headway on Gamma*
-----------------------------
On the target curve every vehicle drives at v_d of its own position and the
vehicle ahead is ``c + T*v_d(x_i)`` in front (c = 0 for the paper's
front-to-front policy, eq. 6-7; c = length + s0 for the standstill policy).
Fix a place l.  When the follower's front reaches l, the front of the vehicle
ahead is at ``l + c + T*v_d(l)``; it passed l earlier and has driven from l to
there at speed v_d, so the two passages at l are

    h(l) = integral from l to l + c + T*v_d(l) of dx / v_d(x)

apart (``X(t + h) - X(t) = c + T*X'(t)`` for the common trajectory X' = v_d(X),
solved for h).  On a flat stretch h = T + c/v, the paper's q = 1/T for c = 0.
On a linear ramp v_d(x) = v_0 - M*(x - l) (M > 0 a drop) and c = 0 the
integral is -ln(1 - M*T)/M whatever v_0, about T*(1 + M*T/2): the paper's
q = 1/T holds on a ramp to about M*T/2 only.  For a piecewise linear v_d the
integral is exact piece by piece: a piece of length dx whose ends have the
speeds a and b takes dx / L(a, b) with L the logarithmic mean (b - a)/ln(b/a).

At l the vehicles pass every h(l) seconds at v_d(l): the flow is q = 1/h(l)
and the time-mean density k = 1/(h(l)*v_d(l)).  An area detector is predicted
the mean of both over its length.  :mod:`sumo_platoon.analysis.verdicts` says
what a measurement that misses this prediction means.
"""
from __future__ import annotations

from typing import NamedTuple

import numpy as np

from ..control.profile import SpeedProfile
from ..control.theorem import steady_density, steady_flow


class Prediction(NamedTuple):
    """What Gamma* and the paper predict at a detector.

    ``flow`` [veh/h] and ``density`` [veh/km] from the exact passage headway;
    ``paper_flow``, ``paper_density`` the paper's steady state q = 1/T,
    k = 1/(T v_d) (with the spacing offset, ``control.theorem.steady_flow``);
    ``sloped`` whether v_d has a slope within a spacing of the detector (where
    the two differ); ``kink`` the route position [m] of the first kink of v_d
    within that reach, NaN if there is none.
    """

    flow: float
    density: float
    paper_flow: float
    paper_density: float
    sloped: bool
    kink: float


# --- travel times on v_d --------------------------------------------------------------------------
def _positive(profile: SpeedProfile) -> None:
    if profile.v_min <= 0:
        raise ValueError(f"v_d must be positive for a passage time: its lowest speed is {profile.v_min:g} m/s")


def _log_mean(a, b):
    """(b - a)/ln(b/a): 1 over the mean of 1/v along a linear piece from a to b; a where a = b."""
    a = np.asarray(a, dtype=float)
    z = np.asarray(b, dtype=float) / a - 1.0
    small = np.abs(z) < 1e-5
    with np.errstate(divide="ignore", invalid="ignore"):
        exact = a * z / np.log1p(np.where(small, 1.0, z))
    return np.where(small, a * (1.0 + z / 2.0 - z * z / 12.0), exact)   # z/ln(1+z) = 1 + z/2 - z^2/12 + ...


def _clock(profile: SpeedProfile, x) -> np.ndarray:
    """tau(x) = integral from the first knot to x of ds / v_d(s) [s] (negative before it)."""
    kx, kv = profile.knots_x, profile.knots_v
    x = np.asarray(x, dtype=float)
    piece = np.concatenate(([0.0], np.cumsum(np.diff(kx) / _log_mean(kv[:-1], kv[1:]))))
    k = np.clip(np.searchsorted(kx, x, side="right") - 1, 0, kx.size - 1)
    s = x - kx[k]
    inside = piece[k] + np.where(s > 0, s, 0.0) / _log_mean(kv[k], profile(np.maximum(x, kx[0])))
    return np.where(x < kx[0], (x - kx[0]) / kv[0], inside)


def travel_time(profile: SpeedProfile, x_from, x_to) -> np.ndarray:
    """Time [s] to drive from ``x_from`` to ``x_to`` [m] at v_d(x): exact for a piecewise linear v_d."""
    _positive(profile)
    return _clock(profile, x_to) - _clock(profile, x_from)


def passage_headway(profile: SpeedProfile, position, time_headway: float, offset: float = 0.0) -> np.ndarray:
    """Exact time headway h(l) [s] at a fixed place l of vehicles on the target curve Gamma*.

    Parameters
    ----------
    profile : SpeedProfile
        v_d(x).
    position : float or array
        The place l along the route [m].
    time_headway : float
        T [s].
    offset : float
        The spacing policy's front-to-front spacing beyond T*v [m]
        (``ControlOptions.spacing_offset``): 0 for the paper's policy.

    Returns
    -------
    ndarray
        h(l) = integral from l to l + offset + T*v_d(l) of dx / v_d(x) [s]: T on flat stretches
        (offset 0), -ln(1 - M*T)/M on a linear ramp of slope -M.
    """
    l = np.asarray(position, dtype=float)
    return travel_time(profile, l, l + offset + time_headway * profile(l))


def linear_ramp_headway(slope: float, time_headway: float) -> float:
    """Closed form of :func:`passage_headway` on a linear ramp: -ln(1 - M*T)/M [s].

    ``slope`` is M = -dv_d/dx [1/s], positive for a drop, negative for a rise;
    T for M = 0.  Needs M*T < 1 (the theorem's hypothesis).
    """
    z = float(slope) * float(time_headway)
    if z >= 1.0:
        raise ValueError(f"M*T = {z:g} is not below 1: no vehicle on Gamma* reaches the place of the one ahead")
    if abs(z) < 1e-6:   # -ln(1 - z)/z = 1 + z/2 + z^2/3 + ...: the log loses all digits for tiny slopes
        return float(time_headway) * (1.0 + z / 2.0 + z * z / 3.0)
    return float(-np.log1p(-z) / float(slope))


# --- the shape of v_d ------------------------------------------------------------------------------
def _flat(a: float, b: float) -> bool:
    """Equal speeds up to the rounding of a written profile (profile.csv holds 10.000000000000005 for 10)."""
    return abs(a - b) <= 1e-9 * max(abs(a), abs(b), 1.0)


def ramps(profile: SpeedProfile) -> list[tuple[float, float, float, float]]:
    """The sloped stretches of v_d, neighbouring pieces merged: ``(x_start, x_end, v_start, v_end)``."""
    kx, kv = profile.knots_x, profile.knots_v
    out: list[list[float]] = []
    for j in range(kx.size - 1):
        if _flat(kv[j], kv[j + 1]):
            continue
        if out and out[-1][1] == kx[j]:
            out[-1][1], out[-1][3] = kx[j + 1], kv[j + 1]
        else:
            out.append([kx[j], kx[j + 1], kv[j], kv[j + 1]])
    return [(float(a), float(b), float(va), float(vb)) for a, b, va, vb in out]


def kinks(profile: SpeedProfile) -> np.ndarray:
    """Route positions [m] where v_d's slope jumps (constant beyond the ends: the end knots count too)."""
    kx, kv = profile.knots_x, profile.knots_v
    dv = np.diff(kv)
    dv = np.where([_flat(a, b) for a, b in zip(kv[:-1], kv[1:])], 0.0, dv)
    slope = np.concatenate(([0.0], dv / np.diff(kx), [0.0]))
    jump = ~np.isclose(slope[1:], slope[:-1], rtol=1e-6, atol=1e-12)
    return kx[jump]


# --- predictions at a detector -----------------------------------------------------------------------
def mean_over_span(f, x0: float, x1: float, knots=(), points: int = 201) -> float:
    """Mean of f (vectorized) over [x0, x1], trapezoids on a grid holding every knot inside; f(x0) for a point."""
    if x1 <= x0:
        return float(np.asarray(f(np.array([x0])))[0])
    k = np.asarray(knots, dtype=float)
    grid = np.union1d(np.linspace(x0, x1, points), k[(k > x0) & (k < x1)])
    y = np.asarray(f(grid), dtype=float)
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(grid)) / (x1 - x0))


def predict_detector(profile: SpeedProfile, x: float, x_end: float, time_headway: float,
                     offset: float = 0.0) -> Prediction:
    """Flow [veh/h] and density [veh/km] that Gamma* gives at a detector over [x, x_end], beside the paper's.

    A loop (x_end = x) at l: q = 3600/h(l), k = 1000/(h(l) v_d(l)).  An area
    detector: the mean of those over its length; the paper's numbers the mean
    of ``steady_flow``, ``steady_density`` over the same span.
    """
    _positive(profile)
    T, c = float(time_headway), float(offset)
    x0, x1 = float(x), max(float(x_end), float(x))
    kx = profile.knots_x

    def headway(s):
        return passage_headway(profile, s, T, c)

    flow = mean_over_span(lambda s: 3600.0 / headway(s), x0, x1, kx)
    density = mean_over_span(lambda s: 1000.0 / (headway(s) * profile(s)), x0, x1, kx)
    paper_flow = mean_over_span(lambda s: 3600.0 * steady_flow(profile(s), T, c), x0, x1, kx)
    paper_density = mean_over_span(lambda s: 1000.0 * steady_density(profile(s), T, c), x0, x1, kx)
    reach = x1 + c + T * float(profile(x1))
    sloped = any(a < reach and b > x0 for a, b, _, _ in ramps(profile))
    near = [k for k in kinks(profile) if x0 < k <= reach]
    return Prediction(flow, density, paper_flow, paper_density, bool(sloped), float(near[0]) if near else float("nan"))


def combine(predictions, weights=None) -> Prediction:
    """One prediction from several (v_d moved during the run): flows as 1 over the mean headway, the rest averaged.

    ``weights`` (default equal) weigh densities and headways alike; ``sloped`` and ``kink`` are the first found.
    """
    p = list(predictions)
    w = np.ones(len(p)) if weights is None else np.asarray(weights, dtype=float)
    w = w / w.sum()

    def flow(values):
        return float(1.0 / np.sum(w / np.asarray(values, dtype=float)))

    kinks_seen = [q.kink for q in p if np.isfinite(q.kink)]
    return Prediction(flow([q.flow for q in p]), float(np.sum(w * [q.density for q in p])),
                      flow([q.paper_flow for q in p]), float(np.sum(w * [q.paper_density for q in p])),
                      any(q.sloped for q in p), kinks_seen[0] if kinks_seen else float("nan"))
