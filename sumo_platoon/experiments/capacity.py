"""Work-zone capacity at every market share: ``sumo-platoon capacity STUDY.toml --out DIR`` (docs/capacity.md).

A study (:mod:`sumo_platoon.scenario.study`) becomes one case per controller,
share and seed.  Each case is a folder ``DIR/cases/<controller>-<share>-seed<n>/``
with every SUMO input of the case (the network, the demand with the mixture of
vTypes, the detectors, ``case.sumocfg``), so plain ``sumo -c case.sumocfg``
replays it; SUMO's outputs beside them; ``measures.json`` and ``record.json``.

- Share 0 is the human drivers alone: one case per seed, shared by every
  controller's curve (a vTypeDistribution with a share of 0 drives nobody).
- SUMO's models at a share are a ``vTypeDistribution`` of the human vType and
  the model's: plain SUMO, run as ``sumo -c`` in a child process.
- The paper's law at a share is a run of ours (``sumo-platoon run``) on the
  case's own ``case.sumocfg``, whose ``[automation]`` table hands the
  controller's vType to the law (:func:`run_law`).  A user's law
  (``"package.module:function"``) is such a run with ``[controller] law``; it
  is imported before anything runs, from Python's path or the study file's
  folder, and its cases run again when its source file changes.

The cases go through the sweep's executor
(:func:`sumo_platoon.experiments.sweep.execute_cases`): here ``--workers`` at a
time, or on a Dask cluster with ``--scheduler``.  A case runs in a fresh
folder beside its own (``.NAME.try-XXXX``), moved into place when it ends, so
a case whose worker died leaves no half case: Dask runs it again and the new
try clears the old one.  A finished case with the same inputs is kept when the
study runs again.  The table of points (``capacity.csv``: the mean and a
Student-t interval over the seeds of each measure) is written as cases end.
"""
from __future__ import annotations

import hashlib
import inspect
import json
import os
import secrets
import shutil
import socket
import subprocess
import sys
import tempfile
import time as wallclock
from dataclasses import asdict, dataclass, field
from pathlib import Path

import pandas as pd

from ..analysis.capacity import mean_interval
from ..control.user_law import LawError, import_law
from ..io.files import write_csv, write_json, write_text
from ..io.summary import SummaryError, read_summary
from ..io.transaction import FolderLock, RunFolderError, target_path
from ..scenario import ScenarioError
from ..scenario.loader import validate
from ..scenario.study import HUMAN, PAPER, MeasuresTable, Study, controller_kind, load_study
from ..scenario.sumocfg import SumoConfigError, read_sumocfg
from ..sumo.prepare.capacity import (CONFIG, DEMAND, DETECTORS, E1_FILE, LAYOUT_FILE, LOG_FILE, NET, TRIPS_FILE,
                                     Closure, ClosureError, Mix, check_demand, controller_vtype, demand_xml,
                                     detectors_xml, find_closure, place_detectors, read_network, sumocfg_xml, vtype_id)
from ..sumo.prepare.network import build_network, sumo_binary, tool_errors
from ..sumo.route.network import NetworkError
from ..sumo.process.child import ChildProcesses
from ..sumo.readouts.capacity import SAFETY_MEASURES, case_measures, time_reached
from .sweep import CaseProgress, check_sweep_folder, dask_client, execute_cases, finished

#: The measures of a case that the table of points averages, in its order (units in the names).
MEASURES = ("discharge_vphpl", "breakdown_vphpl", "peak_flow_vphpl", "travel_time_s", "delay_s", "max_queue_m", "min_ttc_s",
            "conflicts", "collisions", "fuel_g_per_vkm", "co2_g_per_vkm", *SAFETY_MEASURES)
RECORD, MEASURES_FILE, STUDY_JSON = "record.json", "measures.json", "study.json"
#: What a case's record copies from its spec (``point``: a calibration's grid point).
RECORD_KEYS = ("index", "case", "controller", "share", "seed", "kind", "identity", "point")
POINTS_CSV, CASES_CSV, INPUTS = "capacity.csv", "cases.csv", "inputs"


# --- the paper's law: a run of ours on the case's own config ---------------------------------------
#: The scenario of a law case, and its run folder, inside the case folder.
LAW_SCENARIO, LAW_RUN = "scenario.toml", "run"
#: What the run writes into its own folder that the measures read from the case folder (same names).
LAW_OUTPUTS = (TRIPS_FILE, LOG_FILE)
#: Sub-tables of ``[paper]`` that become the scenario's own tables (the law's settings and the models of a real
#: vehicle); every other key is an ``[automation]`` key.
PAPER_TABLES = ("controller", "profile", "actuator", "sensor", "v2v")
#: ``[automation]`` keys the study sets itself for each case.
PAPER_OWNED = ("vtypes", "flows", "share", "seed", "vtype", "log")


def law_scenario(spec: dict) -> dict:
    """The scenario of a case the paper's law drives: the case's own ``case.sumocfg`` (its network, demand,
    detectors, SSM and seed), the vehicles of the controller's vType handed to the law by ``[automation]``
    with the study's ``[paper]`` options, no trajectories and no detectors of ours (SUMO's own are the
    case's)."""
    paper = dict(spec["paper"])
    tables = {name: dict(paper.pop(name)) for name in PAPER_TABLES if isinstance(paper.get(name), dict)}
    if spec["controller"] != PAPER:   # a user's law "package.module:function" in place of the paper's
        tables["controller"] = {"law": spec["controller"]} | tables.get("controller", {})
    automation = {"vtypes": [spec["vtype_id"]], "seed": int(spec["seed"]), "log": False} | paper
    return {"simulation": dict(spec["simulation"]), "network": {"sumocfg": CONFIG}, "route": {"edges": list(spec["closure"]["route"])},
            "automation": automation, "detectors": {"enabled": False}, **tables}


def toml_text(tables: dict) -> str:
    """Tables of numbers, strings, booleans and lists of them as TOML (JSON's literals are TOML's)."""
    lines = ["# A case of a capacity study driven by the paper's law (sumo-platoon capacity)."]
    for name, table in tables.items():
        lines += ["", f"[{name}]"] + [f"{k} = {json.dumps(v)}" for k, v in table.items()]
    return "\n".join(lines) + "\n"


def check_paper_options(study: Study, controller: str = PAPER) -> list[str]:
    """The study's ``[paper]`` table checked as the scenario of a case of ``controller`` (the paper's law or a
    user's) checks it (one line per problem)."""
    owned = [k for k in PAPER_OWNED if k in study.paper]
    if owned:
        return [f"{study.source}: [paper].{k}: set by the study for each case (the controller's vType, the "
                "case's seed), not in [paper]" for k in owned]
    spec = {"paper": study.paper, "vtype_id": "paper", "seed": 1, "closure": {"route": ["a"]},
            "controller": controller,
            "simulation": {"step_length": study.study.step_length, "end": study.end, "seed": 1}}
    raw = law_scenario(spec) | {"network": {"net": "network.net.xml"}}
    try:
        validate(raw, str(study.source))
    except ScenarioError as exc:
        return [paper_names(line) for line in exc.problems]
    return []


def paper_names(line: str) -> str:
    """A problem of a law case's scenario in the study file's names: ``[automation]`` is ``[paper]``, each table of
    :data:`PAPER_TABLES` is ``[paper.<table>]``."""
    line = line.replace("[automation]", "[paper]")
    for name in PAPER_TABLES:
        line = line.replace(f"[{name}]", f"[paper.{name}]")
    return line


def law_folders(study: Study) -> tuple[str, ...]:
    """Where a user's law is looked for after Python's path: the study file's folder."""
    return (str(Path(study.source).resolve().parent),)


def check_users_law(study: Study, j: int, name: str) -> list[str]:
    """A user's law of ``[study].controllers`` imports and takes the arguments of the paper's law; the
    ``[paper]`` options apply to it."""
    try:
        import_law(name, law_folders(study))
    except LawError as exc:
        return [f"{study.source}: [study].controllers[{j}]: {exc}"]
    return check_paper_options(study, name)


def law_digest(name: str, folders: tuple[str, ...]) -> str:
    """A digest of the source file of a user's law (a case runs again when its law's file changes)."""
    module = sys.modules.get(import_law(name, folders).function.__module__)
    try:
        source = inspect.getsourcefile(module) if module is not None else None
        return hashlib.sha256(Path(source).read_bytes()).hexdigest()[:16] if source else ""
    except (OSError, TypeError):
        return ""


def run_law(spec: dict, folder: Path, children: ChildProcesses | None) -> tuple[int, float]:
    """A law case: ``sumo-platoon run scenario.toml --out run`` in its folder, in a child process.

    SUMO resolves the files ``case.sumocfg`` names against its folder, so the
    detectors, the SSM device and the emission meandata write into the case
    folder, as in a plain SUMO case.  The run owns tripinfo and SUMO's log
    (collisions are reported, never teleported away: ``--collision.action
    warn``); they are copied beside them for the measures.
    """
    write_text(folder / LAW_SCENARIO, toml_text(law_scenario(spec)))
    env = None
    if spec.get("law_folders"):   # a user's law next to the study file
        path = [*spec["law_folders"], *filter(None, [os.environ.get("PYTHONPATH")])]
        env = os.environ | {"PYTHONPATH": os.pathsep.join(path)}
    code, cpu = run_command([sys.executable, "-m", "sumo_platoon", "run", LAW_SCENARIO, "--out", LAW_RUN,
                             "--no-progress"], folder, children, env)
    for name in LAW_OUTPUTS:
        if (folder / LAW_RUN / name).is_file():
            shutil.copyfile(folder / LAW_RUN / name, folder / name)
    return code, cpu


def law_cause(folder: Path) -> str | None:
    """Why a law case's run did not complete, from its ``summary.json`` (None: no summary)."""
    try:
        summary = read_summary(folder / LAW_RUN / "summary.json")
    except SummaryError:
        return None
    return f"{summary.get('reason') or summary.get('status')}: {summary.get('cause') or ''}".strip()


def automation_runner():
    """The function that runs a case whose automated share the paper's law drives: :func:`run_law`."""
    return run_law


def run_command(cmd: list[str], folder: Path, children: ChildProcesses | None,
                env: dict | None = None) -> tuple[int, float]:
    """Run ``cmd`` in ``folder`` (output into ``sumo.out``; ``env``: its environment, None: this process's);
    its exit status and CPU seconds (user + system).

    The process dies with the thread that started it (a Dask worker that dies
    mid-case takes its SUMO with it).
    """
    group = children if children is not None else ChildProcesses()
    with open(folder / "sumo.out", "wb") as out:
        proc = group.start(cmd, die_with_parent=True, cwd=folder, stdout=out, stderr=subprocess.STDOUT, env=env)
        try:
            _, status, usage = os.wait4(proc.pid, 0)
            proc.returncode = os.waitstatus_to_exitcode(status)
        except ChildProcessError:   # reaped by the command's terminate() meanwhile
            proc.wait()
            usage = None
        except BaseException:
            if children is None:
                group.terminate()
            raise
        finally:
            group.done(proc)
    return proc.returncode, (usage.ru_utime + usage.ru_stime) if usage is not None else float("nan")


def run_sumo(spec: dict, folder: Path, children: ChildProcesses | None) -> tuple[int, float]:
    """A SUMO-model case: plain ``sumo -c case.sumocfg`` in its folder."""
    return run_command([sumo_binary("sumo"), "-c", CONFIG], folder, children)


# --- the study's cases ---------------------------------------------------------------------------
@dataclass(frozen=True)
class Plan:
    """A checked study with its road: the network built, the closure and its detectors, the warnings."""

    study: Study
    closure: Closure
    net_xml: bytes
    additional: dict = field(default_factory=dict)    # case file name -> the base's own additional file
    warnings: tuple[str, ...] = ()


def _base_network(study: Study, tmp: Path) -> tuple[Path, dict]:
    b = study.base
    if b.sumocfg:
        try:
            cfg = read_sumocfg(study.file(b.sumocfg))
        except SumoConfigError as exc:
            raise ClosureError(str(exc)) from None
        nets = cfg.files("net-file")
        if not nets:
            raise ClosureError(f"[base].sumocfg: {cfg.path} names no net-file")
        return Path(nets[0]), {f"base_{k}.add.xml": Path(a) for k, a in enumerate(cfg.files("additional-files"))}
    if b.net:
        return study.file(b.net), {}
    try:
        return build_network(study.file(b.nodes), study.file(b.edges), tmp / NET), {}
    except NetworkError as exc:
        raise ClosureError(f"[base]: {exc}") from None


def plan_study(study: Study) -> Plan:
    """The study's road and closure (netconvert runs in a temporary folder); problems as :class:`ScenarioError`."""
    src = str(study.source)
    problems = [line for j, name in enumerate(study.study.controllers)
                if controller_kind(name) == "automation" and name != PAPER
                for line in check_users_law(study, j, name)]
    if PAPER in study.study.controllers:
        problems += check_paper_options(study)
    if problems:
        raise ScenarioError(problems)
    with tempfile.TemporaryDirectory(prefix="sumo-platoon-capacity-") as tmp:
        try:
            net_path, additional = _base_network(study, Path(tmp))
            net = read_network(net_path)
            edges, k = find_closure(net, study.base.route, study.base.closure)
            closure = place_detectors(net, edges, k, study.measures)
            net_xml = net_path.read_bytes()
        except ClosureError as exc:
            raise ScenarioError([f"{src}: {exc}"]) from None
    warning = check_demand(study.demand, closure)
    return Plan(study, closure, net_xml, additional, (f"{src}: {warning}",) if warning else ())


def _without_header(xml: bytes) -> bytes:
    """A SUMO file from its root element on: netconvert's header comment holds the date and the input paths."""
    start = xml.find(b"<net ")
    return xml[start:] if start >= 0 else xml


def case_name(controller: str, share: float, seed: int) -> str:
    """``cacc-0.30-seed3``; a user's law ``pkg.mod:fn`` as ``pkg.mod-fn``."""
    return f"{controller.replace(':', '-')}-{share:.2f}-seed{seed}"


def study_points(study: Study) -> list[tuple[str, float]]:
    """(controller, share) of every case: the human drivers alone (share 0), then each controller at each share > 0."""
    return [(HUMAN, 0.0)] + [(c, float(s)) for c in study.study.controllers if c != HUMAN
                             for s in study.study.shares if s > 0]


def case_specs(plan: Plan, out_dir: Path, points=None, human: dict | None = None, tag: str = "",
               seeds=None) -> list[dict]:
    """One spec per (controller, share) of ``points`` (default: :func:`study_points`) and seed.

    ``human`` replaces the study's ``[human]`` vType attributes, ``tag`` starts every case's name.
    """
    st, m = plan.study, plan.study.measures
    human = controller_vtype(HUMAN, st.vtypes.get(HUMAN, {}) if human is None else human)
    detectors = detectors_xml(plan.closure, m, st.end)
    net_digest = hashlib.sha256(_without_header(plan.net_xml)).hexdigest()
    specs = []
    laws: dict[str, dict] = {}   # a user's law: where it is, and its file's digest (read once)
    for controller, share in points or study_points(st):
        kind = "sumo" if controller_kind(controller) in ("human", "sumo") else "automation"
        if kind == "automation" and controller != PAPER and controller not in laws:
            laws[controller] = {"law_folders": list(law_folders(st)),
                                "law_digest": law_digest(controller, law_folders(st))}
        fcd = kind == "sumo" and m.safety   # a law case's run measures its vehicles itself
        for seed in seeds or st.seeds:
            mix = Mix(human, controller, controller_vtype(controller, st.vtypes.get(controller, {})), share, fcd)
            files = {DEMAND: demand_xml(plan.closure.route, st.demand, mix), DETECTORS: detectors,
                     CONFIG: sumocfg_xml(seed, st.study.step_length, st.end, m, list(plan.additional), fcd),
                     LAYOUT_FILE: json.dumps(plan.closure.as_dict(), indent=1) + "\n"}
            name = tag + case_name(controller, share, seed)
            spec = {"index": len(specs), "case": name, "controller": controller, "share": share, "seed": seed,
                    "kind": kind, "out_dir": str(out_dir / "cases" / name), "files": files,
                    "copy": {NET: str(out_dir / INPUTS / NET)} | {n: str(p) for n, p in plan.additional.items()},
                    "closure": plan.closure.as_dict(), "measures": asdict(m),
                    "paper": st.paper if kind == "automation" else {},   # the law's options: its cases only
                    "vtype": human if controller == HUMAN else mix.vtype, "vtype_id": vtype_id(controller),
                    "simulation": {"step_length": st.study.step_length, "end": st.end, "seed": seed},
                    **laws.get(controller, {})}
            # what SUMO is given; the measures' thresholds are not in it: a case is measured again, not run again
            ident = {k: spec[k] for k in ("controller", "share", "seed", "kind", "files", "paper")}
            if "law_digest" in spec:
                ident["law_digest"] = spec["law_digest"]
            spec["identity"] = hashlib.sha256((json.dumps(ident, sort_keys=True) + net_digest).encode()).hexdigest()[:16]
            specs.append(spec)
    return specs


# --- one case ------------------------------------------------------------------------------------
def _new_try(out: Path) -> tuple[Path, int]:
    """A fresh folder for one try of a case, beside its folder; the tries an earlier worker left are removed."""
    out.parent.mkdir(parents=True, exist_ok=True)
    stale = sorted(p for p in out.parent.iterdir() if p.name.startswith(f".{out.name}.try-"))
    for p in stale:
        shutil.rmtree(p, ignore_errors=True)
    tries = 1 + len(stale)
    if (out / RECORD).is_file():
        try:
            tries = max(tries, int(json.loads((out / RECORD).read_text(encoding="utf-8")).get("tries", 0)) + 1)
        except (OSError, ValueError, TypeError):
            pass
    folder = out.parent / f".{out.name}.try-{secrets.token_hex(4)}"
    folder.mkdir()
    return folder, tries


def _write_inputs(spec: dict, folder: Path) -> None:
    for name, text in spec["files"].items():
        (folder / name).write_text(text, encoding="utf-8")
    for name, src in spec["copy"].items():
        shutil.copyfile(src, folder / name)


def _failure(folder: Path, code: int, kind: str = "sumo") -> tuple[str, str]:
    """Status and error of a SUMO (or a law case's run) that did not end well, from its log (or summary)."""
    who = "SUMO" if kind == "sumo" else "sumo-platoon run"
    if code < 0:
        return "interrupted", f"{who} was ended by signal {-code}"
    cause = law_cause(folder) if kind != "sumo" else None
    if cause is not None:
        return "failed", f"{who} exited with status {code}: {cause}"
    try:
        text = (folder / LOG_FILE).read_text(encoding="utf-8", errors="replace")
    except OSError:
        text = ""
    if not text.strip():
        try:
            text = (folder / "sumo.out").read_text(encoding="utf-8", errors="replace")
        except OSError:
            text = ""
    return "failed", f"{who} exited with status {code}: {tool_errors(text)}"


def _interrupted(folder: Path, kind: str, children: ChildProcesses | None) -> str:
    """Why a case was stopped before its end by the study or, for a law case, by a signal to its run, else ""."""
    if children is not None and children.stopping:
        return "not finished: the study was stopping"
    if kind == "sumo":
        return ""
    try:
        status = read_summary(folder / LAW_RUN / "summary.json").get("status")
    except SummaryError:
        return ""
    return "not finished: sumo-platoon run was interrupted" if status == "interrupted" else ""


def _short(folder: Path, spec: dict) -> str:
    """Why a case whose SUMO exited with status 0 is not a whole case, else "".

    SUMO ends its outputs and exits with status 0 on SIGINT and SIGTERM, as if
    its simulation had ended, and says so in its log only when it can.  So a
    case is whole only when SUMO's own outputs reach the case's end time.
    """
    end, dt = float(spec["simulation"]["end"]), float(spec["simulation"]["step_length"])
    reached = time_reached(folder)
    if reached is None:
        return (f"not finished: SUMO's outputs do not say how far it got (no statistics in {LOG_FILE}, no interval "
                f"in {E1_FILE})")
    if reached < end - 0.5 * dt:
        return (f"not finished: SUMO's outputs end at t = {reached:g} s, before the case's end at {end:g} s "
                "(a signal ended its simulation early)")
    return ""


def run_capacity_case(spec: dict, children: ChildProcesses | None = None) -> dict:
    """Run one case in a fresh folder, measure it, move it into place; its record (never raises).

    This is the function the executor runs here or on a Dask worker.  An
    interrupted case leaves nothing; a failed one is kept with its error.
    """
    out, t0 = Path(spec["out_dir"]), wallclock.perf_counter()
    record = {k: spec[k] for k in RECORD_KEYS if k in spec}
    record |= {"run_dir": str(out), "host": socket.gethostname(), "pid": os.getpid(), "measures": {}}
    folder = None
    try:
        folder, record["tries"] = _new_try(out)
        _write_inputs(spec, folder)
        runner = run_sumo if spec["kind"] == "sumo" else automation_runner()
        code, record["cpu_s"] = runner(spec, folder, children)
        stopped = _interrupted(folder, spec["kind"], children) or (_short(folder, spec) if code == 0 else "")
        if stopped:
            record |= {"status": "interrupted", "error": stopped}
        elif code == 0:
            record |= {"status": "completed", "error": ""}
            _measure(spec, folder, record)
        else:
            record["status"], record["error"] = _failure(folder, code, spec["kind"])
    except InterruptedError as exc:   # the study was stopping when this case came to start
        record |= {"status": "interrupted", "error": f"not run: {exc}"}
    except Exception as exc:   # the record must say why, whatever happened
        record |= {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
    record["wall_s"] = wallclock.perf_counter() - t0
    return _keep(folder, out, record)


def _measure(spec: dict, folder: Path, record: dict) -> None:
    """The case's measures from SUMO's outputs in ``folder``, into the record and ``measures.json``."""
    record["measures"] = case_measures(folder, Closure(**spec["closure"]), MeasuresTable(**spec["measures"]),
                                       spec["kind"])
    record["measured_with"] = spec["measures"]
    write_json(folder / MEASURES_FILE, record["measures"])


def measured_again(spec: dict, record: dict) -> dict:
    """A finished case's record, its measures taken again from its outputs if the study's thresholds changed
    (or a measure is new)."""
    if record.get("measured_with") == spec["measures"] and set(MEASURES) <= set(record.get("measures", {})):
        return record   # a measure added since the case ran is taken from its outputs too
    out = Path(spec["out_dir"])
    record = dict(record)
    _measure(spec, out, record)
    write_json(out / RECORD, record)
    return record


def _keep(folder: Path | None, out: Path, record: dict) -> dict:
    """The try's folder in place of the case's (an interrupted try is thrown away)."""
    if folder is None:
        return record
    if record["status"] == "interrupted":
        shutil.rmtree(folder, ignore_errors=True)
        return record
    write_json(folder / RECORD, record)
    if out.exists():
        old = out.parent / f".{out.name}.old-{secrets.token_hex(4)}"
        os.replace(out, old)
        shutil.rmtree(old, ignore_errors=True)
    os.replace(folder, out)
    return record


def crashed_record(spec: dict, error: str) -> dict:
    """The record of a case whose Dask task failed for good (its worker died too often)."""
    return {k: spec[k] for k in RECORD_KEYS if k in spec} | {
        "run_dir": spec["out_dir"], "measures": {}, "status": "failed", "error": error}


def finished_record(spec: dict) -> dict | None:
    """The stored record of a case that finished with the same inputs, else None."""
    try:
        rec = json.loads((Path(spec["out_dir"]) / RECORD).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not (finished(rec) and rec.get("identity") == spec["identity"]):
        return None
    if rec.get("status") == "completed" and _short(Path(spec["out_dir"]), spec):
        return None   # a case of 0.3.0 whose SUMO a signal ended early, taken for a completed one then
    return rec | {"run_dir": spec["out_dir"]}   # where it is now: a study folder may have been moved


# --- the tables ----------------------------------------------------------------------------------
def cases_frame(records: list[dict]) -> pd.DataFrame:
    """``cases.csv``: one row per case, its measures and what it cost."""
    rows = []
    for r in sorted(records, key=lambda r: r["index"]):
        rows.append({k: r.get(k) for k in ("case", "controller", "share", "seed", "status", "error")}
                    | {m: r["measures"].get(m) for m in r.get("measures", {})}
                    | {k: r.get(k) for k in ("cpu_s", "wall_s", "tries", "host", "run_dir")})
    return pd.DataFrame(rows)


def points_frame(records: list[dict], study: Study) -> pd.DataFrame:
    """``capacity.csv``: per controller and share, each measure's mean and interval over the seeds.

    Share 0 is the human drivers' cases, for every controller; ``human`` has only share 0.
    """
    done = [r for r in records if finished(r)]
    rows = []
    for controller in study.study.controllers:
        shares = [0.0] if controller == HUMAN else sorted(float(s) for s in study.study.shares)
        for share in shares:
            who = HUMAN if share == 0 else controller
            got = [r for r in done if r["controller"] == who and abs(r["share"] - share) < 1e-9]
            row = {"controller": controller, "share": share, "seeds": len(got)}
            for m in MEASURES:
                iv = mean_interval([r["measures"].get(m, float("nan")) for r in got], study.study.level)
                row |= {m: iv.mean, f"{m}_low": iv.low, f"{m}_high": iv.high}
                if m == "discharge_vphpl":   # the seeds in which a queue formed: the others have no discharge
                    row["queued_seeds"] = iv.n
            rows.append(row)
    return pd.DataFrame(rows)


class StudyTables:
    """The tables of a study folder (``cases.csv`` and ``capacity.csv`` by default) and ``study.json``,
    written again as each case ends; ``tables(records)`` gives file name -> frame."""

    def __init__(self, out_dir: Path, study: Study, specs: list[dict], bar: CaseProgress, tables=None):
        self.out_dir, self.study, self.specs, self.bar = out_dir, study, specs, bar
        self.tables = tables or (lambda records: {CASES_CSV: cases_frame(records),
                                                  POINTS_CSV: points_frame(records, study)})
        self.records: dict[str, dict] = {}
        self.skipped, self.interrupted, self.t0, self.workers = 0, "", wallclock.perf_counter(), 1
        self.count_workers = lambda: 1   # the workers (Dask: the cluster's threads, the most seen)
        self.kept: set[str] = set()   # cases finished before this run: their CPU time is not this run's
        self.earlier: list[dict] = []  # the sessions of earlier runs of the study (study.json)
        self.closure = specs[0]["closure"] if specs else {"closure": "", "lanes_before": 0, "lanes_in": 0}

    def add(self, record: dict) -> None:
        self.records[record["case"]] = record
        self.write()

    def interrupt(self, why: str) -> None:
        """The study was stopped: ``study.json`` says so."""
        self.interrupted = why
        self.write()

    def write(self) -> dict:
        records = list(self.records.values())
        frames = self.tables(records)
        for name, frame in frames.items():
            write_csv(self.out_dir / name, frame)
        session = self.session()
        write_json(self.out_dir / STUDY_JSON, {
            "study_file": str(self.study.source), "cases": len(self.specs), "done": self.bar.done,
            "running": self.bar.running, "left": self.bar.left, "failed": self.bar.failed, "skipped": self.skipped,
            "interrupted": self.interrupted, **session, "sessions": self.earlier + ([session] if session["ran"]
                                                                                   else []),
            "closure": {k: self.closure[k] for k in ("closure", "lanes_before", "lanes_in")},
            # the paper's 1/T is drawn on the figure: the [paper] table's T, the paper's 1 s without one
            "paper_time_headway": self.study.paper.get("time_headway", 1.0)})
        return frames

    def session(self) -> dict:
        """This run of the command: the cases it ran, on how many workers, its wall and CPU time, the efficiency
        (the CPU time of its cases over workers x wall time)."""
        wall = wallclock.perf_counter() - self.t0
        self.workers = max(self.workers, self.count_workers())
        ran = [r for r in self.records.values() if r.get("case") not in self.kept]
        cpu = sum(r.get("cpu_s") or 0.0 for r in ran)
        load = os.getloadavg()[2] if hasattr(os, "getloadavg") else None   # the machine's other work shows here
        return {"ran": len(ran), "workers": self.workers, "wall_s": wall, "cpu_s": cpu,
                "efficiency": cpu / (self.workers * wall) if ran and wall > 0 else None, "load_average_15min": load}

    def read_earlier(self) -> None:
        """The sessions an earlier run of the study recorded (one without them: its own figures, if it ran any)."""
        try:
            old = json.loads((self.out_dir / STUDY_JSON).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return
        sessions = old.get("sessions")
        if sessions is None and old.get("cpu_s"):
            sessions = [{"ran": old.get("done", 0) - old.get("skipped", 0), "workers": old.get("workers"),
                         "wall_s": old.get("wall_s"), "cpu_s": old.get("cpu_s"), "efficiency": old.get("efficiency")}]
        self.earlier = list(sessions or [])


# --- the command ---------------------------------------------------------------------------------
def check_study_folder(out_dir: Path) -> None:
    """A study writes into a new folder, an empty one or a study folder (it goes on where it stopped); a sweep
    folder, whose ``cases`` would do for a sweep, is not one."""
    check_sweep_folder(out_dir, STUDY_JSON, "capacity study folder")
    if out_dir.is_dir() and not (out_dir / STUDY_JSON).exists() and {p.name for p in out_dir.iterdir()} - {INPUTS}:
        raise RunFolderError(f"{out_dir}: exists and is not a capacity study folder (no {STUDY_JSON}); "
                             "choose another --out")


def coarseness(share: float) -> int:
    """The smallest q with share * q whole (0 and 1: 1, 0.5: 2, 0.25: 4, 0.2: 5, 0.1: 10...; 1000 at most).

    The cases run coarse to fine, in this order: a study stopped early holds every seed of the shares of the
    coarser grids (0, 1, then 0.5, then 0.25 and 0.75...), whole curves at fewer shares.
    """
    for q in range(1, 1000):
        if abs(share * q - round(share * q)) < 1e-6:
            return q
    return 1000


def _cluster_threads(client) -> int:
    try:
        return max(1, sum(client.nthreads().values()))
    except Exception:
        return 1


def run_specs(plan: Plan, specs: list[dict], out_dir: Path, workers: int | None, client,
              progress: bool, frames=None, label: str = "capacity") -> StudyTables:
    """Run every spec not finished already into a locked study folder; the tables written as cases end
    (``frames``: :class:`StudyTables`' table function; ``label``: the progress's)."""
    out_dir.mkdir(parents=True, exist_ok=True)
    lock = FolderLock(out_dir)
    lock.acquire()
    try:
        (out_dir / INPUTS).mkdir(exist_ok=True)
        (out_dir / INPUTS / NET).write_bytes(plan.net_xml)
        shutil.copyfile(plan.study.source, out_dir / INPUTS / plan.study.source.name)
        bar = CaseProgress(len(specs), progress, label=label)
        tables = StudyTables(out_dir, plan.study, specs, bar, frames)
        tables.read_earlier()
        local = workers or os.cpu_count() or 1
        tables.count_workers = (lambda: _cluster_threads(client)) if client is not None else (lambda: local)
        todo = []
        for spec in specs:
            rec = finished_record(spec)
            if rec:
                rec = measured_again(spec, rec)
                tables.records[spec["case"]] = rec
                bar.update(rec, was_running=False)
            else:
                todo.append(spec)
        tables.skipped = len(specs) - len(todo)
        todo.sort(key=lambda spec: (coarseness(spec["share"]), spec["index"]))
        tables.kept = set(tables.records)
        tables.write()
        execute_cases(todo, tables.add, run_capacity_case, workers, client, bar, crashed_record, tables.interrupt)
        tables.write()
        return tables
    finally:
        lock.release()


def run_study(study_file: str | Path, out_dir: str | Path, workers: int | None = None,
              scheduler: str | None = None, progress: bool = True, warn=None) -> StudyTables:
    """Check a study and its road, then run every case not finished already; the study's tables.

    Every mistake is a :class:`ScenarioError` (or :class:`RunFolderError`)
    before anything is written; ``warn(line)`` gets the warnings (a demand
    that never exceeds the closure's capacity).
    """
    out_dir = target_path(out_dir)
    plan = plan_study(load_study(study_file))
    for line in plan.warnings:
        (warn or (lambda text: None))(line)
    check_study_folder(out_dir)
    client = dask_client(scheduler) if scheduler else None
    try:
        return run_specs(plan, case_specs(plan, out_dir), out_dir, workers, client, progress)
    finally:
        if client is not None:
            client.close()
