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

Every case is checked against the scenario schema before anything runs
(a misspelt key or a value of the wrong type anywhere is exit status 2).
Each case runs in its own Python process (one libsumo per process,
:mod:`sumo_platoon.sumo.process.child`) and writes its run folder
``DIR/cases/<case>/``.  A case's folder name is a hash of its overrides; its
identity (:func:`case_identity`) also covers the contents of the base
scenario and of the files the case's scenario names, so re-running the same
sweep skips the cases already done with the same inputs and runs again the
ones whose inputs changed or that failed.  The results gather into
``DIR/sweep.csv`` and ``DIR/sweep.parquet`` as the cases finish: one row per
case with its parameters (the dotted keys as columns) and its summary
metrics.  A case that fails is recorded with its error and does not stop the
others.  On SIGINT or SIGTERM the running cases end as interrupted (their
processes are ended with the command) and the table is written.

Locally the cases run ``--workers`` at a time (default: the machine's cores);
``--scheduler ADDRESS`` sends exactly the same case function to a
``dask.distributed`` cluster instead.
"""
from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import os
import shutil
import sys
import threading
import time as wallclock
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from ..io.summary import SummaryError, read_summary
from ..io.files import parquet_available, write_csv, write_json, write_parquet
from ..io.interrupts import SignalNote, as_interrupted, signals_raise
from ..io.progress import Progress
from ..io.transaction import FolderLock, RunFolderError, target_path
from ..scenario import ScenarioError, load_scenario, read_toml
from ..sumo.process.child import ChildProcesses, result_path_of, run_child

#: Run statuses that count as a finished case (not retried on a re-run).
FINISHED = ("completed",)
#: Reasons of a failed run that still count as finished: a collision that stops the run is its outcome.
FINISHED_REASONS = ("collision",)
#: Summary entries copied into ``sweep.parquet`` (``last_vehicle`` is flattened).
METRICS = ("status", "reason", "cause", "vehicles", "steps", "time_end", "collisions", "headway_min",
           "headway_max", "max_speed_error", "max_abs_accel", "min_gap", "profile_lipschitz", "wall_seconds",
           "step_seconds")
SWEEP_KEYS = ("scenario", "set", "grid", "cases")
#: Files of a case folder the sweep writes (besides the run folder's own).
CASE_FILES = ("case.json", "result.json", "record.json")


def finished(record: dict) -> bool:
    """Whether a case's record is a finished case (not retried on a re-run)."""
    return record.get("status") in FINISHED or (record.get("status") == "failed"
                                                 and record.get("reason") in FINISHED_REASONS)


@dataclass(frozen=True)
class Case:
    """One run of a sweep: the base scenario with ``overrides`` (dotted key -> value)."""

    index: int
    name: str
    scenario: str
    overrides: dict
    out_dir: str
    identity: str = ""   # case_identity: the overrides and the contents of the files they lead to

    def spec(self) -> dict:
        return {"index": self.index, "case": self.name, "scenario": self.scenario,
                "overrides": self.overrides, "out_dir": self.out_dir, "identity": self.identity, "force": True}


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
    origins = {k: "[set]" for k in fixed} | {k: "[grid]" for k in grid}
    _check_case(path, base_path, fixed, {k: "[set]" for k in fixed}, None)   # a broken base: one report, not one per case

    out_dir = target_path(out_dir)
    keys = list(grid)
    cases, seen, report, digests = [], set(), {}, {}
    for point in itertools.product(*(grid[k] for k in keys)):
        for j, extra in enumerate(listed or [{}]):
            extra = _flatten(extra)
            overrides = fixed | dict(zip(keys, point)) | extra
            name = case_name(overrides)
            if name in seen:
                continue
            seen.add(name)
            where = origins | {k: f"[[cases]][{j}]" for k in extra}
            sc = _check_case(path, base_path, overrides, where, report)
            identity = case_identity(base_path, overrides, sc, digests) if sc is not None else ""
            cases.append(Case(len(cases), name, str(base_path), overrides, str(out_dir / "cases" / name), identity))
    if report:
        raise ScenarioError([line if n == 1 else f"{line} (in {n} of {len(cases)} cases)" for line, n in report.items()])
    return cases


def _check_case(sweep: Path, base: Path, overrides: dict, origins: dict, report: dict | None):
    """One case's scenario against the schema (no SUMO): the Scenario, or None with its problems in ``report``.

    ``report`` counts each problem line, said in the sweep file's terms
    (``sweep.toml: [grid].platoon.time_headway: ...``) where it is about one
    of the overrides; with ``report`` None the problems are raised at once.
    """
    try:
        return load_scenario(base, overrides)
    except ScenarioError as exc:
        lines = [_in_sweep_terms(line, base, sweep, origins) for line in exc.problems]
        if report is None:
            raise ScenarioError(lines) from None
        for line in lines:
            report[line] = report.get(line, 0) + 1
        return None


def _in_sweep_terms(line: str, base: Path, sweep: Path, origins: dict) -> str:
    """A problem of a case's scenario, said where the sweep file sets the key (else naming the base file)."""
    text = line[len(f"{base}: "):] if line.startswith(f"{base}: ") else line
    for dotted, origin in sorted(origins.items(), key=lambda item: -len(item[0])):
        table, _, name = dotted.partition(".")
        key_rest = text[len(f"[{table}].{name}"):] if name and text.startswith(f"[{table}].{name}") else None
        if key_rest is not None and key_rest[:1] in (":", " ", "["):
            return f"{sweep}: {origin}.{dotted}{key_rest}"
        table_rest = text[len(f"[{table}]"):] if text.startswith(f"[{table}]") else None
        if table_rest is not None and table_rest[:1] in (":", " "):
            return f"{sweep}: {origin}.{dotted}{table_rest}"
        if text.startswith(f"override {dotted}:"):
            return f"{sweep}: {origin}.{dotted}{text[len('override ' + dotted):]}"
    if origins and line.startswith(f"{base}: "):
        return f"{line} (with the overrides of {sweep.name})"
    return line


def case_identity(base: Path, overrides: dict, sc, digests: dict) -> str:
    """A hash of a case's overrides and of the contents of the base scenario and of every file its scenario names.

    ``digests`` caches file hashes by path (one read per file and sweep).
    """
    files = [str(base)] + [f for f in (sc.network.net, sc.network.nodes, sc.network.edges) if f]
    files += list(sc.traffic.routes) + list(sc.traffic.additional)
    h = hashlib.sha256(json.dumps(overrides, sort_keys=True, default=str).encode())
    for f in files:
        if f not in digests:
            digests[f] = _file_digest(Path(f))
        h.update(f.encode() + b"\0" + digests[f].encode())
    return h.hexdigest()[:16]


def _file_digest(path: Path) -> str:
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    except OSError as exc:
        return f"unreadable: {exc.strerror}"
    return h.hexdigest()


# --- one case ----------------------------------------------------------------
def run_case(spec: dict, children: ChildProcesses | None = None) -> dict:
    """Run one case in a fresh Python process and return its record.

    This is the function a process pool or a Dask worker executes: it needs
    only the package and the scenario files at the same paths.  It never
    raises: a failure becomes a record with ``status = "failed"``, its reason
    and the error's text.  The case's run folder replaces the folder of an
    earlier try whole; the spec, the child's result and the record are then
    kept in it as ``case.json``, ``result.json`` and ``record.json``.
    """
    out = Path(spec["out_dir"])
    _drop_unfinished_try(out)
    spec_path = out.parent / f".{out.name}.json"   # beside the folder: the run's transaction replaces the folder
    t0 = wallclock.perf_counter()
    try:
        result = run_child(spec, spec_path, children)
    except InterruptedError as exc:   # the sweep was stopping when this case came to start
        result = {"status": "interrupted", "reason": "not_run", "error": f"not run: {exc}"}
    summary = None
    if result.get("reason") not in ("scenario_error", "crashed") or (out / "summary.json").is_file():
        try:
            summary = read_summary(out / "summary.json")
        except SummaryError:
            summary = None
    if summary is not None and summary.status:
        record = _record(spec, summary, "" if finished(summary) else (summary.cause or summary.status))
    else:
        record = _record(spec, {"status": result.get("status", "failed"), "reason": result.get("reason", "error")},
                         result.get("error") or "the case wrote no summary.json")
    record["case_seconds"] = wallclock.perf_counter() - t0
    _keep_case_files(out, spec_path, record)
    return record


def _drop_unfinished_try(out: Path) -> None:
    """A case folder that holds only the sweep's own files (a case that never ran): removed before a new try."""
    if out.is_dir() and not (out / "summary.json").exists() and all(p.name in CASE_FILES for p in out.iterdir()):
        shutil.rmtree(out)


def _keep_case_files(out: Path, spec_path: Path, record: dict) -> None:
    """Move the spec and the result into the case folder and write the record there."""
    out.mkdir(parents=True, exist_ok=True)
    for src, name in ((spec_path, "case.json"), (result_path_of(spec_path), "result.json")):
        if src.exists():
            os.replace(src, out / name)
    write_json(out / "record.json", record)


def _record(spec: dict, summary: dict, error: str = "") -> dict:
    rec = {"index": spec["index"], "case": spec["case"], "run_dir": spec["out_dir"], "error": error}
    rec["params"] = spec["overrides"]
    rec["identity"] = spec.get("identity", "")
    rec["metrics"] = {k: summary.get(k) for k in METRICS if k in summary}
    for k, v in (summary.get("last_vehicle") or {}).items():
        rec["metrics"][f"last_vehicle.{k}"] = v
    rec["status"] = summary.get("status", "failed")
    rec["reason"] = summary.get("reason", "")
    return rec


def finished_record(case: Case) -> dict | None:
    """The stored record of a case that already finished with the same inputs, else None."""
    path = Path(case.out_dir) / "record.json"
    try:
        rec = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    same = rec.get("params") == case.overrides and rec.get("identity") == case.identity
    return rec if same and finished(rec) and (Path(case.out_dir) / "summary.json").is_file() else None


def not_run_record(case: Case, why: str) -> dict:
    """The record of a case the sweep did not get to run (it was interrupted)."""
    return _record(case.spec(), {"status": "interrupted", "reason": "not_run"}, why)


# --- the executor: a sweep's cases and a capacity study's ----------------------------------------
class CaseProgress:
    """Cases done, running, left and failed: a one-line bar on a terminal; elsewhere (a log file, a batch job) a
    line for each case that ends.

    :meth:`started` and :meth:`update` may be called from several threads.
    """

    def __init__(self, total: int, enabled: bool = True, stream=None, label: str = "sweep"):
        self.total, self.done, self.failed, self.running = total, 0, 0, 0
        self.bar = Progress(label, enabled, stream)
        self.label, self.stream = label, stream
        self.lines = enabled and not self.bar.enabled   # not a terminal: one line per case
        self.t0 = wallclock.perf_counter()
        self._lock = threading.Lock()

    @property
    def left(self) -> int:
        return self.total - self.done - self.running

    def started(self) -> None:
        with self._lock:
            self.running += 1
            self._show()

    def set_running(self, running: int) -> None:
        with self._lock:
            self.running = max(0, min(running, self.total - self.done))
            self._show()

    def update(self, record: dict, was_running: bool = True) -> None:
        """A case ended; an interrupted one is left to do, not done."""
        with self._lock:
            self.running = max(0, self.running - was_running)
            if record.get("status") != "interrupted":
                self.done += 1
                self.failed += not finished(record)
                if self.lines and was_running:
                    stream = self.stream or sys.stderr
                    stream.write(f"{self.label}: {record.get('case', '?')} {record.get('status')}; {self.text()}\n")
                    stream.flush()
            self._show()

    def text(self) -> str:
        return (f"{self.done}/{self.total} done  {self.running} running  {self.left} left  {self.failed} failed  "
                f"{wallclock.perf_counter() - self.t0:6.1f} s")

    def _show(self) -> None:
        self.bar.show(self.done / max(self.total, 1), self.text(), force=True)

    def close(self) -> None:
        self.bar.close()


def execute_cases(specs: list[dict], on_record, runner=None, workers: int | None = None, client=None,
                  bar: CaseProgress | None = None, crashed=None, on_interrupt=None, keep_bar: bool = False) -> None:
    """Run ``runner(spec, children)`` for every spec, ``workers`` at a time here or on a Dask ``client``.

    ``on_record(record)`` is called in this thread as each case ends;
    ``runner`` (default: a sweep case, :func:`run_case`) must be a module's
    function (Dask sends it by name) that never raises; ``crashed(spec,
    error)`` is the record of a case whose Dask task failed for good (its
    worker died more often than the scheduler's ``allowed-failures``; each
    death before that runs the case again elsewhere).  SIGINT or SIGTERM end
    the running cases (here) or cancel those not done (on Dask), call
    ``on_interrupt(why)`` (the tables say so) and are raised again.  The bar
    is closed at the end, unless ``keep_bar`` (more cases come: a search's next batch).
    """
    runner = runner or run_case
    bar = bar or CaseProgress(len(specs), enabled=False)
    crashed = crashed or (lambda spec, error: _record(spec, {"status": "failed", "reason": "crashed"}, error))
    try:
        if client is not None:
            _execute_dask(specs, client, on_record, runner, bar, crashed)
        else:
            _execute_local(specs, workers or os.cpu_count() or 1, on_record, runner, bar)
    except KeyboardInterrupt as exc:
        if on_interrupt is not None:
            with SignalNote():
                on_interrupt(as_interrupted(exc).describe())
        raise
    finally:
        if not keep_bar:
            bar.close()


def _execute_local(specs: list[dict], workers: int, on_record, runner, bar: CaseProgress) -> None:
    """Run the cases ``workers`` at a time; ``on_record(record)`` in this thread as each one ends.

    On SIGINT or SIGTERM the case processes still running are ended (they
    write their runs as interrupted, and their records still come), the
    cases not started are left, and the signal is raised again as
    :class:`~sumo_platoon.io.interrupts.Interrupted`.
    """
    children = ChildProcesses()

    def task(spec):
        if not children.stopping:
            bar.started()
        return runner(spec, children)

    # threads suffice: each case is a child process, so the cases do run in parallel
    futures, seen = [], set()
    with ThreadPoolExecutor(max_workers=workers) as pool:
        try:
            with signals_raise():   # a signal while the cases are handed over ends those already running
                for spec in specs:
                    futures.append(pool.submit(task, spec))
                for fut in as_completed(futures):
                    seen.add(fut)
                    rec = fut.result()
                    bar.update(rec)
                    on_record(rec)
        except KeyboardInterrupt:
            with SignalNote():
                for fut in futures:
                    fut.cancel()
                children.terminate()
                for fut in futures:
                    if fut not in seen and not fut.cancelled():
                        rec = fut.result()
                        bar.update(rec)
                        on_record(rec)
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


#: [s] how often the progress asks the Dask scheduler which cases are running.
DASK_POLL_S = 2.0


def _running_on_dask(client, keys: set) -> int:
    """The cases running on the cluster: those it gave a worker, at most one per worker thread (the others
    wait in the worker's queue); -1 when the scheduler does not answer."""
    try:
        given = sum(len(keys.intersection(v)) for v in client.processing().values())
        return min(given, sum(client.nthreads().values()))
    except Exception:  # the scheduler is busy or gone: the count waits for the next poll
        return -1


def _execute_dask(specs: list[dict], client, on_record, runner, bar: CaseProgress, crashed) -> None:
    """The same cases on a Dask cluster; on a signal the futures not done are cancelled (cases already
    running on a worker go on there: Dask cannot end their processes)."""
    from dask.distributed import wait

    futures: dict = {}
    pending: set = set()
    try:
        with signals_raise():   # a signal while the cases are handed over cancels those handed over already
            for s in specs:
                fut = client.submit(runner, s, key=f"sumo-platoon-{s['case']}-{os.getpid()}", pure=False)
                futures[fut] = s
                pending.add(fut)
            keys = {f.key for f in futures}
            while pending:
                try:
                    done, pending = wait(pending, timeout=DASK_POLL_S, return_when="FIRST_COMPLETED")
                except TimeoutError:
                    done = set()
                for fut in done:
                    keys.discard(fut.key)
                    try:
                        rec = fut.result()
                    except Exception as exc:  # the worker died too often or the task was lost
                        rec = crashed(futures[fut], f"Dask: {type(exc).__name__}: {exc}")
                    bar.update(rec, was_running=False)
                    on_record(rec)
                running = _running_on_dask(client, keys)
                if running >= 0:
                    bar.set_running(running)
    except KeyboardInterrupt:
        with SignalNote():
            client.cancel(list(pending))
        raise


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
    return _one_type_per_column(pd.DataFrame(rows))


def _one_type_per_column(frame: pd.DataFrame) -> pd.DataFrame:
    """A column whose values have several Python types (not just ints and floats) as JSON text: Parquet
    needs one type per column."""
    for c in frame.columns:
        if frame[c].dtype != object:
            continue
        kinds = {type(v) for v in frame[c] if v is not None and not (isinstance(v, float) and np.isnan(v))}
        if len(kinds) > 1 and not kinds <= {int, float}:
            frame[c] = [v if isinstance(v, str) else json.dumps(v, default=str) for v in frame[c]]
    return frame


class SweepTable:
    """``sweep.csv``, ``sweep.parquet`` and ``sweep.json``, written again as each case ends."""

    def __init__(self, out_dir: Path, sweep_file: Path, cases: list[Case]):
        self.out_dir, self.sweep_file, self.cases = out_dir, sweep_file, cases
        self.records: dict[str, dict] = {}
        self.skipped = 0
        self.interrupted: str | None = None

    def add(self, record: dict) -> None:
        self.records[record["case"]] = record
        self.write()

    def interrupt(self, why: str) -> None:
        """The sweep was stopped: the table says so, with the cases not run."""
        self.interrupted = why
        self.write()

    def write(self) -> pd.DataFrame:
        records = list(self.records.values())
        if self.interrupted:
            records += [not_run_record(c, f"not run: the sweep was {self.interrupted}") for c in self.cases
                        if c.name not in self.records]
        frame = records_frame(records)
        write_csv(self.out_dir / "sweep.csv", frame)
        if parquet_available():
            write_parquet(self.out_dir / "sweep.parquet", frame)
        write_json(self.out_dir / "sweep.json", {
            "sweep_file": str(Path(self.sweep_file).resolve()), "cases": len(self.cases), "done": len(self.records),
            "skipped": self.skipped, "failed": int(sum(not finished(r) for r in self.records.values())),
            "interrupted": self.interrupted or ""})
        return frame


def check_sweep_folder(out_dir: Path, marker: str = "sweep.json", what: str = "sweep folder") -> None:
    """A sweep (or a study: ``marker``, ``what``) writes into a new folder, an empty one or a folder of its kind
    (it goes on where it stopped)."""
    if not out_dir.exists():
        return
    if not out_dir.is_dir():
        raise RunFolderError(f"{out_dir}: exists and is a file, not a folder; choose another --out")
    entries = {p.name for p in out_dir.iterdir()}
    # a sweep stopped before its first table has only its cases/ folder; a battery or a falsification has its marker
    own = {marker, "cases"} if marker == "sweep.json" else {marker}
    if entries and not entries & own:
        raise RunFolderError(f"{out_dir}: exists and is not a {what} (no {marker}); choose another --out")


def run_sweep(sweep_file: str | Path, out_dir: str | Path, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True) -> pd.DataFrame:
    """Run every case of a sweep not already finished; write and return the sweep table.

    The sweep folder is locked while the sweep runs (a second sweep into it
    is refused).  A SIGINT or SIGTERM ends the running cases as interrupted,
    writes the table and is raised again as
    :class:`~sumo_platoon.io.interrupts.Interrupted`.
    """
    out_dir = target_path(out_dir)
    cases = load_sweep(sweep_file, out_dir)
    with study_folder(out_dir, scheduler) as client:
        return _run_cases(Path(sweep_file), out_dir, cases, workers, client, progress)


@contextlib.contextmanager
def study_folder(out_dir: Path, scheduler: str | None, marker: str = "sweep.json", what: str = "sweep folder"):
    """The folder of a study of many cases (a sweep, a battery, a falsification), checked (``marker``, ``what``:
    :func:`check_sweep_folder`), created and locked while the block runs; yields the Dask client of
    ``scheduler`` (reached before anything is written), or None."""
    check_sweep_folder(out_dir, marker, what)
    client = dask_client(scheduler) if scheduler else None
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise RunFolderError(f"{out_dir}: cannot create the {what} ({exc.strerror}: {exc.filename})") from None
    lock = FolderLock(out_dir)
    lock.acquire()
    try:
        yield client
    finally:
        lock.release()
        if client is not None:
            client.close()


def _run_cases(sweep_file: Path, out_dir: Path, cases: list[Case], workers, client, progress) -> pd.DataFrame:
    table = SweepTable(out_dir, sweep_file, cases)
    todo = []
    for case in cases:
        rec = finished_record(case)
        if rec:
            table.records[case.name] = rec
        else:
            todo.append(case)
    table.skipped = len(cases) - len(todo)
    bar = CaseProgress(len(cases), progress)
    for rec in table.records.values():
        bar.update(rec, was_running=False)
    table.write()
    execute_cases([c.spec() for c in todo], table.add, run_case, workers, client, bar, on_interrupt=table.interrupt)
    return table.write()
