"""The test battery on every controller, and why each failure happened, read from the trajectories.

    python studies/battery_study.py --out runs/battery [--markdown-dir docs/generated] [--workers 2]

Runs ``sumo-platoon battery --out DIR`` (every standard controller, every case; a folder that holds a finished
battery is read, not run again), then for every failed run reads the trajectories before the first contact:

- the colliding vehicle's and its victim's speed at the contact (SUMO's collision event);
- the hardest braking the colliding vehicle applied in the 5 s before it;
- for a law of ours: the share of those 5 s it spent on the speed branch while closer than its headway
  (e2 < 0): the paper's switch lets a vehicle below v_d close in by |e1| (sumo_platoon/control/laws.py);
- its front-to-front spacing at the contact against the vehicle length: the paper's spacing T v is below the
  length at speeds under L / T.

Writes ``battery-cases.md`` (each case: its test, source and pass criterion), ``battery-table.md`` (the verdicts,
cases down, controllers across), ``battery-failures.md`` (one row per failed run), ``battery-cut-ins.md`` (each
cut-in run: the cutter's entry, the reference driver, when the ego braked) and ``battery-cost.md`` into
``--markdown-dir``.
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd

from sumo_platoon.io.trajectories import read_trajectories
from sumo_platoon.report.battery import read_battery_table
from sumo_platoon.scenario.battery import CASES

from _study import write_pages

ROOT = Path(__file__).resolve().parents[1]
WINDOW_S = 5.0


def run(out: Path, workers: int) -> None:
    if (out / "battery.json").is_file() and (out / "battery.md").is_file():
        print(f"  {out}: a finished battery, read as it is")
        return
    cmd = [sys.executable, "-m", "sumo_platoon", "battery", "--out", str(out), "--workers", str(workers),
           "--no-progress"]
    print("  $ sumo-platoon " + " ".join(cmd[3:]), flush=True)
    proc = subprocess.run(cmd, cwd=ROOT, text=True, capture_output=True)
    if proc.returncode not in (0, 1):
        raise SystemExit(f"failed ({proc.returncode}):\n{proc.stderr[-3000:]}")


def failure_row(row, run_dir: Path) -> dict:
    """What the trajectories say about one failed run before its first contact."""
    summary = json.loads((run_dir / "summary.json").read_text())
    hit = next((e for e in summary.get("collision_events") or ()
                if e["collider"].startswith("platoon.") or e["victim"].startswith("platoon.")), None)
    out = {"controller": row["controller"], "case": row["case"], "verdict": row["verdict"],
           "margin": row["margin"], "unit": row["unit"]}
    if hit is None:   # a string-stability failure: the largest amplitude ratio says it
        return out | {"what": f"amplitude ratio {row.get('amplitude_ratio', float('nan')):.3f}"}
    traj = read_trajectories(run_dir)
    collider = traj[traj["vehicle"] == hit["collider"]]
    before = collider[(collider["time"] > hit["time"] - WINDOW_S) & (collider["time"] <= hit["time"])]
    accel = np.diff(before["speed"].to_numpy()) / float(summary["step_length"]) if len(before) > 1 else np.array([])
    out |= {"collider": hit["collider"], "victim": hit["victim"], "time_s": hit["time"],
            "collider_speed": hit["collider_speed"], "victim_speed": hit["victim_speed"],
            "hardest_braking": float(-accel.min()) if accel.size else np.nan}
    if before["mode"].astype(str).isin(["speed", "spacing"]).any():
        closer = before["e2"] < 0
        on_speed = (before["mode"].astype(str) == "speed") & closer
        out["speed_branch_while_closer"] = float(on_speed.sum() / max(closer.sum(), 1))
    length = 5.0
    headway = float(summary.get("time_headway") or 1.0)
    out["below_length_speed"] = length / headway   # [m/s] where T v < L: the paper's spacing is inside the car
    return out


def failures_table(frame: pd.DataFrame) -> str:
    lines = ["| controller | case | margin | contact | speeds at it [m/s] | hardest braking [m/s^2] | "
             "speed branch while closer than T |", "|---|---|---|---|---|---|---|"]
    for _, r in frame.iterrows():
        if "collider" not in r or not isinstance(r.get("collider"), str):
            lines.append(f"| {r['controller']} | {r['case']} | {r['margin']:+.2f} | {r['what']} | | | |")
            continue
        share = r.get("speed_branch_while_closer")
        share = "" if share is None or (isinstance(share, float) and np.isnan(share)) else f"{100 * share:.0f} %"
        lines.append(f"| {r['controller']} | {r['case']} | {r['margin']:+.2f} {r['unit']} | {r['collider']} hit "
                     f"{r['victim']} at {r['time_s']:.1f} s | {r['collider_speed']:.2f} on {r['victim_speed']:.2f} | "
                     f"{r['hardest_braking']:.2f} | {share} |")
    return "\n".join(lines) + "\n"


def cut_in_rows(table: pd.DataFrame, out: Path) -> str:
    """Each cut-in run: the gap and TTC when the cutter entered the ego's lane, the reference driver's impact speed,
    and when the ego first braked, counted from the start of the cutter's lane change."""
    lines = ["| controller | case | gap at the entry [m] | TTC at the entry [s] | the reference's impact [m/s] | "
             "the ego brakes after the change starts [s] | smallest gap [m] |", "|---|---|---|---|---|---|---|"]
    for _, r in table[table["test"] == "UN R157 cut-in"].iterrows():
        if r["verdict"] == "n/a":
            continue
        run_dir = out / "runs" / r["controller"] / r["case"]
        summary = json.loads((run_dir / "summary.json").read_text())
        start = summary["scripted"]["cutter"]["lane_change_start_s"]
        ego = read_trajectories(run_dir, columns=["time", "speed"])
        slower = ego[(ego["time"] >= start) & (ego["speed"] < ego["speed"].iloc[0] - 0.01)]
        braked = f"{slower['time'].iloc[0] - start:.1f}" if len(slower) else "-"
        lines.append(f"| {r['controller']} | {r['case']} | {r['entry_gap_m']:.2f} | {r['entry_ttc_s']:.2f} | "
                     f"{r['reference_impact_mps']:.2f} | {braked} | {r['gap_min_m']:.2f} |")
    return "\n".join(lines) + "\n"


def cases_table() -> str:
    lines = ["| case | test | source | pass | speed [m/s] | vehicles | end [s] |", "|---|---|---|---|---|---|---|"]
    for c in CASES:
        lines.append(f"| `{c.name}` | {c.test} | {c.source} | {c.criterion} | {c.speed:g} | {c.vehicles} | {c.end:g} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--markdown-dir", type=Path)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    run(args.out, args.workers)
    table = read_battery_table(args.out)
    failed = table[table["verdict"] == "fail"]
    rows = [failure_row(r, args.out / "runs" / r["controller"] / r["case"]) for _, r in failed.iterrows()]
    frame = pd.DataFrame(rows)
    frame.to_csv(args.out / "failures.csv", index=False)
    state = json.loads((args.out / "battery.json").read_text())
    pages = {"battery-cases.md": cases_table(), "battery-table.md": (args.out / "battery.md").read_text(),
             "battery-failures.md": failures_table(frame), "battery-cut-ins.md": cut_in_rows(table, args.out),
             "battery-cost.md": f"| runs | wall time [s] | workers |\n|---|---|---|\n| {state['runs']} | "
                                f"{state['wall_s']:.0f} | {state['workers']} |\n"}
    write_pages(pages, args.markdown_dir)


if __name__ == "__main__":
    main()
