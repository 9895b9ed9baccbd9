#!/usr/bin/env python3
"""Where does the platoon stay safe? Sensor delay by actuator lag, for the paper's law, the compensated law,
and SUMO's CACC and ACC (needs matplotlib).

    python studies/delay_map.py --out runs/delay_map [--workers 2] [--vehicles 20] [--quick]
        [--figure docs/img/delay-map.png] [--markdown docs/generated/delay-map.md]

A flat one-lane road at v_d = 20 m/s, T = 1 s, vehicle 3 started 5 m too close to vehicle 2 (a disturbance
that travels down the platoon), the actuator saturated to +2.5/-6 m/s^2 and a sensor with 0.1 m / 0.05 m/s
of noise.  Each setting is one case of a ``sumo-platoon sweep`` (one SUMO process each):

- the paper's law and the compensated law (``[sensor] compensation = "predictor"``): sensor delay
  0 .. 0.5 s by first-order actuator lag 0 .. 1 s;
- SUMO's CACC and ACC: SUMO has no actuator lag for them and no sensor delay; its closest equivalent of
  a delay is the driver's reaction time, the vType's actionStepLength (decisions every that many
  seconds, at least one step), so they vary along the delay axis only, each started on its own steady
  state (``initial_state = "equilibrium"``).

For every setting: collisions, min gap (up to the first collision), the followers' headway band after
the first 20 s, and the string ratio max|v_n - v_d| / max|v_3 - v_d| (below 1: the disturbance shrinks
down the platoon).  It writes ``delay_map.csv`` and ``delay_map.md`` into the folder, and the map
(``delay_map.png``; ``--figure`` copies it, e.g. to docs/img/delay-map.png): where each setting stays
collision-free and string-stable.
"""
from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import numpy as np
import pandas as pd

from _study import run_variants
from sumo_platoon.io.trajectories import read_trajectories

DELAYS = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5]      # [s]
LAGS = [0.0, 0.25, 0.5, 0.75, 1.0]           # [s]
LAWS = ("paper", "compensated", "cacc", "acc")
V0 = 20.0                                     # [m/s]


def write_scenario(folder: Path, vehicles: int, end: float) -> Path:
    """The flat road and its scenario file."""
    leader = 30.0 * vehicles + 200.0
    road = leader + V0 * end + 500.0
    (folder / "flat.nod.xml").write_text(f'<nodes><node id="a" x="0" y="0"/><node id="b" x="{road:.1f}" y="0"/>'
                                         '</nodes>\n')
    (folder / "flat.edg.xml").write_text(f'<edges><edge id="road" from="a" to="b" numLanes="1" speed="{V0}"/>'
                                         '</edges>\n')
    path = folder / "flat.toml"
    path.write_text(f"""[simulation]
step_length = 0.1
end = {end}
[network]
nodes = "flat.nod.xml"
edges = "flat.edg.xml"
[route]
edges = ["road"]
[platoon]
vehicles = {vehicles}
time_headway = 1.0
leader_position = {leader}
perturbations = [{{ vehicle = 3, dx = 5.0 }}]
[actuator]
max_accel = 2.5
max_decel = 6.0
[sensor]
gap_noise = 0.1
speed_noise = 0.05
[detectors]
enabled = false
[output]
csv = false
""", encoding="utf-8")
    return path


def cases(delays, lags) -> list[dict]:
    """One dict of dotted overrides per setting, tagged with ``law``, ``delay``, ``lag``."""
    out = []
    for law in ("paper", "compensated"):
        for d in delays:
            for lag in lags:
                c = {"sensor.delay": d, "actuator.lag": lag}
                if law == "compensated":
                    c["sensor.compensation"] = "predictor"
                out.append({"law": law, "delay": d, "lag": lag, "overrides": c})
    for law in ("cacc", "acc"):
        for d in delays:
            c = {"controller.model": law, "controller.initial_state": "equilibrium",
                 "controller.action_step_length": max(0.1, round(d, 1))}
            out.append({"law": law, "delay": d, "lag": None, "overrides": c})
    return out


def measure(run_dir: Path, vehicles: int) -> dict:
    """Collisions, min gap, headway band after 20 s (up to the first collision), string ratio."""
    summary = json.loads((run_dir / "summary.json").read_text())
    until = (summary.get("metrics_until") or {}).get("time", np.inf)
    traj = read_trajectories(run_dir, ["time", "index", "speed", "v_desired", "headway"])
    traj = traj[traj["time"] <= until]
    late = traj[(traj["time"] >= 20.0) & traj["headway"].notna()]["headway"]
    dev = (traj["speed"] - traj["v_desired"]).abs().groupby(traj["index"]).max()
    ratio = float(dev.get(vehicles, np.nan) / dev.get(3, np.nan)) if dev.get(3, 0) > 0 else np.nan
    return {"status": summary["status"], "collisions": summary.get("collisions"),
            "min_gap_m": summary.get("min_gap"), "headway_min_s": float(late.min()) if len(late) else np.nan,
            "headway_max_s": float(late.max()) if len(late) else np.nan, "string_ratio": ratio,
            "first_collision_s": None if until == np.inf else until}


def verdict(row) -> str:
    if row["collisions"]:
        return "collision"
    return "safe, string-stable" if row["string_ratio"] < 1 else "safe, not string-stable"


def draw(table: pd.DataFrame, delays, lags, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import ListedColormap
    from matplotlib.patches import Patch

    states = ["collision", "safe, not string-stable", "safe, string-stable"]
    colors = ["#d7301f", "#fdcc8a", "#41ab5d"]
    cmap = ListedColormap(colors)
    fig, axes = plt.subplots(1, 3, figsize=(13, 4.4), gridspec_kw={"width_ratios": [1, 1, 0.55]})
    for ax, law, title in ((axes[0], "paper", "the paper's law"), (axes[1], "compensated", "compensated law")):
        grid = np.full((len(lags), len(delays)), np.nan)
        sub = table[table["law"] == law]
        for _, r in sub.iterrows():
            grid[lags.index(r["lag"]), delays.index(r["delay"])] = states.index(r["verdict"])
        ax.imshow(grid, origin="lower", cmap=cmap, vmin=0, vmax=2, aspect="auto")
        for _, r in sub.iterrows():
            i, j = lags.index(r["lag"]), delays.index(r["delay"])
            text = f"{int(r['collisions'])}" if r["collisions"] else f"{r['string_ratio']:.2f}"
            ax.text(j, i, text, ha="center", va="center", fontsize=7)
        ax.set_xticks(range(len(delays)), [f"{d:g}" for d in delays])
        ax.set_yticks(range(len(lags)), [f"{lag:g}" for lag in lags])
        ax.set_xlabel("sensor delay [s]")
        ax.set_ylabel("actuator lag [s]")
        ax.set_title(title)
    ax = axes[2]
    grid = np.full((len(delays), 2), np.nan)
    for k, law in enumerate(("cacc", "acc")):
        for _, r in table[table["law"] == law].iterrows():
            j = delays.index(r["delay"])
            grid[j, k] = states.index(r["verdict"])
            text = f"{int(r['collisions'])}" if r["collisions"] else f"{r['string_ratio']:.2f}"
            ax.text(k, j, text, ha="center", va="center", fontsize=7)
    ax.imshow(grid, origin="lower", cmap=cmap, vmin=0, vmax=2, aspect="auto")
    ax.set_xticks([0, 1], ["CACC", "ACC"])
    ax.set_yticks(range(len(delays)), [f"{d:g}" for d in delays])
    ax.set_ylabel("sensor delay [s] as actionStepLength (>= 1 step)")
    ax.set_title("SUMO's models")
    fig.legend([Patch(color=c) for c in colors], [f"{s}" for s in states], loc="lower center", ncol=3,
               fontsize=8, frameon=False)
    fig.suptitle("where the platoon stays safe (cell: string ratio, or the number of colliding pairs)", fontsize=10)
    fig.tight_layout(rect=(0, 0.07, 1, 0.95))
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def markdown(table: pd.DataFrame) -> str:
    lines = ["| law | delay [s] | lag [s] | collisions | first collision [s] | min gap [m] | headway after 20 s [s] "
             "| string ratio | verdict |", "|---|---|---|---|---|---|---|---|---|"]
    for _, r in table.iterrows():
        lag = "-" if r["lag"] is None or pd.isna(r["lag"]) else f"{r['lag']:g}"
        first = "" if pd.isna(r["first_collision_s"]) else f"{r['first_collision_s']:.1f}"
        lines.append(f"| {r['law']} | {r['delay']:g} | {lag} | {int(r['collisions'])} | {first} | "
                     f"{r['min_gap_m']:.2f} | [{r['headway_min_s']:.3f}, {r['headway_max_s']:.3f}] | "
                     f"{r['string_ratio']:.3f} | {r['verdict']} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True, help="folder for the sweep, the tables and the map")
    ap.add_argument("--workers", type=int, default=None)
    ap.add_argument("--vehicles", type=int, default=20)
    ap.add_argument("--end", type=float, default=120.0, help="simulated time [s]")
    ap.add_argument("--quick", action="store_true", help="delays 0, 0.2, 0.4 and lags 0, 0.5, 1 only")
    ap.add_argument("--figure", type=Path, help="also copy the map here (e.g. docs/img/delay-map.png)")
    ap.add_argument("--markdown", type=Path, help="also write the table here (e.g. docs/generated/delay-map.md)")
    args = ap.parse_args(argv)
    delays = [0.0, 0.2, 0.4] if args.quick else DELAYS
    lags = [0.0, 0.5, 1.0] if args.quick else LAGS
    out = args.out.resolve()
    out.mkdir(parents=True, exist_ok=True)
    scenario = write_scenario(out, args.vehicles, args.end)
    settings = cases(delays, lags)
    rows = []
    for s, run in zip(settings, run_variants(scenario, [s["overrides"] for s in settings], out, "sweep",
                                              args.workers)):
        if run is not None:   # a case that never ran is reported by run_variants
            rows.append({"law": s["law"], "delay": s["delay"], "lag": s["lag"]} | measure(run, args.vehicles))
    table = pd.DataFrame(rows)
    table["verdict"] = table.apply(verdict, axis=1)
    table.to_csv(out / "delay_map.csv", index=False)
    (out / "delay_map.md").write_text(markdown(table), encoding="utf-8")
    if args.markdown:
        args.markdown.parent.mkdir(parents=True, exist_ok=True)
        args.markdown.write_text(markdown(table), encoding="utf-8")
    png = draw(table, delays, lags, out / "delay_map.png")
    if args.figure:
        args.figure.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(png, args.figure)
    print(markdown(table))
    print(png)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
