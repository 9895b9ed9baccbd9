"""Search decay laws, gains and updates for the narrowest headway band on scenario 1.

Uses the replica of SUMO's position update (:mod:`sumo_platoon.experiments.replica`: the real
controller, numpy, no SUMO), the settings in parallel processes (``--workers``), so that dozens
of settings take a minute; confirm the best ones in SUMO with ``sumo-platoon run``.  Prints one
line per setting, sorted by the band's half-width max(1 - min, max - 1)/T, with max |u| so that
settings needing unrealistic accelerations can be ruled out.

    python studies/headway_search.py [--step 0.1] [--vehicles 100]
"""
from __future__ import annotations

import argparse
import itertools

from _study import SCENARIO_1, in_processes
from sumo_platoon.experiments.replica import replica_run
from sumo_platoon.scenario import load_scenario, parse_assignments


def settings():
    for k1, k2 in itertools.product([0.5, 1.0, 2.0, 5.0], repeat=2):
        for method in ("plain", "step_exact"):
            yield {"controller.speed_gain": k1, "controller.spacing_gain": k2, "controller.discretization": method}
    for law, scale in itertools.product(["saturated", "tanh"], [0.05, 0.2, 1.0]):
        for k in (1.0, 3.0):
            yield {"controller.speed_law": law, "controller.spacing_law": law, "controller.speed_scale": scale,
                   "controller.spacing_scale": scale, "controller.speed_gain": k, "controller.spacing_gain": k,
                   "controller.discretization": "step_exact"}
    for k in (1.0, 2.0):
        yield {"simulation.integrator": "ballistic", "controller.discretization": "step_exact",
               "controller.speed_gain": k, "controller.spacing_gain": k}


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--step", type=float, default=0.1)
    ap.add_argument("--vehicles", type=int, default=100)
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE")
    ap.add_argument("--workers", type=int, help="settings at once (default: the machine's cores)")
    args = ap.parse_args(argv)
    extra = parse_assignments(args.set)
    overs = list(settings())
    scenarios = [load_scenario(SCENARIO_1, extra | over | {"simulation.step_length": args.step,
                                                            "platoon.vehicles": args.vehicles}) for over in overs]
    rows = []
    for over, r in zip(overs, in_processes(replica_run, scenarios, args.workers)):
        half = max(1 - r["headway_min"], r["headway_max"] - 1)
        rows.append((half, r, over))
    rows.sort(key=lambda t: t[0])
    for half, r, over in rows:
        short = {k.split(".")[1]: v for k, v in over.items()}
        print(f"+-{100 * half:.2f}%  [{r['headway_min']:.4f}, {r['headway_max']:.4f}]  max|u| "
              f"{r['max_abs_accel']:.2f}  max|e1| {r['max_speed_error']:.3f}  {short}")


if __name__ == "__main__":
    main()
