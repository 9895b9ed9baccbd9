#!/usr/bin/env python3
"""Regenerate every number and figure of the documentation: one command, with the date and the machine.

    python tools/docs_numbers.py                      # every part (about an hour on a shared 2-core machine)
    python tools/docs_numbers.py --only paper,compare # some parts; the others keep their files
    python tools/docs_numbers.py --list               # the parts, what they run and the files they write

Each part runs scenarios and tools of this repository (``sumo-platoon run``, ``check``, ``compare``, the
studies in ``studies/``) into ``--runs`` (default ``runs/docs``), then writes Markdown tables into
``docs/generated/`` and figures into ``docs/img/``; the pages include the tables with
``--8<-- "docs/generated/NAME.md"``.  ``docs/generated/provenance.md`` records, for every part, when and
on what machine it last ran, how long it took and the commands.  Nothing in the docs is typed by hand
from a run: change a scenario or the code, run the part again, commit what it wrote.
"""
from __future__ import annotations

import argparse
import datetime
import json
import math
import os
import platform
import resource
import shlex
import shutil
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

ROOT = Path(__file__).resolve().parents[1]

GENERATED = ROOT / "docs" / "generated"
IMG = ROOT / "docs" / "img"
S1, S2 = "scenarios/workzone.toml", "scenarios/workzone_perturbed.toml"
ROAD_SCENARIOS = ["motorway_closure", "vss_harmonization", "real_links", "real_ramp", "real_highway"]


# --- running things --------------------------------------------------------------------------------
@dataclass
class Ctx:
    """Where a part runs things and what it ran."""

    runs: Path
    workers: int | None
    commands: list
    last_output: str = ""

    def sh(self, *args, ok=(0,), capture=True) -> str:
        """Run ``python ARGS...`` in the repository; return its standard output."""
        cmd = [sys.executable, *map(str, args)]
        runs = str(self.runs.relative_to(ROOT)) if self.runs.is_relative_to(ROOT) else "RUNS"
        shown = shlex.join(["python", *map(str, args)]).replace(str(self.runs), runs).replace(str(ROOT) + "/", "")
        self.commands.append(shown)
        print(f"  $ {shown}", flush=True)
        proc = subprocess.run(cmd, cwd=ROOT, text=True, capture_output=capture)
        if proc.returncode not in ok:
            raise SystemExit(f"failed ({proc.returncode}): {shown}\n{(proc.stderr or '')[-2000:]}")
        return proc.stdout or ""

    def sumo_platoon(self, *args, ok=(0,)) -> str:
        return self.sh("-m", "sumo_platoon", *args, ok=ok)

    def run(self, scenario: str, name: str, *sets: str, ok=(0,)) -> Path:
        """``sumo-platoon run`` of a scenario into runs/NAME, with ``--set`` overrides."""
        out = self.runs / name
        shutil.rmtree(out, ignore_errors=True)
        extra = [w for s in sets for w in ("--set", s)]
        self.last_output = self.sumo_platoon("run", scenario, "--out", out, "--no-progress", *extra, ok=ok)
        return out


def write(name: str, text: str) -> None:
    GENERATED.mkdir(parents=True, exist_ok=True)
    (GENERATED / name).write_text(text.rstrip("\n") + "\n", encoding="utf-8")
    print(f"  wrote docs/generated/{name}", flush=True)


def figure(src: Path, name: str) -> None:
    IMG.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(src, IMG / name)
    print(f"  wrote docs/img/{name}", flush=True)


def md_table(df: pd.DataFrame, columns: dict) -> str:
    """A Markdown table of ``df``: column -> (header, format or None for str)."""
    lines = ["| " + " | ".join(h for h, _ in columns.values()) + " |", "|" + "---|" * len(columns)]
    for _, r in df.iterrows():
        cells = []
        for col, (_, fmt) in columns.items():
            v = r.get(col)
            if v is None or (isinstance(v, float) and math.isnan(v)):
                cells.append("")
            elif callable(fmt):
                cells.append(fmt(v))
            elif fmt == "d":
                cells.append(str(int(v)))   # iterrows makes floats of ints in a mixed row
            else:
                cells.append(format(v, fmt) if fmt else str(v))
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(lines) + "\n"


def summary(run: Path) -> dict:
    return json.loads((run / "summary.json").read_text(encoding="utf-8"))


def band(lo, hi, digits=4) -> str:
    return "" if lo is None else f"[{lo:.{digits}f}, {hi:.{digits}f}]"


def whitespace_table(output: str) -> pd.DataFrame:
    """A tool's table printed as a header line and rows of whitespace-separated values."""
    lines = [ln.split() for ln in output.strip().splitlines() if ln.strip()]
    return pd.DataFrame([ln for ln in lines[1:] if len(ln) == len(lines[0])], columns=lines[0])


def text_block(command: str, output: str) -> str:
    return f"`{command}`\n\n```text\n{output.rstrip()}\n```\n"


# --- the parts -----------------------------------------------------------------------------------
def part_paper(ctx: Ctx) -> None:
    """The paper's two scenarios: the experiment, the theorem's checks, the detectors, the figures."""
    s1 = ctx.run(S1, "paper/workzone")
    printed = ctx.last_output.replace(str(s1), "runs/workzone")
    write("workzone-run.md", f"```text\n$ sumo-platoon run {S1} --out runs/workzone\n{printed.rstrip()}\n```")
    s2 = ctx.run(S2, "paper/workzone_perturbed")
    ctx.sh("studies/paper_check.py", s1, s2, "--markdown", GENERATED / "paper-experiment.md",
           "--names", "scenario 1 (on the target curve)", "scenario 2 (vehicle 3 moved 10 m)")
    checks = []
    for scenario, run, name in ((S1, s1, "scenario 1"), (S2, s2, "scenario 2")):
        out = ctx.sumo_platoon("check", scenario, "--run", run).split("detectors against")[0]   # the detectors: below
        checks.append(f"**{name}**: " + text_block(f"sumo-platoon check {scenario} --run RUN", out))
    write("theorem-checks.md", "\n".join(checks))
    detectors_tables(s1)
    tmp = ctx.runs / "paper" / "figures"
    shutil.rmtree(tmp, ignore_errors=True)
    ctx.sumo_platoon("plot", s1, "--out", tmp)
    for src, dst in (("speed.png", "workzone-speed.png"), ("headway.png", "workzone-headway.png"),
                     ("flow_density.png", "workzone-flow-density.png")):
        figure(tmp / src, dst)
    ctx.sh("studies/string_stability.py", s2, "--baseline", s1)
    string_stability_table(s2 / "string_stability.csv")


def detectors_tables(run: Path) -> None:
    from sumo_platoon.analysis.passage import linear_ramp_headway as ramp_time_headway

    v = pd.read_csv(run / "validation.csv")
    pct = (lambda x: f"{x * 100:+.2f} %")
    write("detectors-workzone.md", md_table(v, {
        "detector": ("detector", None), "x": ("x [m]", ".1f"), "samples": ("samples", "d"),
        "flow": ("flow [veh/h]", ".1f"), "flow_target": ("target curve", ".1f"), "flow_target_err": ("error", pct),
        "flow_err": ("against 1/T", pct), "density": ("density [veh/km]", ".2f"),
        "density_target": ("target curve", ".2f"), "density_target_err": ("error", pct),
        "density_err": ("against 1/(T v_d)", pct), "checked": ("checked", None), "verdict": ("verdict", None)}))
    s = summary(run)
    M, T = s["profile_lipschitz"], s["time_headway"]
    h = ramp_time_headway(M, T)
    loop = v[v["detector"].str.startswith("e1_ramp_down")].iloc[0]
    p = pd.read_csv(run / "passages.csv")
    enter = np.sort(p[p["detector"] == f"{loop['detector']}.i"]["enter"].to_numpy())
    first = np.diff(enter[:6])
    write("ramp-headway.md", "\n".join([
        f"- ramp slope M = {M:.4g} 1/s, T = {T:g} s, M T = {M * T:.4g};",
        f"- vehicles exactly on the target curve pass a fixed place of the ramp h = -ln(1 - M T)/M = {h:.4f} s "
        f"apart (T (1 + M T/2) = {T * (1 + M * T / 2):.4f} s), a flow {3600 / h:.1f} veh/h instead of "
        f"1/T = {3600 / T:.0f} veh/h ({(T / h - 1) * 100:+.2f} %);",
        f"- measured at `{loop['detector']}` (x = {loop['x']:.1f} m): the first five headways "
        + ", ".join(f"{x:.4f}" for x in first) + " s; the whole platoon "
        f"{loop['flow']:.1f} veh/h ({loop['flow_err'] * 100:+.2f} % against 1/T)."]))


def string_stability_table(path: Path) -> None:
    t = pd.read_csv(path)
    show = t[t["index"].isin([3, 4, 5, 6, 7, 8, 9, 10, 20, 50, 100])]
    r = t.loc[t["peak_delta"] > 1e-9, "ratio"].dropna()
    worst = t.loc[t["ratio"].idxmax()]
    table = md_table(show, {"index": ("vehicle", "d"), "peak_e1": ("peak \\|e1\\| [m/s]", ".3g"),
                            "peak_e2": ("peak \\|e2\\| [m]", ".3g"), "peak_delta": ("peak delta", ".3g"),
                            "ratio": ("ratio to the vehicle ahead", ".3g")})
    write("string-stability.md", table + f"\nOver all vehicles: median ratio {r.median():.3f}, {int((r > 1).sum())} "
          f"of {len(r)} ratios above 1, the largest {worst['ratio']:.3g} at vehicle {int(worst['index'])}.")


def part_compare(ctx: Ctx) -> None:
    """SUMO's car-following models against the paper's law on the work zone."""
    from sumo_platoon.experiments.compare import markdown_table

    cases = {"compare-workzone": (S1, []), "compare-fair": (S1, ["--start", "equilibrium"]),
             "compare-perturbed": (S2, []), "compare-end800": (S1, ["--end", "800"])}
    for name, (scenario, extra) in cases.items():
        out = ctx.runs / name
        shutil.rmtree(out, ignore_errors=True)
        t0 = time.perf_counter()
        ctx.sumo_platoon("compare", scenario, "--out", out, "--step-length", "0.1", "--no-progress", *extra, ok=(0, 1))
        took = time.perf_counter() - t0
        df = pd.read_csv(out / "comparison.csv")
        if name == "compare-end800":
            keep = ["model", "fuel_g_per_km", "co2_g_per_km", "zone_travel_time_mean_s", "zone_travel_time_std_s",
                    "zone_vehicles"]
            df = df[keep]
        write(f"{name}.md", markdown_table(df) + f"\n\n*{len(df)} runs in {took:.0f} s.*")
    gaps = []
    for model_dir in sorted((ctx.runs / "compare-fair").iterdir()):
        eq = model_dir / "equilibrium.json"
        if eq.is_file():
            rec = next(iter(json.loads(eq.read_text()).values()))
            gaps.append({"model": model_dir.name} | rec)
    write("equilibrium-gaps.md", md_table(pd.DataFrame(gaps), {
        "model": ("model", None), "gap_m": ("gap [m]", ".3f"), "drift_m": ("drift over the last 30 s [m]", ".3g"),
        "settled": ("settled", lambda s: "yes" if s else "no")}))
    ctx.sumo_platoon("plot", ctx.runs / "compare-workzone")
    figure(ctx.runs / "compare-workzone" / "last_vehicle.png", "compare-last-vehicle.png")
    krauss_validation(ctx)


#: Krauss (``[controller] model = "krauss"``) checked against the paper's steady state and against its own:
#: the standstill policy with s0 = SUMO's minGap (``sumo.prepare.models``), started on its own steady state.
KRAUSS = {"paper": ['controller.model="krauss"'],
          "own": ['controller.model="krauss"', 'controller.initial_state="equilibrium"',
                  'controller.spacing_policy="standstill"', "controller.standstill_distance=2.5"]}


def krauss_validation(ctx: Ctx) -> None:
    """The detector check of the platoon driven by SUMO's Krauss model, against both predictions."""
    blocks = []
    for name, sets in KRAUSS.items():
        ctx.run(S1, f"krauss/{name}", *sets)
        table = ctx.last_output[ctx.last_output.index("detectors against"):]
        command = f"sumo-platoon run {S1} --out DIR " + " ".join(f"--set '{s}'" for s in sets)
        blocks.append(text_block(command, table))
    write("krauss-validation.md", "\n".join(blocks))


def part_plexe(ctx: Ctx) -> None:
    """Why Plexe's cc enters the work zone too fast: its speeds at the zone, on the paper's and the tutorial's road."""
    from sumo_platoon.analysis.comparison import entry_speeds, zone_from_profile
    from sumo_platoon.io.trajectories import read_trajectories

    tutorial = ctx.runs / "plexe" / "tutorial-road"
    shutil.rmtree(tutorial, ignore_errors=True)
    tutorial.mkdir(parents=True)
    ctx.sh("tests/doc_examples.py", "docs/tutorial.md", "--dir", tutorial)   # the tutorial's files, as written
    rows = []
    for road, scenario, name in (("the paper's (`workzone.toml`)", ROOT / S1, "paper-road"),
                                 ("the tutorial's", tutorial / "workzone.toml", "tutorial-compare")):
        out = ctx.runs / "plexe" / name
        shutil.rmtree(out, ignore_errors=True)
        ctx.sumo_platoon("compare", scenario, "--out", out, "--models", "paper", "cc", "--no-progress")
        knots = pd.read_csv(out / "cc" / "profile.csv")
        start, _, limit = zone_from_profile(knots["x"], knots["v_desired"])
        cc = read_trajectories(out / "cc", ["index", "time", "x", "speed"])
        inside = cc[(cc["x"] >= start) & (cc["speed"] <= limit + 0.1)].groupby("index")["x"].min() - start
        table = pd.read_csv(out / "comparison.csv").set_index("model")["zone_entry_overspeed_mps"]
        rows.append({"road": road, "approach": float(knots["v_desired"].iloc[0]), "zone": limit,
                     "entry": entry_speeds(cc, start).max(), "cc": table["cc"], "paper": table["paper"],
                     "metres": inside.max()})
    write("plexe-entry.md", md_table(pd.DataFrame(rows), {
        "road": ("road", None), "approach": ("approach limit [m/s]", "g"), "zone": ("zone limit [m/s]", "g"),
        "entry": ("cc: fastest speed at the zone's start [m/s]", ".2f"),
        "cc": ("cc: entry v - limit [m/s]", ".2f"),
        "metres": ("cc: metres into the zone until within 0.1 m/s of the limit", ".0f"),
        "paper": ("paper's law: entry v - limit [m/s]", ".2f")}))


def part_roads(ctx: Ctx) -> None:
    """The real-road scenarios: closures, speed signs, SUMO's own highway network."""
    rows = []
    for name in ROAD_SCENARIOS:
        run = ctx.run(f"scenarios/{name}.toml", f"roads/{name}", ok=(0, 1))
        s = summary(run)
        val = s.get("validation") or {}
        moves = s.get("lane_moves") or []
        rows.append({"scenario": f"`{name}`", "status": s["status"], "collisions": s["collisions"],
                     "background": s.get("background_vehicles"),
                     "band": band(s.get("headway_min"), s.get("headway_max"), 3),
                     "speed_error": s.get("max_speed_error"), "accel": s.get("max_abs_accel"),
                     "gap": s.get("min_gap"), "limit_changes": len(s.get("limit_changes") or []),
                     "moves": "; ".join(f"{m['edge']}: lane {m['from_lane']} to {m['to_lane']} at t = "
                                        f"{m['time']:.1f} s after {m['waited_steps']} steps of waiting"
                                        for m in moves if m.get("time") is not None),
                     "detectors": (f"{val.get('verdict', '')}: {val['detectors'] - len(val['failed'])} of "
                                   f"{val['detectors']} do not fail" if val else "off")})
    write("real-roads.md", md_table(pd.DataFrame(rows), {
        "scenario": ("scenario", None), "status": ("status", None), "collisions": ("collisions", "d"),
        "background": ("background vehicles", "d"), "band": ("follower headway [s]", None),
        "speed_error": ("max \\|v - v_d\\| [m/s]", ".3f"), "accel": ("max \\|u\\| [m/s^2]", ".2f"),
        "gap": ("min gap [m]", ".1f"), "limit_changes": ("limit changes", "d"), "moves": ("lane moves", None),
        "detectors": ("detector check", None)}))


def part_theory(ctx: Ctx) -> None:
    """What holds of the theorem in SUMO: the sliding rate, the standstill policy, the continuous limit."""
    out = ctx.sh("studies/sliding_rate.py", "--out", ctx.runs / "sliding")
    write("sliding-rate.md", md_table(whitespace_table(out), {
        "T_s": ("T [s]", None), "gain": ("k", None), "update": ("update", None),
        "first_step": ("first step delta(dt)/delta(0)", None), "exp(-k*dt)": ("exp(-k dt)", None),
        "fitted_rate": ("fitted rate [1/s]", None), "1/(1+T)": ("1/(1+T)", None)}))
    from sumo_platoon.analysis.string_stability import peak_errors

    run = ctx.run(S1, "theory/standstill", "platoon.vehicles=60", 'controller.spacing_policy="standstill"')
    from sumo_platoon.io.trajectories import read_trajectories

    peaks = peak_errors(read_trajectories(run), None, None).set_index("index")["peak_delta"]
    ratios = (peaks / peaks.shift(1)).iloc[2:]
    write("standstill.md", f"Peak delta = max(\\|e1\\|, \\|e2\\|) of vehicles 2, 5, 10, 30, 60: "
          + ", ".join(f"{peaks[i]:.3g}" for i in (2, 5, 10, 30, 60))
          + f"; {int((ratios > 1).sum())} of the {len(ratios)} ratios to the vehicle ahead above 1 "
          f"(median {ratios.median():.3f}).")
    columns = {"ramp_m": ("ramp [m]", None), "M_per_s": ("M [1/s]", None), "dt_s": ("dt [s]", None),
               "headway_min_s": ("headway min [s]", None), "headway_max_s": ("headway max [s]", None),
               "half_width_pct": ("half-width [% of T]", None), "max_speed_error_mps": ("max \\|v - v_d\\| [m/s]", None)}
    out = ctx.sh("studies/continuum_band.py")
    write("continuum-band.md", md_table(whitespace_table(out), {k: v for k, v in columns.items()
                                                                if k not in ("ramp_m", "M_per_s")}))
    out = ctx.sh("studies/continuum_band.py", "--steps", "0.1", "--vehicles", "30", "--ramps", "500", "1000",
                 "1500", "2000")
    write("ramp-band.md", md_table(whitespace_table(out), {k: v for k, v in columns.items() if k != "dt_s"}))


def part_studies(ctx: Ctx) -> None:
    """The controller's settings measured: step length x update x gains, realism, perturbations, laws."""
    ctx.sh("studies/discretization_study.py", "--out", ctx.runs / "disc")
    d = pd.read_csv(ctx.runs / "disc" / "discretization_study.csv")
    d["s1_band"] = [band(a, b) for a, b in zip(d["s1_headway_min"], d["s1_headway_max"])]
    write("discretization.md", md_table(d, {
        "step_s": ("dt [s]", "g"), "gain": ("k", "g"), "update": ("update", None),
        "s1_band": ("S1 headway band [s]", None), "s1_max_speed_error": ("S1 max \\|v-v_d\\| [m/s]", ".3g"),
        "s2_collisions": ("S2 contacts", "d"), "s2_worst_ratio": ("S2 worst delta/envelope", ".3g"),
        "s2_first_step": ("S2 first step", ".4f"), "exp_minus_k_dt": ("exp(-k dt)", ".4f"),
        "s2_max_abs_accel": ("S2 max \\|u\\| [m/s^2]", ".3g")}))
    ctx.sh("studies/realism_study.py", "--out", ctx.runs / "realism")
    r = pd.read_csv(ctx.runs / "realism" / "realism_study.csv")
    s1, s2 = r[r["scenario"] == "s1"].set_index("config"), r[r["scenario"] == "s2"].set_index("config")
    rows = pd.DataFrame({"config": s1.index, "band": [band(a, b) for a, b in zip(s1["headway_min"],
                                                                                  s1["headway_max"])],
                         "err": s1["max_speed_error"].to_numpy(), "gap1": s1["min_gap_m"].to_numpy(),
                         "acc2": [f"[{a:.3g}, {b:.3g}]" for a, b in zip(s2["applied_accel_min"],
                                                                         s2["applied_accel_max"])],
                         "gap2": s2["min_gap_m"].to_numpy(), "ratio": s2["worst_ratio"].to_numpy(),
                         "contacts": [f"{a} / {b}" for a, b in zip(s1["collisions"], s2["collisions"])]})
    write("realism.md", md_table(rows, {
        "config": ("configuration (each adds to the one above)", None), "band": ("S1 headway band [s]", None),
        "err": ("S1 max \\|v-v_d\\| [m/s]", ".3f"), "gap1": ("S1 min gap [m]", ".3f"),
        "acc2": ("S2 applied accel [m/s^2]", None), "gap2": ("S2 min gap [m]", ".3f"),
        "ratio": ("S2 worst ratio", ".3g"), "contacts": ("contacts S1 / S2", None)}))
    for label, extra in (("perturbation", []), ("perturbation-limits",
                                                ["--set", "actuator.max_accel=2.5", "--set", "actuator.max_decel=6.0"])):
        out = ctx.sh("studies/perturbation_sweep.py", "--out", ctx.runs / label, *extra)
        firsts = [ln for ln in out.splitlines() if ln.startswith(("dx3", "dv3", "dv2_dx3", "inside the bound"))]
        write(f"{label}.md", text_block("python studies/perturbation_sweep.py --out DIR " + " ".join(extra),
                                        "\n".join(firsts)))
    out = ctx.sh("studies/headway_search.py")
    lines = out.strip().splitlines()
    write("headway-search.md", text_block("python studies/headway_search.py", "\n".join(
        lines[:5] + [f"... ({len(lines) - 6} more settings) ..."] + lines[-1:])))


def part_delay(ctx: Ctx) -> None:
    """Delays, estimation and V2V: the delay study and the safety map (studies of issue 16)."""
    workers = ["--workers", str(ctx.workers)] if ctx.workers else []
    ctx.sh("studies/delay_study.py", "--out", ctx.runs / "delay_study", "--markdown", GENERATED / "delay-study.md",
           *workers)
    ctx.sh("studies/delay_map.py", "--out", ctx.runs / "delay_map", "--figure", IMG / "delay-map.png", "--markdown",
           GENERATED / "delay-map.md", *workers)


def part_automation(ctx: Ctx) -> None:
    """Automated vehicles in traffic: the stream, mixed traffic over shares and seeds, formation, A10KW; real
    vehicles (sensor delay, V2V with losses, actuator lag) against ideal ones in mixed traffic; the gaps lane
    changers leave them."""
    out = ctx.runs / "automation"
    shutil.rmtree(out, ignore_errors=True)   # a sweep keeps the cases it ran before, whatever the code then was
    workers = ["--workers", str(ctx.workers)] if ctx.workers else []
    ctx.sh("studies/automation_study.py", "--out", out, "--markdown-dir", GENERATED, "--figure",
           IMG / "automation-sizes.png", *workers)
    realism = ctx.runs / "traffic_realism"
    shutil.rmtree(realism, ignore_errors=True)
    ctx.sh("studies/traffic_realism.py", "--out", realism, "--markdown", GENERATED / "automation-realism.md",
           *workers)
    # the gaps lane changers leave in front of automated followers (docs/automation.md#what-other-drivers-see)
    ctx.sh("studies/lane_change_gaps.py", "--out", ctx.runs / "lane_change_gaps", "--docs", *workers)


def part_bench(ctx: Ctx) -> None:
    """Speed and scale: tools/bench (for the performance page)."""
    out = ctx.sh("tools/bench", "--json", ctx.runs / "bench.json")
    write("bench.md", text_block("python tools/bench", out))


def part_integration(ctx: Ctx) -> None:
    """A real SUMO scenario (A10KW from its .sumocfg), a rerouter's closure over six seeds, your own law."""
    from sumo_platoon.experiments.compare import markdown_table
    from sumo_platoon.io.trajectories import read_trajectories

    run = ctx.run("scenarios/a10kw_workzone.toml", "integration/a10kw")
    s = summary(run)
    closures = "; ".join(f"{c['lane']} at t = {c['time']:.1f} s ({'on' if c['replanned'] else 'not on'} the "
                         f"platoon's lanes)" for c in s.get("lane_closures") or [])
    rows = [("status, collisions", f"{s['status']}, {s['collisions']}"),
            ("background vehicles", str(s.get("background_vehicles"))),
            ("follower headway, whole run", band(s["headway_min"], s["headway_max"]) + " s"),
            ("max \\|v - v_d\\|, max \\|u\\|, min gap",
             f"{s['max_speed_error']:.3f} m/s, {s['max_abs_accel']:.2f} m/s^2, {s['min_gap']:.2f} m"),
            ("the rerouter's closure", closures or "none seen"), ("wall time", f"{s['wall_seconds']:.1f} s")]
    table = "| | |\n|---|---|\n" + "\n".join(f"| {a} | {b} |" for a, b in rows) + "\n"
    v = pd.read_csv(run / "validation.csv")
    pct = (lambda x: f"{x * 100:+.2f} %")
    write("a10kw.md", table + "\n" + md_table(v, {
        "detector": ("detector", None), "x": ("x [m]", ".0f"), "flow": ("flow [veh/h]", ".1f"),
        "flow_target_err": ("error", pct), "density": ("density [veh/km]", ".2f"),
        "density_target_err": ("error", pct), "verdict": ("verdict", None)}))
    seeds = []
    for seed in range(1, 7):
        run = ctx.run("scenarios/rerouter_closure.toml", f"integration/rerouter_seed{seed}", f"simulation.seed={seed}",
                      ok=(0, 1))
        s = summary(run)
        closure = next((c for c in s.get("lane_closures") or [] if c["closed"]), None)
        move = next((m for m in s.get("lane_moves") or [] if m.get("time") is not None), None)
        t = read_trajectories(run, ["time", "edge", "lane"]) if closure else None
        on_closed = 0 if t is None else int(((t["time"] > closure["time"]) & (t["edge"].astype(str) + "_"
                                              + t["lane"].astype(str) == closure["lane"])).sum())
        seeds.append({"seed": seed, "seen": (f"{closure['time']:.1f} s, " + ("in time" if closure["in_time"] else
                                                                            "**late**")) if closure else "no",
                      "moved": f"{move['time']:.1f} s" if move else "", "x": move and move["leader_x"],
                      "v": move and move["leader_speed"],
                      "waited": move and move["waited_steps"] * s["step_length"],
                      "closed": "nobody" if not on_closed else f"{on_closed} member-steps",
                      "collisions": s["collisions"], "band": band(s["headway_min"], s["headway_max"], 3)})
    write("rerouter-seeds.md", md_table(pd.DataFrame(seeds), {
        "seed": ("seed", "d"), "seen": ("closure seen", None), "moved": ("moved off at", None),
        "x": ("leader x [m]", ".1f"), "v": ("leader speed [m/s]", ".2f"), "waited": ("waited [s]", ".1f"),
        "closed": ("on the closed lane", None), "collisions": ("collisions", "d"),
        "band": ("follower headway [s]", None)}))
    out = ctx.runs / "integration" / "compare-law"
    shutil.rmtree(out, ignore_errors=True)
    t0 = time.perf_counter()
    ctx.sumo_platoon("compare", S2, "--out", out, "--no-progress", "--models", "paper", "krauss", "idm", "eidm",
                     "acc", "cacc", "cc", "sumo_platoon.control.laws:linear_acc", ok=(0, 1))
    df = pd.read_csv(out / "comparison.csv")
    write("compare-law.md", markdown_table(df) + f"\n\n*{len(df)} runs in {time.perf_counter() - t0:.0f} s.*")


def part_tutorial(ctx: Ctx) -> None:
    """The tutorial's commands, run as written; their outputs go under each command of the page."""
    folder = ctx.runs / "tutorial"
    shutil.rmtree(folder, ignore_errors=True)
    ctx.sh("tests/doc_examples.py", "docs/tutorial.md", "--dir", folder, "--outputs")


def part_report(ctx: Ctx) -> None:
    """The report pages of the paper's run and of the comparison: their size, their CPU time, screenshots."""
    sizes = {}
    for name, folder, part in (("run", ctx.runs / "paper" / "workzone", part_paper),
                               ("compare", ctx.runs / "compare-workzone", part_compare)):
        if not (folder / "summary.json").is_file() and not (folder / "comparison.csv").is_file():
            part(ctx)   # the folder comes from that part
        before = resource.getrusage(resource.RUSAGE_CHILDREN)
        ctx.sumo_platoon("report", folder)
        after = resource.getrusage(resource.RUSAGE_CHILDREN)
        page = folder / "report.html"
        sizes[name] = (page.stat().st_size / 1e6, after.ru_utime + after.ru_stime - before.ru_utime - before.ru_stime)
        browser = shutil.which("chromium") or shutil.which("chromium-browser")
        if browser:
            shot = ctx.runs / f"report-{name}.png"
            cmd = [browser, "--headless", "--no-sandbox", "--hide-scrollbars", f"--screenshot={shot}",
                   "--window-size=1280,2600", page.resolve().as_uri()]
            ctx.commands.append(shlex.join(["chromium", *cmd[1:-1], "file://.../report.html"]))
            subprocess.run(cmd, capture_output=True, timeout=300)
            figure(shot, f"report-{name}.png")
    (run_mb, run_cpu), (cmp_mb, cmp_cpu) = sizes["run"], sizes["compare"]
    models = len(pd.read_csv(ctx.runs / "compare-workzone" / "comparison.csv"))
    write("report-sizes.md", f"The compare page of `{S1}` with {models} models is {cmp_mb:.2f} MB and takes "
          f"{cmp_cpu:.1f} s of CPU time; the run page of scenario 1 is {run_mb:.2f} MB ({run_cpu:.1f} s).")


def part_capacity(ctx: Ctx) -> None:
    """Work-zone capacity: the calibration, the 2-to-1 and 3-to-2 studies (hours on 2 cores; finished cases
    in runs/capacity_* are kept), the issue's plain-SUMO lane drop again."""
    workers = ["--workers", str(ctx.workers or 2)]
    ctx.sh("tools/capacity_docs.py", "--run", *workers)
    ctx.sh("studies/capacity_why.py", "--out", ctx.runs / "capacity_why", "--docs", *workers)


def part_safety(ctx: Ctx) -> None:
    """Safety and string stability: the shipped scenarios' table, the target curve, the models on the perturbed
    platoon, the measures' cost (studies/safety_study.py)."""
    ctx.sh("studies/safety_study.py", "--out", ctx.runs / "safety", "--markdown-dir", GENERATED,
           "--workers", str(ctx.workers or 2))


def part_battery(ctx: Ctx) -> None:
    """The standard test battery on every controller, and why each failure happened (studies/battery_study.py)."""
    ctx.sh("studies/battery_study.py", "--out", ctx.runs / "battery", "--markdown-dir", GENERATED,
           "--workers", str(ctx.workers or 2))


def part_falsify(ctx: Ctx) -> None:
    """The falsifier on known failures (5 seeds, TPE against random), on the compensated law within the theorem's
    hypotheses (300 simulations), and its cost (studies/falsify_study.py)."""
    ctx.sh("studies/falsify_study.py", "--out", ctx.runs / "falsify", "--markdown-dir", GENERATED,
           "--workers", str(ctx.workers or 2))


def part_switching(ctx: Ctx) -> None:
    """How the law rides its switching surface |e1| = |e2|: the paper's work zone and motorway_mixed
    (tools/switching_surface.py)."""
    runs = [ctx.run(S1, "switching_workzone"), ctx.run("scenarios/motorway_mixed.toml", "switching_motorway_mixed")]
    write("switching-surface.md", ctx.sh("tools/switching_surface.py", *runs))


def part_architecture(ctx: Ctx) -> None:
    """The architecture figure, and the code's size before and after issue 21's stepper and issue 33's pipeline."""
    ctx.sh("tools/architecture_figure.py", "--out", IMG / "architecture.svg")
    ctx.sh("tools/code_size.py", "61d3183", "0c0a9a9", "210f7a3", "HEAD", "--markdown", GENERATED / "code-size.md")


#: name -> (function, the generated files it writes).
PARTS = {
    "paper": (part_paper, ["workzone-run.md", "paper-experiment.md", "theorem-checks.md", "detectors-workzone.md", "ramp-headway.md",
                           "string-stability.md", "img/workzone-*.png"]),
    "compare": (part_compare, ["compare-workzone.md", "compare-fair.md", "compare-perturbed.md",
                               "compare-end800.md", "equilibrium-gaps.md", "krauss-validation.md",
                               "img/compare-last-vehicle.png"]),
    "plexe": (part_plexe, ["plexe-entry.md"]),
    "roads": (part_roads, ["real-roads.md"]),
    "theory": (part_theory, ["sliding-rate.md", "standstill.md", "continuum-band.md", "ramp-band.md"]),
    "studies": (part_studies, ["discretization.md", "realism.md", "perturbation.md", "perturbation-limits.md",
                               "headway-search.md"]),
    "delay": (part_delay, ["delay-study.md", "delay-map.md", "img/delay-map.png"]),
    "tutorial": (part_tutorial, ["tutorial-*.md"]),
    "integration": (part_integration, ["a10kw.md", "rerouter-seeds.md", "compare-law.md"]),
    "report": (part_report, ["report-sizes.md", "img/report-run.png", "img/report-compare.png"]),
    "automation": (part_automation, ["automation-stream.md", "automation-mixed.md", "automation-formation.md",
                                     "automation-theorem.md", "automation-a10kw.md", "automation-realism.md",
                                     "lane-change-gaps.md",
                                     "img/automation-sizes.png"]),
    "bench": (part_bench, ["bench.md"]),
    "architecture": (part_architecture, ["img/architecture.svg", "code-size.md"]),
    "capacity": (part_capacity, ["capacity-*.md", "img/capacity-*.png"]),
    "safety": (part_safety, ["safety-scenarios.md", "safety-strings.md", "safety-target.md", "safety-cost.md"]),
    "battery": (part_battery, ["battery-cases.md", "battery-table.md", "battery-failures.md", "battery-cut-ins.md",
                               "battery-cost.md"]),
    "falsify": (part_falsify, ["falsify-known.md", "falsify-theorem.md", "falsify-cost.md"]),
    "switching": (part_switching, ["switching-surface.md"]),
}


# --- provenance ----------------------------------------------------------------------------------
def machine() -> str:
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    from importlib.metadata import version

    load = ", ".join(f"{x:.2f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "?"
    return (f"{cpu}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, Python "
            f"{platform.python_version()}, SUMO {version('eclipse-sumo')}, load average {load} at the start")


def git_commit() -> str:
    try:
        out = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True)
        # what this tool writes itself does not make the code uncommitted
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", ".",
                                ":!docs/generated", ":!docs/img"], cwd=ROOT, capture_output=True, text=True).stdout.strip()
        return out.stdout.strip() + (" with uncommitted changes" if dirty else "")
    except OSError:
        return "?"


def record(name: str, started: datetime.datetime, seconds: float, where: str, commands: list) -> None:
    path = GENERATED / "provenance.json"
    known = json.loads(path.read_text()) if path.is_file() else {}
    known[name] = {"date": started.strftime("%Y-%m-%d %H:%M UTC"), "seconds": round(seconds), "machine": where,
                   "commit": git_commit(), "commands": commands, "files": PARTS[name][1]}
    path.write_text(json.dumps(known, indent=2) + "\n")
    render_provenance(known)


def render_provenance(known: dict) -> None:
    """Write provenance.md from the records of provenance.json."""
    lines = ["| part | files | last run | took | code | machine |", "|---|---|---|---|---|---|"]
    for part in PARTS:
        if part in known:
            k = known[part]
            lines.append(f"| `{part}` | {', '.join(k['files'])} | {k['date']} | {k['seconds']} s | {k['commit']} | "
                         f"{k['machine']} |")
    lines += ["", "Commands of each part, in order:", ""]
    for part in PARTS:
        if part in known:
            lines.append(f"- `{part}`: " + "; ".join(f"`{c}`" for c in known[part]["commands"]))
    write("provenance.md", "\n".join(lines))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", help="comma-separated parts (default: all): " + ", ".join(PARTS))
    ap.add_argument("--runs", type=Path, default=ROOT / "runs" / "docs", help="where the runs go (default runs/docs)")
    ap.add_argument("--workers", type=int, help="parallel cases for the sweeps of the delay and automation parts")
    ap.add_argument("--list", action="store_true", help="list the parts and exit")
    args = ap.parse_args(argv)
    if args.list:
        for name, (fn, files) in PARTS.items():
            print(f"{name:<13} {fn.__doc__.strip()}\n{'':<13} writes {', '.join(files)}")
        return 0
    names = args.only.split(",") if args.only else list(PARTS)
    unknown = [n for n in names if n not in PARTS]
    if unknown:
        ap.error(f"unknown part(s) {', '.join(unknown)}; known: {', '.join(PARTS)}")
    args.runs.mkdir(parents=True, exist_ok=True)
    for name in names:
        print(f"== {name}: {PARTS[name][0].__doc__.strip()}", flush=True)
        started, t0, where = datetime.datetime.now(datetime.timezone.utc), time.perf_counter(), machine()
        ctx = Ctx(args.runs, args.workers, [])
        PARTS[name][0](ctx)
        record(name, started, time.perf_counter() - t0, where, ctx.commands)
    return 0


if __name__ == "__main__":
    sys.exit(main())
