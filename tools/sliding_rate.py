"""The decay rate of delta once it slides along |e1| = |e2|, in SUMO, on a flat stretch.

Vehicle 3 of a 5-vehicle platoon starts 10 m too close to vehicle 2 (the
paper's scenario 2 perturbation), far upstream of the ramp so that v_d is
flat while delta decays.  Prints, per T, gain k and update, the first step's
factor delta(dt)/delta(0) (compare exp(-k*dt)), the exponential rate fitted
from delta's first fall below 1/2 to below 1/50 of delta(0), and the
kinematic prediction 1/(1+T).

    python tools/sliding_rate.py --out runs/sliding
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path

import numpy as np

from _study import SCENARIO_2, _first_passage_rate, run


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--step", type=float, default=0.01)
    args = ap.parse_args(argv)
    print("T_s gain update first_step exp(-k*dt) fitted_rate 1/(1+T) mode_switches_v3")
    for T in (1.0, 2.0):
        for k in (1.0, 3.0):
            for method in ("plain", "step_exact"):
                over = {"platoon.vehicles": 5, "platoon.leader_position": 900.0 if T == 1 else 1000.0,
                        "platoon.time_headway": T, "simulation.end": 40.0, "simulation.step_length": args.step,
                        "controller.speed_gain": k, "controller.spacing_gain": k,
                        "controller.discretization": method}
                _, traj = run(SCENARIO_2, over, args.out / f"T{T:g}_k{k:g}_{method}")
                v = traj[traj["index"] == 3].sort_values("time")
                d = np.fmax(v["e1"].abs().to_numpy(), v["e2"].abs().to_numpy())
                t = v["time"].to_numpy() - v["time"].iloc[0]
                switches = int((v["mode"] != v["mode"].shift()).sum() - 1)
                print(f"{T:g} {k:g} {method} {d[1] / d[0]:.6f} {math.exp(-k * args.step):.6f} "
                      f"{_first_passage_rate(t, d):.4f} {1 / (1 + T):.4f} {switches}", flush=True)


if __name__ == "__main__":
    main()
