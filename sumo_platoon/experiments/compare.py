"""Head-to-head: one scenario driven by the paper's law and by SUMO's own models.

``sumo-platoon compare SCENARIO --out DIR [--models ...]`` runs the scenario
once per model (``[controller] model`` overridden), each run in its own
process because libsumo allows one simulation per process
(:mod:`sumo_platoon.sumo.process.child`), into ``DIR/<model>/``; then measures every
run with the same pure functions of :mod:`sumo_platoon.analysis.comparison`
and writes ``DIR/comparison.csv`` and ``DIR/comparison.md``.  A model whose run fails still gets its row, with the
status and the reason.

SUMO's emission device is on in these runs (``tripinfo.xml`` carries each
vehicle's fuel and CO2 over the distance it drove); the emission class is
:data:`sumo_platoon.sumo.prepare.models.EMISSION_CLASS` for every model.
"""
from __future__ import annotations

import math
import tempfile
import time as wallclock
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pandas as pd

from ..analysis import comparison as cm
from ..analysis.safety import group_totals
from ..io.summary import Summary, read_summary, write_summary
from ..io.files import write_csv, write_text
from ..io.interrupts import SignalNote, as_interrupted, signals_raise
from ..io.transaction import FolderTransaction
from ..io.trajectories import read_trajectories
from ..scenario import Scenario, ScenarioError, load_scenario
from ..sumo.process.child import ChildProcesses, run_child
from ..sumo.readouts.detectors import LAYOUT_FILE, run_scenario_of
from ..sumo.prepare.models import ALL_MODELS, EMISSION_CLASS

#: comparison.csv columns: (name, header in comparison.md, digits, meaning with unit).
COLUMNS = [
    ("model", "model", None, "[controller] model, or the function of [controller] law"),
    ("platoon", "platoon", None, "the platoon's id (one row per platoon)"),
    ("status", "status", None, "run status (completed, failed, interrupted; the cause says why)"),
    ("collisions", "collisions", 0, "distinct colliding pairs SUMO reported"),
    ("headway_min_s", "h min [s]", 3, "smallest follower time headway (x_ahead - x)/v"),
    ("headway_max_s", "h max [s]", 3, "largest follower time headway"),
    ("ttc_min_s", "TTC min [s]", 1, "smallest time-to-collision gap/(v - v_ahead) while closing in"),
    ("speed_error_rms_mps", "RMS abs(v-v_d) [m/s]", 3, "RMS of |v - v_d(x)|, every vehicle and step"),
    ("speed_error_max_mps", "max abs(v-v_d) [m/s]", 3, "largest |v - v_d(x)|"),
    ("zone_entry_overspeed_mps", "entry v - limit [m/s]", 3,
     "largest speed on entering the zone minus the zone limit (> 0: too fast)"),
    ("decel_max_mps2", "max decel [m/s^2]", 3, "largest deceleration, from speed differences"),
    ("jerk_max_mps3", "max abs(jerk) [m/s^3]", 2, "largest |jerk|, from speed differences"),
    ("zone_travel_time_mean_s", "zone time mean [s]", 2, "travel time through the zone, mean over vehicles"),
    ("zone_travel_time_std_s", "zone time std [s]", 3, "its standard deviation (population), travel-time reliability"),
    ("zone_vehicles", "n in zone", 0, "vehicles that crossed the whole zone (those the two columns above use)"),
    ("zone_flow_veh_h", "zone flow [veh/h]", 0,
     "flow measured by the induction loop(s) inside the zone (validation.csv, else detectors.csv); "
     "empty without detectors or when the platoon has not passed them"),
    ("target_flow_veh_h", "1/T [veh/h]", 0, "the paper's steady-state flow 1/T"),
    ("string_stability_ratio", "string ratio", 3,
     "max delta of the last vehicle / max delta of vehicle 3, delta = max(|e1|, |e2|); only for the paper's "
     "law in a scenario with perturbations (empty otherwise: see the note below the table)"),
    ("share_time_gap_below_0_8", "gap/v<0.8s [%]", 2,
     "share of the platoon's vehicle-time with the time gap gap/v below 0.8 s (ISO 15622), to whatever is ahead "
     "(docs/safety.md)"),
    ("ttc_below_s", "TTC<thr [veh-s]", 1, "vehicle-seconds with the time to collision below [safety] ttc_threshold"),
    ("drac_max_mps2", "max DRAC [m/s^2]", 2, "largest deceleration rate to avoid a crash"),
    ("share_rss_violation", "gap<RSS [%]", 2, "share of vehicle-time with the gap below RSS's safe distance"),
    ("rss_margin_min_m", "RSS margin [m]", 2, "smallest gap - d_RSS (negative: below it)"),
    ("string_verdict", "string", None, "string stable, string unstable or no disturbance (docs/safety.md)"),
    ("string_max_ratio", "string max ratio", 3,
     "largest ratio of consecutive members' peaks of |e2| and |e1| above the noise floor"),
    ("string_growth", "growth/veh", 3, "fitted factor per vehicle of the peaks of |e2| (log-linear)"),
    ("fuel_g_per_km", "fuel [g/km]", 1, f"fuel per vehicle-km, SUMO emission device, {EMISSION_CLASS}"),
    ("co2_g_per_km", "CO2 [g/km]", 1, f"CO2 per vehicle-km, SUMO emission device, {EMISSION_CLASS}"),
    ("cause", "cause", None, "why the run stopped early or failed"),
]
COLUMN_NAMES = [c[0] for c in COLUMNS]


#: The hooks of every model's run: SUMO's detectors and its emission device.
COMPARE_HOOKS = ["detectors", "emissions"]


def is_law(model: str) -> bool:
    """A comparison entry that names a user's law (``package.module:function``), not a model."""
    return ":" in model


def model_overrides(model: str) -> dict:
    """The scenario overrides that make ``model`` drive: one of SUMO's models, the paper's law, or a user's law."""
    # the paper's law (and a user's) decides every step from its own start: a SUMO model's action step and
    # equilibrium start are left out of its run (None: the key omitted)
    paper = {"controller.model": "paper", "controller.action_step_length": None, "controller.initial_state": None}
    if is_law(model):
        return paper | {"controller.law": model}
    if model == "paper":
        return paper | {"controller.law": None}   # None: the paper's own law
    return {"controller.model": model, "controller.law": None}


def run_folder_name(model: str) -> str:
    """The folder of one entry under the comparison folder: the model, or the law's function name."""
    return model.rsplit(":", 1)[-1] if is_law(model) else model


def run_model(scenario: Path, model: str, run_dir: Path, overrides: dict | None = None,
              children: ChildProcesses | None = None) -> list[dict]:
    """Run one model in its own process and return its comparison rows, one per platoon."""
    spec = {"scenario": str(scenario), "overrides": dict(overrides or {}) | model_overrides(model),
            "out_dir": str(run_dir), "hooks": COMPARE_HOOKS}
    t0 = wallclock.perf_counter()
    with tempfile.TemporaryDirectory(prefix="sumo_platoon_compare_") as tmp:
        result = run_child(spec, Path(tmp) / "spec.json", children)
    wall = wallclock.perf_counter() - t0
    rows = rows_of_run(model, run_dir, result.get("error") or f"the run's process ended with exit code "
                                                              f"{result.get('exit')} and wrote no summary.json")
    return [row | {"wall_s": wall} for row in rows]


def rows_of_run(model: str, run_dir: Path, missing: str) -> list[dict]:
    """The comparison rows of a model's run folder (``missing``: the cause when there is none)."""
    summary_path = run_dir / "summary.json"
    if not summary_path.is_file():
        return [failed_row(model, missing)]
    summary = read_summary(summary_path)
    try:
        return model_rows(model, run_dir, summary)
    except Exception as exc:  # a run that wrote nothing usable still gets a row
        return [failed_row(model, f"metrics failed: {type(exc).__name__}: {exc}")]


def failed_row(model: str, reason: str, status: str = "failed") -> dict:
    row = {c: math.nan for c in COLUMN_NAMES}
    row.update(model=model, status=status, cause=reason)
    return row


def emission_totals(tripinfo: Path, prefix: str = "") -> dict:
    """Sum of fuel [mg], CO2 [mg] and distance driven [m] over the trips in a tripinfo file.

    ``prefix`` keeps the vehicles whose id starts with it (one platoon's ``<id>.``; background
    traffic is left out then).
    """
    fuel = co2 = dist = 0.0
    n = 0
    for _, el in ET.iterparse(tripinfo):
        if el.tag != "tripinfo":
            continue
        em = el.find("emissions")
        if em is not None and el.get("id", "").startswith(prefix):
            fuel += float(em.get("fuel_abs", "nan"))
            co2 += float(em.get("CO2_abs", "nan"))
            dist += float(el.get("routeLength", "nan"))
            n += 1
        el.clear()
    return {"fuel_mg": fuel, "co2_mg": co2, "distance_m": dist, "trips": n}


def model_rows(model: str, run_dir: Path, summary: Summary) -> list[dict]:
    """Every comparison metric of one finished run folder, one row per platoon."""
    sc = run_scenario_of(run_dir)
    traj = read_trajectories(run_dir)
    knots = platoon_profiles(run_dir)
    validation = next((pd.read_csv(run_dir / n) for n in ("validation.csv", "detectors.csv")
                       if (run_dir / n).is_file()), None)   # the passage-based flow first, SUMO's intervals else
    tripinfo = run_dir / "tripinfo.xml"
    several = len(sc.platoons) > 1
    vehicles = pd.read_csv(run_dir / "vehicles.csv")
    rows = []
    for pl in sc.platoons:
        mine = traj[traj["vehicle"].str.startswith(pl.id + ".")] if several else traj
        emissions = emission_totals(tripinfo, prefix=pl.id + ".") if tripinfo.is_file() else None
        rows.append(platoon_row(model, pl, mine, knots.get(pl.id, knots[None]), summary,
                                _platoon_table(validation, pl.id), emissions,
                                string_ratio_applies(model, sc))
                    | safety_row(_platoon_table(vehicles, pl.id), (summary.string_stability or {}).get(pl.id)))
    return rows


def safety_row(vehicles: pd.DataFrame, string: dict | None) -> dict:
    """A platoon's safety columns from its rows of ``vehicles.csv`` and its string stability (summary.json);
    NaN for a run folder written before them."""
    if "share_time_gap_below_0_8" not in vehicles.columns:
        return {}
    g = group_totals(vehicles, vehicles["steps"])
    string = string or {}

    def pct(share):
        return 100.0 * share

    return {"share_time_gap_below_0_8": pct(g["share_time_gap_below_0_8"]), "ttc_below_s": g["time_ttc_below_s"],
            "drac_max_mps2": g["drac_max_mps2"], "share_rss_violation": pct(g["share_rss_violation"]),
            "rss_margin_min_m": g["rss_margin_min_m"], "string_verdict": string.get("verdict") or "",
            "string_max_ratio": _number(string.get("max_ratio")),
            "string_growth": _number(string.get("growth_spacing"))}


def _number(v) -> float:
    return math.nan if v is None else float(v)


def platoon_profiles(run_dir: Path) -> dict:
    """Each platoon's initial v_d knots (``detectors.json``), and under None the run's ``profile.csv``."""
    import json

    profile = pd.read_csv(run_dir / "profile.csv")
    out = {None: (profile["x"].to_numpy(), profile["v_desired"].to_numpy())}
    layout = run_dir / LAYOUT_FILE
    if layout.is_file():
        for pl in json.loads(layout.read_text(encoding="utf-8")).get("platoons") or []:
            out[pl["id"]] = (np.asarray(pl["knots_x"], dtype=float), np.asarray(pl["knots_v"], dtype=float))
    return out


def _platoon_table(table: pd.DataFrame | None, platoon: str):
    """The rows of a detector table about one platoon (a table without a platoon column is about the first)."""
    if table is None or "platoon" not in table.columns:
        return table
    return table[table["platoon"] == platoon]


def platoon_row(model: str, pl, traj: pd.DataFrame, knots, summary: Summary, detectors, emissions,
                string_ratio: bool) -> dict:
    """The comparison metrics of one platoon's trajectories."""
    zone_start, zone_end, zone_limit = cm.zone_from_profile(*knots)
    h_min, h_max = cm.follower_headway_band(traj)
    rms, e_max = cm.speed_error_rms_max(traj)
    decel, jerk = cm.max_deceleration_and_jerk(traj)
    tt = cm.zone_travel_times(traj, zone_start, zone_end)
    flow = cm.zone_flow_from_detectors(detectors, zone_start, zone_end) if detectors is not None else math.nan
    fuel = co2 = math.nan
    if emissions is not None:
        fuel = cm.per_vehicle_km(emissions["fuel_mg"], emissions["distance_m"])
        co2 = cm.per_vehicle_km(emissions["co2_mg"], emissions["distance_m"])
    return {
        "model": model, "platoon": pl.id, "status": summary.status, "collisions": summary.collisions,
        "headway_min_s": h_min, "headway_max_s": h_max, "ttc_min_s": cm.min_time_to_collision(traj),
        "speed_error_rms_mps": rms, "speed_error_max_mps": e_max,
        "zone_entry_overspeed_mps": cm.worst_entry_overspeed(traj, zone_start, zone_limit),
        "decel_max_mps2": decel, "jerk_max_mps3": jerk,
        "zone_travel_time_mean_s": float(tt.mean()) if len(tt) else math.nan,
        "zone_travel_time_std_s": float(tt.std(ddof=0)) if len(tt) else math.nan,
        "zone_vehicles": int(len(tt)), "zone_flow_veh_h": flow, "target_flow_veh_h": 3600.0 / pl.time_headway,
        "string_stability_ratio": cm.string_stability_ratio(traj) if string_ratio else math.nan,
        "fuel_g_per_km": fuel, "co2_g_per_km": co2, "cause": summary.cause or "",
    }


def has_perturbations(sc: Scenario) -> bool:
    """Whether any platoon of the scenario starts with a perturbation."""
    return any(pl.perturbations for pl in sc.platoons)


def string_ratio_applies(model: str, sc: Scenario) -> bool:
    """The string ratio measures how a disturbance spreads along the paper's errors e1, e2.

    It means something only for the paper's law (SUMO's models are not on the
    paper's target curve, so delta measures their steady offset from it, not a
    disturbance) and only when the scenario has a disturbance (without one,
    delta is the ramp's own small error).
    """
    return (model == "paper" or is_law(model)) and has_perturbations(sc)


def _cell(value, digits) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    if digits is None:
        return str(value).replace("|", "/").replace("\n", " ")
    if isinstance(value, float) and math.isinf(value):
        return "inf"
    text = f"{float(value):.{digits}f}"
    return text.lstrip("-") if float(text) == 0 else text   # a rounded zero has no sign


#: The columns of compare's terminal table: (column, header, unit); the whole table is comparison.md.
TERMINAL_COLUMNS = [
    ("model", "model", ""), ("status", "status", ""), ("collisions", "collisions", ""),
    ("headway_min_s", "h min", "[s]"), ("headway_max_s", "h max", "[s]"),
    ("speed_error_max_mps", "max|e1|", "[m/s]"), ("zone_entry_overspeed_mps", "entry-limit", "[m/s]"),
    ("decel_max_mps2", "decel", "[m/s^2]"), ("zone_flow_veh_h", "zone flow", "[veh/h]"),
    ("share_time_gap_below_0_8", "<0.8s", "[%]"), ("string_verdict", "string", ""),
]


def terminal_table(df: pd.DataFrame) -> str:
    """The comparison's main columns, aligned for a terminal (under 100 columns); failed runs' causes below."""
    digits = {c[0]: c[2] for c in COLUMNS}
    cols = [c for c in TERMINAL_COLUMNS if c[0] in df.columns]
    if "platoon" in df.columns and df["platoon"].nunique() > 1:
        cols.insert(1, ("platoon", "platoon", ""))
    cells = [[run_folder_name(str(r["model"])) if name == "model" else _short(r[name], digits[name])
              for name, _, _ in cols] for _, r in df.iterrows()]
    head = [[h for _, h, _ in cols], [u for _, _, u in cols]]
    widths = [max(len(row[j]) for row in head + cells) for j in range(len(cols))]

    def line(row):
        return "  ".join(c.ljust(w) if j < 2 else c.rjust(w) for j, (c, w) in enumerate(zip(row, widths))).rstrip()

    lines = [line(r) for r in head + cells]
    lines.append("max|e1|: the largest |v - v_d(x)|; entry-limit: the speed entering the zone minus its limit")
    if any(c[0] == "share_time_gap_below_0_8" for c in cols):
        lines.append("<0.8s: the vehicle-time with the time gap gap/v below 0.8 s; string: docs/safety.md")
    lines += [f"  {run_folder_name(str(r['model']))}: {r['cause']}" for _, r in df.iterrows()
              if isinstance(r.get("cause"), str) and r["cause"]]
    return "\n".join(lines)


def _short(value, digits) -> str:
    """A cell of the terminal table: the column's digits, none from 1000 on."""
    if isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value) and abs(value) >= 1000:
        digits = 0
    return _cell(value, digits) or "-"


def markdown_table(df: pd.DataFrame) -> str:
    """comparison.csv as a Markdown table (one row per model)."""
    one_platoon = "platoon" in df.columns and df["platoon"].nunique() <= 1
    cols = [c for c in COLUMNS if c[0] in df.columns and not (one_platoon and c[0] == "platoon")]
    lines = ["| " + " | ".join(c[1] for c in cols) + " |", "|" + "---|" * len(cols)]
    for _, r in df.iterrows():
        lines.append("| " + " | ".join(_cell(r[c[0]], c[2]) for c in cols) + " |")
    return "\n".join(lines)


def compare(scenario: Path, out_dir: Path, models=None, overrides: dict | None = None,
            log=print, force: bool = False) -> pd.DataFrame:
    """Run every model on ``scenario`` and write comparison.csv and comparison.md under ``out_dir``.

    The comparison folder is a transaction like a run folder
    (:class:`~sumo_platoon.io.transaction.FolderTransaction`, marker
    ``comparison.csv``): an existing one is replaced whole only with
    ``force``.  On SIGINT or SIGTERM the running model's process ends as
    interrupted, the models not run get a row saying so, and the tables are
    written.
    """
    # the start (--start) acts on SUMO's models only: a base scenario of the paper's law takes it too
    overrides = dict(overrides or {})
    base = {k: v for k, v in overrides.items() if k != "controller.initial_state"}
    start = overrides.get("controller.initial_state")
    sc = load_scenario(scenario, base)  # a scenario mistake is reported once, before any run
    models = list(models or (ALL_MODELS + ([sc.controller.law] if sc.controller.law else [])))
    check_models(models, scenario)
    if start is not None:   # and the start's, with each model
        for m in models:
            load_scenario(scenario, overrides | model_overrides(m))
    folder = FolderTransaction(out_dir, force=force, marker="comparison.csv", what="comparison folder")
    staging = folder.begin()
    try:
        rows = _run_models(Path(scenario), models, staging, overrides, log)
        with SignalNote():
            df = pd.DataFrame(rows)
            for c in COLUMN_NAMES + ["wall_s"]:
                if c not in df.columns:
                    df[c] = np.nan
            df = df[COLUMN_NAMES + ["wall_s"]]
            write_csv(staging / "comparison.csv", df)
            write_text(staging / "comparison.md", comparison_markdown(df, sc, start))
            folder.commit()
    finally:
        folder.release()
    return df


def _run_models(scenario: Path, models: list[str], out_dir: Path, overrides, log) -> list[dict]:
    """The rows of every model; after a signal the models not run get a row saying so."""
    children = ChildProcesses()
    rows: list[dict] = []
    done = 0
    try:
        with signals_raise():
            for m in models:
                log(f"[{m}] running ...")
                mine = run_model(scenario, m, out_dir / run_folder_name(m), overrides, children)
                row = mine[0]
                log(f"[{m}] {row['status']}" + (f": {row['cause']}" if row.get("cause") else "")
                    + (f" ({row['wall_s']:.1f} s)" if "wall_s" in row else ""))
                rows += mine
                done += 1
    except KeyboardInterrupt as exc:
        stop = as_interrupted(exc)
        with SignalNote():
            children.terminate()   # the running model writes its run folder as interrupted
            for k, m in enumerate(models[done:]):
                run_dir = out_dir / run_folder_name(m)
                if k == 0 and not (run_dir / "summary.json").is_file():   # stopped before its run began
                    rows.append(interrupted_run_folder(run_dir, m, stop))
                elif (run_dir / "summary.json").is_file():
                    rows += rows_of_run(m, run_dir, "")
                else:
                    rows.append(failed_row(m, f"not run: the comparison was {stop.describe()}", "interrupted"))
            log(f"comparison {stop.describe()}")
    return rows


def interrupted_run_folder(run_dir: Path, model: str, stop) -> dict:
    """The run folder of a model whose process was stopped before its run began (it has a summary.json all the
    same, as every model that started); its comparison row."""
    cause = f"{stop.describe()} before the model's run began"
    Path(run_dir).mkdir(parents=True, exist_ok=True)
    write_summary(Path(run_dir) / "summary.json", Summary(status="interrupted", reason=stop.reason, phase="prepare",
                                                          cause=cause, steps=0))
    return failed_row(model, cause, "interrupted")


def check_models(models: list[str], scenario: Path) -> None:
    """Every entry is one of :data:`ALL_MODELS` or an importable law ``package.module:function``."""
    problems = []
    unknown = [m for m in models if not is_law(m) and m not in ALL_MODELS]
    if unknown:
        problems.append(f"--models: unknown model(s) {', '.join(unknown)}; allowed: {', '.join(ALL_MODELS)}, "
                        "or a law as package.module:function")
    for m in models:
        if is_law(m):
            try:
                load_scenario(scenario, model_overrides(m))
            except ScenarioError as exc:
                problems += [f"--models {m}: {p}" for p in exc.problems]
    names = [run_folder_name(m) for m in models]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        problems.append(f"--models: two entries would share the run folder {', '.join(twice)}")
    if problems:
        raise ScenarioError(problems)


def comparison_markdown(df: pd.DataFrame, sc: Scenario, start: str | None = None) -> str:
    """comparison.md: what was run, the table, and what each column means; ``start`` the initial state asked for
    (None: the scenario's own)."""
    pl, sim = sc.platoon, sc.simulation
    no_detectors = df["zone_flow_veh_h"].isna().all()
    lines = [
        f"# Comparison: {Path(sc.source).name}",
        "",
        f"{pl.vehicles} vehicles, T = {pl.time_headway:g} s, step {sim.step_length:g} s, "
        f"{sim.end:g} s simulated; SUMO models have tau = T and follow the lane limits as a step; "
        f"emission class {EMISSION_CLASS}.",
        "",
        markdown_table(df),
        "",
        "Columns:",
        "",
    ]
    lines += [f"- `{name}` ({header}): {doc}" for name, header, _, doc in COLUMNS]
    laws = [m for m in df["model"].unique() if isinstance(m, str) and is_law(m)]
    if laws:
        lines += ["", "Laws: " + ", ".join(f"`{m}`" for m in laws) + " drive the platoon through the same "
                  "controller as the paper's law (`[controller] law`), with its own switch and gains; v_d(x) is "
                  "the same ramp."]
    lines += ["", "String ratio: " + (
        "only the paper's law has one: SUMO's models are not on the paper's target curve, so their "
        "delta = max(|e1|, |e2|) is their steady offset from it, not a disturbance."
        if has_perturbations(sc) else
        "empty, the scenario has no perturbation (without one, delta is the ramp's own error, not a "
        "disturbance travelling down the platoon); SUMO's models never get one (they are not on the "
        "paper's target curve).")]
    start = start or sc.controller.initial_state
    lines += ["", "Initial state: " + (
        "shared, every model starts from the scenario's initial state (the paper's target curve unless "
        "`speed` is given); a SUMO model starts out of its own equilibrium."
        if start == "shared" else
        "equilibrium, the paper's law starts from the scenario's initial state, each SUMO model on its own "
        "steady-state gap at the same speed (measured by a two-vehicle SUMO run, `<model>/equilibrium.json`).")]
    if no_detectors:
        lines += ["", "Zone flow is empty: no run measured a flow inside the zone (detectors off, "
                      "or the platoon did not pass the zone's loop before the end)."]
    return "\n".join(lines) + "\n"
