"""The steady-state check: what SUMO's detectors measured against the target curve, with a verdict each.

Pure functions on numpy arrays and pandas tables (no SUMO, no files).  The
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

import numpy as np
import pandas as pd

from ..control.profile import SpeedProfile
from .passage import Prediction, combine, mean_over_span, predict_detector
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


def intervals_inside(intervals: pd.DataFrame, begin: float, end: float, eps: float = 1e-6) -> pd.DataFrame:
    """The aggregation intervals lying wholly in [begin, end]."""
    return intervals[(intervals["begin"] >= begin - eps) & (intervals["end"] <= end + eps)]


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
def validate_detectors(detectors, passages: pd.DataFrame, intervals: pd.DataFrame, v_desired: SpeedProfile,
                       platoon_ids, platoon_x0, time_headway: float, vehicle_length: float, run_begin: float,
                       run_end: float, flow_tolerance: float, density_tolerance: float, spacing_offset: float = 0.0,
                       v_desired_at: VdHistory | None = None) -> pd.DataFrame:
    """Measured against predicted flow and density at every detector, with verdicts (the ``validation.csv`` table).

    Parameters
    ----------
    detectors : list of :class:`sumo_platoon.sumo.detectors.Detector`
    passages : DataFrame
        ``detector, vehicle, enter, leave, speed`` of the instant loops.
    intervals : DataFrame
        SUMO's aggregated outputs (``detectors.csv``).
    v_desired : SpeedProfile
        v_d(x).
    platoon_ids, platoon_x0 : sequences
        Platoon vehicles leader first and their initial route positions [m].
    time_headway, vehicle_length : float
        T [s] and L [m].
    run_begin, run_end : float
        First and last simulated time [s] with the platoon on the road.
    flow_tolerance, density_tolerance : float
        Relative errors that hold (E1 flow, E2 density).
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
    ids = list(platoon_ids)
    x0 = np.asarray(platoon_x0, dtype=float)
    mine = passages[passages["vehicle"].isin(ids)]
    by_det = {k: g for k, g in mine.groupby("detector")}
    empty = mine.iloc[:0]

    def predict(profile, d):
        return predict_detector(profile, d.x, d.x_end, time_headway, spacing_offset)

    rows, judged = [], []
    for d in detectors:
        ivals = intervals[intervals["detector"] == d.id]
        row = {"detector": d.id, "kind": d.kind, "label": d.label, "x": d.x, "x_end": d.x_end,
               "v_desired": mean_over_span(v_desired, d.x, d.x_end, v_desired.knots_x)}
        if d.kind == "E1":
            row |= _loop_row(d, by_det.get(f"{d.id}.i", empty), ivals, x0, run_end)
            times, weights, headways = row.pop("_times"), None, row.pop("_headways")
        else:
            ends = (by_det.get(f"{d.id}.begin", empty), by_det.get(f"{d.id}.end", empty))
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

    df = pd.DataFrame(rows, columns=list(VALIDATION_COLUMNS))
    for q in ("flow", "density"):
        df[f"{q}_err"] = relative_error(df[q], df[f"{q}_pred"])
        df[f"{q}_target_err"] = relative_error(df[q], df[f"{q}_target"])
    _wardrop(df)
    _judge(df, judged, flow_tolerance, density_tolerance, run_end)
    return df


def _loop_row(d, p: pd.DataFrame, ivals: pd.DataFrame, x0: np.ndarray, run_end: float) -> dict:
    """An induction loop's measured figures from the platoon's passages ``p``, and whether all of it passed.

    ``_times`` are the passage times a moving v_d is predicted at (all but the first: each closes a headway).
    """
    t0, t1, t = loop_window(p["enter"].to_numpy(), d.window)
    speeds = p[p["enter"].isin(t)]["speed"].to_numpy()
    q = headway_flow(t) * 3600.0
    v = harmonic_mean(speeds)
    inside = intervals_inside(ivals, t0, t1) if np.isfinite(t0) else ivals.iloc[:0]
    dur = float((inside["end"] - inside["begin"]).sum())
    expected = None if d.window is not None else int(np.count_nonzero(x0 < d.x))
    complete = d.window[1] <= run_end if d.window is not None else bool(expected and t.size >= expected)
    return {"window_begin": t0, "window_end": t1, "samples": int(t.size), "expected": expected,
            "complete": bool(complete), "flow": q, "density": q / (3.6 * v) if v > 0 else np.nan, "speed": v,
            "flow_intervals": inside["vehicles"].sum() / dur * 3600.0 if dur > 0 else np.nan, "checked": "flow",
            "_times": t[1:] if t.size > 1 else t, "_headways": np.diff(t)}


def _area_window_of(d, ends, ids, x0, vehicle_length: float, run_begin: float, run_end: float):
    """:func:`area_window` of an area detector from the instant loops at its ``ends`` (begin, end), and
    whether the last vehicle's front reached the detector's start."""
    p_beg, p_end = ends
    lead = p_end[p_end["vehicle"] == ids[0]]["leave"]
    last = p_beg[p_beg["vehicle"] == ids[-1]]["enter"]
    window = area_window(float(lead.iloc[0]) if len(lead) else np.nan,
                         float(last.iloc[0]) if len(last) else np.nan, run_begin, run_end,
                         bool(x0[0] - vehicle_length > d.x_end), bool(x0[-1] > d.x))
    return window, bool(len(last) and np.isfinite(float(last.iloc[0])))


def _area_row(d, ends, ids, x0, vehicle_length: float, ivals: pd.DataFrame, run_begin: float,
              run_end: float) -> dict:
    """An area detector's density and speed over the intervals inside its window, and whether that window closed.

    ``_times`` and ``_weights`` are the intervals' middles and lengths, where a moving v_d is predicted.
    """
    if d.window is not None:
        (w0, w1), complete = tuple(d.window), d.window[1] <= run_end
    else:
        (w0, w1), complete = _area_window_of(d, ends, ids, x0, vehicle_length, run_begin, run_end)
    inside = intervals_inside(ivals, w0, w1) if np.isfinite(w0) else ivals.iloc[:0]
    dur = (inside["end"] - inside["begin"]).to_numpy()
    k = float(np.sum(inside["density"] * dur) / dur.sum()) if dur.sum() > 0 else np.nan
    ok = inside["speed"].notna().to_numpy()
    v = float(np.sum(inside["speed"].to_numpy()[ok] * dur[ok]) / dur[ok].sum()) if dur[ok].sum() > 0 else np.nan
    return {"window_begin": w0, "window_end": w1, "samples": int(len(inside)), "complete": bool(complete),
            "flow": k * v * 3.6, "density": k, "speed": v, "wardrop_flow": k * v * 3.6, "checked": "density",
            "_times": 0.5 * (inside["begin"].to_numpy() + inside["end"].to_numpy()),
            "_weights": dur if dur.sum() > 0 else None}


def _judge(df: pd.DataFrame, judged: list[tuple[Prediction, np.ndarray | None]], flow_tolerance: float,
           density_tolerance: float, run_end: float) -> None:
    """The ``verdict``, ``reason``, ``docs`` and ``passed`` columns (:func:`detector_verdict` per row).

    ``judged`` holds each row's prediction and, for a loop, the platoon's headways there.
    """
    out = []
    for r, (pred, headways) in zip(df.itertuples(), judged):
        loop = r.kind == "E1"
        expected = None if pd.isna(r.expected) else int(r.expected)
        out.append(detector_verdict(r.kind, r.flow if loop else r.density, pred,
                                    flow_tolerance if loop else density_tolerance, int(r.samples), expected,
                                    bool(r.complete), run_end, headways))
    df["verdict"] = [v.state for v in out]
    df["reason"] = [v.reason for v in out]
    df["docs"] = [v.link for v in out]
    df["passed"] = df["verdict"].isin([HOLDS, PREDICTED])


def _wardrop(df: pd.DataFrame) -> None:
    """q = k v across instruments: each E2's density*speed against the flow of a loop inside it.

    Without a loop inside, against the predicted flow.
    """
    loops = df[(df["kind"] == "E1") & df["flow"].notna()]
    for i in df.index[df["kind"] == "E2"]:
        a, b = df.at[i, "x"], df.at[i, "x_end"]
        inside = loops[(loops["x"] >= a) & (loops["x"] <= b)]
        ref = inside["flow"].iloc[0] if len(inside) else df.at[i, "flow_pred"]
        df.at[i, "wardrop_err"] = relative_error(df.at[i, "wardrop_flow"], ref)


def summary_entries(table: pd.DataFrame) -> dict:
    """The verdicts and the largest relative errors of a validation table, for ``summary.json``.

    ``verdict`` is :func:`~sumo_platoon.analysis.verdicts.worst` of the rows:
    fails if a detector fails, not reached if none was judged; ``passed`` is
    that verdict being holds or predicted.  ``max_*_rel_error`` are against
    the paper's 1/T and 1/(T v_d), ``max_*_target_error`` against the target
    curve at each detector.  With several platoons checked, detectors are
    named ``id (platoon)``.
    """
    names = row_names(table)

    def largest(kind, col):
        sub = table[(table["kind"] == kind) & table[col].notna()]
        if sub.empty:
            return None, None
        i = sub[col].abs().idxmax()
        return float(abs(sub.at[i, col])), names[i]

    def named(state):
        return [names[i] for i in table.index[table["verdict"] == state]]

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


def row_names(table: pd.DataFrame) -> pd.Series:
    """Each row's detector id, as ``id (platoon)`` when the table checks more than one platoon."""
    det = table["detector"].astype(str)
    if "platoon" in table.columns and table["platoon"].nunique() > 1:
        return det + " (" + table["platoon"].astype(str) + ")"
    return det


def format_table(table: pd.DataFrame) -> str:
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

    for r, name in zip(table.itertuples(), row_names(table)):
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
