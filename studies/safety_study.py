"""How close to a crash: the safety table of the shipped scenarios, and string stability model by model.

    python studies/safety_study.py --out runs/safety [--markdown-dir docs/generated] [--workers 2]

- **scenarios**: ``sumo-platoon run`` of motorway_mixed, workzone_stream, a10kw_automation and the paper's
  work zone (scenarios/workzone.toml); each run's ``summary.json`` ``safety`` entry is one row.  The three with
  ``[automation]`` run twice: their automated vehicles with the vType's tau (the default), and with SUMO's tau of
  one step (``automation.cooperative_merge = true``), which every run had before issue 31's item 2.
- **strings**: ``sumo-platoon compare`` of scenarios/workzone_perturbed.toml and of scenarios/workzone.toml with
  the paper's law, ``spacing_first``, ``linear_acc`` (sumo_platoon/control/laws.py) and SUMO's ACC and CACC.
  Each model's verdict twice: as every run gives it (the peaks of |e1| and |e2| over the whole run), and on
  the perturbation's own errors: the unperturbed run's errors subtracted sample by sample, on the flat road
  before the ramp (the samples at which the vehicle is upstream of the ramp's start in both runs, v_d constant).
- **target curve**: the time gap T - L/v of a platoon on the paper's target curve, at the work zone's speeds.

- **cost**: what folding one step into the measures costs, for 100 and 1000 vehicles.

Writes ``safety-scenarios.md``, ``safety-strings.md``, ``safety-target.md`` and ``safety-cost.md`` into
``--markdown-dir``.
"""
from __future__ import annotations

import argparse
import json
import math
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

from sumo_platoon.analysis import safety as sf
from sumo_platoon.analysis.string_stability import peak_errors
from sumo_platoon.io.trajectories import read_trajectories

from _study import write_pages

ROOT = Path(__file__).resolve().parents[1]
SCENARIOS = {"motorway_mixed": "scenarios/motorway_mixed.toml", "workzone_stream": "scenarios/workzone_stream.toml",
             "a10kw_automation": "scenarios/a10kw_automation.toml", "workzone (the paper's)": "scenarios/workzone.toml"}
PERTURBED, BASELINE = "scenarios/workzone_perturbed.toml", "scenarios/workzone.toml"
LAWS = "sumo_platoon.control.laws"
MODELS = ["paper", f"{LAWS}:spacing_first", f"{LAWS}:linear_acc", "acc", "cacc"]


def sumo_platoon(*args) -> str:
    cmd = [sys.executable, "-m", "sumo_platoon", *map(str, args)]
    print("  $ " + " ".join(["sumo-platoon", *map(str, args)]), flush=True)
    proc = subprocess.run(cmd, cwd=ROOT, text=True, capture_output=True)
    if proc.returncode not in (0, 1):
        raise SystemExit(f"failed ({proc.returncode}): {' '.join(cmd)}\n{proc.stderr[-2000:]}")
    return proc.stdout


def pct(v) -> str:
    return "" if v is None else f"{100.0 * v:.2f}"


def num(v, digits) -> str:
    return "" if v is None or (isinstance(v, float) and math.isnan(v)) else f"{v:.{digits}f}"


#: The scenarios whose automated vehicles lane changers see: each runs twice, with the vType's tau (the default)
#: and with the tau of one step (``[automation] cooperative_merge``), as every run had before issue 31's item 2.
AUTOMATED = ("motorway_mixed", "workzone_stream", "a10kw_automation")
ONE_STEP = "one step (as before item 2)"


def scenario_rows(out: Path, workers: int) -> list[dict]:
    def one(item):
        name, scenario, tau = item
        run = out / "scenarios" / (name.split()[0] + ("_one_step_tau" if tau == ONE_STEP else ""))
        extra = ["--set", "automation.cooperative_merge=true"] if tau == ONE_STEP else []
        sumo_platoon("run", scenario, "--out", run, "--no-progress", "--force", *extra)
        s = json.loads((run / "summary.json").read_text(encoding="utf-8"))
        return {"scenario": name, "tau": tau, "summary": s, "run": run}

    items = [(name, scenario, tau) for name, scenario in SCENARIOS.items()
             for tau in (("the vType's", ONE_STEP) if name in AUTOMATED else ("",))]
    with ThreadPoolExecutor(max_workers=workers) as pool:
        return list(pool.map(one, items))


def scenarios_table(rows: list[dict]) -> str:
    lines = ["| scenario | automated vehicles' tau | controlled vehicles | vehicle-time [h] | collisions | time gap < 0.5 s [%] | "
             "< 0.8 s [%] | min time gap [s] | min TTC [s] | TTC 1st pct [s] | TTC < 1.5 s [veh-s] | "
             "max DRAC [m/s^2] | gap < RSS [%] | min RSS margin [m] | strings |",
             "|" + "---|" * 15]
    for r in rows:
        s, f = r["summary"], r["summary"]["safety"]
        strings = s.get("string_stability") or {}
        verdicts = ", ".join(sorted({v["verdict"] for v in strings.values()})) or "no fixed platoon"
        lines.append(f"| {r['scenario']} | {r['tau']} | {s.get('vehicles')} | {f['vehicle_time_s'] / 3600:.1f} | "
                     f"{s.get('platoon_collisions')} | {pct(f['share_time_gap_below_0_5'])} | "
                     f"{pct(f['share_time_gap_below_0_8'])} | {num(f['time_gap_min_s'], 2)} | "
                     f"{num(f['ttc_min_s'], 2)} | {num(f['ttc_p1_s'], 2)} | {num(f['time_ttc_below_s'], 1)} | "
                     f"{num(f['drac_max_mps2'], 2)} | {pct(f['share_rss_violation'])} | "
                     f"{num(f['rss_margin_min_m'], 1)} | {verdicts} |")
    lines += ["", "Each run's one-line verdict:", ""]
    lines += [f"- {r['scenario']}{' (tau of one step)' if r['tau'] == ONE_STEP else ''}: "
              f"`{r['summary']['safety']['verdict']}`" for r in rows]
    return "\n".join(lines) + "\n"


def ramp_start(run: Path) -> float:
    """Where v_d starts to fall below its starting value [m]: the last knot before the first lower one (profile.csv)."""
    p = pd.read_csv(run / "profile.csv")
    v = p["v_desired"].to_numpy()
    return float(p["x"].to_numpy()[max(int(np.argmax(v < v[0] - 1e-9)) - 1, 0)])


def model_folder(model: str) -> str:
    return model.rsplit(":", 1)[-1]


def string_rows(out: Path, reuse: bool = False) -> list[dict]:
    folders = {}
    for name, scenario in (("perturbed", PERTURBED), ("baseline", BASELINE)):
        folders[name] = out / "strings" / name
        if not (reuse and (folders[name] / "comparison.csv").is_file()):
            sumo_platoon("compare", scenario, "--out", folders[name], "--models", *MODELS, "--force", "--no-progress")
    rows = []
    for model in MODELS:
        a, b = folders["perturbed"] / model_folder(model), folders["baseline"] / model_folder(model)
        s = json.loads((a / "summary.json").read_text(encoding="utf-8"))
        in_run = next(iter((s.get("string_stability") or {}).values()), {})
        ta, tb = read_trajectories(a), read_trajectories(b)
        x0 = ramp_start(a)
        # the samples at which the vehicle is upstream of the ramp in both runs (a shifted vehicle reaches the
        # ramp earlier or later: its errors there differ by the ramp, not by the perturbation)
        p = peak_errors(ta[ta["x"] < x0], baseline=tb[tb["x"] < x0])
        own = sf.string_stability(p["peak_e2"].to_numpy(), p["peak_e1"].to_numpy())
        rows.append({"model": model_folder(model), "in_run": in_run, "own": own,
                     "peak_e2": float(np.nanmax(p["peak_e2"])), "last_e2": float(p["peak_e2"].to_numpy()[-1]),
                     "collisions": s.get("platoon_collisions")})
    return rows


def strings_table(rows: list[dict]) -> str:
    lines = ["| model | verdict, whole run | largest ratio | growth per vehicle | verdict, the perturbation's own "
             "errors before the ramp | largest ratio (spacing, speed) | growth per vehicle (spacing, speed) | "
             "largest, last peak \\|e2\\| [m] |",
             "|" + "---|" * 8]
    for r in rows:
        i, o = r["in_run"], r["own"]
        lines.append(f"| {r['model']} | {i.get('verdict', '')} | {num(i.get('max_ratio'), 3)} | "
                     f"{num(i.get('growth_spacing'), 3)} | {o.verdict} | {num(o.max_ratio_spacing, 3)}, "
                     f"{num(o.max_ratio_speed, 3)} | {num(o.growth_spacing, 3)}, {num(o.growth_speed, 3)} | "
                     f"{r['peak_e2']:.2f}, {r['last_e2']:.3f} |")
    return "\n".join(lines) + "\n"


def target_table() -> str:
    """The time gap of the target curve, T - L/v, and RSS's distance there, at the work zone's speeds."""
    from sumo_platoon.scenario.schema import SafetyTable, default

    rss = sf.RssParameters(*(float(default(SafetyTable, k)) for k in ("response_time", "accel_max", "brake_min",
                                                                        "brake_max")))
    T, L = 1.0, 5.0   # scenarios/workzone.toml
    lines = ["| v_d [m/s] | spacing T v [m] | gap T v - L [m] | time gap T - L/v [s] | d_RSS at equal speeds [m] "
             "| RSS margin [m] |", "|---|---|---|---|---|---|"]
    for v in (20.0, 15.0, 10.0):
        gap = T * v - L
        d = float(rss.distance(v, v))
        lines.append(f"| {v:g} | {T * v:g} | {gap:g} | {float(sf.time_gap(gap, v)):.2f} | {d:.1f} | {gap - d:.1f} |")
    return "\n".join(lines) + "\n"


def cost_table() -> str:
    """What SafetyAccumulator.update costs a step, for 100 and 1000 vehicles (the same vehicles every step, and
    vehicles by their rows in another order, as automated vehicles come)."""
    import timeit

    rng = np.random.default_rng(0)
    rss = sf.RssParameters(0.1, 2.6, 4.5, 9.0)
    lines = ["| vehicles | rows a slice [us/step] | rows in any order [us/step] |", "|---|---|---|"]
    for n in (100, 1000):
        gap = rng.uniform(10.0, 20.0, n)
        gap[0] = np.nan
        v = rng.uniform(19.0, 21.0, n)
        va = np.r_[np.nan, v[:-1]]
        e = rng.normal(0.0, 0.1, n)
        times = []
        for rows in (slice(0, n), rng.permutation(n)):
            acc = sf.SafetyAccumulator(n, rss, 1.5, 0.1)
            k = 2000
            times.append(min(timeit.repeat(lambda: acc.update(rows, gap, v, va, gap / v, 1.0, e, e), number=k,
                                           repeat=3)) / k * 1e6)
        lines.append(f"| {n} | {times[0]:.0f} | {times[1]:.0f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--markdown-dir", type=Path)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--reuse", action="store_true", help="read the comparisons already in --out (no new runs)")
    ap.add_argument("--only", choices=("scenarios", "strings", "target", "cost"), nargs="*")
    args = ap.parse_args(argv)
    only = set(args.only or ("scenarios", "strings", "target", "cost"))
    texts = {}
    if "cost" in only:
        texts["safety-cost.md"] = cost_table()
    if "target" in only:
        texts["safety-target.md"] = target_table()
    if "scenarios" in only:
        texts["safety-scenarios.md"] = scenarios_table(scenario_rows(args.out, args.workers))
    if "strings" in only:
        texts["safety-strings.md"] = strings_table(string_rows(args.out, args.reuse))
    write_pages(texts, args.markdown_dir)


if __name__ == "__main__":
    main()
