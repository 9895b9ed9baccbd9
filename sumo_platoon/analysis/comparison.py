"""Metrics of a head-to-head comparison, as pure functions of trajectories (no SUMO).

Every function takes a trajectories frame in the ``trajectories.csv`` schema
(``time``, ``index``, ``x``, ``speed``, ``v_desired``, ``e1``, ``e2``,
``headway``, ``gap``...) and returns plain numbers, so that every model is
measured by the same code from what SUMO reported.  Accelerations and jerks
are differences of the logged speeds (not the ``accel`` column), so the
paper's commanded and SUMO's own accelerations are measured alike.
"""
from __future__ import annotations

import math

import numpy as np
import pandas as pd

from ..control.law import delta as error_delta


def _by_vehicle(traj: pd.DataFrame) -> pd.DataFrame:
    return traj.sort_values(["index", "time"], kind="stable")


def follower_headway_band(traj: pd.DataFrame) -> tuple[float, float]:
    """Smallest and largest time headway (x_ahead - x)/v [s] over all followers and samples."""
    h = traj["headway"].to_numpy(dtype=float)
    h = h[np.isfinite(h)]
    return (float(h.min()), float(h.max())) if h.size else (math.nan, math.nan)


def min_time_to_collision(traj: pd.DataFrame) -> float:
    """Smallest time-to-collision gap / (v - v_ahead) [s] over samples that close in.

    The speed of the vehicle ahead is taken from the same sample (same time,
    index - 1).  A gap <= 0 (contact) counts as 0 s; inf when nobody closes in.
    """
    t = traj[["time", "index", "speed", "gap"]]
    ahead = t[["time", "index", "speed"]].rename(columns={"speed": "speed_ahead"})
    ahead = ahead.assign(index=ahead["index"] + 1)
    m = t.merge(ahead, on=["time", "index"], how="inner")
    gap = m["gap"].to_numpy(dtype=float)
    closing = m["speed"].to_numpy(dtype=float) - m["speed_ahead"].to_numpy(dtype=float)
    ok = np.isfinite(gap)
    if np.any(ok & (gap <= 0)):
        return 0.0
    sel = ok & (closing > 0)
    return float(np.min(gap[sel] / closing[sel])) if sel.any() else math.inf


def speed_error_rms_max(traj: pd.DataFrame) -> tuple[float, float]:
    """RMS and max of |v - v_d(x)| [m/s] over every vehicle and sample."""
    e = np.abs(traj["speed"].to_numpy(dtype=float) - traj["v_desired"].to_numpy(dtype=float))
    return (float(np.sqrt(np.mean(e ** 2))), float(e.max())) if e.size else (math.nan, math.nan)


def accelerations(traj: pd.DataFrame) -> pd.DataFrame:
    """Per-vehicle acceleration [m/s^2] and jerk [m/s^3] from speed differences.

    Returns columns ``index``, ``time``, ``accel`` (of the step ending at
    ``time``) and ``jerk``; consecutive samples of one vehicle only.
    """
    t = _by_vehicle(traj)
    idx = t["index"].to_numpy()
    time = t["time"].to_numpy(dtype=float)
    v = t["speed"].to_numpy(dtype=float)
    same = idx[1:] == idx[:-1]
    dt = np.diff(time)
    accel = np.where(same, np.diff(v) / np.where(dt > 0, dt, np.nan), np.nan)
    a_idx, a_time = idx[1:], time[1:]
    jsame = same[1:] & same[:-1]
    jerk = np.where(jsame, np.diff(accel) / np.where(dt[1:] > 0, dt[1:], np.nan), np.nan)
    return pd.DataFrame({"index": a_idx, "time": a_time, "accel": accel,
                         "jerk": np.concatenate([[np.nan], jerk])})


def max_deceleration_and_jerk(traj: pd.DataFrame) -> tuple[float, float]:
    """Largest deceleration (a positive number) [m/s^2] and largest |jerk| [m/s^3]."""
    a = accelerations(traj)
    acc = a["accel"].to_numpy(dtype=float)
    jerk = a["jerk"].to_numpy(dtype=float)
    decel = float(np.nanmax(-acc)) if np.isfinite(acc).any() else math.nan
    jmax = float(np.nanmax(np.abs(jerk))) if np.isfinite(jerk).any() else math.nan
    return max(decel, 0.0) if not math.isnan(decel) else decel, jmax


def zone_from_profile(knots_x, knots_v) -> tuple[float, float, float]:
    """The work zone as (start [m], end [m], limit [m/s]): where v_d is at its minimum.

    A drop's ramp ends where the lower limit begins and a rise starts where it
    ends (see :mod:`sumo_platoon.control.profile`), so the lowest plateau of v_d is
    exactly the zone's extent.  Only the first lowest plateau is returned.
    """
    kx = np.asarray(knots_x, dtype=float)
    kv = np.asarray(knots_v, dtype=float)
    v_min = float(kv.min())
    low = np.flatnonzero(np.isclose(kv, v_min))
    start = low[0]
    end = start
    while end + 1 < kv.size and np.isclose(kv[end + 1], v_min):
        end += 1
    x_end = float(kx[end]) if end + 1 < kv.size else math.inf
    return float(kx[start]), x_end, v_min


def value_at_position(traj: pd.DataFrame, position: float, column: str) -> pd.Series:
    """``column`` of each vehicle as its front first passes ``position`` [m], linearly
    interpolated between the two samples around the crossing; NaN if it never passes.
    Indexed by the vehicle's ``index``."""
    out = {}
    for i, g in _by_vehicle(traj).groupby("index", sort=True):
        x = g["x"].to_numpy(dtype=float)
        y = g[column].to_numpy(dtype=float)
        k = np.flatnonzero((x[:-1] < position) & (x[1:] >= position))
        if k.size:
            j = k[0]
            out[i] = y[j] + (position - x[j]) / (x[j + 1] - x[j]) * (y[j + 1] - y[j])
        else:
            out[i] = np.nan
    return pd.Series(out, name=column, dtype=float)


def crossing_times(traj: pd.DataFrame, position: float) -> pd.Series:
    """Time [s] each vehicle's front passes ``position`` [m]; NaN if never."""
    return value_at_position(traj, position, "time")


def entry_speeds(traj: pd.DataFrame, position: float) -> pd.Series:
    """Speed [m/s] of each vehicle as its front passes ``position`` [m]; NaN if never."""
    return value_at_position(traj, position, "speed")


def worst_entry_overspeed(traj: pd.DataFrame, zone_start: float, zone_limit: float) -> float:
    """Largest (speed on entering the zone - zone limit) [m/s] over the vehicles that enter.

    Positive: someone enters too fast; negative: everybody is already below the limit.
    """
    v = entry_speeds(traj, zone_start).dropna()
    return float(v.max() - zone_limit) if len(v) else math.nan


def zone_travel_times(traj: pd.DataFrame, zone_start: float, zone_end: float) -> pd.Series:
    """Time [s] each vehicle takes from the zone's start to its end (vehicles that cross both)."""
    tt = crossing_times(traj, zone_end) - crossing_times(traj, zone_start)
    return tt.dropna()


def string_stability_ratio(traj: pd.DataFrame, first: int = 3, last: int | None = None) -> float:
    """max_t delta_last / max_t delta_first with delta = max(|e1|, |e2|) (the paper's errors).

    ``last`` defaults to the platoon's last vehicle.  Below 1: the disturbance
    shrinks down the platoon.
    """
    last = int(traj["index"].max()) if last is None else last
    delta = pd.Series(error_delta(traj["e1"].to_numpy(dtype=float), traj["e2"].to_numpy(dtype=float)),
                      index=traj.index)
    d_first = delta[traj["index"] == first]
    d_last = delta[traj["index"] == last]
    if d_first.empty or d_last.empty or d_first.max() == 0:
        return math.nan
    return float(d_last.max() / d_first.max())


def per_vehicle_km(total_mg: float, total_m: float) -> float:
    """Mass per vehicle-kilometre [g/km] from a total mass [mg] and a total distance [m]."""
    return total_mg / total_m if total_m > 0 else math.nan  # mg/m == g/km


def zone_flow_from_detectors(table: pd.DataFrame, zone_start: float, zone_end: float) -> float:
    """Mean measured flow [veh/h] of the induction loops (E1) inside the zone.

    ``table`` is a run folder's ``validation.csv`` (one passage-based flow per
    detector) or ``detectors.csv`` (one row per aggregation interval; intervals
    nobody passed are skipped).  Needs columns ``kind``, ``x`` [m] and ``flow``
    [veh/h]; NaN when they are missing or no loop inside the zone measured a flow.
    """
    if not {"kind", "x", "flow"} <= set(table.columns):
        return math.nan
    sel = (table["kind"] == "E1") & (table["x"] >= zone_start) & (table["x"] <= zone_end) & table["flow"].notna()
    if "vehicles" in table.columns:
        sel &= table["vehicles"] > 0
    return float(table.loc[sel, "flow"].mean()) if sel.any() else math.nan
