"""The falsification study file (``sumo-platoon falsify STUDY.toml``): what to search, over which space.

A study names a base scenario, fixed overrides of it and the space a search explores::

    [falsify]
    scenario = "base.toml"           # relative to the study file
    objectives = ["gap"]             # gap, ttc, rss or string (analysis.robustness); the first decides
    samplers = ["tpe", "random"]     # each its own search of --budget simulations
    seed = 1

    [set]                            # every trial: dotted keys, as in a sweep
    "sensor.delay" = 0.3

    [space]                          # each searched key: [low, high], or a table {low, high, nominal}
    "script.segments[0].accel" = [-9.0, 0.0]
    "platoon.perturbations[0].dx" = [-10.0, 10.0]

A key's ``name[j]`` steps into entry j of a list of tables (:func:`~.loader.apply_override`).  Integer bounds
search integers.  A key's nominal value, its unperturbed one, is what the base scenario (with ``[set]``) gives
it, unless the table says; shrinking a failure moves the keys back towards it.

:func:`load_study` checks the file, and every key of the space at its bounds against the scenario schema,
before anything runs: every problem is one line naming the study file and the key.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

from .loader import ScenarioError, _indexed, check_table, load_scenario, read_toml
from .schema import REQUIRED, at_least, between, finite, key

SAMPLERS = ("tpe", "cmaes", "random")
STUDY_KEYS = ("falsify", "set", "space")


def _objectives(v):
    # which names exist is sumo_platoon.analysis.robustness's (the falsifier checks them before it runs)
    return None if v and all(isinstance(o, str) and o for o in v) else "must list one or more objectives"


def _samplers(v):
    if not v or not all(s in SAMPLERS for s in v) or len(set(v)) < len(v):
        return "must list one or more of " + ", ".join(f'"{s}"' for s in SAMPLERS) + ", each once"
    return None


_objectives.rule = "gap, ttc, rss, string (sumo_platoon.analysis.robustness)"
_samplers.rule = ", ".join(SAMPLERS)


@dataclass(frozen=True)
class FalsifyTable:
    """``[falsify]``: the base scenario, what is minimised and by which searches."""

    scenario: str = key(REQUIRED, None, "", "the base scenario file, relative to the study file")
    objectives: tuple[str, ...] = key(("gap",), _objectives, "",
                                      "the signed robustness minimised (sumo_platoon.analysis.robustness): gap, "
                                      "ttc, rss or string; several: a search of them all, the first decides")
    samplers: tuple[str, ...] = key(("tpe", "random"), _samplers, "",
                                    "the searches, each with the whole budget: tpe and cmaes (optuna's TPE and "
                                    "CMA-ES), random (uniform, the baseline)")
    seed: int = key(0, at_least(0), "", "the searches' seed")
    startup_trials: int = key(5, at_least(1), "", "random trials before TPE or CMA-ES models the objective")
    fail_below: float = key(0.0, finite, "", "a trial fails where its first objective is below this")
    stop_at_failure: bool = key(False, None, "", "end each search at its first failure")
    shrink: bool = key(True, None, "", "shrink the worst failure: the smallest perturbation that still fails")
    shrink_rounds: int = key(4, between(0, 30), "", "rounds of the line search towards the nominal values")


@dataclass(frozen=True)
class Bound:
    """One searched key: its bounds, whether it is an integer, its nominal (unperturbed) value."""

    key: str
    low: float
    high: float
    integer: bool
    nominal: float

    def clip(self, value: float) -> float:
        """``value`` inside the bounds (an integer key's: rounded)."""
        return _clipped(value, self.low, self.high, self.integer)


@dataclass(frozen=True)
class FalsifyStudy:
    """A checked study: its table, the base scenario (absolute), the fixed overrides and the space."""

    source: Path
    table: FalsifyTable
    scenario: Path
    fixed: dict
    space: tuple[Bound, ...]

    def overrides(self, values: dict) -> dict:
        """The dotted keys of a trial: ``[set]``, then the searched values."""
        return dict(self.fixed) | dict(values)

    def nominal(self) -> dict:
        return {b.key: b.nominal for b in self.space}


def _flatten(table: dict, prefix: str = "") -> dict:
    """``{"platoon": {"time_headway": 1}}`` -> ``{"platoon.time_headway": 1}`` (quoted dotted keys stay)."""
    out = {}
    for k, v in table.items():
        if isinstance(v, dict) and not ({"low", "high"} <= set(v)):
            out |= _flatten(v, f"{prefix}{k}.")
        else:
            out[f"{prefix}{k}"] = v
    return out


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _bound(where: str, name: str, value, problems: list[str]):
    """(low, high, nominal or None, integer) of one [space] entry, or None with its problem."""
    nominal = None
    if isinstance(value, dict):
        extra = set(value) - {"low", "high", "nominal"}
        if extra:
            problems.append(f"{where}.{name}: unknown key {sorted(extra)[0]!r} (allowed: low, high, nominal)")
            return None
        low, high, nominal = value.get("low"), value.get("high"), value.get("nominal")
    elif isinstance(value, list) and len(value) == 2:
        low, high = value
    else:
        problems.append(f"{where}.{name}: must be [low, high] or {{ low = ..., high = ..., nominal = ... }}, "
                        f"got {value!r}")
        return None
    if not (_number(low) and _number(high)) or (nominal is not None and not _number(nominal)):
        problems.append(f"{where}.{name}: low, high (and nominal) must be finite numbers, got {value!r}")
        return None
    if low > high:
        problems.append(f"{where}.{name}: low {low!r} > high {high!r}: give [low, high] with low <= high")
        return None
    if nominal is not None and not low <= nominal <= high:
        problems.append(f"{where}.{name}: nominal {nominal!r} must lie in [{low!r}, {high!r}]")
        return None
    return float(low), float(high), nominal, isinstance(low, int) and isinstance(high, int)


def _resolved(sc_dict: dict, dotted: str):
    """The value a checked scenario (``Scenario.to_dict()``) gives a dotted key (``name[j]`` steps into lists);
    None where it has none."""
    node = sc_dict
    for part in dotted.split("."):
        name, index = _indexed(dotted, part)
        if not isinstance(node, dict) or name not in node:
            return None
        node = node[name]
        if index is not None:
            if not isinstance(node, list) or not -len(node) <= index < len(node):
                return None
            node = node[index]
    return node


def load_study(path: str | Path, fixed: dict | None = None) -> FalsifyStudy:
    """Read and check a study file (``fixed``: dotted keys added to its ``[set]``); every problem (the study's and
    those of the scenario at the space's bounds) is a line of one :class:`ScenarioError`."""
    path = Path(path)
    raw = read_toml(path, "falsification study")
    problems = [f"{path}: [{k}]: unknown table (allowed: {', '.join(STUDY_KEYS)})" for k in raw if k not in STUDY_KEYS]
    sub: list[str] = []
    table = check_table("[falsify]", raw.get("falsify") or {}, FalsifyTable, sub)
    problems += [f"{path}: {p}" for p in sub]
    fixed = _flatten(raw.get("set") or {}) | dict(fixed or {})
    given = _flatten(raw.get("space") or {})
    if not given:
        problems.append(f"{path}: [space]: must name at least one key to search, as \"table.key\" = [low, high]")
    bounds = {}
    for name, value in given.items():
        b = _bound(f"{path}: [space]", name, value, problems)
        if b is not None:
            bounds[name] = b
    if problems:
        raise ScenarioError(problems)
    scenario = (path.parent / table["scenario"]).resolve()
    base = _check_at_bounds(path, scenario, fixed, bounds)
    space = []
    for name, (low, high, nominal, integer) in bounds.items():
        if nominal is None:
            at = _resolved(base, name)
            nominal = at if _number(at) else (low + high) / 2
        space.append(Bound(name, low, high, integer, _clipped(nominal, low, high, integer)))
    return FalsifyStudy(path, FalsifyTable(**table), scenario, fixed, tuple(space))


def _clipped(v: float, low: float, high: float, integer: bool):
    v = min(max(float(v), low), high)
    return int(round(v)) if integer else v


def _check_at_bounds(path: Path, scenario: Path, fixed: dict, bounds: dict) -> dict:
    """The base scenario with ``[set]`` (as a dict), after checking it with every searched key at each bound."""
    def where(line: str) -> str:
        return line if line.startswith(str(scenario)) else f"{scenario}: {line}"

    try:
        base = load_scenario(scenario, fixed).to_dict()
    except ScenarioError as exc:
        raise ScenarioError([f"{path}: the base scenario with [set]: {where(p)}" for p in exc.problems]) from None
    problems = []
    for name, (low, high, _, integer) in bounds.items():   # each key alone: its problems are its own
        for value in [int(v) if integer else v for v in ((low, high) if low != high else (low,))]:
            try:
                load_scenario(scenario, fixed | {name: value})
            except ScenarioError as exc:
                problems += [f"{path}: [space].{name} = {value!r}: {where(p)}" for p in exc.problems]
                break
    if problems:
        raise ScenarioError(list(dict.fromkeys(problems)))
    return base
