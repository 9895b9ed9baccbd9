"""The steady-state check: what SUMO's detectors measured against the target curve, with a verdict each.

Pure functions on numpy arrays and column tables (:class:`~sumo_platoon.analysis.table.Table`,
or DataFrames; no SUMO, no files, no pandas needed).  The
paper's Remark: on the target curve every vehicle drives at v_d(x) and
``x_{i-1} - x_i = T*v_i`` (front to front), so at every location l the flow is
q = 1/T and the density k(l) = 1/(T v_d(l)), with q = k v_d (Wardrop).  That
holds where v_d is flat; where it has a slope, vehicles on the target curve
pass a fixed place h(l) apart, not T (:mod:`sumo_platoon.analysis.passage`).
Each detector is judged against that local prediction
(:func:`~sumo_platoon.analysis.verdicts.detector_verdict`); the paper's
figures stay beside it (``flow_pred``, ``density_pred``).

Measurement rules (see :func:`validate_detectors`):

* **Loop flow** from the per-vehicle passage times t_1 < ... < t_N of the
  platoon at the loop: q = (N-1)/(t_N - t_1), headways over their span.
  Counting N vehicles over t_N - t_1 would be off by N/(N-1), 1% for 100
  vehicles, and an aggregation interval cut by the window's edge holds part
  of a headway; neither enters here.
* **Area density** from the E2's mean occupancy (the share of its length
  covered by vehicles) divided by the vehicle length, averaged over the
  aggregation intervals that lie wholly in the window when the detector is
  inside the platoon: from the leader's rear leaving the detector's end to
  the last vehicle's front reaching its start.
"""
from __future__ import annotations

from types import SimpleNamespace
from typing import NamedTuple

import numpy as np

from ..control.profile import SpeedProfile
from .passage import Prediction, combine, mean_over_span, predict_detector
from .table import Table, isin
from .verdicts import FAILS, HOLDS, NOT_REACHED, PREDICTED, detector_verdict, worst

#: Columns of ``validation.csv`` with units.
VALIDATION_COLUMNS = {
    "detector": "id", "kind": "E1 or E2", "label": "where on the route",
    "x": "route position (E2: start), m", "x_end": "route position of the end, m",
    "window_begin": "s", "window_end": "s",
    "samples": "E1: platoon passages; E2: aggregation intervals in the window",
    "expected": "E1: platoon vehicles that started behind the loop (empty with a given window)",
    "complete": "the platoon passed completely before the run ended (see docs/verdicts.md, Not reached)",
    "flow": "measured flow, veh/h (E2: density*speed)", "flow_pred": "the paper's flow 1/T, veh/h",
    "flow_err": "(flow - flow_pred)/flow_pred",
    "flow_target": "the target curve's flow at the detector, 3600/h(l), veh/h",
    "flow_target_err": "(flow - flow_target)/flow_target",
    "density": "measured density, veh/km (E1: flow/speed)", "density_pred": "the paper's density 1/(T v_d), veh/km",
    "density_err": "(density - density_pred)/density_pred",
    "density_target": "the target curve's density at the detector, 1000/(h(l) v_d(l)), veh/km",
    "density_target_err": "(density - density_target)/density_target",
    "speed": "measured speed, m/s (E1: harmonic mean at passage)", "v_desired": "v_d at the detector, m/s",
    "flow_intervals": "E1: SUMO's interval flow over intervals inside the window, veh/h",
    "wardrop_flow": "E2: density*speed, veh/h", "wardrop_err": "E2: (density*speed - loop flow)/loop flow",
    "checked": "flow (E1) or density (E2), against the target curve",
    "verdict": "holds, predicted, fails or not reached (docs/verdicts.md)",
    "reason": "the verdict in one line", "docs": "the section of docs/verdicts.md that explains it",
    "passed": "the verdict is holds or predicted",
}


# --- the prediction ------------------------------------------------------------
class VdHistory:
    """v_d(x, t) of a run whose speed limits changed: the initial profile and every rebuilt one.

    Replays the controller's rule: a profile rebuilt at t_k replaces the
    current one at once (``duration`` 0) or is blended in linearly over
    ``duration`` [s], starting from the current v_d frozen at t_k:
    v_k(x, t) = (1 - w_k(t)) v_{k-1}(x, t_k) + w_k(t) P_k(x), w_k = clip((t - t_k)/duration, 0, 1).
    """

    def __init__(self, initial, changes, duration: float = 0.0):
        self.initial = initial
        self.changes = sorted(changes, key=lambda c: c[0])   # [(t_k [s], P_k), ...]
        self.duration = float(duration)

    def __call__(self, x, time: float):
        return self._value(np.asarray(x, dtype=float), float(time), len(self.changes))

    def profile_at(self, time: float) -> SpeedProfile:
        """v_d(., t) as a profile: a blend of piecewise linear profiles is piecewise linear on all their knots."""
        knots = np.unique(np.concatenate([self.initial.knots_x, *[p.knots_x for _, p in self.changes]]))
        return SpeedProfile(knots, self(knots, time))

    def _value(self, x, time, k):
        # the changes up to k that took effect by ``time``
        while k > 0 and self.changes[k - 1][0] > time:
            k -= 1
        if k == 0:
            return np.asarray(self.initial(x), dtype=float)
        t_k, new = self.changes[k - 1]
        if self.duration <= 0:
            return np.asarray(new(x), dtype=float)
        w = min(max((time - t_k) / self.duration, 0.0), 1.0)
        if w >= 1.0:
            return np.asarray(new(x), dtype=float)
        return (1.0 - w) * self._value(x, t_k, k - 1) + w * np.asarray(new(x), dtype=float)


def relative_error(measured, predicted):
    """(measured - predicted) / predicted, NaN where either is missing."""
    measured = np.asarray(measured, dtype=float)
    predicted = np.asarray(predicted, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return (measured - predicted) / predicted


# --- measurements ----------------------------------------------------------------
def headway_flow(times) -> float:
    """Flow [veh/s] from passage times: (N-1) headways over their span; NaN for N < 2."""
    t = np.sort(np.asarray(times, dtype=float))
    t = t[np.isfinite(t)]
    if t.size < 2 or t[-1] <= t[0]:
        return float("nan")
    return (t.size - 1) / (t[-1] - t[0])


def harmonic_mean(values) -> float:
    """Harmonic mean of positive values (a space-mean speed from loop speeds); NaN if none."""
    v = np.asarray(values, dtype=float)
    v = v[np.isfinite(v) & (v > 0)]
    return float(v.size / np.sum(1.0 / v)) if v.size else float("nan")


def intervals_inside(intervals, begin: float, end: float, eps: float = 1e-6) -> Table:
    """The aggregation intervals lying wholly in [begin, end]."""
    t = Table.of(intervals)
    return t.where((t["begin"] >= begin - eps) & (t["end"] <= end + eps))


def loop_window(enter_times, window=None) -> tuple[float, float, np.ndarray]:
    """Window and passage times at a loop: first to last passage, or those in a given [begin, end]."""
    t = np.sort(np.asarray(enter_times, dtype=float))
    t = t[np.isfinite(t)]
    if window is not None:
        t = t[(t >= window[0]) & (t <= window[1])]
    if t.size == 0:
        return float("nan"), float("nan"), t
    return float(t[0]), float(t[-1]), t


def area_window(leader_leaves_end: float, last_enters_begin: float, run_begin: float, run_end: float,
                leader_started_beyond: bool, last_started_beyond: bool) -> tuple[float, float]:
    """When an E2 lies wholly inside the platoon: [leader's rear past its end, last front at its start].

    A leader that started past the end makes the window open at the run's
    begin; a last vehicle that has not reached the start when the run ends
    closes it at the run's end.  A last vehicle that started past the start
    never leaves the detector covered: the window is empty (NaN).
    """
    if last_started_beyond:
        return float("nan"), float("nan")
    begin = run_begin if leader_started_beyond else leader_leaves_end
    end = last_enters_begin if np.isfinite(last_enters_begin) else run_end
    if not (np.isfinite(begin) and np.isfinite(end)) or end <= begin:
        return float("nan"), float("nan")
    return float(begin), float(end)


# --- the check ---------------------------------------------------------------------
class PlatoonAtStart(NamedTuple):
    """What a platoon's prediction at the detectors starts from.

    Attributes
    ----------
    v_desired : SpeedProfile
        v_d(x).
    ids, x0 : sequences
        Platoon vehicles leader first and their initial route positions [m].
    time_headway, vehicle_length : float
        T [s] and L [m].
    spacing_offset : float
        The spacing policy of the prediction, as the front-to-front spacing
        on Gamma* beyond T*v [m] (:func:`~sumo_platoon.control.theorem.steady_spacing`):
        0 for the paper's policy, length + s0 for the standstill policy.
    v_desired_at : VdHistory, optional
        v_d(x, t) when the limits changed during the run: a loop is then
        predicted at v_d as it was at each passage (the flow as 1 over the mean
        predicted headway), an area detector at v_d at the middle of each of its
        window's intervals, weighted by their lengths.
    """

    v_desired: SpeedProfile
    ids: object
    x0: object
    time_headway: float
    vehicle_length: float
    spacing_offset: float = 0.0
    v_desired_at: VdHistory | None = None


def validate_detectors(detectors, passages, intervals, platoon: PlatoonAtStart, run_begin: float, run_end: float,
                       flow_tolerance: float, density_tolerance: float) -> Table:
    """Measured against predicted flow and density at every detector, with verdicts (the ``validation.csv`` table).

    Parameters
    ----------
    detectors : list of :class:`sumo_platoon.sumo.readouts.detectors.Detector`
    passages : Table or DataFrame
        ``detector, vehicle, enter, leave, speed`` of the instant loops.
    intervals : Table or DataFrame
        SUMO's aggregated outputs (``detectors.csv``).
    platoon : PlatoonAtStart
        The platoon, its start and what its prediction assumes.
    run_begin, run_end : float
        First and last simulated time [s] with the platoon on the road.
    flow_tolerance, density_tolerance : float
        Relative errors that hold (E1 flow, E2 density).
    """
    v_desired, time_headway, vehicle_length = platoon.v_desired, platoon.time_headway, platoon.vehicle_length
    spacing_offset, v_desired_at = platoon.spacing_offset, platoon.v_desired_at
    ids = list(platoon.ids)
    x0 = np.asarray(platoon.x0, dtype=float)
    passages, intervals = Table.of(passages), Table.of(intervals)
    mine = passages.where(isin(passages["vehicle"], ids))

    def at(det_id):   # the platoon's passages at one instant loop, in file order
        return mine.where(mine["detector"] == det_id)

    def predict(profile, d):
        return predict_detector(profile, d.x, d.x_end, time_headway, spacing_offset)

    rows, judged = [], []
    for d in detectors:
        ivals = intervals.where(intervals["detector"] == d.id)
        row = {"detector": d.id, "kind": d.kind, "label": d.label, "x": d.x, "x_end": d.x_end,
               "v_desired": mean_over_span(v_desired, d.x, d.x_end, v_desired.knots_x)}
        if d.kind == "E1":
            row |= _loop_row(d, at(f"{d.id}.i"), ivals, x0, run_end)
            times, weights, headways = row.pop("_times"), None, row.pop("_headways")
        else:
            ends = (at(f"{d.id}.begin"), at(f"{d.id}.end"))
            row |= _area_row(d, ends, ids, x0, vehicle_length, ivals, run_begin, run_end)
            times, weights, headways = row.pop("_times"), row.pop("_weights"), None
        if v_desired_at is not None and len(times):
            frozen = [v_desired_at.profile_at(t) for t in times]
            pred = combine([predict(f, d) for f in frozen], weights)
            row["v_desired"] = float(np.average([mean_over_span(f, d.x, d.x_end, f.knots_x) for f in frozen],
                                                weights=weights))
        else:
            pred = predict(v_desired, d)
        judged.append((pred, headways))
        rows.append(row | {"flow_pred": pred.paper_flow, "density_pred": pred.paper_density,
                           "flow_target": pred.flow, "density_target": pred.density})

    df = Table.from_rows(rows, VALIDATION_COLUMNS)
    for q in ("flow", "density"):
        df[f"{q}_err"] = relative_error(df[q], df[f"{q}_pred"])
        df[f"{q}_target_err"] = relative_error(df[q], df[f"{q}_target"])
    _wardrop(df)
    _judge(df, judged, flow_tolerance, density_tolerance, run_end)
    return df


def _loop_row(d, p: Table, ivals: Table, x0: np.ndarray, run_end: float) -> dict:
    """An induction loop's measured figures from the platoon's passages ``p``, and whether all of it passed.

    ``_times`` are the passage times a moving v_d is predicted at (all but the first: each closes a headway).
    """
    t0, t1, t = loop_window(p["enter"], d.window)
    speeds = p["speed"][isin(p["enter"], t.tolist())]
    q = headway_flow(t) * 3600.0
    v = harmonic_mean(speeds)
    inside = intervals_inside(ivals, t0, t1) if np.isfinite(t0) else ivals.where(slice(0, 0))
    # the sum of a column skips missing values, as pandas' does
    dur = float(np.nansum(inside["end"] - inside["begin"]))
    expected = None if d.window is not None else int(np.count_nonzero(x0 < d.x))
    complete = d.window[1] <= run_end if d.window is not None else bool(expected and t.size >= expected)
    return {"window_begin": t0, "window_end": t1, "samples": int(t.size), "expected": expected,
            "complete": bool(complete), "flow": q, "density": q / (3.6 * v) if v > 0 else np.nan, "speed": v,
            "flow_intervals": np.nansum(inside["vehicles"]) / dur * 3600.0 if dur > 0 else np.nan, "checked": "flow",
            "_times": t[1:] if t.size > 1 else t, "_headways": np.diff(t)}


def _area_window_of(d, ends, ids, x0, vehicle_length: float, run_begin: float, run_end: float):
    """:func:`area_window` of an area detector from the instant loops at its ``ends`` (begin, end), and
    whether the last vehicle's front reached the detector's start."""
    p_beg, p_end = ends
    lead = p_end["leave"][p_end["vehicle"] == ids[0]]
    last = p_beg["enter"][p_beg["vehicle"] == ids[-1]]
    window = area_window(float(lead[0]) if len(lead) else np.nan,
                         float(last[0]) if len(last) else np.nan, run_begin, run_end,
                         bool(x0[0] - vehicle_length > d.x_end), bool(x0[-1] > d.x))
    return window, bool(len(last) and np.isfinite(float(last[0])))


def _area_row(d, ends, ids, x0, vehicle_length: float, ivals: Table, run_begin: float,
              run_end: float) -> dict:
    """An area detector's density and speed over the intervals inside its window, and whether that window closed.

    ``_times`` and ``_weights`` are the intervals' middles and lengths, where a moving v_d is predicted.
    """
    if d.window is not None:
        (w0, w1), complete = tuple(d.window), d.window[1] <= run_end
    else:
        (w0, w1), complete = _area_window_of(d, ends, ids, x0, vehicle_length, run_begin, run_end)
    inside = intervals_inside(ivals, w0, w1) if np.isfinite(w0) else ivals.where(slice(0, 0))
    dur = (inside["end"] - inside["begin"]).astype(float)
    # the sum of a column skips missing values, as pandas' does
    k = float(np.nansum(inside["density"] * dur) / dur.sum()) if dur.sum() > 0 else np.nan
    ok = ~np.isnan(inside["speed"].astype(float))
    v = float(np.sum(inside["speed"][ok] * dur[ok]) / dur[ok].sum()) if dur[ok].sum() > 0 else np.nan
    return {"window_begin": w0, "window_end": w1, "samples": int(len(inside)), "complete": bool(complete),
            "flow": k * v * 3.6, "density": k, "speed": v, "wardrop_flow": k * v * 3.6, "checked": "density",
            "_times": 0.5 * (inside["begin"] + inside["end"]),
            "_weights": dur if dur.sum() > 0 else None}


def _judge(df: Table, judged: list[tuple[Prediction, np.ndarray | None]], flow_tolerance: float,
           density_tolerance: float, run_end: float) -> None:
    """The ``verdict``, ``reason``, ``docs`` and ``passed`` columns (:func:`detector_verdict` per row).

    ``judged`` holds each row's prediction and, for a loop, the platoon's headways there.
    """
    out = []
    for r, (pred, headways) in zip(_rows(df), judged):
        loop = r.kind == "E1"
        expected = None if r.expected is None or r.expected != r.expected else int(r.expected)
        out.append(detector_verdict(r.kind, r.flow if loop else r.density, pred,
                                    flow_tolerance if loop else density_tolerance, int(r.samples), expected,
                                    bool(r.complete), run_end, headways))
    df["verdict"] = [v.state for v in out]
    df["reason"] = [v.reason for v in out]
    df["docs"] = [v.link for v in out]
    df["passed"] = isin(df["verdict"], [HOLDS, PREDICTED])


def _wardrop(df: Table) -> None:
    """q = k v across instruments: each E2's density*speed against the flow of a loop inside it.

    Without a loop inside, against the predicted flow.
    """
    x, x_end, flow = df["x"].astype(float), df["x_end"].astype(float), df["flow"].astype(float)
    loops = np.flatnonzero((df["kind"] == "E1") & ~np.isnan(flow))
    wardrop = df["wardrop_err"].astype(float)
    for i in np.flatnonzero(df["kind"] == "E2"):
        inside = loops[(x[loops] >= x[i]) & (x[loops] <= x_end[i])]
        ref = flow[inside[0]] if len(inside) else df["flow_pred"][i]
        wardrop[i] = relative_error(df["wardrop_flow"][i], ref)
    df["wardrop_err"] = wardrop


def _rows(table) -> list:
    """The rows of a table, each with its columns as attributes."""
    table = Table.of(table)
    return [SimpleNamespace(**table.row(i)) for i in range(len(table))]


def summary_entries(table) -> dict:
    """The verdicts and the largest relative errors of a validation table, for ``summary.json``.

    ``verdict`` is :func:`~sumo_platoon.analysis.verdicts.worst` of the rows:
    fails if a detector fails, not reached if none was judged; ``passed`` is
    that verdict being holds or predicted.  ``max_*_rel_error`` are against
    the paper's 1/T and 1/(T v_d), ``max_*_target_error`` against the target
    curve at each detector.  With several platoons checked, detectors are
    named ``id (platoon)``.
    """
    table = Table.of(table)
    names = row_names(table)

    def largest(kind, col):
        values = table[col].astype(float)
        rows = np.flatnonzero((table["kind"] == kind) & ~np.isnan(values))
        if not rows.size:
            return None, None
        i = rows[np.argmax(np.abs(values[rows]))]
        return float(abs(values[i])), names[i]

    def named(state):
        return [names[i] for i in np.flatnonzero(table["verdict"] == state)]

    verdict = worst(table["verdict"]) if len(table) else NOT_REACHED
    out = {"detectors": int(len(table)), "verdict": verdict, "passed": verdict in (HOLDS, PREDICTED),
           "failed": named(FAILS), "predicted": named(PREDICTED), "not_reached": named(NOT_REACHED),
           "verdicts": dict(zip(names, table["verdict"]))}
    for key, kind, col in (("max_flow_rel_error", "E1", "flow_err"), ("max_density_rel_error", "E2", "density_err"),
                           ("max_flow_target_error", "E1", "flow_target_err"),
                           ("max_density_target_error", "E2", "density_target_err"),
                           ("max_wardrop_rel_error", "E2", "wardrop_err")):
        out[key], out[f"{key}_at"] = largest(kind, col)
    return out


def row_names(table) -> list[str]:
    """Each row's detector id, as ``id (platoon)`` when the table checks more than one platoon."""
    table = Table.of(table)
    det = [str(d) for d in table["detector"]]
    if "platoon" in table and len({str(p) for p in table["platoon"]}) > 1:
        return [f"{d} ({p})" for d, p in zip(det, table["platoon"])]
    return det


def format_table(table) -> str:
    """The validation table as text: one line per detector, the reason of a verdict other than holds below it.

    Each checked quantity (q at a loop, k at an area detector) is shown against
    the paper's value and the target curve's at the detector.
    """
    head = (f"  {'detector':<16} {'x [m]':>11} {'window [s]':>13} {'n':>4} {'q [veh/h]':>9} {'1/T':>6} {'err':>7} "
            f"{'Gamma*':>7} {'err':>7} {'k [veh/km]':>10} {'1/Tv_d':>6} {'err':>7} {'Gamma*':>6} {'err':>7}  verdict")
    lines = [head]

    def f(v, fmt):
        return "-" if v is None or not np.isfinite(v) else format(v, fmt)

    def pct(v):
        return f"{f(100 * v, '+6.2f'):>6}%"

    for r, name in zip(_rows(table), row_names(table)):
        span = f"{r.x:.0f}" if r.kind == "E1" else f"{r.x:.0f}-{r.x_end:.0f}"
        win = f"{f(r.window_begin, '.1f')}-{f(r.window_end, '.1f')}"
        lines.append(f"  {name:<16} {span:>11} {win:>13} {r.samples:>4} {f(r.flow, '9.1f'):>9} "
                     f"{f(r.flow_pred, '6.0f'):>6} {pct(r.flow_err)} {f(r.flow_target, '7.1f'):>7} "
                     f"{pct(r.flow_target_err)} {f(r.density, '10.2f'):>10} {f(r.density_pred, '6.1f'):>6} "
                     f"{pct(r.density_err)} {f(r.density_target, '6.2f'):>6} {pct(r.density_target_err)}  "
                     f"{'q' if r.checked == 'flow' else 'k'} {r.verdict}")
        if r.verdict != HOLDS:
            lines.append(f"      {r.reason} ({r.docs})")
    return "\n".join(lines)


# --- automated vehicles in traffic ---------------------------------------------------------------------
#: Columns of ``validation.csv`` for a run of automated traffic (``[automation]``).
TRAFFIC_COLUMNS = {
    "detector": "id", "kind": "E1 or E2", "label": "where on the route", "x": "route position, m",
    "vehicles": "E1: vehicles that passed it; E2: the vehicles SUMO saw, summed over intervals",
    "flow": "E1: the loop's flow over the run, veh/h (the demand that reached it)",
    "density": "E2: mean density over the run, veh/km",
    "flow_pred": "the paper's flow 1/T, veh/h", "v_desired": "v_d at the detector, m/s",
    "inside": "E1: passages right behind the member ahead in the same platoon",
    "inside_headway_min": "E1: the smallest of those passage headways, s",
    "inside_headway_max": "E1: the largest, s",
    "inside_flow": "E1: the flow inside platoons, 3600 / mean passage headway, veh/h",
    "inside_flow_err": "(inside_flow - flow_pred) / flow_pred",
    "verdict": "holds or fails (the flow inside platoons against 1/T); not applicable otherwise",
    "reason": "the verdict in one line", "docs": "the section of docs/verdicts.md that explains it",
    "passed": "the verdict is holds",
}


def validate_traffic(detectors, passages, intervals, inside, time_headway: float, v_desired, tolerance: float,
                     mixed: bool = False):
    """The detectors of a run of automated traffic: the flow inside platoons at each loop against 1/T.

    In mixed traffic (``mixed``: human drivers too) the figures inside platoons are given but not judged:
    cut-ins and lane changes keep platoons off the target curve, where the theorem's steady state is.

    Parameters
    ----------
    detectors : list
        The run's detectors (``id``, ``kind``, ``label``, ``x``, and ``helper_ids()``: the instant loop that
        times a loop's passages).
    passages : Table
        Every passage of an instant loop (``detector``, ``vehicle``, ``enter`` [s]).
    intervals : Table
        SUMO's aggregated outputs (``detector``, ``vehicles``, ``flow``, ``density``, ``begin``, ``end``).
    inside : ndarray of bool
        For each passage: the vehicle crossed right behind the member it follows in its platoon.
    time_headway : float
        T [s] inside the platoons.
    v_desired : callable
        v_d at a route position [m/s].
    tolerance : float
        The relative flow error that holds.
    """
    from .verdicts import NOT_APPLICABLE, Verdict

    passages, intervals = Table.of(passages), Table.of(intervals)
    q_pred = 3600.0 / float(time_headway)
    rows = []
    for d in detectors:
        row = {"detector": d.id, "kind": d.kind, "label": d.label, "x": float(d.x), "flow_pred": q_pred,
               "v_desired": float(v_desired(d.x)), "vehicles": 0, "flow": np.nan, "density": np.nan, "inside": 0,
               "inside_headway_min": np.nan, "inside_headway_max": np.nan, "inside_flow": np.nan,
               "inside_flow_err": np.nan}
        mine = np.flatnonzero(intervals["detector"] == d.id)
        if mine.size:
            row["vehicles"] = int(intervals["vehicles"][mine].sum())
            span = float(intervals["end"][mine].max() - intervals["begin"][mine].min())
            if d.kind == "E1":
                row["flow"] = 3600.0 * row["vehicles"] / span if span > 0 else np.nan
            else:
                row["density"] = float(np.nanmean(intervals["density"][mine].astype(float)))
        verdict = Verdict(NOT_APPLICABLE, "an area detector: the density inside platoons is not measured here"
                          if d.kind != "E1" else "no vehicle crossed it right behind its platoon's member ahead",
                          "not-applicable")
        if d.kind == "E1":
            judged = _inside_verdict(row, passages, inside, d.helper_ids()[0], q_pred, tolerance)
            if judged is not None and mixed:
                judged = Verdict(NOT_APPLICABLE, "mixed traffic: cut-ins and lane changes keep platoons off the "
                                 f"target curve ({judged.reason}, not judged)", "not-applicable")
            verdict = judged or verdict
        rows.append(row | {"verdict": verdict.state, "reason": verdict.reason, "docs": verdict.link,
                           "passed": verdict.state == HOLDS})
    return Table.from_rows(rows, list(TRAFFIC_COLUMNS))


def _inside_verdict(row: dict, passages, inside, detector: str, q_pred: float, tolerance: float):
    """Fill a loop's figures inside platoons; its verdict (None: too few passages inside platoons)."""
    from .verdicts import Verdict

    at = np.flatnonzero(passages["detector"] == detector)
    enter = passages["enter"][at].astype(float)
    order = np.argsort(enter, kind="stable")
    at, enter = at[order], enter[order]
    gaps = np.diff(enter)
    mine = np.asarray(inside)[at][1:] & np.isfinite(gaps)
    row["inside"] = int(mine.sum())
    if row["inside"] < 2:
        return None
    h = gaps[mine]
    row["inside_headway_min"], row["inside_headway_max"] = float(h.min()), float(h.max())
    row["inside_flow"] = 3600.0 / float(h.mean())
    err = row["inside_flow"] / q_pred - 1.0
    row["inside_flow_err"] = err
    state = HOLDS if abs(err) <= tolerance else FAILS
    return Verdict(state, f"inside platoons q = {row['inside_flow']:.0f} veh/h, {100 * err:+.2f} % from 1/T over "
                          f"{row['inside']} passages (tolerance {100 * tolerance:g} %)",
                   "holds" if state == HOLDS else "fails")


def traffic_summary_entries(table) -> dict:
    """The verdicts of :func:`validate_traffic` for ``summary.json``: one verdict, and the largest error inside
    platoons."""
    from .verdicts import NOT_APPLICABLE

    table = Table.of(table)
    names = [str(n) for n in table["detector"]]
    verdict = worst(table["verdict"]) if len(table) else NOT_APPLICABLE
    err = table["inside_flow_err"].astype(float)
    judged = np.flatnonzero(~np.isnan(err))
    out = {"detectors": int(len(table)), "verdict": verdict, "passed": verdict == HOLDS,
           "failed": [names[i] for i in np.flatnonzero(table["verdict"] == FAILS)],
           "not_applicable": [names[i] for i in np.flatnonzero(table["verdict"] == NOT_APPLICABLE)],
           "verdicts": dict(zip(names, table["verdict"])), "max_inside_flow_error": None,
           "max_inside_flow_error_at": None}
    if judged.size:
        i = judged[np.argmax(np.abs(err[judged]))]
        out["max_inside_flow_error"], out["max_inside_flow_error_at"] = float(abs(err[i])), names[i]
    return out


def format_traffic_table(table) -> str:
    """The check of a run of automated traffic as a terminal table: each detector's whole-run figures and, at a
    loop, the flow inside platoons against 1/T."""
    table = Table.of(table)

    def f(v, fmt):
        return "-" if v is None or not np.isfinite(v) else format(v, fmt)

    lines = [f"  {'detector':<14} {'x [m]':>8} {'vehicles':>8} {'q [veh/h]':>9} {'k [veh/km]':>10} {'inside':>6} "
             f"{'headway [s]':>13} {'q inside':>8} {'1/T':>5} {'err':>8}  verdict"]
    for r in _rows(table):
        band = f"{f(r.inside_headway_min, '.3f')}-{f(r.inside_headway_max, '.3f')}" if r.inside else "-"
        err = f"{f(100 * r.inside_flow_err, '+.2f')}%" if r.inside else "-"
        lines.append(f"  {r.detector:<14} {r.x:>8.0f} {r.vehicles:>8} {f(r.flow, '9.0f'):>9} {f(r.density, '10.2f'):>10} "
                     f"{r.inside:>6} {band:>13} {f(r.inside_flow, '8.0f'):>8} {r.flow_pred:>5.0f} {err:>8}  {r.verdict}")
        if r.verdict != HOLDS:
            lines.append(f"      {r.reason} ({r.docs})")
    return "\n".join(lines)
