"""SUMO's outputs of one capacity case, read into arrays, and the case's measures.

Each reader takes one of SUMO's XML files (the loops' and lane-area
detectors' intervals, ``tripinfo``, the SSM device's conflicts, the edge
meandata) and returns numpy columns; :func:`case_measures` hands them to the
pure functions of :mod:`sumo_platoon.analysis.capacity`.
"""
from __future__ import annotations

import gzip
import math
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from ...analysis import capacity as cap
from ...analysis.safety import RssParameters, SafetyAccumulator, SafetyTotals
from ...scenario.study import MeasuresTable
from ..prepare.capacity import (E1_FILE, E2_FILE, EDGES_FILE, EMISSIONS_FILE, FCD_FILE, LOG_FILE, SSM_FILE,
                              TRIPS_FILE, Closure)
from .detectors import DetectorOutputError


def _number(text: str | None) -> float:
    try:
        return float(text)
    except (TypeError, ValueError):
        return math.nan


def _elements(path: Path, tag: str):
    if not path.is_file():
        raise DetectorOutputError(f"{path}: SUMO wrote no such output")
    try:
        with (gzip.open(path, "rb") if path.suffix == ".gz" else open(path, "rb")) as f:
            for _, el in ET.iterparse(f, events=("end",)):
                if el.tag == tag:
                    yield el
    except (ET.ParseError, OSError, EOFError) as exc:
        raise DetectorOutputError(f"{path}: SUMO's output is not readable XML ({exc})") from None


def read_intervals(path: Path, detectors, columns) -> dict[str, dict[str, np.ndarray]]:
    """Per detector id: ``begin``, ``end`` and the asked ``columns`` of its intervals, in time order."""
    rows: dict[str, dict[str, list]] = {d: {c: [] for c in ("begin", "end", *columns)} for d in detectors}
    for el in _elements(path, "interval"):
        det = rows.get(el.get("id"))
        if det is not None:
            for c in det:
                det[c].append(_number(el.get(c)))
        el.clear()
    return {d: {c: np.asarray(v, dtype=float) for c, v in cols.items()} for d, cols in rows.items()}


def read_trips(path: Path) -> dict[str, np.ndarray]:
    """``tripinfo``: duration, timeLoss, departDelay [s] and whether each vehicle arrived."""
    cols: dict[str, list] = {"duration": [], "timeLoss": [], "departDelay": [], "arrived": []}
    for el in _elements(path, "tripinfo"):
        for c in ("duration", "timeLoss", "departDelay"):
            cols[c].append(_number(el.get(c)))
        cols["arrived"].append(_number(el.get("arrival")) >= 0 and el.get("vaporized", "") == "")
        el.clear()
    return {c: np.asarray(v, dtype=bool if c == "arrived" else float) for c, v in cols.items()}


def read_conflicts(path: Path) -> dict[str, np.ndarray]:
    """The SSM device's conflicts: ego, foe, time and value [s] of each one's smallest TTC."""
    cols: dict[str, list] = {"ego": [], "foe": [], "time": [], "ttc": []}
    for el in _elements(path, "conflict"):
        ttc = el.find("minTTC")
        cols["ego"].append(el.get("ego", ""))
        cols["foe"].append(el.get("foe", ""))
        cols["time"].append(_number(ttc.get("time")) if ttc is not None else math.nan)
        cols["ttc"].append(_number(ttc.get("value")) if ttc is not None else math.nan)
        el.clear()
    return {c: np.asarray(v, dtype=object if c in ("ego", "foe") else float) for c, v in cols.items()}


def read_edge_sums(path: Path, columns) -> dict[str, float]:
    """Each of ``columns`` summed over the edges and intervals of an edge meandata file."""
    sums = dict.fromkeys(columns, 0.0)
    for el in _elements(path, "edge"):
        for c in columns:
            v = _number(el.get(c))
            sums[c] += 0.0 if math.isnan(v) else v
        el.clear()
    return sums


_COUNTS = {"inserted": re.compile(r"^\s*Inserted:\s*(\d+)"), "waiting": re.compile(r"^\s*Waiting:\s*(\d+)"),
           "teleports": re.compile(r"^\s*Teleports:\s*(\d+)"), "collisions": re.compile(r"Collisions:\s*(\d+)"),
           "emergency_braking": re.compile(r"^\s*Emergency Braking:\s*(\d+)")}


def read_log_counts(path: Path) -> dict[str, int]:
    """SUMO's end-of-run statistics: vehicles inserted and still waiting to be, teleports, collisions (each
    teleported, SUMO's default), emergency brakings (0 where SUMO lists none)."""
    out = dict.fromkeys(_COUNTS, 0)
    try:
        text = path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return out
    for line in text.splitlines():
        if line.startswith("Warning:") or line.startswith("Error:"):
            continue
        for name, pattern in _COUNTS.items():
            m = pattern.search(line)
            if m:
                out[name] = int(m.group(1))
    return out


#: SUMO's statistics in its log: the time its simulation ended at.
_ENDED = re.compile(r"^Simulation ended at time: ([-+]?[0-9]+(?:\.[0-9]+)?)", re.MULTILINE)


def time_reached(folder: Path) -> float | None:
    """[s] how far a case's SUMO got, from its own outputs: the end time of its statistics (``sumo.log``),
    else the end of its closure loops' last interval (``e1.xml``); None when neither says.

    SUMO writes both, and exits with status 0, when a signal ends its simulation early: only the time
    tells a whole case from part of one.
    """
    try:
        found = _ENDED.findall((folder / LOG_FILE).read_text(encoding="utf-8", errors="replace"))
    except OSError:
        found = []
    if found:
        return _number(found[-1])
    try:
        ends = [_number(el.get("end")) for el in _elements(folder / E1_FILE, "interval")]
    except DetectorOutputError:
        return None
    return max(ends) if ends else None


def closure_flows(folder: Path, c: Closure) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Begin, end [s] and vehicle count of every interval, summed over the closure's loops."""
    loops = read_intervals(folder / E1_FILE, [d for d, *_ in c.loops], ("nVehContrib",))
    first = loops[c.loops[0][0]]
    counts = np.sum([loops[d]["nVehContrib"] for d, *_ in c.loops], axis=0)
    return first["begin"], first["end"], counts


def queue_jams(folder: Path, c: Closure) -> tuple[np.ndarray, np.ndarray]:
    """Per upstream lane (rows) and interval: the mean and the largest of the longest jam [m]."""
    areas = read_intervals(folder / E2_FILE, [d for d, *_ in c.areas],
                           ("meanMaxJamLengthInMeters", "maxJamLengthInMeters"))
    mean = np.array([areas[d]["meanMaxJamLengthInMeters"] for d, *_ in c.areas])
    most = np.array([areas[d]["maxJamLengthInMeters"] for d, *_ in c.areas])
    return mean, most


#: The safety measures of a case (docs/safety.md): of the controller's vehicles (share 0: of the humans).
SAFETY_MEASURES = ("share_time_gap_below_0_5", "share_time_gap_below_0_8", "share_ttc_below", "ttc_p1_s",
                   "drac_max_mps2", "share_rss_violation", "rss_margin_min_m")
#: Where a law case's run is (its summary holds the measures of the vehicles the law drove).
LAW_SUMMARY = Path("run") / "summary.json"


def read_fcd_steps(path: Path):
    """SUMO's fcd-output, one timestep at a time: (vehicle ids, speed [m/s], leaderGap [m] (NaN: no leader),
    leaderSpeed [m/s]) as arrays."""
    for el in _elements(path, "timestep"):
        vehicles = el.findall("vehicle")
        if vehicles:
            ids = [v.get("id") for v in vehicles]
            speed = np.fromiter((_number(v.get("speed")) for v in vehicles), float, len(vehicles))
            gap = np.fromiter((_number(v.get("leaderGap")) for v in vehicles), float, len(vehicles))
            ahead = np.fromiter((_number(v.get("leaderSpeed")) for v in vehicles), float, len(vehicles))
            none = gap < 0   # SUMO's -1: no leader within the range
            gap[none] = np.nan
            ahead[none] = np.nan
            yield ids, speed, gap, ahead
        el.clear()


def fcd_safety(path: Path, period: float) -> SafetyTotals:
    """The safety measures of the vehicles in an fcd-output sampled every ``period`` [s], with the RSS
    assumptions and TTC threshold of ``[safety]``'s defaults."""
    from ...scenario.schema import SafetyTable, default

    rss = RssParameters(*(float(default(SafetyTable, k)) for k in ("response_time", "accel_max", "brake_min",
                                                                    "brake_max")))
    acc = SafetyAccumulator(0, rss, float(default(SafetyTable, "ttc_threshold")), period)
    rows: dict[str, int] = {}
    for ids, speed, gap, ahead in read_fcd_steps(path):
        for vid in ids:
            if vid not in rows:
                rows[vid] = len(rows)
        acc.grow(len(rows))
        acc.update(np.fromiter(map(rows.__getitem__, ids), np.int64, len(ids)), gap, speed, ahead)
    return acc.totals()


def safety_measures(folder: Path, kind: str, m: MeasuresTable) -> dict:
    """A case's :data:`SAFETY_MEASURES`: from its run's summary (a law case: every step of the vehicles the law
    drove), else from SUMO's fcd-output of the controller's vehicles (every ``safety_period``)."""
    if kind == "sumo":
        t = fcd_safety(folder / FCD_FILE, m.safety_period).as_dict()
    else:
        from ...io.summary import read_summary

        t = dict(read_summary(folder / LAW_SUMMARY).get("safety") or {})
    vt = t.get("vehicle_time_s") or 0.0
    below = t.get("time_ttc_below_s")
    out = {name: t.get(name) for name in SAFETY_MEASURES if name != "share_ttc_below"}
    out["share_ttc_below"] = below / vt if vt and below is not None else None
    return {k: (math.nan if v is None else float(v)) for k, v in out.items()}


def case_measures(folder: Path, c: Closure, m: MeasuresTable, kind: str = "sumo") -> dict:
    """Every measure of one case folder (docs/capacity.md), with units in the names; ``kind``: "sumo" (plain
    SUMO) or "automation" (a run of a law)."""
    begin, end, counts = closure_flows(folder, c)
    mean_jam, max_jam = queue_jams(folder, c)
    n = min(len(counts), mean_jam.shape[1])
    queue = cap.queue_present(mean_jam[:, :n], m.queue_length)
    flow = cap.flows_vph(counts[:n], begin[:n], end[:n])
    d = cap.discharge(flow, queue, c.lanes_in, begin[:n], m.sustain, m.persist)
    tr = read_trips(folder / TRIPS_FILE)
    t = cap.trips(tr["duration"], tr["timeLoss"], tr["departDelay"], tr["arrived"])
    out = {"discharge_vphpl": d.discharge_rate, "breakdown_vphpl": d.breakdown_flow,
           "peak_flow_vphpl": cap.peak_flow(flow, c.lanes_in, m.sustain), "breakdown_time_s": d.breakdown_time, "discharge_intervals": d.discharge_intervals,
           "queue_intervals": d.queue_intervals, "max_queue_m": cap.largest_queue(max_jam),
           "travel_time_s": t.travel_time, "delay_s": t.delay, "vehicles_arrived": t.vehicles}
    if m.ssm:
        s = read_conflicts(folder / SSM_FILE)
        k = cap.conflicts(s["ego"], s["foe"], s["time"], s["ttc"], m.ttc_threshold)
        out |= {"min_ttc_s": k.min_ttc, "conflicts": k.below}
    if m.emissions:
        em = read_edge_sums(folder / EMISSIONS_FILE, ("fuel_abs", "CO2_abs"))
        dist = read_edge_sums(folder / EDGES_FILE, ("distance",))["distance"]
        out |= {"fuel_g_per_vkm": cap.per_vehicle_km(em["fuel_abs"], dist),
                "co2_g_per_vkm": cap.per_vehicle_km(em["CO2_abs"], dist), "vehicle_km": dist / 1000.0}
    if m.safety:
        out |= safety_measures(folder, kind, m)
    return out | read_log_counts(folder / LOG_FILE)
