"""The decay rate of delta once it slides along |e1| = |e2|, in SUMO, on a flat stretch.

Vehicle 3 of a 5-vehicle platoon starts 10 m too close to vehicle 2 (the
paper's scenario 2 perturbation), far upstream of the ramp so that v_d is
flat while delta decays.  Prints, per T, gain k and update, the first step's
factor delta(dt)/delta(0) (compare exp(-k*dt)), the exponential rate fitted
from delta's first fall below 1/2 to below 1/50 of delta(0), and the
kinematic prediction 1/(1+T).  The eight runs are the cases of one sweep.

    python studies/sliding_rate.py --out runs/sliding [--workers 2]
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from _study import SCENARIO_2, first_passage_rate, run_results


def settings(step: float):
    """(T, k, update, overrides) of every run, in the order of the table."""
    for T in (1.0, 2.0):
        for k in (1.0, 3.0):
            for method in ("plain", "step_exact"):
                yield T, k, method, {"platoon.vehicles": 5, "platoon.leader_position": 900.0 if T == 1 else 1000.0,
                                     "platoon.time_headway": T, "simulation.end": 40.0,
                                     "simulation.step_length": step, "controller.speed_gain": k,
                                     "controller.spacing_gain": k, "controller.discretization": method,
                                     "output.parquet": True}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--step", type=float, default=0.01)
    ap.add_argument("--workers", type=int, help="runs at once (default: the machine's cores)")
    args = ap.parse_args(argv)
    runs = list(settings(args.step))
    results = run_results(SCENARIO_2, [r[3] for r in runs], args.out, "sliding", args.workers)
    print("T_s gain update first_step exp(-k*dt) fitted_rate 1/(1+T) mode_switches_v3")
    for (T, k, method, _), (_, traj) in zip(runs, results):
        v = traj[traj["index"] == 3].sort_values("time")
        d = np.fmax(v["e1"].abs().to_numpy(), v["e2"].abs().to_numpy())
        t = v["time"].to_numpy() - v["time"].iloc[0]
        switches = int((v["mode"] != v["mode"].shift()).sum() - 1)
        print(f"{T:g} {k:g} {method} {d[1] / d[0]:.6f} {math.exp(-k * args.step):.6f} "
              f"{first_passage_rate(t, d):.4f} {1 / (1 + T):.4f} {switches}", flush=True)


if __name__ == "__main__":
    main()
