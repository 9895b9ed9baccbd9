"""The platoon controller: one platoon of a running SUMO simulation, stepped once per SUMO step.

:class:`PlatoonController` drives its members with the paper's switched
feedback.  Each :meth:`~PlatoonController.step` does, in one visible sequence:

1. **members**: vehicles that arrived leave the platoon; one that vanished
   before its route's end is reported as lost (``on_lost``) and leaves too;
2. **read**: every member's odometer and speed, one batched read
   (x = depart position + odometer);
3. **compute**: v_d(x), v_d'(x), what is ahead of each member, and the law's
   command on whole arrays; then the optional parts: a moving v_d's
   feedforward, the collision-avoidance cap, a lane move's stop-before-the-end cap;
4. **apply**: ``setSpeed(v + u*dt)`` for every member.

Its optional parts are small collaborators: the leader source
(:class:`~sumo_platoon.sumo.leaders.PlatoonOrder` or
:class:`~sumo_platoon.sumo.leaders.Radar`), the
:class:`~sumo_platoon.sumo.limits.LimitWatcher` that rebuilds v_d when a lane
limit changes, the planned :class:`~sumo_platoon.sumo.closure.LaneMove`\\ s and
the safety cap.  :class:`SumoDrivenController` has the same interface for a
platoon that one of SUMO's own car-following models drives: it reads and
measures the same errors and commands nothing.

``sumo-platoon run`` steps its platoons through exactly this ``step()``; a
user's script gets the same from :func:`~sumo_platoon.sumo.plugin.attach_platoon`.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..analysis.table import isin
from ..control.delay import predictor_for
from ..control.law import SPEED, SUMO_DRIVEN, Feedback, chain_feedback, decay_flow, generalized_feedback, \
    spacing_error, step_exact_speeds, switched_feedback
from ..control.options import Actuator, ControlOptions, Sensor
from ..control.profile import BlendedProfile, ProfileError, SpeedProfile
from ..control.safety import cap_speeds, stopping_speed
from ..control.user_law import LawGuard
from ..scenario.schema import PlatoonTable, ProfileTable
from .closure import plan_moves
from .kernel import SumoError, SumoKernel, step_listener
from .leaders import PlatoonOrder, Radar
from .limits import LimitWatcher
from .permissions import ClosureWatcher

#: [m/s^2] the collision-avoidance cap's braking when ``[platoon] safety_decel`` is omitted and
#: the radar is on (other traffic can cut in, far outside the theorem's non-collision bound)
RADAR_SAFETY_DECEL = 9.0


def safety_decel_for(safety_decel: float | None, leader: str) -> float:
    """The cap's braking [m/s^2]: as given, else 9 with the radar and off (0) with the platoon order."""
    if safety_decel is None:
        return RADAR_SAFETY_DECEL if leader == "radar" else 0.0
    return float(safety_decel)


def headway_and_gap(spacing, y, length_ahead):
    """Time headway spacing/v [s] and bumper gap spacing - length ahead [m]; NaN where the spacing is
    (nobody ahead), inf where a vehicle stands."""
    if y.size and y.min() > 0:   # the usual step: a NaN spacing (nobody ahead) stays NaN
        headway = spacing / y
    else:
        headway = np.divide(spacing, y, out=np.full(y.shape, np.inf), where=y > 0)
        headway[np.isnan(spacing)] = np.nan
    return headway, spacing - length_ahead


@dataclass
class PlatoonState:
    """One step of a platoon, leader first (only members still driving), or of a batch of platoons."""

    time: float             # [s]
    ids: np.ndarray         # SUMO vehicle ids
    index: np.ndarray       # 1-based position in the original platoon
    x: np.ndarray           # route position of the front bumper [m]
    speed: np.ndarray       # [m/s] as SUMO reports it
    v_desired: np.ndarray   # v_d(x) [m/s]
    feedback: Feedback      # command, branch, errors
    command_speed: np.ndarray  # speed sent to SUMO for the next step [m/s]
    headway: np.ndarray     # (x_ahead - x) / v [s], NaN for the leader
    gap: np.ndarray         # bumper-to-bumper gap [m], NaN for the leader
    estimate: np.ndarray | None = None   # with delay compensation: what the predecessor's prediction rests on
                                         # (control.delay.SOURCE_NAMES: none, radar, v2v)
    capped: np.ndarray | None = None   # True where a speed cap (safety, lane move) lowered the command
    #: 1-based position among every vehicle of the batch that stepped it, platoon after platoon
    #: (:class:`~sumo_platoon.sumo.batch.PlatoonBatch`); None: ``index``
    number: np.ndarray | None = None

    def cap(self, command: np.ndarray, accel: np.ndarray) -> None:
        """Replace the command by a capped one (and the logged acceleration by the one applied); record the
        members whose command it lowered."""
        lowered = command < self.command_speed
        self.capped = lowered if self.capped is None else self.capped | lowered
        self.command_speed = command
        self.feedback = self.feedback._replace(accel=accel)

    @property
    def position(self) -> np.ndarray:
        """``number``, or ``index`` for a platoon stepped on its own: where its statistics and log rows go."""
        return self.index if self.number is None else self.number


@dataclass
class PlatoonOutcome:
    """What a platoon did besides driving, for the run's summary."""

    limit_changes: list = field(default_factory=list)     # LimitChange records
    profiles_rebuilt: list = field(default_factory=list)  # (time [s], SpeedProfile) of each rebuilt v_d
    lane_moves: list = field(default_factory=list)        # LaneMove records
    capped_steps: int = 0                                 # member-steps the safety cap lowered a command
    lost: list = field(default_factory=list)              # (time [s], vehicle id) of members lost
    closures: list = field(default_factory=list)          # LaneClosure records: SUMO closed or opened a lane
    law_clipped: int = 0                                  # member-steps a user's law was bounded (LawGuard)


class _Empty(Exception):
    """Every member has left the simulation (found while reading)."""


class _Platoon:
    """Members, arrivals and the batched read shared by both controllers."""

    def __init__(self, kernel: SumoKernel, vehicle_ids, profile: SpeedProfile, time_headway: float,
                 step_length: float, depart_x, vehicle_length, route_length: float = np.inf, on_lost=None):
        self.kernel = kernel
        self.ids = np.array(list(vehicle_ids), dtype=object)
        self.profile = profile
        self.time_headway = float(time_headway)
        self.step_length = float(step_length)
        self.depart_x = np.asarray(depart_x, dtype=float)
        self.vehicle_length = np.broadcast_to(np.asarray(vehicle_length, dtype=float), self.ids.shape)
        self.route_length = float(route_length)
        self.on_lost = on_lost
        self.active = np.ones(self.ids.size, dtype=bool)
        self.take_collaborators()   # none yet: a subclass hands over those it has
        self.last_state: PlatoonState | None = None
        self.lost: list[tuple[float, str]] = []
        self._listener = None
        self._refresh_members()

    def take_collaborators(self, leader=None, geometry=None, limits=None, limit_change_time: float = 0.0,
                           lane_moves=(), closures=None) -> None:
        """The optional parts both controllers share (see :class:`PlatoonController` and :func:`collaborators`)."""
        self.leader = leader if leader is not None else PlatoonOrder()
        self.geometry = geometry
        self.limits = limits
        self.limit_change_time = float(limit_change_time)
        self.lane_moves = list(lane_moves)
        self.closures = closures   # a ClosureWatcher: SUMO's own lane closures during the run

    def _refresh_members(self) -> None:
        # cached between arrivals: the step passes a plain list to the kernel (fastest to iterate),
        # and the per-member constants are indexed once here rather than every step
        self._members = self.ids[self.active]
        self._member_list = self._members.tolist()
        self._member_index = idx = np.flatnonzero(self.active)
        self._member_number = idx + 1   # 1-based, as the states carry it (never written to)
        self._member_depart_x = self.depart_x[idx]
        # length of the vehicle ahead (0 for the first member): gap = spacing - that length
        self._length_ahead = np.concatenate(([0.0], self.vehicle_length[idx][:-1]))

    @property
    def members(self) -> np.ndarray:
        """Ids still driving, leader first."""
        return self._members

    @property
    def member_lengths(self) -> np.ndarray:
        """Lengths [m] of the members still driving, leader first."""
        return self.vehicle_length[self._member_index]

    def drop(self, gone) -> None:
        """Remove vehicles that left the simulation (arrived or removed)."""
        if gone:
            self.active &= ~isin(self.ids, gone)
            self._refresh_members()

    def _lose(self, lost: list[str], time: float) -> None:
        self.lost += [(time, v) for v in lost]
        if self.on_lost is not None:
            self.on_lost(lost, time)
        self.drop(lost)

    def leave(self, time: float) -> None:
        """Members that SUMO reports as arrived leave the platoon; those that vanished early are lost.

        SUMO lists a vehicle removed from outside (``vehicle.remove``) among the
        arrived ones; a real arrival had its front within two steps (plus 1 m)
        of the route's end at the last step.
        """
        arrived = self.kernel.arrived_ids_at(time)
        if arrived:
            self._gone(list(arrived), time)

    def _gone(self, gone: list, time: float) -> None:
        """Members no longer in SUMO: arrived if they were at their route's end at the last step, else lost."""
        st = self.last_state
        if st is not None:
            was = isin(st.ids, gone)
            early = was & (st.x + st.speed * self.step_length * 2 + 1.0 < self.route_length)
            lost = [str(v) for v in st.ids[early]]
            if lost:
                self._lose(lost, time)
        self.drop(gone)

    def read(self):
        """Ids, route positions [m] and speeds [m/s] of the members.

        Members SUMO no longer knows (a script that stepped SUMO more than once
        since the last :meth:`step`) arrived or were lost, by the same rule as :meth:`leave`.
        """
        while True:
            try:
                dist, speed = self.kernel.read_motion(self._member_list)
                return self._members, self._member_depart_x + dist, speed
            except self.kernel.errors:
                present = set(self.kernel.vehicle_ids())
                gone = [str(i) for i in self._members if i not in present]
                if not gone:
                    raise
                if self.last_state is None:   # never seen driving: nothing says it arrived
                    self._lose(gone, self.kernel.time())
                else:
                    self._gone(gone, self.kernel.time())
                if not self._member_list:
                    raise _Empty() from None

    def _headway_gap(self, x, y, x_ahead):
        """Time headway (x_ahead - x)/v [s] and bumper gap [m] to the member ahead (NaN for the first)."""
        return headway_and_gap(x_ahead - x, y, self._length_ahead)

    def closure_records(self) -> list:
        """The lane closures SUMO made on the platoon's route (empty without a closure watcher)."""
        return list(self.closures.records) if self.closures is not None else []

    def headway_gap(self, x, y, ahead):
        """Headway [s] and bumper gap [m] of each member to what is ahead of it (NaN for the first)."""
        if ahead.gap_seen is None:
            return self._headway_gap(x, y, ahead.x)
        # followers' headway and gap to whatever the radar sees; the platoon's leader has none
        # in the logs and metrics (they are about the platoon), as with the platoon order
        with np.errstate(divide="ignore", invalid="ignore"):
            headway = np.where(y > 0, (ahead.x_seen - x) / y, np.inf)
        headway[np.isnan(ahead.x_seen)] = np.nan
        gap = ahead.gap_seen.copy()
        headway[:1] = np.nan
        gap[:1] = np.nan
        return headway, gap

    def step(self) -> PlatoonState | None:
        """Members, read, compute, apply for the current SUMO time; None once the platoon is empty."""
        if self._member_list:
            time = self.kernel.time()
            self.leave(time)
        if not self._member_list:
            self.last_state = None
            return None
        try:
            live, x, y = self.read()
        except _Empty:
            self.last_state = None
            return None
        state = self.advance(time, live, x, y)
        self.last_state = state
        return state

    def advance(self, time: float, live, x, y) -> PlatoonState:   # pragma: no cover - every subclass has one
        raise NotImplementedError

    def follow_road(self, time: float, live, x) -> None:
        """What the road asks of the platoon before it computes: changed limits, closures, lane moves."""
        self.watch_limits(time)
        if self.closures is not None:
            self.closures.update(self, time)
        for move in self.lane_moves:
            move.update(self, time, live, x)

    def watch_limits(self, time: float, limits: list | None = None) -> None:
        """Rebuild v_d if a limit of the platoon's lanes changed since the last step.

        ``limits``: the limits of the platoon's lanes polled already (platoons on the same lanes share one poll).
        """
        if self.limits is None:
            return
        if limits is None:
            limits = self.kernel.lane_limits(self.geometry.lane_ids)
        try:
            new = self.limits.update(time, limits)
        except ProfileError as exc:
            raise SumoError(str(exc)) from None
        if new is not None:
            if self.limit_change_time > 0:
                old = self.profile.frozen() if isinstance(self.profile, BlendedProfile) else self.profile
                self.profile = BlendedProfile(old, new, time, self.limit_change_time)
            else:
                self.profile = new
        if isinstance(self.profile, BlendedProfile) and self.profile.at(time):
            self.profile = self.profile.new

    def listener(self):
        """A ``traci.StepListener``: add it with ``traci.addStepListener`` to step the platoon
        after every ``traci.simulationStep()``."""
        if self._listener is None:
            self._listener = step_listener(self.step)
        return self._listener


class PlatoonController(_Platoon):
    """The paper's switched feedback (or its generalization) for one platoon in a SUMO simulation.

    Parameters
    ----------
    kernel : SumoKernel
        The simulation (libsumo or traci).
    vehicle_ids : sequence of str
        Platoon members, leader first.
    profile : SpeedProfile
        v_d(x) along the platoon's route.
    time_headway : float
        T [s].
    step_length : float
        SUMO step length dt [s]; the command is ``v + u*dt``.
    depart_x : array_like
        Route position [m] of each member's depart point; x = depart_x + odometer.
    vehicle_length : float or array_like
        [m], for the bumper-to-bumper gap.
    options : ControlOptions, optional
        Decay laws, gains, spacing policy, step-exact update, actuator and
        sensor models; by default the paper's law alone.
    leader : PlatoonOrder or Radar, optional
        Who each member follows (default: the member ahead, as in the paper).
    geometry : RouteGeometry, optional
        The platoon's lanes along its route (for limit watching and lane moves).
    limits : LimitWatcher, optional
        Rebuilds v_d when a lane limit of the route changes.
    limit_change_time : float
        [s] over which v_d moves from the old to the rebuilt profile (0: at
        once).  While it moves, the speed branch adds dv_d/dt so that e1 still
        decays like exp(-t).
    lane_moves : sequence of LaneMove
        Planned moves of the whole platoon off a closed lane.
    closures : ClosureWatcher, optional
        Plans the lanes again when SUMO closes one during the run (a
        rerouter's ``closingLaneReroute``, ``lane.setDisallowed``).
    safety_decel : float
        [m/s^2] collision-avoidance cap on the commanded speed: never faster
        than the speed from which the member can stop behind the vehicle
        ahead if both brake at this deceleration; 0 turns it off.
    route_length : float
        [m] the route's end: a member that vanishes earlier is lost, not arrived.
    on_lost : callable, optional
        ``on_lost(vehicle_ids, time)`` when members vanish before their
        route's end; it may raise to stop the run.
    """

    def __init__(self, kernel: SumoKernel, vehicle_ids, profile: SpeedProfile, time_headway: float,
                 step_length: float, depart_x, vehicle_length, *, options: ControlOptions | None = None,
                 leader=None, geometry=None, limits=None, limit_change_time: float = 0.0, lane_moves=(),
                 closures=None, safety_decel: float = 0.0, route_length: float = np.inf, on_lost=None):
        super().__init__(kernel, vehicle_ids, profile, time_headway, step_length, depart_x, vehicle_length,
                         route_length, on_lost)
        n = self.ids.size
        self.options = opt = options if options is not None else ControlOptions.paper(n)
        self.take_collaborators(leader, geometry, limits, limit_change_time, lane_moves, closures)
        self.safety_decel = float(safety_decel)
        self.capped_steps = 0
        self.law_guard = LawGuard.of(opt)   # a user's law runs inside it: checked, bounded, counted
        self.offset = opt.spacing_offset(float(np.max(self.vehicle_length)) if n else 0.0)
        self.actuator = Actuator(n, opt, self.step_length)
        self.sensor = Sensor(n, opt, self.step_length)
        # the law on the predicted present, not on the stale measurement (only where there is one)
        self.predictor, self.channel = predictor_for(n, opt, self.step_length) \
            if opt.compensation and not opt.senses_exactly else (None, None)
        self._estimate = None
        # decided once, not every step: the paper's law on exact measurements, with unit gains,
        # and an ideal actuator are the defaults, and skip all the realism models
        self._paper_law = opt.paper_feedback and opt.senses_exactly
        self._unit_gains = bool(np.all(opt.speed_gain == 1.0) and np.all(opt.spacing_gain == 1.0))
        self._ideal_actuator = opt.actuates_exactly
        # the paper's law on the platoon order, nothing capping it: one pass of chain_feedback
        self.chained = (self._paper_law and self._unit_gains and isinstance(self.leader, PlatoonOrder)
                        and self.safety_decel == 0 and not self.lane_moves and self.closures is None)

    def attach(self) -> None:
        """Take the members over from SUMO's car-following model (speed mode 0, no lane changes)."""
        self.kernel.take_control(self.members)

    # --- one step ------------------------------------------------------------------------------
    def advance(self, time: float, live, x, y) -> PlatoonState:
        """Limits, closures, lane moves, compute, apply (after :meth:`step` has read the members)."""
        self.follow_road(time, live, x)
        state = self.compute(time, live, x, y)
        self.apply(state)
        return state

    def compute(self, time: float, live, x, y) -> PlatoonState:
        """Errors, branch and command for every member, on whole arrays, with the optional caps."""
        if self.chained and not isinstance(self.profile, BlendedProfile):
            v_d = self.profile(x)
            fb, spacing = chain_feedback(x, y, v_d, self.profile.derivative(x), self.time_headway)
            headway, gap = headway_and_gap(spacing, y, self._length_ahead)
            return PlatoonState(time, live, self._member_number, x, y, v_d, fb, self.command(y, fb.accel),
                                headway, gap)
        ahead = self.leader.ahead(self.kernel, live, x, y)
        v_d = self.profile(x)
        fb = self.law(x, y, v_d, self.profile.derivative(x), ahead.x, ahead.y)
        if isinstance(self.profile, BlendedProfile):   # v_d moves in time: feedforward dv_d/dt
            fb = fb._replace(accel=fb.accel + np.where(fb.mode == SPEED, self.profile.time_derivative(x), 0.0))
        command = self.command(y, fb.accel)
        headway, gap = self.headway_gap(x, y, ahead)
        state = PlatoonState(time, live, self._member_number, x, y, v_d, fb, command, headway, gap, self._estimate)
        if self.safety_decel > 0:
            self.cap(state, ahead)
        for move in self.lane_moves:   # before a closed lane's end: slow down to wait for a gap
            move.limit(self, state)
        return state

    def law(self, x, y, v_d, dv_d, x_ahead, y_ahead) -> Feedback:
        """The feedback: the paper's switched law, eq. (1), its generalization, or a user's law.

        With the default options this is exactly :func:`switched_feedback`; with
        ``options.law`` (``[controller] law``) that function, called with the same arrays.
        Otherwise the law sees the sensor's (noisy, delayed) measurements,
        uses the configured decay laws and spacing policy, and with the
        step-exact option returns the acceleration that puts the active error
        on its decay law's exact value after one SUMO step.  The errors
        returned are the true ones.
        """
        opt = self.options
        idx = self._member_index
        if self._paper_law:
            if self._unit_gains:   # the paper's k1 = k2 = 1: no products with the gains
                return switched_feedback(x, y, v_d, dv_d, self.time_headway, x_ahead, y_ahead)
            return switched_feedback(x, y, v_d, dv_d, self.time_headway, x_ahead, y_ahead,
                                     speed_gain=opt.speed_gain[idx], spacing_gain=opt.spacing_gain[idx])
        chained = np.zeros(x.size, dtype=bool)
        chained[1:] = x_ahead[1:] == x[:-1]
        e1_true = y - v_d
        e2_true = spacing_error(x, y, x_ahead, self.time_headway, self.offset)
        if not opt.senses_exactly:
            x, y, x_ahead, y_ahead = self.sensor.measure(idx, x, y, x_ahead, y_ahead)
            if self.predictor is not None:
                x, y, x_ahead, y_ahead = self.predict(idx, x, y, x_ahead, y_ahead)
            v_d, dv_d = self.profile(x), self.profile.derivative(x)
        if opt.law is not None:   # the user's law, on what the sensor measured; the errors logged are the true ones
            accel, mode = self.law_guard(x, y, v_d, dv_d, self.time_headway, x_ahead, y_ahead, opt.speed_gain[idx],
                                         opt.spacing_gain[idx])
            return Feedback(accel, mode, e1_true, e2_true)
        fb = generalized_feedback(x, y, v_d, dv_d, self.time_headway, x_ahead, y_ahead,
                                  opt.speed_law[idx], opt.speed_gain[idx], opt.speed_scale[idx],
                                  opt.spacing_law[idx], opt.spacing_gain[idx], opt.spacing_scale[idx], self.offset)
        accel = fb.accel
        if opt.step_exact:
            dt = self.step_length
            e2 = np.nan_to_num(fb.spacing_error)
            target1 = decay_flow(fb.speed_error, dt, opt.speed_law[idx], opt.speed_gain[idx], opt.speed_scale[idx])
            target2 = decay_flow(e2, dt, opt.spacing_law[idx], opt.spacing_gain[idx], opt.spacing_scale[idx])
            v_new = step_exact_speeds(x, y, self.profile, self.time_headway, x_ahead, y_ahead, fb.mode,
                                      target1, target2, dt, opt.ballistic, self.offset, chained,
                                      guess=y + accel * dt)
            accel = (v_new - y) / dt
        return Feedback(accel, fb.mode, e1_true, e2_true)

    def predict(self, idx, x, y, x_ahead, y_ahead):
        """The present predicted from the delayed measurements: the own state from the own past
        accelerations, the predecessor's from the filter or the commands it sent (V2V)."""
        if self.channel is not None:
            self.predictor.listen(self.channel.deliver(self.predictor.k))
        p = self.predictor.predict(idx, x, y, x_ahead, y_ahead)
        self._estimate = p.source
        return p.x, p.y, p.x_ahead, p.y_ahead

    def command(self, y, accel):
        """Speed [m/s] to send to SUMO for the next step: ``v + a*dt``, not below 0.

        ``a`` is the law's acceleration after the actuator model (saturation
        to [-max_decel, max_accel], then the first-order lag), if any.
        """
        if not self._ideal_actuator:
            accel = self.actuator.apply(self._member_index, accel)
        return np.maximum(y + accel * self.step_length, 0.0)

    def cap(self, state: PlatoonState, ahead) -> None:
        """Lower commands above the safe speed ``-b*dt + sqrt((b*dt)^2 + v_ahead^2 + 2*b*gap)``.

        With that speed the member's stopping distance (one step of reaction
        plus braking at b) fits in the gap plus the stopping distance of the
        vehicle ahead braking at b.  The logged ``accel`` is the one applied.
        """
        gap = state.gap if ahead.gap_seen is None else ahead.gap_seen
        safe = stopping_speed(gap, ahead.y_seen, self.safety_decel, self.step_length)
        command, accel, capped = cap_speeds(state.command_speed, state.speed, state.feedback.accel, safe,
                                            self.step_length)
        if capped:
            self.capped_steps += capped
            state.cap(command, accel)

    def apply(self, state: PlatoonState) -> None:
        self.kernel.set_speeds(self._member_list if state.ids is self._members else state.ids.tolist(),
                               state.command_speed)
        applied = (state.command_speed - state.speed) / self.step_length
        if not self._ideal_actuator:
            # the lag's state is what is really applied (after any later cap on the command)
            self.actuator.commit(self._member_index, applied)
        if self.predictor is not None:
            # a vehicle knows what it applied; the follower gets the command and that, over V2V
            k = self.predictor.k
            a = self.predictor.record(self._member_index, state.feedback.accel, applied=applied)
            if self.channel is not None:
                self.channel.send(k, self._member_index, state.feedback.accel, a)

    def outcome(self) -> PlatoonOutcome:
        """Limit changes, rebuilt profiles, lane moves, capped steps and lost members of the run so far."""
        w = self.limits
        return PlatoonOutcome(list(w.changes) if w else [], list(w.rebuilt) if w else [], list(self.lane_moves),
                              self.capped_steps, list(self.lost), self.closure_records(),
                              self.law_guard.clipped if self.law_guard else 0)


class SumoDrivenController(_Platoon):
    """The same platoon, driven by SUMO's own car-following model.

    Reads and measures exactly like :class:`PlatoonController` (so e1, e2,
    headway and gap are logged against the same v_d(x) and T, with the
    paper's spacing), but commands no speed: ``accel`` is SUMO's acceleration
    over the last step and the mode is ``sumo``.  SUMO's own lane changes are
    off and its speed checks stay on.  Wherever SUMO lets a model be driven
    from outside, it gets the paper's collaborators: the limit watcher (v_d
    moves with the speed signs, as SUMO's model itself follows the new
    limits), the planned lane moves of the whole platoon (their gap check and
    lane-change requests; SUMO's model brakes for the end of its lane by
    itself) and the radar (the errors, headway and gap are measured to what
    is ahead on the lane, which SUMO's model follows anyway).

    Parameters (beyond those both controllers share)
    ----------
    parameters : dict, optional
        ``vehicle.setParameter`` keys set once on every member at attach
        (for example Plexe's ``carFollowModel.ccac``).
    cruise_parameter : str, optional
        A parameter that must carry the desired speed [m/s] (Plexe's
        ``carFollowModel.ccds``): it is set to the limit of each member's
        current lane whenever that limit changes, the step drop SUMO's own
        models see.
    leader, geometry, limits, limit_change_time, lane_moves
        As for :class:`PlatoonController`.
    """

    def __init__(self, kernel: SumoKernel, vehicle_ids, profile: SpeedProfile, time_headway: float,
                 step_length: float, depart_x, vehicle_length, *, parameters: dict | None = None,
                 cruise_parameter: str | None = None, leader=None, geometry=None, limits=None,
                 limit_change_time: float = 0.0, lane_moves=(), closures=None, route_length: float = np.inf,
                 on_lost=None):
        super().__init__(kernel, vehicle_ids, profile, time_headway, step_length, depart_x, vehicle_length,
                         route_length, on_lost)
        self.parameters = dict(parameters or {})
        self.cruise_parameter = cruise_parameter
        self._cruise = np.full(self.ids.size, np.nan)
        self.take_collaborators(leader, geometry, limits, limit_change_time, lane_moves, closures)

    def attach(self) -> None:
        self.kernel.keep_lane(self.members)
        if self.parameters:
            self.kernel.set_parameters(self.members, self.parameters)

    def advance(self, time: float, live, x, y) -> PlatoonState:
        self.follow_road(time, live, x)
        ahead = self.leader.ahead(self.kernel, live, x, y)
        v_d = self.profile(x)
        errors = switched_feedback(x, y, v_d, self.profile.derivative(x), self.time_headway, ahead.x, ahead.y)
        accel = self.kernel.read_accel(live)
        fb = Feedback(accel, np.full(live.size, SUMO_DRIVEN, dtype=np.int8), errors.speed_error,
                      errors.spacing_error)
        headway, gap = self.headway_gap(x, y, ahead)
        state = PlatoonState(time, live, self._member_number, x, y, v_d, fb, np.full(live.size, np.nan),
                             headway, gap)
        self.apply(state)
        return state

    def apply(self, state: PlatoonState) -> None:
        """Nothing is commanded; only a cruise-speed parameter follows the lane limit."""
        if self.cruise_parameter is None:
            return
        idx = state.index - 1
        lanes, _ = self.kernel.lane_positions(state.ids)
        limits = self.kernel.lane_max_speeds(lanes)   # junction lanes included
        changed = limits != self._cruise[idx]
        for vid, v in zip(state.ids[changed], limits[changed].tolist()):
            self.kernel.set_parameters([vid], {self.cruise_parameter: repr(v)})
        self._cruise[idx] = limits

    def outcome(self) -> PlatoonOutcome:
        """Limit changes, rebuilt profiles, lane moves and lost members (SUMO's model has no cap of ours)."""
        w = self.limits
        return PlatoonOutcome(list(w.changes) if w else [], list(w.rebuilt) if w else [], list(self.lane_moves),
                              0, list(self.lost), self.closure_records())


def collaborators(ids, geometry, platoon: PlatoonTable, profile_table: ProfileTable, watch_limits: bool = True,
                  network=None):
    """The leader source, the limit watcher and the planned lane moves a ``[platoon]`` table asks for, and
    (for a platoon that may change lanes, given its ``network``) the watcher of SUMO's own lane closures."""
    T = platoon.time_headway
    leader = Radar(ids, T, platoon.sensor_range) if platoon.leader == "radar" else PlatoonOrder()
    limits = LimitWatcher(geometry, profile_table.ramp_length, T) if watch_limits else None
    closures = None
    if platoon.change_lanes and network is not None:
        closures = ClosureWatcher(network, geometry.edges, geometry.lane_index[0], platoon.move_before,
                                  platoon.move_decel, profile_table.ramp_length, T)
    return {"leader": leader, "geometry": geometry, "limits": limits,
            "limit_change_time": profile_table.limit_change_time,
            "lane_moves": plan_moves(geometry, platoon.move_before, platoon.move_decel), "closures": closures}


def paper_controller(kernel: SumoKernel, ids, profile: SpeedProfile, step_length: float, depart_x, vehicle_length,
                     geometry, platoon: PlatoonTable, profile_table: ProfileTable,
                     options: ControlOptions | None = None, watch_limits: bool = True,
                     on_lost=None, network=None) -> PlatoonController:
    """The paper's law for one platoon with the collaborators its ``[platoon]`` and ``[profile]`` tables ask for:
    the leader source, the limit watcher, the planned lane moves, the closure watcher and the safety cap."""
    return PlatoonController(kernel, ids, profile, platoon.time_headway, step_length, depart_x, vehicle_length,
                             options=options,
                             **collaborators(ids, geometry, platoon, profile_table, watch_limits, network),
                             safety_decel=safety_decel_for(platoon.safety_decel, platoon.leader),
                             route_length=geometry.length, on_lost=on_lost)


def sumo_driven_controller(kernel: SumoKernel, ids, profile: SpeedProfile, step_length: float, depart_x,
                           vehicle_length, geometry, platoon: PlatoonTable, profile_table: ProfileTable,
                           parameters: dict | None = None, cruise_parameter: str | None = None,
                           on_lost=None, network=None) -> SumoDrivenController:
    """One of SUMO's models for one platoon, with the same collaborators as :func:`paper_controller` (no cap)."""
    return SumoDrivenController(kernel, ids, profile, platoon.time_headway, step_length, depart_x, vehicle_length,
                                parameters=parameters, cruise_parameter=cruise_parameter,
                                **collaborators(ids, geometry, platoon, profile_table, network=network),
                                route_length=geometry.length, on_lost=on_lost)
