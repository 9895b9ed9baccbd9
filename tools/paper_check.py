#!/usr/bin/env python3
"""Measure the paper's claims on run folders of its two scenarios.

Usage: python tools/paper_check.py RUN_DIR [RUN_DIR ...] [--vehicle 3] [--settle 20]

For each run folder prints: the follower headway band (all followers; vehicles
10, 20, ..., 100; all followers after ``--settle`` seconds), the last
vehicle's largest |v - v_d(x)| and final headway, and for the perturbed
vehicle the decay of delta = max(|e1|, |e2|) against the theorem's
delta(t0)*exp(-(t - t0)): the first step's factor beside exp(-dt) and beside
1 - dt - dt^2/T (the spacing branch under SUMO's Euler update), and the
decay rate fitted over windows of time.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from sumo_platoon.analysis.metrics import decay_envelope_ratio, headway_band  # noqa: E402
from sumo_platoon.control import delta as error_delta  # noqa: E402
from sumo_platoon.io.trajectories import read_trajectories  # noqa: E402


def read(run: Path) -> tuple[pd.DataFrame, dict]:
    cols = ["time", "index", "speed", "e1", "e2", "headway", "mode"]
    traj = read_trajectories(run, cols)
    return traj, json.loads((run / "summary.json").read_text())


def report(run: Path, vehicle: int, settle: float) -> None:
    traj, s = read(run)
    T, dt, n = s["time_headway"], s["step_length"], s["vehicles"]
    t0 = traj["time"].min()
    lo, hi = headway_band(traj)
    plo, phi = headway_band(traj, vehicles=range(10, n + 1, 10))
    slo, shi = headway_band(traj, t_from=t0 + settle)
    print(f"== {run}  (n = {n}, T = {T} s, dt = {dt} s, collisions = {s['collisions']})")
    print(f"  follower headway, all followers, whole run : [{lo:.4f}, {hi:.4f}] s"
          f"  (within {max(1 - lo / T, hi / T - 1) * 100:.2f} % of T)")
    print(f"  vehicles 10, 20, ..., {n - n % 10}              : [{plo:.4f}, {phi:.4f}] s")
    print(f"  all followers after t0 + {settle:g} s           : [{slo:.4f}, {shi:.4f}] s")
    last = s["last_vehicle"]
    print(f"  vehicle {last['index']}: max |v - v_d| = {last['max_speed_error']:.4f} m/s, "
          f"final headway = {last['headway_final']:.4f} s (|h - T| = {abs(last['headway_final'] - T):.4f} s)")
    v = traj[traj["index"] == vehicle].sort_values("time")
    if v.empty:
        return
    delta = error_delta(v["e1"].to_numpy(), v["e2"].to_numpy())
    t, ratio = decay_envelope_ratio(v["time"].to_numpy(), delta)
    if delta[0] < 1e-6:
        print(f"  vehicle {vehicle}: starts on the target curve (delta0 = {delta[0]:.2e})")
        return
    print(f"  vehicle {vehicle}: delta0 = {delta[0]:.4f}; first step factor {delta[1] / delta[0]:.6f} "
          f"(exp(-dt) = {np.exp(-dt):.6f}, 1 - dt - dt^2/T = {1 - dt - dt * dt / T:.6f})")
    for a, b in [(0, 1), (1, 3), (3, 6), (6, 10), (10, 15), (15, 20)]:
        i, j = np.searchsorted(t - t[0], [a, b])
        if j >= len(t) or delta[j] <= 0:
            break
        rate = np.log(delta[i] / delta[j]) / (t[j] - t[i])
        share = (v["mode"].iloc[i:j] == "spacing").mean()
        print(f"    t0+[{a:>2}, {b:>2}] s: decay rate {rate:.3f} 1/s (theorem: 1), "
              f"spacing branch {share * 100:.0f} % of steps, delta/envelope at end {ratio[j]:.3g}")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--vehicle", type=int, default=3, help="vehicle whose decay is measured (default 3)")
    ap.add_argument("--settle", type=float, default=20.0, help="seconds after which the band is re-measured")
    args = ap.parse_args(argv)
    for run in args.runs:
        report(run, args.vehicle, args.settle)
    return 0


if __name__ == "__main__":
    sys.exit(main())
