"""The SUMO inputs of one capacity case: the closure found on the road, its detectors, the demand, the config.

A case folder holds everything plain ``sumo -c case.sumocfg`` needs (the
network copied in, the demand, the detectors), so any case can be replayed
where it lies or after it moved:

- :func:`find_closure` reads the network and finds the lane drop on the
  study's route: the first edge with fewer lanes open to cars than the edge
  before it (or the one ``[base] closure`` names);
- :func:`detectors_xml`: an induction loop on every open lane of the closure,
  ``loop_position`` into it; a lane-area detector (E2) on every lane of the
  road before it, ``queue_detector`` long, ending where the lane ends or
  enters the closure; emission and traffic meandata of every edge;
- :func:`demand_xml`: the human drivers' vType, the controller's, their
  mixture at the case's share (a ``vTypeDistribution``) and one flow per
  piece of the demand profile;
- :func:`sumocfg_xml`: the config, with tripinfo and the SSM device.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from ...scenario.study import HUMAN, SUMO_CONTROLLERS, DemandTable, MeasuresTable
from .models import EMISSION_CLASS
from ..route.network import Network, NetworkError

#: Files of a case folder (inputs, then SUMO's outputs).
CONFIG, NET, DEMAND, DETECTORS = "case.sumocfg", "network.net.xml", "demand.rou.xml", "detectors.add.xml"
E1_FILE, E2_FILE, TRIPS_FILE, SSM_FILE = "e1.xml", "e2.xml", "tripinfo.xml", "ssm.xml"
#: SUMO's fcd-output of the measured vehicles of a SUMO case, gzipped (SUMO compresses by the name)
FCD_FILE = "fcd.xml.gz"
EMISSIONS_FILE, EDGES_FILE, LOG_FILE, LAYOUT_FILE = "emissions.xml", "edgedata.xml", "sumo.log", "layout.json"
#: The vehicle class whose lanes count as open.
VCLASS = "passenger"
#: [m] the loops stay at least this far from the zone's end.
LOOP_MARGIN = 10.0


class ClosureError(ValueError):
    """A base road whose closure or detectors cannot be found; the message names what to change."""


@dataclass(frozen=True)
class Closure:
    """The lane drop on the study's route and where its detectors go."""

    route: tuple[str, ...]
    closure: str                      # the first edge with fewer open lanes
    lanes_before: int
    lanes_in: int
    loops: tuple[tuple[str, str, float], ...] = ()           # (id, lane, pos [m])
    areas: tuple[tuple[str, tuple[str, ...], float, float, float], ...] = ()  # (id, lanes, pos, endPos, length)

    def as_dict(self) -> dict:
        return asdict(self)


def open_lanes(net: Network, edge: str) -> list[int]:
    """Indices of an edge's lanes that cars may use."""
    return [ln.index for ln in net.lanes[edge] if not ln.forbids(VCLASS)]


def _successors(net: Network, edge: str) -> set[str]:
    return {to for (frm, to) in net.connections if frm == edge}


def _predecessors(net: Network, edge: str) -> set[str]:
    return {frm for (frm, to) in net.connections if to == edge}


def chain_through(net: Network, edge: str, most: int = 1000) -> list[str]:
    """The edges before and after ``edge`` as long as each has exactly one way on (and back)."""
    route, seen = [edge], {edge}
    while len(route) < most:
        up = _predecessors(net, route[0]) - seen
        if len(up) != 1 or len(_successors(net, next(iter(up)))) != 1:
            break
        route.insert(0, up.pop())
        seen.add(route[0])
    while len(route) < most:
        down = _successors(net, route[-1]) - seen
        if len(down) != 1 or len(_predecessors(net, next(iter(down)))) != 1:
            break
        route.append(down.pop())
        seen.add(route[-1])
    return route


def lane_drops(net: Network, route: list[str]) -> list[int]:
    """Route indices k > 0 whose edge has fewer open lanes than edge k - 1."""
    return [k for k in range(1, len(route)) if len(open_lanes(net, route[k])) < len(open_lanes(net, route[k - 1]))]


def _route_of(net: Network, route, closure: str | None, where: str) -> list[str]:
    if route:
        unknown = [e for e in route if e not in net.lanes]
        if unknown:
            raise ClosureError(f"{where}.route: edge '{unknown[0]}' is not in the network {net.path.name}")
        for a, b in zip(route, route[1:]):
            if (a, b) not in net.connections:
                raise ClosureError(f"{where}.route: no connection from edge '{a}' to edge '{b}'")
        return list(route)
    if closure is not None:
        return chain_through(net, closure)
    drops = [(frm, to) for (frm, to) in net.connections if not frm.startswith(":")
             and len(open_lanes(net, to)) < len(open_lanes(net, frm))]
    if not drops:
        raise ClosureError(f"{where}: cannot find the closure: no edge of the network {net.path.name} has fewer "
                           "lanes open to cars than the edge before it")
    if len(drops) > 1:
        found = ", ".join(f"'{to}'" for _, to in drops[:5])
        raise ClosureError(f"{where}: cannot find the closure: {len(drops)} lane drops in the network "
                           f"{net.path.name} ({found}); name one with [base] closure (and [base] route)")
    return chain_through(net, drops[0][1])


def find_closure(net: Network, route=None, closure: str | None = None, where: str = "[base]") -> tuple:
    """The study's route and the index of its closure edge; :class:`ClosureError` when there is none."""
    if closure is not None and closure not in net.lanes:
        raise ClosureError(f"{where}.closure: edge '{closure}' is not in the network {net.path.name}")
    edges = _route_of(net, route, closure, where)
    drops = lane_drops(net, edges)
    if closure is not None:
        if closure not in edges:
            raise ClosureError(f"{where}.closure: edge '{closure}' is not on the route {edges}")
        k = edges.index(closure)
        if k not in drops:
            raise ClosureError(f"{where}.closure: edge '{closure}' has no fewer open lanes than the edge before it "
                               f"on the route: not a lane drop")
        return edges, k
    if not drops:
        raise ClosureError(f"{where}: cannot find the closure: no edge of the route {edges} has fewer open lanes "
                           f"than the edge before it")
    return edges, drops[0]


def _upstream_lanes(net: Network, edges: list[str], k: int, lane: int, length: float):
    """The lanes of one E2 ending at the end of lane ``lane`` of route edge ``k``, back along the route."""
    lanes, total = [net.lanes[edges[k]][lane]], net.lanes[edges[k]][lane].length
    while total < length and k > 0:
        conns = [c for c in net.connections.get((edges[k - 1], edges[k]), []) if c.to_lane == lanes[0].index]
        if not conns:
            break
        k -= 1
        up = net.lanes[edges[k]][min(conns, key=lambda c: abs(c.from_lane - lanes[0].index)).from_lane]
        lanes.insert(0, up)
        total += up.length
    return lanes, min(total, length)


def place_detectors(net: Network, edges: list[str], k: int, m: MeasuresTable) -> Closure:
    """Loops past the closure and lane-area detectors before it (see the module)."""
    zone = net.lanes[edges[k]]
    inside = open_lanes(net, edges[k])
    zone_length = min(zone[i].length for i in inside)
    if zone_length < 2 * LOOP_MARGIN:
        raise ClosureError(f"[base]: the closure's edge '{edges[k]}' is {zone_length:.1f} m long: too short for "
                           f"the loops (at least {2 * LOOP_MARGIN:g} m)")
    pos = min(m.loop_position, zone_length - LOOP_MARGIN)
    loops = tuple((f"closure_{i}", zone[i].id, round(pos, 3)) for i in inside)
    before = open_lanes(net, edges[k - 1])
    areas = []
    for i in before:
        lanes, length = _upstream_lanes(net, edges, k - 1, i, m.queue_detector)
        if length < 2 * LOOP_MARGIN:
            raise ClosureError(f"[base]: the lanes before the closure '{edges[k]}' are too short for the queue's "
                               f"detectors ({length:.1f} m)")
        start = sum(ln.length for ln in lanes) - length
        areas.append((f"queue_{i}", tuple(ln.id for ln in lanes), round(start, 3), round(lanes[-1].length, 3),
                      round(length, 3)))
    return Closure(tuple(edges), edges[k], len(before), len(inside), loops, tuple(areas))


def detectors_xml(c: Closure, m: MeasuresTable, end: float) -> str:
    """SUMO's detectors and meandata of a case (files relative to the case folder)."""
    period = f"{m.interval:g}"
    lines = ["<!-- The closure's loops, the queue's lane-area detectors (ending where each lane ends or enters the "
             "closure), and meandata of every edge (sumo-platoon capacity). -->", "<additional>"]
    for det, lane, pos in c.loops:
        lines.append(f'  <inductionLoop id="{det}" lane="{lane}" pos="{pos:g}" period="{period}" file="{E1_FILE}"/>')
    for det, lanes, pos, end_pos, _ in c.areas:
        lines.append(f'  <laneAreaDetector id="{det}" lanes="{" ".join(lanes)}" pos="{pos:g}" endPos="{end_pos:g}" '
                     f'period="{period}" speedThreshold="{m.queue_speed:g}" timeThreshold="1" jamThreshold="10" '
                     f'file="{E2_FILE}"/>')
    whole = f"{end:g}"
    lines.append(f'  <edgeData id="traffic" period="{whole}" file="{EDGES_FILE}"/>')
    if m.emissions:
        lines.append(f'  <edgeData id="emissions" type="emissions" period="{whole}" file="{EMISSIONS_FILE}"/>')
    return "\n".join(lines + ["</additional>"]) + "\n"


# --- the demand ----------------------------------------------------------------------------------
def piece_rates(d: DemandTable) -> list[tuple[float, float, float]]:
    """(begin [s], end [s], mean flow [veh/h]) of each piece of the profile, the profile's mean over the piece."""
    t = np.asarray(d.times, dtype=float)
    q = np.asarray(d.flows, dtype=float)
    out, begin = [], float(t[0])
    while begin < t[-1] - 1e-9:
        end = min(begin + d.piece, float(t[-1]))
        x = np.linspace(begin, end, 65)
        out.append((begin, end, float(np.trapezoid(np.interp(x, t, q), x) / (end - begin))))
        begin = end
    return out


def controller_vtype(name: str, attributes: dict) -> dict:
    """The vType attributes of SUMO's model ``name`` (or the human drivers', Krauss unless they say otherwise)."""
    base = {"carFollowModel": SUMO_CONTROLLERS.get(name, "Krauss"), "emissionClass": EMISSION_CLASS}
    return base | dict(attributes)


def _vtype(vid: str, attrs: dict, probability: float | None = None, indent: str = "  ", fcd: bool = False) -> str:
    text = " ".join(f"{k}={quoteattr(str(v))}" for k, v in attrs.items())
    prob = f' probability="{probability:.6g}"' if probability is not None else ""
    if fcd:   # SUMO's fcd device on this vType's vehicles only (the safety measures of a SUMO case)
        return f'{indent}<vType id="{vid}"{prob} {text}>\n{indent}  <param key="has.fcd.device" value="true"/>\n' \
               f'{indent}</vType>'
    return f'{indent}<vType id="{vid}"{prob} {text}/>'


@dataclass(frozen=True)
class Mix:
    """Who drives: the human drivers' vType, and a controller's at a share (share 0: humans only)."""

    human: dict
    controller: str = HUMAN
    vtype: dict = field(default_factory=dict)
    share: float = 0.0
    fcd: bool = False   # SUMO's fcd device on the measured vehicles: the controller's (share 0: the humans)


def vtype_id(controller: str) -> str:
    """The vType id of a controller's vehicles: its name, a user's law ``pkg.mod:fn`` as ``pkg.mod-fn``."""
    return controller.replace(":", "-")


def vtypes_xml(mix: Mix) -> tuple[list[str], str]:
    """The vType lines and the type id the flows use."""
    if mix.controller == HUMAN or mix.share <= 0.0:
        return [_vtype(HUMAN, mix.human, fcd=mix.fcd)], HUMAN
    vid = vtype_id(mix.controller)
    if mix.share >= 1.0:
        return [_vtype(vid, mix.vtype, fcd=mix.fcd)], vid
    lines = ['  <vTypeDistribution id="mix">', _vtype(HUMAN, mix.human, 1.0 - mix.share, "    "),
             _vtype(vid, mix.vtype, mix.share, "    ", fcd=mix.fcd), "  </vTypeDistribution>"]
    return lines, "mix"


def demand_xml(route: tuple[str, ...], d: DemandTable, mix: Mix) -> str:
    """The routes file: the vTypes, the route and one flow per piece of the profile."""
    types, type_id = vtypes_xml(mix)
    lines = [f"<!-- The demand: {', '.join(f'{q:g}' for q in d.flows)} veh/h at {', '.join(f'{t:g}' for t in d.times)} "
             f"s, {d.arrivals} arrivals; {mix.controller} at share {mix.share:g} (sumo-platoon capacity). -->",
             "<routes>", *types, f'  <route id="study" edges="{" ".join(route)}"/>']
    for j, (begin, end, q) in enumerate(piece_rates(d)):
        if q <= 0.0:
            continue
        rate = f'period="exp({q / 3600.0:.9g})"' if d.arrivals == "poisson" else f'vehsPerHour="{q:.6g}"'
        lines.append(f'  <flow id="d{j}" type="{type_id}" route="study" begin="{begin:g}" end="{end:g}" {rate} '
                     f'departLane="{d.depart_lane}" departSpeed="{d.depart_speed}"/>')
    return "\n".join(lines + ["</routes>"]) + "\n"


def sumocfg_xml(seed: int, step_length: float, end: float, m: MeasuresTable, additional=(), fcd: bool = False) -> str:
    """The case's config: every path relative to the case folder (``additional``: the base's own files; ``fcd``:
    SUMO's fcd-output of the vehicles whose vType has the fcd device, with their leaders, for the safety
    measures of a SUMO case)."""
    extra = "".join(f",{a}" for a in additional)
    fcd_output = fcd_devices = ""
    if fcd:
        fcd_output = f"""    <fcd-output value="{FCD_FILE}"/>
    <fcd-output.attributes value="speed,leaderGap,leaderSpeed"/>
    <fcd-output.max-leader-distance value="{m.safety_range:g}"/>
"""
        fcd_devices = f"""    <device.fcd.probability value="0"/>
    <device.fcd.period value="{m.safety_period:g}"/>
"""
    ssm = ""
    if m.ssm:
        ssm = f"""    <device.ssm.probability value="{m.ssm_share:g}"/>
    <device.ssm.deterministic value="true"/>
    <device.ssm.measures value="TTC"/>
    <device.ssm.thresholds value="{m.ssm_threshold:g}"/>
    <device.ssm.range value="{m.ssm_range:g}"/>
    <device.ssm.file value="{SSM_FILE}"/>
"""
    return f"""<?xml version="1.0" encoding="UTF-8"?>
<!-- One case of a capacity study: replay it with  sumo -c {CONFIG}  (sumo-platoon capacity). -->
<configuration>
  <input>
    <net-file value="{NET}"/>
    <route-files value="{DEMAND}"/>
    <additional-files value="{DETECTORS}{extra}"/>
  </input>
  <time>
    <begin value="0"/>
    <end value="{end:g}"/>
    <step-length value="{step_length:g}"/>
  </time>
  <processing>
    <time-to-teleport value="-1"/>
  </processing>
  <random_number>
    <seed value="{seed}"/>
  </random_number>
  <output>
    <tripinfo-output value="{TRIPS_FILE}"/>
    <tripinfo-output.write-unfinished value="true"/>
{fcd_output}  </output>
  <report>
    <log value="{LOG_FILE}"/>
    <no-step-log value="true"/>
    <duration-log.statistics value="true"/>
  </report>
  <devices>
{ssm}{fcd_devices}  </devices>
</configuration>
"""


#: [veh/h/lane] HCM 2010 Exhibit 10-14: the capacity of a short-term work zone, by (lanes before, lanes open).
HCM_CAPACITY = {(2, 1): 1400.0, (3, 2): 1450.0}
#: [veh/h/lane] the HCM's value for other lane drops (the lower of the two above).
HCM_OTHER = 1400.0


def hcm_capacity(lanes_before: int, lanes_in: int) -> float:
    """[veh/h/lane] the HCM's capacity of a short-term work zone closing ``lanes_before`` lanes to ``lanes_in``."""
    return HCM_CAPACITY.get((lanes_before, lanes_in), HCM_OTHER)


def check_demand(d: DemandTable, c: Closure) -> str | None:
    """A warning when the demand never exceeds the closure's capacity (the HCM's): no queue may form, so there
    is no queue discharge to measure."""
    per_lane = hcm_capacity(c.lanes_before, c.lanes_in)
    peak = max(d.flows)
    if peak <= per_lane * c.lanes_in:
        return (f"[demand].flows: the highest demand, {peak:g} veh/h, never exceeds the closure's capacity "
                f"({c.lanes_before} to {c.lanes_in} lanes, HCM 2010: {per_lane:g} veh/h/lane, "
                f"{per_lane * c.lanes_in:g} veh/h): no queue may form, and then no queue discharge can be measured")
    return None


def read_network(path: Path) -> Network:
    """The base's network, or a :class:`ClosureError` that names it."""
    try:
        return Network.read(path)
    except NetworkError as exc:
        raise ClosureError(str(exc)) from None
