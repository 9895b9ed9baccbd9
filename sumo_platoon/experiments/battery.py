"""``sumo-platoon battery``: the standard tests (:mod:`sumo_platoon.scenario.battery`) on every controller.

``sumo-platoon battery [LAW or SCENARIO] --out DIR`` writes each test's scenario into ``DIR/scenarios/``, runs
it for each controller through the sweep's executor (:func:`~sumo_platoon.experiments.sweep.execute_cases`:
``--workers``, ``--scheduler``, progress) into ``DIR/runs/<controller>/<case>/``, judges every run by its test's
criterion from the run's own files (``summary.json``'s safety measures and collisions, the trajectories for
the sinusoid) and writes

- ``battery.csv``: one row per controller and case (verdict, margin, the measures);
- ``battery.md``: the table of verdicts with their margins, cases down, controllers across;
- ``battery.json``: the controllers, the cases with their sources and criteria, the cost;
- ``battery.html`` and ``battery_<case>.png`` (``sumo-platoon battery`` with matplotlib,
  :func:`sumo_platoon.report.battery.write_battery_page`): the page in the report's style, a figure per case.

Without an argument the controllers are ours and SUMO's (:func:`standard_controllers`); a law
(``package.module:function``) or a scenario file (its ``[controller]``, ``[actuator]``, ``[sensor]``, ``[v2v]``
and ``[platoon] time_headway``) tests that controller alone.  A case a controller cannot drive (a cut-in needs
a radar; the predictor follows the member ahead only) is ``n/a`` with the reason.
"""
from __future__ import annotations

import dataclasses
import json
import math
import time as wallclock
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from ..analysis.robustness import cut_in_reference_impact, first_impact, impact_speed, robustness, string_ratio
from ..analysis.safety import STRING_TOLERANCE, STRING_UNSTABLE, oscillation_string_stability, speed_amplitudes
from ..io.files import write_csv, write_json, write_text
from ..io.summary import SummaryError, read_summary
from ..io.transaction import target_path
from ..scenario import ScenarioError, load_scenario, read_toml
from ..scenario.battery import (CASES, NO_COLLISION, STRING, VEHICLE_LENGTH_M, BatteryCase, case_scenario, road_files,
                                road_name)
from ..scenario.schema import ControllerTable, default
from ..sumo.prepare.network import build_network
from ..scenario.writer import scenario_toml
from .sweep import CaseProgress, execute_cases, run_case, study_folder

#: The acceleration limits every law of ours gets in the battery: SUMO's passenger car (accel 2.6 m/s^2,
#: emergencyDecel 9 m/s^2), the vType of its models here; no law brakes harder than a car can.
LAW_LIMITS = {"actuator.max_accel": 2.6, "actuator.max_decel": 9.0}
#: The delay-compensated law: docs/delay.md's vehicle (a 0.5 s actuator lag, a 0.2 s sensor delay with noise,
#: V2V with 20 % of the messages lost in bursts of 3) with the predictor.
COMPENSATED = {"actuator.lag": 0.5, "sensor.delay": 0.2, "sensor.gap_noise": 0.1, "sensor.speed_noise": 0.05,
               "sensor.compensation": "predictor", "v2v.enabled": True, "v2v.loss_rate": 0.2,
               "v2v.burst_length": 3.0}
#: The tables of a scenario that make its controller (``sumo-platoon battery SCENARIO``).
CONTROLLER_TABLES = ("controller", "actuator", "sensor", "v2v")
PASS, FAIL, NOT_APPLICABLE, ERROR = "pass", "fail", "n/a", "error"
#: [m] s0 of the standstill policy's controller: the schema's.
STANDSTILL_S0 = default(ControllerTable, "standstill_distance")
TABLE_FILE, MARKDOWN_FILE, PAGE_FILE, STATE_FILE = "battery.csv", "battery.md", "battery.html", "battery.json"


@dataclass(frozen=True)
class Controller:
    """A controller of the battery: its name (a column), what it is, and the scenario keys that make it."""

    name: str
    label: str
    overrides: dict = field(default_factory=dict)
    time_headway: float = 1.0
    radar: bool = True    # it may follow what a radar sees ([platoon] leader = "radar"): needed by the cut-ins
    spacing_offset: float = 0.0   # [m] its spacing on top of T v front to front: L + s0 for the standstill policy

    @property
    def start(self) -> tuple[float, float]:
        """What its cases' scenarios depend on: T and the spacing offset."""
        return (self.time_headway, self.spacing_offset)


def _law(name: str, label: str, extra: dict | None = None, radar: bool = True) -> Controller:
    return Controller(name, label, {"controller.model": "paper"} | LAW_LIMITS | (extra or {}), radar=radar)


def standard_controllers() -> list[Controller]:
    """Ours and SUMO's: the paper's law (also with the standstill spacing), spacing_first, linear_acc, the
    delay-compensated law, ACC, CACC, Krauss."""
    laws = "sumo_platoon.control.laws"
    return [
        _law("paper", "the paper's switched feedback"),
        dataclasses.replace(_law("paper_standstill", "the paper's law with the standstill spacing policy "
                                 f"(gap = {STANDSTILL_S0:g} m + T v)", {"controller.spacing_policy": "standstill"}),
                            spacing_offset=VEHICLE_LENGTH_M + STANDSTILL_S0),
        _law("spacing_first", "spacing_first (sumo_platoon.control.laws)",
             {"controller.law": f"{laws}:spacing_first"}),
        _law("linear_acc", "linear_acc (sumo_platoon.control.laws)", {"controller.law": f"{laws}:linear_acc"}),
        _law("compensated", "the paper's law with the predictor, on docs/delay.md's vehicle (lag 0.5 s, delay "
             "0.2 s, noise, lossy V2V)", COMPENSATED, radar=False),
        Controller("acc", "SUMO's ACC", {"controller.model": "acc"}),
        Controller("cacc", "SUMO's CACC", {"controller.model": "cacc"}),
        Controller("krauss", "SUMO's Krauss", {"controller.model": "krauss"}),
    ]


def law_controller(law: str) -> Controller:
    """A user's law ``package.module:function`` with the battery's limits."""
    return _law(law.rsplit(":", 1)[-1], f"{law}", {"controller.law": law})


def _flatten(table: dict, prefix: str) -> dict:
    out = {}
    for k, v in table.items():
        out |= _flatten(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v}
    return out


def scenario_controller(path: Path) -> Controller:
    """The controller a scenario file describes: its controller tables and time headway (checked as a scenario)."""
    sc = load_scenario(path)   # a broken file is one report, before anything runs
    raw = read_toml(path)
    overrides = {}
    for name in CONTROLLER_TABLES:
        overrides |= _flatten(raw.get(name) or {}, f"{name}.")
    if sc.paper_law:
        overrides = LAW_LIMITS | overrides
    radar = sc.sensor.compensation != "predictor"
    offset = VEHICLE_LENGTH_M + sc.controller.standstill_distance if sc.controller.spacing_policy == "standstill" \
        else 0.0
    return Controller(path.stem, f"the controller of {path.name}", overrides, float(sc.platoon.time_headway), radar,
                      offset)


def controllers_for(target: str | None) -> list[Controller]:
    """The controllers ``sumo-platoon battery [LAW or SCENARIO]`` tests."""
    if target is None:
        return standard_controllers()
    if ":" in target and not Path(target).exists():
        return [law_controller(target)]
    return [scenario_controller(Path(target))]


# --- the cases -----------------------------------------------------------------------------------------------
def write_scenarios(out_dir: Path, controllers, cases=CASES) -> dict:
    """Each case's scenario for each start the controllers need (T, spacing offset); {(case, start): path}."""
    folder = out_dir / "scenarios"
    (folder / "networks").mkdir(parents=True, exist_ok=True)
    paths = {}
    for limit in sorted({c.limit for c in cases}):   # netconvert once per road, not once per run
        files = road_files(limit)
        for name, text in files.items():
            write_text(folder / "networks" / name, text)
        build_network(folder / "networks" / "road.nod.xml", folder / "networks" / f"{road_name(limit)}.edg.xml",
                      folder / "networks" / f"{road_name(limit)}.net.xml")
    for case in cases:
        for T, offset in sorted({c.start for c in controllers}):
            stem = case.name + ("" if T == 1.0 else f"_T{T:g}") + ("" if offset == 0 else f"_offset{offset:g}")
            path = folder / f"{stem}.toml"
            header = (f"{case.test}: {case.name} (sumo-platoon battery)\nsource: {case.source}\n"
                      f"pass: {case.criterion}" + ("\nour laws run it with [platoon] leader = \"radar\""
                                                  if case.radar else ""))
            write_text(path, scenario_toml(case_scenario(case, T, offset), header))
            paths[(case.name, (T, offset))] = path
    return paths


def case_specs(out_dir: Path, controllers, cases, paths) -> tuple[list[dict], list[dict]]:
    """The runs to make (sweep specs) and the rows of the cases a controller cannot drive."""
    specs, skipped = [], []
    for ctl in controllers:
        for case in cases:
            if case.radar and not ctl.radar:
                skipped.append(_row(ctl, case, NOT_APPLICABLE, why="it follows the member ahead only (the "
                                    "predictor): it sees no car that is not a member, so no cut-in or cut-out"))
                continue
            overrides = dict(ctl.overrides)
            if case.radar and overrides.get("controller.model", "paper") == "paper":
                overrides["platoon.leader"] = "radar"   # a law sees the cutter by its radar; SUMO's models see it
            name = f"{ctl.name}/{case.name}"
            specs.append({"index": len(specs), "case": name, "scenario": str(paths[(case.name, ctl.start)]),
                          "overrides": overrides, "out_dir": str(out_dir / "runs" / ctl.name / case.name),
                          "identity": "", "force": True})
    return specs, skipped


# --- judging a run -------------------------------------------------------------------------------------------
def _row(ctl: Controller, case: BatteryCase, verdict: str, margin: float = math.nan, unit: str = "",
         why: str = "", **measures) -> dict:
    return {"controller": ctl.name, "case": case.name, "test": case.test, "verdict": verdict, "margin": margin,
            "unit": unit, **measures, "why": why}


def judge(ctl: Controller, case: BatteryCase, run_dir: Path, error: str = "") -> dict:
    """The verdict of one run by its case's criterion, with its margin (> 0 passes) and the measures; ``error``:
    why the run wrote no summary, if it did not."""
    try:
        summary = read_summary(run_dir / "summary.json")
    except SummaryError as exc:
        return _row(ctl, case, ERROR, why=error or str(exc))
    if summary.get("status") != "completed":
        return _row(ctl, case, ERROR, why=summary.get("cause") or summary.get("status") or "no status")
    safety = summary.get("safety") or {}
    hit = first_impact(summary, _ours(summary)) if (summary.get("platoon_collisions") or 0) else None
    measures = {"collisions": int(summary.get("platoon_collisions") or 0),
                "impact_speed_mps": impact_speed(hit) if hit else math.nan,
                "gap_min_m": _f(safety.get("gap_min_m")), "ttc_min_s": _f(safety.get("ttc_min_s")),
                "rss_margin_min_m": _f(safety.get("rss_margin_min_m")),
                "drac_max_mps2": _f(safety.get("drac_max_mps2")), "string_ratio": string_ratio(summary)}
    why = _collision_text(hit)
    gap_margin = robustness(summary, "gap")
    if case.judge == NO_COLLISION:
        return _row(ctl, case, FAIL if hit else PASS, gap_margin, "m/s" if hit else "m", why, **measures)
    if case.judge == STRING:
        stability = _oscillation(run_dir, case)
        measures["amplitude_ratio"] = stability.max_ratio
        if hit:
            return _row(ctl, case, FAIL, gap_margin, "m/s", why, **measures)
        verdict = FAIL if stability.verdict == STRING_UNSTABLE else PASS
        return _row(ctl, case, verdict, 1.0 + STRING_TOLERANCE - stability.max_ratio, "", why or (
            f"the speed amplitude grows {stability.max_ratio:.3f} times from a member to its follower"
            if verdict == FAIL else ""), **measures)
    entry = ((summary.get("scripted") or {}).get("cutter") or {}).get("lane_entry")
    if not entry:
        return _row(ctl, case, ERROR, why="the cutter never got onto the ego's lane", **measures)
    closing = entry["other_speed_mps"] - entry["speed_mps"]
    reference = cut_in_reference_impact(entry["gap_m"], closing)
    measures |= {"entry_gap_m": entry["gap_m"], "entry_ttc_s": _f(entry.get("ttc_s")),
                 "reference_impact_mps": reference}
    if not hit:
        return _row(ctl, case, PASS, gap_margin, "m", **measures)
    margin = reference - measures["impact_speed_mps"]
    return _row(ctl, case, PASS if margin >= 0 else FAIL, margin, "m/s", why + (
        f"; the reference driver hits at {reference:.2f} m/s" if reference > 0 else
        "; the reference driver avoids it"), **measures)


def _ours(summary):
    return lambda vid: str(vid).startswith("platoon.")


def _f(v) -> float:
    return math.nan if v is None else float(v)


def _collision_text(hit) -> str:
    if not hit:
        return ""
    return (f"{hit['collider']} hit {hit['victim']} at t = {hit['time']:.1f} s, "
            f"{impact_speed(hit):.2f} m/s faster")


def _oscillation(run_dir: Path, case: BatteryCase):
    """String stability at the leader's frequency from every member's speed amplitude over the case's window."""
    from ..io.trajectories import read_trajectories

    traj = read_trajectories(run_dir, columns=["time", "index", "speed"])
    amplitudes = [speed_amplitudes(d["time"], d["speed"], case.window)
                  for _, d in traj.sort_values("index").groupby("index")]
    return oscillation_string_stability(amplitudes)


# --- the whole battery ---------------------------------------------------------------------------------------
def run_battery(target: str | None, out_dir, workers: int | None = None, scheduler: str | None = None,
                progress: bool = True, cases: list[str] | None = None) -> pd.DataFrame:
    """Run the battery for ``target`` (None: every standard controller); write and return the table (the page is
    :func:`sumo_platoon.report.battery.write_battery_page`'s, from the folder)."""
    out_dir = target_path(out_dir)
    controllers = controllers_for(target)
    chosen = [c for c in CASES if cases is None or c.name in cases or c.test in cases]
    if cases is not None and not chosen:
        raise ScenarioError([f"--cases {', '.join(cases)}: no such case (cases: {', '.join(c.name for c in CASES)})"])
    with study_folder(out_dir, scheduler, STATE_FILE, "battery folder") as client:
        t0 = wallclock.perf_counter()
        paths = write_scenarios(out_dir, controllers, chosen)
        specs, rows = case_specs(out_dir, controllers, chosen, paths)
        by_name = {c.name: c for c in controllers}
        by_case = {c.name: c for c in chosen}
        records = []

        def done(record: dict) -> None:
            records.append(record)
            ctl_name, case_name = record["case"].split("/")
            rows.append(judge(by_name[ctl_name], by_case[case_name], Path(record["run_dir"]), record.get("error", "")) |
                        {"case_seconds": record.get("case_seconds")})

        bar = CaseProgress(len(specs), progress, label="battery")
        execute_cases(specs, done, run_case, workers, client, bar)
        table = battery_frame(rows, controllers, chosen)
        wall = wallclock.perf_counter() - t0
        write_csv(out_dir / TABLE_FILE, table)
        write_text(out_dir / MARKDOWN_FILE, markdown_table(table, controllers, chosen))
        write_json(out_dir / STATE_FILE, {"controllers": [c.__dict__ for c in controllers],
                                          "cases": [c.name for c in chosen], "runs": len(specs),
                                          "wall_s": wall, "workers": workers,
                                          "case_details": {c.name: _case_details(c) for c in chosen}})
        return table


def _case_details(case: BatteryCase) -> dict:
    """What the battery's page says of a case (``battery.json``: the page reads the folder, not this module)."""
    return {"test": case.test, "source": case.source, "criterion": case.criterion, "notes": list(case.notes),
            "speeds": case.judge == STRING}


def battery_frame(rows: list[dict], controllers, cases) -> pd.DataFrame:
    """``battery.csv``: the rows in the order of the controllers and the cases."""
    order_c = {c.name: j for j, c in enumerate(controllers)}
    order_k = {c.name: j for j, c in enumerate(cases)}
    frame = pd.DataFrame(rows)
    frame["_c"] = frame["controller"].map(order_c)
    frame["_k"] = frame["case"].map(order_k)
    return frame.sort_values(["_k", "_c"]).drop(columns=["_c", "_k"]).reset_index(drop=True)


def cell_text(row) -> str:
    """A table cell: the verdict and its margin with its unit."""
    if row["verdict"] in (NOT_APPLICABLE, ERROR) or not np.isfinite(row["margin"]):
        return row["verdict"]
    unit = f" {row['unit']}" if row["unit"] else ""
    return f"{row['verdict']} {row['margin']:+.2f}{unit}"


def markdown_table(table: pd.DataFrame, controllers, cases) -> str:
    """Cases down, controllers across: each cell the verdict and its margin."""
    head = "| case | " + " | ".join(c.name for c in controllers) + " |\n|---|" + "---|" * len(controllers) + "\n"
    lines = []
    for case in cases:
        cells = []
        for ctl in controllers:
            r = table[(table["case"] == case.name) & (table["controller"] == ctl.name)]
            cells.append(cell_text(r.iloc[0]) if len(r) else "-")
        lines.append(f"| {case.name} | " + " | ".join(cells) + " |")
    passed = (table["verdict"] == PASS).groupby(table["controller"]).sum()
    judged = table["verdict"].isin([PASS, FAIL]).groupby(table["controller"]).sum()
    lines.append("| **passed** | " + " | ".join(f"{int(passed.get(c.name, 0))}/{int(judged.get(c.name, 0))}"
                                              for c in controllers) + " |")
    return head + "\n".join(lines) + "\n"
