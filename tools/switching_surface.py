"""How a run's vehicles ride the law's switching surface |e1| = |e2|: branch switches, jerk, headway by speed deficit.

The paper's feedback takes the speed branch where |e1| >= |e2| and the spacing branch elsewhere.  Where both
errors are negative (slower than v_d and closer than T*v: behind a slower vehicle) the two branches disagree:
the speed branch speeds up, the spacing branch brakes.  This tool measures, from a run folder's trajectories,
how often the branch changes from one step to the next, the jerk of the commanded acceleration, and each logged
member's time headway against its speed deficit -v_d + v (how much shorter than T it follows).

    python tools/switching_surface.py RUN_DIR [RUN_DIR ...]

Prints two Markdown tables per run folder, under its name; reads its trajectories.parquet or trajectories.csv.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from sumo_platoon.io.run_folder import FolderProblem
from sumo_platoon.io.trajectories import read_trajectories

#: [m/s] bins of the speed deficit v_d - v (positive: slower than v_d)
DEFICIT_BINS = [-np.inf, 0.5, 2.0, 5.0, 10.0, np.inf]
#: The columns read
COLUMNS = ["time", "vehicle", "speed", "accel", "mode", "e1", "e2", "headway"]


def trajectories(run_dir: Path) -> pd.DataFrame:
    """The run's trajectories (the package's reader), or an error line naming the folder."""
    try:
        return read_trajectories(run_dir, COLUMNS)
    except (FileNotFoundError, FolderProblem) as exc:
        raise SystemExit(f"error: {exc} (was the log on?)") from None


def step_figures(t: pd.DataFrame) -> dict:
    """Per vehicle-step: the share of steps whose branch differs from the step before, the share whose commanded
    acceleration changes sign, and its jerk |du/dt| [m/s^3] (median, 90th, 99th percentile)."""
    t = t.sort_values(["vehicle", "time"])
    by = t.groupby("vehicle", observed=True)
    mode = t["mode"].astype(str)
    before = by["mode"].shift().astype(str)
    known = by["time"].shift().notna()
    dt = t["time"] - by["time"].shift()
    accel = t["accel"].to_numpy(dtype=float)
    accel_before = by["accel"].shift().to_numpy(dtype=float)
    seen = known.to_numpy()
    jump = np.abs(accel - accel_before)[seen]   # [m/s^2] from one step to the next
    jerk = jump / dt.to_numpy()[seen]
    flips = (np.sign(accel) * np.sign(accel_before) < 0)[seen]
    return {"vehicle-steps": int(known.sum()), "branch changes per step": float((mode != before)[known].mean()),
            "commanded acceleration changes sign, per step": float(flips.mean()),
            "the command's jump where its sign changes [m/s^2], median":
                float(np.nanmedian(jump[flips])) if flips.any() else float("nan"),
            "jerk of the command [m/s^3], median": float(np.nanquantile(jerk, 0.5)),
            "jerk 90th percentile": float(np.nanquantile(jerk, 0.9)),
            "jerk 99th percentile": float(np.nanquantile(jerk, 0.99))}


def headway_by_deficit(t: pd.DataFrame) -> pd.DataFrame:
    """The logged members (a headway) above 5 m/s: their time headway [s] by speed deficit v_d - v [m/s]."""
    m = t[t["headway"].notna() & (t["speed"] > 5.0)].copy()
    m["deficit"] = pd.cut(-m["e1"], DEFICIT_BINS)
    return m.groupby("deficit", observed=True).agg(
        rows=("time", "size"), headway_median_s=("headway", "median"),
        headway_p05_s=("headway", lambda h: h.quantile(0.05)), e2_median_m=("e2", "median"),
        spacing_branch_share=("mode", lambda x: (x.astype(str) == "spacing").mean()))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders")
    args = ap.parse_args(argv)
    for run in args.runs:
        t = trajectories(run)
        print(f"**{run.name}**\n\n| figure | value |\n|---|---|")
        for k, v in step_figures(t).items():
            print(f"| {k} | {v:,.3f} |" if isinstance(v, float) else f"| {k} | {v:,} |")
        table = headway_by_deficit(t)
        print("\n| speed deficit v_d - v [m/s] | member-steps | headway median [s] | 5th percentile [s] "
              "| e2 median [m] | spacing branch |\n|---|---|---|---|---|---|")
        for deficit, row in table.iterrows():
            print(f"| {deficit} | {int(row['rows']):,} | {row['headway_median_s']:.3f} | {row['headway_p05_s']:.3f} "
                  f"| {row['e2_median_m']:.2f} | {row['spacing_branch_share']:.2f} |")
        print()
    return 0


if __name__ == "__main__":
    sys.exit(main())
