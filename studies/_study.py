"""Shared helpers of the studies: scenario variants run as one sweep, replica runs in parallel, shared measures.

Every study that runs several variants of a scenario in SUMO hands them to
:func:`run_variants`: one ``sumo-platoon sweep`` whose cases run as separate
processes, ``workers`` at a time.  A sweep folder that already holds a case
with the same inputs keeps it (the sweep's own rule), so a study run again
into the same ``--out`` only runs what is new; remove the folder after a
change of the code.  Studies on the replica (no SUMO) map their settings over
processes with :func:`in_processes`.
"""
from __future__ import annotations

import json
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import pandas as pd

from sumo_platoon.analysis.string_stability import decay_rate_fit
from sumo_platoon.experiments.sweep import case_name, run_sweep
from sumo_platoon.io.trajectories import read_trajectories

ROOT = Path(__file__).resolve().parents[1]
SCENARIO_1 = ROOT / "scenarios" / "workzone.toml"
SCENARIO_2 = ROOT / "scenarios" / "workzone_perturbed.toml"


def plain(value):
    """``value`` with numpy scalars made Python ones, inside lists and dicts too (for TOML and case names)."""
    if isinstance(value, dict):
        return {k: plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value.item() if isinstance(value, np.generic) else value


def toml_value(value) -> str:
    """A value as TOML text: numbers, booleans, strings, lists and inline tables."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(toml_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{k} = {toml_value(v)}" for k, v in value.items()) + " }"
    return repr(plain(value))


def sweep_file(scenario: Path, variants: list[dict]) -> str:
    """A sweep file: the base scenario and one ``[[cases]]`` table of dotted keys per variant."""
    text = f"scenario = {toml_value(Path(scenario).resolve().as_posix())}\n"
    for v in variants:
        text += "\n[[cases]]\n" + "".join(f"{k} = {toml_value(x)}\n" for k, x in v.items())
    return text


def run_variants(scenario: Path, variants: list[dict], out: Path, name: str = "variants",
                 workers: int | None = None) -> list[Path | None]:
    """Run every variant (dotted overrides of ``scenario``) as one case of a sweep in ``out/name``.

    Returns the variants' run folders, in order; None for a case that wrote no
    summary (its error is printed).  ``workers`` cases run at once (default:
    the machine's cores).
    """
    out = Path(out).resolve()
    out.mkdir(parents=True, exist_ok=True)
    variants = [plain(v) for v in variants]
    sweep = out / f"{name}.sweep.toml"
    sweep.write_text(sweep_file(scenario, variants), encoding="utf-8")
    frame = run_sweep(sweep, out / name, workers=workers, progress=False)
    by_case = {r["case"]: r for r in frame.to_dict("records")}
    folders = []
    for v in variants:
        rec = by_case.get(case_name(v))
        if rec is None or not (Path(rec["run_dir"]) / "summary.json").is_file():
            print(f"{name}: {v}: failed: {None if rec is None else rec['error']}", file=sys.stderr)
            folders.append(None)
        else:
            folders.append(Path(rec["run_dir"]))
    return folders


def summary_of(run_dir: Path) -> dict:
    """A run folder's summary.json."""
    return json.loads((Path(run_dir) / "summary.json").read_text(encoding="utf-8"))


def run_results(scenario: Path, variants: list[dict], out: Path, name: str = "variants",
                workers: int | None = None) -> list[tuple[dict, pd.DataFrame]]:
    """:func:`run_variants`, then every variant's (summary, trajectories); a failed variant stops the study."""
    folders = run_variants(scenario, variants, out, name, workers)
    if any(f is None for f in folders):
        raise SystemExit(f"{name}: {sum(f is None for f in folders)} of {len(folders)} variants failed")
    return [(summary_of(f), read_trajectories(f)) for f in folders]


def in_processes(function, items, workers: int | None = None) -> list:
    """``function`` of every item, each in a process of a pool of ``workers`` (default: the cores), in order."""
    with ProcessPoolExecutor(max_workers=workers or os.cpu_count() or 1) as pool:
        return list(pool.map(function, items))


def envelope_figures(traj: pd.DataFrame, rate: float = 1.0, floor: float = 1e-2) -> dict:
    """How delta_i(t) compares with delta_i(t0)*exp(-rate*(t - t0)) for every vehicle with delta_i(t0) > 0.

    ``worst_ratio``: max of delta/envelope while the envelope is above ``floor``*delta(t0);
    ``first_step``: delta(t0 + dt)/delta(t0) of the worst vehicle; ``fit_rate``: the
    exponential rate fitted to its delta from its first fall below 1/2 to its first fall
    below 1/50 of delta(t0) (before the ramp's own disturbance takes over).
    """
    t0 = traj["time"].min()
    worst = {"worst_ratio": np.nan, "worst_vehicle": None, "first_step": np.nan, "fit_rate": np.nan}
    for idx, v in traj.groupby("index"):
        v = v.sort_values("time")
        d = np.fmax(v["e1"].abs().to_numpy(), v["e2"].abs().fillna(0.0).to_numpy())
        if d[0] < 1e-6:
            continue
        t = v["time"].to_numpy() - t0
        env = d[0] * np.exp(-rate * t)
        sel = env >= floor * d[0]
        ratio = float(np.max(d[sel] / env[sel]))
        if not ratio <= worst["worst_ratio"]:
            worst = {"worst_ratio": ratio, "worst_vehicle": int(idx), "first_step": float(d[1] / d[0]),
                     "fit_rate": first_passage_rate(t, d)}
    return worst


def first_passage_rate(t, d) -> float:
    """The exponential rate fitted to ``d(t)`` from its first fall below d(0)/2 to its first fall below d(0)/50."""
    below_half = np.flatnonzero(d < 0.5 * d[0])
    below_50th = np.flatnonzero(d < 0.02 * d[0])
    if not below_half.size or not below_50th.size:
        return float("nan")
    a, b = below_half[0], below_50th[0]
    return decay_rate_fit(t[a:b + 1], d[a:b + 1], 0.0, np.inf)


def row_text(row: dict) -> str:
    """One result row as ``key=value`` words (floats to 4 significant digits)."""
    return " ".join(f"{k}={v:.4g}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items())


def write_pages(pages: dict, markdown_dir: Path | None) -> None:
    """Print each generated page (name -> Markdown text) and, with ``markdown_dir``, write it there."""
    for name, text in pages.items():
        print(f"\n{name}\n{text}")
        if markdown_dir:
            markdown_dir.mkdir(parents=True, exist_ok=True)
            (markdown_dir / name).write_text(text, encoding="utf-8")
            print(f"wrote {markdown_dir / name}")
