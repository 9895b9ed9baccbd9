"""The paper's scenarios with realistic actuation and sensing, in SUMO.

Each configuration adds to the one before: saturation at +2.5 / -6 m/s^2,
a first-order actuator lag tau = 0.5 s, sensor noise (gap 0.1 m, speeds
0.05 m/s, seeded) and a 0.1 s measurement delay.  For scenario 1 and 2
(100 vehicles, 0.1 s step, 450 s) it prints the follower headway band,
max |v - v_d|, the largest acceleration applied (from the speeds SUMO
reports), the smallest bumper gap, SUMO's contacts, and for scenario 2 the
worst ratio of delta_i(t) to delta_i(t0)*exp(-(t - t0)).  Each scenario's
configurations are the cases of one sweep (``--workers`` at a time).

    python studies/realism_study.py --out runs/realism [--set controller.discretization='"step_exact"']
"""
from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from _study import SCENARIO_1, SCENARIO_2, envelope_figures, row_text, run_results
from sumo_platoon.scenario import parse_assignments

CONFIGS = {
    "paper": {},
    "saturation": {"actuator.max_accel": 2.5, "actuator.max_decel": 6.0},
    "+lag": {"actuator.max_accel": 2.5, "actuator.max_decel": 6.0, "actuator.lag": 0.5},
    "+noise": {"actuator.max_accel": 2.5, "actuator.max_decel": 6.0, "actuator.lag": 0.5,
               "sensor.gap_noise": 0.1, "sensor.speed_noise": 0.05, "sensor.seed": 7},
    "+delay": {"actuator.max_accel": 2.5, "actuator.max_decel": 6.0, "actuator.lag": 0.5,
               "sensor.gap_noise": 0.1, "sensor.speed_noise": 0.05, "sensor.seed": 7, "sensor.delay": 0.1},
}


def applied_extremes(traj: pd.DataFrame, dt: float) -> tuple[float, float]:
    t = traj.sort_values(["index", "time"])
    a = (t.groupby("index")["speed"].shift(-1) - t["speed"]) / dt
    return float(a.min()), float(a.max())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--configs", nargs="*", default=list(CONFIGS))
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--workers", type=int, help="runs at once (default: the machine's cores)")
    args = ap.parse_args(argv)
    extra = parse_assignments(args.set)
    overs = [extra | CONFIGS[name] | {"output.parquet": True} for name in args.configs]
    results = {label: run_results(path, overs, args.out, label, args.workers)
               for label, path in (("s1", SCENARIO_1), ("s2", SCENARIO_2))}
    rows = []
    for i, name in enumerate(args.configs):
        for label in ("s1", "s2"):
            summary, traj = results[label][i]
            lo, hi = applied_extremes(traj, summary["step_length"])
            row = {"config": name, "scenario": label, "headway_min": summary["headway_min"],
                   "headway_max": summary["headway_max"], "max_speed_error": summary["max_speed_error"],
                   "applied_accel_min": lo, "applied_accel_max": hi, "min_gap_m": summary["min_gap"],
                   "collisions": summary["collisions"],
                   "final_headway_last": summary["last_vehicle"]["headway_final"]}
            if label == "s2":
                row["worst_ratio"] = envelope_figures(traj)["worst_ratio"]
            rows.append(row)
            print(row_text(row), flush=True)
    df = pd.DataFrame(rows)
    df.to_csv(args.out / "realism_study.csv", index=False)
    print(df.to_string(index=False))


if __name__ == "__main__":
    main()
