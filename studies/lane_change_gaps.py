#!/usr/bin/env python3
"""The gap lane changers leave in front of automated followers against human ones, from SUMO's lanechange-output.

    python studies/lane_change_gaps.py --out runs/lane_change_gaps          # 2 cases x 2 variants
    python studies/lane_change_gaps.py --out runs/lane_change_gaps --docs   # and docs/generated/lane-change-gaps.md

SUMO's ``--lanechange-output`` writes, for every lane change, the gap to the new follower and the gap that the
follower's car-following model asks for (``followerGap``, ``followerSecureGap``, ``followerSpeed``).  It does
not name the follower.  A run hook asks SUMO for the follower of every vehicle whose lane changed in a step
(``vehicle.getFollower``); the follower is automated when the run took it over (an ``enter`` of
``platoons.csv``).  The hook is not called in a step without an automated vehicle on the road: a change in
such a step has a human follower.

The time gap a lane changer leaves is ``followerGap / followerSpeed`` [s] (``followerGap`` is the bumper gap,
from the follower's front to the changer's back), for followers faster than ``--min-speed``.  Two cases:

- ``motorway_mixed``: scenarios/motorway_mixed.toml as it is (30 % of the cars automated);
- ``drop_2to1_law``: one case of scenarios/capacity/drop_2to1_law.toml, the paper's law at share 0.6, seed 1
  (the capacity study's own case folder, docs/capacity.md), run with ``sumo-platoon run`` on its
  ``scenario.toml``.

Both cases log the automated vehicles' trajectories: they give the vehicle-steps in which SUMO's safe speed
drove a vehicle slower than the law commanded.  Each runs twice: ``one_step``, every automated vehicle with SUMO's tau of one step
(``[automation] cooperative_merge = true``, how they all drove before it was a key), and ``vtype``, each with
its vType's tau (the default).  ``gaps.json`` in ``--out`` holds the figures; ``--docs`` writes them as the
table of docs/automation.md.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import xml.etree.ElementTree as ET
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

from sumo_platoon.experiments.capacity import INPUTS, LAW_SCENARIO, case_specs, law_scenario, plan_study, toml_text
from sumo_platoon.io.trajectories import read_trajectories
from sumo_platoon.scenario import load_scenario, parse_assignments
from sumo_platoon.scenario.study import load_study
from sumo_platoon.sumo.run import run_scenario
from sumo_platoon.sumo.run.hooks import RunHook, default_hooks

ROOT = Path(__file__).resolve().parents[1]
GENERATED = ROOT / "docs" / "generated"
MIXED = ROOT / "scenarios" / "motorway_mixed.toml"
CAPACITY = ROOT / "scenarios" / "capacity" / "drop_2to1_law.toml"
CASES = ("motorway_mixed", "drop_2to1_law")
#: The capacity case: the paper's law at this share, this seed.
SHARE, SEED = 0.6, 1
#: The variants each case runs in: its scenario keys.
VARIANTS = {"one_step": {"automation.cooperative_merge": True}, "vtype": {}}
LANECHANGES, FOLLOWERS, RUN = "lanechanges.xml", "followers.csv", "run"
#: [m/s] SUMO's safe speed counts as lowering a command by more than this
LOWERED = 0.05
#: [m/s] how far the hook's follower speed may be from the output's (written with 2 decimals in a capacity case)
SPEED_TOLERANCE = 0.006


class Followers(RunHook):
    """The follower of every vehicle whose lane changed in a step, written to ``path`` after the run."""

    def __init__(self, path: Path):
        self.path = Path(path)
        self.lanes: dict[str, str] = {}
        self.rows: list[tuple] = []
        self.steps: list[int] = []

    def after_step(self, p, kernel, state) -> None:
        sumo = kernel.sumo
        vehicle = sumo.simulation, sumo.vehicle
        sim, veh = vehicle
        # SUMO's lanechange-output stamps a change with the time at the start of its step
        step = round(sim.getTime() * 1000) - round(sim.getDeltaT() * 1000)
        self.steps.append(step)
        lanes = {}
        for vid in veh.getIDList():
            lane = lanes[vid] = veh.getLaneID(vid)
            before = self.lanes.get(vid)
            if before is not None and before != lane:
                follower, gap = veh.getFollower(vid)
                speed = veh.getSpeed(follower) if follower else math.nan
                self.rows.append((step, vid, follower, gap, speed))
        self.lanes = lanes

    def after_run(self, p, summary) -> None:
        frame = pd.DataFrame(self.rows, columns=["step_ms", "vehicle", "follower", "follower_gap", "follower_speed"])
        frame.to_csv(self.path, index=False)
        self.path.with_suffix(".steps.npy").write_bytes(np.asarray(self.steps, dtype=np.int64).tobytes())


# --- the runs ------------------------------------------------------------------------------------
def capacity_case(folder: Path) -> Path:
    """The capacity study's case folder of the paper's law at :data:`SHARE`, seed :data:`SEED`; its scenario."""
    plan = plan_study(load_study(CAPACITY))
    (folder / INPUTS).mkdir(parents=True, exist_ok=True)
    (folder / INPUTS / "network.net.xml").write_bytes(plan.net_xml)
    spec, = case_specs(plan, folder, points=[("paper", SHARE)], seeds=[SEED])
    case = Path(spec["out_dir"])
    case.mkdir(parents=True, exist_ok=True)
    for name, text in spec["files"].items():
        (case / name).write_text(text, encoding="utf-8")
    for name, src in spec["copy"].items():
        (case / name).write_bytes(Path(src).read_bytes())
    (case / LAW_SCENARIO).write_text(toml_text(law_scenario(spec)), encoding="utf-8")
    return case / LAW_SCENARIO


def run_case(args: tuple[str, str, dict]) -> str:
    """Run one case into ``folder`` with SUMO's lanechange-output and the follower hook."""
    name, folder, overrides = args
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    scenario = MIXED if name == "motorway_mixed" else capacity_case(folder)
    lc = (folder / LANECHANGES).resolve()
    # the trajectories say where SUMO's safe speed lowered the law's command (a capacity case logs none)
    sc = load_scenario(scenario, {"automation.log": True, **overrides, "sumo.options": ["--lanechange-output", str(lc)]})
    summary = run_scenario(sc, folder / RUN, progress=False, hooks=[*default_hooks(), Followers(folder / FOLLOWERS)],
                           force=True, isolate=True)
    return f"{folder}: {summary.status}"


# --- the measures --------------------------------------------------------------------------------
def number(text):
    return math.nan if text in (None, "None") else float(text)


def lane_changes(path: Path) -> pd.DataFrame:
    """Every change of SUMO's lanechange-output: changer, step [ms], follower gap [m], its speed and secure gap."""
    rows = []
    for _, el in ET.iterparse(path, events=("end",)):
        if el.tag == "change":
            rows.append((el.get("id"), round(float(el.get("time")) * 1000), number(el.get("followerGap")),
                         number(el.get("followerSpeed")), number(el.get("followerSecureGap")), el.get("reason")))
        el.clear()
    return pd.DataFrame(rows, columns=["vehicle", "step_ms", "gap", "speed", "secure_gap", "reason"])


def automated_ids(run: Path) -> set[str]:
    events = pd.read_csv(run / "platoons.csv")
    return set(events.loc[events["event"] == "enter", "vehicle"])


def classified(folder: Path) -> pd.DataFrame:
    """The lane changes with a follower, each with ``changer`` and ``follower`` as ``automated`` or ``human``."""
    lc = lane_changes(folder / LANECHANGES)
    lc = lc[np.isfinite(lc["gap"])]
    hook = pd.read_csv(folder / FOLLOWERS, dtype={"follower": str}).drop_duplicates(["step_ms", "vehicle"])
    steps = set(np.frombuffer((folder / FOLLOWERS).with_suffix(".steps.npy").read_bytes(), dtype=np.int64).tolist())
    auto = automated_ids(folder / RUN)
    lc = lc.merge(hook, on=["step_ms", "vehicle"], how="left")
    seen = lc["follower"].notna()
    # the hook's follower is SUMO's when their speeds agree (a capacity case's outputs write 2 decimals)
    agree = seen & (np.abs(lc["follower_speed"] - lc["speed"]) <= SPEED_TOLERANCE)
    no_auto = ~lc["step_ms"].isin(steps)   # no automated vehicle on the road in that step: a human follower
    lc["follower_kind"] = np.where(agree, np.where(lc["follower"].isin(auto), "automated", "human"),
                                   np.where(no_auto, "human", "unknown"))
    lc["changer_kind"] = np.where(lc["vehicle"].isin(auto), "automated", "human")
    return lc


def figures(lc: pd.DataFrame, min_speed: float) -> dict:
    """Median, 5th percentile and share below 0.5 s of the time gaps, by changer and follower kind."""
    out = {"changes": int(len(lc)), "unknown": int((lc["follower_kind"] == "unknown").sum())}
    fast = lc[(lc["speed"] >= min_speed) & (lc["follower_kind"] != "unknown")]
    groups = {("any", f): fast[fast["follower_kind"] == f] for f in ("automated", "human")}
    groups |= {(c, f): fast[(fast["changer_kind"] == c) & (fast["follower_kind"] == f)]
               for c in ("automated", "human") for f in ("automated", "human")}
    for (c, f), g in groups.items():
        h = (g["gap"] / g["speed"]).to_numpy()
        asked = (g["secure_gap"] / g["speed"]).to_numpy()   # what the follower's model asked, over its speed
        out[f"{c}>{f}"] = {"n": int(h.size),
                            "median_s": float(np.median(h)) if h.size else None,
                            "p5_s": float(np.percentile(h, 5)) if h.size else None,
                            "below_0.5s": float(np.mean(h < 0.5)) if h.size else None,
                            "asked_median_s": float(np.median(asked)) if h.size else None}
    return out


def sumo_lowered(run: Path, dt: float) -> dict:
    """Vehicle-steps in which SUMO drove an automated vehicle slower than the law commanded, by more than
    ``LOWERED`` [m/s] (the command is the logged speed plus the applied acceleration times ``dt``), and the
    edge where most of them were."""
    t = read_trajectories(run, columns=["time", "vehicle", "speed", "accel", "edge"]).sort_values(["vehicle", "time"])
    after = t.groupby("vehicle")[["time", "speed"]].shift(-1)
    next_step = np.isclose(after["time"] - t["time"], dt)
    lowered = next_step & (np.maximum(t["speed"] + t["accel"] * dt, 0.0) - after["speed"] > LOWERED)
    edges = t.loc[lowered, "edge"].value_counts()
    return {"steps": int(next_step.sum()), "lowered": int(lowered.sum()),
            "where": str(edges.index[0]) if len(edges) else "", "there": int(edges.iloc[0]) if len(edges) else 0}


def summary_figures(run: Path) -> dict:
    s = json.loads((run / "summary.json").read_text(encoding="utf-8"))
    log = (run / "sumo.log").read_text(encoding="utf-8", errors="replace") if (run / "sumo.log").is_file() else ""
    return {"collisions": s.get("collisions"), "teleports": log.count("Teleporting vehicle"),
            "emergency_braking": log.count("performs emergency braking"), "status": s.get("status"),
            "sumo_lowered": sumo_lowered(run, float(s["step_length"]))}


# --- the docs' table -----------------------------------------------------------------------------
LABELS = {"any>automated": "any changer, automated follower", "any>human": "any changer, human follower",
          "automated>automated": "automated changer, automated follower",
          "automated>human": "automated changer, human follower",
          "human>automated": "human changer, automated follower", "human>human": "human changer, human follower"}


def _cell(g: dict | None) -> str:
    if not g or not g["n"]:
        return "-"
    return f"{g['median_s']:.2f} / {g['p5_s']:.2f} / {100 * g['below_0.5s']:.1f} % ({g['n']})"


def _asked(g: dict | None) -> str:
    return "-" if not g or not g["n"] else f"{g['asked_median_s']:.2f}"


def docs_table(result: dict) -> str:
    before, after = result["one_step"], result["vtype"]
    lines = ["| case | who changes, who follows | time gap left [s], tau of one step: median / 5th pct. / share "
             "below 0.5 s (changes) | the vType's tau | secure gap asked over speed [s], median: tau of one step "
             "| the vType's tau |", "|---|---|---|---|---|---|"]
    for case in CASES:
        for key, label in LABELS.items():
            b, a = before[case]["gaps"].get(key), after[case]["gaps"].get(key)
            lines.append(f"| {case} | {label} | {_cell(b)} | {_cell(a)} | {_asked(b)} | {_asked(a)} |")
    lines += ["", "| case | tau | collisions | teleports | vehicle-steps in which SUMO's safe speed lowered the "
              f"law's command by more than {LOWERED:g} m/s | most of them on the edge |", "|---|---|---|---|---|---|"]
    for case in CASES:
        for tau, r in (("one step", before[case]["run"]), ("the vType's", after[case]["run"])):
            low = r["sumo_lowered"]
            share = f"{low['lowered']:,} of {low['steps']:,} ({100 * low['lowered'] / max(low['steps'], 1):.2f} %)"
            where = f"{low['where']} ({low['there']:,})" if low["lowered"] else "-"
            lines.append(f"| {case} | {tau} | {r['collisions']} | {r['teleports']} | {share} | {where} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--out", required=True, help="study folder (each variant and case in a folder of its own)")
    ap.add_argument("--workers", type=int, default=2, help="runs at once")
    ap.add_argument("--min-speed", type=float, default=1.0, help="followers slower than this [m/s] are left out")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="a scenario key for every run, as sumo-platoon run --set (repeatable)")
    ap.add_argument("--cases", nargs="+", choices=CASES, default=list(CASES), help="the cases to run and measure")
    ap.add_argument("--variants", nargs="+", choices=list(VARIANTS), default=list(VARIANTS),
                    help="the variants to run and measure")
    ap.add_argument("--measure-only", action="store_true", help="read the runs already in --out")
    ap.add_argument("--docs", action="store_true", help="write docs/generated/lane-change-gaps.md (every variant "
                                                        "and case)")
    args = ap.parse_args()
    out = Path(args.out).resolve()
    runs = [(v, c) for v in args.variants for c in args.cases]
    if not args.measure_only:
        extra = parse_assignments(args.set)
        jobs = [(c, str(out / v / c), {**VARIANTS[v], **extra}) for v, c in runs]
        with ProcessPoolExecutor(max_workers=args.workers) as pool:
            for line in pool.map(run_case, jobs):
                print(line, flush=True)
    result: dict = {}
    for v, c in runs:
        folder = out / v / c
        result.setdefault(v, {})[c] = {"gaps": figures(classified(folder), args.min_speed),
                                       "run": summary_figures(folder / RUN), "min_speed": args.min_speed}
    (out / "gaps.json").write_text(json.dumps(result, indent=1) + "\n", encoding="utf-8")
    print(json.dumps(result, indent=1))
    if args.docs:
        GENERATED.mkdir(parents=True, exist_ok=True)
        (GENERATED / "lane-change-gaps.md").write_text(docs_table(result), encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
