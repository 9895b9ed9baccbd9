#!/usr/bin/env python3
"""Why the paper's law discharges a queue above 1/T: its switch, in the work zone, measured on law cases.

    python studies/capacity_switch.py                 # runs/capacity_2to1_law: paper-1.00-seed1 and spacing_first's
    python studies/capacity_switch.py --case DIR [DIR ...] --docs   # other law cases; the table into docs/generated

A law case of a capacity study (``sumo-platoon capacity``) runs its ``scenario.toml`` without trajectories.
This study runs it again into ``DIR/switch`` with the automated vehicles' trajectories logged each second,
then reads the platoon members in the zone while the queue upstream persists (from the case's breakdown on):

- their time headway to the member ahead, against the platoon's T;
- the branch the switch took (speed or spacing) and the errors e1 = v - v_d(x) and e2 = x_ahead - x - T v;
- the headway the switching line e2 = e1 predicts, T + e1 / v (e1 in m/s read as metres, as the switch
  compares them).

Each case is a column; the user's law ``sumo_platoon.control.laws:spacing_first`` (the paper's switch, except
that a vehicle closer than T takes the spacing branch) is the default second one.  Writes
docs/generated/capacity-switch.md with ``--docs``.
"""
from __future__ import annotations

import argparse
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

from sumo_platoon.io.trajectories import read_trajectories

ROOT = Path(__file__).resolve().parents[1]
#: The paper's law's case and the user's law spacing_first's, both at share 1 (scenarios/capacity/drop_2to1_law.toml)
CASES = [ROOT / "runs" / "capacity_2to1_law" / "cases" / name
         for name in ("paper-1.00-seed1", "sumo_platoon.control.laws-spacing_first-1.00-seed1")]
GENERATED = ROOT / "docs" / "generated"


def logged_run(case: Path) -> Path:
    """The case's scenario run again into ``case/switch`` with the trajectories logged each second."""
    out = case / "switch"
    if (out / "summary.json").is_file():
        return out
    text = (case / "scenario.toml").read_text(encoding="utf-8")
    step = float(re.search(r"step_length = ([0-9.eE+-]+)", text).group(1))
    text = text.replace('"log": false', '"log": true').replace("log = false", "log = true")
    text += f"\n[output]\nlog_every = {max(1, round(1.0 / step))}\n"
    (case / "switch.toml").write_text(text, encoding="utf-8")
    subprocess.run([sys.executable, "-m", "sumo_platoon", "run", "switch.toml", "--out", "switch", "--no-progress"],
                   cwd=case, check=True, stdout=subprocess.DEVNULL)
    return out


def members_in_zone(case: Path, run: Path):
    """The members' rows in the closure's edge from the case's breakdown on."""
    measures = json.loads((case / "measures.json").read_text(encoding="utf-8"))
    closure = json.loads((case / "layout.json").read_text(encoding="utf-8"))["closure"]
    t = read_trajectories(run)
    begin = measures.get("breakdown_time_s") or 0.0
    rows = t[(t["edge"] == closure) & (t["time"] >= begin) & (t["index"] > 1)]
    return rows.dropna(subset=["headway", "e1", "e2"]), measures


def platoon_flow(automation: dict) -> float:
    """[veh/h] platoons of ``max_size`` one behind the other, the members T apart and each head
    ``head_headway`` behind the platoon ahead."""
    n, T, head = automation["max_size"], automation["time_headway"], automation["head_headway"]
    return 3600.0 * n / ((n - 1) * T + head)


def column(case: Path) -> dict:
    """One case's figures, by the row labels of :func:`table`."""
    run = logged_run(case)
    summary = json.loads((run / "summary.json").read_text(encoding="utf-8"))
    T = summary["automation"]["time_headway"]
    rows, measures = members_in_zone(case, run)
    h = rows["headway"].to_numpy()
    predicted = T + rows["e1"].to_numpy() / rows["speed"].to_numpy()
    q = lambda v: ", ".join(f"{x:.2f}" for x in np.quantile(v, [0.1, 0.5, 0.9]))   # noqa: E731
    return {
        "the law": summary["law"],
        "the case's queue discharge [veh/h/lane]; 1/T": f"{measures['discharge_vphpl']:,.0f}; {3600.0 / T:,.0f}",
        "member rows in the zone, one a second while the queue persists": f"{len(rows):,}",
        "their time headway [s]: 10 %, median, 90 %": q(h),
        "the share below 0.98 T": f"{float((h < 0.98 * T).mean()):.0%}",
        "the share on the spacing branch (the rest: the speed branch)": f"{float((rows['mode'] == 'spacing').mean()):.0%}",
        "e1 = v - v_d [m/s]: 10 %, median, 90 %": q(rows["e1"]),
        "e2 = x_ahead - x - T v [m]: 10 %, median, 90 %": q(rows["e2"]),
        "the headway the switching line predicts, T + e1/v [s]: 10 %, median, 90 %": q(predicted),
        "the flow of the median member headway, 3,600 s/h over it [veh/h/lane]": f"{3600.0 / np.median(h):,.0f}",
        "the flow of full platoons keeping T, 3,600 n / ((n - 1) T + head_headway) [veh/h/lane]":
            f"{platoon_flow(summary['automation']):,.0f}",
        "the run's smallest bumper gap [m]": f"{summary['min_gap']:.2f}",
        "the run's collisions": f"{summary['collisions']}",
    }


def table(columns: list[dict]) -> str:
    """The members' headways, branches and errors, and the headway the switching line predicts: a column a case."""
    lines = ["| measure | " + " | ".join(f"`{c['the law']}`" for c in columns) + " |",
             "|---|" + "---|" * len(columns)]
    for label in list(columns[0])[1:]:
        lines.append(f"| {label} | " + " | ".join(c[label] for c in columns) + " |")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--case", nargs="+", default=[str(c) for c in CASES],
                    help="law case folders of a capacity study (default: %(default)s)")
    ap.add_argument("--docs", action="store_true", help="write docs/generated/capacity-switch.md")
    args = ap.parse_args()
    text = table([column(Path(c)) for c in args.case])
    print(text)
    if args.docs:
        (GENERATED / "capacity-switch.md").write_text(text, encoding="utf-8")
        print(f"wrote {GENERATED / 'capacity-switch.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
