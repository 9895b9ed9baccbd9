"""Reading scenario files (TOML): validation against the schema, overrides, paths.

:func:`load_scenario` checks a file against :mod:`~sumo_platoon.scenario.schema`
and reports *all* problems at once as one line each (file, key, what is
allowed) in a :class:`ScenarioError`; the CLI turns that into exit status 2
without a traceback.  What it returns is a frozen
:class:`~sumo_platoon.scenario.model.Scenario`.
"""
from __future__ import annotations

import dataclasses
import difflib
import tomllib
from pathlib import Path

from ..control.user_law import LawError, import_law
from .model import Scenario
from .schema import (ARRAY_TABLES, OPTIONAL_TABLES, FILE_LIST_KEYS, REQUIRED, SCRIPT_TABLES, TABLES, ControllerTable,
                     MotionKeys, default, keys_of)
from .sumocfg import SumoConfigError, read_sumocfg


class ScenarioError(ValueError):
    """One or more problems in a scenario file; ``problems`` holds one line each."""

    def __init__(self, problems: list[str]):
        self.problems = list(problems)
        super().__init__("\n".join(self.problems))


def _type_ok(value, typ) -> bool:
    if typ is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if typ is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, typ)


def _type_name(typ) -> str:
    return {float: "a number", int: "an integer", str: "a string", bool: "true or false",
            list: "a list", dict: "a table"}.get(typ, str(typ))


def _unknown(where: str, name: str, allowed, problems: list[str], table: bool = False) -> None:
    near = difflib.get_close_matches(name, allowed, n=1)
    if table:
        hint = f" (did you mean [{near[0]}]?)" if near else f" (allowed: {', '.join(allowed)})"
        problems.append(f"{where}: [{name}]: unknown table{hint}")
    else:
        hint = f" (did you mean '{near[0]}'?)" if near else f" (allowed: {', '.join(allowed)})"
        problems.append(f"{where}.{name}: unknown key{hint}")


def check_table(where: str, given: dict, table: type, problems: list[str]) -> dict:
    """Check one table against its declaration; return its values with defaults filled in.

    A list of tables (perturbations, overrides, detectors) comes back as a
    tuple of checked dicts; a list of values as a tuple.
    """
    keys = keys_of(table)
    out: dict = {}
    for name in given:
        if name not in keys:
            _unknown(where, name, keys, problems)
    for name, spec in keys.items():
        k = spec.key
        if name not in given:
            if k.default is REQUIRED:
                unit = f" [{k.unit}]" if k.unit else ""
                problems.append(f"{where}.{name}: missing; required: {k.doc}{unit}")
            else:
                out[name] = k.default
            continue
        value = given[name]
        if not _type_ok(value, spec.type):
            problems.append(f"{where}.{name}: must be {_type_name(spec.type)}, got {value!r}")
            continue
        if spec.type is float:
            value = float(value)
        if k.check:
            msg = k.check(value)
            if msg:
                unit = f" [{k.unit}]" if k.unit else ""
                problems.append(f"{where}.{name}: {msg}{unit}, got {value!r}")
                continue
        if spec.table is not None:
            entries = []
            for j, entry in enumerate(value):
                at = f"{where}.{name}[{j}]"
                if not isinstance(entry, dict):
                    problems.append(f"{at}: must be a table with {', '.join(keys_of(spec.table))}")
                    continue
                entries.append(check_table(at, entry, spec.table, problems))
            value = tuple(entries)
        elif spec.type is list:
            value = tuple(float(v) for v in value) if spec.element is float else tuple(value)
        out[name] = value
    return out


def _build(table: type, values: dict):
    """The table object of checked values (nested lists of tables included)."""
    args = {}
    for name, spec in keys_of(table).items():
        v = values.get(name)
        if spec.table is not None and v is not None:
            v = tuple(_build(spec.table, e) for e in v)
        args[name] = v
    return table(**args)


def validate(raw: dict, source: str = "<scenario>") -> Scenario:
    """Check a parsed scenario dict (the file's shape); return the typed :class:`Scenario`.

    Raises :class:`ScenarioError` listing every problem.  File existence and
    network consistency are checked by :func:`load_scenario` and the run.
    """
    problems: list[str] = []
    for name in raw:
        if name not in TABLES and name != "platoons":
            _unknown(source, name, TABLES, problems, table=True)
    out: dict[str, dict] = {}
    no_platoon = "platoon" not in raw and raw.get("platoons") in (None, [])
    # with automated traffic alone every vehicle drives its own route: [route] is only the theorem's reference
    route_optional = raw.get("automation") is not None and no_platoon
    for name, table in TABLES.items():
        if name == "platoon" or name in ARRAY_TABLES or (raw.get(name) is None and (
                name in OPTIONAL_TABLES or (name == "route" and route_optional))):
            continue   # one [platoon] or several [[platoons]], [[scripted]]: below; an optional table left out
        given = raw.get(name, {})
        if not isinstance(given, dict):
            problems.append(f"{source}: [{name}] must be a table, got {given!r}")
            given = {}
        sub: list[str] = []
        out[name] = check_table(f"[{name}]", given, table, sub)
        problems += [f"{source}: {p}" for p in sub]

    net = out["network"]
    if net.get("net") is None and (net.get("nodes") is None or net.get("edges") is None):
        problems.append(f"{source}: [network]: give either 'net' (a .net.xml), both 'nodes' and 'edges', "
                        "or a 'sumocfg' with a net-file")
    if net.get("net") is not None and (net.get("nodes") is not None or net.get("edges") is not None):
        problems.append(f"{source}: [network]: give 'net' or 'nodes' + 'edges', not both")

    automation = out.get("automation")
    platoons = [] if automation is not None and no_platoon else _check_platoons(raw, source, problems)
    if automation is not None:
        _check_automation(automation, set(raw["automation"]), platoons, out, source, problems)
    sizes = [p.get("vehicles") for p in platoons]
    n = max((v for v in sizes if isinstance(v, int)), default=None)  # indices count within each platoon
    _check_indices(out, n, source, problems)
    _check_detectors(out["detectors"], source, problems)
    _check_compensation(out, platoons, source, problems)
    _check_where(raw, out, bool(platoons), automation is not None, source, problems)
    _check_law(out["controller"], source, problems)
    scripted = _check_scripted(raw, out, platoons, source, problems)

    sim = out["simulation"]
    asl = out["controller"].get("action_step_length")
    if asl is not None and "step_length" in sim:
        k = asl / sim["step_length"]
        if abs(k - round(k)) > 1e-6 * max(k, 1):
            problems.append(f"{source}: [controller].action_step_length: must be a whole number of steps of "
                            f"{sim['step_length']} s, got {asl}")
    if "step_length" in sim and "end" in sim and "begin" in sim:
        begin = sim["begin"]   # SUMO's end is a time, not a duration
        steps = (sim["end"] - begin) / sim["step_length"]
        if steps < 1:
            after = f" after begin ({begin:g} s)" if begin else ""
            problems.append(f"{source}: [simulation].end: must be at least one step_length "
                            f"({sim['step_length']} s){after}, got {sim['end']}")
        elif abs(steps - round(steps)) > 1e-6 * max(steps, 1):
            problems.append(f"{source}: [simulation].end: must be a whole number of steps of "
                            f"{sim['step_length']} s, got {sim['end']} ({steps:.3f} steps)")
    if problems:
        raise ScenarioError(problems)
    tables = {name: _build(TABLES[name], values) for name, values in out.items()}
    tables.setdefault("automation", None)
    tables.setdefault("script", None)
    tables.setdefault("route", None)
    return Scenario(platoons=tuple(_build(TABLES["platoon"], p) for p in platoons), source=source,
                    scripted=tuple(_build(TABLES["scripted"], v) for v in scripted), **tables)


def _check_motion(where: str, given: dict, motion: dict, problems: list[str]) -> None:
    """A speed profile in time (:class:`~.schema.MotionKeys`): segments in increasing time; the sinusoid's keys only
    with an amplitude."""
    ats = [seg.get("at") for seg in motion.get("segments", ())]
    if all(isinstance(a, float) for a in ats) and any(b <= a for a, b in zip(ats, ats[1:])):
        problems.append(f"{where}.segments: must be in increasing 'at', got {ats}")
    if not motion.get("sine_amplitude"):
        for name in ("sine_frequency", "sine_start", "sine_cycles"):
            if name in given:
                problems.append(f"{where}.{name}: acts only with a sine_amplitude > 0")


def _check_scripted(raw: dict, out: dict, platoons: list[dict], source: str, problems: list[str]) -> list[dict]:
    """``[script]`` (a platoon leader's motion) and the ``[[scripted]]`` vehicles: ids of their own, a route to
    drive on, a lane change's keys only with ``change_lane``; returns the checked ``[[scripted]]`` entries."""
    script = out.get("script")
    ids = [p.get("id") for p in platoons]
    if script is not None:
        _check_motion(f"{source}: [script]", raw.get("script") or {}, script, problems)
        if not platoons:
            problems.append(f"{source}: [script]: {SCRIPT_TABLES['script'][1].why}")
        elif script.get("platoon") is not None and script["platoon"] not in ids:
            problems.append(f"{source}: [script].platoon: names no platoon (platoons: {', '.join(map(str, ids))}), "
                            f"got {script['platoon']!r}")
    given = raw.get("scripted", [])
    if not isinstance(given, list) or not all(isinstance(t, dict) for t in given):
        problems.append(f"{source}: [[scripted]]: must be an array of tables, one per vehicle")
        return []
    entries = []
    for j, t in enumerate(given):
        where, sub = f"[[scripted]][{j}]", []
        entry = check_table(where, t, TABLES["scripted"], sub)
        _check_motion(where, t, entry, sub)
        if entry.get("change_lane") is None:
            sub += [f"{where}.{name}: acts only with change_lane" for name in
                    ("change_at", "gap_to", "change_gap", "lateral_speed") if name in t]
        if (entry.get("gap_to") is None) != (entry.get("change_gap") is None):
            sub.append(f"{where}: gap_to and change_gap go together (the gap to which vehicle)")
        entries.append(entry)
        problems += [f"{source}: {p}" for p in sub]
    if entries and out.get("route") is None:
        problems.append(f"{source}: [[scripted]]: a scripted vehicle starts at a position on [route]: give [route]")
    names = [e.get("id") or f"scripted.{j + 1}" for j, e in enumerate(entries)]
    members = {f"{p.get('id')}.{i + 1}" for p in platoons if isinstance(p.get("vehicles"), int)
               for i in range(p["vehicles"])}
    for j, (name, e) in enumerate(zip(names, entries)):
        if names.count(name) > 1 or name in members:
            problems.append(f"{source}: [[scripted]][{j}].id: {name!r} is another vehicle's id")
        target = e.get("gap_to")
        if target is not None and (target not in members and target not in names or target == name):
            problems.append(f"{source}: [[scripted]][{j}].gap_to: must name a platoon member (<id>.<n>) or another "
                            f"scripted vehicle, got {target!r}")
    return entries


def _check_automation(auto: dict, given: set, platoons: list[dict], out: dict, source: str,
                      problems: list[str]) -> None:
    """Which vehicles (``vtypes``, ``flows``, ``share``); no vType both automated and a platoon's.  Which keys of
    how a vehicle is driven act on them is :func:`_check_where`'s."""
    where = f"{source}: [automation]"
    if not given & {"vtypes", "share", "flows"}:
        problems.append(f"{where}: say which vehicles the law drives: vtypes = [\"...\"], flows = [\"...\"] "
                        "and/or share = 0.3")
    ours = {"platoon_type"} | {f"{p.get('id')}_type" for p in platoons}
    both = sorted(set(auto.get("vtypes") or ()) & ours)
    if both and platoons:
        problems.append(f"{where}.vtypes: {both[0]!r} is a platoon's vType ([platoon] vehicles are driven as a "
                        "platoon already); name the vTypes of the traffic")
    if auto.get("split_distance", 150.0) < auto.get("join_distance", 100.0):
        problems.append(f"{where}.split_distance: must be at least join_distance, got "
                        f"{auto.get('split_distance')} < {auto.get('join_distance', 100.0)}")


#: The tables of how a vehicle is driven: each key acts on the platoons and on the automated traffic, or the
#: schema declares where it is refused (``Key.platoons``, ``Key.traffic``; docs/reference/keys.md).
DRIVING_TABLES = ("controller", "actuator", "sensor", "v2v", "profile")


def _check_where(raw: dict, out: dict, platoons: bool, traffic: bool, source: str, problems: list[str]) -> None:
    """A key given where it cannot act (the scenario's platoons, the automated vehicles) is one line: why."""
    for name in DRIVING_TABLES:
        given = raw.get(name)
        if not isinstance(given, dict):
            continue
        for key_name, spec in keys_of(TABLES[name]).items():
            if key_name not in given or key_name not in out[name]:
                continue
            value = out[name][key_name]
            for refusal, present in ((spec.key.platoons, platoons), (spec.key.traffic, traffic)):
                if present and refusal is not None and refusal.applies(value, spec.key.default, out):
                    problems.append(f"{source}: [{name}].{key_name}: {refusal.why}")


def _check_indices(out: dict, n: int | None, source: str, problems: list[str]) -> None:
    """Vehicle indices that must lie in 1..n: the logged vehicles and the per-vehicle overrides."""
    chosen = out["output"].get("vehicles")
    if chosen is not None and isinstance(n, int):
        if not all(isinstance(i, int) and not isinstance(i, bool) and 1 <= i <= n for i in chosen):
            problems.append(f"{source}: [output].vehicles: must list vehicle indices 1..{n}, got {list(chosen)!r}")
    for j, ov in enumerate(out["controller"].get("overrides", ())):
        if "vehicle" in ov and ov["vehicle"] is not None and isinstance(n, int) and ov["vehicle"] > n:
            problems.append(f"{source}: [controller].overrides[{j}].vehicle: must name a vehicle 1..{n}, "
                            f"got {ov['vehicle']}")


def _check_compensation(out: dict, platoons: list[dict], source: str, problems: list[str]) -> None:
    """The predictor follows the platoon order; V2V feeds the predictor; Gilbert's model must exist."""
    predictor = out["sensor"].get("compensation") == "predictor"
    if predictor and any(p.get("leader") == "radar" for p in platoons):
        problems.append(f"{source}: [sensor].compensation: \"predictor\" needs [platoon] leader = \"platoon\" "
                        f"(it predicts the member ahead), got a platoon with leader = \"radar\"")
    v2v = out["v2v"]
    if v2v.get("enabled") and not predictor:
        problems.append(f"{source}: [v2v].enabled: the received commands feed the predictor: "
                        f"set [sensor] compensation = \"predictor\"")
    loss, burst = v2v.get("loss_rate"), v2v.get("burst_length")
    if isinstance(loss, float) and isinstance(burst, float) and loss / (1.0 - loss) > burst:
        problems.append(f"{source}: [v2v].loss_rate: {loss} with bursts of {burst} messages needs more than "
                        f"every good message to start a burst: at most {burst / (1 + burst):.3g} for this "
                        f"burst_length, or lengthen burst_length")


def _check_detectors(cfg: dict, source: str, problems: list[str]) -> None:
    """The listed detectors: ids unique (the default ``<kind>_<n>`` included), a length only for an E2."""
    seen: set[str] = set()
    for j, d in enumerate(cfg.get("list", ())):
        where = f"[detectors].list[{j}]"
        det_id = d.get("id") or f"{str(d.get('kind', 'E1')).lower()}_{j + 1}"
        if det_id in seen:
            problems.append(f"{source}: {where}.id: '{det_id}' is used twice; ids must be unique")
        seen.add(det_id)
        if d.get("kind") == "E1" and d.get("length") is not None:
            problems.append(f"{source}: {where}.length: only an E2 has a length (this is an E1)")


#: ``[controller]`` keys of the paper's law alone: a user's law leaves them at their defaults.
_PAPER_LAW_KEYS = ("speed_law", "spacing_law", "speed_scale", "spacing_scale", "spacing_policy", "discretization",
                   "overrides")


def _check_law(cfg: dict, source: str, problems: list[str]) -> None:
    """A user's law (``[controller] law``) is its own law: the paper's law's settings cannot apply to it."""
    if not cfg.get("law"):
        return
    if cfg.get("model", "paper") != "paper":
        problems.append(f"{source}: [controller].law: runs in place of the paper's law; it cannot drive "
                        f"with model = {cfg['model']!r}")
    for name in _PAPER_LAW_KEYS:
        if name in cfg and cfg[name] != default(ControllerTable, name):
            problems.append(f"{source}: [controller].{name}: is a setting of the paper's law; with law = "
                            f"{cfg['law']!r} only speed_gain and spacing_gain are passed to the law")


def _check_platoon(where: str, given: dict, source: str, problems: list[str]) -> dict:
    """One platoon table (``[platoon]`` or an entry of ``[[platoons]]``), with its perturbations."""
    sub: list[str] = []
    pl = check_table(where, given, TABLES["platoon"], sub)
    n = pl.get("vehicles")
    for j, p in enumerate(pl.get("perturbations", ())):
        if isinstance(n, int) and p.get("vehicle") is not None and p["vehicle"] > n:
            sub.append(f"{where}.perturbations[{j}].vehicle: must name a vehicle 1..{n}, got {p['vehicle']}")
    problems += [f"{source}: {p}" for p in sub]
    return pl


def _check_platoons(raw: dict, source: str, problems: list[str]) -> list[dict]:
    """``[platoon]`` (one platoon) or ``[[platoons]]`` (several, each with its own id, T, lane...)."""
    if "platoons" not in raw:
        given = raw.get("platoon", {})
        if not isinstance(given, dict):
            problems.append(f"{source}: [platoon] must be a table, got {given!r}")
            given = {}
        return [_check_platoon("[platoon]", given, source, problems)]
    given = raw["platoons"]
    if "platoon" in raw:
        problems.append(f"{source}: [platoon] and [[platoons]]: give one platoon as [platoon] "
                        f"or several as [[platoons]], not both")
    if not isinstance(given, list) or not given or not all(isinstance(t, dict) for t in given):
        problems.append(f"{source}: [[platoons]]: must be an array of tables, one per platoon")
        return []
    platoons = [_check_platoon(f"[[platoons]][{j}]", t, source, problems) for j, t in enumerate(given)]
    ids = [p.get("id") for p in platoons]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    if dup:
        problems.append(f"{source}: [[platoons]].id: every platoon needs its own id, "
                        f"{', '.join(repr(d) for d in dup)} is used more than once")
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


def read_toml(path: Path, what: str = "scenario") -> dict:
    """A TOML file as a dict; a missing, unreadable or malformed file is a :class:`ScenarioError`."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError([f"{path}: {what} file not found"]) from None
    except IsADirectoryError:
        raise ScenarioError([f"{path}: is a folder, not a {what} file"]) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ScenarioError([f"{path}: cannot read {what} file ({exc})"]) from None
    try:
        return tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError([f"{path}: not valid TOML: {exc}"]) from None


def load_scenario(path: str | Path, overrides: dict | None = None) -> Scenario:
    """Read, override (dotted keys such as ``simulation.end``) and validate a scenario file.

    File paths in ``[network]`` and ``[traffic]`` are made absolute relative to
    the scenario file (``sumo:`` paths inside eclipse-sumo) and checked for
    existence.  The result's ``source`` is the file.  ``[controller] law`` is
    imported: a law that cannot drive the run is a problem of the file.
    """
    path = Path(path)
    raw = read_toml(path)
    wrong = []
    for dotted, value in (overrides or {}).items():
        try:
            apply_override(raw, dotted, value)
        except ScenarioError as exc:
            wrong += [f"{path}: {p}" for p in exc.problems]
    if wrong:
        raise ScenarioError(wrong)
    layer_sumocfg(raw, path)
    sc = validate(raw, str(path))
    problems = []
    if sc.controller.law:
        try:
            import_law(sc.controller.law, sc.law_folders)
        except LawError as exc:
            problems.append(f"{path}: [controller].law: {exc}")
    network = {}
    for name in ("sumocfg", "net", "nodes", "edges"):
        rel = getattr(sc.network, name)
        if rel is None:
            continue
        full = resolve_file(path, rel)
        if not full.is_file():
            problems.append(f"{path}: [network].{name}: file not found: {full}")
        problems += _comma_problem(path, f"[network].{name}", full)
        network[name] = str(full)
    lists = {}
    for table, names in FILE_LIST_KEYS.items():
        for name in names:
            files = []
            for rel in getattr(getattr(sc, table), name):
                full = resolve_file(path, rel)
                if not full.is_file():
                    problems.append(f"{path}: [{table}].{name}: file not found: {full}")
                problems += _comma_problem(path, f"[{table}].{name}", full)
                files.append(str(full))
            lists.setdefault(table, {})[name] = tuple(files)
    if problems:
        raise ScenarioError(problems)
    changes = {"network": dataclasses.replace(sc.network, **network), "source": str(path.resolve())}
    changes |= {t: dataclasses.replace(getattr(sc, t), **v) for t, v in lists.items()}
    return dataclasses.replace(sc, **changes)


def _comma_problem(scenario: Path, where: str, full: Path) -> list[str]:
    """SUMO and netconvert split their file options at commas: such a path cannot be given to them."""
    if "," not in str(full):
        return []
    return [f"{scenario}: {where}: {full}: a path with ',' cannot be given to SUMO (it splits file lists "
            "there): rename or move the file"]


#: Keys of older run folders' ``scenario.json`` that this version no longer has.
_RETIRED = {"detectors": ("spacing_policy", "standstill_gap")}


def layer_sumocfg(raw: dict, scenario: Path) -> None:
    """Fill the scenario keys a ``[network] sumocfg`` gives values for and the scenario does not set.

    The config's files (resolved as SUMO resolves them, against the config's folder) become
    ``[network] net`` (unless the scenario names a network), ``[traffic] routes`` and ``additional``;
    its begin, end, step length, seed and ``step-method.ballistic`` the ``[simulation]`` keys.
    """
    network = raw.get("network")
    if not isinstance(network, dict) or not isinstance(network.get("sumocfg"), str):
        return
    try:
        config = read_sumocfg(resolve_file(scenario, network["sumocfg"]))
        values = config.scenario_values()
    except SumoConfigError as exc:
        raise ScenarioError([f"{scenario}: [network].sumocfg: {exc}"]) from None
    if config.refused():
        raise ScenarioError([f"{scenario}: [network].sumocfg: {p}" for p in config.refused()])
    own_network = any(network.get(k) is not None for k in ("net", "nodes", "edges"))
    for dotted, value in values.items():
        table, name = dotted.split(".")
        if dotted == "network.net" and own_network:
            continue
        given = raw.setdefault(table, {})
        if isinstance(given, dict) and name not in given:
            given[name] = value


def scenario_from_dict(data: dict) -> Scenario:
    """The :class:`Scenario` stored in a run folder's ``scenario.json`` (:meth:`Scenario.to_dict`).

    Its paths are taken as they are (not checked: the files may have moved since the run).
    """
    raw = {k: _drop_none(v) for k, v in data.items() if k not in ("_source", "platoon" if "platoons" in data else "")}
    for table, names in _RETIRED.items():
        for name in names:
            raw.get(table, {}).pop(name, None)
    return validate(raw, str(data.get("_source", "<scenario.json>")))


def _drop_none(v):
    if isinstance(v, dict):
        return {k: _drop_none(x) for k, x in v.items() if x is not None}
    if isinstance(v, list):
        return [_drop_none(x) for x in v]
    return v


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
        name, sep, value = item.partition("=")
        if not sep or not name.strip():
            raise ValueError(f"{item}: expected KEY=VALUE, for example platoon.vehicles=10")
        out[name.strip()] = parse_value(value.strip())
    return out


def apply_override(raw: dict, dotted: str, value) -> None:
    """Set ``raw[table][key] = value`` for a dotted key ``table.key``; ``None`` removes the key (its default).

    A part ``name[j]`` steps into entry j of a list of tables that is already there
    (``platoon.perturbations[0].dx``, ``script.segments[1].accel``).  A dotted key that runs through a value
    that is not a table (``simulation.end.x`` while ``simulation.end`` is a number), or into an entry that is not
    there, is a :class:`ScenarioError`.
    """
    parts = dotted.split(".")
    if not all(parts):
        raise ScenarioError([f"override {dotted}: a dotted key needs a name between its dots, "
                             "for example platoon.vehicles"])
    node = raw
    for j, p in enumerate(parts[:-1]):
        name, index = _indexed(dotted, p)
        if index is None:
            node = node.setdefault(name, {})
        else:
            entries = node.get(name)
            if not isinstance(entries, list) or not -len(entries) <= index < len(entries):
                count = len(entries) if isinstance(entries, list) else 0
                raise ScenarioError([f"override {dotted}: '{'.'.join(parts[:j] + [name])}' has {count} "
                                     f"entr{'y' if count == 1 else 'ies'}, so no entry [{index}] to set a key of"])
            node = entries[index]
        if not isinstance(node, dict):
            inner = ".".join(parts[:j + 1])
            raise ScenarioError([f"override {dotted}: '{inner}' is {node!r}, not a table, so it cannot "
                                 f"hold the key '{parts[j + 1]}'"])
    if value is None:
        node.pop(parts[-1], None)
    else:
        node[parts[-1]] = value


def _indexed(dotted: str, part: str) -> tuple[str, int | None]:
    """``segments[1]`` -> ("segments", 1); ``segments`` -> ("segments", None)."""
    if not part.endswith("]") or "[" not in part:
        return part, None
    name, _, index = part[:-1].partition("[")
    try:
        return name, int(index)
    except ValueError:
        raise ScenarioError([f"override {dotted}: '{part}': an entry is a whole number, such as {name}[0]"]) from None
