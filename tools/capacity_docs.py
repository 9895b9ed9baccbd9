#!/usr/bin/env python3
"""The tables and figures of docs/capacity.md, from capacity study folders (and, with --run, the studies).

    python tools/capacity_docs.py                  # from runs/capacity_*, runs/calibrate_{2to1,3to2}
    python tools/capacity_docs.py --run            # run the calibration and the studies first (hours on 2 cores)
    python tools/capacity_docs.py --run --scheduler tcp://HOST:8786   # the studies on a Dask cluster

Writes docs/generated/capacity-TAG.md for each study TAG of STUDIES (the queue discharge and breakdown flow with
their intervals, then the other measures), capacity-TAG-cost.md (cases, workers, wall and CPU time, efficiency),
capacity-calibration-{2to1,3to2}.md, capacity-keys.md (the study file's keys, from the
schema), docs/img/capacity-TAG.png (the main figure) and, for a study with the safety measures,
capacity-TAG-safety.md (the measures per point beside the discharge) and docs/img/capacity-TAG-margin.png.
"""
from __future__ import annotations

import argparse
import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]

from sumo_platoon.scenario.schema import keys_of
from sumo_platoon.scenario.study import (BaseTable, CalibrateTable, DemandTable, MeasuresTable,
                                         StudyTable)

GENERATED, IMG = ROOT / "docs" / "generated", ROOT / "docs" / "img"
RUNS = ROOT / "runs"
STUDIES = {"2to1": "scenarios/capacity/drop_2to1.toml", "2to1_law": "scenarios/capacity/drop_2to1_law.toml",
           "2to1_spacing_first": "scenarios/capacity/drop_2to1_spacing_first.toml",
           "3to2": "scenarios/capacity/drop_3to2.toml",
           "2to1_ideal": "scenarios/capacity/drop_2to1_ideal.toml",
           "2to1_realistic": "scenarios/capacity/drop_2to1_realistic.toml",
           "2to1_safety": "scenarios/capacity/drop_2to1_safety.toml"}
#: the roads whose human drivers are calibrated (runs/calibrate_TAG), before the studies run
CALIBRATIONS = {"2to1": "scenarios/capacity/drop_2to1.toml", "3to2": "scenarios/capacity/drop_3to2.toml"}
OTHER = [("travel_time_s", "travel time [s]", ".0f"), ("delay_s", "delay [s]", ".0f"),
         ("max_queue_m", "largest queue [m]", ".0f"), ("min_ttc_s", "smallest TTC [s]", ".2f"),
         ("conflicts", "conflicts below 1.5 s", ".0f"), ("collisions", "collisions", ".1f"),
         ("fuel_g_per_vkm", "fuel [g/veh-km]", ".1f"), ("co2_g_per_vkm", "CO2 [g/veh-km]", ".0f")]


def _f(v, fmt: str) -> str:
    return "-" if v is None or (isinstance(v, float) and math.isnan(v)) else format(v, fmt)


def _with_interval(row, m: str) -> str:
    if m not in row:   # a table from before the measure existed
        return "-"
    lo, hi = row[f"{m}_low"], row[f"{m}_high"]
    band = f" ({_f(lo, ',.0f')}-{_f(hi, ',.0f')})" if not math.isnan(lo) else ""
    return f"{_f(row[m], ',.0f')}{band}"


def capacity_table(points: pd.DataFrame) -> str:
    """The queue discharge and breakdown flow per controller and share, with their 95 % intervals."""
    lines = ["| controller | share | seeds | seeds with a queue | queue discharge [veh/h/lane] (95 % interval) "
             "| breakdown flow [veh/h/lane] (95 % interval) | peak flow [veh/h/lane] (95 % interval) |",
             "|---|---|---|---|---|---|---|"]
    for _, r in points.iterrows():
        queued = _f(r.get("queued_seeds", math.nan), ".0f")
        lines.append(f"| {r['controller']} | {r['share']:.1f} | {int(r['seeds'])} | {queued} | "
                     f"{_with_interval(r, 'discharge_vphpl')} | {_with_interval(r, 'breakdown_vphpl')} | "
                     f"{_with_interval(r, 'peak_flow_vphpl')} |")
    return "\n".join(lines) + "\n"


def measures_table(points: pd.DataFrame) -> str:
    """The other measures' means over the seeds."""
    lines = ["| controller | share | " + " | ".join(name for _, name, _ in OTHER) + " |",
             "|---|---|" + "---|" * len(OTHER)]
    for _, r in points.iterrows():
        lines.append(f"| {r['controller']} | {r['share']:.1f} | " + " | ".join(_f(r[m], fmt) for m, _, fmt in OTHER)
                     + " |")
    return "\n".join(lines) + "\n"


#: The safety measures per point (docs/safety.md), of the controller's vehicles: (column, heading, format, scale).
SAFETY = [("share_time_gap_below_0_5", "time gap < 0.5 s [%]", ".2f", 100.0),
          ("share_time_gap_below_0_8", "< 0.8 s [%]", ".2f", 100.0),
          ("share_ttc_below", "TTC < 1.5 s [%]", ".3f", 100.0), ("ttc_p1_s", "TTC 1st pct [s]", ".2f", 1.0),
          ("drac_max_mps2", "max DRAC [m/s^2]", ".2f", 1.0), ("share_rss_violation", "gap < RSS [%]", ".1f", 100.0),
          ("rss_margin_min_m", "min RSS margin [m]", ".1f", 1.0)]


def safety_table(points: pd.DataFrame) -> str:
    """The safety measures' means over the seeds, beside the queue discharge ('-': a table from before them)."""
    lines = ["| controller | share | queue discharge [veh/h/lane] | " + " | ".join(h for _, h, _, _ in SAFETY) + " |",
             "|---|---|---|" + "---|" * len(SAFETY)]
    for _, r in points.iterrows():
        cells = [_f(r[m] * k if m in r else math.nan, fmt) for m, _, fmt, k in SAFETY]
        lines.append(f"| {r['controller']} | {r['share']:.1f} | {_f(r['discharge_vphpl'], ',.0f')} | "
                     + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def cost_table(study: dict, cases: pd.DataFrame) -> str:
    """How long the study took, on how many workers, and the efficiency: one row per run of the command."""
    sessions = study.get("sessions") or [study]
    lines = ["| run of the command | cases run | workers | wall time [h] | CPU time of its cases [h] "
             "| efficiency: CPU / (workers x wall) | the machine's load, 15 min |", "|---|---|---|---|---|---|---|"]
    for k, ses in enumerate(sessions, 1):
        lines.append(f"| {k} | {ses.get('ran', '-')} | {ses['workers']} | {ses['wall_s'] / 3600:.2f} | "
                     f"{ses['cpu_s'] / 3600:.2f} | {_f(ses.get('efficiency'), '.2f')} | "
                     f"{_f(ses.get('load_average_15min'), '.1f')} |")
    lines += ["", f"{study['cases']} cases, {study['failed']} failed; the median case took "
                  f"{cases['cpu_s'].median():.0f} s of CPU time."]
    return "\n".join(lines) + "\n"


def calibration_table(frame: pd.DataFrame) -> str:
    """The calibration's points: the vType attributes, the queue discharge and whether it lies in the band."""
    from sumo_platoon.cli import CALIBRATION_COLUMNS

    names = [c for c in frame.columns if c not in CALIBRATION_COLUMNS]
    lines = ["| drivers | " + " | ".join(names) + " | seeds | queue discharge [veh/h/lane] (95 % interval) "
             "| mean in 1,072-1,500 | interval in it |", "|---|" + "---|" * len(names) + "---|---|---|---|"]
    for _, r in frame.iterrows():
        attrs = " | ".join("SUMO's default" if pd.isna(r[n]) else f"{r[n]:g}" for n in names)
        lines.append(f"| {r['vtype']} | {attrs} | {int(r['seeds'])} | {_with_interval(r, 'discharge_vphpl')} | "
                     f"{'yes' if r['in_band'] else 'no'} | {'yes' if r['interval_in_band'] else 'no'} |")
    return "\n".join(lines) + "\n"


def keys_table() -> str:
    """Every key of a study file, from the schema: table, key, default, unit, meaning."""
    lines = ["| table | key | default | unit | meaning |", "|---|---|---|---|---|"]
    for name, table in (("base", BaseTable), ("demand", DemandTable), ("study", StudyTable),
                        ("measures", MeasuresTable), ("calibrate", CalibrateTable)):
        for key, spec in keys_of(table).items():
            d = spec.key.default
            default = "required" if repr(d) == "REQUIRED" else ("-" if d is None else f"`{d!r}`".replace("|", "/"))
            lines.append(f"| `[{name}]` | `{key}` | {default} | {spec.key.unit} | {spec.key.doc} |")
    return "\n".join(lines) + "\n"


#: The published anchors and where each comes from (the numbers are report.capacity.ANCHORS).
SOURCES = {
    "hcm": "HCM 2010, Exhibit 10-14: short-term work zones; the HCM's work-zone capacity is the mean "
           "queue-discharge rate",
    "field": "Bham and Khazraee (2011), Missouri: queue discharge 1,072; Dixon et al. (1996), TRR 1529, heavy "
             "work 2 to 1, urban: about 1,500 (rural about 1,200)",
    "liu": "Liu et al. (2018), Transportation Research Part C 95: CACC lane capacity at market shares "
           "0, 0.5 and 1, an open motorway (no work zone)",
}


def anchors_table() -> str:
    """The anchors drawn on the main figure, from the code."""
    from sumo_platoon.report.capacity import ANCHORS

    hcm = ", ".join(f"{b} to {i} lanes: {q:,.0f}" for (b, i), q in ANCHORS["hcm"].items())
    lo, hi = ANCHORS["field"]
    liu = ", ".join(f"share {s:g}: {q:,.0f}" for s, q in ANCHORS["liu"])
    rows = [("HCM 2010", hcm, SOURCES["hcm"]), ("field range", f"{lo:,.0f}-{hi:,.0f}", SOURCES["field"]),
            ("Liu et al. 2018", liu, SOURCES["liu"]),
            ("the paper's 1/T", "3,600/T per lane: 3,600 at T = 1 s", "the paper's steady state, q = 1/T")]
    return "| anchor | veh/h/lane | source |\n|---|---|---|\n" + "".join(f"| {a} | {b} | {c} |\n" for a, b, c in rows)


def _sh(*args) -> None:
    print("$", " ".join(map(str, args)), flush=True)
    subprocess.run([sys.executable, "-m", "sumo_platoon", *map(str, args)], cwd=ROOT, check=False)


def run_studies(scheduler: str | None, workers: int) -> None:
    where = ["--scheduler", scheduler] if scheduler else ["--workers", str(workers)]
    for tag, study in CALIBRATIONS.items():
        _sh("calibrate", study, "--out", RUNS / f"calibrate_{tag}", *where, "--no-progress")
    for tag, study in STUDIES.items():
        _sh("capacity", study, "--out", RUNS / f"capacity_{tag}", *where, "--no-progress")


def write_docs() -> list[Path]:
    written = []

    def put(name: str, text: str) -> None:
        (GENERATED / name).write_text(text, encoding="utf-8")
        written.append(GENERATED / name)

    put("capacity-keys.md", keys_table())
    put("capacity-anchors.md", anchors_table())
    for tag in STUDIES:
        folder = RUNS / f"capacity_{tag}"
        if not (folder / "capacity.csv").is_file():
            note = f"*Not run yet: `python tools/capacity_docs.py --run` runs {STUDIES[tag]}.*\n"
            for name in (f"capacity-{tag}.md", f"capacity-{tag}-measures.md", f"capacity-{tag}-cost.md"):
                if not (GENERATED / name).is_file():
                    put(name, note)
            continue
        points = pd.read_csv(folder / "capacity.csv")
        study = json.loads((folder / "study.json").read_text())
        figure = f"![Queue discharge against share: {STUDIES[tag]}](img/capacity-{tag}.png)\n\n" \
            if (folder / "capacity.png").is_file() else ""
        stopped = "" if study["done"] >= study["cases"] else \
            f"*The study stopped after {study['done']} of its {study['cases']} cases: the points have fewer seeds.*\n\n"
        put(f"capacity-{tag}.md", figure + stopped + capacity_table(points))
        put(f"capacity-{tag}-measures.md", measures_table(points))
        put(f"capacity-{tag}-cost.md", cost_table(study, pd.read_csv(folder / "cases.csv")))
        if "share_time_gap_below_0_8" in points:
            margin = f"![Queue discharge against the time below 0.8 s: {STUDIES[tag]}](img/capacity-{tag}-margin.png)" \
                "\n\n" if (folder / "capacity-margin.png").is_file() else ""
            put(f"capacity-{tag}-safety.md", margin + safety_table(points))
        for name, image in (("capacity.png", f"capacity-{tag}.png"), ("capacity-margin.png", f"capacity-{tag}-margin.png")):
            if (folder / name).is_file() and (name == "capacity.png" or "share_time_gap_below_0_8" in points):
                shutil.copyfile(folder / name, IMG / image)
                written.append(IMG / image)
    for tag in CALIBRATIONS:
        calibration = RUNS / f"calibrate_{tag}" / "calibration.csv"
        if calibration.is_file():
            put(f"capacity-calibration-{tag}.md",
                calibration_table(pd.read_csv(calibration)))
    return written


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--run", action="store_true", help="run the calibration and the studies first")
    ap.add_argument("--scheduler", help="run the studies on this Dask scheduler")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    if args.run:
        run_studies(args.scheduler, args.workers)
    for path in write_docs():
        print(f"wrote {path.relative_to(ROOT)}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
