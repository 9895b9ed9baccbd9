"""SUMO's own detectors along the platoon's route: placement, additional file, outputs.

The scenario's ``[detectors]`` table says where induction loops (E1) and
lane-area detectors (E2) go, by route position x [m] (the coordinate of
:mod:`sumo_platoon.sumo.route.network`).  This module maps each position to a lane and a
lane position, writes the SUMO additional file into the run folder, and after
the run parses SUMO's XML outputs into ``detectors.csv`` (one row per detector
per aggregation interval) and ``passages.csv`` (one row per vehicle passing a
loop).

Why per-vehicle outputs as well as intervals: the platoon passes a loop in a
window much shorter than the run, and an aggregation interval cut by the
window's edge holds a fraction of a headway, which alone is worth 1% of the
flow for a 100-vehicle platoon.  So every E1 gets an ``instantInductionLoop``
twin at the same place (SUMO interpolates each enter/leave time inside the
step), and every E2 gets two at its ends, from which
:mod:`sumo_platoon.analysis.validation` finds the window in which the detector lies
wholly inside the platoon.

:class:`~sumo_platoon.sumo.run.hooks.DetectorHook` plugs all of this into a
scenario run; :func:`validate_run` checks a run folder's readings against the
steady state (:mod:`sumo_platoon.analysis.validation`).
"""
from __future__ import annotations

import math

import json
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from ...analysis.table import Table
from ...analysis.validation import VALIDATION_COLUMNS, PlatoonAtStart, VdHistory, summary_entries, \
    validate_detectors
from ...control.profile import SpeedProfile
from ...io.files import write_csv, write_json, write_text
from ...io.summary import Summary, read_summary
from ...scenario import DetectorsTable, PlatoonTable, Scenario, ScenarioError, scenario_from_dict
from ...scenario.schema import SUMO_TIME_STEP
from ..route.network import RouteGeometry

#: Files of a run folder written or read by this module.
ADDITIONAL_FILE = "detectors.add.xml"
LAYOUT_FILE = "detectors.json"
E1_OUTPUT, INSTANT_OUTPUT, E2_OUTPUT = "e1.xml", "e1_instant.xml", "e2.xml"
DETECTORS_CSV, PASSAGES_CSV = "detectors.csv", "passages.csv"
#: Every profile the limit watcher rebuilt during the run: ``platoon``, ``time`` [s], knots ``x`` [m], ``v_desired`` [m/s].
PROFILE_CHANGES_CSV = "profile_changes.csv"

#: Default E2 length in steady spacings T*v_d, at most (fewer for short platoons).
DEFAULT_E2_SPACINGS = 10
#: SUMO's default output precision (2 decimals) rounds loop times to 10 ms,
#: 1% of a 1 s headway; 6 decimals keep the interpolated passage times.
OUTPUT_PRECISION = 6


@dataclass
class Detector:
    """One SUMO detector on the platoon's route.

    ``x``/``x_end`` [m] are route positions (equal for an E1); ``lane``,
    ``pos``/``end_pos`` [m] the SUMO lane and lane positions.
    """

    id: str
    kind: str            # "E1" or "E2"
    label: str           # where: upstream, ramp_down, zone, ramp_up, downstream, user
    x: float
    x_end: float
    lane: str
    pos: float
    end_pos: float
    period: float        # [s]
    window: list | None = None  # [begin, end] [s] or None: the platoon's passage

    @property
    def length(self) -> float:
        return self.x_end - self.x

    def helper_ids(self) -> list[str]:
        """Ids of the instantInductionLoops that time the platoon at this detector."""
        return [f"{self.id}.i"] if self.kind == "E1" else [f"{self.id}.begin", f"{self.id}.end"]


# --- route position -> lane ------------------------------------------------
def lane_position(geometry: RouteGeometry, x: float) -> tuple[int, float]:
    """Route edge index and lane position [m] of route position ``x``.

    Raises ValueError (with the allowed range) when x is off the route or on
    a junction lane between two edges, where SUMO takes no detectors.
    """
    if not 0.0 <= x <= geometry.length:
        raise ValueError(f"must lie on the route, 0 .. {geometry.length:.2f} m, got {x:g}")
    k = int(np.searchsorted(geometry.start, x, side="right") - 1)
    if x > geometry.end[k] + 1e-9:
        raise ValueError(f"x = {x:g} m lies on the junction between edges '{geometry.edges[k]}' and "
                         f"'{geometry.edges[k + 1]}' ({geometry.end[k]:.2f} .. {geometry.start[k + 1]:.2f} m): "
                         "move it onto an edge")
    return k, min(x - geometry.start[k], geometry.end[k] - geometry.start[k])


def _make(det_id, kind, label, x, x_end, geometry, period, window=None) -> Detector:
    k, pos = lane_position(geometry, x)
    if kind == "E1":
        return Detector(det_id, kind, label, x, x, geometry.lane_ids[k], pos, pos, period, window)
    k2, end_pos = lane_position(geometry, x_end)
    if k2 != k:
        raise ValueError(f"an E2 must lie on one edge: {x:g} .. {x_end:g} m runs from edge "
                         f"'{geometry.edges[k]}' (ends at {geometry.end[k]:.2f} m) into '{geometry.edges[k2]}'")
    return Detector(det_id, kind, label, x, x_end, geometry.lane_ids[k], pos, end_pos, period, window)


# --- placement ---------------------------------------------------------------
def profile_pieces(profile: SpeedProfile, route_length: float) -> list[tuple[float, float, float, float]]:
    """The pieces ``(a, b, v_a, v_b)`` of v_d along the route: constant stretches and ramps."""
    kx = np.concatenate(([0.0], profile.knots_x, [route_length]))
    kx = np.clip(kx, 0.0, route_length)
    pieces = []
    for a, b in zip(kx[:-1], kx[1:]):
        if b - a > 1.0:
            # knots come from sums of lane lengths: speeds equal to 1e-9 m/s are one speed
            va, vb = (round(float(v), 9) for v in profile(np.array([a, b])))
            if pieces and va == vb and pieces[-1][2] == pieces[-1][3] == va:
                pieces[-1] = (pieces[-1][0], b, va, vb)
            else:
                pieces.append((float(a), float(b), va, vb))
    return pieces


def default_detectors(geometry: RouteGeometry, profile: SpeedProfile, time_headway: float, vehicles: int,
                      leader_x: float, e1_period: float, e2_period: float,
                      e2_length: float | None = None) -> list[Detector]:
    """Loops in every piece of v_d and an E2 in every constant stretch.

    A loop in a constant stretch sits in the middle of the part ahead of the
    leader's start (so the whole platoon passes it) when that part is at
    least 10 m long, else in the middle of the stretch; a ramp's loop in its
    middle.  The E2 is centred on the stretch's loop (so loop and area see the
    same traffic, for the q = k v check) and moved to fit on the loop's edge
    and in the stretch.  Its default length is a whole number m of steady
    spacings T*v_d, m = min(10, (n-1)//3) for n vehicles, so that the platoon
    covers it for a while and its occupancy stays nearly constant in time.
    Detectors that do not fit are left out.
    """
    pieces = profile_pieces(profile, geometry.length)
    v_min = min(min(p[2], p[3]) for p in pieces)
    spacings = max(1, min(DEFAULT_E2_SPACINGS, (vehicles - 1) // 3))
    out: list[Detector] = []
    used: dict[str, int] = {}

    def label_of(j, a, b, va, vb):
        if va > vb:
            return "ramp_down"
        if va < vb:
            return "ramp_up"
        if len(pieces) == 1:
            return "road"
        if j == 0:
            return "upstream"
        if j == len(pieces) - 1:
            return "downstream"
        return "zone" if va == v_min else "stretch"

    for j, (a, b, va, vb) in enumerate(pieces):
        label = label_of(j, a, b, va, vb)
        used[label] = used.get(label, 0) + 1
        name = label if used[label] == 1 else f"{label}{used[label]}"
        lo = max(a, leader_x + 1.0)
        x1 = 0.5 * (lo + b) if b - lo >= 10.0 else 0.5 * (a + b)
        try:
            loop = _make(f"e1_{name}", "E1", label, round(x1, 2), round(x1, 2), geometry, e1_period)
        except ValueError:
            continue
        out.append(loop)
        if va != vb:
            continue
        k = geometry.lane_ids.index(loop.lane)
        lo_x, hi_x = max(a, geometry.start[k]), min(b, geometry.end[k])
        length = e2_length if e2_length else spacings * time_headway * va
        length = min(length, 0.9 * (hi_x - lo_x))
        if length < 1.0:
            continue
        start = min(max(x1 - 0.5 * length, lo_x), hi_x - length)
        try:
            out.append(_make(f"e2_{name}", "E2", label, round(start, 2), round(start + length, 2), geometry,
                             e2_period))
        except ValueError:
            continue
    return out


def _on_edge(d, det_id: str, period: float, length: float, net, geometry: RouteGeometry) -> Detector:
    """A listed detector placed by its ``edge``, ``lane`` and ``position`` along that edge; else a
    :class:`KeyError` of (the key at fault, why).

    Its route position ``x`` is where that lane lies on the reference route, NaN off it.
    """
    lanes = net.lanes.get(d.edge) if net is not None else None
    if not lanes:
        raise KeyError("edge", f"'{d.edge}' is not an edge of the network")
    if d.lane >= len(lanes):
        raise KeyError("lane", f"edge '{d.edge}' has {len(lanes)} lane(s), so there is no lane {d.lane}")
    lane = lanes[d.lane]
    end = d.position + length if d.kind == "E2" else d.position
    if not (0.0 <= d.position and end <= lane.length):
        raise KeyError("position", f"must lie on lane '{lane.id}', 0 .. {lane.length:.2f} m, got {d.position:g}"
                       + (f" .. {end:g} (length {length:g} m)" if d.kind == "E2" else ""))
    k = geometry.lane_ids.index(lane.id) if lane.id in geometry.lane_ids else None
    x = geometry.start[k] + d.position if k is not None else math.nan
    return Detector(det_id, d.kind, "user", x, x + (end - d.position), lane.id, d.position, end, period,
                    list(d.window) if d.window else None)


def user_detectors(entries, geometry: RouteGeometry, e1_period: float, e2_period: float,
                   default_e2_length: float, src: str, net=None, routed: bool = True) -> list[Detector]:
    """The detectors of ``[detectors] list`` (checked :class:`~sumo_platoon.scenario.DetectorTable` entries)
    placed on the route, or on their ``edge`` of ``net``; every problem raised at once as a ScenarioError.

    ``routed``: the scenario has a route (False: every entry needs its edge)."""
    problems: list[str] = []
    out: list[Detector] = []
    for j, d in enumerate(entries):
        where = f"[detectors].list[{j}]"
        det_id = d.id or f"{d.kind.lower()}_{j + 1}"
        length = d.length or default_e2_length
        period = d.period or (e1_period if d.kind == "E1" else e2_period)
        if d.edge is not None:
            try:
                out.append(_on_edge(d, det_id, period, length, net, geometry))
            except KeyError as exc:
                problems.append(f"{src}: {where}.{exc.args[0]}: {exc.args[1]}")
            continue
        if not routed:
            problems.append(f"{src}: {where}.edge: missing; a scenario without [route] places each detector on an "
                            "edge (edge, lane, and position along the edge)")
            continue
        x_end = d.position + length if d.kind == "E2" else d.position
        try:
            lane_position(geometry, d.position)
        except ValueError as exc:
            problems.append(f"{src}: {where}.position: {exc}")
            continue
        try:
            out.append(_make(det_id, d.kind, "user", d.position, x_end, geometry, period,
                             list(d.window) if d.window else None))
        except ValueError as exc:
            problems.append(f"{src}: {where}.length: {exc}")
    if problems:
        raise ScenarioError(problems)
    return out


def place_detectors(cfg: DetectorsTable, platoon: PlatoonTable, geometry: RouteGeometry, profile: SpeedProfile,
                    leader_x: float, source: str = "<scenario>", net=None, routed: bool = True) -> list[Detector]:
    """The detectors of a scenario: its ``[detectors] list``, or the default set when it is empty.

    ``routed`` False (automated traffic without ``[route]``): there is no route to place the default set on,
    and every listed detector names its edge of ``net``.
    """
    T = float(platoon.time_headway)
    # the defaults follow T, but SUMO counts periods in its millisecond steps
    e1_period = cfg.e1_period or max(10.0 * T, SUMO_TIME_STEP)
    e2_period = cfg.e2_period or max(T, SUMO_TIME_STEP)
    if cfg.list:
        default_len = cfg.e2_length or DEFAULT_E2_SPACINGS * T * profile.v_min
        return user_detectors(cfg.list, geometry, e1_period, e2_period, default_len, source, net, routed)
    if not routed:
        raise ScenarioError([f"{source}: [detectors]: a scenario without [route] has no route to place the default "
                             "detectors on: list them as [[detectors.list]] with edge and position, or set "
                             "enabled = false"])
    return default_detectors(geometry, profile, T, int(platoon.vehicles), leader_x, e1_period, e2_period,
                             cfg.e2_length)


# --- the additional file -----------------------------------------------------
def additional_xml(detectors: list[Detector]) -> str:
    """SUMO additional file: each E1 with its instant twin, each E2 with instant loops at its ends."""
    lines = ["<additional>"]
    for d in detectors:
        lane = quoteattr(d.lane)
        if d.kind == "E1":
            lines.append(f'    <inductionLoop id={quoteattr(d.id)} lane={lane} pos="{d.pos:.4f}" '
                         f'period="{d.period:g}" file="{E1_OUTPUT}"/>')
            lines.append(f'    <instantInductionLoop id={quoteattr(d.id + ".i")} lane={lane} '
                         f'pos="{d.pos:.4f}" file="{INSTANT_OUTPUT}"/>')
        else:
            lines.append(f'    <laneAreaDetector id={quoteattr(d.id)} lane={lane} pos="{d.pos:.4f}" '
                         f'endPos="{d.end_pos:.4f}" period="{d.period:g}" file="{E2_OUTPUT}"/>')
            for hid, p in zip(d.helper_ids(), (d.pos, d.end_pos)):
                lines.append(f'    <instantInductionLoop id={quoteattr(hid)} lane={lane} pos="{p:.4f}" '
                             f'file="{INSTANT_OUTPUT}"/>')
    lines.append("</additional>")
    return "\n".join(lines) + "\n"


def platoon_layout(pp) -> dict:
    """What the check needs of one platoon (a ``PreparedPlatoon``): ids, start, T, L, lanes, initial v_d."""
    return {"id": str(pp.config.id), "ids": [str(i) for i in pp.ids], "x0": [float(x) for x in pp.x0],
            "time_headway": float(pp.config.time_headway), "vehicle_length": float(pp.config.vehicle_length),
            "lanes": [str(lane) for lane in pp.geometry.lane_ids],
            "knots_x": [float(x) for x in pp.profile.knots_x], "knots_v": [float(v) for v in pp.profile.knots_v]}


def write_detector_files(out_dir: Path, detectors: list[Detector], platoon_ids, platoon_x0, platoons=(),
                         reference=None) -> Path:
    """Write the additional file and the layout (``detectors.json``: detectors, the first platoon's ids
    and initial x, ``platoons``: every platoon's :func:`platoon_layout`, and with automated traffic only the
    ``reference`` route's)."""
    out_dir = Path(out_dir)
    path = out_dir / ADDITIONAL_FILE
    write_text(path, additional_xml(detectors))
    write_json(out_dir / LAYOUT_FILE, {"detectors": [asdict(d) for d in detectors],
                                       "platoon_ids": [str(i) for i in platoon_ids],
                                       "platoon_x0": [float(x) for x in platoon_x0],
                                       "platoons": [platoon_layout(pp) for pp in platoons]}
               | ({"reference": platoon_layout(reference)} if reference is not None else {}))
    return path


# --- SUMO's outputs ----------------------------------------------------------
class DetectorOutputError(ValueError):
    """A SUMO detector output that is broken before its end (not merely cut short by a run that stopped)."""


def _elements(path: Path, tag: str):
    """Attributes of every ``tag`` element; a file cut short (a run that failed) yields what is complete.

    A file broken before its last line raises :class:`DetectorOutputError`:
    its later readings would be lost without a word.
    """
    if not path.exists():
        return
    try:
        for _, el in ET.iterparse(path, events=("end",)):
            if el.tag == tag:
                yield dict(el.attrib)
                el.clear()
    except ET.ParseError as exc:
        line = exc.position[0]
        if line < _line_count(path):
            raise DetectorOutputError(f"{path.name}: SUMO's output is not well-formed XML at line {line} "
                                      f"({exc}); the readings after it cannot be read") from None


def _line_count(path: Path) -> int:
    """Lines of a file (a last line without its newline counts)."""
    n, last = 0, b"\n"
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            n += block.count(b"\n")
            last = block[-1:]
    return n + (last != b"\n")


def read_passages(run_dir: Path) -> Table:
    """Every vehicle passing an instant loop: ``detector, vehicle, enter, leave`` [s], ``speed`` [m/s], ``length`` [m].

    ``enter`` is when the front reaches the loop, ``leave`` when the rear leaves
    it (NaN if the run ended first); ``speed`` is the speed on entering.
    """
    rows: dict[tuple[str, str], dict] = {}
    for a in _elements(Path(run_dir) / INSTANT_OUTPUT, "instantOut"):
        key = (a["id"], a["vehID"])
        state = a.get("state")
        if state == "enter":
            rows[key] = {"detector": a["id"], "vehicle": a["vehID"], "enter": float(a["time"]), "leave": np.nan,
                         "speed": float(a["speed"]), "length": float(a.get("length", "nan"))}
        elif state == "leave":
            row = rows.setdefault(key, {"detector": a["id"], "vehicle": a["vehID"], "enter": np.nan,
                                        "speed": float(a["speed"]), "length": float(a.get("length", "nan"))})
            row["leave"] = float(a["time"])
    cols = ["detector", "vehicle", "enter", "leave", "speed", "length"]
    return Table.from_rows(list(rows.values()), cols)


def read_intervals(run_dir: Path, detectors: list[Detector], vehicle_length: float) -> Table:
    """SUMO's aggregated E1/E2 outputs as one table (the ``detectors.csv`` schema).

    E1: ``vehicles`` = nVehContrib, ``flow`` SUMO's [veh/h], ``speed`` the
    harmonic mean speed [m/s] (a space-mean speed), ``density`` = flow/speed
    [veh/km], ``occupancy`` [%] the time share the loop is covered.
    E2: ``vehicles`` = nVehSeen, ``occupancy`` [%] the mean share of the
    detector's length covered by vehicles, ``density`` = occupancy /
    vehicle length [veh/km] (exact for one vehicle length, unlike counting
    vehicles that touch the detector), ``speed`` SUMO's mean speed,
    ``flow`` = density * speed [veh/h], ``mean_vehicles`` SUMO's
    meanVehicleNumber.  Speeds of empty intervals are NaN.
    """
    by_id = {d.id: d for d in detectors}
    rows = []
    for name, kind, figures in ((E1_OUTPUT, "E1", _loop_figures), (E2_OUTPUT, "E2", _area_figures)):
        for a in _elements(Path(run_dir) / name, "interval"):
            d = by_id.get(a["id"])
            if d is None:
                continue
            speed = float(a["harmonicMeanSpeed" if kind == "E1" else "meanSpeed"])
            rows.append({"detector": d.id, "kind": kind, "x": d.x, "x_end": d.x_end, "begin": float(a["begin"]),
                         "end": float(a["end"])} | figures(a, np.nan if speed < 0 else speed, vehicle_length))
    cols = ["detector", "kind", "x", "x_end", "begin", "end", "vehicles", "flow", "density", "speed",
            "occupancy", "mean_vehicles"]
    return Table.from_rows(rows, cols)


def _loop_figures(a: dict, speed: float, vehicle_length: float) -> dict:
    """An E1 interval: SUMO's flow, its density over the harmonic mean speed."""
    flow = float(a["flow"])
    return {"vehicles": int(a["nVehContrib"]), "flow": flow,
            "density": flow / (3.6 * speed) if speed > 0 else (0.0 if flow == 0 else np.nan),
            "speed": speed, "occupancy": float(a["occupancy"]), "mean_vehicles": np.nan}


def _area_figures(a: dict, speed: float, vehicle_length: float) -> dict:
    """An E2 interval: density from the occupancy over the vehicle length, flow = density * speed."""
    occ = float(a["meanOccupancy"])
    density = occ / 100.0 / vehicle_length * 1000.0
    return {"vehicles": int(a["nVehSeen"]),
            "flow": density * speed * 3.6 if speed > 0 else (0.0 if density == 0 else np.nan),
            "density": density, "speed": speed, "occupancy": occ, "mean_vehicles": float(a["meanVehicleNumber"])}


def write_detector_tables(run_dir: Path, detectors: list[Detector], vehicle_length: float):
    """Parse SUMO's outputs and write ``detectors.csv`` and ``passages.csv``; return both tables."""
    run_dir = Path(run_dir)
    intervals = read_intervals(run_dir, detectors, vehicle_length)
    passages = read_passages(run_dir)
    write_csv(run_dir / DETECTORS_CSV, intervals)
    write_csv(run_dir / PASSAGES_CSV, passages)
    return intervals, passages



# --- the validation of a run folder -------------------------------------------
def run_scenario_of(run_dir: Path) -> Scenario:
    """The scenario a run folder was run with (its ``scenario.json``)."""
    return scenario_from_dict(json.loads((Path(run_dir) / "scenario.json").read_text(encoding="utf-8")))


def validate_run(run_dir: Path, summary: Summary | None = None):
    """Parse a run folder's detector outputs, check the steady state, write the tables.

    Writes ``detectors.csv``, ``passages.csv`` and ``validation.csv``; returns
    the validation table (a :class:`~sumo_platoon.analysis.table.Table`;
    ``.to_frame()`` for pandas) and the entries for ``summary.json``.  The
    prediction follows the controller's spacing policy
    (``[controller] spacing_policy``, ``standstill_distance``).
    """
    run_dir = Path(run_dir)
    sc = run_scenario_of(run_dir)
    if summary is None:
        summary = read_summary(run_dir / "summary.json")
    layout = json.loads((run_dir / LAYOUT_FILE).read_text(encoding="utf-8"))
    # JSON has no NaN: a detector off the reference route (placed on its edge) was written with x null
    detectors = [Detector(**{k: math.nan if v is None and k in ("x", "x_end") else v for k, v in d.items()})
                 for d in layout["detectors"]]
    cfg = sc.detectors
    if sc.automation is not None and not sc.platoons:
        return validate_traffic_run(run_dir, sc, detectors, layout, summary)
    platoons = layout.get("platoons") or [_first_platoon_layout(run_dir, sc, layout)]
    intervals, passages = write_detector_tables(run_dir, detectors, float(platoons[0]["vehicle_length"]))
    dt = float(sc.simulation.step_length)
    begin = float(sc.simulation.begin)
    run_end = begin + float(summary.time_end or 0.0) + dt
    until = (summary.metrics_until or {}).get("time")
    if until is not None:   # after the first collision the readings mean nothing: the check stops there
        passages = passages.where(passages["enter"] <= until)
        intervals = intervals.where(intervals["end"] <= until + 1e-9)
        run_end = min(run_end, float(until))
    rebuilt = _read_rebuilt(run_dir)
    tables = []
    for pl in platoons:
        initial = SpeedProfile(np.asarray(pl["knots_x"]), np.asarray(pl["knots_v"]))
        history = VdHistory(initial, rebuilt.get(pl["id"], []), float(sc.profile.limit_change_time))
        lanes = set(pl["lanes"])
        mine = [d for d in detectors if d.lane in lanes]   # a platoon on another lane never passes
        if not mine:
            continue
        offset = sc.control_options(law=False).spacing_offset(float(pl["vehicle_length"]))
        platoon = PlatoonAtStart(initial, pl["ids"], pl["x0"], float(pl["time_headway"]), float(pl["vehicle_length"]),
                                 offset, history if history.changes else None)
        t = validate_detectors(mine, passages, intervals, platoon, run_begin=begin + dt, run_end=run_end,
                               flow_tolerance=float(cfg.flow_tolerance),
                               density_tolerance=float(cfg.density_tolerance))
        t["platoon"] = np.full(len(t), pl["id"], dtype=object)
        tables.append(t)
    table = Table.concat(tables, [*VALIDATION_COLUMNS, "platoon"])
    write_csv(run_dir / "validation.csv", table)
    return table, summary_entries(table)


def validate_traffic_run(run_dir: Path, sc: Scenario, detectors: list, layout: dict, summary: Summary | None = None):
    """The check of a run of automated traffic (:func:`~sumo_platoon.analysis.validation.validate_traffic`):
    each loop's passages inside platoons against 1/T, the rest not applicable."""
    from ...analysis.validation import traffic_summary_entries, validate_traffic

    reference = layout["reference"]
    intervals, passages = write_detector_tables(run_dir, detectors, float(reference["vehicle_length"]))
    inside = passages_inside_platoons(run_dir, passages)
    profile = SpeedProfile(np.asarray(reference["knots_x"]), np.asarray(reference["knots_v"]))
    humans = ((summary.automation if summary is not None else None) or {}).get("human_vehicles", 1)
    table = validate_traffic(detectors, passages, intervals, inside, float(sc.automation.time_headway),
                             lambda x: float(profile(x)), float(sc.detectors.flow_tolerance), mixed=humans > 0)
    write_csv(run_dir / "validation.csv", table)
    return table, traffic_summary_entries(table)


def passages_inside_platoons(run_dir: Path, passages: Table) -> np.ndarray:
    """For each loop passage: the vehicle crossed right behind the member it follows in its platoon (from the
    trajectories' ``platoon`` and ``index`` columns at the passage; False where they were not logged)."""
    from ...io.trajectories import read_trajectories

    passages = Table.of(passages)
    n = len(passages)
    if not n:
        return np.zeros(0, dtype=bool)
    try:
        traj = read_trajectories(run_dir, ["time", "vehicle", "index", "platoon"])
    except (FileNotFoundError, KeyError, ValueError):
        return np.zeros(n, dtype=bool)
    import pandas as pd

    p = pd.DataFrame({"row": np.arange(n), "detector": passages["detector"], "vehicle": passages["vehicle"],
                      "time": passages["enter"].astype(float)}).dropna(subset=["time"])
    traj = traj.sort_values("time")
    found = pd.merge_asof(p.sort_values("time"), traj, on="time", by="vehicle", direction="backward")
    found = found.sort_values(["detector", "time"], kind="stable")
    same = found.groupby("detector", sort=False)
    behind = ((found["platoon"] == same["platoon"].shift()) & (found["index"] == same["index"].shift() + 1)
              & (found["index"] > 1))
    inside = np.zeros(n, dtype=bool)
    inside[found["row"].to_numpy()] = behind.fillna(False).to_numpy(dtype=bool)
    return inside


def _first_platoon_layout(run_dir: Path, sc: Scenario, layout: dict) -> dict:
    """The layout of a run folder written before ``platoons`` was stored: its first platoon only."""
    import pandas as pd

    knots = pd.read_csv(run_dir / "profile.csv")
    pl = sc.platoon
    lanes = sorted({d["lane"] for d in layout["detectors"]})
    return {"id": str(pl.id), "ids": layout["platoon_ids"], "x0": layout["platoon_x0"],
            "time_headway": float(pl.time_headway), "vehicle_length": float(pl.vehicle_length),
            "lanes": lanes, "knots_x": knots["x"].tolist(), "knots_v": knots["v_desired"].tolist()}


def _read_rebuilt(run_dir: Path) -> dict:
    """``profile_changes.csv`` as {platoon id: [(time [s], SpeedProfile), ...]} (empty without one)."""
    path = run_dir / PROFILE_CHANGES_CSV
    if not path.is_file():
        return {}
    import pandas as pd

    df = pd.read_csv(path)
    out: dict = {}
    for (pid, t), g in df.groupby(["platoon", "time"], sort=True):
        out.setdefault(str(pid), []).append((float(t), SpeedProfile(g["x"].to_numpy(), g["v_desired"].to_numpy())))
    return out
