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

The runs go in rounds, each one sweep: the next ``--workers`` sizes of every
direction still on its grid (a direction stops at its first contact, the
sizes after it in its round are dropped), then each bisection step of every
direction at once.

    python studies/perturbation_sweep.py --out runs/sweep [--set actuator.max_decel=6] [--workers 2]
"""
from __future__ import annotations

import argparse
import os
from pathlib import Path

import numpy as np
import pandas as pd

from _study import SCENARIO_2, row_text, run_results
from sumo_platoon.scenario import parse_assignments

DIRECTIONS = {
    "dx3": (lambda s: [{"vehicle": 3, "dx": s}], np.linspace(0.5, 14.5, 15)),
    "dv3": (lambda s: [{"vehicle": 3, "dv": -s}], np.linspace(1.0, 19.0, 10)),
    "dv2_dx3": (lambda s: [{"vehicle": 2, "dv": -s}, {"vehicle": 3, "dx": s}], np.linspace(0.5, 12.5, 13)),
}
BISECTIONS = 6


def measure(points: list[tuple[str, float]], extra: dict, out: Path, workers) -> list[dict]:
    """One round: every (direction, size) run as a case of one sweep; their rows, in order."""
    overs = [extra | {"platoon.vehicles": 10, "simulation.end": 60.0, "output.parquet": True,
                      "platoon.perturbations": DIRECTIONS[d][0](float(s))} for d, s in points]
    rows = []
    for (direction, s), (summary, traj) in zip(points, run_results(SCENARIO_2, overs, out, "sweep", workers)):
        th = summary["theorem"]
        traj = traj.sort_values(["time", "index"])
        front = (traj["gap"] + 5.0).min()   # front to front [m] = bumper gap + the length of the one ahead
        rows.append({"direction": direction, "size": float(s), "distance": th["distance"],
                     "bound": th["noncollision_bound"], "distance_over_bound": th["distance"] / th["noncollision_bound"],
                     "min_front_spacing_m": float(front), "min_gap_m": float(traj["gap"].min()),
                     "collisions": summary["collisions"], "max_abs_accel": summary["max_abs_accel"]})
    return rows


def grid(directions, extra, out, workers, chunk: int) -> tuple[list[dict], dict]:
    """Every direction's grid up to its first contact; the rows, and (last size without, first with) by direction."""
    rows, edges, todo = [], {}, {d: list(DIRECTIONS[d][1]) for d in directions}
    while todo:
        points = [(d, s) for d, sizes in todo.items() for s in sizes[:chunk]]
        measured = measure(points, extra, out, workers)
        for d in list(todo):
            last_ok, first_bad = edges.get(d, (None, None))
            for r in [r for r in measured if r["direction"] == d]:
                rows.append(r)
                print(row_text(r), flush=True)
                if r["collisions"]:
                    first_bad = r
                    break
                last_ok = r
            edges[d] = (last_ok, first_bad)
            todo[d] = todo[d][chunk:]
            if first_bad is not None or not todo[d]:
                del todo[d]
    return rows, edges


def bisect(edges: dict, extra, out, workers) -> list[dict]:
    """The first contact of every direction that has one, closer by :data:`BISECTIONS` halvings; the rows."""
    rows = []
    brackets = {d: [ok["size"], bad["size"], bad] for d, (ok, bad) in edges.items() if ok and bad}
    for _ in range(BISECTIONS if brackets else 0):
        points = [(d, 0.5 * (lo + hi)) for d, (lo, hi, _) in brackets.items()]
        for r in measure(points, extra, out, workers):
            rows.append(r)
            b = brackets[r["direction"]]
            if r["collisions"]:
                b[1], b[2] = r["size"], r
            else:
                b[0] = r["size"]
    for d, (ok, bad) in edges.items():
        if d in brackets:
            first = brackets[d][2]
            print(f"{d}: first contact at size {first['size']:.4g}: distance {first['distance']:.4g} = "
                  f"{first['distance_over_bound']:.3g} x the bound {first['bound']:.4g}", flush=True)
        elif bad is None:
            print(f"{d}: no contact up to size {DIRECTIONS[d][1][-1]:.4g}", flush=True)
    return rows


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", required=True, type=Path)
    ap.add_argument("--directions", nargs="*", default=list(DIRECTIONS))
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--workers", type=int, help="runs at once (default: the machine's cores)")
    args = ap.parse_args(argv)
    extra = parse_assignments(args.set)
    rows, edges = grid(args.directions, extra, args.out, args.workers, args.workers or os.cpu_count() or 1)
    rows += bisect(edges, extra, args.out, args.workers)
    df = pd.DataFrame(rows).sort_values(["direction", "size"])
    df.to_csv(args.out / "perturbation_sweep.csv", index=False)
    inside = df[df["distance_over_bound"] <= 1]
    print(f"inside the bound: {len(inside)} runs, {int((inside['collisions'] > 0).sum())} with a contact, "
          f"min front spacing {inside['min_front_spacing_m'].min():.4g} m")
    print(df.to_string(index=False))


if __name__ == "__main__":
    main()
