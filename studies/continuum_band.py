"""The headway band of the paper's scenario 1 as the step shrinks: what the continuous law itself does.

    python studies/continuum_band.py [--steps 0.1 0.05 0.01 0.005] [--vehicles 100] [--ramps 500 1000 2000]

The real controller drives the platoon on the replica of SUMO's Euler position update
(:mod:`sumo_platoon.experiments.replica`, numpy, no SUMO), so small steps are cheap; the settings
run in parallel processes (``--workers``).  As dt -> 0 the band tends to the band of the continuous
law: what the kinks of v_d cost even without discretization; a longer ramp (a smaller slope M)
narrows it.  Prints one row per ramp length and step.
"""
from __future__ import annotations

import argparse

from _study import SCENARIO_1, in_processes
from sumo_platoon.experiments.replica import replica_run
from sumo_platoon.scenario import load_scenario


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", nargs="+", type=float, default=[0.1, 0.05, 0.01, 0.005])
    ap.add_argument("--vehicles", type=int, default=100)
    ap.add_argument("--ramps", nargs="+", type=float, default=[500.0], help="[profile] ramp_length values [m]")
    ap.add_argument("--workers", type=int, help="settings at once (default: the machine's cores)")
    args = ap.parse_args(argv)
    settings = [(ramp, dt) for ramp in args.ramps for dt in args.steps]
    scenarios = [load_scenario(SCENARIO_1, {
        "simulation.step_length": dt, "platoon.vehicles": args.vehicles, "profile.ramp_length": ramp,
        # the platoon starts 100 m before the ramp, as in the scenario
        "platoon.leader_position": 3000.1 - ramp - 100.0}) for ramp, dt in settings]
    print("ramp_m M_per_s dt_s headway_min_s headway_max_s half_width_pct max_speed_error_mps")
    for (ramp, dt), sc, r in zip(settings, scenarios, in_processes(replica_run, scenarios, args.workers)):
        T = sc.platoons[0].time_headway
        half = max(1 - r["headway_min"] / T, r["headway_max"] / T - 1) * 100
        print(f"{ramp:g} {10.0 / ramp:.4g} {dt:g} {r['headway_min']:.4f} {r['headway_max']:.4f} {half:.2f} "
              f"{r['max_speed_error']:.4f}", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
