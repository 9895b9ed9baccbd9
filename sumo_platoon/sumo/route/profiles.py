"""v_d along the routes vehicles drive: one profile per route and lane, all in one stack.

A route's coordinate is SUMO's odometer from the start of its first edge (:mod:`.network`).  The automated
vehicles of ``[automation]`` each drive the profile of their route and lane; a profile is rebuilt when a lane
limit it is built from changes.
"""
from __future__ import annotations

import bisect

import numpy as np

from ...control.profile import ProfileError, ProfileStack, SpeedProfile
from ..kernel import SumoError
from .network import route_stretches


class RouteProfiles:
    """v_d of every route and lane the automated vehicles drive, in one stack; rebuilt when a lane limit changes.

    A route's coordinate is SUMO's odometer from the start of its first edge; v_d on lane index k is built from
    the limits of lane k of each edge (the last lane where an edge has fewer), with ramps of ``ramp_length``.
    """

    def __init__(self, net, ramp_length: float, time_headway: float):
        self.net = net
        self.ramp_length = float(ramp_length)
        self.time_headway = float(time_headway)
        self.stack = ProfileStack()
        self.routes: dict[tuple, int] = {}           # route edges -> route key
        self.edges: list[tuple] = []                  # route key -> edges
        self.starts: list[np.ndarray] = []            # route key -> start [m] of each edge on the route coordinate
        self.ends: list[np.ndarray] = []              # route key -> end [m] of each edge
        self.keys: dict[tuple[int, int], int] = {}    # (route key, lane) -> profile key
        self._lanes: list[list[str]] = []             # profile key -> lane ids whose limits it is built from
        self._limits: list[list[float]] = []          # profile key -> those limits when it was built
        self._polled: list[str] = []
        self._lowest: dict[int, float] = {}           # route key -> its lowest limit in the network

    def route(self, edges) -> int:
        """The key of a route (its stretches computed once)."""
        edges = tuple(edges)
        key = self.routes.get(edges)
        if key is None:
            start, end, _, _ = route_stretches(self.net, edges, 0)
            key = self.routes[edges] = len(self.edges)
            self.edges.append(edges)
            self.starts.append(start)
            self.ends.append(end)
        return key

    def lowest_limit(self, route: int) -> float:
        """[m/s] the lowest limit of any lane along a route (at least 1 m/s), from the network."""
        found = self._lowest.get(route)
        if found is None:
            found = self._lowest[route] = max(min(ln.speed for e in self.edges[route] for ln in self.net.lanes[e]),
                                              1.0)
        return found

    def profile(self, route: int, lane: int) -> int:
        """The profile key of lane index ``lane`` along route ``route`` (built the first time)."""
        lane = max(int(lane), 0)
        found = self.keys.get((route, lane))
        if found is not None:
            return found
        _, _, limits, ids = route_stretches(self.net, self.edges[route], lane)
        profile = self._built(self.starts[route], self.ends[route], limits, self.edges[route])
        key = self.keys[(route, lane)] = self.stack.add(profile)
        self._lanes.append(ids)
        self._limits.append(list(limits))
        self._polled = sorted({i for lanes in self._lanes for i in lanes})
        return key

    def _built(self, start, end, limits, edges) -> SpeedProfile:
        try:
            profile = SpeedProfile.from_limits(start, end, limits, self.ramp_length)
            profile.check_theorem(self.time_headway)
        except ProfileError as exc:
            raise SumoError(f"the route {' '.join(edges)} gives no v_d: {exc}") from None
        return profile

    def watch(self, kernel) -> bool:
        """Poll the limits of every lane a profile is built from; rebuild the profiles whose limits changed."""
        if not self._polled:
            return False
        now = dict(zip(self._polled, kernel.lane_limits(self._polled)))
        changed = False
        for key, (lanes, old) in enumerate(zip(self._lanes, self._limits)):
            new = [now[i] for i in lanes]
            if new != old:
                route = next(r for (r, _), k in self.keys.items() if k == key)
                self.stack.replace(key, self._built(self.starts[route], self.ends[route], np.array(new),
                                                    self.edges[route]))
                self._limits[key] = new
                changed = True
        return changed

    def parts(self, route_a: int, x_a: float, route_b: int, lookahead: float) -> bool:
        """Whether route ``route_b`` leaves route ``route_a`` within ``lookahead`` [m] of ``x_a`` on ``route_a``."""
        if route_a == route_b:
            return False
        edges_a, start = self.edges[route_a], self.starts[route_a]
        k = max(bisect.bisect_right(start.tolist(), x_a) - 1, 0)
        ahead = [e for e, s in zip(edges_a[k:], start[k:]) if s <= x_a + lookahead]
        b = self.edges[route_b]
        for j in range(len(b)):
            if b[j] == ahead[0]:
                return tuple(b[j:j + len(ahead)]) != tuple(ahead)
        return True
