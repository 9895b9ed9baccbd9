"""Everything on the road besides the platoons: background traffic, speed signs, closures.

``[traffic] routes`` are ordinary SUMO route files (vehicles, flows, any SUMO
car-following model): SUMO drives them; the platoon controller never touches
them.  ``[traffic] additional`` are SUMO additional files (variable speed
signs, detectors, rerouters...).  Before SUMO starts, the variable speed signs
in them are checked against the network and the platoon's route
(:func:`check_additional`).
"""
from __future__ import annotations

from pathlib import Path

from .network import Network
from .vss import SpeedSign, check_speed_signs, read_speed_signs


def speed_signs(sc: dict) -> list[SpeedSign]:
    """The variable speed signs of the scenario's additional files."""
    signs = []
    for path in sc["traffic"]["additional"]:
        signs += read_speed_signs(Path(path))
    return signs


def check_additional(sc: dict, net: Network, route_edges) -> list[str]:
    """Problems with the speed signs: unreadable files, unknown lanes, lanes off the route."""
    known = {ln.id for lanes in net.lanes.values() for ln in lanes}
    try:
        signs = speed_signs(sc)
    except ValueError as exc:
        return [f"[traffic].additional: {exc}"]
    return [f"[traffic].additional: {p}" for p in check_speed_signs(signs, list(route_edges), known)]


def route_files(sc: dict) -> list[str]:
    return list(sc["traffic"]["routes"])


def additional_files(sc: dict) -> list[str]:
    return list(sc["traffic"]["additional"])
