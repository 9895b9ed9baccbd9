"""What the target curve predicts at a fixed place, and verdicts that say what a miss means.

Pure numpy: v_d is given by its knots (``knots_x`` [m], ``knots_v`` [m/s],
the columns of ``profile.csv``), piecewise linear between them and constant
beyond the first and the last knot.

The passage headway on Gamma*
-----------------------------
On the target curve every vehicle drives at v_d of its own position and the
vehicle ahead is ``T*v_d(x_i)`` in front (the paper's front-to-front policy,
eq. 6-7).  Take a fixed place l.  When the follower's front reaches l, the
front of the vehicle ahead is at ``l + T*v_d(l)``; it passed l earlier, and it
has since driven from l to ``l + T*v_d(l)`` at speed v_d.  So the time between
the two passages at l is

    h(l) = integral from l to l + T*v_d(l) of dx / v_d(x),

the time a vehicle on X' = v_d(X) needs to cover the follower's spacing (this
is ``X(t + h) - X(t) = T*X'(t)`` solved for h).  On a flat stretch h = T.  On a
linear ramp v_d(x) = v_0 - M*(x - l) (M > 0 for a drop) the integral is
-ln(1 - M*T)/M whatever v_0, about T*(1 + M*T/2): the paper's q = 1/T holds
on a ramp to about M*T/2 only.  In general the integral is exact segment by
segment, dx / (log mean of the speeds at the segment's ends).

At the place l the flow is q = 1/h(l) and, since the vehicles cross l at
v_d(l), the time-mean density is k = q / v_d(l) = 1/(h(l)*v_d(l)); on a flat
stretch both are the paper's 1/T and 1/(T*v_d) (eq. 8-9).

The verdicts
------------
A measurement is judged against that local prediction with the tolerances of
``[detectors]``; where it misses, :func:`detector_verdict` says whether the
theory predicts the miss (see ``docs/verdicts.md`` for each reason).
"""
from __future__ import annotations

from typing import Mapping, NamedTuple

import numpy as np

#: Verdict states, in the order a table sorts them.
HOLDS, PREDICTED, FAILS, NOT_REACHED = "holds", "predicted", "fails", "not reached"
#: States of the theorem table only: a hypothesis that does not hold, a figure the run did not record.
NOT_MET, NO_DATA = "not met", "no data"
VERDICT_STATES = (HOLDS, PREDICTED, FAILS, NOT_REACHED, NOT_MET, NO_DATA)

#: Headings of docs/verdicts.md; a verdict's ``anchor`` is one of them.
ANCHORS = {
    "holds": "What \"holds\" means",
    "ramp-flow": "On a ramp: between the target curve and 1/T",
    "kink": "Lemma 1 at the kinks of v_d",
    "spacing-floor": "The spacing floor assumes delta never grows",
    "not-reached": "Not reached",
    "fails": "What \"fails\" means",
    "hypothesis": "A hypothesis that is not met",
}


class Verdict(NamedTuple):
    """One verdict: ``state`` (see :data:`VERDICT_STATES`), a one-line ``reason``, a docs ``anchor``."""

    state: str
    reason: str
    anchor: str


class Prediction(NamedTuple):
    """What Gamma* and the paper predict at a detector.

    ``flow`` [veh/h] and ``density`` [veh/km] from the exact passage headway
    ``headway`` [s]; ``paper_flow``, ``paper_density`` the paper's 1/T and
    1/(T v_d); ``sloped`` whether v_d has a slope within a spacing of the
    detector (where the two differ); ``kink`` the route position [m] of a kink
    of v_d within a spacing ahead of the detector, or NaN.
    """

    flow: float
    density: float
    headway: float
    paper_flow: float
    paper_density: float
    sloped: bool
    kink: float


# --- v_d from its knots --------------------------------------------------------------
def _knots(knots_x, knots_v) -> tuple[np.ndarray, np.ndarray]:
    x = np.asarray(knots_x, dtype=float).ravel()
    v = np.asarray(knots_v, dtype=float).ravel()
    if x.size == 0 or x.size != v.size:
        raise ValueError(f"v_d needs as many speeds as knots and at least one: got {x.size} knots, {v.size} speeds")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v))):
        raise ValueError("v_d's knots and speeds must be finite")
    if np.any(np.diff(x) < 0):
        raise ValueError("v_d's knots must be sorted along the route")
    if np.any(v <= 0):
        raise ValueError(f"v_d must be positive for a passage time: its lowest knot speed is {v.min():g} m/s")
    return x, v


def desired_speed(x, knots_x, knots_v) -> np.ndarray:
    """v_d(x) [m/s]: linear between the knots, constant beyond the ends."""
    kx, kv = _knots(knots_x, knots_v)
    return np.interp(np.asarray(x, dtype=float), kx, kv)


def _log_mean(a, b):
    """(b - a) / ln(b/a), the speed whose reciprocal is the mean of 1/v over a linear segment; a where a = b."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    r = b / a
    z = r - 1.0
    small = np.abs(z) < 1e-5
    with np.errstate(divide="ignore", invalid="ignore"):
        exact = (b - a) / np.log(np.where(small, 2.0, r))
    # series of z / ln(1 + z) = 1 + z/2 - z^2/12 + ...
    return np.where(small, a * (1.0 + z / 2.0 - z * z / 12.0), exact)


def _elapsed(x, kx, kv) -> np.ndarray:
    """tau(x) = integral from kx[0] to x of ds / v_d(s) [s] (negative before the first knot)."""
    x = np.asarray(x, dtype=float)
    seg_dx = np.diff(kx)
    seg_t = np.where(seg_dx > 0, seg_dx / _log_mean(kv[:-1], kv[1:]), 0.0)
    cum = np.concatenate([[0.0], np.cumsum(seg_t)])
    k = np.clip(np.searchsorted(kx, x, side="right") - 1, 0, kx.size - 1)
    last = k == kx.size - 1
    kk = np.minimum(k, kx.size - 2) if kx.size > 1 else k
    s = x - kx[k]
    if kx.size > 1:
        dx = kx[kk + 1] - kx[kk]
        slope = np.where(dx > 0, (kv[kk + 1] - kv[kk]) / np.where(dx > 0, dx, 1.0), 0.0)
        v_here = kv[kk] + slope * np.clip(s, 0.0, None)
        inside = cum[k] + np.clip(s, 0.0, None) / _log_mean(kv[kk], v_here)
    else:
        inside = np.zeros_like(s)
    before = x < kx[0]
    return np.where(before, (x - kx[0]) / kv[0], np.where(last, cum[-1] + s / kv[-1], inside))


def travel_time(x_from, x_to, knots_x, knots_v) -> np.ndarray:
    """Time [s] to drive from ``x_from`` to ``x_to`` [m] at v_d(x), exactly for a piecewise linear v_d."""
    kx, kv = _knots(knots_x, knots_v)
    return _elapsed(x_to, kx, kv) - _elapsed(x_from, kx, kv)


def passage_headway(position, knots_x, knots_v, time_headway: float) -> np.ndarray:
    """Exact time headway h(l) [s] at a fixed place l [m] of vehicles on the target curve Gamma*.

    h(l) = integral from l to l + T*v_d(l) of dx / v_d(x): the vehicle ahead
    is T*v_d(l) ahead when the follower passes l, and drove that far at v_d.

    Parameters
    ----------
    position : float or array
        The place l along the route [m].
    knots_x, knots_v : arrays
        v_d's knots [m] and speeds [m/s] (``profile.csv``).
    time_headway : float
        T [s].

    Returns
    -------
    ndarray
        h(l) [s]: T on flat stretches, -ln(1 - M*T)/M on a linear ramp of slope -M.
    """
    l = np.asarray(position, dtype=float)
    ahead = l + time_headway * desired_speed(l, knots_x, knots_v)
    return travel_time(l, ahead, knots_x, knots_v)


def linear_ramp_headway(slope: float, time_headway: float) -> float:
    """Closed form of :func:`passage_headway` on a linear ramp: -ln(1 - M*T)/M [s].

    ``slope`` is M = -dv_d/dx [1/s]: positive for a drop, negative for a rise;
    T for M = 0.  Needs M*T < 1 (the theorem's hypothesis).
    """
    m, t = float(slope), float(time_headway)
    if m * t >= 1.0:
        raise ValueError(f"M*T = {m * t:g} is not below 1: no vehicle on Gamma* reaches the one ahead")
    z = m * t
    if abs(z) < 1e-6:   # -ln(1 - z)/z = 1 + z/2 + z^2/3 + ...; the log would lose everything for tiny slopes
        return t * (1.0 + z / 2.0 + z * z / 3.0)
    return float(-np.log1p(-z) / m)


def _same_speed(a: float, b: float) -> bool:
    """Equal up to the rounding of a written profile (profile.csv holds 10.000000000000005 for 10)."""
    return abs(a - b) <= 1e-9 * max(abs(a), abs(b), 1.0)


def ramps(knots_x, knots_v) -> list[tuple[float, float, float, float]]:
    """The sloped pieces of v_d, merged where they touch: ``(x_start, x_end, v_start, v_end)``."""
    kx, kv = _knots(knots_x, knots_v)
    out: list[list[float]] = []
    for i in range(kx.size - 1):
        if not _same_speed(kv[i + 1], kv[i]) and kx[i + 1] > kx[i]:
            if out and out[-1][1] == kx[i]:
                out[-1][1], out[-1][3] = kx[i + 1], kv[i + 1]
            else:
                out.append([kx[i], kx[i + 1], kv[i], kv[i + 1]])
    return [tuple(map(float, r)) for r in out]


def kinks(knots_x, knots_v) -> np.ndarray:
    """Route positions [m] where v_d's slope jumps (the knots between pieces of different slope)."""
    kx, kv = _knots(knots_x, knots_v)
    if kx.size < 3:
        return np.empty(0)
    dx = np.diff(kx)
    dv = np.diff(kv)
    dv = np.where(np.abs(dv) <= 1e-9 * np.maximum(np.abs(kv[1:]), 1.0), 0.0, dv)
    slope = np.where(dx > 0, dv / np.where(dx > 0, dx, 1.0), np.inf)
    jump = ~np.isclose(slope[1:], slope[:-1], rtol=1e-6, atol=1e-12)
    return kx[1:-1][jump]


def work_zones(knots_x, knots_v) -> list[tuple[float, float]]:
    """Stretches [m] where v_d is at its minimum (the work zone), each ``(x_start, x_end)``."""
    kx, kv = _knots(knots_x, knots_v)
    low = np.isclose(kv, kv.min(), rtol=1e-9, atol=1e-9)
    zones, i = [], 0
    while i < kx.size:
        if low[i]:
            j = i
            while j + 1 < kx.size and low[j + 1]:
                j += 1
            zones.append((float(kx[i]), float(kx[j])))
            i = j + 1
        else:
            i += 1
    return zones


# --- predictions at a detector ----------------------------------------------------------
def _mean_over(f, x0: float, x1: float, kx: np.ndarray, points: int = 801) -> float:
    """Mean of f over [x0, x1] by the trapezoid rule on a grid that holds every knot inside."""
    if x1 <= x0:
        return float(f(np.array([x0]))[0])
    grid = np.union1d(np.linspace(x0, x1, points), kx[(kx > x0) & (kx < x1)])
    y = f(grid)
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(grid)) / (x1 - x0))


def predict_detector(kind: str, x_m: float, x_end_m: float, knots_x, knots_v, time_headway: float) -> Prediction:
    """Flow [veh/h] and density [veh/km] that Gamma* gives at a detector, beside the paper's.

    A loop (``E1``) at l: q = 3600/h(l), k = 1000/(h(l) v_d(l)).  An area
    detector (``E2``) over [x, x_end]: the mean of those over its length.  The
    paper's numbers are q = 3600/T and the mean of 1000/(T v_d) over the same span.
    """
    kx, kv = _knots(knots_x, knots_v)
    T = float(time_headway)
    x0 = float(x_m)
    x1 = float(x_end_m) if kind == "E2" else x0

    def flow(x):
        return 3600.0 / passage_headway(x, kx, kv, T)

    def density(x):
        return 1000.0 / (passage_headway(x, kx, kv, T) * desired_speed(x, kx, kv))

    def paper_density(x):
        return 1000.0 / (T * desired_speed(x, kx, kv))

    q = _mean_over(flow, x0, x1, kx)
    k = _mean_over(density, x0, x1, kx)
    k0 = _mean_over(paper_density, x0, x1, kx)
    reach = x1 + T * float(desired_speed(x1, kx, kv))
    sloped = any(a < reach and b > x0 for a, b, _, _ in ramps(kx, kv))
    kk = kinks(kx, kv)
    ahead = kk[(kk > x0) & (kk <= reach)]
    return Prediction(q, k, 3600.0 / q, 3600.0 / T, k0, bool(sloped), float(ahead[0]) if ahead.size else float("nan"))


def vehicles_expected(position_m: float, platoon_x0_m) -> int:
    """How many platoon vehicles start behind a place [m] and so must pass it."""
    return int(np.count_nonzero(np.asarray(platoon_x0_m, dtype=float) < float(position_m)))


# --- verdicts ------------------------------------------------------------------------
def _pct(err: float) -> str:
    return f"{100.0 * err:+.2f} %"


def detector_verdict(kind: str, measured: float, prediction: Prediction, tolerance: float, samples: int,
                     expected: int | None, window_closed: bool, time_end_s: float) -> Verdict:
    """Holds, predicted, fails or not reached, for one detector's checked quantity.

    Parameters
    ----------
    kind : str
        ``E1`` (the flow is checked, veh/h) or ``E2`` (the density, veh/km).
    measured : float
        The measured flow (E1) or density (E2) of ``validation.csv``.
    prediction : Prediction
        :func:`predict_detector` at this detector.
    tolerance : float
        Relative error that passes (``[detectors] flow_tolerance`` or ``density_tolerance``).
    samples : int
        ``validation.csv``'s ``samples``: passages (E1) or intervals in the window (E2).
    expected : int or None
        E1: platoon vehicles that started behind the loop (:func:`vehicles_expected`).
    window_closed : bool
        The check window closed before the run ended: E2, the last vehicle's
        front reached the detector's start; a ``window`` given in the
        scenario, its end came before the run's (for a loop as well).
    time_end_s : float
        When the run ended [s], for the reason of a detector not reached.

    Notes
    -----
    * not reached: nobody, or not the whole platoon, passed before the run ended;
    * holds: within ``tolerance`` of Gamma*'s value at the detector;
    * predicted: outside it, where v_d has a slope within a spacing of the
      detector and the value lies between Gamma*'s and the paper's (each
      widened by the tolerance): the first followers pass at Gamma*'s headway,
      later ones, which repeat the vehicle ahead a headway later, at T;
    * fails: anything else.
    """
    is_loop = kind == "E1"
    unit = "veh/h" if is_loop else "veh/km"
    pred = prediction.flow if is_loop else prediction.density
    paper = prediction.paper_flow if is_loop else prediction.paper_density
    what = "q" if is_loop else "k"
    if samples == 0 or (is_loop and samples < 2):
        who = "no platoon vehicle" if samples == 0 else "one platoon vehicle only"
        if not is_loop and samples == 0:
            return Verdict(NOT_REACHED, "the platoon never lay wholly over it before the run ended at "
                                        f"{time_end_s:g} s", "not-reached")
        return Verdict(NOT_REACHED, f"{who} passed it before the run ended at {time_end_s:g} s", "not-reached")
    if not np.isfinite(measured):
        return Verdict(NOT_REACHED, f"no {what} measured in the window ({samples} samples)", "not-reached")
    err = measured / pred - 1.0
    if is_loop and expected is not None and samples < expected:
        return Verdict(NOT_REACHED, f"{samples} of {expected} platoon vehicles passed before the run ended at "
                                    f"{time_end_s:g} s", "not-reached")
    if not window_closed:
        who = "its check window had not closed" if is_loop else "the last vehicle had not reached it"
        return Verdict(NOT_REACHED, f"{who} when the run ended at {time_end_s:g} s", "not-reached")
    differs = abs(pred / paper - 1.0) > 1e-9
    paper_name = "1/T" if is_loop else "1/(T v_d)"
    paper_note = f"; {paper_name}: {_pct(measured / paper - 1.0)}" if differs else ""
    if abs(err) <= tolerance:
        return Verdict(HOLDS, f"{what} within {100 * tolerance:g} % of Gamma* ({_pct(err)}{paper_note})", "holds")
    lo = min(pred, paper) * (1.0 - tolerance)
    hi = max(pred, paper) * (1.0 + tolerance)
    if prediction.sloped and differs and lo <= measured <= hi:
        if np.isfinite(prediction.kink):
            return Verdict(PREDICTED, f"{what} {_pct(err)} from Gamma*, between it and the paper's {paper:.5g} {unit}: "
                                      f"a kink of v_d at {prediction.kink:.0f} m lies within a spacing (Lemma 1)",
                           "kink")
        return Verdict(PREDICTED, f"{what} {_pct(err)} from Gamma*, between it and the paper's {paper:.5g} {unit}: "
                                  "on a ramp the first followers pass at Gamma*'s headway, later ones at T",
                       "ramp-flow")
    return Verdict(FAILS, f"{what} {_pct(err)} from Gamma*'s {pred:.5g} {unit}, beyond {100 * tolerance:g} %"
                          + (f" ({paper_note[2:]})" if paper_note else ""), "fails")


def theorem_verdicts(theorem: Mapping, has_kinks: bool) -> list[tuple[str, str, str, Verdict]]:
    """The theorem table: ``(quantity, theorem's figure, observed, verdict)`` per row.

    Parameters
    ----------
    theorem : mapping
        ``summary.json``'s ``theorem`` (hypotheses, bounds and ``observed``).
    has_kinks : bool
        Whether v_d's slope jumps somewhere (:func:`kinks`): there Gamma* is not
        invariant and delta can grow although Lemma 1 says it cannot.
    """
    th = dict(theorem)
    obs = dict(th.get("observed") or {})
    T = float(th["time_headway"])
    M = float(th["lipschitz"])
    rows = []

    def hyp(ok: bool, what: str) -> Verdict:
        return (Verdict(HOLDS, "hypothesis of the theorem holds", "holds") if ok
                else Verdict(NOT_MET, f"hypothesis not met: {what} is not guaranteed", "hypothesis"))

    rows.append(("Lipschitz constant M [1/s] < 1/T", f"{1 / T:.4g}", f"{M:.4g}",
                 hyp(M < 1 / T, "no item of the theorem")))
    rows.append(("inf v_d [m/s] > 0", "0", f"{th['v_inf']:.4g}", hyp(th["v_inf"] > 0, "no collision (item 2)")))
    rows.append(("dist(initial state, Gamma*) <= bound (item 2)", f"{th['noncollision_bound']:.4g}",
                 f"{th['distance']:.4g}", hyp(th["distance"] <= th["noncollision_bound"], "no collision (item 2)")))
    rows.append(("max delta_i(t0) < (s0 + T inf v_d)/(1 + T)", f"{th['delta_bound']:.4g}", f"{th['max_delta0']:.4g}",
                 hyp(th["max_delta0"] < th["delta_bound"], "the spacing floor")))

    rows.append(_lemma_1_row(th, obs, has_kinks))
    rows.append(_floor_row(th, obs, T))

    if obs.get("max_abs_accel") is None:
        rows.append(("max |u| [m/s^2] <= eq. (18)/(20) (item 3)", f"{th['control_bound']:.4g}", "-",
                     Verdict(NO_DATA, "no acceleration recorded", "not-reached")))
    else:
        u = float(obs["max_abs_accel"])
        ok = u <= float(th["control_bound"]) * (1 + 1e-9)
        rows.append(("max |u| [m/s^2] <= eq. (18)/(20) (item 3)", f"{th['control_bound']:.4g}", f"{u:.4g}",
                     Verdict(HOLDS, "within the bound", "holds") if ok
                     else Verdict(FAILS, f"{u / float(th['control_bound']):.3g} times the bound", "fails")))

    n = obs.get("collisions")
    if n is None:
        rows.append(("collisions (SUMO contacts)", "0", "-", Verdict(NO_DATA, "not recorded", "not-reached")))
    else:
        guaranteed = th["distance"] <= th["noncollision_bound"] and th["v_inf"] > 0 and M < 1 / T
        if int(n) == 0:
            v = Verdict(HOLDS, "no contact" + ("" if guaranteed else " (none was guaranteed)"), "holds")
        else:
            v = Verdict(FAILS, f"{int(n)} contacts" + (" although item 2 guarantees none" if guaranteed
                                                      else "; item 2's hypothesis is not met"), "fails")
        rows.append(("collisions (SUMO contacts)", "0", f"{int(n)}", v))
    return rows


def _lemma_1_row(th: dict, obs: dict, has_kinks: bool) -> tuple[str, str, str, Verdict]:
    """Lemma 1: delta never exceeds its initial value; at the kinks of v_d it does, as predicted."""
    what = "max delta_i(t) <= max delta_i(t0) (Lemma 1)"
    d0 = float(th["max_delta0"])
    if obs.get("max_delta") is None:
        return what, f"{d0:.4g}", "-", Verdict(NO_DATA, "no trajectories logged: delta(t) unknown", "not-reached")
    d = float(obs["max_delta"])
    if d <= d0 * (1 + 1e-9) + 1e-9:
        v = Verdict(HOLDS, "delta never exceeded its initial value", "holds")
    elif has_kinks:
        v = Verdict(PREDICTED, f"delta grew from {d0:.3g} to {d:.3g} at the kinks of v_d, where Gamma* is not "
                               "invariant and the state slides along |e1| = |e2|", "kink")
    else:
        v = Verdict(FAILS, f"delta grew from {d0:.3g} to {d:.3g} on a v_d without kinks", "fails")
    return what, f"{d0:.4g}", f"{d:.4g}", v


def _floor_row(th: dict, obs: dict, T: float) -> tuple[str, str, str, Verdict]:
    """Item 2's spacing floor, and the same floor with the largest delta the run reached."""
    what = "min spacing - offset [m] >= floor (item 2)"
    floor = float(th["spacing_floor"])
    if obs.get("min_spacing") is None:
        return what, f"{floor:.4g}", "-", Verdict(NO_DATA, "no spacing recorded", "not-reached")
    s = float(obs["min_spacing"])
    if s >= floor - 1e-9:
        return what, f"{floor:.4g}", f"{s:.4g}", Verdict(HOLDS, "the fronts stayed at least the floor apart", "holds")
    grown = obs.get("max_delta")
    # the floor T inf v_d - (1+T) E assumes E = max delta never grows: redo it with the largest delta seen
    floor_seen = floor - (1 + T) * (float(grown) - float(th["max_delta0"])) if grown is not None else float("nan")
    if np.isfinite(floor_seen) and s >= floor_seen - 1e-9:
        v = Verdict(PREDICTED, f"below the floor by {floor - s:.3g} m, above {floor_seen:.4g} m, the floor "
                               f"with the largest delta seen ({float(grown):.3g})", "spacing-floor")
    else:
        v = Verdict(FAILS, f"{floor - s:.3g} m below the floor", "fails")
    return what, f"{floor:.4g}", f"{s:.4g}", v
