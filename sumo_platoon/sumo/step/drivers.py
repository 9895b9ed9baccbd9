"""Who drives a platoon, decided once: the paper's law (or one of its family, or a user's law), or SUMO's model.

A driver turns one step's states of its platoon into the law's output (:class:`LawOut`) in three stages:

1. **ahead**: what each member follows (:mod:`.leaders`: the member ahead, or a radar; the fleet reads SUMO's
   leaders once for every vehicle that looks ahead);
2. **estimate**: what the law sees of it (exact; or the sensor's noisy, delayed measurement, with the
   predictor's estimate of the present: :mod:`sumo_platoon.control.delay`);
3. **law**: the command, by a law chosen when the driver is made: the paper's switched feedback, with
   gains, the generalized decay laws, the step-exact update, or a user's law.

:class:`LawDriver` drives; :class:`ObserveDriver` measures the same errors of a platoon that one of SUMO's
car-following models drives, and commands nothing.  :class:`ChainPass` is the paper's law in platoon order
for several consecutive platoons at once (one pass of :func:`~sumo_platoon.control.law.chain_feedback`):
the fleet's hot path.  A driver keeps the state its models carry from step to step (actuator lag, sensor
delay line, predictor); :meth:`LawDriver.commit` records what was applied.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from ...control.estimate import Estimator
from ...control.law import SUMO_DRIVEN, DecayLaws, Feedback, StepTargets, chain_feedback, decay_flow, \
    generalized_feedback, spacing_error, step_exact_speeds, switched_feedback
from ...control.options import Actuator, ControlOptions
from ...control.user_law import LawGuard
from .leaders import PlatoonOrder, Radar
from .state import headway_and_gap

#: [m/s^2] the collision-avoidance cap's braking when ``[platoon] safety_decel`` is omitted and
#: the radar is on (other traffic can cut in, far outside the theorem's non-collision bound)
RADAR_SAFETY_DECEL = 9.0


def safety_decel_for(safety_decel: float | None, leader: str) -> float:
    """The cap's braking [m/s^2]: as given, else 9 with the radar and off (0) with the platoon order."""
    if safety_decel is None:
        return RADAR_SAFETY_DECEL if leader == "radar" else 0.0
    return float(safety_decel)


@dataclass(frozen=True)
class Policy:
    """How a platoon is driven: decided once, when the run is set up.

    ``options`` None means one of SUMO's own models drives (nothing commanded; ``parameters`` are set on
    every member when it is taken over, ``cruise_parameter`` follows the lane limit).
    """

    time_headway: float                  # T [s]
    options: ControlOptions | None       # the law's settings; None: SUMO's model drives
    leader: str = "platoon"              # "platoon" (the member ahead) or "radar"
    sensor_range: float = 0.0            # [m], with the radar
    safety_decel: float = 0.0            # [m/s^2] the collision-avoidance cap's braking; 0: off
    parameters: dict | None = None       # SUMO's model: ``vehicle.setParameter`` keys at attach
    cruise_parameter: str | None = None  # SUMO's model: a parameter that carries the lane limit [m/s]


class LawOut(NamedTuple):
    """A driver's output for its rows (leader first)."""

    feedback: Feedback             # command [m/s^2], branch, true errors e1, e2
    headway: np.ndarray            # [s] to what is ahead, NaN for nothing
    gap: np.ndarray                # [m] bumper gap to what is ahead, NaN for nothing
    cap_gap: np.ndarray            # [m] the gap the safety cap keeps (the radar's, for the leader too)
    speed_ahead: np.ndarray | None  # [m/s] speed of what is ahead (safety cap and measures); None: unknown
    estimate: np.ndarray | None    # control.delay.SOURCE_* of the predictor, or None


def driver_for(policy: Policy, ids, lengths, step_length: float):
    """The driver a policy asks for, for a platoon of members ``ids`` of ``lengths`` [m]."""
    if policy.options is None:
        return ObserveDriver(policy, ids, step_length)
    return LawDriver(policy, ids, lengths, step_length)


def _leader_source(policy: Policy, ids):
    if policy.leader == "radar":
        return Radar(ids, policy.time_headway, policy.sensor_range)
    return PlatoonOrder()


def headway_gap_seen(x, y, ahead, length_ahead):
    """Headway [s] and bumper gap [m] of each member to what is ahead of it (NaN for the first)."""
    if ahead.gap_seen is None:
        return headway_and_gap(ahead.x - x, y, length_ahead)
    # followers' headway and gap to whatever the radar sees; the platoon's leader has none
    # in the logs and metrics (they are about the platoon), as with the platoon order
    with np.errstate(divide="ignore", invalid="ignore"):
        headway = np.where(y > 0, (ahead.x_seen - x) / y, np.inf)
    headway[np.isnan(ahead.x_seen)] = np.nan
    gap = ahead.gap_seen.copy()
    headway[:1] = np.nan
    gap[:1] = np.nan
    return headway, gap


class LawDriver:
    """The paper's switched feedback, its generalization or a user's law, for one platoon.

    ``chain`` is True for the paper's law with unit gains on exact measurements in platoon order: the fleet
    then steps the platoon inside a :class:`ChainPass`, bit for bit the same numbers.
    """

    commands = True

    def __init__(self, policy: Policy, ids, lengths, step_length: float):
        n = len(ids)
        opt = policy.options
        self.policy = policy
        self.options = opt
        self.time_headway = float(policy.time_headway)
        self.step_length = float(step_length)
        self.safety_decel = float(policy.safety_decel)
        self.leader = _leader_source(policy, ids)
        self.offset = opt.spacing_offset(float(np.max(lengths)) if n else 0.0)
        self.actuator = None if opt.actuates_exactly else Actuator(n, opt, self.step_length)
        # the sensor; the law on the predicted present, not on the stale measurement (only where there is one)
        self.estimator = Estimator(n, opt, self.step_length)
        unit_gains = bool(np.all(opt.speed_gain == 1.0) and np.all(opt.spacing_gain == 1.0))
        paper = opt.paper_feedback and opt.senses_exactly
        self.chain = paper and unit_gains and isinstance(self.leader, PlatoonOrder)
        # the law, chosen once
        self.law = (self._paper_unit if unit_gains else self._paper_gains) if paper else self._family
        self.law_guard = LawGuard.of(opt)   # a user's law runs inside it: checked, bounded, counted

    @property
    def predicts(self) -> bool:
        """True if the law acts on the predictor's estimate of the present (its source is logged)."""
        return self.estimator.predictor is not None

    @property
    def keeps_state(self) -> bool:
        """True if what was applied must be recorded every step (actuator lag, predictor, V2V)."""
        return self.actuator is not None or self.estimator.keeps_state

    def attach(self, kernel, ids) -> None:
        """Take the members over from SUMO's car-following model (speed mode 0, no lane changes).

        A user's law is then also bounded by the members' maxSpeed, which SUMO does not enforce in speed mode 0."""
        kernel.take_control(ids)
        if self.law_guard is not None and len(ids):
            self.law_guard.limit_speed(float(np.max(kernel.max_speeds(ids))), self.step_length)

    def grow(self, ids) -> None:
        """The platoon is now ``ids`` (one joined at the tail): per-member settings and state follow."""
        if self.keeps_state or not self.options.senses_exactly:
            raise ValueError("a vehicle cannot join a platoon whose actuator, sensor or predictor models keep "
                             "state per member")
        n = len(ids)
        room = np.size(self.options.speed_gain)
        if n > room:   # room for twice as many: the settings of the places beyond are the last vehicle's either way
            self.options = self.options.resized(max(n, 2 * room))
        if isinstance(self.leader, Radar):
            self.leader.members = np.asarray(ids, dtype=object)

    def compute(self, kernel, ids, idx, x, y, v_d, dv_d, profile, length_ahead, ahead) -> LawOut:
        """Estimate and law for the members ``ids`` (0-based places ``idx`` in the platoon), ``ahead`` what is
        ahead of each (:mod:`.leaders`)."""
        fb = self.law(idx, x, y, v_d, dv_d, ahead.x, ahead.y, profile)
        headway, gap = headway_gap_seen(x, y, ahead, length_ahead)
        cap_gap = gap if ahead.gap_seen is None else ahead.gap_seen
        return LawOut(fb, headway, gap, cap_gap, ahead.y_seen, self.estimator.source)

    # --- the laws (one is chosen in __init__) ---------------------------------------------------
    def _paper_unit(self, idx, x, y, v_d, dv_d, x_ahead, y_ahead, profile) -> Feedback:
        """The paper's eq. (1): k1 = k2 = 1, no products with the gains."""
        return switched_feedback(x, y, v_d, dv_d, self.time_headway, x_ahead, y_ahead)

    def _paper_gains(self, idx, x, y, v_d, dv_d, x_ahead, y_ahead, profile) -> Feedback:
        """The paper's switched feedback with each member's decay rates k1, k2."""
        opt = self.options
        return switched_feedback(x, y, v_d, dv_d, self.time_headway, x_ahead, y_ahead,
                                 speed_gain=opt.speed_gain[idx], spacing_gain=opt.spacing_gain[idx])

    def _family(self, idx, x, y, v_d, dv_d, x_ahead, y_ahead, profile) -> Feedback:
        """A user's law, or the generalized decay laws (with the step-exact update), on what the sensor
        measured; the errors returned are the true ones."""
        opt = self.options
        chained = np.zeros(x.size, dtype=bool)
        chained[1:] = x_ahead[1:] == x[:-1]
        e1_true = y - v_d
        e2_true = spacing_error(x, y, x_ahead, self.time_headway, self.offset)
        if not opt.senses_exactly:
            x, y, x_ahead, y_ahead = self.estimator.estimate(idx, x, y, x_ahead, y_ahead)
            v_d, dv_d = profile(x), profile.derivative(x)
        if opt.law is not None:
            accel, mode = self.law_guard(x, y, v_d, dv_d, self.time_headway, x_ahead, y_ahead, opt.speed_gain[idx],
                                         opt.spacing_gain[idx])
            return Feedback(accel, mode, e1_true, e2_true)
        laws = DecayLaws(opt.speed_law[idx], opt.speed_gain[idx], opt.speed_scale[idx], opt.spacing_law[idx],
                         opt.spacing_gain[idx], opt.spacing_scale[idx])
        fb = generalized_feedback(x, y, v_d, dv_d, self.time_headway, x_ahead, y_ahead, laws, self.offset)
        accel = fb.accel
        if opt.step_exact:
            dt = self.step_length
            e2 = np.nan_to_num(fb.spacing_error)
            targets = StepTargets(fb.mode, decay_flow(fb.speed_error, dt, *laws[:3]),
                                  decay_flow(e2, dt, *laws[3:]))
            v_new = step_exact_speeds(x, y, profile, self.time_headway, x_ahead, y_ahead, targets, dt, opt.ballistic,
                                      self.offset, chained, guess=y + accel * dt)
            accel = (v_new - y) / dt
        return Feedback(accel, fb.mode, e1_true, e2_true)

    # --- after the law ---------------------------------------------------------------------------
    def actuate(self, idx, accel):
        """The acceleration [m/s^2] the actuator model applies for the law's (saturation, then lag)."""
        return accel if self.actuator is None else self.actuator.apply(idx, accel)

    def commit(self, kernel, ids, idx, command_speed, speed, accel) -> None:
        """Record what was applied this step: the lag's state, the predictor's history, the V2V message."""
        applied = (command_speed - speed) / self.step_length
        if self.actuator is not None:
            # the lag's state is what is really applied (after any later cap on the command)
            self.actuator.commit(idx, applied)
        # a vehicle knows what it applied; the follower gets the command and that, over V2V
        self.estimator.commit(idx, accel, applied)


class ObserveDriver:
    """A platoon driven by one of SUMO's own car-following models: measured like a law-driven one, not commanded.

    e1, e2, headway and gap are measured against the same v_d(x) and T, with the paper's spacing;
    ``accel`` is SUMO's acceleration over the last step and the mode is ``sumo``.  SUMO's own lane
    changes are off and its speed checks stay on.
    """

    commands = False
    chain = False
    predicts = False
    keeps_state = True
    safety_decel = 0.0
    actuator = None

    def __init__(self, policy: Policy, ids, step_length: float):
        self.policy = policy
        self.time_headway = float(policy.time_headway)
        self.leader = _leader_source(policy, ids)
        self.parameters = dict(policy.parameters or {})
        self.cruise_parameter = policy.cruise_parameter
        self._cruise = np.full(len(ids), np.nan)

    def attach(self, kernel, ids) -> None:
        kernel.keep_lane(ids)
        if self.parameters:
            kernel.set_parameters(ids, self.parameters)

    def grow(self, ids) -> None:
        """The platoon is now ``ids`` (one joined at the tail)."""
        self._cruise = np.concatenate((self._cruise, np.full(len(ids) - self._cruise.size, np.nan)))
        if isinstance(self.leader, Radar):
            self.leader.members = np.asarray(ids, dtype=object)

    def compute(self, kernel, ids, idx, x, y, v_d, dv_d, profile, length_ahead, ahead) -> LawOut:
        errors = switched_feedback(x, y, v_d, dv_d, self.time_headway, ahead.x, ahead.y)
        accel = kernel.read_accel(ids)
        fb = Feedback(accel, np.full(ids.size, SUMO_DRIVEN, dtype=np.int8), errors.speed_error,
                      errors.spacing_error)
        headway, gap = headway_gap_seen(x, y, ahead, length_ahead)
        return LawOut(fb, headway, gap, gap, ahead.y_seen, None)

    def commit(self, kernel, ids, idx, command_speed, speed, accel) -> None:
        """Nothing is commanded; only a cruise-speed parameter follows the lane limit."""
        if self.cruise_parameter is None:
            return
        lanes, _ = kernel.lane_positions(ids)
        limits = kernel.lane_max_speeds(lanes)   # junction lanes included
        changed = limits != self._cruise[idx]
        for vid, v in zip(ids[changed], limits[changed].tolist()):
            kernel.set_parameters([vid], {self.cruise_parameter: repr(v)})
        self._cruise[idx] = limits


class ChainPass:
    """The paper's law (unit gains, exact measurements, platoon order) for consecutive platoons, in one pass.

    ``leaders``: the rows (within the pass) where a platoon begins; ``time_headway`` T [s], one number or
    one per row; ``length_ahead``: the length [m] of the vehicle ahead of each row (0 at the leaders).
    """

    def __init__(self, leaders, time_headway, length_ahead):
        self.leaders = leaders
        self.time_headway = time_headway
        self.length_ahead = length_ahead

    def compute(self, x, y, v_d, dv_d) -> LawOut:
        fb, spacing = chain_feedback(x, y, v_d, dv_d, self.time_headway, self.leaders)
        headway, gap = headway_and_gap(spacing, y, self.length_ahead)
        y_ahead = np.empty(y.size)   # for the safety cap and the safety measures
        y_ahead[1:] = y[:-1]
        y_ahead[self.leaders] = np.nan
        return LawOut(fb, headway, gap, gap, y_ahead, None)
