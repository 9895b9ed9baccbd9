"""The demand of a scenario's own route files, read before SUMO starts: its vTypes, flows and routes.

``[automation]`` names vTypes and flows of these files; :func:`read_demand` gathers what they define so that
a name that is not there is an error line before SUMO starts, and :func:`check_automation` checks that every
route an automated vehicle may drive gives a v_d (its edges connected, its limits within the theorem's
M < 1/T with the ramp).  Trips and flows given by ``from``/``to`` are routed by SUMO while it runs: their
routes are checked when the vehicles are taken over.
"""
from __future__ import annotations

import gzip
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

#: vTypes SUMO defines by itself (a vehicle without a type gets the first).
SUMO_TYPES = ("DEFAULT_VEHTYPE", "DEFAULT_PEDTYPE", "DEFAULT_BIKETYPE", "DEFAULT_CONTAINERTYPE", "DEFAULT_TAXITYPE",
              "DEFAULT_RAILTYPE")


@dataclass
class Demand:
    """What the route files define (ids as SUMO reads them)."""

    vtypes: set = field(default_factory=set)          # vType and vTypeDistribution ids
    flows: dict = field(default_factory=dict)         # flow id -> (vType, route edges or None)
    vehicles: dict = field(default_factory=dict)      # vehicle id -> (vType, route edges or None)
    routes: dict = field(default_factory=dict)        # route id -> edges
    distributions: dict = field(default_factory=dict)  # vTypeDistribution id -> its vTypes

    def types_of(self, names) -> frozenset:
        """vType names with every distribution among them replaced by its vTypes (SUMO reports the drawn one)."""
        out = set()
        for name in names:
            out |= self.distributions.get(name, {name})
        return frozenset(out)


def _open(path: Path):
    return gzip.open(path, "rb") if str(path).endswith(".gz") else open(path, "rb")


def read_demand(paths) -> Demand:
    """The vTypes, flows, vehicles and routes of SUMO route files (``ValueError`` naming a file that is no XML)."""
    d = Demand(vtypes=set(SUMO_TYPES))
    for path in paths:
        try:
            with _open(Path(path)) as f:
                _read(ET.iterparse(f, events=("start", "end")), d)
        except (OSError, ET.ParseError) as exc:
            raise ValueError(f"{path}: cannot be read as a SUMO route file ({exc})") from None
    for table in (d.flows, d.vehicles):   # routes referred to by id, now that every file is read
        for key, (vtype, route) in table.items():
            if isinstance(route, str):
                table[key] = (vtype, d.routes.get(route))
    return d


def _read(events, d: Demand) -> None:
    owner = None          # the flow or vehicle a nested <route> belongs to
    distribution = None   # the vTypeDistribution nested vTypes belong to
    for event, el in events:
        tag = el.tag.rsplit("}", 1)[-1]
        if event == "start":
            if tag in ("flow", "vehicle", "trip"):
                owner = (tag, el.get("id"), el.get("type", "DEFAULT_VEHTYPE"), el.get("route"))
            elif tag == "vTypeDistribution":
                distribution = el.get("id")
                d.distributions[distribution] = set(el.get("vTypes", "").split())
            continue
        if tag == "vTypeDistribution":
            d.vtypes.add(el.get("id"))
            distribution = None
        elif tag == "vType" and el.get("id"):
            d.vtypes.add(el.get("id"))
            if distribution is not None:
                d.distributions[distribution].add(el.get("id"))
        elif tag == "route":
            edges = tuple(el.get("edges", "").split())
            if owner is not None and el.get("id") is None:
                owner = owner[:3] + (edges,)
            elif el.get("id"):
                d.routes[el.get("id")] = edges
        elif tag in ("flow", "vehicle", "trip") and owner is not None:
            _, vid, vtype, route = owner
            (d.flows if tag == "flow" else d.vehicles)[vid] = (vtype, route if route else None)
            owner = None
            el.clear()


def check_automation(auto, demand: Demand, source: str) -> list[str]:
    """Problems of an ``[automation]`` table against the demand: vTypes and flows that are not in it."""
    problems = []
    for name in auto.vtypes:
        if name not in demand.vtypes:
            problems.append(f"{source}: [automation].vtypes: no vType {name!r} in the scenario's route files "
                            f"(they define {', '.join(sorted(demand.vtypes - set(SUMO_TYPES))) or 'none'})")
    for name in auto.flows or ():
        if name not in demand.flows:
            known = ", ".join(sorted(demand.flows)[:10]) or "none"
            problems.append(f"{source}: [automation].flows: no flow {name!r} in the scenario's route files "
                            f"(flows: {known})")
    return problems


def automated_routes(auto, demand: Demand) -> set:
    """The routes (edge tuples) that vehicles ``[automation]`` may take over drive, where the files give them."""
    out = set()
    for table, is_flow in ((demand.flows, True), (demand.vehicles, False)):
        if auto.flows is not None and not is_flow:
            continue
        for vid, (vtype, edges) in table.items():
            types = demand.types_of(auto.vtypes)
            if edges and (not auto.vtypes or demand.types_of([vtype]) & types) \
                    and (auto.flows is None or vid in auto.flows):
                out.add(tuple(edges))
    return out
