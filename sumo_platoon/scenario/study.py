"""The capacity study file (``sumo-platoon capacity STUDY.toml``): one frozen dataclass per table.

Each key is declared once, as in :mod:`.schema` (default, check, unit,
meaning), and checked with the loader's :func:`~.loader.check_table`: every
problem is one line naming the file and the key.  A study names

- ``[base]``: the road (plain nodes and edges of a lane drop, a ``.net.xml``, or
  a ``.sumocfg`` whose network and additional files are used);
- ``[demand]``: a flow profile over time that rises above the closure's capacity;
- ``[study]``: the controllers, the shares of vehicles they drive, the seeds;
- ``[measures]``: the detectors and the thresholds of the measures
  (:mod:`sumo_platoon.analysis.capacity`);
- ``[human]``, ``[cacc]``, ``[acc]``, ...: SUMO vType attributes of the human
  drivers and of each SUMO model (on top of SUMO's defaults);
- ``[paper]``: the options of the paper's law and of a user's law (the ``[automation]`` table of a run);
- ``[calibrate]`` with ``[calibrate.grid]``: what ``sumo-platoon calibrate``
  searches.

What needs the network (the closure, the detectors' places) is checked by
:mod:`sumo_platoon.experiments.capacity` before anything runs.
"""
from __future__ import annotations

import difflib
import math
from dataclasses import dataclass, field
from pathlib import Path

from .loader import ScenarioError, check_table, read_toml, resolve_file
from .schema import REQUIRED, at_least, between, key, law_name, one_of, period_ok, positive, step_length_ok

#: Controllers that SUMO's own car-following models give (``carFollowModel``), besides the human drivers.
SUMO_CONTROLLERS = {"krauss": "Krauss", "idm": "IDM", "eidm": "EIDM", "acc": "ACC", "cacc": "CACC"}
#: Controllers that need the ``[automation]`` table of a run (the paper's law, a user's law "pkg.mod:fn").
PAPER = "paper"
HUMAN = "human"

#: SUMO vType attributes a vType table may set (SUMO's vType, car-following, lane-change and junction models).
VTYPE_ATTRIBUTES = frozenset("""
accel decel apparentDecel emergencyDecel startupDelay sigma tau length minGap maxSpeed desiredMaxSpeed speedFactor
speedDev vClass emissionClass color width height mass actionStepLength carFollowModel laneChangeModel latAlignment
minGapLat maxSpeedLat collisionMinGapFactor timeToTeleport impatience
delta stepping adaptFactor adaptTime security estimation tmp1 tmp2 tmp3 tmp4 tmp5 trainType
speedControlGain gapClosingControlGainSpeed gapClosingControlGainSpace gapControlGainSpeed gapControlGainSpace
collisionAvoidanceGainSpeed collisionAvoidanceGainSpace speedControlGainCACC gapClosingControlGainGap
gapClosingControlGainGapDot gapControlGainGap gapControlGainGapDot collisionAvoidanceGainGap
collisionAvoidanceGainGapDot tauCACCToACC speedControlMinGap applyDriverState
sigmaleader sigmagap sigmaerror jerkmax epsilonacc taccmax Mflatness Mbegin tpreview tPersDrive tPersEstimate
treaction ccoolness ccacc dlookahead
lcStrategic lcCooperative lcSpeedGain lcKeepRight lcOvertakeRight lcOpposite lcLookaheadLeft lcSpeedGainRight
lcSpeedGainLookahead lcSpeedGainRemainTime lcCooperativeRoundabout lcCooperativeSpeed lcCooperativeHelpSpeed
lcMaxSpeedLatStanding lcMaxSpeedLatFactor lcMaxDistLatStanding lcLaneDiscipline lcSigma lcKeepRightAcceptanceTime
lcOvertakeDeltaSpeedFactor lcAssertive lcImpatience lcTimeToImpatience lcAccelLat lcTurnAlignmentDistance
lcPushy lcPushyGap lcStrategicLookahead lcSublane lcLcSpeedGain lcContRight lcExtraLateralSpeed
jmCrossingGap jmIgnoreKeepClearTime jmDriveAfterYellowTime jmDriveAfterRedTime jmDriveRedSpeed jmIgnoreFoeProb
jmIgnoreFoeSpeed jmIgnoreJunctionFoeProb jmSigmaMinor jmStoplineGap jmTimegapMinor jmAdvance jmExtraGap
jmStopSignWait jmAllwayStopWait
""".split())

#: The vType tables of a study: the human drivers' and one per SUMO model.
VTYPE_TABLES = (HUMAN, *SUMO_CONTROLLERS)
STUDY_TABLES = ("base", "demand", "study", "measures", "calibrate", PAPER, *VTYPE_TABLES)


def _increasing(v):
    if len(v) < 2 or any(b <= a for a, b in zip(v, v[1:])) or v[0] < 0:
        return "must be at least two times [s] >= 0, each later than the one before"
    return None


def _flows(v):
    if len(v) < 2 or not all(isinstance(x, (int, float)) and not isinstance(x, bool) and 0 <= x <= 1e5
                             and math.isfinite(x) for x in v):
        return "must be at least two flows [veh/h], each a number >= 0 and <= 100000"
    return None


def _shares(v):
    if not v:
        return "must list at least one share"
    bad = [x for x in v if not (isinstance(x, (int, float)) and not isinstance(x, bool) and 0.0 <= x <= 1.0)]
    if bad:
        return f"must be shares between 0 and 1, got {bad[0]!r}"
    return None


def _names(v):
    if not v or not all(isinstance(s, str) and s for s in v):
        return "must list at least one controller (strings)"
    return None


def _band(v):
    if len(v) != 2 or not v[0] < v[1]:
        return "must be [low, high] [veh/h/lane] with low < high"
    return None


_increasing.rule, _flows.rule, _shares.rule = "increasing times >= 0", "flows >= 0", "0 to 1"
_names.rule, _band.rule = "controller names", "[low, high]"


@dataclass(frozen=True)
class BaseTable:
    """``[base]``: the road whose closure is studied."""

    nodes: str | None = key(None, None, "", "plain SUMO nodes of a lane drop (sumo-platoon init --lane-drop)")
    edges: str | None = key(None, None, "", "plain SUMO edges of a lane drop")
    net: str | None = key(None, None, "", "an existing .net.xml instead of nodes and edges")
    sumocfg: str | None = key(None, None, "", "a SUMO configuration: its net-file and additional files are used, "
                                              "its own demand is replaced by [demand]")
    route: tuple[str, ...] | None = key(None, None, "", "the edges the demand drives (omitted: the edges before and "
                                                       "after the closure, as long as each has one way on)")
    closure: str | None = key(None, None, "", "the first edge with fewer lanes (omitted: found on the route)")


@dataclass(frozen=True)
class DemandTable:
    """``[demand]``: the flow entering the road over time."""

    times: tuple[float, ...] = key(REQUIRED, _increasing, "s", "times of the flow profile's corners")
    flows: tuple[float, ...] = key(REQUIRED, _flows, "veh/h", "flow over all lanes at each time, linear in between")
    arrivals: str = key("poisson", one_of("poisson", "uniform"), "",
                        "poisson: random arrivals at the profile's rate (SUMO's exp period); uniform: evenly spaced")
    piece: float = key(60.0, between(1.0, 3600.0), "s", "the profile is a SUMO flow per piece of this length")
    depart_lane: str = key("free", one_of("free", "random", "best", "first", "allowed"), "", "SUMO's departLane")
    depart_speed: str = key("max", one_of("max", "desired", "avg", "random", "speedLimit", "last"), "",
                            "SUMO's departSpeed")


@dataclass(frozen=True)
class StudyTable:
    """``[study]``: what is compared, how often."""

    controllers: tuple[str, ...] = key(REQUIRED, _names, "",
                                       'who drives the share: "human", SUMO\'s "cacc", "acc", "idm", "eidm", '
                                       '"krauss", the paper\'s law "paper", or a user\'s law "package.module:function"')
    shares: tuple[float, ...] = key((0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0), _shares, "",
                                    "shares of the vehicles the controller drives (the rest are the human drivers)")
    seeds: int = key(5, at_least(2), "", "SUMO seeds per point (at least 2: the interval needs them)")
    seed: int = key(1, between(0, 2**31 - 100), "", "the first SUMO seed; the others follow it")
    step_length: float = key(0.1, step_length_ok, "s", "SUMO step length")
    end: float | None = key(None, between(1.0, 1e6), "s", "SUMO's end time (omitted: the demand's last time)")
    level: float = key(0.95, between(0.5, 0.999), "", "confidence level of the intervals over seeds")


@dataclass(frozen=True)
class MeasuresTable:
    """``[measures]``: the detectors and the thresholds of the measures (docs/capacity.md)."""

    interval: float = key(60.0, period_ok, "s", "aggregation period of the loops and lane-area detectors")
    loop_position: float = key(900.0, positive, "m", "where the loops past the closure are, into the zone "
                                                     "(at most 10 m before the zone's end)")
    queue_length: float = key(100.0, positive, "m", "an interval has a queue when the longest jam upstream, "
                                                    "its mean over the interval, is at least this")
    queue_speed: float = key(10.0, positive, "m/s", "a vehicle slower than this (for a second or more) is queued: "
                                                   "the lane-area detectors' speedThreshold")
    queue_detector: float = key(3000.0, positive, "m", "length of the lane-area detectors upstream of the lane "
                                                       "drop, on every lane (at most the road before it)")
    sustain: int = key(3, at_least(1), "intervals", "the breakdown flow is the highest mean over this many "
                                                    "intervals in a row before the queue forms")
    persist: int = key(5, at_least(1), "intervals", "the queue forms at the first of this many intervals in a "
                                                    "row with a queue")
    ttc_threshold: float = key(1.5, positive, "s", "a conflict is an SSM encounter whose smallest TTC is below this")
    ssm_threshold: float = key(3.0, positive, "s", "the SSM device logs encounters with a TTC below this "
                                                   "(the smallest TTC is only known below it)")
    ssm_range: float = key(50.0, positive, "m", "the SSM device's range")
    ssm: bool = key(True, None, "", "equip vehicles with SUMO's SSM device")
    ssm_share: float = key(0.1, between(0.001, 1.0), "", "the share of vehicles with the SSM device, every "
                                                        "1/share-th one (SUMO's deterministic assignment): on "
                                                        "every vehicle it is by far the costliest part of a "
                                                        "queued run")
    emissions: bool = key(True, None, "", "SUMO's emission meandata on every edge (fuel, CO2)")
    safety: bool = key(True, None, "", "the safety measures of the controller's vehicles (docs/safety.md): a law "
                                       "case's run measures them every step, a SUMO case from SUMO's fcd-output")
    safety_period: float = key(1.0, period_ok, "s", "how often SUMO's fcd-output samples the controller's "
                                                    "vehicles of a SUMO case (every step costs ten times the file)")
    safety_range: float = key(150.0, positive, "m", "how far ahead SUMO's fcd-output looks for a SUMO case's "
                                                   "leader (the automated vehicles' sensor_range)")


@dataclass(frozen=True)
class CalibrateTable:
    """``[calibrate]``: the search of ``sumo-platoon calibrate`` (the grid is ``[calibrate.grid]``)."""

    target: float = key(1400.0, positive, "veh/h/lane", "the human drivers' queue discharge to aim at (HCM 2010)")
    band: tuple[float, ...] = key((1072.0, 1500.0), _band, "veh/h/lane",
                                  "the range the discharge must lie in (Bham and Khazraee 2011; Dixon et al. 1996)")
    seeds: int = key(3, at_least(2), "", "seeds per grid point")


@dataclass(frozen=True)
class Study:
    """A checked study file."""

    source: Path
    base: BaseTable
    demand: DemandTable
    study: StudyTable
    measures: MeasuresTable
    calibrate: CalibrateTable
    grid: dict = field(default_factory=dict)      # vType attribute -> values ([calibrate.grid])
    vtypes: dict = field(default_factory=dict)    # [human], [cacc], ... -> {attribute: value}
    paper: dict = field(default_factory=dict)     # [paper]: the law's options, for the [automation] table

    @property
    def seeds(self) -> list[int]:
        return [self.study.seed + k for k in range(self.study.seeds)]

    @property
    def end(self) -> float:
        return self.study.end if self.study.end is not None else float(self.demand.times[-1])

    def file(self, rel: str) -> Path:
        return resolve_file(self.source, rel)


_TABLES = {"base": BaseTable, "demand": DemandTable, "study": StudyTable, "measures": MeasuresTable,
           "calibrate": CalibrateTable}


def controller_kind(name: str) -> str | None:
    """``human``, ``sumo`` (one of SUMO's models), ``automation`` (the paper's or a user's law), or None (unknown)."""
    if name == HUMAN:
        return "human"
    if name in SUMO_CONTROLLERS:
        return "sumo"
    if name == PAPER or law_name(name) is None:
        return "automation"
    return None


def _check_vtype(where: str, table, problems: list[str]) -> dict:
    if not isinstance(table, dict):
        problems.append(f"{where}: must be a table of SUMO vType attributes")
        return {}
    out = {}
    for name, value in table.items():
        if name not in VTYPE_ATTRIBUTES:
            near = difflib.get_close_matches(name, VTYPE_ATTRIBUTES, n=1)
            hint = f" (did you mean '{near[0]}'?)" if near else " (a SUMO vType attribute)"
            problems.append(f"{where}.{name}: unknown vType attribute{hint}")
        elif isinstance(value, bool) or not isinstance(value, (int, float, str)):
            problems.append(f"{where}.{name}: must be a number or a string, got {value!r}")
        else:
            out[name] = value
    return out


def _check_grid(where: str, grid, problems: list[str]) -> dict:
    if not isinstance(grid, dict):
        problems.append(f"{where}: must be a table of vType attributes, each a list of values")
        return {}
    values = _check_vtype(where, {k: (v[0] if isinstance(v, list) and v else v) for k, v in grid.items()}, problems)
    out = {}
    for name in values:
        v = grid[name]
        if not isinstance(v, list) or not v or not all(isinstance(x, (int, float)) and not isinstance(x, bool)
                                                       for x in v):
            problems.append(f"{where}.{name}: must be a non-empty list of numbers")
        else:
            out[name] = tuple(v)
    return out


def _check_controllers(src: str, names, problems: list[str]) -> None:
    allowed = f'"{HUMAN}", ' + ", ".join(f'"{n}"' for n in SUMO_CONTROLLERS) + \
              f', "{PAPER}" or a user\'s law "package.module:function"'
    for j, name in enumerate(names or ()):
        if controller_kind(name) is None:
            near = difflib.get_close_matches(name, [HUMAN, PAPER, *SUMO_CONTROLLERS], n=1)
            hint = f"did you mean '{near[0]}'? allowed: " if near else "allowed: "
            problems.append(f"{src}: [study].controllers[{j}]: unknown controller {name!r} ({hint}{allowed})")
    if names and len(set(names)) != len(names):
        problems.append(f"{src}: [study].controllers: each controller once, got {list(names)!r}")


def _check_base(src: str, base: dict, problems: list[str]) -> None:
    given = [k for k in ("nodes", "net", "sumocfg") if base.get(k)]
    if bool(base.get("nodes")) != bool(base.get("edges")):
        problems.append(f"{src}: [base]: give both 'nodes' and 'edges' (plain SUMO files of a lane drop)")
    if len(given) != 1:
        problems.append(f"{src}: [base]: give one road: 'nodes' and 'edges', 'net' (a .net.xml) or 'sumocfg'")
    for k in ("nodes", "edges", "net", "sumocfg"):
        rel = base.get(k)
        if isinstance(rel, str) and not resolve_file(Path(src), rel).is_file():
            problems.append(f"{src}: [base].{k}: file not found: {resolve_file(Path(src), rel)}")
    route = base.get("route")
    if route is not None and (not route or not all(isinstance(e, str) and e for e in route)):
        problems.append(f"{src}: [base].route: must list edge ids (strings)")


def study_from_raw(raw: dict, path: Path) -> Study:
    """Check a parsed study file; every problem at once in a :class:`ScenarioError`."""
    src, problems = str(path), []
    for name in raw:
        if name not in STUDY_TABLES:
            near = difflib.get_close_matches(name, STUDY_TABLES, n=1)
            hint = f" (did you mean [{near[0]}]?)" if near else f" (allowed: {', '.join(STUDY_TABLES)})"
            problems.append(f"{src}: [{name}]: unknown table{hint}")
    out = {}
    for name, table in _TABLES.items():
        given = raw.get(name, {})
        if not isinstance(given, dict):
            problems.append(f"{src}: [{name}] must be a table")
            given = {}
        if name == "calibrate":
            given = {k: v for k, v in given.items() if k != "grid"}
        sub: list[str] = []
        out[name] = check_table(f"[{name}]", given, table, sub)
        problems += [f"{src}: {p}" for p in sub]
    demand = out["demand"]
    if isinstance(demand.get("times"), tuple) and isinstance(demand.get("flows"), tuple) \
            and len(demand["times"]) != len(demand["flows"]):
        problems.append(f"{src}: [demand].flows: one flow per time: {len(demand['times'])} times, "
                        f"{len(demand['flows'])} flows")
    _check_base(src, out["base"], problems)
    _check_controllers(src, out["study"].get("controllers"), problems)
    vtypes = {name: _check_vtype(f"{src}: [{name}]", raw[name], problems) for name in VTYPE_TABLES if name in raw}
    grid = _check_grid(f"{src}: [calibrate.grid]", (raw.get("calibrate") or {}).get("grid", {}), problems)
    paper = raw.get(PAPER, {})
    if not isinstance(paper, dict):
        problems.append(f"{src}: [{PAPER}]: must be a table of the law's options")
    if problems:
        raise ScenarioError(problems)
    tables = {name: table(**{k: v for k, v in out[name].items()}) for name, table in _TABLES.items()}
    return Study(path, grid=grid, vtypes=vtypes, paper=dict(paper), **tables)


def load_study(path: str | Path) -> Study:
    """Read and check a study file (see the module); a :class:`ScenarioError` lists every problem."""
    path = Path(path).resolve()
    return study_from_raw(read_toml(path, "study"), path)
