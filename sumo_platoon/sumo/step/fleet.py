"""The one stepper: every controlled vehicle of a simulation, stepped as one set of arrays.

A :class:`Fleet` holds platoons; a :class:`Platoon` is a view on the fleet: its members' ids in order,
its road and its driver.  Each :meth:`Fleet.step` runs one visible sequence over all of them:

1. **members**: vehicles SUMO reports as arrived leave; one that vanished before its route's end is lost;
2. **read**: every member's odometer and speed, one batched read (x = depart position + odometer);
3. **road**: the lane limits polled (v_d rebuilt when one changed), SUMO's closures and the planned lane
   moves asked (:class:`~sumo_platoon.sumo.step.road.Road`);
4. **law**: v_d(x) and v_d'(x) once per distinct profile, then each driver's ahead, estimate and law
   (consecutive platoons under the paper's law in platoon order as one
   :class:`~sumo_platoon.sumo.step.drivers.ChainPass`);
5. **actuator**: the actuator model's response; the commanded speed v + a*dt;
6. **caps**: the collision-avoidance cap and the lane moves' stop-before-the-end cap;
7. **apply**: ``setSpeed`` for every commanded member, the lane-change requests, and each driver's record
   of what it applied.

Vehicles join (:meth:`Platoon.join`) and leave at any step: the fleet's arrays are formed again after a
change, so the cost of a step is that of its vehicles, not of its platoons.
"""
from __future__ import annotations

import numpy as np

from ...analysis.table import isin
from ...control.law import Feedback
from ..kernel import step_listener
from .layout import Layout
from .stages import PlatoonStages
from .state import PlatoonOutcome, StepState


_TRUE = np.ones(1, dtype=bool)


class _Empty(Exception):
    """Every member has left the simulation (found while reading)."""


class Platoon:
    """One platoon of a fleet: its members leader first, its road (lanes and v_d) and its driver.

    Parameters
    ----------
    id : str
        The platoon's id (``[platoon] id``).
    vehicle_ids : sequence of str
        Its members, leader first.
    depart_x : array_like
        Route position [m] of each member's depart point; x = depart_x + odometer.
    lengths : float or array_like
        Vehicle lengths [m].
    road : Road
        Its lanes and v_d.
    driver : LawDriver or ObserveDriver
        Who drives it.
    on_lost : callable, optional
        ``on_lost(vehicle_ids, time)`` when members vanish before their route's end; it may raise to stop
        the run.
    """

    def __init__(self, id: str, vehicle_ids, depart_x, lengths, road, driver, on_lost=None):
        self.id = str(id)
        self.ids = np.array(list(vehicle_ids), dtype=object)
        self.depart_x = np.asarray(depart_x, dtype=float)
        self.lengths = np.array(np.broadcast_to(np.asarray(lengths, dtype=float), self.ids.shape))
        self.road = road
        self.driver = driver
        self.on_lost = on_lost
        self.active = np.ones(self.ids.size, dtype=bool)
        self.lost: list[tuple[float, str]] = []
        self.capped_steps = 0
        self.first_number = 0   # the fleet's number of the first member, minus 1
        self.fleet: Fleet | None = None
        self._slots = np.arange(self.ids.size)
        self._where: dict[str, list[int]] = {}   # each id's places in ids (a vehicle may join again)
        for k, vid in enumerate(self.ids.tolist()):
            self._where.setdefault(vid, []).append(k)

    @property
    def slots(self) -> np.ndarray:
        """0-based places (in :attr:`ids`) of the members still driving, leader first."""
        return self._slots

    @property
    def members(self) -> np.ndarray:
        """Ids still driving, leader first."""
        return self.ids[self._slots]

    @property
    def member_lengths(self) -> np.ndarray:
        """Lengths [m] of the members still driving, leader first."""
        return self.lengths[self._slots]

    @property
    def last_state(self) -> StepState | None:
        """This platoon's part of the fleet's last step (None before the first, or once it is empty)."""
        return self.fleet.state_of(self) if self.fleet is not None else None

    def drop(self, gone) -> bool:
        """Remove vehicles that left the simulation (arrived, removed or released); True if any was a member."""
        where, active = self._where, self.active
        hit = [k for vid in gone for k in where.get(vid, ()) if active[k]]
        if not hit:
            return False
        active[hit] = False
        self._slots = np.flatnonzero(active)
        return True

    def lose(self, lost: list[str], time: float) -> None:
        """Members that vanished before their route's end at ``time`` [s]: recorded, ``on_lost`` told, dropped."""
        self.lost += [(time, v) for v in lost]
        if self.on_lost is not None:
            self.on_lost(lost, time)
        self.drop(lost)

    def join(self, vehicle: str, depart_x: float, length: float) -> None:
        """A vehicle of the simulation taken over at the platoon's tail (its depart point ``depart_x`` [m] on the
        platoon's route coordinate, its length [m]); the fleet's arrays are formed again."""
        vehicle = str(vehicle)
        k = self.ids.size
        ids = np.concatenate((self.ids, np.array([vehicle], dtype=object)))
        self.driver.grow(ids)  # may refuse: then the platoon is left as it was
        self.ids = ids
        self._where.setdefault(vehicle, []).append(k)
        self.depart_x = np.concatenate((self.depart_x, [float(depart_x)]))
        self.lengths = np.concatenate((self.lengths, [float(length)]))
        self.active = np.concatenate((self.active, _TRUE))
        self._slots = np.concatenate((self._slots, [k]))   # flatnonzero(active): the new place is the last
        if self.fleet is not None:
            self.driver.attach(self.fleet.kernel, [vehicle])
            self.fleet.changed()

    def outcome(self) -> PlatoonOutcome:
        """Limit changes, rebuilt profiles, lane moves, capped steps, lost members and closures so far."""
        changes, rebuilt, closures = self.road.records()
        guard = getattr(self.driver, "law_guard", None)
        return PlatoonOutcome(changes, rebuilt, list(self.road.lane_moves), self.capped_steps, list(self.lost),
                              closures, guard.clipped if guard is not None else 0)


class Fleet:
    """Every controlled vehicle of a simulation, in platoons, stepped as one set of arrays.

    ``step()`` returns one :class:`~sumo_platoon.sumo.step.state.StepState` over every member still
    driving, platoon after platoon, then the automated vehicles in traffic; its ``number`` counts the fleet's
    vehicles (the first platoon's 1..n, then the next one's n+1.., then the automated vehicles as they are
    taken over), so that one set of statistics and one log serve the whole fleet.  ``parts`` holds the
    platoons' and the traffic's parts of the step.

    ``merge``: consecutive platoons under the paper's law in platoon order share one pass (False: each
    computes its own; the same numbers, bit for bit).  ``traffic``: the automated vehicles of
    ``[automation]`` (:class:`~sumo_platoon.sumo.step.traffic.Traffic`), or None.
    """

    def __init__(self, kernel, platoons, step_length: float, merge: bool = True, traffic=None):
        self.kernel = kernel
        self.merge = merge
        self.platoons = list(platoons)
        self.step_length = float(step_length)
        self.last_state: StepState | None = None
        self.parts: tuple = (None, None)
        self.vehicles = 0
        for p in self.platoons:
            p.fleet = self
            p.first_number = self.vehicles
            self.vehicles += p.ids.size
        #: every vehicle's name by number - 1 (the automated ones appended as they are taken over)
        self.names: list[str] = [str(i) for p in self.platoons for i in p.ids]
        self.traffic = traffic
        if traffic is not None:
            traffic.names = self.names
        self.stages = PlatoonStages(kernel, step_length)
        self._listener = None
        self._stale = False       # members joined or left since the arrays were formed (formed when next needed)
        self.layout: Layout | None = None
        #: a leader driving a profile in time (``[script]``, :class:`~sumo_platoon.sumo.step.script.LeaderScript`)
        self.script = None
        self.form()

    # --- the members as arrays ---------------------------------------------------------------------
    def changed(self) -> None:
        """Members joined or left between two steps: the arrays are formed again when next needed (once, however
        many changed)."""
        self._stale = True

    def _formed(self) -> None:
        if self._stale:
            self.form()

    def form(self) -> None:
        """The fleet's arrays (again after members left or joined, or a road changed)."""
        self._stale = False
        self.layout = Layout(self.platoons, self.merge, self.layout)

    @property
    def number_span(self):
        """Where the rows of the last step go in the fleet's statistics: a slice, or the rows' numbers - 1."""
        return self.layout.number_span

    @property
    def members(self) -> np.ndarray:
        """Ids still driving, platoon after platoon, then the automated vehicles in traffic."""
        self._formed()
        mine = self.layout.ids if self.layout.id_list else np.empty(0, dtype=object)
        if self.traffic is not None and self.traffic.n:
            return np.concatenate((mine, self.traffic.rows["ids"][:self.traffic.n]))
        return mine

    @property
    def predicts(self) -> bool:
        """True if a law acts on the predictor's estimate of the present (the log gets the estimate column)."""
        return any(p.driver.predicts for p in self.platoons) or (self.traffic is not None and self.traffic.predicts)

    def attach(self) -> None:
        """Take every member over (each driver as it drives: speed mode 0, or SUMO's model kept)."""
        self._formed()
        for p in self.layout.live:
            p.driver.attach(self.kernel, p.members)

    def state_of(self, platoon: Platoon) -> StepState | None:
        """A platoon's part of the last step."""
        st = self.last_state
        if st is None:
            return None
        for k, p in enumerate(st.platoons):
            if p is platoon:
                return st.part(k)
        return None

    # --- one step ----------------------------------------------------------------------------------
    def step(self) -> StepState | None:
        """Members, read, road, law, actuator, caps, apply for the current SUMO time; None when nothing is driven
        (once every platoon is empty, and with traffic, while no automated vehicle drives)."""
        self._formed()
        if self.traffic is None:
            if not self.layout.id_list:
                self.last_state = None
                return None
            return self._step_platoons(self.kernel.time())
        time = self.kernel.time()
        self.traffic.comes_and_goes(time)
        mine = self._step_platoons(time) if self.layout.id_list else None
        theirs = self.traffic.step(time)
        self.parts = (mine, theirs)
        self.last_state = mine if theirs is None else theirs if mine is None else _concatenated(mine, theirs)
        return self.last_state

    def _step_platoons(self, time: float) -> StepState | None:
        """The scenario's platoons: members, read, road, law, actuator, caps, apply."""
        arrived = self.kernel.arrived_ids_at(time)
        if arrived:
            self.leave(time, arrived)
        try:
            x, y = self.read()
        except _Empty:
            self.last_state = None
            return None
        lay, stages = self.layout, self.stages
        requests = stages.follow_roads(lay, time, x, y, self.state_of)
        v_d, dv_d = stages.desired(lay, x)
        out = stages.compute(lay, x, y, v_d, dv_d)
        fb = stages.feedforward(lay, out.feedback, x)
        command = stages.actuate(lay, y, fb.accel)
        command, fb, capped = stages.cap(lay, x, y, command, fb, out)
        if self.script is not None:
            command, fb = self.script.override(self.kernel, time, lay.ids, y, command, fb)
        stages.apply(lay, command, y, fb.accel, requests)
        self.last_state = StepState(time, lay.ids, lay.index, x, y, v_d, fb, command, out.headway, out.gap,
                                    out.estimate, capped, lay.number, lay.bounds, tuple(lay.live),
                                    ahead_speed=out.speed_ahead)
        self.parts = (self.last_state, None)
        return self.last_state

    def read(self):
        """Route positions [m] and speeds [m/s] of every member.

        Members SUMO no longer knows (a script that stepped SUMO more than once since the last step)
        arrived or were lost, by the same rule as :meth:`leave`; raises ``_Empty`` once none is left.
        """
        while self.layout.id_list:
            try:
                dist, y = self.kernel.read_motion(self.layout.id_list)
                return self.layout.depart_x + dist, y
            except self.kernel.errors:
                present = set(self.kernel.vehicle_ids())
                gone = [i for i in self.layout.id_list if i not in present]
                if not gone:
                    raise
                time = self.kernel.time()
                if self.last_state is None:   # never seen driving: nothing says it arrived
                    for p in self.layout.live:
                        mine = [str(v) for v in p.members if v in set(gone)]
                        if mine:
                            p.lose(mine, time)
                    self.form()
                else:
                    self.leave(time, gone)
        raise _Empty()

    def leave(self, time: float, gone) -> None:
        """Members no longer in SUMO leave: arrived if they were at their route's end at the last step, else lost.

        SUMO lists a vehicle removed from outside (``vehicle.remove``) among the arrived ones; a real
        arrival had its front within two steps (plus 1 m) of the route's end at the last step.
        """
        self._formed()
        gone = list(gone)
        if not self.layout.id_list:
            return
        hit = isin(self.layout.ids, gone)
        if not hit.any():
            return
        for p, rows in zip(self.layout.live, self.layout.rows):
            if not hit[rows].any():
                continue
            was = self.state_of(p)
            if was is not None:
                early = isin(was.ids, gone) & (was.x + was.speed * self.step_length * 2 + 1.0 < p.road.length)
                lost = [str(v) for v in was.ids[early]]
                if lost:
                    p.lose(lost, time)
            p.drop(gone)
        self.form()

    def release(self, ids) -> None:
        """Give vehicles back to SUMO's car-following model; they leave their platoons."""
        ids = [str(i) for i in ids]
        self.kernel.release(ids)
        if any([p.drop(ids) for p in self.platoons]):
            self.changed()

    def listener(self):
        """A ``traci.StepListener``: add it with ``traci.addStepListener`` to step the fleet after every
        ``traci.simulationStep()``."""
        if self._listener is None:
            self._listener = step_listener(self.step)
        return self._listener


def _concatenated(a: StepState, b: StepState) -> StepState:
    """The platoons' part of a step, then the traffic's, as one state (the platoons' bounds kept)."""
    def both(u, v, fill):
        if u is None and v is None:
            return None
        return np.concatenate((u if u is not None else np.full(a.ids.size, fill),
                               v if v is not None else np.full(b.ids.size, fill)))

    fb = Feedback(*(np.concatenate((u, v)) for u, v in zip(a.feedback, b.feedback)))
    return StepState(a.time, np.concatenate((a.ids, b.ids)), np.concatenate((a.index, b.index)),
                     np.concatenate((a.x, b.x)), np.concatenate((a.speed, b.speed)),
                     np.concatenate((a.v_desired, b.v_desired)), fb,
                     np.concatenate((a.command_speed, b.command_speed)), np.concatenate((a.headway, b.headway)),
                     np.concatenate((a.gap, b.gap)), both(a.estimate, b.estimate, 0), both(a.capped, b.capped, False),
                     np.concatenate((a.position, b.number)), a.bounds, a.platoons,
                     both(a.lane_codes, b.lane_codes, -1), both(a.platoon, b.platoon, -1),
                     both(a.ahead_speed, b.ahead_speed, np.nan),
                     None if a.ahead_gap is None and b.ahead_gap is None else
                     np.concatenate((a.gap if a.ahead_gap is None else a.ahead_gap,
                                     b.gap if b.ahead_gap is None else b.ahead_gap)))
