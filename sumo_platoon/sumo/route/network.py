"""The route coordinate: a SUMO network read, and where each route edge lies along a route.

The route coordinate x [m] runs along a vehicle's lane from the start of the
route's first edge, through the junction (internal) lanes between edges, as
SUMO's odometer (``vehicle.getDistance``) counts it.  This module reads
``.net.xml`` files directly (no libsumo), so profiles and placement can be
computed and tested without a running simulation.  It is the room below
``prepare/``, ``step/`` and ``readouts/``: all three locate vehicles with it.
"""
from __future__ import annotations

import difflib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np


class NetworkError(ValueError):
    """A network file or a route that cannot be used."""


def _open_net(path: Path):
    """A network file to parse: a gzip-compressed one (``.net.xml.gz``, as SUMO reads them) is unpacked on the fly."""
    if path.suffix == ".gz":
        import gzip

        return gzip.open(path)
    return path


@dataclass
class Lane:
    id: str
    index: int
    speed: float   # speed limit [m/s]
    length: float  # [m]
    allow: str = ""      # the lane's permissions as the .net.xml writes them (space-separated classes)
    disallow: str = ""

    def forbids(self, vclass: str) -> bool:
        """Whether the network's own permissions keep ``vclass`` off this lane."""
        disallow, allow = self.disallow.split(), self.allow.split()
        if "all" in disallow or vclass in disallow:
            return True
        return bool(allow) and "all" not in allow and vclass not in allow


@dataclass
class Connection:
    from_lane: int
    to_lane: int
    via: str | None


@dataclass
class Network:
    """The parts of a ``.net.xml`` the plugin needs."""

    path: Path
    lanes: dict[str, list[Lane]] = field(default_factory=dict)      # normal edge id -> lanes by index
    internal: dict[str, Lane] = field(default_factory=dict)         # internal lane id -> lane
    connections: dict[tuple[str, str], list[Connection]] = field(default_factory=dict)
    internal_next: dict[str, str] = field(default_factory=dict)     # internal lane -> next internal lane (via chains)

    @classmethod
    def read(cls, path: Path) -> "Network":
        path = Path(path)
        net = cls(path)
        try:
            for _, el in ET.iterparse(_open_net(path), events=("end",)):
                if el.tag == "edge":
                    lanes = [Lane(ln.get("id"), int(ln.get("index")), float(ln.get("speed")),
                                  float(ln.get("length")), ln.get("allow", ""), ln.get("disallow", ""))
                             for ln in el.iter("lane")]
                    if el.get("function") == "internal":
                        for ln in lanes:
                            net.internal[ln.id] = ln
                    else:
                        net.lanes[el.get("id")] = sorted(lanes, key=lambda ln: ln.index)
                    el.clear()
                elif el.tag == "connection":
                    frm, to = el.get("from"), el.get("to")
                    if frm.startswith(":"):
                        if to.startswith(":"):
                            net.internal_next[f"{frm}_{el.get('fromLane')}"] = f"{to}_{el.get('toLane')}"
                        elif el.get("via"):
                            net.internal_next[f"{frm}_{el.get('fromLane')}"] = el.get("via")
                    else:
                        net.connections.setdefault((frm, to), []).append(
                            Connection(int(el.get("fromLane")), int(el.get("toLane")), el.get("via")))
        except (ET.ParseError, TypeError, ValueError) as exc:
            raise NetworkError(f"{path}: not a readable SUMO network ({exc})") from None
        if not net.lanes:
            raise NetworkError(f"{path}: no edges found; is this a SUMO .net.xml?")
        return net

    def via_length(self, via: str | None) -> float:
        """Length [m] of the junction lanes a connection drives through."""
        total, seen = 0.0, set()
        while via and via in self.internal and via not in seen:
            seen.add(via)
            total += self.internal[via].length
            via = self.internal_next.get(via)
        return total


@dataclass
class RouteGeometry:
    """Where each route edge lies on the route coordinate, for one lane.

    ``start[k]`` and ``end[k]`` [m] bound the platoon's lane on edge k;
    the gap ``start[k+1] - end[k]`` is the junction lane between them.
    """

    edges: list[str]
    lane_index: list[int]   # platoon's lane index on each edge
    lane_ids: list[str]
    start: np.ndarray       # [m]
    end: np.ndarray         # [m]
    speed_limit: np.ndarray  # [m/s] of the platoon's lane on each edge
    #: planned moves of the whole platoon: (edge index k, from lane, to lane) on edge k
    moves: list = field(default_factory=list)
    #: for each move, the lanes that make up its target lane around edge k, as (lane id, route
    #: position [m] of the lane's start): the target lane itself, every lane (junction lanes
    #: included) that leads into it within ``reach`` metres upstream, on the route or not (a merging
    #: main line), and the lane it leads to on the next route edge with the junction lanes between
    move_lanes: list = field(default_factory=list)

    @property
    def length(self) -> float:
        return float(self.end[-1])

    def locate(self, x):
        """Edge index and lane position [m] of route positions x (array).

        A position inside a junction gap is put at the end of the edge before.
        """
        x = np.asarray(x, dtype=float)
        k = np.clip(np.searchsorted(self.start, x, side="right") - 1, 0, len(self.edges) - 1)
        pos = np.minimum(x - self.start[k], self.end[k] - self.start[k])
        return k, pos


def route_geometry(net: Network, edges: list[str], lane: int, change_lanes: bool = False,
                   reach: float = 300.0, closed=frozenset()) -> RouteGeometry:
    """Route coordinate of each edge of ``edges`` for a platoon starting on lane ``lane``.

    The platoon keeps its lane index where the next edge has it; otherwise it
    follows the connection SUMO has from its lane.  Where its lane has no
    connection to the next edge (a closed or ending lane), ``change_lanes``
    plans a move of the whole platoon, on that edge, to the nearest lane
    that has one (recorded in ``moves``; the edge's limit is the lower of the
    two lanes'; ``move_lanes`` lists the lanes of each move's target lane, ``reach``
    [m] upstream and on the next edge).  Lanes in ``closed`` (ids of lanes SUMO closed during the
    run) are driven neither into nor out of.  Raises :class:`NetworkError` naming the first unknown
    edge, missing lane or missing connection.
    """
    if not edges:
        raise NetworkError("the route has no edges")
    unknown = [e for e in edges if e not in net.lanes]
    if unknown:
        near = {e: difflib.get_close_matches(e, net.lanes, n=1) for e in unknown}
        raise NetworkError("; ".join(f"edge '{e}' is not in the network {net.path.name}"
                                     + (f" (did you mean '{near[e][0]}'?)" if near[e] else "") for e in unknown))
    lanes_first = net.lanes[edges[0]]
    if not 0 <= lane < len(lanes_first):
        raise NetworkError(f"edge '{edges[0]}' has {len(lanes_first)} lane(s): lane {lane} does not exist "
                           f"(allowed 0..{len(lanes_first) - 1})")
    start, end, limits, idx, ids, moves = [], [], [], [], [], []
    x, cur = 0.0, lane
    for k, e in enumerate(edges):
        if cur >= len(net.lanes[e]):
            raise NetworkError(f"edge '{e}' has {len(net.lanes[e])} lane(s): the platoon's lane {cur} "
                               "is not on it")
        ln = net.lanes[e][cur]
        start.append(x)
        x += ln.length
        end.append(x)
        limits.append(ln.speed)
        idx.append(cur)
        ids.append(ln.id)
        if k + 1 < len(edges):
            nxt = edges[k + 1]
            conns = net.connections.get((e, nxt), [])
            if not conns:
                raise NetworkError(f"route is not connected: no connection from edge '{e}' to edge '{nxt}'")
            if closed:
                conns = [c for c in conns if net.lanes[e][c.from_lane].id not in closed
                         and net.lanes[nxt][c.to_lane].id not in closed]
                if not conns:
                    raise NetworkError(f"every lane from edge '{e}' to edge '{nxt}' is closed")
            mine = [c for c in conns if c.from_lane == cur]
            if not mine and change_lanes:
                target = min({c.from_lane for c in conns}, key=lambda j: (abs(j - cur), j))
                moves.append((k, cur, target))
                cur = target
                to = net.lanes[e][cur]
                limits[-1] = min(limits[-1], to.speed)
                ids[-1] = to.id
                mine = [c for c in conns if c.from_lane == cur]
            if not mine:
                raise NetworkError(f"lane {cur} of edge '{e}' has no connection to edge '{nxt}' "
                                   f"(lanes connected: {sorted({c.from_lane for c in conns})}; "
                                   f"[platoon] change_lanes = true lets the platoon move there as a whole)")
            same = [c for c in mine if c.to_lane == cur]
            c = (same or mine)[0]
            x += net.via_length(c.via)
            cur = c.to_lane
    move_lanes = [_target_lanes(net, edges, k, b, start, idx, reach) for k, _, b in moves]
    return RouteGeometry(list(edges), idx, ids, np.array(start), np.array(end), np.array(limits), moves,
                         move_lanes)


def _via_lanes(net: Network, via: str | None, x: float) -> list[tuple[str, float]]:
    """The junction lanes of a connection's ``via`` chain with the route position [m] each starts at (from x)."""
    out, seen = [], set()
    while via and via in net.internal and via not in seen:
        seen.add(via)
        out.append((via, x))
        x += net.internal[via].length
        via = net.internal_next.get(via)
    return out


def _target_lanes(net: Network, edges: list[str], k: int, lane: int, start: list, idx: list,
                  reach: float) -> list[tuple[str, float]]:
    """Lanes of a move's target lane (see :attr:`RouteGeometry.move_lanes`)."""
    out = [(net.lanes[edges[k]][lane].id, start[k])]
    seen = {out[0][0]}
    frontier = [(edges[k], lane, start[k])]
    while frontier:   # upstream, against the connections
        e, ln, x0 = frontier.pop()
        for (frm, to), conns in net.connections.items():
            if to != e:
                continue
            for c in conns:
                up = net.lanes[frm][c.from_lane]
                if c.to_lane != ln or up.id in seen:
                    continue
                x_via = x0 - net.via_length(c.via)
                out += [v for v in _via_lanes(net, c.via, x_via) if v[0] not in seen]
                seen.update(v for v, _ in out)
                out.append((up.id, x_via - up.length))
                seen.add(up.id)
                if x_via - up.length > start[k] - reach:
                    frontier.append((frm, c.from_lane, x_via - up.length))
    if k + 1 < len(edges):   # downstream: where the target lane leads on the route
        nxt = [c for c in net.connections.get((edges[k], edges[k + 1]), [])
               if c.from_lane == lane and c.to_lane == idx[k + 1]]
        if nxt:
            out += _via_lanes(net, nxt[0].via, start[k] + net.lanes[edges[k]][lane].length)
        out.append((net.lanes[edges[k + 1]][idx[k + 1]].id, start[k + 1]))
    return out


def route_stretches(net: Network, edges, lane: int):
    """Where each edge of a route lies on its route coordinate [m] for a vehicle on lane index ``lane``, and the
    limit [m/s] of that lane on each edge: ``(start, end, limits, lane ids)``.

    Unlike :func:`route_geometry` nothing is refused: on an edge with fewer lanes the vehicle is on its
    last lane, and between two edges it takes a connection from its lane if there is one (else any): a
    vehicle that SUMO's lane-change model drives may be on any lane.  Raises :class:`NetworkError` for an
    edge that is not in the network or two edges that are not connected.
    """
    unknown = [e for e in edges if e not in net.lanes]
    if unknown:
        raise NetworkError(f"edge '{unknown[0]}' is not in the network {net.path.name}")
    start, end, limits, ids = [], [], [], []
    x = 0.0
    for k, e in enumerate(edges):
        lanes = net.lanes[e]
        cur = min(max(int(lane), 0), len(lanes) - 1)
        ln = lanes[cur]
        start.append(x)
        x += ln.length
        end.append(x)
        limits.append(ln.speed)
        ids.append(ln.id)
        if k + 1 < len(edges):
            conns = net.connections.get((e, edges[k + 1]), [])
            if not conns:
                raise NetworkError(f"route is not connected: no connection from edge '{e}' to edge '{edges[k + 1]}'")
            mine = [c for c in conns if c.from_lane == cur] or conns
            x += net.via_length(mine[0].via)
    return np.array(start), np.array(end), np.array(limits), ids
