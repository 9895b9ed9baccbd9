#!/usr/bin/env python3
"""The paper's two figures for one or more run folders (needs matplotlib).

For each RUN_DIR written by ``sumo-platoon run``, draws

* ``speed_vs_location.png``: speed of vehicles 10, 20, ..., 100 against their
  route position, over the desired speed v_d(x) (paper Fig. 2a / 3a);
* ``headway_vs_distance.png``: time headway of the same vehicles against the
  distance they have travelled (paper Fig. 2b / 3b), with the paper's band
  [0.98, 1.04] s and our 1.5 % band around T;
* ``flow_density.png`` (when the folder has a ``validation.csv``): the
  detectors' validated readings (loops, area detectors) and SUMO's intervals
  inside each detector's window over the predicted steady-state curve, the
  flat q = 1/T of the paper between the lowest and highest v_d, and with
  ``--bumper S0`` the line q = (1 - k (s0 + L)) / T of the bumper spacing
  policy (for a Krauss run of ``tools/krauss_validation.py``).

A folder with detector readings but no trajectories gets the flow-density plot only.

Usage: python tools/figures.py RUN_DIR [RUN_DIR ...] [--vehicles 10,20,...] [--out DIR] [--bumper S0]
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from sumo_platoon.control.theorem import steady_density, steady_flow  # noqa: E402
from sumo_platoon.io.trajectories import read_trajectories, trajectory_files  # noqa: E402
from sumo_platoon.sumo.detectors import run_scenario_of  # noqa: E402


def load_run(run_dir: Path) -> tuple[pd.DataFrame, dict, pd.DataFrame]:
    run_dir = Path(run_dir)
    cols = ["time", "index", "x", "speed", "headway", "v_desired"]
    try:
        traj = read_trajectories(run_dir, cols)
    except FileNotFoundError:
        raise FileNotFoundError(f"{run_dir}: no trajectories.parquet or .csv (not a sumo-platoon run folder)") from None
    summary = json.loads((run_dir / "summary.json").read_text())
    profile = pd.read_csv(run_dir / "profile.csv")
    return traj, summary, profile


def default_vehicles(n: int) -> list[int]:
    """Vehicles 10, 20, ..., as in the paper; every vehicle for short platoons."""
    return list(range(10, n + 1, 10)) if n >= 10 else list(range(1, n + 1))


def draw(run_dir: Path, vehicles=None, out_dir: Path | None = None) -> list[Path]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    traj, summary, profile = load_run(run_dir)
    out_dir = Path(out_dir or run_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    vehicles = vehicles or default_vehicles(int(summary["vehicles"]))
    T = summary["time_headway"]
    cmap = plt.get_cmap("viridis")
    title = Path(run_dir).name
    written = []

    fig, ax = plt.subplots(figsize=(8, 4.5))
    x_lo, x_hi = traj["x"].min(), traj["x"].max()
    prof = profile[(profile["x"] >= x_lo - 1) & (profile["x"] <= x_hi + 1)]
    px = pd.concat([pd.Series([x_lo]), prof["x"], pd.Series([x_hi])])
    ax.plot(px, pd.Series(profile_eval(profile, px)), color="k", lw=2.5, alpha=0.35, label="v_d(x)")
    for j, i in enumerate(vehicles):
        v = traj[traj["index"] == i]
        ax.plot(v["x"], v["speed"], lw=1, color=cmap(j / max(len(vehicles) - 1, 1)), label=f"vehicle {i}")
    ax.set_xlabel("location x along the route [m]")
    ax.set_ylabel("speed [m/s]")
    ax.set_title(f"{title}: speed versus location")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    path = out_dir / "speed_vs_location.png"
    written.append(save_figure(fig, path))

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for j, i in enumerate(vehicles):
        v = traj[(traj["index"] == i) & traj["headway"].notna()]
        if v.empty:
            continue
        ax.plot(v["x"] - v["x"].iloc[0], v["headway"], lw=1, color=cmap(j / max(len(vehicles) - 1, 1)),
                label=f"vehicle {i}")
    ax.axhspan(0.98 * T, 1.04 * T, color="tab:orange", alpha=0.08, label="paper's band [0.98, 1.04] T")
    for b in (0.985 * T, 1.015 * T):
        ax.axhline(b, color="tab:red", lw=0.8, ls="--")
    ax.set_xlabel("distance travelled [m]")
    ax.set_ylabel("time headway [s]")
    ax.set_title(f"{title}: time headway versus distance (dashed: T +/- 1.5 %)")
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    path = out_dir / "headway_vs_distance.png"
    written.append(save_figure(fig, path))
    return written


def profile_eval(profile: pd.DataFrame, x):
    return np.interp(np.asarray(x, dtype=float), profile["x"], profile["v_desired"])


def predicted_curve(time_headway: float, offset: float, v_min: float, v_max: float, points: int = 100):
    """(density [veh/km], flow [veh/h]) of the steady states from v_min to v_max [m/s] (front-to-front
    spacing offset + T*v)."""
    v = np.linspace(v_min, v_max, points)
    return steady_density(v, time_headway, offset) * 1000.0, steady_flow(v, time_headway, offset) * 3600.0


def draw_flow_density(run_dir: Path, out_dir: Path | None = None, bumper: float | None = None) -> Path:
    """Flow-density plot of a run's detector readings over the predicted curve; returns the PNG."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    run_dir = Path(run_dir)
    out_dir = Path(out_dir or run_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    sc = run_scenario_of(run_dir)
    T, length = float(sc.platoon.time_headway), float(sc.platoon.vehicle_length)
    table = pd.read_csv(run_dir / "validation.csv")
    intervals = pd.read_csv(run_dir / "detectors.csv")
    v = pd.read_csv(run_dir / "profile.csv")["v_desired"]
    fig, ax = plt.subplots(figsize=(7, 4.5))
    k, q = predicted_curve(T, sc.control_options().spacing_offset(length), v.min(), v.max())
    ax.plot(k, q, "-", lw=2, color="tab:blue", label=f"predicted ({sc.controller.spacing_policy} policy)")
    if bumper is not None:
        k, q = predicted_curve(T, length + bumper, 0.5 * v.min(), v.max())
        ax.plot(k, q, "--", lw=1.5, color="black",
                label=f"bumper policy, s0 = {bumper:g} m, L = {length:g} m")
    for r in table.itertuples():
        if np.isfinite(r.window_begin) and np.isfinite(r.window_end):
            iv = intervals[(intervals["detector"] == r.detector) & (intervals["begin"] >= r.window_begin)
                           & (intervals["end"] <= r.window_end)]
            ax.plot(iv["density"], iv["flow"], ".", ms=3, alpha=0.3, color="grey")
    for kind, marker, color in (("E1", "o", "tab:orange"), ("E2", "s", "tab:green")):
        sub = table[table["kind"] == kind]
        ax.plot(sub["density"], sub["flow"], marker, ms=8, mfc="none", mew=1.5, color=color,
                label="E1 loops (q measured)" if kind == "E1" else "E2 area detectors (k measured)")
        for r in sub.itertuples():
            if np.isfinite(r.density) and np.isfinite(r.flow):
                ax.annotate(r.label, (r.density, r.flow), textcoords="offset points", xytext=(4, 4), fontsize=7)
    ax.set_xlabel("density k [veh/km]")
    ax.set_ylabel("flow q [veh/h]")
    ax.set_xlim(left=0)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title(f"{run_dir.name}: flow-density from SUMO's detectors (grey: intervals)")
    return save_figure(fig, out_dir / "flow_density.png")


def save_figure(fig, path: Path) -> Path:
    """Write a figure as PNG (120 dpi) and free it."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders")
    ap.add_argument("--vehicles", help="comma-separated vehicle indices (default 10, 20, ...)")
    ap.add_argument("--out", type=Path, help="write figures here instead of into each run folder")
    ap.add_argument("--bumper", type=float, metavar="S0",
                    help="flow-density plot: also draw the bumper policy's q = (1 - k (s0 + L)) / T")
    args = ap.parse_args(argv)
    try:
        import matplotlib  # noqa: F401
    except ImportError:
        print("error: the figures need matplotlib: pip install -e '.[figures]'", file=sys.stderr)
        return 2
    vehicles = [int(v) for v in args.vehicles.split(",")] if args.vehicles else None
    for run in args.runs:
        out = args.out / run.name if args.out else None
        has_detectors = (run / "validation.csv").is_file()
        try:
            paths = draw(run, vehicles, out) if not has_detectors or trajectory_files(run) else []
        except FileNotFoundError as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 2
        if has_detectors:
            paths.append(draw_flow_density(run, out, args.bumper))
        for path in paths:
            print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
