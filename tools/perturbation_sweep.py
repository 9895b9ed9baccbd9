"""Initial perturbations across the theorem's non-collision bound, in SUMO.

Along each direction the perturbation grows by a size s; each run reports the
initial state's distance to the target curve against the bound of item 2,
T*inf(v_d)/(max(2+T, 1+M)*(1+T)), the smallest front-to-front spacing
x_{i-1} - x_i (the theorem's notion: it promises > 0) and bumper gap seen, and
SUMO's contacts (vehicles are 5 m long, so SUMO sees a contact when the
front-to-front spacing falls below 5 m).  After the grid, the first
perturbation with a contact is located by bisection.

Directions (T = 1 s, the paper's work zone, 10 vehicles, 60 s):
  dx3        vehicle 3 moved s metres towards vehicle 2;
  dv3        vehicle 3 s m/s slower (vehicle 4 closes in);
  dv2_dx3    vehicle 2 s m/s slower and vehicle 3 s metres closer to it.

    python tools/perturbation_sweep.py --out runs/sweep [--set actuator.max_decel=6]
"""
from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np
import pandas as pd

from _study import SCENARIO_2, run
from sumo_platoon.scenario import parse_assignments  # noqa: E402

DIRECTIONS = {
    "dx3": (lambda s: [{"vehicle": 3, "dx": s}], np.linspace(0.5, 14.5, 15)),
    "dv3": (lambda s: [{"vehicle": 3, "dv": -s}], np.linspace(1.0, 19.0, 10)),
    "dv2_dx3": (lambda s: [{"vehicle": 2, "dv": -s}, {"vehicle": 3, "dx": s}], np.linspace(0.5, 12.5, 13)),
}


def one(direction: str, s: float, extra: dict, out: Path) -> dict:
    make, _ = DIRECTIONS[direction]
    over = extra | {"platoon.vehicles": 10, "simulation.end": 60.0, "platoon.perturbations": make(float(s))}
    summary, traj = run(SCENARIO_2, over, out / f"{direction}_{s:.4f}")
    th = summary["theorem"]
    traj = traj.sort_values(["time", "index"])
    front = (traj["gap"] + 5.0).min()   # front to front [m] = bumper gap + the length of the one ahead
    return {"direction": direction, "size": float(s), "distance": th["distance"],
            "bound": th["noncollision_bound"], "distance_over_bound": th["distance"] / th["noncollision_bound"],
            "min_front_spacing_m": float(front), "min_gap_m": float(traj["gap"].min()),
            "collisions": summary["collisions"], "max_abs_accel": summary["max_abs_accel"]}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--directions", nargs="*", default=list(DIRECTIONS))
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    args = ap.parse_args(argv)
    extra = parse_assignments(args.set)
    rows = []
    for d in args.directions:
        last_ok, first_bad = None, None
        for s in DIRECTIONS[d][1]:
            r = one(d, s, extra, args.out)
            rows.append(r)
            print(" ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in r.items()), flush=True)
            if r["collisions"]:
                first_bad = r
                break
            last_ok = r
        if first_bad is not None and last_ok is not None:
            lo, hi = last_ok["size"], first_bad["size"]
            for _ in range(6):
                mid = 0.5 * (lo + hi)
                r = one(d, mid, extra, args.out)
                rows.append(r)
                if r["collisions"]:
                    hi, first_bad = mid, r
                else:
                    lo = mid
            print(f"{d}: first contact at size {first_bad['size']:.4g}: distance {first_bad['distance']:.4g} = "
                  f"{first_bad['distance_over_bound']:.3g} x the bound {first_bad['bound']:.4g}", flush=True)
        elif first_bad is None:
            print(f"{d}: no contact up to size {DIRECTIONS[d][1][-1]:.4g}", flush=True)
    df = pd.DataFrame(rows).sort_values(["direction", "size"])
    args.out.mkdir(parents=True, exist_ok=True)
    df.to_csv(args.out / "perturbation_sweep.csv", index=False)
    inside = df[df["distance_over_bound"] <= 1]
    print(f"inside the bound: {len(inside)} runs, {int((inside['collisions'] > 0).sum())} with a contact, "
          f"min front spacing {inside['min_front_spacing_m'].min():.4g} m")
    print(df.to_string(index=False))


if __name__ == "__main__":
    main()
