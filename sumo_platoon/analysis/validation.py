"""The steady-state check: what SUMO's detectors measured against q = 1/T, k = 1/(T v_d).

Pure functions on numpy arrays and column tables (:class:`~sumo_platoon.analysis.table.Table`,
or DataFrames; no SUMO, no files, no pandas needed).  The
paper's Remark: on the target curve every vehicle drives at v_d(x) and
``x_{i-1} - x_i = T*v_i`` (front to front), so at every location l the flow is
q = 1/T and the density k(l) = 1/(T v_d(l)), with q = k v_d (Wardrop).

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

import numpy as np

from ..control.theorem import steady_density, steady_flow
from .table import Table

#: Columns of ``validation.csv`` with units.
VALIDATION_COLUMNS = {
    "detector": "id", "kind": "E1 or E2", "label": "where on the route",
    "x": "route position (E2: start), m", "x_end": "route position of the end, m",
    "window_begin": "s", "window_end": "s",
    "samples": "E1: platoon passages; E2: aggregation intervals in the window",
    "flow": "measured flow, veh/h (E2: density*speed)", "flow_pred": "predicted flow, veh/h",
    "flow_err": "(flow - flow_pred)/flow_pred",
    "density": "measured density, veh/km (E1: flow/speed)", "density_pred": "predicted density, veh/km",
    "density_err": "(density - density_pred)/density_pred",
    "speed": "measured speed, m/s (E1: harmonic mean at passage)", "v_desired": "v_d at the detector, m/s",
    "flow_intervals": "E1: SUMO's interval flow over intervals inside the window, veh/h",
    "wardrop_flow": "E2: density*speed, veh/h", "wardrop_err": "E2: (density*speed - loop flow)/loop flow",
    "checked": "flow (E1) or density (E2)", "passed": "|checked error| within its tolerance",
}


# --- the prediction ------------------------------------------------------------
def ramp_time_headway(slope: float, time_headway: float) -> float:
    """Time headway [s] at a fixed place on a linear ramp of v_d, for vehicles exactly on the target curve.

    On v_d(x) = v0 - M (x - a) every vehicle follows the same trajectory
    X(t) shifted in time by h, and ``X(t + h) - X(t) = T X'(t)`` gives
    h = -ln(1 - M T) / M (for a rise, M < 0 the same with its sign), which
    is T (1 + M T/2 + ...): the paper's q = 1/T holds on a ramp to O(M T / 2)
    only, 1% for its 20 -> 10 m/s ramp over 500 m.
    """
    m = float(slope)
    if m == 0.0:
        return float(time_headway)
    return float(-np.log1p(-m * time_headway) / m)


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


def mean_over_span(f, x0: float, x1: float, points: int = 201) -> float:
    """Mean of f(x) over [x0, x1] (f vectorized); f(x0) for a point."""
    if x1 <= x0:
        return float(np.asarray(f(np.array([x0])))[0])
    return float(np.mean(f(np.linspace(x0, x1, points))))


# --- the check ---------------------------------------------------------------------
def validate_detectors(detectors, passages, intervals, v_desired, platoon_ids,
                       platoon_x0, time_headway: float, vehicle_length: float, run_begin: float, run_end: float,
                       flow_tolerance: float, density_tolerance: float, spacing_offset: float = 0.0,
                       v_desired_at=None) -> Table:
    """Measured against predicted flow and density at every detector (the ``validation.csv`` table).

    Parameters
    ----------
    detectors : list of :class:`sumo_platoon.detectors.Detector`
    passages : Table or DataFrame
        ``detector, vehicle, enter, leave, speed`` of the instant loops.
    intervals : Table or DataFrame
        SUMO's aggregated outputs (``detectors.csv``).
    v_desired : callable
        v_d(x) [m/s] on arrays of route positions [m].
    platoon_ids, platoon_x0 : sequences
        Platoon vehicles leader first and their initial route positions [m].
    time_headway, vehicle_length : float
        T [s] and L [m].
    run_begin, run_end : float
        First and last simulated time [s] with the platoon on the road.
    flow_tolerance, density_tolerance : float
        Relative errors that pass (E1 flow, E2 density).
    spacing_offset : float
        The spacing policy of the prediction, as the front-to-front spacing
        on Gamma* beyond T*v [m] (:func:`~sumo_platoon.control.theorem.steady_spacing`):
        0 for the paper's policy, length + s0 for the standstill policy.
    v_desired_at : callable, optional
        v_d(x, t) when the limits changed during the run (:class:`VdHistory`):
        a loop's prediction is then the mean over the platoon's passages of the
        prediction at v_d(loop, passage time) (the flow as (N-1) over the sum of
        the predicted headways), an area detector's the time mean over its
        window's intervals of the spatial mean over its length at each
        interval's middle.  Without it, v_d(x) is the same at every time.

    Returns
    -------
    Table
        The ``validation.csv`` columns (:data:`VALIDATION_COLUMNS`), one row per detector.
    """
    ids = list(platoon_ids)
    x0 = np.asarray(platoon_x0, dtype=float)
    passages, intervals = Table.of(passages), Table.of(intervals)
    mine = passages.where(np.isin(passages["vehicle"], ids))

    def at(det_id):   # the platoon's passages at one instant loop, in file order
        return mine.where(mine["detector"] == det_id)

    def pred(v):
        return (steady_flow(v, time_headway, spacing_offset) * 3600.0,
                steady_density(v, time_headway, spacing_offset) * 1000.0)

    rows = []
    for d in detectors:
        ivals = intervals.where(intervals["detector"] == d.id)
        v_d = mean_over_span(v_desired, d.x, d.x_end)
        q_pred = mean_over_span(lambda x: pred(v_desired(x))[0], d.x, d.x_end)
        k_pred = mean_over_span(lambda x: pred(v_desired(x))[1], d.x, d.x_end)
        row = {"detector": d.id, "kind": d.kind, "label": d.label, "x": d.x, "x_end": d.x_end,
               "flow_pred": q_pred, "density_pred": k_pred, "v_desired": v_d}
        if d.kind == "E1":
            row |= _loop_row(d, at(f"{d.id}.i"), ivals, pred, v_desired_at)
        else:
            ends = (at(f"{d.id}.begin"), at(f"{d.id}.end"))
            if d.window is not None:
                window = tuple(d.window)
            else:
                window = _area_window_of(d, ends, ids, x0, vehicle_length, run_begin, run_end)
            row |= _area_row(d, window, ivals, pred, v_desired_at)
        rows.append(row)

    df = Table.from_rows(rows, VALIDATION_COLUMNS)
    df["flow_err"] = relative_error(df["flow"], df["flow_pred"])
    df["density_err"] = relative_error(df["density"], df["density_pred"])
    _wardrop(df)
    err = np.where(df["checked"] == "flow", np.abs(df["flow_err"]), np.abs(df["density_err"]))
    tol = np.where(df["checked"] == "flow", flow_tolerance, density_tolerance)
    df["passed"] = np.isfinite(err) & (err <= tol)
    return df


def _loop_row(d, p: Table, ivals: Table, pred, v_desired_at) -> dict:
    """An induction loop's measured figures from the platoon's passages ``p``, and the prediction if v_d moved."""
    row = {}
    t0, t1, t = loop_window(p["enter"], d.window)
    if v_desired_at is not None and t.size:
        v_at = np.array([float(v_desired_at(np.array([d.x]), tj)[0]) for tj in t])
        q_at, k_at = pred(v_at)
        heads = 1.0 / q_at[1:] if t.size > 1 else 1.0 / q_at
        row |= {"flow_pred": float(1.0 / np.mean(heads)), "density_pred": float(np.mean(k_at)),
                "v_desired": float(np.mean(v_at))}
    speeds = p["speed"][np.isin(p["enter"], t)]
    q = headway_flow(t) * 3600.0
    v = harmonic_mean(speeds)
    inside = intervals_inside(ivals, t0, t1) if np.isfinite(t0) else ivals.where(slice(0, 0))
    dur = float(np.nansum(inside["end"] - inside["begin"]))
    return row | {"window_begin": t0, "window_end": t1, "samples": int(t.size), "flow": q,
                  "density": q / (3.6 * v) if v > 0 else np.nan, "speed": v,
                  "flow_intervals": np.nansum(inside["vehicles"]) / dur * 3600.0 if dur > 0 else np.nan,
                  "checked": "flow"}


def _area_window_of(d, ends, ids, x0, vehicle_length: float, run_begin: float, run_end: float):
    """:func:`area_window` of an area detector from the instant loops at its ``ends`` (begin, end)."""
    p_beg, p_end = ends
    lead = p_end["leave"][p_end["vehicle"] == ids[0]]
    last = p_beg["enter"][p_beg["vehicle"] == ids[-1]]
    return area_window(float(lead[0]) if len(lead) else np.nan,
                       float(last[0]) if len(last) else np.nan, run_begin, run_end,
                       bool(x0[0] - vehicle_length > d.x_end), bool(x0[-1] > d.x))


def _area_row(d, window, ivals: Table, pred, v_desired_at) -> dict:
    """An area detector's density and speed over the intervals inside ``window``, and the prediction if v_d moved."""
    row = {}
    w0, w1 = window
    inside = intervals_inside(ivals, w0, w1) if np.isfinite(w0) else ivals.where(slice(0, 0))
    dur = (inside["end"] - inside["begin"]).astype(float)
    if v_desired_at is not None and dur.sum() > 0:
        mids = 0.5 * (inside["begin"] + inside["end"])
        span = np.linspace(d.x, d.x_end, 201)
        v_t = [v_desired_at(span, tm) for tm in mids]
        w = dur / dur.sum()
        row |= {"flow_pred": float(np.sum(w * [np.mean(pred(v)[0]) for v in v_t])),
                "density_pred": float(np.sum(w * [np.mean(pred(v)[1]) for v in v_t])),
                "v_desired": float(np.sum(w * [np.mean(v) for v in v_t]))}
    # the sum of a column skips missing values, as pandas' does
    k = float(np.nansum(inside["density"] * dur) / dur.sum()) if dur.sum() > 0 else np.nan
    ok = ~np.isnan(inside["speed"].astype(float))
    v = float(np.sum(inside["speed"][ok] * dur[ok]) / dur[ok].sum()) if dur[ok].sum() > 0 else np.nan
    return row | {"window_begin": w0, "window_end": w1, "samples": int(len(inside)), "flow": k * v * 3.6,
                  "density": k, "speed": v, "wardrop_flow": k * v * 3.6, "checked": "density"}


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


def summary_entries(table) -> dict:
    """The largest relative errors of a validation table, for ``summary.json``.

    With several platoons checked, detectors are named ``id (platoon)``.
    """
    table = Table.of(table)
    names = row_names(table)

    def worst(kind, col):
        values = table[col].astype(float)
        rows = np.flatnonzero((table["kind"] == kind) & ~np.isnan(values))
        if not rows.size:
            return None, None
        i = rows[np.argmax(np.abs(values[rows]))]
        return float(abs(values[i])), names[i]

    q, q_at = worst("E1", "flow_err")
    k, k_at = worst("E2", "density_err")
    w, w_at = worst("E2", "wardrop_err")
    return {"detectors": int(len(table)), "passed": bool(table["passed"].all()) if len(table) else False,
            "failed": [names[i] for i in np.flatnonzero(~table["passed"].astype(bool))],
            "max_flow_rel_error": q, "max_flow_rel_error_at": q_at,
            "max_density_rel_error": k, "max_density_rel_error_at": k_at,
            "max_wardrop_rel_error": w, "max_wardrop_rel_error_at": w_at}


def row_names(table) -> list[str]:
    """Each row's detector id, as ``id (platoon)`` when the table checks more than one platoon."""
    table = Table.of(table)
    det = [str(d) for d in table["detector"]]
    if "platoon" in table and len({str(p) for p in table["platoon"]}) > 1:
        return [f"{d} ({p})" for d, p in zip(det, table["platoon"])]
    return det


def format_table(table) -> str:
    """The validation table as text, one line per detector.

    The last column says which error is checked (q at a loop, k at an area
    detector) and whether it is within its tolerance.
    """
    head = (f"  {'detector':<16} {'x [m]':>15} {'window [s]':>15} {'n':>4} {'q [veh/h]':>9} {'pred':>6} "
            f"{'err':>7} {'k [veh/km]':>10} {'pred':>6} {'err':>7} {'v [m/s]':>7}  check")
    lines = [head]

    def f(v, fmt):
        return "-" if v is None or not np.isfinite(v) else format(v, fmt)

    table = Table.of(table)
    rows = (SimpleNamespace(**table.row(i)) for i in range(len(table)))
    for r, name in zip(rows, row_names(table)):
        span = f"{r.x:.0f}" if r.kind == "E1" else f"{r.x:.0f}-{r.x_end:.0f}"
        win = f"{f(r.window_begin, '.1f')}-{f(r.window_end, '.1f')}"
        lines.append(f"  {name:<16} {span:>15} {win:>15} {r.samples:>4} {f(r.flow, '9.1f'):>9} "
                     f"{f(r.flow_pred, '6.0f'):>6} {f(100 * r.flow_err, '+6.2f'):>6}% {f(r.density, '10.2f'):>10} "
                     f"{f(r.density_pred, '6.1f'):>6} {f(100 * r.density_err, '+6.2f'):>6}% "
                     f"{f(r.speed, '7.2f'):>7}  {'q' if r.checked == 'flow' else 'k'} {'ok' if r.passed else 'FAILED'}")
    return "\n".join(lines)
