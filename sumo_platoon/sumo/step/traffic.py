"""Automated vehicles in traffic: any share of a simulation's vehicles driven by the law, in platoons that form
and split as they drive.

A vehicle is taken over when it departs (``[automation]`` says which: vehicles of some vTypes, or a share of
the departing vehicles of some flows) and leaves when it arrives, teleports, vanishes or is released.  Its
v_d(x) comes from the lanes of its own route (:class:`RouteProfiles`: one profile per route and lane,
rebuilt when a limit changes; all of them in one :class:`~sumo_platoon.control.profile.ProfileStack`).  It
follows whatever SUMO reports ahead of it within the sensor range; SUMO's lane-change model changes its
lanes.  Consecutive automated vehicles form platoons (:mod:`sumo_platoon.control.formation`): a member keeps
the time headway T behind the vehicle it is linked to; a platoon's head drives v_d and keeps the larger
``head_headway`` to what is ahead.

The vehicles are rows of arrays with room to grow; a vehicle that leaves is replaced by the last row, so
taking a vehicle over or letting it go costs the same whatever the number of vehicles.  One step (:meth:`Traffic.step`):

1. **read**: odometer, speed and lane of every vehicle; what SUMO reports ahead of each;
2. **platoons**: the links of this step (joins, splits, cut-ins);
3. **law**: v_d(x) and v_d'(x) of each on its own profile; the switched feedback with the decay laws of the
   policy (a saturated spacing law bounds how fast a member closes a gap: the catch-up);
4. **actuator**: the law's command saturated (``max_decel`` bounds the braking for a cut-in);
5. **caps**: v_d + ``catch_up_speed`` (members that close a gap one behind the other would otherwise add their
   margins up); the safety cap, which may brake harder to keep ``min_gap`` behind what is ahead; SUMO's own
   safe speed (speed mode 25) still acts for a stop, a junction's foes, a red light, the end of a lane it must
   leave.  The vehicle keeps its vType's tau, so lane changers leave it a human driver's gap; in a step in
   which SUMO's safe speed, with that tau, would brake it for the vehicle ahead, it is off for that vehicle
   and the safety cap guards it (:mod:`.sumo_safe_speed`).  With ``cooperative_merge`` the vehicle has
   SUMO's tau of one step instead: lane changers then need only that one step's gap;
6. **apply**: ``setSpeed`` for every vehicle.
"""
from __future__ import annotations

import bisect
import itertools
from dataclasses import dataclass, field

import numpy as np

from ...control.formation import CUT_IN, JOIN, REFUSED, SPLIT, chains, update_links
from ...control.law import Feedback, generalized_feedback
from ...control.profile import ProfileError, ProfileStack, SpeedProfile
from ...control.safety import cap_speeds, stopping_speed
from ..kernel import SumoError
from ..prepare.network import NetworkError, route_stretches
from .state import StepState
from .sumo_safe_speed import SAFE_SPEED_BIT, SumoSafeSpeed


@dataclass(frozen=True)
class AutomationPolicy:
    """How the automated vehicles drive and form platoons (``[automation]``; units in the names' docs)."""

    time_headway: float = 1.0        # T behind the vehicle a member is linked to [s]
    head_headway: float = 2.0        # a head's time headway to the vehicle ahead [s]
    speed_law: int = 0               # decay-law codes and settings (control.law.DECAY_LAWS)
    speed_gain: float = 1.0          # [1/s]
    speed_scale: float = 1.0         # [m/s]
    spacing_law: int = 1             # saturated: a member closes a gap at most spacing_gain*spacing_scale faster
    spacing_gain: float = 1.0        # [1/s]
    spacing_scale: float = 2.0       # [m]
    catch_up_speed: float = 2.0      # [m/s] never faster than v_d(x) by more than this
    max_accel: float = 2.6           # [m/s^2] the law's largest acceleration
    max_decel: float = 3.0           # [m/s^2] the law's hardest braking (a cut-in); the safety cap may brake harder
    safety_decel: float = 4.5        # [m/s^2] the braking the safety cap assumes for both vehicles
    min_gap: float = 2.0             # [m] the bumper gap the safety cap keeps at a stop
    sensor_range: float = 150.0      # [m]
    join_distance: float = 100.0     # [m] a head joins the automated vehicle ahead within this gap
    split_distance: float = 150.0    # [m] a link splits beyond this gap
    max_size: int = 10               # vehicles in a platoon at most
    route_lookahead: float = 500.0   # [m] how far two routes must go on together for a link
    speed_mode: int = 25             # SUMO's speed mode: its safe speed, right of way and red lights kept
    lc_mode: int = 1621              # SUMO's lane-change mode (its default)
    cooperative_merge: bool = False  # lane changers need one step's gap in front of it (its tau: one step)


@dataclass(frozen=True)
class Selection:
    """Which departing vehicles the law drives (see :class:`~sumo_platoon.scenario.schema.AutomationTable`).

    A vehicle whose vType is in ``vtypes`` and whose flow is in ``flows`` (an empty set or None: any) is a
    candidate; a candidate is automated with probability ``share`` (None: always), drawn with ``seed`` in the
    order SUMO inserts the vehicles.  An automated vehicle gets ``vtype``; with ``share`` and no ``vtype`` a
    copy of its own vType named ``<vType>@auto``; else it keeps its own.
    """

    vtypes: frozenset = frozenset()
    share: float | None = None
    flows: frozenset | None = None
    seed: int = 0
    vtype: str | None = None

    def rng(self) -> np.random.Generator:
        return np.random.default_rng(self.seed)

    def choose(self, vehicle: str, own_type: str, rng) -> tuple[bool, str | None]:
        """Whether a departing vehicle is automated, and the vType it gets (None: its own)."""
        if self.vtypes and own_type not in self.vtypes:
            return False, None
        if self.flows is not None and flow_of(vehicle) not in self.flows:
            return False, None
        if self.share is not None and not rng.random() < self.share:
            return False, None
        if self.vtype is not None:
            return True, self.vtype
        return True, (f"{own_type}@auto" if self.share is not None else None)


def flow_of(vehicle: str) -> str:
    """The flow a vehicle of SUMO's came from: its id up to the last dot (``flow.3`` -> ``flow``)."""
    return vehicle.rsplit(".", 1)[0] if "." in vehicle else ""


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


@dataclass
class PlatoonEvents:
    """What the platoons did during the run: ``platoons.csv``'s rows, and counts for the summary."""

    rows: list = field(default_factory=list)    # (time [s], platoon, vehicle, event, reason)
    cut_ins: int = 0
    refused: int = 0
    sizes: list = field(default_factory=list)   # (time [s], sizes of the platoons then), every second


#: Per-row arrays of :class:`Traffic` (name -> dtype, fill value).
_ROWS = {"ids": (object, None), "number": (np.int64, 0), "depart_x": (float, 0.0), "length": (float, 0.0),
         "sumo_min_gap": (float, 0.0), "route": (np.int64, 0), "lane": (np.int64, -1), "key": (np.int64, 0),
         "link": (np.int64, -1), "platoon": (np.int64, -1), "refused": (bool, False), "settled": (bool, False)}


class Traffic:
    """The automated vehicles of a simulation, taken over at departure, stepped as one set of arrays.

    Parameters
    ----------
    kernel : SumoKernel
    profiles : RouteProfiles
        v_d of each route and lane.
    policy : AutomationPolicy
    selection : Selection
        Which departing vehicles are automated.
    step_length : float
        [s]
    names : list of str
        The run's vehicle names, by number - 1: each vehicle taken over is appended.
    exclude : set of str
        Vehicles never taken over (the scenario's own platoons).
    law : LawGuard or None
        A user's law in place of the switched feedback (``[controller] law``), inside its guard; None: the
        paper's law with the policy's decay laws.
    """

    def __init__(self, kernel, profiles: RouteProfiles, policy: AutomationPolicy, selection: Selection,
                 step_length: float, names: list, exclude=(), law=None):
        self.kernel = kernel
        self.profiles = profiles
        self.policy = policy
        self.law = law
        self.selection = selection
        self.step_length = float(step_length)
        self.names = names
        self.exclude = frozenset(exclude)
        self.rng = selection.rng()
        self.n = 0
        self.rows = {name: np.full(64, fill, dtype=dtype) for name, (dtype, fill) in _ROWS.items()}
        self.id_list: list[str] = []
        self.route_ids: list[str] = []
        self.slot: dict[str, int] = {}
        self.events = PlatoonEvents()
        self.next_platoon = 0
        self.taken = 0                 # vehicles taken over so far
        self.ever: set[str] = set()    # every vehicle taken over (for what counts as ours)
        self.humans = 0                # departed vehicles left to SUMO's models
        self.max_overspeed = 0.0       # [m/s] the largest speed above the limit of the lane driven
        self.capped_steps = 0          # vehicle-steps the safety cap lowered a command
        self.speed_capped_steps = 0    # vehicle-steps the catch-up cap (v_d + catch_up_speed) lowered one
        self.last_state: StepState | None = None
        self._next_sizes = 0.0
        self._normal = np.zeros(0, dtype=bool)   # by lane code: a normal lane (not a junction's, not none)
        # bit 0 of the speed mode while the vehicle keeps its vType's tau (None: tau one step, or no bit 0)
        own_tau = not policy.cooperative_merge and policy.speed_mode & SAFE_SPEED_BIT
        self.safe_speed = SumoSafeSpeed(kernel, policy.speed_mode, step_length) if own_tau else None

    def row(self, name: str) -> np.ndarray:
        """One of the row arrays (:data:`_ROWS`), for the vehicles present."""
        return self.rows[name][:self.n]

    # --- who comes and goes --------------------------------------------------------------------------
    def depart(self, time: float, departed) -> None:
        """Take over the departed vehicles the selection names."""
        for vid in departed:
            if vid in self.exclude or vid in self.slot:
                continue
            own = self.kernel.type_ids([vid])[0]
            automated, vtype = self.selection.choose(vid, own, self.rng)
            if not automated:
                self.humans += 1
                continue
            if vtype is not None:
                self.kernel.switch_type(vid, vtype, own if vtype == f"{own}@auto" else None)
            self.take_over(time, vid)

    def take_over(self, time: float, vid: str) -> None:
        """One vehicle of the simulation driven by the law from now on (a platoon of one)."""
        k = self.kernel
        edges = k.routes([vid])[0]
        try:
            route = self.profiles.route(edges)
        except NetworkError as exc:
            raise SumoError(f"automated vehicle {vid}: {exc}") from None
        lane_id, x = self._route_position(vid, route)
        dist, _ = k.read_motion([vid])
        r = self._new_row()
        rows = self.rows
        rows["ids"][r] = vid
        rows["route"][r] = route
        rows["depart_x"][r] = x - dist[0]
        rows["length"][r] = k.lengths([vid])[0]
        # its vType's tau (None), which lane changers see, or one step's for a cooperative merge; SUMO's lane
        # limit times the speed factor leaves room for the catch-up (the law's own cap is v_d + catch_up_speed)
        k.set_following(vid, self.step_length if self.policy.cooperative_merge else None, self.policy.min_gap,
                        1.0 + (self.policy.catch_up_speed + 1.0) / self.profiles.lowest_limit(route))
        rows["sumo_min_gap"][r] = self.policy.min_gap
        lane = int(lane_id.rsplit("_", 1)[1]) if not lane_id.startswith(":") else 0
        rows["lane"][r] = lane
        rows["key"][r] = self.profiles.profile(route, lane)
        rows["link"][r] = -1
        rows["refused"][r] = False
        rows["settled"][r] = False
        rows["platoon"][r] = self._new_platoon()
        self.names.append(vid)
        rows["number"][r] = len(self.names)
        self.id_list.append(vid)
        self.route_ids.append(k.route_ids([vid])[0])
        self.slot[vid] = r
        k.take_control([vid], self.policy.speed_mode, self.policy.lc_mode)
        if self.safe_speed is not None:
            self.safe_speed.enter(vid)
        if self.law is not None:   # SUMO does not bound a commanded speed by the vType's maxSpeed: the guard does
            self.law.limit_speed(float(k.max_speeds([vid])[0]), self.step_length)
        self.taken += 1
        self.ever.add(vid)
        self.events.rows.append((time, int(rows["platoon"][r]), vid, "enter", "taken over"))

    def _relabel(self, head: int) -> None:
        """Every vehicle behind ``head`` in its chain takes its platoon id."""
        link = self.rows["link"][:self.n]
        top, _ = chains(link)
        mine = top == head
        self.rows["platoon"][:self.n][mine] = self.rows["platoon"][head]

    def _route_position(self, vid: str, route: int) -> tuple[str, float]:
        """A vehicle's lane id and its front's position [m] on the coordinate of route ``route``."""
        (lane_id,), (pos,) = self.kernel.lane_positions([vid])
        index = int(self.kernel.route_indices([vid])[0])
        if lane_id.startswith(":"):   # on a junction: past the end of its route edge
            return lane_id, float(self.profiles.ends[route][index] + pos)
        return lane_id, float(self.profiles.starts[route][index] + pos)

    def _new_row(self) -> int:
        if self.n == self.rows["ids"].size:
            for name, (dtype, fill) in _ROWS.items():
                a = self.rows[name]
                self.rows[name] = np.concatenate((a, np.full(a.size, fill, dtype=dtype)))
        self.n += 1
        return self.n - 1

    def _new_platoon(self) -> int:
        self.next_platoon += 1
        return self.next_platoon

    def leave(self, time: float, ids, reason: str, release: bool = False) -> None:
        """Vehicles that left (arrived, teleported, vanished) or are released: their rows go."""
        for vid in ids:
            r = self.slot.pop(vid, None)
            if r is None:
                continue
            if release:
                self.kernel.release([vid])
            if self.safe_speed is not None:
                self.safe_speed.leave(vid)
            rows = self.rows
            self.events.rows.append((time, int(rows["platoon"][r]), vid, "leave", reason))
            link = rows["link"][:self.n]
            for f in np.flatnonzero(link == r).tolist():   # at most one follower
                link[f] = -1
                if rows["link"][r] >= 0:   # out of the middle: the vehicles behind are a platoon of their own
                    rows["platoon"][f] = self._new_platoon()
                    self.events.rows.append((time, int(rows["platoon"][f]), self.id_list[f], SPLIT, "ahead left"))
                    self._relabel(f)
                # the head left: the next one leads the same platoon
            last = self.n - 1
            if r != last:
                for name in _ROWS:
                    rows[name][r] = rows[name][last]
                link[link == last] = r
                moved = self.id_list[last]
                self.id_list[r] = moved
                self.route_ids[r] = self.route_ids[last]
                self.slot[moved] = r
            self.id_list.pop()
            self.route_ids.pop()
            rows["ids"][last] = None
            self.n -= 1

    # --- one step -----------------------------------------------------------------------------------
    def step(self, time: float) -> StepState | None:
        """Read, platoons, law, actuator, caps, apply for every automated vehicle; None when there is none."""
        self._follow_routes()
        read = self._read(time)
        if read is None:
            self.last_state = None
            return None
        x, y, codes, leaders, gap = read
        n, p, rows = self.n, self.policy, self.rows
        lead = np.fromiter(map(self.slot.get, leaders, itertools.repeat(-1)), np.int64, n)
        link, head, place = self._platoons(time, x, lead, gap)
        x_ahead, y_ahead = self._ahead(leaders, lead, x, y, gap)
        T = np.where(link >= 0, p.time_headway, p.head_headway)
        with np.errstate(invalid="ignore"):
            # a head follows what is ahead only while it is closer than its headway; a member its platoon
            follow = (link >= 0) | (x_ahead - x - p.head_headway * y < 0)
        v_d, dv_d = self.profiles.stack.evaluate(x, rows["key"][:n])
        fb = generalized_feedback(x, y, v_d, dv_d, T, np.where(follow, x_ahead, np.nan),
                                  np.where(follow, y_ahead, np.nan), p.speed_law, p.speed_gain, p.speed_scale,
                                  p.spacing_law, p.spacing_gain, p.spacing_scale)
        if self.law is not None:
            fb = self._users_law(fb, x, y, v_d, dv_d, T, np.where(follow, x_ahead, np.nan),
                                 np.where(follow, y_ahead, np.nan))
        dt = self.step_length
        accel = np.clip(fb.accel, -p.max_decel, p.max_accel)
        command = np.maximum(y + accel * dt, 0.0)
        # the catch-up: never faster than v_d plus the catch-up speed (a member behind one that catches up
        # itself would otherwise add its own margin on top), reached braking at most max_decel
        bound = np.maximum(v_d + p.catch_up_speed, y - p.max_decel * dt)
        command, accel, over = cap_speeds(command, y, accel, bound, dt)
        self.speed_capped_steps += over
        safe = stopping_speed(gap - p.min_gap, y_ahead, p.safety_decel, dt)
        capped_command, accel, capped = cap_speeds(command, y, accel, safe, dt)
        self.capped_steps += capped
        if self.safe_speed is not None:
            self.safe_speed.apply(self.id_list, y, capped_command, gap - rows["sumo_min_gap"][:n], leaders, y_ahead)
        self.kernel.set_speeds(self.id_list, capped_command)
        self._watch_speed(y, v_d, codes)
        with np.errstate(divide="ignore", invalid="ignore"):
            headway = np.where(link >= 0, (x_ahead - x) / y, np.nan)
        member_gap = np.where(link >= 0, gap, np.nan)
        self.last_state = StepState(time, rows["ids"][:n].copy(), place, x, y, v_d,
                                    Feedback(accel, fb.mode, fb.speed_error, fb.spacing_error), capped_command,
                                    headway, member_gap, None, capped_command < command if capped else None,
                                    rows["number"][:n].copy(), lane_codes=codes,
                                    platoon=rows["platoon"][:n].copy())
        self._record_sizes(time, link, head)
        return self.last_state

    def _users_law(self, fb: Feedback, x, y, v_d, dv_d, T, x_ahead, y_ahead) -> Feedback:
        """A user's law in place of the switched feedback: called once for the members (time headway T) and once
        for the heads (``head_headway``), as the law takes one time headway; the errors stay the paper's."""
        accel, mode = np.empty_like(x), np.empty(x.size, dtype=np.int8)
        p = self.policy
        for headway in dict.fromkeys((p.time_headway, p.head_headway)):
            group = np.flatnonzero(T == headway)
            if group.size:
                ones = np.ones(group.size)
                accel[group], mode[group] = self.law(x[group], y[group], v_d[group], dv_d[group], headway,
                                                     x_ahead[group], y_ahead[group], p.speed_gain * ones,
                                                     p.spacing_gain * ones)
        return Feedback(accel, mode, fb.speed_error, fb.spacing_error)

    def _read(self, time: float):
        """x [m], speed [m/s], lane codes, SUMO's leader of each vehicle and the bumper gap to it [m]; None once
        no vehicle is left.  A vehicle SUMO no longer knows leaves (vanished)."""
        k = self.kernel
        while self.n:
            try:
                dist, y = k.read_motion(self.id_list)
                codes = k.read_lanes(self.id_list)
                leaders, gap = k.leader_gaps(self.id_list, self.policy.sensor_range)
            except k.errors:
                present = set(k.vehicle_ids())
                gone = [v for v in self.id_list if v not in present]
                if not gone:
                    raise
                self.leave(time, gone, "vanished")
                continue
            x = self.rows["depart_x"][:self.n] + dist
            self._follow_lanes(codes)
            self.profiles.watch(k)   # the stack holds the profiles rebuilt after a limit changed
            return x, y, codes, leaders, gap + self.rows["sumo_min_gap"][:self.n]
        return None

    def _follow_lanes(self, codes) -> None:
        """v_d follows the lane each vehicle is on (a lane change to a lane of another limit, on a normal edge)."""
        k, rows, n = self.kernel, self.rows, self.n
        index = k.lane_indices(codes)
        changed = np.flatnonzero((index != rows["lane"][:n]) & (index >= 0))
        for r in changed.tolist():
            name = k.lane_names[codes[r]]
            if name.startswith(":"):   # a junction lane: the profile of the lane it came from
                continue
            rows["lane"][r] = index[r]
            rows["key"][r] = self.profiles.profile(int(rows["route"][r]), int(index[r]))

    def _follow_routes(self) -> None:
        """A vehicle whose route changed (a rerouter, ``setRoute``) gets the profiles of its new route."""
        if not self.n:
            return
        now = self.kernel.route_ids(self.id_list)
        if now == self.route_ids:
            return
        for r, (old, new) in enumerate(zip(self.route_ids, now)):
            if old != new:
                self._reroute(r, new)

    def _reroute(self, r: int, route_id: str) -> None:
        k, rows = self.kernel, self.rows
        vid = self.id_list[r]
        edges = k.routes([vid])[0]
        try:
            route = self.profiles.route(edges)
        except NetworkError as exc:
            raise SumoError(f"automated vehicle {vid} was given a new route: {exc}") from None
        _, x = self._route_position(vid, route)
        dist, _ = k.read_motion([vid])
        rows["route"][r] = route
        rows["depart_x"][r] = x - dist[0]
        rows["key"][r] = self.profiles.profile(route, max(int(rows["lane"][r]), 0))
        self.route_ids[r] = route_id

    def _platoons(self, time: float, x, lead, gap):
        """This step's links (joins, splits, refused joins), recorded; each row's platoon id follows its head.
        Returns the links, and each row's head and place in its platoon (:func:`chains` of the links)."""
        p, rows, n = self.policy, self.rows, self.n
        parts = np.zeros(n, dtype=bool)
        route = rows["route"][:n]
        other = np.flatnonzero((lead >= 0) & (route != route[np.maximum(lead, 0)]))
        for r in other.tolist():
            parts[r] = self.profiles.parts(int(route[r]), float(x[r]), int(route[lead[r]]), p.route_lookahead)
        with np.errstate(invalid="ignore"):
            has = ~np.isnan(gap)
        link, ev = update_links(rows["link"][:n], lead, has, gap, parts, join_distance=p.join_distance,
                                split_distance=p.split_distance, max_size=p.max_size)
        platoon = rows["platoon"]
        refused = np.zeros(n, dtype=bool)
        for r, event, reason, other_row in zip(ev.rows, ev.events, ev.reasons, ev.others):
            vid = self.id_list[r]
            if event == SPLIT:
                self.events.rows.append((time, int(platoon[r]), vid, SPLIT, reason))
                platoon[r] = self._new_platoon()
                self.events.cut_ins += reason == CUT_IN
            elif event == JOIN:
                platoon[r] = platoon[other_row]
                self.events.rows.append((time, int(platoon[r]), vid, JOIN, reason))
            elif event == REFUSED:
                refused[r] = True
                if not rows["refused"][r]:   # once, not every step the cap refuses it
                    self.events.rows.append((time, int(platoon[other_row]), vid, REFUSED, reason))
                    self.events.refused += 1
        head, place = chains(link)
        if ev.rows:
            platoon[:n] = platoon[head]
        rows["refused"][:n] = refused
        rows["link"][:n] = link
        return link, head, place

    def _ahead(self, leaders, lead, x, y, gap):
        """Position [m] (on each row's own coordinate) and speed [m/s] of the vehicle ahead; NaN: none."""
        n, rows = self.n, self.rows
        auto = lead >= 0
        length = np.where(auto, rows["length"][:n][np.maximum(lead, 0)], 0.0)
        y_ahead = np.where(auto, y[np.maximum(lead, 0)], np.nan)
        others = np.flatnonzero(~auto & ~np.isnan(gap))
        if others.size:
            ids = [leaders[i] for i in others.tolist()]
            length[others] = self.kernel.lengths(ids)
            y_ahead[others] = self.kernel.speeds(ids)
        return x + gap + length, y_ahead

    def _watch_speed(self, y, v_d, codes) -> None:
        """The largest speed above the limit of the (normal) lane each vehicle is on, once the law has brought it
        to v_d or below (SUMO may insert a vehicle faster than its lane's limit: that speed is its driver's).

        v_d never exceeds the limit of the lane a vehicle is on (its ramps lie on the faster side of each
        change), so only the vehicles faster than their v_d are looked at.
        """
        settled = self.rows["settled"][:self.n]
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

    def _record_sizes(self, time: float, link, head) -> None:
        """Every second: the size of every platoon of two or more (``head``: each row's head)."""
        if time + 1e-9 < self._next_sizes:
            return
        self._next_sizes = time + 1.0
        size = np.bincount(head, minlength=self.n)
        heads = np.flatnonzero((link < 0) & (size >= 2))
        platoon = self.rows["platoon"]
        self.events.sizes.append((time, [(int(platoon[h]), int(size[h])) for h in heads.tolist()]))
