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

The vehicles are the rows of the fleet's arrays after the scenario's platoons (a :class:`~.rows.Region`); a
vehicle that leaves is replaced by the last row, so taking a vehicle over or letting it go costs the same whatever
the number of vehicles.  The fleet steps them with every other controlled vehicle
(:meth:`~sumo_platoon.sumo.step.fleet.Fleet.step`); :class:`Traffic` holds their parts of the stages:

1. **members**: arrivals, teleports and departures the selection names (:meth:`Traffic.comes_and_goes`);
2. **read**: each vehicle's route coordinate follows its route (:mod:`.routes`), then its lane (one read);
3. **road**: new lanes and limits give each its profile (:mod:`.routes`, :class:`RouteProfiles`);
4. **links**: the links of this step (joins, splits, cut-ins: :mod:`.forming`);
5. **ahead**: the member ahead from the arrays, anything else from SUMO's leader (:meth:`Traffic.ahead`);
6. **estimate, law, actuator, caps** (:mod:`.traffic_drive`): what the law sees (``[sensor]``, ``[v2v]``),
   the switched feedback with the decay laws of the policy (a saturated spacing law bounds how fast a member
   closes a gap: the catch-up), the law's bounds and the ``[actuator]`` model, v_d + ``catch_up_speed``; the
   fleet's safety cap may then brake harder to keep ``min_gap`` behind what is ahead; SUMO's own safe speed
   (speed mode 25) still acts for a stop, a junction's foes, a red light, the end of a lane it must leave.  The
   vehicle keeps its vType's tau, so lane changers leave it a human driver's gap; in a step in which SUMO's safe
   speed, with that tau, would brake it for the vehicle ahead, it is off for that vehicle and the safety cap
   guards it (:meth:`Traffic.guard`, :mod:`.sumo_safe_speed`).  With ``cooperative_merge`` the vehicle has
   SUMO's tau of one step: lane changers then need only one step's gap;
7. **apply**: the fleet's ``setSpeed``, then what each applied is recorded (:meth:`Traffic.after`).
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np

from ..route.profiles import RouteProfiles
from .forming import FormingLinks
from .routes import RouteFollower
from .rows import Places, Region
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


#: The fleet's columns the automated vehicles need besides everyone's (name -> dtype, fill value).
COLUMNS = {"route": (np.int64, 0), "lane": (np.int64, -1), "key": (np.int64, 0), "link": (np.int64, -1),
           "refused": (bool, False), "settled": (bool, False),
           # the safe-speed guard's: the vType's accel [m/s^2] and maxSpeed [m/s], whether bit 0 is off now
           "accel_limit": (float, np.nan), "max_speed": (float, np.nan), "safe_off": (bool, False)}


class Traffic:
    """The automated vehicles of a simulation, taken over at departure: the fleet's rows after its platoons.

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
    exclude : set of str
        Vehicles never taken over (the scenario's own platoons).
    law : LawGuard or None
        A user's law in place of the switched feedback (``[controller] law``), inside its guard; None: the
        paper's law with the policy's decay laws.
    options : ControlOptions or None
        The realism of ``[actuator]``, ``[sensor]`` and ``[v2v]`` and the spacing policy; None: exact.

    The fleet gives it its rows and the run's names (:meth:`bind`).
    """

    def __init__(self, kernel, profiles: RouteProfiles, policy: AutomationPolicy, selection: Selection,
                 step_length: float, exclude=(), law=None, options=None):
        self.kernel = kernel
        self.profiles = profiles
        self.policy = policy
        self.law = law
        self.selection = selection
        self.step_length = float(step_length)
        self.exclude = frozenset(exclude)
        self.rng = selection.rng()
        self.driver = TrafficDriver(policy, profiles.stack, step_length, options, law)
        self.places = Places(on_grow=self.driver.grow)
        self.rows: Region | None = None
        self.names: list = []
        self.links: FormingLinks | None = None
        self.routes: RouteFollower | None = None
        self.taken = 0                 # vehicles taken over so far
        self.ever: set[str] = set()    # every vehicle taken over (for what counts as ours)
        self.humans = 0                # departed vehicles left to SUMO's models
        self._away: set[str] = set()   # automated vehicles teleporting
        # bit 0 of the speed mode while the vehicles keep their vType's tau (None: tau one step, or no bit 0)
        own_tau = not policy.cooperative_merge and policy.speed_mode & SAFE_SPEED_BIT
        self.safe_speed = SumoSafeSpeed(kernel, policy.speed_mode, step_length) if own_tau else None

    def bind(self, rows, names: list) -> None:
        """The fleet's rows (its :class:`~.rows.Rows`: this traffic's are those after the platoons) and the run's
        vehicle names, by number - 1 (each vehicle taken over is appended)."""
        self.rows = Region(rows)
        self.names = names
        self.links = FormingLinks(self.rows, self.policy, self.profiles)
        self.routes = RouteFollower(self.kernel, self.profiles, self.rows)

    @property
    def events(self):
        """What the platoons did (``platoons.csv``)."""
        return self.links.events

    @property
    def n(self) -> int:
        """The automated vehicles driving."""
        return self.rows.n

    @property
    def predicts(self) -> bool:
        """True if the law acts on the predictor's estimate of the present (the log's estimate column)."""
        return self.driver.predicts

    # --- who comes and goes --------------------------------------------------------------------------
    def comes_and_goes(self, time: float, arrived) -> None:
        """The members stage: vehicles that arrived or started a teleport leave; those that departed or ended one
        are taken over (the selection decides for the departed)."""
        k = self.kernel
        if arrived:
            self.leave(time, arrived, "arrived")
        started, ended = k.teleports()
        for vid in started:
            if self.rows.row(vid) is not None:
                self.leave(time, [vid], "teleport")
                self._away.add(vid)
        for vid in ended:
            if vid in self._away:
                self._away.discard(vid)
                self.take_over(time, vid)
        self.depart(time, k.departed_ids())

    def depart(self, time: float, departed) -> None:
        """Take over the departed vehicles the selection names."""
        slot = self.rows.rows.slot
        for vid in departed:
            if vid in self.exclude or vid in slot:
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
        k, p, rows = self.kernel, self.policy, self.rows
        route = self.routes.route_of(vid)
        r = rows.add(vid)
        place = self.places.take()
        rows.col("place")[r] = place
        rows.col("ids")[r] = vid
        rows.col("length")[r] = k.lengths([vid])[0]
        self.routes.enter(r, vid, route)
        # its vType's tau (None), which lane changers see, or one step's for a cooperative merge; SUMO's lane
        # limit times the speed factor leaves room for the catch-up (the law's own cap is v_d + catch_up_speed)
        k.set_following(vid, self.step_length if p.cooperative_merge else None, p.min_gap,
                        1.0 + (p.catch_up_speed + 1.0) / self.profiles.lowest_limit(route))
        rows.col("min_gap")[r] = p.min_gap
        rows.col("time_headway")[r] = p.time_headway
        rows.col("safety_decel")[r] = p.safety_decel
        rows.col("cap_min_gap")[r] = p.min_gap
        self.links.enter(time, r)
        self.driver.enter(place)
        self.names.append(vid)
        rows.col("number")[r] = len(self.names)
        k.take_control([vid], p.speed_mode, p.lc_mode)
        if self.safe_speed is not None:   # its speed mode is the one with bit 0 set
            rows.col("accel_limit")[r], rows.col("max_speed")[r] = self.safe_speed.limits(vid)
        if self.law is not None:   # SUMO does not bound a commanded speed by the vType's maxSpeed: the guard does
            self.law.limit_speed(float(k.max_speeds([vid])[0]), self.step_length)
        self.taken += 1
        self.ever.add(vid)

    def leave(self, time: float, ids, reason: str, release: bool = False) -> None:
        """Vehicles that left (arrived, teleported, vanished) or are released: their rows go."""
        rows = self.rows
        for vid in ids:
            r = rows.row(vid)
            if r is None:
                continue
            if release:
                self.kernel.release([vid])
            self.links.leave(time, r, reason)
            self.routes.leave(r)
            self.places.give(rows.col("place")[r])
            rows.remove(r)

    # --- its parts of the fleet's stages ------------------------------------------------------------------
    def read_lanes(self) -> np.ndarray:
        """The read stage: each vehicle's lane code (its profile follows the lane; the limits are polled)."""
        codes = self.kernel.read_lanes(self.rows.ids)
        self.routes.follow_lanes(codes)
        self.profiles.watch(self.kernel)   # the stack holds the profiles rebuilt after a limit changed
        return codes

    def ahead(self, time: float, x, y, leaders, gap):
        """The links and ahead stages: ``leaders`` SUMO's vehicle ahead of each row and ``gap`` the bumper gap to it
        [m] (NaN: none).  Returns the links, each row's head and place in its platoon, and what is ahead of each
        (:class:`~.traffic_drive.Ahead`: an automated vehicle from the arrays, anything else from SUMO)."""
        rows = self.rows
        first, slot = rows.first, rows.rows.slot
        lead = np.fromiter(map(slot.get, leaders, itertools.repeat(-1)), np.int64, rows.n)
        if first:
            lead = np.where(lead >= first, lead - first, -1)   # a platoon member of the scenario is not ours
        link, head, place = self.links.update(time, x, lead, gap)
        auto = lead >= 0
        length = np.where(auto, rows["length"][np.maximum(lead, 0)], 0.0)
        y_ahead = np.where(auto, y[np.maximum(lead, 0)], np.nan)
        others = np.flatnonzero(~auto & ~np.isnan(gap))
        if others.size:
            ids = [leaders[i] for i in others.tolist()]
            length[others] = self.kernel.lengths(ids)
            y_ahead[others] = self.kernel.speeds(ids)
        return link, head, place, Ahead(x + gap + length, y_ahead, gap, length, lead, leaders)

    def compute(self, time: float, x, y, v_d, dv_d, ahead: Ahead, link):
        """The estimate and law stages (:meth:`~.traffic_drive.TrafficDriver.compute`)."""
        rows = self.rows
        return self.driver.compute(rows["place"], rows["number"], x, y, v_d, dv_d, rows["key"], ahead, link,
                                   lambda r, down: self.links.note_v2v(time, r, down))

    def guard(self, y, command, ahead: Ahead) -> None:
        """Before the apply: bit 0 of each vehicle's speed mode off where SUMO's safe speed, with the vType's tau,
        would lower its ``command`` [m/s] behind the vehicle ahead (:class:`~.sumo_safe_speed.SumoSafeSpeed`)."""
        if self.safe_speed is not None:
            rows = self.rows
            self.safe_speed.apply(rows.ids, y, command, ahead.gap - rows["min_gap"], ahead.ids, ahead.y,
                                  rows["accel_limit"], rows["max_speed"], rows["safe_off"])

    def after(self, time: float, y, v_d, command, accel, codes, link, head) -> None:
        """After the apply: what each applied (the lag, the predictor, V2V), the speed against the lane limit, the
        platoons' sizes."""
        if self.driver.keeps_state:
            self.driver.commit(self.rows["place"], command, y, accel)
        self.routes.watch_speed(y, v_d, codes)
        self.links.record_sizes(time, link, head)
