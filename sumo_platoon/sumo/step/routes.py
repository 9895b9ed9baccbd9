"""The road stage of the automated vehicles in traffic: each one's route, its lane and its v_d profile.

Each automated vehicle drives on the coordinate of its own route (SUMO's odometer from the start of the
route's first edge, :mod:`sumo_platoon.sumo.route`).  Its v_d is the profile of its route and the lane it is on
(:class:`~sumo_platoon.sumo.route.profiles.RouteProfiles`).  :class:`RouteFollower` keeps the rows' ``route``,
``depart_x``, ``lane`` and ``key`` (the profile) up to date: a lane change to a lane of another limit, a new
route (a rerouter, ``setRoute``), a limit that changed.  It also watches the speed against the lane limit.
"""
from __future__ import annotations

import numpy as np

from ..kernel import SumoError
from ..route.network import NetworkError


class RouteFollower:
    """Routes, lanes and profiles of the rows (a :class:`~.rows.Region` with ``route``, ``depart_x``, ``lane``,
    ``key`` and ``settled`` columns) of automated vehicles."""

    def __init__(self, kernel, profiles, rows):
        self.kernel = kernel
        self.profiles = profiles
        self.rows = rows
        self.route_ids: list[str] = []     # SUMO's route id of each row
        self.max_overspeed = 0.0           # [m/s] the largest speed above the limit of the lane driven
        self._normal = np.zeros(0, dtype=bool)   # by lane code: a normal lane (not a junction's, not none)

    def route_of(self, vid: str) -> int:
        """The route key of a vehicle (its stretches computed once)."""
        try:
            return self.profiles.route(self.kernel.routes([vid])[0])
        except NetworkError as exc:
            raise SumoError(f"automated vehicle {vid}: {exc}") from None

    def position(self, vid: str, route: int) -> tuple[str, float]:
        """A vehicle's lane id and its front's position [m] on the coordinate of route ``route``."""
        (lane_id,), (pos,) = self.kernel.lane_positions([vid])
        index = int(self.kernel.route_indices([vid])[0])
        if lane_id.startswith(":"):   # on a junction: past the end of its route edge
            return lane_id, float(self.profiles.ends[route][index] + pos)
        return lane_id, float(self.profiles.starts[route][index] + pos)

    def enter(self, r: int, vid: str, route: int) -> None:
        """Row ``r`` is vehicle ``vid``, just taken over on route ``route``: its depart point, lane and profile."""
        k, rows = self.kernel, self.rows
        lane_id, x = self.position(vid, route)
        dist, _ = k.read_motion([vid])
        rows.col("route")[r] = route
        rows.col("depart_x")[r] = x - dist[0]
        lane = int(lane_id.rsplit("_", 1)[1]) if not lane_id.startswith(":") else 0
        rows.col("lane")[r] = lane
        rows.col("key")[r] = self.profiles.profile(route, lane)
        rows.col("settled")[r] = False
        self.route_ids.append(k.route_ids([vid])[0])

    def leave(self, r: int) -> None:
        """Row ``r`` goes (before :meth:`Region.remove`: the last row's route id takes its place)."""
        self.route_ids[r] = self.route_ids[-1]
        self.route_ids.pop()

    def follow_routes(self) -> None:
        """A vehicle whose route changed (a rerouter, ``setRoute``) gets the profiles of its new route."""
        if not self.rows.n:
            return
        now = self.kernel.route_ids(self.rows.ids)
        if now == self.route_ids:
            return
        for r, (old, new) in enumerate(zip(self.route_ids, now)):
            if old != new:
                self._reroute(r, new)

    def _reroute(self, r: int, route_id: str) -> None:
        k, rows = self.kernel, self.rows
        vid = self.rows.id(r)
        try:
            route = self.profiles.route(k.routes([vid])[0])
        except NetworkError as exc:
            raise SumoError(f"automated vehicle {vid} was given a new route: {exc}") from None
        _, x = self.position(vid, route)
        dist, _ = k.read_motion([vid])
        rows.col("route")[r] = route
        rows.col("depart_x")[r] = x - dist[0]
        rows.col("key")[r] = self.profiles.profile(route, max(int(rows.col("lane")[r]), 0))
        self.route_ids[r] = route_id

    def follow_lanes(self, codes) -> None:
        """v_d follows the lane each vehicle is on (a lane change to a lane of another limit, on a normal edge)."""
        k, rows = self.kernel, self.rows
        index = k.lane_indices(codes)
        changed = np.flatnonzero((index != rows["lane"]) & (index >= 0))
        for r in changed.tolist():
            name = k.lane_names[codes[r]]
            if name.startswith(":"):   # a junction lane: the profile of the lane it came from
                continue
            rows.col("lane")[r] = index[r]
            rows.col("key")[r] = self.profiles.profile(int(rows.col("route")[r]), int(index[r]))

    def watch_speed(self, y, v_d, codes) -> None:
        """The largest speed above the limit of the (normal) lane each vehicle is on, once the law has brought it
        to v_d or below (SUMO may insert a vehicle faster than its lane's limit: that speed is its driver's).

        v_d never exceeds the limit of the lane a vehicle is on (its ramps lie on the faster side of each
        change), so only the vehicles faster than their v_d are looked at.
        """
        settled = self.rows["settled"]
        settled |= y <= v_d + 1e-6
        fast = np.flatnonzero((y > v_d) & settled)
        if not fast.size:
            return
        names = self.kernel.lane_names
        if len(self._normal) < len(names):   # lane codes seen for the first time: normal lanes or junctions
            self._normal = np.array([bool(ln) and not ln.startswith(":") for ln in names])
        at = codes[fast]
        normal = self._normal[at]
        if normal.any():
            at = at[normal]
            lanes = np.zeros(len(names), dtype=bool)
            lanes[at] = True
            asked = np.flatnonzero(lanes)   # each lane's limit read once
            limit = np.zeros(len(names))
            limit[asked] = self.kernel.lane_max_speeds([names[c] for c in asked.tolist()])
            over = y[fast[normal]] - limit[at]
            self.max_overspeed = max(self.max_overspeed, float(over.max()))
