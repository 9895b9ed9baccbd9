"""String stability after a perturbation: error peaks along the platoon (pure numpy; pandas for frames).

A platoon is string stable for a perturbation when the peak errors do not
grow from one vehicle to the next.  :func:`peak_errors` gives, per vehicle
index, the peaks of |e1|, |e2| and delta = max(|e1|, |e2|) over a run (from a
``trajectories`` frame); :func:`amplification` the ratio of each vehicle's
peak to its predecessor's; :func:`peak_ratios` the same ratios on plain arrays
(what :mod:`sumo_platoon.analysis.safety` builds its verdict on).  pandas is
imported only by the functions that take frames, so a run's path does not load it.
"""
from __future__ import annotations

import numpy as np

from ..control.law import delta as error_delta


def peak_errors(traj, t_from: float | None = None, baseline=None):
    """Peak |e1| [m/s], |e2| [m] and delta per vehicle index, leader first.

    Parameters
    ----------
    traj : DataFrame
        ``time``, ``index``, ``e1``, ``e2`` columns (the trajectories schema).
    t_from : float, optional
        Only samples at or after this time [s].
    baseline : DataFrame, optional
        The same scenario without the perturbation: its errors are subtracted
        sample by sample (same times and indices), so that what is left is the
        perturbation's own effect and not, say, the profile's ramps.
    """
    import pandas as pd

    cols = ["time", "index", "e1", "e2"]
    df = traj[cols].copy()
    if baseline is not None:
        b = baseline[cols].rename(columns={"e1": "b1", "e2": "b2"})
        df = df.merge(b, on=["time", "index"], how="inner")
        df["e1"] = df["e1"] - df["b1"]
        df["e2"] = df["e2"] - df["b2"]
    if t_from is not None:
        df = df[df["time"] >= t_from]
    df["abs_e1"] = df["e1"].abs()
    df["abs_e2"] = df["e2"].abs()
    df["delta"] = error_delta(df["e1"].to_numpy(dtype=float), df["e2"].to_numpy(dtype=float))
    g = df.groupby("index")
    out = pd.DataFrame({"peak_e1": g["abs_e1"].max(), "peak_e2": g["abs_e2"].max(), "peak_delta": g["delta"].max(),
                        "time_of_peak": df.loc[g["delta"].idxmax(), "time"].to_numpy()})
    return out.reset_index()


def peak_ratios(peaks, floor: float = 0.0) -> np.ndarray:
    """peak_i / peak_{i-1} along a string ordered leader first; NaN where the predecessor's peak is NaN or
    not above ``floor`` (a disturbance too small to measure a growth from).

    Parameters
    ----------
    peaks : array_like
        One peak per vehicle, leader first (NaN: no error measured, for example the leader's e2).
    floor : float
        The noise floor, in the peaks' unit: a predecessor's peak at or below it gives no ratio.

    Returns
    -------
    ndarray
        One ratio per vehicle; the first is NaN (the leader has no predecessor).
    """
    p = np.asarray(peaks, dtype=float)
    ratio = np.full(p.shape, np.nan)
    if p.size > 1:
        prev, cur = p[:-1], p[1:]
        with np.errstate(invalid="ignore"):
            ok = (prev > floor) & (prev > 0) & ~np.isnan(cur)
        ratio[1:][ok] = cur[ok] / prev[ok]
    return ratio


def amplification(peaks, column: str = "peak_delta"):
    """Ratio peak_i / peak_{i-1} along the platoon (NaN where the predecessor's peak is 0)."""
    import pandas as pd

    p = peaks.sort_values("index")
    return pd.DataFrame({"index": p["index"].to_numpy(), column: p[column].to_numpy(),
                         "ratio": peak_ratios(p[column].to_numpy(dtype=float))})


def decay_rate_fit(time, delta, lo: float, hi: float) -> float:
    """Exponential rate r [1/s] of delta(t) ~ exp(-r*t) fitted where lo < delta < hi (log-linear)."""
    t = np.asarray(time, dtype=float)
    d = np.asarray(delta, dtype=float)
    sel = (d > lo) & (d < hi)
    if sel.sum() < 3:
        return float("nan")
    slope = np.polyfit(t[sel], np.log(d[sel]), 1)[0]
    return float(-slope)
