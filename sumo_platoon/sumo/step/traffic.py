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

The vehicles are rows of arrays with room to grow (:mod:`.rows`); a vehicle that leaves is replaced by the last
row, so taking a vehicle over or letting it go costs the same whatever the number of vehicles.  One step
(:meth:`Traffic.step`):

1. **members**: vehicles SUMO no longer knows leave (the fleet has taken the arrivals and departures);
2. **read**: odometer, speed and lane of every vehicle; what SUMO reports ahead of each;
3. **road**: new routes, lanes and limits give each its profile (:mod:`.routes`);
4. **links**: the links of this step (joins, splits, cut-ins: :mod:`.forming`);
5. **ahead**: the member ahead from the arrays, anything else from SUMO's leader;
6. **estimate, law, actuator, caps** (:mod:`.traffic_drive`): what the law sees (``[sensor]``, ``[v2v]``),
   v_d(x) and v_d'(x) of each on its own profile, the switched feedback with the decay laws of the policy (a
   saturated spacing law bounds how fast a member closes a gap: the catch-up), the law's bounds and the
   ``[actuator]`` model, v_d + ``catch_up_speed`` and the safety cap, which may brake harder to keep
   ``min_gap`` behind what is ahead; SUMO's own safe speed (speed mode 25) still acts for a stop, a junction's
   foes, a red light, the end of a lane it must leave.  The vehicle keeps its vType's tau, so lane changers
   leave it a human driver's gap; in a step in which SUMO's safe speed, with that tau, would brake it for the
   vehicle ahead, it is off for that vehicle and the safety cap guards it (:mod:`.sumo_safe_speed`).  With
   ``cooperative_merge`` the vehicle has SUMO's tau of one step: lane changers then need only one step's gap;
7. **apply**: ``setSpeed`` for every vehicle, then what each applied is recorded.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..route.profiles import RouteProfiles
from .forming import FormingLinks
from .routes import RouteFollower
from .rows import Rows
from .state import StepState
from .sumo_safe_speed import SAFE_SPEED_BIT, SumoSafeSpeed
from .traffic_drive import Ahead, TrafficDriver


@dataclass(frozen=True)
class AutomationPolicy:
    """How the automated vehicles drive and form platoons: ``[automation]`` and ``[controller]`` as
    :func:`sumo_platoon.sumo.run.fleet.automation_policy` reads them (the defaults are the schema's)."""

    time_headway: float              # T behind the vehicle a member is linked to [s]
    head_headway: float              # a head's time headway to the vehicle ahead [s]
    speed_law: int                   # decay-law codes and settings (control.law.DECAY_LAWS)
    speed_gain: float                # [1/s]
    speed_scale: float               # [m/s]
    spacing_law: int                 # saturated: a member closes a gap at most spacing_gain*spacing_scale faster
    spacing_gain: float              # [1/s]
    spacing_scale: float             # [m]
    catch_up_speed: float            # [m/s] never faster than v_d(x) by more than this
    max_accel: float                 # [m/s^2] the law's largest acceleration
    max_decel: float                 # [m/s^2] the law's hardest braking (a cut-in); the safety cap may brake harder
    safety_decel: float              # [m/s^2] the braking the safety cap assumes for both vehicles
    min_gap: float                   # [m] the bumper gap the safety cap keeps at a stop
    sensor_range: float              # [m]
    join_distance: float             # [m] a head joins the automated vehicle ahead within this gap
    split_distance: float            # [m] a link splits beyond this gap
    max_size: int                    # vehicles in a platoon at most
    route_lookahead: float           # [m] how far two routes must go on together for a link
    speed_mode: int                  # SUMO's speed mode: its safe speed, right of way and red lights kept
    lc_mode: int                     # SUMO's lane-change mode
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
    options : ControlOptions or None
        The realism of ``[actuator]``, ``[sensor]`` and ``[v2v]`` and the spacing policy; None: exact.
    """

    def __init__(self, kernel, profiles: RouteProfiles, policy: AutomationPolicy, selection: Selection,
                 step_length: float, names: list, exclude=(), law=None, options=None):
        self.kernel = kernel
        self.profiles = profiles
        self.policy = policy
        self.law = law
        self.selection = selection
        self.step_length = float(step_length)
        self.names = names
        self.exclude = frozenset(exclude)
        self.rng = selection.rng()
        self.driver = TrafficDriver(policy, profiles.stack, step_length, options, law)
        self.rows = Rows(_ROWS, refs=("link",), on_grow=self.driver.grow)
        self.slot = self.rows.slot
        self.links = FormingLinks(self.rows, policy, profiles)
        self.events = self.links.events
        self.routes = RouteFollower(kernel, profiles, self.rows)
        self.taken = 0                 # vehicles taken over so far
        self.ever: set[str] = set()    # every vehicle taken over (for what counts as ours)
        self.humans = 0                # departed vehicles left to SUMO's models
        self._away: set[str] = set()   # automated vehicles teleporting
        self.last_state: StepState | None = None
        # bit 0 of the speed mode while the vehicles keep their vType's tau (None: tau one step, or no bit 0)
        own_tau = not policy.cooperative_merge and policy.speed_mode & SAFE_SPEED_BIT
        self.safe_speed = SumoSafeSpeed(kernel, policy.speed_mode, step_length) if own_tau else None

    @property
    def n(self) -> int:
        """The automated vehicles driving."""
        return self.rows.n

    @property
    def predicts(self) -> bool:
        """True if the law acts on the predictor's estimate of the present (the log's estimate column)."""
        return self.driver.predicts

    # --- who comes and goes --------------------------------------------------------------------------
    def comes_and_goes(self, time: float) -> None:
        """The members stage: vehicles that arrived or started a teleport leave; those that departed or ended one
        are taken over (the selection decides for the departed)."""
        k = self.kernel
        arrived = k.arrived_ids_at(time)
        if arrived:
            self.leave(time, arrived, "arrived")
        started, ended = k.teleports()
        for vid in started:
            if vid in self.slot:
                self.leave(time, [vid], "teleport")
                self._away.add(vid)
        for vid in ended:
            if vid in self._away:
                self._away.discard(vid)
                self.take_over(time, vid)
        self.depart(time, k.departed_ids())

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
        k, p = self.kernel, self.policy
        route = self.routes.route_of(vid)
        r, place = self.rows.add(vid)
        a = self.rows.arrays
        a["ids"][r] = vid
        a["length"][r] = k.lengths([vid])[0]
        self.routes.enter(r, vid, route)
        # its vType's tau (None), which lane changers see, or one step's for a cooperative merge; SUMO's lane
        # limit times the speed factor leaves room for the catch-up (the law's own cap is v_d + catch_up_speed)
        k.set_following(vid, self.step_length if p.cooperative_merge else None, p.min_gap,
                        1.0 + (p.catch_up_speed + 1.0) / self.profiles.lowest_limit(route))
        a["sumo_min_gap"][r] = p.min_gap
        self.links.enter(time, r)
        self.driver.enter(place)
        self.names.append(vid)
        a["number"][r] = len(self.names)
        k.take_control([vid], p.speed_mode, p.lc_mode)
        if self.safe_speed is not None:
            self.safe_speed.enter(vid)
        if self.law is not None:   # SUMO does not bound a commanded speed by the vType's maxSpeed: the guard does
            self.law.limit_speed(float(k.max_speeds([vid])[0]), self.step_length)
        self.taken += 1
        self.ever.add(vid)

    def leave(self, time: float, ids, reason: str, release: bool = False) -> None:
        """Vehicles that left (arrived, teleported, vanished) or are released: their rows go."""
        for vid in ids:
            r = self.slot.get(vid)
            if r is None:
                continue
            if release:
                self.kernel.release([vid])
            if self.safe_speed is not None:
                self.safe_speed.leave(vid)
            self.links.leave(time, r, reason)
            self.routes.leave(r)
            self.rows.remove(r)

    # --- one step -----------------------------------------------------------------------------------
    def step(self, time: float) -> StepState | None:
        """Read, road, links, ahead, estimate, law, actuator, caps, apply for every automated vehicle; None when
        there is none."""
        self.routes.follow_routes()
        read = self._read(time)
        if read is None:
            self.last_state = None
            return None
        x, y, codes, leaders, gap = read
        rows = self.rows
        lead = np.fromiter(map(self.slot.get, leaders, itertools.repeat(-1)), np.int64, rows.n)
        link, head, place = self.links.update(time, x, lead, gap)
        ahead = self._ahead(leaders, lead, x, y, gap)
        drive = self.driver.drive(rows, x, y, ahead, link, lambda r, down: self.links.note_v2v(time, r, down))
        if self.safe_speed is not None:
            self.safe_speed.apply(rows.ids, y, drive.command, gap - rows["sumo_min_gap"], leaders, ahead.y)
        self.kernel.set_speeds(rows.ids, drive.command)
        self.driver.commit(rows, y, drive)
        self.routes.watch_speed(y, drive.v_d, codes)
        with np.errstate(divide="ignore", invalid="ignore"):
            headway = np.where(link >= 0, (ahead.x - x) / y, np.nan)
        member_gap = np.where(link >= 0, gap, np.nan)
        self.last_state = StepState(time, rows["ids"].copy(), place, x, y, drive.v_d, drive.feedback,
                                    drive.command, headway, member_gap, self.driver.source, drive.capped,
                                    rows["number"].copy(), lane_codes=codes, platoon=rows["platoon"].copy(),
                                    ahead_speed=ahead.y, ahead_gap=ahead.gap)
        self.links.record_sizes(time, link, head)
        return self.last_state

    def _read(self, time: float):
        """x [m], speed [m/s], lane codes, SUMO's leader of each vehicle and the bumper gap to it [m]; None once
        no vehicle is left.  A vehicle SUMO no longer knows leaves (vanished)."""
        k, rows = self.kernel, self.rows
        while rows.n:
            try:
                dist, y = k.read_motion(rows.ids)
                codes = k.read_lanes(rows.ids)
                leaders, gap = k.leader_gaps(rows.ids, self.policy.sensor_range)
            except k.errors:
                present = set(k.vehicle_ids())
                gone = [v for v in rows.ids if v not in present]
                if not gone:
                    raise
                self.leave(time, gone, "vanished")
                continue
            x = rows["depart_x"] + dist
            self.routes.follow_lanes(codes)
            self.profiles.watch(k)   # the stack holds the profiles rebuilt after a limit changed
            return x, y, codes, leaders, gap + rows["sumo_min_gap"]
        return None

    def _ahead(self, leaders, lead, x, y, gap) -> Ahead:
        """What is ahead of each row: an automated vehicle from the arrays, anything else from SUMO."""
        auto = lead >= 0
        length = np.where(auto, self.rows["length"][np.maximum(lead, 0)], 0.0)
        y_ahead = np.where(auto, y[np.maximum(lead, 0)], np.nan)
        others = np.flatnonzero(~auto & ~np.isnan(gap))
        if others.size:
            ids = [leaders[i] for i in others.tolist()]
            length[others] = self.kernel.lengths(ids)
            y_ahead[others] = self.kernel.speeds(ids)
        return Ahead(x + gap + length, y_ahead, gap, length, lead, leaders)
