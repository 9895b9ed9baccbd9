"""PlatoonController: the switched feedback attached to a running SUMO simulation.

The controller owns a platoon (SUMO vehicle ids, leader first) and, once per
SUMO step, does the three visible things of the loop:

1. ``read``    every member's odometer and speed (one batched read);
2. ``compute`` route positions, v_d(x), v_d'(x) and the feedback on arrays;
3. ``apply``   ``setSpeed(v + u*dt)`` for every member.

It leaves every other vehicle alone.  :mod:`sumo_platoon.simulation` drives
it for scenario files; a user can drive it from their own loop.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .actuation import Actuator, ControlOptions, Sensor
from .control import (SUMO_DRIVEN, Feedback, decay_flow, generalized_feedback, predecessor_states, spacing_error,
                      step_exact_speeds, switched_feedback)
from .kernel import SumoKernel
from .profile import SpeedProfile


@dataclass
class PlatoonState:
    """One step of a platoon, leader first (only members still driving)."""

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


class PlatoonController:
    """The paper's switched feedback for one platoon in a SUMO simulation.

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
    """

    def __init__(self, kernel: SumoKernel, vehicle_ids, profile: SpeedProfile, time_headway: float,
                 step_length: float, depart_x, vehicle_length=5.0, options: ControlOptions | None = None):
        self.kernel = kernel
        self.ids = np.array(list(vehicle_ids), dtype=object)
        self.profile = profile
        self.time_headway = float(time_headway)
        self.step_length = float(step_length)
        self.depart_x = np.asarray(depart_x, dtype=float)
        self.vehicle_length = np.broadcast_to(np.asarray(vehicle_length, dtype=float), self.ids.shape)
        self.active = np.ones(self.ids.size, dtype=bool)
        self.configure(options)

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
        opt = self.options
        self._k1, self._k2 = opt.k1[idx], opt.k2[idx]

    def configure(self, options: ControlOptions | None = None) -> None:
        """Set the laws, gains, policy, update, actuator and sensor (None: the paper's law alone).

        The options are read here once (which models are on, the gains): call
        ``configure`` again after changing them.
        """
        n = self.ids.size
        self.options = opt = options if options is not None else ControlOptions.paper(n)
        self.offset = opt.spacing_offset(float(np.max(self.vehicle_length)) if n else 0.0)
        self.actuator = Actuator(n, opt, self.step_length)
        self.sensor = Sensor(n, opt, self.step_length)
        # decided once, not every step: the paper's law on exact measurements, with unit gains,
        # and an ideal actuator are the defaults, and skip all the realism models
        self._paper_law = opt.paper_feedback and opt.senses_exactly
        self._unit_gains = bool(np.all(opt.k1 == 1.0) and np.all(opt.k2 == 1.0))
        self._ideal_actuator = opt.actuates_exactly
        self._refresh_members()

    @property
    def members(self) -> np.ndarray:
        """Ids still driving, leader first."""
        return self._members

    def attach(self) -> None:
        """Take the members over from SUMO's car-following model."""
        self.kernel.take_control(self.members)

    def drop(self, gone) -> None:
        """Remove vehicles that left the simulation (arrived or removed)."""
        if gone:
            self.active &= ~np.isin(self.ids, list(gone))
            self._refresh_members()

    # --- the three steps --------------------------------------------------
    def read(self):
        dist, speed = self.kernel.read_motion(self._member_list)
        return self._members, self._member_depart_x + dist, speed

    def predecessors(self, live, x, y):
        """Position [m] and speed [m/s] of the vehicle each member follows (NaN: none).

        The paper's choice: the platoon member ahead.
        """
        return predecessor_states(x, y)

    def law(self, x, y, v_d, dv_d, x_ahead, y_ahead) -> Feedback:
        """The feedback: the paper's switched law, eq. (1), or its generalization.

        With the default options this is exactly :func:`switched_feedback`.
        Otherwise the law sees the sensor's (noisy, delayed) measurements,
        uses the configured decay laws and spacing policy, and with the
        step-exact option returns the acceleration that puts the active error
        on its decay law's exact value after one SUMO step.  The errors
        returned are the true ones.
        """
        if self._paper_law:
            if self._unit_gains:   # the paper's k1 = k2 = 1: no products with the gains
                return switched_feedback(x, y, v_d, dv_d, self.time_headway, x_ahead, y_ahead)
            return switched_feedback(x, y, v_d, dv_d, self.time_headway, x_ahead, y_ahead,
                                     k_speed=self._k1, k_spacing=self._k2)
        opt = self.options
        idx = self._member_index
        chained = np.zeros(x.size, dtype=bool)
        chained[1:] = x_ahead[1:] == x[:-1]
        e1_true = y - v_d
        e2_true = spacing_error(x, y, x_ahead, self.time_headway, self.offset)
        if not opt.senses_exactly:
            x, y, x_ahead, y_ahead = self.sensor.measure(idx, x, y, x_ahead, y_ahead)
            v_d, dv_d = self.profile(x), self.profile.derivative(x)
        fb = generalized_feedback(x, y, v_d, dv_d, self.time_headway, x_ahead, y_ahead,
                                  opt.law1[idx], opt.k1[idx], opt.e01[idx], opt.law2[idx], opt.k2[idx],
                                  opt.e02[idx], self.offset)
        accel = fb.accel
        if opt.step_exact:
            dt = self.step_length
            e2 = np.nan_to_num(fb.spacing_error)
            target1 = decay_flow(fb.speed_error, dt, opt.law1[idx], opt.k1[idx], opt.e01[idx])
            target2 = decay_flow(e2, dt, opt.law2[idx], opt.k2[idx], opt.e02[idx])
            v_new = step_exact_speeds(x, y, self.profile, self.time_headway, x_ahead, y_ahead, fb.mode,
                                      target1, target2, dt, opt.ballistic, self.offset, chained,
                                      guess=y + accel * dt)
            accel = (v_new - y) / dt
        return Feedback(accel, fb.mode, e1_true, e2_true)

    def command(self, y, accel):
        """Speed [m/s] to send to SUMO for the next step: ``v + a*dt``, not below 0.

        ``a`` is the law's acceleration after the actuator model (saturation
        to [-max_decel, max_accel], then the first-order lag), if any.
        """
        if not self._ideal_actuator:
            accel = self.actuator.apply(self._member_index, accel)
        return np.maximum(y + accel * self.step_length, 0.0)

    def compute(self, time: float, live, x, y) -> PlatoonState:
        """Errors, branch and command for every member, on whole arrays."""
        x_ahead, y_ahead = self.predecessors(live, x, y)
        v_d = self.profile(x)
        fb = self.law(x, y, v_d, self.profile.derivative(x), x_ahead, y_ahead)
        command = self.command(y, fb.accel)
        spacing = x_ahead - x
        if y.size and y.min() > 0:   # the usual step: a NaN spacing (nobody ahead) stays NaN
            headway = spacing / y
        else:
            headway = np.divide(spacing, y, out=np.full(y.shape, np.inf), where=y > 0)
            headway[np.isnan(spacing)] = np.nan
        gap = spacing - self._length_ahead  # minus the length of the vehicle ahead
        return PlatoonState(time, live, self._member_number, x, y, v_d, fb, command, headway, gap)

    def apply(self, state: PlatoonState) -> None:
        self.kernel.set_speeds(self._member_list if state.ids is self._members else state.ids.tolist(),
                               state.command_speed)
        if not self._ideal_actuator:
            # the lag's state is what is really applied (after any later cap on the command)
            self.actuator.commit(self._member_index, (state.command_speed - state.speed) / self.step_length)

    def step(self) -> PlatoonState | None:
        """Read, compute, apply for the current SUMO time; None if the platoon is empty."""
        if not self._member_list:
            return None
        live, x, y = self.read()
        state = self.compute(self.kernel.time(), live, x, y)
        self.apply(state)
        return state


class SumoDrivenController(PlatoonController):
    """The same platoon, driven by SUMO's own car-following model.

    Reads and computes exactly like :class:`PlatoonController` (so e1, e2,
    headway and gap are logged against the same v_d(x) and T), but commands
    nothing: ``accel`` is SUMO's acceleration over the last step and the mode
    is ``sumo``.  Lane changes are off; SUMO's speed checks stay on.

    Parameters
    ----------
    parameters : dict, optional
        ``vehicle.setParameter`` keys set once on every member at attach
        (for example Plexe's ``carFollowModel.ccac``).
    cruise_parameter : str, optional
        A parameter that must carry the desired speed [m/s] (Plexe's
        ``carFollowModel.ccds``): it is set to the limit of each member's
        current lane whenever that limit changes, the step drop SUMO's own
        models see.
    """

    #: What the run loop reads of :class:`~sumo_platoon.plugin.Platoon`: SUMO's model
    #: needs no limit watcher (v_d stays the run's profile), makes its own lane
    #: decisions and has no safety cap of ours.
    watcher = None
    lane_moves: tuple = ()
    capped_steps = 0

    def __init__(self, *args, parameters: dict | None = None, cruise_parameter: str | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self.parameters = dict(parameters or {})
        self.cruise_parameter = cruise_parameter
        self._cruise = np.full(self.ids.size, np.nan)

    def attach(self) -> None:
        self.kernel.keep_lane(self.members)
        if self.parameters:
            self.kernel.set_parameters(self.members, self.parameters)

    def compute(self, time: float, live, x, y) -> PlatoonState:
        state = super().compute(time, live, x, y)
        fb = state.feedback
        accel = self.kernel.read_accel(live)
        sumo_fb = Feedback(accel, np.full(live.size, SUMO_DRIVEN, dtype=np.int8), fb.speed_error, fb.spacing_error)
        return replace(state, feedback=sumo_fb, command_speed=np.full(live.size, np.nan))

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
