"""The falsifier measured: how fast it finds known failures, what it finds where the theorem holds, its cost.

    python studies/falsify_study.py --out runs/falsify_study [--markdown-dir docs/generated] [--workers 2]
                                    [--seeds 5] [--budget 100] [--theorem-budget 300] [--only known,theorem]

- **known failures**: ``sumo-platoon falsify --stop-at-failure`` of studies/falsify/paper_delay.toml (the
  paper's law measuring 0.3 s late, no predictor) and of studies/falsify/cacc_step.toml (SUMO's CACC at a step
  of 1 s), each with TPE and with random search, for ``--seeds`` seeds: the simulations each needed to find its
  first collision (``--budget`` at most), the median over the seeds and TPE's median over random's.  The same
  search of paper_delay with ``sensor.delay = 0`` (one seed) is the control: the failures are the delay's.
- **theorem**: studies/falsify/compensated_theorem.toml, the delay-compensated law within the theorem's
  hypotheses, with ``--theorem-budget`` simulations of TPE: the lowest margin found and whether any trial
  collided.
- **cost**: every search's simulations per minute on ``--workers`` workers and its efficiency (the CPU time of
  the simulations over workers x wall time, as the capacity study reports it).

Writes ``falsify-known.md``, ``falsify-theorem.md`` and ``falsify-cost.md`` into ``--markdown-dir``.  A search
folder that holds a finished search is read, not run again (remove it after a change of the code).
"""
from __future__ import annotations

import argparse
import json
import math
import statistics
import subprocess
import sys
from pathlib import Path

import pandas as pd

from _study import write_pages

ROOT = Path(__file__).resolve().parents[1]
STUDIES = ROOT / "studies" / "falsify"
KNOWN = {"paper_delay": ("the paper's law, sensor delay 0.3 s, no predictor", []),
         "paper_delay_control": ("the same search at sensor delay 0 (control)", ["--set", "sensor.delay=0.0"]),
         "cacc_step": ("SUMO's CACC at a step of 1 s", [])}
#: The control runs its whole budget wherever it finds nothing: one seed of it says enough.
CONTROL_SEEDS = 1


def falsify(study: str, out: Path, budget: int, workers: int, *extra) -> dict:
    """One ``sumo-platoon falsify``; its falsify.json.  A folder whose search ended (its falsify.json) is read, not
    run again: its cost stays that of the run that made it."""
    if (out / "falsify.json").is_file():
        print(f"  {out}: a finished search, read as it is")
        return json.loads((out / "falsify.json").read_text())
    cmd = [sys.executable, "-m", "sumo_platoon", "falsify", str(STUDIES / f"{study}.toml"), "--budget", str(budget),
           "--out", str(out), "--workers", str(workers), "--no-progress", *map(str, extra)]
    print("  $ sumo-platoon " + " ".join(cmd[3:]), flush=True)
    proc = subprocess.run(cmd, cwd=ROOT, text=True, capture_output=True)
    if proc.returncode not in (0, 1):
        raise SystemExit(f"failed ({proc.returncode}): {' '.join(cmd)}\n{proc.stderr[-3000:]}")
    return json.loads((out / "falsify.json").read_text())


def known_failures(out: Path, seeds: int, budget: int, workers: int) -> tuple[pd.DataFrame, list[dict]]:
    rows, costs = [], []
    for name, (what, extra) in KNOWN.items():
        study = name.removesuffix("_control")
        for seed in range(1, (CONTROL_SEEDS if name != study else seeds) + 1):
            state = falsify(study, out / name / f"seed{seed}", budget, workers, "--seed", seed, "--stop-at-failure",
                            *extra)
            costs.append({"study": name, "seed": seed} | state["cost"])
            for r in state["searches"]:
                rows.append({"study": name, "what": what, "seed": seed, "search": r["search"],
                             "simulations": r["simulations_to_failure"], "trials": r["complete"],
                             "lowest": r["best"]})
    return pd.DataFrame(rows), costs


def known_table(frame: pd.DataFrame, budget: int) -> str:
    """Per study and search: the simulations to the first collision of each seed, their median, TPE / random."""
    lines = ["| study | search | simulations to the first collision, seeds 1, 2, ... | median | TPE / random |",
             "|---|---|---|---|---|"]
    for name, part in frame.groupby("study", sort=False):
        medians = {}
        for search, s in part.groupby("search", sort=False):
            counts = [int(v) if not math.isnan(v) else None for v in s.sort_values("seed")["simulations"]]
            # a search that found none within the budget counts as budget + 1 in the median (a lower bound)
            med = statistics.median([c if c is not None else budget + 1 for c in counts])
            medians[search] = med
            shown = ", ".join(str(c) if c is not None else f"none in {budget}" for c in counts)
            lines.append(f"| {part['what'].iloc[0]} | {search} | {shown} | {_median_text(med, budget)} | |")
        if {"tpe", "random"} <= set(medians):
            lines[-1] = lines[-1][:-3] + f"| {medians['tpe'] / medians['random']:.2f} |"
    return "\n".join(lines) + "\n"


def _median_text(med: float, budget: int) -> str:
    return f"> {budget}" if med > budget else f"{med:g}"


def theorem(out: Path, budget: int, workers: int) -> tuple[str, dict]:
    state = falsify("compensated_theorem", out / "compensated_theorem", budget, workers)
    trials = pd.read_csv(out / "compensated_theorem" / "trials.csv")
    searched = trials[trials["search"] != "shrink"]
    collided = int((searched["objective.gap"] < 0).sum())
    worst = state.get("worst") or {}
    lowest_ttc = float(searched["objective.ttc"].min())
    point = ", ".join(f"{k} = {v:.3g}" for k, v in (worst.get("point") or {}).items())
    run = json.loads((Path(worst["run_dir"]) / "summary.json").read_text()) if worst else {}
    # on the target curve the zone's bumper gap is T inf v_d - L: what the smallest gap is measured against
    target = run.get("time_headway", math.nan) * run.get("profile_v_min", math.nan) - 5.0
    text = ("| trials | collisions | smallest gap found [m] | the target curve's gap there, T inf v_d - L [m] | "
            "lowest TTC [s] | worst point |\n|---|---|---|---|---|---|\n"
            f"| {len(searched)} | {collided} | {worst.get('value', math.nan):.3f} | {target:.3f} | {lowest_ttc:.2f} | "
            f"{point} |\n")
    return text, {"study": "compensated_theorem", "seed": 1} | state["cost"]


def cost_table(costs: list[dict]) -> str:
    frame = pd.DataFrame(costs)
    lines = ["| study | searches run | simulations | simulations per minute | efficiency | load average (15 min) |",
             "|---|---|---|---|---|---|"]
    for name, part in frame.groupby("study", sort=False):
        sims = int(part["simulations"].sum())
        wall = float(part["wall_s"].sum())
        cpu = float(part["cpu_s"].sum())
        lines.append(f"| {name} | {len(part)} | {sims} | {60 * sims / wall:.1f} | "
                     f"{cpu / (part['workers'].iloc[0] * wall):.2f} | {part['load_average_15min'].mean():.1f} |")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--markdown-dir", type=Path)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--budget", type=int, default=100)
    ap.add_argument("--theorem-budget", type=int, default=300)
    ap.add_argument("--only", default="known,theorem", help="comma-separated parts: known, theorem")
    args = ap.parse_args()
    parts = set(args.only.split(","))
    args.out.mkdir(parents=True, exist_ok=True)
    costs, pages = [], {}
    if "known" in parts:
        frame, more = known_failures(args.out, args.seeds, args.budget, args.workers)
        costs += more
        frame.to_csv(args.out / "known.csv", index=False)
        pages["falsify-known.md"] = known_table(frame, args.budget)
    if "theorem" in parts:
        text, cost = theorem(args.out, args.theorem_budget, args.workers)
        costs.append(cost)
        pages["falsify-theorem.md"] = text
    for c in costs:
        c["workers"] = args.workers
    pages["falsify-cost.md"] = cost_table(costs)
    write_pages(pages, args.markdown_dir)


if __name__ == "__main__":
    main()
