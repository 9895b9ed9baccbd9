"""Step length x {plain, step-exact} x gains on the paper's two scenarios, in SUMO.

For every combination it runs scenario 1 (on the target curve) and scenario 2
(vehicle 3 moved 10 m forward) and prints one row: the follower headway band
and max |v - v_d| of scenario 1, and for scenario 2 the worst ratio of
delta_i(t) to the envelope delta_i(t0)*exp(-k*(t - t0)) (k = the gain; the
paper's envelope for k = 1), the first step's factor delta(dt)/delta(0)
(compare exp(-k*dt)) and the rate fitted to delta once it is below a tenth.

The 0.01 s rows use 20 vehicles and end = 120 s (ten times the steps of the
0.1 s rows); the others the paper's 100 vehicles and 450 s.  Each scenario's
variants are the cases of one sweep (``--workers`` at a time).

    python studies/discretization_study.py --out runs/disc [--steps 0.1 0.5] [--gains 1 2] [--workers 2]
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import pandas as pd

from _study import SCENARIO_1, SCENARIO_2, envelope_figures, row_text, run_results
from sumo_platoon.scenario import parse_assignments


def variants(steps, gains, methods, extra: dict) -> list[dict]:
    """The overrides of every (step, gain, update), in the order of the table."""
    out = []
    for dt in steps:
        for k in gains:
            for method in methods:
                over = extra | {"simulation.step_length": dt, "controller.discretization": method,
                                "controller.speed_gain": k, "controller.spacing_gain": k, "output.parquet": True}
                if dt < 0.05:
                    over |= {"platoon.vehicles": 20, "simulation.end": 120.0}
                out.append(over)
    return out


def row(over: dict, s1: dict, s2: dict, traj2: pd.DataFrame) -> dict:
    dt, k = over["simulation.step_length"], over["controller.speed_gain"]
    env = envelope_figures(traj2, rate=k)
    return {"step_s": dt, "gain": k, "update": over["controller.discretization"], "vehicles": s1["vehicles"],
            "s1_headway_min": s1["headway_min"], "s1_headway_max": s1["headway_max"],
            "s1_max_speed_error": s1["max_speed_error"], "s1_max_abs_accel": s1["max_abs_accel"],
            "s2_headway_min": s2["headway_min"], "s2_headway_max": s2["headway_max"],
            "s2_max_abs_accel": s2["max_abs_accel"], "s2_collisions": s2["collisions"],
            "s2_worst_ratio": env["worst_ratio"], "s2_worst_vehicle": env["worst_vehicle"],
            "s2_first_step": env["first_step"], "exp_minus_k_dt": math.exp(-k * dt),
            "s2_fit_rate": env["fit_rate"]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--steps", nargs="*", type=float, default=[0.01, 0.1, 0.2, 0.5])
    ap.add_argument("--gains", nargs="*", type=float, default=[1.0, 2.0, 5.0])
    ap.add_argument("--methods", nargs="*", default=["plain", "step_exact"])
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE", help="extra override for all runs")
    ap.add_argument("--workers", type=int, help="runs at once (default: the machine's cores)")
    args = ap.parse_args(argv)
    overs = variants(args.steps, args.gains, args.methods, parse_assignments(args.set))
    s1 = run_results(SCENARIO_1, overs, args.out, "s1", args.workers)
    s2 = run_results(SCENARIO_2, overs, args.out, "s2", args.workers)
    rows = []
    for over, (sum1, _), (sum2, traj2) in zip(overs, s1, s2):
        rows.append(row(over, sum1, sum2, traj2))
        print(row_text(rows[-1]), flush=True)
    df = pd.DataFrame(rows)
    df.to_csv(args.out / "discretization_study.csv", index=False)
    print(df.to_markdown(index=False, floatfmt=".4g") if _has_tabulate() else df.to_string(index=False))


def _has_tabulate() -> bool:
    try:
        import tabulate  # noqa: F401
        return True
    except ImportError:
        return False


if __name__ == "__main__":
    main()
