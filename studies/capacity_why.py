#!/usr/bin/env python3
"""Why the issue's plain-SUMO lane drop discharges as it does, and what SUMO's models do at a real merge.

    python studies/capacity_why.py           # every run, into runs/capacity_why; the tables printed
    python studies/capacity_why.py --docs    # and written to docs/generated/capacity-anchor.md, capacity-merge.md
    python studies/capacity_why.py --reuse --docs   # the tables again from the runs already done

Three roads, each model (Krauss at SUMO's defaults, CACC with tau 1 s, ACC, IDM) at SUMO's default step of
1 s and at the study's 0.1 s, one seed, 2,600 veh/h evenly spaced for an hour, a loop 900 m into the zone
read in 5-minute intervals after the first (as the issue's anchor):

1. **The issue's plain-SUMO anchor,** as the issue ran it: 2 lanes at 33.33 m/s closing to 1 lane at
   22.22 m/s for 1 km (no taper), the vehicles entering where SUMO puts them by default.  Loops at the
   entry count what SUMO could insert; tripinfo says on which lane each vehicle entered.
2. **The same lane drop with both lanes used** (``departLane="free"``): the closed lane's vehicles merge.
3. **One lane, no merge:** one lane before the zone and a traffic light at its start, red for 5 minutes:
   the queue behind it then discharges by the car-following alone.

For run 2, SUMO's lane-change output says how many vehicles left the closed lane, how fast, how far before
its end, and the gap they took in front of their new follower.
"""
from __future__ import annotations

import argparse
import sys
import xml.etree.ElementTree as ET
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]

from sumo_platoon.analysis.capacity import flows_vph
from sumo_platoon.experiments.capacity import run_command
from sumo_platoon.scenario.lane_drop import LaneDropRoad, lane_drop_files
from sumo_platoon.sumo.prepare.capacity import E1_FILE, NET
from sumo_platoon.sumo.readouts.capacity import read_intervals, read_log_counts
from sumo_platoon.sumo.prepare.network import build_network, sumo_binary

GENERATED = ROOT / "docs" / "generated"
#: The issue's plain-SUMO 1.28 ranges [veh/h] (5-minute intervals after the first, step 1 s).
ISSUE = {"krauss": (1488, 1716), "cacc": (1416, 1560), "acc": (1080, 1308), "idm": (1356, 1524)}
#: The models as the issue ran them: SUMO's defaults, CACC with tau = 1 s.
MODELS = {"krauss": "", "cacc": ' carFollowModel="CACC" tau="1"', "acc": ' carFollowModel="ACC"',
          "idm": ' carFollowModel="IDM"'}
STEPS = (1.0, 0.1)
#: The issue's road: 3 km of 2 lanes at 33.33 m/s, 1 km of 1 lane at 22.22 m/s, 1 km of 2 lanes; no taper.
ANCHOR_ROAD = LaneDropRoad(2, 1, approach_length=3000.0, taper_length=0.0, zone_length=1000.0, exit_length=1000.0)
#: How the vehicles enter: as the issue (SUMO's default lane), or on the freer of both lanes.
DEPARTS = {"issue": 'departSpeed="max"', "both lanes": 'departSpeed="max" departLane="free"'}
HOLD_S = 300.0   # [s] the traffic light of the one-lane road is red this long
END_S = 3600.0


def _road(folder: Path, one_lane: bool) -> None:
    """The issue's lane drop, or the same road with one lane before the zone and a light at the zone's start."""
    files = lane_drop_files(ANCHOR_ROAD)
    nodes, edges = files["road.nod.xml"], files["road.edg.xml"]
    if one_lane:
        nodes = nodes.replace('<node id="n1" x="3000.0" y="0"/>',
                              '<node id="n1" x="3000.0" y="0" type="traffic_light"/>')
        edges = edges.replace('id="approach" from="n0" to="n1" numLanes="2"',
                              'id="approach" from="n0" to="n1" numLanes="1"')
    (folder / "road.nod.xml").write_text(nodes)
    (folder / "road.edg.xml").write_text(edges)
    build_network(folder / "road.nod.xml", folder / "road.edg.xml", folder / NET)


def write_case(folder: Path, model: str, step: float, depart: str, one_lane: bool = False) -> Path:
    """A plain SUMO case: the road, 2,600 veh/h evenly spaced for an hour, loops on the zone and at the entry."""
    folder.mkdir(parents=True, exist_ok=True)
    _road(folder, one_lane)
    (folder / "demand.rou.xml").write_text(
        f'<routes>\n  <vType id="v"{MODELS[model]}/>\n  <route id="r" edges="approach zone exit"/>\n'
        f'  <flow id="f" type="v" route="r" begin="0" end="{END_S:g}" vehsPerHour="2600" {DEPARTS[depart]}/>\n'
        "</routes>\n")
    light = (f'  <tlLogic id="n1" programID="hold" offset="0" type="static">\n    <phase duration="{HOLD_S:g}" '
             'state="r"/>\n    <phase duration="86400" state="G"/>\n  </tlLogic>\n') if one_lane else ""
    entry = "".join(f'  <inductionLoop id="entry_{k}" lane="approach_{k}" pos="100" period="300" file="entry.xml"/>\n'
                    for k in range(1 if one_lane else 2))
    (folder / "detectors.add.xml").write_text(
        '<additional>\n  <inductionLoop id="closure_0" lane="zone_0" pos="900" period="300" file="e1.xml"/>\n'
        f"{entry}{light}</additional>\n")
    (folder / "case.sumocfg").write_text(
        f'<configuration>\n  <input>\n    <net-file value="{NET}"/>\n    <route-files value="demand.rou.xml"/>\n'
        '    <additional-files value="detectors.add.xml"/>\n  </input>\n'
        f'  <time>\n    <end value="{END_S:g}"/>\n    <step-length value="{step:g}"/>\n  </time>\n'
        '  <output>\n    <tripinfo-output value="tripinfo.xml"/>\n    <lanechange-output value="lanechanges.xml"/>\n'
        '  </output>\n  <report>\n    <no-step-log value="true"/>\n    <log value="sumo.log"/>\n'
        '    <duration-log.statistics value="true"/>\n  </report>\n</configuration>\n')
    return folder


def five_minute_flows(case: Path, loops, file: str = E1_FILE) -> list[float]:
    """The loops' summed flows [veh/h] in their 5-minute intervals, after the first (as the issue reads them)."""
    data = read_intervals(case / file, loops, ("nVehContrib",))
    first = data[loops[0]]
    counts = np.sum([data[d]["nVehContrib"] for d in loops], axis=0)
    return list(flows_vph(counts, first["begin"], first["end"])[1:])


def merges(lc_file: Path, closed_lane: str, lane_end: float) -> dict:
    """The changes off the closed lane: how many, their speed, how far before its end, the gap behind."""
    speeds, before, gaps, follower = [], [], [], []
    for _, el in ET.iterparse(lc_file, events=("end",)):
        if el.tag == "change" and el.get("from") == closed_lane:
            speeds.append(float(el.get("speed")))
            before.append(lane_end - float(el.get("pos")))
            gap = el.get("followerGap")
            if gap not in (None, "None"):
                gaps.append(float(gap))
                follower.append(float(el.get("followerSpeed")))
        el.clear()
    s = np.array(speeds)
    return {"merges": len(s), "speed_mps": float(s.mean()) if s.size else np.nan,
            "stopped_share": float((s < 1.0).mean()) if s.size else np.nan,
            "before_end_m": float(np.median(before)) if before else np.nan,
            "follower_gap_m": float(np.median(gaps)) if gaps else np.nan,
            "follower_speed_mps": float(np.median(follower)) if follower else np.nan}


def closed_lane_departures(trips: Path) -> float:
    """The share of vehicles that entered on the lane that ends."""
    lanes = [el.get("departLane") for _, el in ET.iterparse(trips) if el.tag == "tripinfo"]
    return sum(lane == "approach_0" for lane in lanes) / max(len(lanes), 1)


def _finished(folder: Path) -> bool:
    try:
        return "Simulation ended" in (folder / "sumo.log").read_text(errors="replace")
    except OSError:
        return False


def run_all(out: Path, workers: int, reuse: bool = False) -> dict:
    """Every run: (road, step, model) -> the 5-minute flows past the zone and at the entry, the merges.

    ``reuse``: a run whose folder holds a finished SUMO log is read, not run again.
    """
    jobs = [(depart, step, model) for depart in DEPARTS for step in STEPS for model in MODELS]
    jobs += [("one lane", step, model) for step in STEPS for model in MODELS]

    def one(job):
        road, step, model = job
        one_lane = road == "one lane"
        folder = out / road.replace(" ", "_") / f"step_{step:g}" / model
        code, cpu = 0, float("nan")
        if not (reuse and _finished(folder)):
            write_case(folder, model, step, "issue" if one_lane else road, one_lane)
            code, cpu = run_command([sumo_binary("sumo"), "-c", "case.sumocfg"], folder, None)
        if code != 0:
            raise RuntimeError(f"{folder}: SUMO exited with {code}")
        row = {"flows": five_minute_flows(folder, ["closure_0"]),
               "entry": five_minute_flows(folder, ["entry_0"] if one_lane else ["entry_0", "entry_1"], "entry.xml"),
               "cpu_s": cpu, "closed_lane_share": closed_lane_departures(folder / "tripinfo.xml"),
               **read_log_counts(folder / "sumo.log")}
        if not one_lane:
            row |= merges(folder / "lanechanges.xml", "approach_0", ANCHOR_ROAD.approach_length)
        return job, row

    with ThreadPoolExecutor(workers) as pool:
        return dict(pool.map(one, jobs))


def _range(flows) -> str:
    return f"{min(flows):,.0f}-{max(flows):,.0f}" if flows else "-"


def _mean_range(flows) -> str:
    return f"{np.mean(flows):,.0f} ({min(flows):,.0f}-{max(flows):,.0f})" if flows else "-"


def anchor_table(res: dict) -> str:
    """The issue's numbers beside ours: the lane drop as the issue ran it, with both lanes used, one lane."""
    lines = ["| model | step [s] | the issue [veh/h] | here, as the issue [veh/h] | at its entry [veh/h] "
             "| vehicles on the closed lane | left waiting to enter | both lanes used: mean (range) [veh/h] "
             "| one lane, no merge: mean (range) [veh/h] |", "|---|---|---|---|---|---|---|---|---|"]
    for step in STEPS:
        for m in MODELS:
            a, b, c = res[("issue", step, m)], res[("both lanes", step, m)], res[("one lane", step, m)]
            issue = f"{ISSUE[m][0]:,}-{ISSUE[m][1]:,}" if step == 1.0 else "-"
            lines.append(f"| {m} | {step:g} | {issue} | {_range(a['flows'])} | {_range(a['entry'])} | "
                         f"{100 * a['closed_lane_share']:.0f} % | {a['waiting']:,} | {_mean_range(b['flows'])} | "
                         f"{_mean_range(c['flows'])} |")
    return "\n".join(lines) + "\n"


def merge_table(res: dict) -> str:
    """The merges when both lanes are used."""
    lines = ["| model | step [s] | mean flow past the zone [veh/h] | merges | mean speed at the change [m/s] "
             "| merges from a standstill | median distance before the lane's end [m] | median gap to the new "
             "follower [m] | its median speed [m/s] | collisions |", "|---|---|---|---|---|---|---|---|---|---|"]
    for step in STEPS:
        for m in MODELS:
            r = res[("both lanes", step, m)]
            lines.append(f"| {m} | {step:g} | {np.mean(r['flows']):,.0f} | {r['merges']:,} | {r['speed_mps']:.1f} | "
                         f"{100 * r['stopped_share']:.0f} % | {r['before_end_m']:.0f} | {r['follower_gap_m']:.1f} | "
                         f"{r['follower_speed_mps']:.1f} | {r['collisions']} |")
    return "\n".join(lines) + "\n"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(ROOT / "runs" / "capacity_why"))
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--docs", action="store_true", help="write docs/generated/capacity-anchor.md and -merge.md")
    ap.add_argument("--reuse", action="store_true", help="read the runs already in --out instead of running them")
    args = ap.parse_args()
    res = run_all(Path(args.out), args.workers, args.reuse)
    tables = {"capacity-anchor.md": anchor_table(res), "capacity-merge.md": merge_table(res)}
    for name, text in tables.items():
        print(text)
        if args.docs:
            (GENERATED / name).write_text(text, encoding="utf-8")
    print(f"CPU time of the runs: {np.nansum([r['cpu_s'] for r in res.values()]):.0f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
