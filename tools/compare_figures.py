"""Figures of a comparison folder written by ``sumo-platoon compare``.

    python tools/compare_figures.py COMPARE_DIR [--vehicles 10 20 ... 100] [--every K]

For each model's run folder ``COMPARE_DIR/<model>/``:

* ``speed_vs_location.png``  speed against route position for the chosen vehicles, with v_d(x);
* ``headway_vs_distance.png`` time headway against route position for the same vehicles;
* ``time_space.png``          every vehicle's trajectory in (t, x), coloured by speed;

and in ``COMPARE_DIR``: ``last_vehicle.png``, the last vehicle's speed and headway
against position, every model overlaid.  Needs matplotlib (the ``figures`` extra).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pandas as pd  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from sumo_platoon.io.trajectories import read_trajectories, trajectory_files  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
from figures import save_figure  # noqa: E402


def _vehicles(traj: pd.DataFrame, wanted) -> list[int]:
    n = int(traj["index"].max())
    chosen = [v for v in wanted if v <= n]
    return chosen or [n]


def model_figures(run_dir: Path, wanted, every: int) -> list[Path]:
    """The three per-model figures of one run folder; returns the files written."""
    traj = read_trajectories(run_dir)
    profile = pd.read_csv(run_dir / "profile.csv")
    chosen = _vehicles(traj, wanted)
    model = run_dir.name
    written = []

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i in chosen:
        g = traj[traj["index"] == i]
        ax.plot(g["x"], g["speed"], lw=1, label=f"vehicle {i}")
    ax.plot(profile["x"], profile["v_desired"], "k--", lw=1, label="v_d(x)")
    ax.set(xlabel="location x [m]", ylabel="speed [m/s]", title=f"{model}: speed versus location")
    ax.set_xlim(traj["x"].min(), traj["x"].max())
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    written.append(save_figure(fig, run_dir / "speed_vs_location.png"))

    fig, ax = plt.subplots(figsize=(8, 4.5))
    for i in chosen:
        g = traj[(traj["index"] == i) & traj["headway"].notna()]
        ax.plot(g["x"], g["headway"], lw=1, label=f"vehicle {i}")
    ax.set(xlabel="location x [m]", ylabel="time headway [s]", title=f"{model}: headway versus distance")
    _clip_headway(ax)
    ax.legend(fontsize=7, ncol=2)
    ax.grid(alpha=0.3)
    written.append(save_figure(fig, run_dir / "headway_vs_distance.png"))

    fig, ax = plt.subplots(figsize=(8, 5))
    steps = sorted(traj["time"].unique())[::every]
    sub = traj[traj["time"].isin(steps)]
    sc = ax.scatter(sub["time"], sub["x"], c=sub["speed"], s=0.5, cmap="viridis", rasterized=True)
    fig.colorbar(sc, ax=ax, label="speed [m/s]")
    ax.set(xlabel="time [s]", ylabel="location x [m]", title=f"{model}: time-space diagram")
    written.append(save_figure(fig, run_dir / "time_space.png"))
    return written


def overlay_last_vehicle(compare_dir: Path, run_dirs: list[Path]) -> Path:
    """The last vehicle of every model on one figure: speed and headway versus location."""
    fig, (a1, a2) = plt.subplots(2, 1, figsize=(8, 7), sharex=True)
    profile = None
    for d in run_dirs:
        traj = read_trajectories(d)
        last = int(traj["index"].max())
        g = traj[traj["index"] == last]
        a1.plot(g["x"], g["speed"], lw=1, label=d.name)
        a2.plot(g["x"], g["headway"], lw=1, label=d.name)
        profile = pd.read_csv(d / "profile.csv")
    if profile is not None:
        a1.plot(profile["x"], profile["v_desired"], "k--", lw=1, label="v_d(x)")
    a1.set(ylabel="speed [m/s]", title=f"last vehicle ({last}), every model")
    a2.set(xlabel="location x [m]", ylabel="time headway [s]")
    _clip_headway(a2)
    for a in (a1, a2):
        a.grid(alpha=0.3)
        a.legend(fontsize=7, ncol=4)
    return save_figure(fig, compare_dir / "last_vehicle.png")


def _clip_headway(ax, top: float = 5.0) -> None:
    """Near-standstill headways (spacing / v, v -> 0) run to thousands of seconds: clip the axis."""
    lo, hi = ax.get_ylim()
    if hi > top:
        ax.set_ylim(max(lo, 0.0), top)
        ax.text(0.99, 0.98, f"clipped at {top:g} s", transform=ax.transAxes, ha="right", va="top", fontsize=7)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("compare_dir", type=Path)
    ap.add_argument("--vehicles", type=int, nargs="+", default=list(range(10, 101, 10)))
    ap.add_argument("--every", type=int, default=5, help="time-space diagram: plot every k-th logged step")
    args = ap.parse_args(argv)
    order = pd.read_csv(args.compare_dir / "comparison.csv")["model"].tolist() \
        if (args.compare_dir / "comparison.csv").is_file() else sorted(p.name for p in args.compare_dir.iterdir())
    run_dirs = [args.compare_dir / m for m in order if trajectory_files(args.compare_dir / m)]
    if not run_dirs:
        print(f"error: no run folders with trajectories under {args.compare_dir}", file=sys.stderr)
        return 2
    for d in run_dirs:
        for f in model_figures(d, args.vehicles, args.every):
            print(f)
    print(overlay_last_vehicle(args.compare_dir, run_dirs))
    return 0


if __name__ == "__main__":
    sys.exit(main())
