#!/usr/bin/env python3
"""Measure the paper's claims on run folders of its two scenarios.

Usage: python studies/paper_check.py RUN_DIR [RUN_DIR ...] [--vehicle 3] [--settle 20] [--markdown FILE --names ...]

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
from pathlib import Path

import numpy as np
import pandas as pd

from sumo_platoon.analysis.metrics import decay_envelope_ratio, headway_band
from sumo_platoon.control import delta as error_delta
from sumo_platoon.io.trajectories import read_trajectories


def read(run: Path) -> tuple[pd.DataFrame, dict]:
    cols = ["time", "index", "speed", "e1", "e2", "headway", "mode"]
    traj = read_trajectories(run, cols)
    return traj, json.loads((run / "summary.json").read_text())


def measure(run: Path, vehicle: int, settle: float) -> dict:
    """The paper's figures of one run folder: headway bands, the last vehicle, the perturbed vehicle's decay."""
    traj, s = read(run)
    T, dt, n = s["time_headway"], s["step_length"], s["vehicles"]
    t0 = traj["time"].min()
    m = {"run": str(run), "vehicles": n, "T": T, "dt": dt, "collisions": s["collisions"],
         "band": headway_band(traj), "band_every_10th": headway_band(traj, vehicles=range(10, n + 1, 10)),
         "band_settled": headway_band(traj, t_from=t0 + settle), "settle": settle, "last": s["last_vehicle"],
         "max_abs_accel": s["max_abs_accel"], "wall_seconds": s.get("wall_seconds"), "vehicle": vehicle,
         "windows": []}
    v = traj[traj["index"] == vehicle].sort_values("time")
    if v.empty:
        return m
    delta = error_delta(v["e1"].to_numpy(), v["e2"].to_numpy())
    m["delta0"] = float(delta[0])
    if delta[0] < 1e-6:
        return m
    t, ratio = decay_envelope_ratio(v["time"].to_numpy(), delta)
    m |= {"first_step": float(delta[1] / delta[0]), "exp_dt": float(np.exp(-dt)), "euler": 1 - dt - dt * dt / T}
    for a, b in [(0, 1), (1, 3), (3, 6), (6, 10), (10, 15), (15, 20)]:
        i, j = np.searchsorted(t - t[0], [a, b])
        if j >= len(t) or delta[j] <= 0:
            break
        m["windows"].append({"from": a, "to": b, "rate": float(np.log(delta[i] / delta[j]) / (t[j] - t[i])),
                             "spacing_share": float((v["mode"].iloc[i:j] == "spacing").mean()),
                             "ratio": float(ratio[j])})
    return m


def report(run: Path, vehicle: int, settle: float) -> None:
    m = measure(run, vehicle, settle)
    n, T, dt = m["vehicles"], m["T"], m["dt"]
    (lo, hi), (plo, phi), (slo, shi) = m["band"], m["band_every_10th"], m["band_settled"]
    print(f"== {run}  (n = {n}, T = {T} s, dt = {dt} s, collisions = {m['collisions']})")
    print(f"  follower headway, all followers, whole run : [{lo:.4f}, {hi:.4f}] s"
          f"  (within {max(1 - lo / T, hi / T - 1) * 100:.2f} % of T)")
    print(f"  vehicles 10, 20, ..., {n - n % 10}              : [{plo:.4f}, {phi:.4f}] s")
    print(f"  all followers after t0 + {settle:g} s           : [{slo:.4f}, {shi:.4f}] s")
    last = m["last"]
    print(f"  vehicle {last['index']}: max |v - v_d| = {last['max_speed_error']:.4f} m/s, "
          f"final headway = {last['headway_final']:.4f} s (|h - T| = {abs(last['headway_final'] - T):.4f} s)")
    if "delta0" not in m:
        return
    if "first_step" not in m:
        print(f"  vehicle {vehicle}: starts on the target curve (delta0 = {m['delta0']:.2e})")
        return
    print(f"  vehicle {vehicle}: delta0 = {m['delta0']:.4f}; first step factor {m['first_step']:.6f} "
          f"(exp(-dt) = {m['exp_dt']:.6f}, 1 - dt - dt^2/T = {m['euler']:.6f})")
    for w in m["windows"]:
        print(f"    t0+[{w['from']:>2}, {w['to']:>2}] s: decay rate {w['rate']:.3f} 1/s (theorem: 1), "
              f"spacing branch {w['spacing_share'] * 100:.0f} % of steps, delta/envelope at end {w['ratio']:.3g}")


def markdown(measured: list[dict], names: list[str]) -> str:
    """The runs side by side as a Markdown table, and the perturbed vehicle's decay as a second one."""
    def band(b):
        return f"[{b[0]:.4f}, {b[1]:.4f}] s"

    rows = [("collisions", lambda m: str(m["collisions"])),
            ("follower headway, whole run", lambda m: band(m["band"])),
            ("vehicles 10, 20, ..., 100", lambda m: band(m["band_every_10th"])),
            ("every follower after t0 + 20 s", lambda m: band(m["band_settled"])),
            ("last vehicle: max \\|v - v_d(x)\\|", lambda m: f"{m['last']['max_speed_error']:.4f} m/s"),
            ("last vehicle: final headway", lambda m: f"{m['last']['headway_final']:.4f} s"),
            ("max \\|u\\|", lambda m: f"{m['max_abs_accel']:.3g} m/s^2"),
            ("wall time of the run", lambda m: f"{m['wall_seconds']:.1f} s")]
    out = ["| | " + " | ".join(names) + " |", "|---|" + "---|" * len(names)]
    out += [f"| {label} | " + " | ".join(f(m) for m in measured) + " |" for label, f in rows]
    for name, m in zip(names, measured):
        if not m.get("windows"):
            continue
        out += ["", f"Vehicle {m['vehicle']} in {name}: delta0 = {m['delta0']:.4g}, first step factor "
                f"{m['first_step']:.6f} (exp(-dt) = {m['exp_dt']:.6f}, 1 - dt - dt^2/T = {m['euler']:.6f}).", "",
                "| window after t0 | fitted decay rate [1/s] | steps in the spacing branch | delta / envelope at its end |",
                "|---|---|---|---|"]
        out += [f"| {w['from']} to {w['to']} s | {w['rate']:.3f} | {w['spacing_share'] * 100:.0f} % | {w['ratio']:.3g} |"
                for w in m["windows"]]
    return "\n".join(out) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path)
    ap.add_argument("--vehicle", type=int, default=3, help="vehicle whose decay is measured (default 3)")
    ap.add_argument("--settle", type=float, default=20.0, help="seconds after which the band is re-measured")
    ap.add_argument("--markdown", type=Path, help="also write the runs side by side as a Markdown table here")
    ap.add_argument("--names", nargs="+", help="column names of the Markdown table (default: the folders)")
    args = ap.parse_args(argv)
    for run in args.runs:
        report(run, args.vehicle, args.settle)
    if args.markdown:
        names = args.names or [r.name for r in args.runs]
        args.markdown.write_text(markdown([measure(r, args.vehicle, args.settle) for r in args.runs], names))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
