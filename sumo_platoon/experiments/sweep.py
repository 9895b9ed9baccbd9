"""Parameter sweeps: many runs of one base scenario, locally or on a Dask cluster.

A sweep file (TOML) names a base scenario and the cases to run as overrides
of its dotted keys::

    scenario = "workzone.toml"           # relative to the sweep file

    [set]                                # applied to every case
    simulation.end = 200.0

    [grid]                               # every combination of these
    platoon.time_headway = [0.8, 1.0, 1.2]
    profile.ramp_length = [300.0, 500.0]

    [[cases]]                            # and/or listed cases (each one combined with every grid point)
    platoon.perturbations = [{ vehicle = 3, dx = 10.0 }]

Each case runs in its own Python process (one libsumo per process,
:mod:`sumo_platoon.sumo.child`) and writes its run folder
``DIR/cases/<case>/``; a case's identity is a hash of
its overrides, so re-running the same sweep skips the cases already done
and retries those that failed.  The results gather into ``DIR/sweep.csv``
and ``DIR/sweep.parquet``: one row per case with its parameters (the dotted
keys as columns) and its summary metrics.  A case that fails is recorded
with its error and does not stop the others.

Locally the cases run ``--workers`` at a time (default: the machine's cores);
``--scheduler ADDRESS`` sends exactly the same case function to a
``dask.distributed`` cluster instead.
"""
from __future__ import annotations

import hashlib
import itertools
import json
import os
import time as wallclock
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from ..io.files import parquet_available, write_csv, write_json
from ..io.progress import Progress
from ..scenario import ScenarioError, load_scenario, read_toml
from ..sumo.child import run_child

#: Run statuses that count as a finished case (not retried on a re-run).
FINISHED = ("completed", "collision")
#: Summary entries copied into ``sweep.parquet`` (``last_vehicle`` is flattened).
METRICS = ("status", "cause", "vehicles", "steps", "time_end", "collisions", "headway_min", "headway_max",
           "max_speed_error", "max_abs_accel", "min_gap", "profile_lipschitz", "wall_seconds", "step_seconds")
SWEEP_KEYS = ("scenario", "set", "grid", "cases")


@dataclass(frozen=True)
class Case:
    """One run of a sweep: the base scenario with ``overrides`` (dotted key -> value)."""

    index: int
    name: str
    scenario: str
    overrides: dict
    out_dir: str

    def spec(self) -> dict:
        return {"index": self.index, "case": self.name, "scenario": self.scenario,
                "overrides": self.overrides, "out_dir": self.out_dir}


def _flatten(table: dict, prefix: str = "") -> dict:
    """``{"platoon": {"time_headway": 1}}`` -> ``{"platoon.time_headway": 1}``."""
    out = {}
    for k, v in table.items():
        key = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(_flatten(v, key + "."))
        else:
            out[key] = v
    return out


def case_name(overrides: dict) -> str:
    """A short stable name from the overrides (their order does not matter)."""
    text = json.dumps(overrides, sort_keys=True, default=str)
    return "case-" + hashlib.sha1(text.encode()).hexdigest()[:10]


def load_sweep(path: str | Path, out_dir: str | Path) -> list[Case]:
    """Read a sweep file and expand it into cases; user mistakes raise :class:`ScenarioError`."""
    path = Path(path)
    raw = read_toml(path, "sweep")
    problems = [f"{path}: {k}: unknown key (allowed: {', '.join(SWEEP_KEYS)})" for k in raw if k not in SWEEP_KEYS]
    base = raw.get("scenario")
    if not isinstance(base, str):
        problems.append(f"{path}: scenario: required: the base scenario file (a string, relative to the sweep file)")
    fixed = raw.get("set", {})
    grid = raw.get("grid", {})
    listed = raw.get("cases", [{}])
    if not isinstance(fixed, dict):
        problems.append(f"{path}: [set]: must be a table of dotted keys")
        fixed = {}
    if not isinstance(grid, dict):
        problems.append(f"{path}: [grid]: must be a table of dotted keys, each a list of values")
        grid = {}
    if not isinstance(listed, list) or not all(isinstance(c, dict) for c in listed):
        problems.append(f"{path}: [[cases]]: must be an array of tables of dotted keys")
        listed = [{}]
    fixed, grid = _flatten(fixed), _flatten(grid)
    for key, values in grid.items():
        if not isinstance(values, list) or not values:
            problems.append(f"{path}: [grid].{key}: must be a non-empty list of values, got {values!r}")
    if problems:
        raise ScenarioError(problems)
    base_path = (path.parent / base).resolve()
    load_scenario(base_path, fixed)  # a broken base scenario stops the sweep before anything runs

    out_dir = Path(out_dir).resolve()
    keys = list(grid)
    cases, seen = [], set()
    for point in itertools.product(*(grid[k] for k in keys)):
        for extra in listed or [{}]:
            overrides = fixed | dict(zip(keys, point)) | _flatten(extra)
            name = case_name(overrides)
            if name in seen:
                continue
            seen.add(name)
            cases.append(Case(len(cases), name, str(base_path), overrides, str(out_dir / "cases" / name)))
    return cases


# --- one case ----------------------------------------------------------------
def run_case(spec: dict) -> dict:
    """Run one case in a fresh Python process and return its record.

    This is the function a process pool or a Dask worker executes: it needs
    only the package and the scenario files at the same paths.  It never
    raises: a failure becomes a record with ``status = "error"`` and the
    error's text.  The record is also kept as the case's ``record.json``.
    """
    out = Path(spec["out_dir"])
    out.mkdir(parents=True, exist_ok=True)
    record_path = out / "record.json"
    if record_path.exists():
        record_path.unlink()
    t0 = wallclock.perf_counter()
    result = run_child(spec, out / "case.json")   # the case spec holds what the child reads
    summary = {}
    if result["status"] not in ("error", "scenario_error"):
        try:
            summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            summary = {}
    if summary:
        error = "" if summary["status"] in FINISHED else summary.get("cause", summary["status"])
        record = _record(spec, summary, error)
    else:
        record = _record(spec, {"status": "error"}, result.get("error") or "the case wrote no summary.json")
    record["case_seconds"] = wallclock.perf_counter() - t0
    write_json(record_path, record)
    return record


def _record(spec: dict, summary: dict, error: str = "") -> dict:
    rec = {"index": spec["index"], "case": spec["case"], "run_dir": spec["out_dir"], "error": error}
    rec["params"] = spec["overrides"]
    rec["metrics"] = {k: summary.get(k) for k in METRICS if k in summary}
    for k, v in (summary.get("last_vehicle") or {}).items():
        rec["metrics"][f"last_vehicle.{k}"] = v
    rec["status"] = summary.get("status", "error")
    return rec


def finished_record(case: Case) -> dict | None:
    """The stored record of a case that already finished, else None."""
    path = Path(case.out_dir) / "record.json"
    try:
        rec = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return rec if rec.get("status") in FINISHED and rec.get("params") == case.overrides else None


# --- the sweep ---------------------------------------------------------------
class CaseProgress:
    """How many cases are done and failed, on a one-line bar (only on a terminal)."""

    def __init__(self, total: int, enabled: bool = True, stream=None):
        self.total, self.done, self.failed = total, 0, 0
        self.bar = Progress("sweep", enabled, stream)
        self.t0 = wallclock.perf_counter()

    def update(self, record: dict) -> None:
        self.done += 1
        self.failed += record.get("status") not in FINISHED
        self.bar.show(self.done / max(self.total, 1), f"{self.done}/{self.total} cases  {self.failed} failed  "
                      f"{wallclock.perf_counter() - self.t0:6.1f} s", force=True)

    def close(self) -> None:
        self.bar.close()


def _execute_local(specs: list[dict], workers: int):
    # threads suffice: each case is a child process, so the cases do run in parallel
    with ThreadPoolExecutor(max_workers=workers) as pool:
        futures = [pool.submit(run_case, s) for s in specs]
        try:
            for fut in as_completed(futures):
                yield fut.result()
        except BaseException:
            for fut in futures:
                fut.cancel()
            raise


def dask_client(address: str):
    """A client of the Dask scheduler at ``address``; a user error if it cannot be reached."""
    try:
        from dask.distributed import Client
    except ImportError:
        raise ScenarioError(["--scheduler needs dask.distributed: pip install 'sumo_platoon[dask]'"]) from None
    try:
        return Client(address, timeout="20s")
    except (OSError, TimeoutError, ValueError) as exc:
        raise ScenarioError([f"--scheduler {address}: cannot reach the Dask scheduler ({exc})"]) from None


def _execute_dask(specs: list[dict], client):
    from dask.distributed import as_completed as dask_completed

    futures = [client.submit(run_case, s, key=f"sumo-platoon-{s['case']}-{os.getpid()}", pure=False)
               for s in specs]
    for fut in dask_completed(futures):
        try:
            yield fut.result()
        except Exception as exc:  # the worker itself died or the task was lost
            spec = specs[futures.index(fut)]
            yield _record(spec, {"status": "error"}, f"Dask: {type(exc).__name__}: {exc}")


def records_frame(records: list[dict]) -> pd.DataFrame:
    """``sweep.parquet``: one row per case, parameters then metrics."""
    rows = []
    for rec in sorted(records, key=lambda r: r["index"]):
        row = {"case": rec["case"], "index": rec["index"], "status": rec["status"], "error": rec.get("error", "")}
        for k, v in rec["params"].items():
            row[k] = json.dumps(v) if isinstance(v, (list, dict)) else v
        for k, v in rec["metrics"].items():
            if k != "status":
                row[k] = v
        row["run_dir"] = rec["run_dir"]
        rows.append(row)
    return pd.DataFrame(rows)


def run_sweep(sweep_file: str | Path, out_dir: str | Path, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True) -> pd.DataFrame:
    """Run every case of a sweep not already finished; write and return the sweep table."""
    out_dir = Path(out_dir)
    cases = load_sweep(sweep_file, out_dir)
    client = dask_client(scheduler) if scheduler else None  # before anything is written
    out_dir.mkdir(parents=True, exist_ok=True)
    records, todo = [], []
    for case in cases:
        rec = finished_record(case)
        (records.append(rec) if rec else todo.append(case))
    bar = CaseProgress(len(cases), progress)
    for rec in records:
        bar.update(rec)
    specs = [c.spec() for c in todo]
    if client is not None:
        results = _execute_dask(specs, client)
    else:
        results = _execute_local(specs, workers or os.cpu_count() or 1)
    try:
        for rec in results:
            records.append(rec)
            bar.update(rec)
    finally:
        bar.close()
        if client is not None:
            client.close()
        frame = records_frame(records)
        write_csv(out_dir / "sweep.csv", frame)
        if parquet_available():
            tmp = out_dir / "sweep.parquet.part"
            frame.to_parquet(tmp, index=False)
            os.replace(tmp, out_dir / "sweep.parquet")
        write_json(out_dir / "sweep.json", {"sweep_file": str(Path(sweep_file).resolve()), "cases": len(cases),
                                            "done": len(records), "skipped": len(cases) - len(todo),
                                            "failed": int(sum(r["status"] not in FINISHED for r in records))})
    return frame

