"""The one stepper: every controlled vehicle of a simulation, one row of one set of arrays, stepped as one.

A :class:`Fleet` holds the scenario's platoons and its automated traffic (:class:`~.traffic.Traffic`), every
vehicle a row of one :class:`~.rows.Rows`.  A vehicle's kind decides only two things:

- **how it enters**: a platoon's members are placed at insertion (:meth:`Fleet.attach`, :meth:`Platoon.join`);
  an automated vehicle is selected when it departs (:meth:`~.traffic.Traffic.comes_and_goes`);
- **how its links change**: a platoon's are fixed (each member follows the one before it in its block of rows,
  leader first); the automated vehicles' form and split as they drive (:mod:`.forming`).

Each :meth:`Fleet.step` runs one visible sequence of stages, each once over all the rows
(:class:`~.stages.Stages`):

1. **members**: vehicles SUMO reports as arrived leave (one that vanished before its route's end is lost);
   teleports and departures come and go;
2. **read**: every vehicle's odometer and speed, one batched read (x = depart position + odometer); the lanes of
   the automated vehicles; SUMO's leader of every vehicle that looks ahead (radar, traffic), one read;
3. **road**: the lane limits polled (v_d rebuilt when one changed), SUMO's closures and the planned lane moves
   asked; the automated vehicles' profiles follow their lanes;
4. **links** and **ahead**: the member ahead from the arrays, anything else from SUMO's leader;
5. **estimate** and **law**: v_d(x) and v_d'(x) once per distinct profile, then each pass of the law over its
   rows (consecutive platoons under the paper's law in platoon order share one
   :class:`~sumo_platoon.sumo.step.drivers.ChainPass`, the paper's chain kernel on their blocks);
6. **actuator**: the actuator models' response; the commanded speed v + a*dt;
7. **caps**: the catch-up cap, the collision-avoidance cap of every vehicle, the lane moves' cap;
8. **apply**: ``setSpeed`` for every commanded vehicle, the lane-change requests, and each group's record
   of what it applied.

Vehicles join (:meth:`Platoon.join`) and leave at any step; a step costs what its vehicles cost, not a price per
platoon.
"""
from __future__ import annotations

import numpy as np

from ..kernel import step_listener
from .commands import Commands
from .layout import Layout
from .members import Members
from .reading import Reader
from .rows import Rows
from .stages import Stages
from .state import PlatoonOutcome, StepState
from .traffic import COLUMNS as TRAFFIC_COLUMNS

#: Every row's columns (name -> dtype, fill value); the automated vehicles add theirs.
COLUMNS = {"ids": (object, None), "number": (np.int64, 0), "index": (np.int64, 0), "place": (np.int64, -1),
           "depart_x": (float, 0.0), "length": (float, 0.0), "min_gap": (float, 0.0), "platoon": (np.int64, -1),
           "time_headway": (float, np.nan), "safety_decel": (float, 0.0), "cap_min_gap": (float, 0.0)}


def appended(buffer: np.ndarray, used: int, value) -> np.ndarray:
    """``buffer`` (its first ``used`` values in use) with ``value`` at ``used``: itself, or when it is full a copy
    with twice the room."""
    if used == buffer.size:
        bigger = np.empty(max(2 * used, 8), dtype=buffer.dtype)
        bigger[:used] = buffer
        buffer = bigger
    buffer[used] = value
    return buffer


class Platoon:
    """One platoon of a fleet: its members leader first (a block of the fleet's rows), its road and its driver.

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
        # every member it has had, by place, with room for those who join (the first ``had`` are in use)
        self._ids = np.array(list(vehicle_ids), dtype=object)
        self._depart_x = np.array(depart_x, dtype=float)
        self._lengths = np.array(np.broadcast_to(np.asarray(lengths, dtype=float), self._ids.shape))
        self.had = self._ids.size
        self.road = road
        self.driver = driver
        self.on_lost = on_lost
        self.lost: list[tuple[float, str]] = []
        self.capped_steps = 0
        self.first_number = 0   # the fleet's number of the first member, minus 1
        self.fleet: Fleet | None = None
        self.start = self.stop = 0   # its block of the fleet's rows

    @property
    def ids(self) -> np.ndarray:
        """Every member it has had, by place."""
        return self._ids[:self.had]

    @property
    def depart_x(self) -> np.ndarray:
        """Route position [m] of each member's depart point (of every member it has had, by place)."""
        return self._depart_x[:self.had]

    @property
    def lengths(self) -> np.ndarray:
        """Vehicle lengths [m] (of every member it has had, by place)."""
        return self._lengths[:self.had]

    @property
    def block(self) -> slice:
        """Its rows in the fleet's arrays."""
        return slice(self.start, self.stop)

    @property
    def slots(self) -> np.ndarray:
        """0-based places (in :attr:`ids`) of the members still driving, leader first."""
        return self.fleet.rows.arrays["place"][self.start:self.stop]

    @property
    def members(self) -> np.ndarray:
        """Ids still driving, leader first."""
        return self.fleet.rows.arrays["ids"][self.start:self.stop]

    @property
    def member_lengths(self) -> np.ndarray:
        """Lengths [m] of the members still driving, leader first."""
        return self.fleet.rows.arrays["length"][self.start:self.stop]

    @property
    def last_state(self) -> StepState | None:
        """This platoon's part of the fleet's last step (None before the first, or once it is empty)."""
        return self.fleet.state_of(self) if self.fleet is not None else None

    def lose(self, lost: list[str], time: float) -> None:
        """Members that vanished before their route's end at ``time`` [s]: recorded, ``on_lost`` told, dropped."""
        self.lost += [(time, v) for v in lost]
        if self.on_lost is not None:
            self.on_lost(lost, time)
        self.fleet.drop(lost)

    def join(self, vehicle: str, depart_x: float, length: float) -> None:
        """A vehicle of the simulation taken over at the platoon's tail (its depart point ``depart_x`` [m] on the
        platoon's route coordinate, its length [m])."""
        vehicle, had = str(vehicle), self.had
        ids = appended(self._ids, had, vehicle)
        self.driver.grow(ids[:had + 1])  # may refuse: then the platoon is left as it was
        self._ids = ids
        self._depart_x = appended(self._depart_x, had, float(depart_x))
        self._lengths = appended(self._lengths, had, float(length))
        self.had = had + 1
        fleet = self.fleet
        fleet.place(self, had)
        self.driver.attach(fleet.kernel, [vehicle])
        if self.driver.leader.sensor_range is not None:   # the minGap SUMO measures the radar's gap from
            fleet.rows.arrays["min_gap"][self.stop - 1] = fleet.kernel.min_gaps([vehicle])[0]

    def outcome(self) -> PlatoonOutcome:
        """Limit changes, rebuilt profiles, lane moves, capped steps, lost members and closures so far."""
        changes, rebuilt, closures = self.road.records()
        guard = getattr(self.driver, "law_guard", None)
        return PlatoonOutcome(changes, rebuilt, list(self.road.lane_moves), self.capped_steps, list(self.lost),
                              closures, guard.clipped if guard is not None else 0)


class Fleet:
    """Every controlled vehicle of a simulation, one row of one set of arrays, stepped as one.

    ``step()`` returns one :class:`~sumo_platoon.sumo.step.state.StepState` over every vehicle still driving:
    platoon after platoon, then the automated vehicles in traffic; its ``number`` counts the fleet's vehicles
    (the first platoon's 1..n, then the next one's n+1.., then the automated vehicles as they are taken over),
    so that one set of statistics and one log serve the whole fleet.

    ``merge``: consecutive platoons under the paper's law in platoon order share one pass (False: each
    computes its own; the same numbers, bit for bit).  ``traffic``: the automated vehicles of
    ``[automation]`` (:class:`~sumo_platoon.sumo.step.traffic.Traffic`), or None.
    """

    def __init__(self, kernel, platoons, step_length: float, merge: bool = True, traffic=None):
        self.kernel = kernel
        self.merge = merge
        self.platoons = list(platoons)
        self.step_length = float(step_length)
        self.rows = Rows(COLUMNS | TRAFFIC_COLUMNS, refs=("link",))
        self.last_state: StepState | None = None
        self.vehicles = 0
        for p in self.platoons:
            p.fleet = self
            p.first_number = self.vehicles
            self.vehicles += p.ids.size
            p.start = p.stop = self.rows.fixed
            self.place(p, 0, p.ids.size)
        #: every vehicle's name by number - 1 (the automated ones appended as they are taken over)
        self.names: list[str] = [str(i) for p in self.platoons for i in p.ids]
        self.traffic = traffic
        if traffic is not None:
            traffic.bind(self.rows, self.names)
        self.members_stage = Members(self)
        self.reader = Reader(kernel)
        self.stages = Stages(kernel, step_length)
        self.commands = Commands(step_length)
        self._listener = None
        self._stale = True        # members joined or left since the arrays were formed (formed when next needed)
        self.layout: Layout | None = None
        #: a leader driving a profile in time (``[script]``, :class:`~sumo_platoon.sumo.step.script.LeaderScript`)
        self.script = None
        self.form()

    # --- the rows -----------------------------------------------------------------------------------
    def place(self, p: Platoon, first: int, count: int = 1) -> None:
        """The ``count`` members of platoon ``p`` from place ``first`` on (in ``p.ids``) get rows at the end of the
        platoon's block."""
        rows, at = self.rows, p.stop
        block = rows.insert(at, [str(v) for v in p.ids[first:first + count]])
        if count == 1:   # one that joins: its row and place as numbers (cheaper than slices of one)
            block, members, places = at, first, first
        else:
            members, places = slice(first, first + count), np.arange(first, first + count)
        a = rows.arrays
        a["ids"][block] = p.ids[members]
        a["place"][block] = places
        a["index"][block] = places + 1
        a["number"][block] = places + (p.first_number + 1)
        a["depart_x"][block] = p.depart_x[members]
        a["length"][block] = p.lengths[members]
        a["time_headway"][block] = p.driver.time_headway
        a["safety_decel"][block] = p.driver.safety_decel if p.driver.commands else 0.0
        p.stop += count
        for q in self.platoons:
            if q is not p and q.start >= at:
                q.start += count
                q.stop += count
        self.changed()

    def drop(self, gone) -> bool:
        """Platoon members that left the simulation (arrived, removed or released) lose their rows; True if any
        was a member."""
        rows, hit = self.rows, False
        for vid in gone:
            r = rows.fixed_row(vid)
            if r is None:
                continue
            rows.remove(r)
            hit = True
            for q in self.platoons:
                if q.start > r:
                    q.start -= 1
                if q.stop > r:
                    q.stop -= 1
        if hit:
            self.changed()
        return hit

    def changed(self) -> None:
        """Members joined or left between two steps: the arrays are formed again when next needed (once, however
        many changed)."""
        self._stale = True

    def _formed(self) -> None:
        if self._stale:
            self.form()

    def form(self) -> None:
        """What the stages need of the platoons' blocks (again after members left or joined, or a road changed)."""
        self._stale = False
        self.layout = Layout(self.rows, self.platoons, self.merge, self.traffic, self.layout)

    @property
    def number_span(self):
        """Where the rows of the last step go in the fleet's statistics: a slice, or the rows' numbers - 1."""
        st = self.last_state
        if st is None or self.traffic is not None:
            return None if st is None else st.number - 1
        return self.layout.number_span

    @property
    def members(self) -> np.ndarray:
        """Ids still driving, platoon after platoon, then the automated vehicles in traffic."""
        return self.rows["ids"].copy()

    @property
    def predicts(self) -> bool:
        """True if a law acts on the predictor's estimate of the present (the log gets the estimate column)."""
        return any(p.driver.predicts for p in self.platoons) or (self.traffic is not None and self.traffic.predicts)

    def attach(self) -> None:
        """Take every member over (each driver as it drives: speed mode 0, or SUMO's model kept); a radar reads the
        minGap SUMO measures its gap from."""
        self._formed()
        for p in self.layout.live:
            p.driver.attach(self.kernel, p.members)
            if p.driver.leader.sensor_range is not None:
                self.rows.arrays["min_gap"][p.block] = self.kernel.min_gaps(p.members.tolist())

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
        """Members, read, road, links, ahead, estimate, law, actuator, caps, apply for the current SUMO time; None
        when nothing is driven (once every platoon is empty, and with traffic, while no automated vehicle
        drives)."""
        time = self.kernel.time()
        self.members_stage.enter_and_leave(time)
        self._formed()
        stages = self.stages
        read = self.reader.read(self, time)
        if read is None:
            self.last_state = None
            return None
        lay = self.layout
        requests = stages.follow_roads(lay, time, read, self.state_of)
        ahead = stages.ahead(lay, time, read, self.traffic)
        v_d, dv_d = stages.desired(lay, read)
        out = stages.compute(lay, time, read, v_d, dv_d, ahead)
        fb = stages.feedforward(lay, out.feedback, read.x)
        command, fb = self.commands.actuate(lay, read, fb)
        command, fb, capped = self.commands.cap(lay, read, command, fb, out, v_d)
        if self.script is not None:
            command, fb = self.script.override(self.kernel, time, lay.ids, read.y, command, fb)
        stages.apply(lay, read, command, fb.accel, requests, v_d, ahead, time)
        self.last_state = stages.state(lay, time, read, v_d, fb, command, out, capped, ahead)
        return self.last_state

    def release(self, ids) -> None:
        """Give vehicles back to SUMO's car-following model; they leave their platoons."""
        ids = [str(i) for i in ids]
        self.kernel.release(ids)
        self.drop(ids)

    def leave(self, time: float, gone) -> None:
        """Members no longer in SUMO leave: arrived if they were at their route's end at the last step, else lost."""
        self.members_stage.leave(time, gone)

    def vanished(self, time: float, gone: list) -> None:
        """Vehicles SUMO no longer knows when they are read leave (:meth:`~.members.Members.vanished`)."""
        self.members_stage.vanished(time, gone)

    def listener(self):
        """A ``traci.StepListener``: add it with ``traci.addStepListener`` to step the fleet after every
        ``traci.simulationStep()``."""
        if self._listener is None:
            self._listener = step_listener(self.step)
        return self._listener
