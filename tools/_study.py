"""Shared helpers of the studies in tools/: run a scenario variant in SUMO and measure it."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from sumo_platoon.scenario import load_scenario  # noqa: E402
from sumo_platoon.io.trajectories import read_trajectories  # noqa: E402
from sumo_platoon.sumo.run import run_scenario  # noqa: E402
from sumo_platoon.analysis.string_stability import decay_rate_fit  # noqa: E402

SCENARIO_1 = ROOT / "scenarios" / "workzone.toml"
SCENARIO_2 = ROOT / "scenarios" / "workzone_perturbed.toml"


def run(scenario: Path, overrides: dict, out: Path):
    """Run one variant (replacing an earlier run of it in ``out``); return (summary, trajectories frame)."""
    sc = load_scenario(scenario, overrides | {"output.parquet": True})
    summary = run_scenario(sc, out, progress=False, force=True)
    traj = read_trajectories(out)
    return summary, traj


def envelope_figures(traj: pd.DataFrame, rate: float = 1.0, floor: float = 1e-2) -> dict:
    """How delta_i(t) compares with delta_i(t0)*exp(-rate*(t - t0)) for every vehicle with delta_i(t0) > 0.

    ``worst_ratio``: max of delta/envelope while the envelope is above ``floor``*delta(t0);
    ``first_step``: delta(t0 + dt)/delta(t0) of the worst vehicle; ``fit_rate``: the
    exponential rate fitted to its delta from its first fall below 1/2 to its first fall
    below 1/50 of delta(t0) (before the ramp's own disturbance takes over).
    """
    t0 = traj["time"].min()
    worst = {"worst_ratio": np.nan, "worst_vehicle": None, "first_step": np.nan, "fit_rate": np.nan}
    for idx, v in traj.groupby("index"):
        v = v.sort_values("time")
        d = np.fmax(v["e1"].abs().to_numpy(), v["e2"].abs().fillna(0.0).to_numpy())
        if d[0] < 1e-6:
            continue
        t = v["time"].to_numpy() - t0
        env = d[0] * np.exp(-rate * t)
        sel = env >= floor * d[0]
        ratio = float(np.max(d[sel] / env[sel]))
        if not ratio <= worst["worst_ratio"]:
            worst = {"worst_ratio": ratio, "worst_vehicle": int(idx), "first_step": float(d[1] / d[0]),
                     "fit_rate": _first_passage_rate(t, d)}
    return worst


def _first_passage_rate(t, d) -> float:
    below_half = np.flatnonzero(d < 0.5 * d[0])
    below_50th = np.flatnonzero(d < 0.02 * d[0])
    if not below_half.size or not below_50th.size:
        return float("nan")
    a, b = below_half[0], below_50th[0]
    return decay_rate_fit(t[a:b + 1], d[a:b + 1], 0.0, np.inf)
