"""String stability after a perturbation: error peaks along the platoon (pure pandas/numpy).

A platoon is string stable for a perturbation when the peak errors do not
grow from one vehicle to the next.  :func:`peak_errors` gives, per vehicle
index, the peaks of |e1|, |e2| and delta = max(|e1|, |e2|) over a run (from a
``trajectories`` frame); :func:`amplification` the ratio of each vehicle's
peak to its predecessor's.
"""
from __future__ import annotations

import numpy as np
import pandas as pd

from ..control.law import delta as error_delta


def peak_errors(traj: pd.DataFrame, t_from: float | None = None, baseline: pd.DataFrame | None = None
                ) -> pd.DataFrame:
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


def amplification(peaks: pd.DataFrame, column: str = "peak_delta") -> pd.DataFrame:
    """Ratio peak_i / peak_{i-1} along the platoon (NaN where the predecessor's peak is 0)."""
    p = peaks.sort_values("index")
    prev = p[column].shift(1)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(prev > 0, p[column] / prev, np.nan)
    return pd.DataFrame({"index": p["index"].to_numpy(), column: p[column].to_numpy(), "ratio": ratio})


def decay_rate_fit(time, delta, lo: float, hi: float) -> float:
    """Exponential rate r [1/s] of delta(t) ~ exp(-r*t) fitted where lo < delta < hi (log-linear)."""
    t = np.asarray(time, dtype=float)
    d = np.asarray(delta, dtype=float)
    sel = (d > lo) & (d < hi)
    if sel.sum() < 3:
        return float("nan")
    slope = np.polyfit(t[sel], np.log(d[sel]), 1)[0]
    return float(-slope)
