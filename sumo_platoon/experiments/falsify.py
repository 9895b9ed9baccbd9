"""``sumo-platoon falsify STUDY.toml --budget N --out DIR``: an adversarial search for the worst case.

Each of the study's searches (:mod:`sumo_platoon.scenario.falsification`: optuna's TPE or CMA-ES, or uniform
random search as the baseline) asks for points of the space, a batch of ``--workers`` at a time; each point is
a run of the base scenario with ``[set]`` and the point's keys, in a child process through the sweep's executor
(:func:`~sumo_platoon.experiments.sweep.execute_cases`: ``--workers``, ``--scheduler``, progress), into
``DIR/trials/<search>/<trial>/``.  Its signed robustness (:func:`~sumo_platoon.analysis.robustness.robustness`,
from the run's ``summary.json``) is told back to the search.  The searches keep their trials in
``DIR/search.db`` (optuna's SQLite storage): the same command in the same folder goes on where it stopped.

Then the worst trial of all searches is written as ``DIR/worst.toml``, a scenario that ``sumo-platoon run``
reproduces to the last digit; if it fails, it is shrunk towards the nominal values (a line search, then each
key put back where that still fails) into ``DIR/shrunk.toml``.  The folder also holds ``trials.csv`` (every
trial: its search, keys, objectives, whether it failed, its run folder), ``falsify.json`` (the searches'
figures, the first failure of each, the cost), ``falsify.png`` (the best robustness against the trials, each
search a curve) and ``worst_time_space.png`` (``sumo-platoon falsify`` with matplotlib:
:mod:`sumo_platoon.report.falsify`).
"""
from __future__ import annotations

import dataclasses
import json
import math
import os
import resource
import time as wallclock
from pathlib import Path

import pandas as pd

from ..analysis.robustness import OBJECTIVES, robustness
from ..io.files import write_csv, write_json, write_text
from ..io.summary import SummaryError, read_summary
from ..io.transaction import target_path
from ..scenario import ScenarioError, apply_override, read_toml
from ..scenario.falsification import FalsifyStudy, load_study
from ..scenario.loader import resolve_file
from ..scenario.schema import FILE_LIST_KEYS
from ..scenario.writer import scenario_toml
from .sweep import CaseProgress, execute_cases, run_case, study_folder

STATE_FILE, TRIALS_FILE, STORAGE_FILE = "falsify.json", "trials.csv", "search.db"
WORST_FILE, SHRUNK_FILE = "worst.toml", "shrunk.toml"
FIGURE_FILE, TIME_SPACE_FILE = "falsify.png", "worst_time_space.png"


def _optuna():
    try:
        import optuna
    except ImportError:
        raise ScenarioError(["sumo-platoon falsify needs optuna: pip install 'sumo_platoon[falsify]'"]) from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    return optuna


def make_sampler(name: str, seed: int, startup: int, batch: int, several: bool):
    """optuna's sampler of a search: TPE (multivariate, a constant liar for a batch), CMA-ES, or random."""
    optuna = _optuna()
    if name == "tpe":
        return optuna.samplers.TPESampler(seed=seed, n_startup_trials=startup, multivariate=True,
                                          constant_liar=batch > 1)
    if name == "cmaes":
        if several:
            raise ScenarioError(["[falsify].samplers: cmaes minimises one objective: list one in objectives, or "
                                 "use tpe or random"])
        return optuna.samplers.CmaEsSampler(seed=seed, n_startup_trials=startup)
    return optuna.samplers.RandomSampler(seed=seed)


def _suggest(trial, study: FalsifyStudy) -> dict:
    """One point of the space from an optuna trial (a fixed key, low = high, is not searched)."""
    out = {}
    for b in study.space:
        if b.low == b.high:
            out[b.key] = b.clip(b.low)
        elif b.integer:
            out[b.key] = trial.suggest_int(b.key, int(b.low), int(b.high))
        else:
            out[b.key] = trial.suggest_float(b.key, b.low, b.high)
    return out


class Trials:
    """Every evaluated point: its search, trial number, keys, objectives, failure and run folder (``trials.csv``)."""

    def __init__(self, study: FalsifyStudy, out_dir: Path):
        self.study, self.out_dir = study, out_dir
        self.rows: list[dict] = []
        self.kept = 0   # rows of an earlier run of the command

    def evaluate(self, phase: str, points: list[dict], workers, client, bar, numbers=None) -> list[dict]:
        """Run each point in a child process (the sweep's executor); its rows, in the order of ``points``."""
        objectives = self.study.table.objectives
        numbers = numbers if numbers is not None else list(range(len(points)))
        specs = []
        for j, (number, point) in enumerate(zip(numbers, points)):
            folder = self.out_dir / "trials" / phase / f"{number:04d}"
            specs.append({"index": j, "case": f"{phase}-{number:04d}", "scenario": str(self.study.scenario),
                          "overrides": self.study.overrides(point), "out_dir": str(folder), "identity": "",
                          "force": True})
        records: dict[int, dict] = {}
        execute_cases(specs, lambda r: records.__setitem__(r["index"], r), run_case, workers, client, bar,
                      keep_bar=True)
        rows = []
        for j, (number, point) in enumerate(zip(numbers, points)):
            rec = records.get(j, {})
            values = _objective_values(Path(specs[j]["out_dir"]), objectives)
            first = values[objectives[0]]
            rows.append({"search": phase, "trial": number, **{f"x.{k}": v for k, v in point.items()},
                         **{f"objective.{k}": v for k, v in values.items()},
                         "failed": bool(first < self.study.table.fail_below) if not math.isnan(first) else False,
                         "status": rec.get("status", "failed"), "error": rec.get("error", ""),
                         "seconds": rec.get("case_seconds"), "run_dir": specs[j]["out_dir"]})
        self.rows += rows
        self.write()
        return rows

    def write(self) -> None:
        write_csv(self.out_dir / TRIALS_FILE, pd.DataFrame(self.rows))


def _objective_values(run_dir: Path, objectives) -> dict:
    """Each objective of a finished run (NaN: the run wrote no summary or measured nothing)."""
    try:
        summary = read_summary(run_dir / "summary.json")
    except SummaryError:
        return {o: math.nan for o in objectives}
    if not summary.get("safety"):
        return {o: math.nan for o in objectives}
    return {o: robustness(summary, o) for o in objectives}


def search(name: str, study: FalsifyStudy, trials: Trials, budget: int, batch: int, workers, client,
           bar, storage: str) -> dict:
    """One search of ``budget`` trials (counting those an earlier run of the command kept); its figures."""
    optuna = _optuna()
    t = study.table
    several = len(t.objectives) > 1
    directions = ["minimize"] * len(t.objectives)
    probe = optuna.create_study(study_name=name, storage=storage, load_if_exists=True, directions=directions)
    for old in probe.get_trials(deepcopy=False, states=(optuna.trial.TrialState.RUNNING,
                                                        optuna.trial.TrialState.WAITING)):
        probe.tell(old.number, state=optuna.trial.TrialState.FAIL)   # asked when the last run was stopped
    done = [tr for tr in probe.get_trials(deepcopy=False) if tr.state == optuna.trial.TrialState.COMPLETE]
    # a search that goes on draws from a seed of its own: the same seed would draw its first points again
    seed = t.seed if not probe.trials else t.seed + 7919 * len(probe.trials)
    sampler = make_sampler(name, seed, t.startup_trials, batch, several)
    st = optuna.create_study(study_name=name, storage=storage, load_if_exists=True, directions=directions,
                             sampler=sampler)
    first_failure = next((tr.number for tr in done if _value(tr, several) < t.fail_below), None)
    left = budget - len(done)
    while left > 0 and not (t.stop_at_failure and first_failure is not None):
        asked = [st.ask() for _ in range(min(batch, left))]
        points = [_suggest(tr, study) for tr in asked]
        rows = trials.evaluate(name, points, workers, client, bar, [tr.number for tr in asked])
        for tr, row in zip(asked, rows):
            values = [row[f"objective.{o}"] for o in t.objectives]
            if any(math.isnan(v) for v in values):
                st.tell(tr, state=optuna.trial.TrialState.FAIL)
                continue
            st.tell(tr, values if several else values[0])
            if row["failed"] and first_failure is None:
                first_failure = tr.number
        left -= len(asked)
    complete = [tr for tr in st.get_trials(deepcopy=False) if tr.state == optuna.trial.TrialState.COMPLETE]
    best = min(complete, key=lambda tr: _value(tr, several), default=None)
    return {"search": name, "trials": len(st.trials), "complete": len(complete),
            "best": _value(best, several) if best is not None else None,
            "best_trial": best.number if best is not None else None,
            "first_failure_trial": first_failure,
            "simulations_to_failure": first_failure + 1 if first_failure is not None else None}


def _value(trial, several: bool) -> float:
    return trial.values[0] if several else trial.value


# --- the worst case and its shrinking ----------------------------------------------------------------------
def scenario_text(study: FalsifyStudy, point: dict, header: str) -> str:
    """The base scenario with ``[set]`` and ``point`` applied, as a file of its own (paths made absolute)."""
    raw = read_toml(study.scenario)
    network = raw.get("network") or {}
    for name in ("sumocfg", "net", "nodes", "edges"):
        if isinstance(network.get(name), str):
            network[name] = str(resolve_file(study.scenario, network[name]))
    for table, names in FILE_LIST_KEYS.items():
        for name in names:
            files = (raw.get(table) or {}).get(name)
            if isinstance(files, list):
                raw[table][name] = [str(resolve_file(study.scenario, f)) for f in files]
    for dotted, value in study.overrides(point).items():
        apply_override(raw, dotted, value)
    return scenario_toml(raw, header)


def shrink(study: FalsifyStudy, trials: Trials, worst: dict, batch: int, workers, client, bar) -> dict:
    """The smallest perturbation that still fails, from the worst point towards the nominal one: a line search
    on the segment between them (``shrink_rounds`` rounds of ``workers`` points), then each key set back to its
    nominal value where the point still fails (one run each)."""
    nominal = study.nominal()

    def blend(s: float) -> dict:
        return {b.key: b.clip(nominal[b.key] + s * (worst[b.key] - nominal[b.key])) for b in study.space}

    number = 0
    lo, hi = 0.0, 1.0   # blend(lo) is taken to hold, blend(hi) fails
    best = dict(worst)
    k = batch
    bar.total += k * study.table.shrink_rounds + len(study.space)
    for _ in range(study.table.shrink_rounds):
        cuts = [lo + (hi - lo) * (j + 1) / (k + 1) for j in range(k)]
        rows = trials.evaluate("shrink", [blend(s) for s in cuts], workers, client, bar,
                               list(range(number, number + k)))
        number += k
        failing = [s for s, r in zip(cuts, rows) if r["failed"]]
        holding = [s for s, r in zip(cuts, rows) if not r["failed"]]
        if failing:
            hi = min(failing)
            best = blend(hi)
        lo = max([s for s in holding if s < hi], default=lo)
    order = sorted(study.space, key=lambda b: abs(best[b.key] - nominal[b.key]) / ((b.high - b.low) or 1.0))
    for b in order:
        if best[b.key] == nominal[b.key]:
            continue
        trial = dict(best) | {b.key: nominal[b.key]}
        row = trials.evaluate("shrink", [trial], workers, client, bar, [number])[0]
        number += 1
        if row["failed"]:
            best = trial
    return {"point": best, "size": perturbation_size(study, best), "size_worst": perturbation_size(study, worst),
            "runs": number}


def perturbation_size(study: FalsifyStudy, point: dict) -> float:
    """How far a point is from the nominal one: the sum over the keys of |value - nominal| / (high - low)."""
    nominal = study.nominal()
    return float(sum(abs(point[b.key] - nominal[b.key]) / ((b.high - b.low) or 1.0) for b in study.space))


def _point(row: dict, study: FalsifyStudy) -> dict:
    return {b.key: (int(row[f"x.{b.key}"]) if b.integer else float(row[f"x.{b.key}"])) for b in study.space}


# --- the command -----------------------------------------------------------------------------------------
def run_falsify(study_file, out_dir, budget: int, workers: int | None = None, scheduler: str | None = None,
                progress: bool = True, samplers: list[str] | None = None, seed: int | None = None,
                stop_at_failure: bool | None = None, fixed: dict | None = None) -> dict:
    """Run the study's searches with ``budget`` trials each, write the worst case (and shrink it); the figures.

    ``seed`` and ``stop_at_failure`` replace the study's; ``fixed`` adds dotted keys to its ``[set]``.
    """
    if budget < 1:
        raise ScenarioError([f"--budget {budget}: must be at least 1 (simulations per search)"])
    study = load_study(study_file, fixed)
    unknown = [o for o in study.table.objectives if o not in OBJECTIVES]
    if unknown:
        raise ScenarioError([f"{study.source}: [falsify].objectives: {unknown[0]!r} is none of "
                             f"{', '.join(OBJECTIVES)} (sumo_platoon.analysis.robustness)"])
    changes = {k: v for k, v in (("seed", seed), ("stop_at_failure", stop_at_failure)) if v is not None}
    if changes:
        study = dataclasses.replace(study, table=dataclasses.replace(study.table, **changes))
    names = list(samplers or study.table.samplers)
    unknown = [s for s in names if s not in ("tpe", "cmaes", "random")]
    if unknown:
        raise ScenarioError([f"--sampler {unknown[0]}: one of tpe, cmaes, random"])
    _optuna()
    out_dir = target_path(out_dir)
    with study_folder(out_dir, scheduler, STATE_FILE, "falsification folder") as client:
        t0, cpu0 = wallclock.perf_counter(), _children_cpu()
        batch = max(1, workers or os.cpu_count() or 1) if client is None else \
            max(1, sum(client.nthreads().values()))
        trials = Trials(study, out_dir)
        _keep_earlier(trials)
        storage = f"sqlite:///{out_dir / STORAGE_FILE}"
        bar = CaseProgress(budget * len(names), progress, label="falsify")
        results = [search(n, study, trials, budget, batch, workers, client, bar, storage) for n in names]
        state = {"study_file": str(Path(study_file).resolve()), "budget": budget, "workers": batch,
                 "objectives": list(study.table.objectives), "fail_below": study.table.fail_below,
                 "searches": results}
        first = f"objective.{study.table.objectives[0]}"
        ranked = [r for r in trials.rows if r["search"] != "shrink" and not math.isnan(r[first])]
        worst = min(ranked, key=lambda r: r[first]) if ranked else None
        if worst is not None:
            point = _point(worst, study)
            write_text(out_dir / WORST_FILE, scenario_text(study, point, _header(study, worst, first)))
            state["worst"] = {"search": worst["search"], "trial": worst["trial"], "value": worst[first],
                              "failed": worst["failed"], "point": point, "run_dir": worst["run_dir"]}
            earlier = _earlier_state(out_dir)
            if earlier.get("shrunk") and (earlier.get("worst") or {}).get("point") == point:
                state["shrunk"] = earlier["shrunk"]   # the same worst case was shrunk by an earlier run
            elif worst["failed"] and study.table.shrink:
                shrunk = shrink(study, trials, point, batch, workers, client, bar)
                write_text(out_dir / SHRUNK_FILE, scenario_text(study, shrunk["point"], (
                    f"the smallest perturbation found that still fails (sumo-platoon falsify {study.source.name})\n"
                    f"size {shrunk['size']:.4g} (the worst case's {shrunk['size_worst']:.4g}), the sum of "
                    "|value - nominal| / (high - low)")))
                state["shrunk"] = shrunk
        bar.close()
        wall = wallclock.perf_counter() - t0
        cpu = _children_cpu() - cpu0
        ran = len(trials.rows) - trials.kept
        state["cost"] = {"simulations": ran, "wall_s": wall, "cpu_s": cpu if client is None else None,
                         "simulations_per_minute": 60.0 * ran / wall if wall > 0 else None,
                         "efficiency": cpu / (batch * wall) if client is None and wall > 0 and ran else None,
                         "load_average_15min": os.getloadavg()[2] if hasattr(os, "getloadavg") else None}
        # the cost of every run of the command into this folder, this one last
        state["sessions"] = list(_earlier_state(out_dir).get("sessions") or []) + [state["cost"]]
        write_json(out_dir / STATE_FILE, state)
        return state


def _earlier_state(out_dir: Path) -> dict:
    """``falsify.json`` of an earlier run of the command into the folder ({}: none)."""
    try:
        return json.loads((out_dir / STATE_FILE).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


def _keep_earlier(trials: Trials) -> None:
    """The rows of ``trials.csv`` an earlier run of the command wrote (a search that goes on)."""
    path = trials.out_dir / TRIALS_FILE
    if path.is_file():
        earlier = pd.read_csv(path)
        trials.rows = [r for r in earlier.to_dict("records") if r["search"] != "shrink"]
        trials.kept = len(trials.rows)


def _header(study: FalsifyStudy, worst: dict, first: str) -> str:
    return (f"the worst case of sumo-platoon falsify {study.source.name}: search {worst['search']}, trial "
            f"{worst['trial']}\n{first.split('.', 1)[1]} robustness {worst[first]!r} "
            f"({'fails' if worst['failed'] else 'holds'}); sumo-platoon run reproduces it")


def _children_cpu() -> float:
    """CPU time [s] of the child processes that ended so far (the cases' runs)."""
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime
