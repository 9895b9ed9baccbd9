"""Scenario files (TOML): schema, defaults, validation, resolution.

Every key the plugin understands is declared once in :data:`SCHEMA` with its
type, default, allowed range and unit.  :func:`load_scenario` checks a file
against it and reports *all* problems at once as one line each (file, key,
what is allowed) in a :class:`ScenarioError`; the CLI turns that into exit
status 2 without a traceback.
"""
from __future__ import annotations

import copy
import difflib
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

from .control import DECAY_LAWS

REQUIRED = object()


class ScenarioError(ValueError):
    """One or more problems in a scenario file; ``problems`` holds one line each."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


@dataclass(frozen=True)
class Key:
    """One scenario key: expected type, default (or REQUIRED), check, unit, doc."""

    type: type | tuple
    default: Any = REQUIRED
    check: Callable[[Any], str | None] | None = None
    unit: str = ""
    doc: str = ""


def positive(v):
    return None if v > 0 and math.isfinite(v) else "must be a finite number > 0"


def non_negative(v):
    return None if v >= 0 and math.isfinite(v) else "must be a finite number >= 0"


def finite(v):
    return None if math.isfinite(v) else "must be a finite number"


def one_of(*choices):
    def check(v):
        return None if v in choices else "must be one of " + ", ".join(f'"{c}"' for c in choices)
    return check


def at_least(lo):
    def check(v):
        return None if v >= lo else f"must be >= {lo}"
    return check


def between(lo, hi):
    def check(v):
        return None if lo <= v <= hi else f"must be between {lo} and {hi}"
    return check


def step_length_ok(v):
    # SUMO keeps time in whole milliseconds
    if not (0 < v <= 60 and math.isfinite(v)):
        return "must be a number > 0 and <= 60"
    if abs(v * 1000 - round(v * 1000)) > 1e-6:
        return "must be a whole number of milliseconds (SUMO's time resolution)"
    return None


def sumo_id(v):
    if not v or not all(c.isalnum() or c in "_-" for c in v) or not v.isascii():
        return "must be a non-empty ASCII name of letters, digits, '_' or '-'"
    return None


def nonempty_str_list(v):
    if not v:
        return "must list at least one edge id"
    if not all(isinstance(s, str) and s for s in v):
        return "must be a list of non-empty strings (edge ids)"
    return None


def _file_list(v):
    if not all(isinstance(s, str) and s for s in v):
        return "must be a list of file names (strings)"
    return None


#: Tables whose list-of-files keys are resolved relative to the scenario file.
FILE_LIST_KEYS = {"traffic": ("routes", "additional")}

#: Controller models accepted by ``[controller] model``; other modules add theirs.
CONTROLLER_MODELS = ["paper"]

SCHEMA: dict[str, dict[str, Key]] = {
    "simulation": {
        "step_length": Key(float, 0.1, step_length_ok, "s", "SUMO step length"),
        "end": Key(float, REQUIRED, between(0.001, 1e7), "s", "simulation end time"),
        "integrator": Key(str, "euler", one_of("euler", "ballistic"), "",
                          "SUMO position update: euler (x += v_new*dt) or ballistic"),
        "seed": Key(int, 42, None, "", "SUMO random seed"),
        "on_vehicle_lost": Key(str, "continue", one_of("continue", "stop"), "",
                               "what a platoon vehicle that leaves SUMO without arriving does to the run"),
        "on_collision": Key(str, "continue", one_of("continue", "stop"), "",
                            "what a physical contact between vehicles does to the run"),
    },
    "network": {
        "net": Key(str, None, None, "", "existing .net.xml (relative to the scenario file)"),
        "nodes": Key(str, None, None, "", "plain SUMO nodes XML for netconvert"),
        "edges": Key(str, None, None, "", "plain SUMO edges XML for netconvert"),
    },
    "route": {
        "edges": Key(list, REQUIRED, nonempty_str_list, "", "edge ids in driving order"),
    },
    "platoon": {
        "id": Key(str, "platoon", sumo_id, "", "prefix of the SUMO vehicle ids (<id>.1 is the leader)"),
        "vehicles": Key(int, REQUIRED, between(1, 100_000), "", "number of vehicles n"),
        "time_headway": Key(float, REQUIRED, positive, "s", "constant time headway T"),
        "speed": Key(float, None, non_negative, "m/s",
                     "initial speed of every vehicle; omitted: each starts on the target curve, at v_d(x)"),
        "leader_position": Key(float, REQUIRED, finite, "m", "leader's front bumper along the route"),
        "lane": Key(int, 0, at_least(0), "", "lane index on the route's edges"),
        "vehicle_length": Key(float, 5.0, positive, "m", "vehicle length"),
        "perturbations": Key(list, [], None, "", "list of {vehicle, dx, dv} tables"),
        "leader": Key(str, "platoon", one_of("platoon", "radar"), "",
                      "who each member follows: the member ahead, or SUMO's vehicle ahead within sensor_range"),
        "sensor_range": Key(float, 150.0, positive, "m", "radar range (leader = \"radar\")"),
        "change_lanes": Key(bool, False, None, "",
                            "let the platoon move, as a whole, off a lane that ends or is closed on the route"),
        "move_before": Key(float, 400.0, positive, "m",
                           "how far before the end of a closed lane the platoon may start its move"),
        "move_decel": Key(float, 4.5, positive, "m/s^2",
                          "braking the platoon may use to wait for a gap before a closed lane's end, "
                          "and that the gap check assumes for everybody"),
        "safety_decel": Key(float, None, non_negative, "m/s^2",
                            "collision-avoidance speed cap (0: off); omitted: 9 with the radar, off otherwise"),
    },
    "profile": {
        "ramp_length": Key(float, 500.0, non_negative, "m", "length of the ramp replacing each limit change"),
        "limit_change_time": Key(float, 0.0, non_negative, "s",
                                 "time over which v_d moves to a profile rebuilt after a limit change (0: at once)"),
    },
    "controller": {
        "model": Key(str, "paper", lambda v: one_of(*CONTROLLER_MODELS)(v), "", "who drives the platoon"),
        **{f"{err}_{name}": key for err, scale_unit in (("speed", "m/s"), ("spacing", "m"))
           for name, key in (
               ("law", Key(str, "linear", one_of(*DECAY_LAWS), "",
                           f"decay law of the {err} error: linear -k*e, saturated -k*clip(e, -e0, e0), "
                           "tanh -k*e0*tanh(e/e0)")),
               ("gain", Key(float, 1.0, positive, "1/s", f"decay rate k of the {err} error near 0")),
               ("scale", Key(float, 1.0, positive, scale_unit,
                             f"e0 of the saturated/tanh {err} law (the rate saturates at k*e0)")))},
        "spacing_policy": Key(str, "paper", one_of("paper", "standstill"), "",
                              "paper: x_ahead - x = T*v front to front; standstill: gap = s0 + T*v bumper to bumper"),
        "standstill_distance": Key(float, 2.0, non_negative, "m", "s0 of the standstill policy"),
        "discretization": Key(str, "plain", one_of("plain", "step_exact"), "",
                              "plain: setSpeed(v + u*dt); step_exact: the active error lands on its law's "
                              "exact value after one step of SUMO's position update"),
        "overrides": Key(list, [], None, "", "list of {vehicle, <law key> = value} tables for single vehicles"),
        "initial_state": Key(str, "shared", one_of("shared", "equilibrium"), "",
                             "shared: every model starts from the paper's initial state; equilibrium: a SUMO "
                             "model starts on its own steady-state gap at the same speed (measured by a "
                             "two-vehicle SUMO run)"),
    },
    "actuator": {
        "max_accel": Key(float, None, positive, "m/s^2", "acceleration limit (omitted: none)"),
        "max_decel": Key(float, None, positive, "m/s^2", "braking limit, a positive number (omitted: none)"),
        "lag": Key(float, 0.0, non_negative, "s", "time constant tau of a first-order actuator lag (0: none)"),
    },
    "sensor": {
        "gap_noise": Key(float, 0.0, non_negative, "m", "standard deviation of the measured gap"),
        "speed_noise": Key(float, 0.0, non_negative, "m/s", "standard deviation of the measured speeds"),
        "delay": Key(float, 0.0, non_negative, "s", "measurement delay (rounded to whole steps)"),
        "seed": Key(int, 0, None, "", "seed of the sensor noise"),
    },
    "traffic": {
        "routes": Key(list, [], _file_list, "",
                      "SUMO route files with background vehicles or flows, any SUMO model"),
        "additional": Key(list, [], _file_list, "",
                          "SUMO additional files (variable speed signs, detectors, ...)"),
    },
    "output": {
        "parquet": Key(bool, True, None, "", "also write trajectories.parquet (needs pyarrow)"),
        "log_every": Key(int, 1, at_least(1), "", "log every k-th step"),
        "vehicles": Key(list, None, None, "", "1-based indices of the vehicles to log (omitted: all)"),
        "csv": Key(bool, True, None, "", "write trajectories.csv (false: Parquet only, much cheaper)"),
    },
    "detectors": {
        "enabled": Key(bool, True, None, "", "place SUMO detectors and validate the steady state"),
        "list": Key(list, [], None, "",
                    "detectors {position, kind, length, period, window, id} (see detectors.DETECTOR_KEYS); "
                    "empty: the default set"),
        "e1_period": Key(float, None, positive, "s", "E1 aggregation period (default 10*T)"),
        "e2_period": Key(float, None, positive, "s", "E2 aggregation period (default T)"),
        "e2_length": Key(float, None, positive, "m", "E2 length (default a whole number of spacings T*v_d)"),
        "spacing_policy": Key(str, "front_to_front", one_of("front_to_front", "bumper"), "",
                              "spacing of the prediction: T*v front to front (the paper) or s0 + L + T*v"),
        "standstill_gap": Key(float, 0.0, non_negative, "m", "s0 of the bumper spacing policy"),
        "flow_tolerance": Key(float, 0.01, positive, "", "relative flow error that passes"),
        "density_tolerance": Key(float, 0.02, positive, "", "relative density error that passes"),
    },
}

PERTURBATION_KEYS = {
    "vehicle": Key(int, REQUIRED, at_least(1), "", "1-based vehicle index (1 = leader)"),
    "dx": Key(float, 0.0, finite, "m", "added to the vehicle's initial position (+ is forward)"),
    "dv": Key(float, 0.0, finite, "m/s", "added to the vehicle's initial speed"),
}


def _type_ok(value, typ) -> bool:
    if typ is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if typ is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, typ)


def _type_name(typ) -> str:
    return {float: "a number", int: "an integer", str: "a string", bool: "true or false",
            list: "a list", dict: "a table"}.get(typ, str(typ))


def _check_table(where: str, table: dict, keys: dict[str, Key], problems: list[str]) -> dict:
    """Validate one table against its keys; return it with defaults filled in."""
    out = {}
    for name in table:
        if name not in keys:
            near = difflib.get_close_matches(name, keys, n=1)
            hint = f" (did you mean '{near[0]}'?)" if near else f" (allowed: {', '.join(keys)})"
            problems.append(f"{where}.{name}: unknown key{hint}")
    for name, key in keys.items():
        if name not in table:
            if key.default is REQUIRED:
                unit = f" [{key.unit}]" if key.unit else ""
                problems.append(f"{where}.{name}: missing; required: {key.doc}{unit}")
            else:
                out[name] = copy.deepcopy(key.default)
            continue
        value = table[name]
        if not _type_ok(value, key.type):
            problems.append(f"{where}.{name}: must be {_type_name(key.type)}, got {value!r}")
            continue
        if key.type is float:
            value = float(value)
        if key.check:
            msg = key.check(value)
            if msg:
                unit = f" [{key.unit}]" if key.unit else ""
                problems.append(f"{where}.{name}: {msg}{unit}, got {value!r}")
                continue
        out[name] = value
    return out


def validate(raw: dict, source: str = "<scenario>") -> dict:
    """Check a parsed scenario dict; return it resolved (all defaults filled in).

    Raises :class:`ScenarioError` listing every problem.  File existence and
    network consistency are checked by :func:`resolve_paths` and the runner.
    """
    problems: list[str] = []
    for table in raw:
        if table not in SCHEMA and table != "platoons":
            near = difflib.get_close_matches(table, SCHEMA, n=1)
            hint = f" (did you mean [{near[0]}]?)" if near else f" (allowed: {', '.join(SCHEMA)})"
            problems.append(f"{source}: [{table}]: unknown table{hint}")
    out: dict[str, dict] = {}
    for table, keys in SCHEMA.items():
        if table == "platoon":
            continue   # checked by _check_platoons, with its perturbations
        given = raw.get(table, {})
        if not isinstance(given, dict):
            problems.append(f"{source}: [{table}] must be a table, got {given!r}")
            given = {}
        sub: list[str] = []
        out[table] = _check_table(f"[{table}]", given, keys, sub)
        problems += [f"{source}: {p}" for p in sub]

    net = out["network"]
    if net.get("net") is None and (net.get("nodes") is None or net.get("edges") is None):
        problems.append(f"{source}: [network]: give either 'net' (a .net.xml) or both 'nodes' and 'edges'")
    if net.get("net") is not None and (net.get("nodes") is not None or net.get("edges") is not None):
        problems.append(f"{source}: [network]: give 'net' or 'nodes' + 'edges', not both")

    out["platoons"] = _check_platoons(raw, out, source, problems)

    chosen = out["output"].get("vehicles")
    sizes = [q.get("vehicles") for q in out["platoons"] or []]
    n = max((v for v in sizes if isinstance(v, int)), default=None)  # indices count within each platoon
    if chosen is not None and isinstance(n, int):
        if not all(isinstance(i, int) and not isinstance(i, bool) and 1 <= i <= n for i in chosen):
            problems.append(f"{source}: [output].vehicles: must list vehicle indices 1..{n}, got {chosen!r}")
    if out["output"].get("csv") is False and out["output"].get("parquet") is False:
        problems.append(f"{source}: [output].csv: false needs parquet = true (else no trajectories are written)")
    ctl = out["controller"]
    overrides = []
    law_keys = {"vehicle": PERTURBATION_KEYS["vehicle"]} | {
        k: v for k, v in SCHEMA["controller"].items() if k.startswith(("speed_", "spacing_")) and k != "spacing_policy"}
    for j, ov in enumerate(ctl.get("overrides", [])):
        where = f"[controller].overrides[{j}]"
        if not isinstance(ov, dict):
            problems.append(f"{source}: {where}: must be a table with vehicle and law keys")
            continue
        sub = []
        given = {k: v for k, v in ov.items()}
        q = _check_table(where, given, {k: (v if k == "vehicle" else Key(v.type, None, v.check, v.unit, v.doc))
                                        for k, v in law_keys.items()}, sub)
        problems += [f"{source}: {s}" for s in sub]
        if "vehicle" in q and isinstance(n, int) and q["vehicle"] > n:
            problems.append(f"{source}: {where}.vehicle: must name a vehicle 1..{n}, got {q['vehicle']}")
        overrides.append({k: v for k, v in q.items() if v is not None})
    if "overrides" in ctl:
        ctl["overrides"] = overrides

    sim = out["simulation"]
    if "step_length" in sim and "end" in sim:
        steps = sim["end"] / sim["step_length"]
        if steps < 1:
            problems.append(f"{source}: [simulation].end: must be at least one step_length "
                            f"({sim['step_length']} s), got {sim['end']}")
        elif abs(steps - round(steps)) > 1e-6 * max(steps, 1):
            problems.append(f"{source}: [simulation].end: must be a whole number of steps of "
                            f"{sim['step_length']} s, got {sim['end']} ({steps:.3f} steps)")
    if problems:
        raise ScenarioError(problems)
    return out


def _check_platoon(where: str, given: dict, source: str, problems: list[str]) -> dict:
    """One platoon table (``[platoon]`` or an entry of ``[[platoons]]``), with its perturbations."""
    sub: list[str] = []
    pl = _check_table(where, given, SCHEMA["platoon"], sub)
    problems += [f"{source}: {p}" for p in sub]
    perts = []
    for j, p in enumerate(pl.get("perturbations", [])):
        at = f"{where}.perturbations[{j}]"
        if not isinstance(p, dict):
            problems.append(f"{source}: {at}: must be a table with vehicle, dx, dv")
            continue
        sub = []
        q = _check_table(at, p, PERTURBATION_KEYS, sub)
        problems += [f"{source}: {s}" for s in sub]
        n = pl.get("vehicles")
        if "vehicle" in q and isinstance(n, int) and q["vehicle"] > n:
            problems.append(f"{source}: {at}.vehicle: must name a vehicle 1..{n}, got {q['vehicle']}")
        perts.append(q)
    if "perturbations" in pl:
        pl["perturbations"] = perts
    return pl


def _check_platoons(raw: dict, out: dict, source: str, problems: list[str]) -> list[dict]:
    """``[platoon]`` (one platoon) or ``[[platoons]]`` (several, each with its own id, T, lane...)."""
    if "platoons" not in raw:
        given = raw.get("platoon", {})
        if not isinstance(given, dict):
            problems.append(f"{source}: [platoon] must be a table, got {given!r}")
            given = {}
        out["platoon"] = _check_platoon("[platoon]", given, source, problems)
        return [out["platoon"]]
    given = raw["platoons"]
    if "platoon" in raw:
        problems.append(f"{source}: [platoon] and [[platoons]]: give one platoon as [platoon] "
                        f"or several as [[platoons]], not both")
    if not isinstance(given, list) or not given or not all(isinstance(t, dict) for t in given):
        problems.append(f"{source}: [[platoons]]: must be an array of tables, one per platoon")
        out["platoon"] = {}
        return []
    platoons = [_check_platoon(f"[[platoons]][{j}]", t, source, problems) for j, t in enumerate(given)]
    ids = [p.get("id") for p in platoons]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        problems.append(f"{source}: [[platoons]].id: every platoon needs its own id, "
                        f"{', '.join(repr(d) for d in dup)} is used more than once")
    out["platoon"] = platoons[0]
    return platoons


#: Prefix of a path inside the installed eclipse-sumo package (its SUMO_HOME).
SUMO_PREFIX = "sumo:"


def resolve_file(scenario: Path, rel: str) -> Path:
    """A scenario's file path: ``sumo:tools/game/...`` is looked up in the installed
    eclipse-sumo wheel (``sumo.SUMO_HOME``) at run time; anything else is relative to
    the scenario file."""
    if rel.startswith(SUMO_PREFIX):
        try:
            import sumo  # the eclipse-sumo wheel, no simulation started
        except ImportError:
            return Path(rel)
        return (Path(sumo.SUMO_HOME) / rel[len(SUMO_PREFIX):]).resolve()
    return (scenario.parent / rel).resolve()


def load_scenario(path: str | Path, overrides: dict | None = None) -> dict:
    """Read, override (dotted keys such as ``simulation.end``) and validate a scenario file.

    File paths in ``[network]`` are made absolute relative to the scenario file
    and checked for existence.  The result carries ``_source`` (the file).
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError([f"{path}: scenario file not found"]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError([f"{path}: cannot read scenario file ({exc})"]) from None
    try:
        raw = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([f"{path}: not valid TOML: {exc}"]) from None
    for dotted, value in (overrides or {}).items():
        apply_override(raw, dotted, value)
    sc = validate(raw, str(path))
    problems = []
    for key in ("net", "nodes", "edges"):
        rel = sc["network"].get(key)
        if rel is None:
            continue
        full = resolve_file(path, rel)
        if not full.is_file():
            problems.append(f"{path}: [network].{key}: file not found: {full}")
        sc["network"][key] = str(full)
    for table, keys in FILE_LIST_KEYS.items():
        for key in keys:
            files = []
            for rel in sc[table].get(key, []):
                full = resolve_file(path, rel)
                if not full.is_file():
                    problems.append(f"{path}: [{table}].{key}: file not found: {full}")
                files.append(str(full))
            sc[table][key] = files
    if problems:
        raise ScenarioError(problems)
    sc["_source"] = str(path.resolve())
    return sc


def parse_value(text: str):
    """A command-line value as TOML (``1.5``, ``true``, ``[1, 2]``, ``"x"``); bare words stay strings."""
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_assignments(items) -> dict:
    """``["platoon.vehicles=10", ...]`` -> ``{"platoon.vehicles": 10, ...}``; a ValueError names a bad item."""
    out = {}
    for item in items or []:
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ValueError(f"{item}: expected KEY=VALUE, for example platoon.vehicles=10")
        out[key.strip()] = parse_value(value.strip())
    return out


def apply_override(raw: dict, dotted: str, value) -> None:
    """Set ``raw[table][key] = value`` for a dotted key ``table.key``."""
    parts = dotted.split(".")
    node = raw
    for p in parts[:-1]:
        node = node.setdefault(p, {})
    node[parts[-1]] = value


from . import models as _models  # noqa: E402,F401  (adds SUMO's car-following models to CONTROLLER_MODELS)
