"""The controller as a plugin for a user's own SUMO simulation (libsumo or traci).

    import traci
    from sumo_platoon.plugin import attach_platoon

    traci.start(["sumo", "-n", "my.net.xml", "-r", "my.rou.xml"])
    platoon = attach_platoon(traci, ["p.1", "p.2", "p.3"], time_headway=1.0)
    traci.addStepListener(platoon.listener())   # or call platoon.step() after each simulationStep
    while traci.simulation.getMinExpectedNumber() > 0:
        traci.simulationStep()

:class:`Platoon` is a :class:`~sumo_platoon.controller.PlatoonController`
that also knows who is ahead (``leader = "platoon"`` or ``"radar"``), watches
the speed limits of its lanes (VSS, ``lane.setMaxSpeed``) and rebuilds v_d
when they change, and, given a lane plan, moves the whole platoon to another
lane before a closed one.  It touches only its members.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from .closure import MOVE_DECEL, plan_moves
from .controller import PlatoonController, PlatoonState
from .kernel import SumoError, SumoKernel, step_listener
from .network import Network, NetworkError, RouteGeometry, route_geometry
from .profile import ProfileError, SpeedProfile
from .control import SPEED
from .vss import BlendedProfile, LimitWatcher

LEADER_MODES = ("platoon", "radar")


class Platoon(PlatoonController):
    """One platoon under the paper's law inside a running simulation.

    Parameters (beyond :class:`PlatoonController`'s)
    ----------
    geometry : RouteGeometry
        The platoon's lanes along its route (for limit changes and lane moves).
    ramp_length : float
        [m] used to rebuild v_d when a limit changes.
    leader : {"platoon", "radar"}
        Who each member follows: the member ahead (the paper), or whatever
        SUMO reports as the vehicle ahead on its lane within ``sensor_range``.
    sensor_range : float
        [m], radar only.
    watch_limits : bool
        Poll the lanes' limits every step and rebuild v_d on a change.
    limit_change_time : float
        [s] over which v_d moves from the old to the rebuilt profile (0: at
        once).  While it moves, the speed branch adds dv_d/dt so that e1 still
        decays like exp(-t).
    lane_moves : list of LaneMove, optional
        Planned moves of the whole platoon (see :mod:`sumo_platoon.closure`).
    safety_decel : float or None
        [m/s^2] collision-avoidance cap on the commanded speed: never faster
        than the speed from which the member can stop behind the vehicle ahead
        if both brake at this deceleration.  None: 9 m/s^2 with the radar
        (other traffic can cut in, far outside the theorem's non-collision
        bound), off with ``leader = "platoon"`` (the paper's law untouched);
        0 turns it off.
    """

    def __init__(self, kernel: SumoKernel, vehicle_ids, profile: SpeedProfile, time_headway: float,
                 step_length: float, depart_x, vehicle_length=5.0, *, geometry: RouteGeometry | None = None,
                 ramp_length: float = 500.0, leader: str = "platoon", sensor_range: float = 150.0,
                 watch_limits: bool = True, lane_moves=(), safety_decel: float | None = None,
                 limit_change_time: float = 0.0):
        super().__init__(kernel, vehicle_ids, profile, time_headway, step_length, depart_x, vehicle_length)
        if leader not in LEADER_MODES:
            raise ValueError(f"leader must be one of {LEADER_MODES}, got {leader!r}")
        self.geometry = geometry
        self.leader_mode = leader
        self.sensor_range = float(sensor_range)
        self.watcher = LimitWatcher(geometry, ramp_length, time_headway) if (geometry and watch_limits) else None
        self.lane_moves = list(lane_moves)
        self.limit_change_time = float(limit_change_time)
        self.seen_ahead: np.ndarray | None = None   # radar: id each member follows
        if safety_decel is None:
            safety_decel = 9.0 if leader == "radar" else 0.0
        self.safety_decel = float(safety_decel)
        self.capped_steps = 0   # member-steps where the safety cap lowered the law's command
        self._ahead = None
        self.last_state: PlatoonState | None = None
        self._listener = None

    # --- who is ahead ----------------------------------------------------
    def predecessors(self, live, x, y):
        """Position [m] and speed [m/s] of the vehicle each member follows (NaN: none).

        ``"platoon"``: the member ahead.  ``"radar"``: SUMO's leader on the
        member's lane within the sensor range, whoever it is; its position is
        the member's x plus the bumper gap plus the leader's length, so both
        modes agree when the radar sees the member ahead.  A vehicle that is
        not a member counts only while it is closer than ``T*v`` (spacing error
        e2 < 0): the law would otherwise chase anything the radar sees with
        u = e2/T, for instance 118 m/s^2 towards a car 150 m ahead.
        """
        if self.leader_mode == "platoon":
            self._ahead = super().predecessors(live, x, y)
            return self._ahead
        ahead, gap = self.kernel.leaders(live, self.sensor_range)
        seen = np.array(ahead, dtype=object)
        self.seen_ahead = seen
        x_ahead = np.full(x.shape, np.nan)
        y_ahead = np.full(y.shape, np.nan)
        hit = np.flatnonzero(seen != "")
        if hit.size:
            others = list(seen[hit])
            x_ahead[hit] = x[hit] + gap[hit] + self.kernel.lengths(others)
            y_ahead[hit] = self.kernel.speeds(others)
        x_seen, y_seen = x_ahead.copy(), y_ahead.copy()   # logs and the safety cap: what the radar sees
        if hit.size:
            stranger = ~np.isin(seen[hit], self.ids)
            far = hit[stranger & (x_ahead[hit] - x[hit] - self.time_headway * y[hit] > 0)]
            x_ahead[far] = np.nan
            y_ahead[far] = np.nan
        self._ahead = (x_seen, y_seen, gap)
        return x_ahead, y_ahead

    def compute(self, time: float, live, x, y) -> PlatoonState:
        """The law's command, the feedforward of a moving v_d, then (if on) the collision-avoidance cap."""
        state = super().compute(time, live, x, y)
        if self.leader_mode == "radar":
            # followers' headway and gap to whatever the radar sees; the platoon's leader
            # has none in the logs and metrics (they are about the platoon), as in "platoon" mode
            x_seen, _, gap = self._ahead
            with np.errstate(divide="ignore", invalid="ignore"):
                state.headway = np.where(y > 0, (x_seen - x) / y, np.inf)
            state.headway[np.isnan(x_seen)] = np.nan
            state.gap = gap.copy()
            state.headway[:1] = np.nan
            state.gap[:1] = np.nan
        if isinstance(self.profile, BlendedProfile):
            fb = state.feedback
            accel = fb.accel + np.where(fb.mode == SPEED, self.profile.time_derivative(x), 0.0)
            state.feedback = fb._replace(accel=accel)
            state.command_speed = self.command(y, accel)
        if self.safety_decel > 0:
            self.cap(state)
        for move in self.lane_moves:   # before a closed lane's end: slow down to wait for a gap
            move.limit(self, state)
        return state

    def cap(self, state: PlatoonState) -> None:
        """Lower commands above the safe speed ``-b*dt + sqrt((b*dt)^2 + v_ahead^2 + 2*b*gap)``.

        With that speed the member's stopping distance (one step of reaction
        plus braking at b) fits in the gap plus the stopping distance of the
        vehicle ahead braking at b.  The logged ``accel`` is the one applied.
        """
        ahead = self._ahead
        if len(ahead) == 3:
            gap, y_ahead = ahead[2], ahead[1]
        else:   # platoon mode: gap from the platoon order
            gap, y_ahead = state.gap, ahead[1]
        b, dt = self.safety_decel, self.step_length
        with np.errstate(invalid="ignore"):
            safe = -b * dt + np.sqrt((b * dt) ** 2 + y_ahead ** 2 + 2 * b * np.maximum(gap, 0.0))
        over = np.isfinite(safe) & (state.command_speed > safe)
        if over.any():
            self.capped_steps += int(over.sum())
            state.command_speed = np.where(over, np.maximum(safe, 0.0), state.command_speed)
            accel = np.where(over, (state.command_speed - state.speed) / dt, state.feedback.accel)
            state.feedback = state.feedback._replace(accel=accel)

    # --- one step --------------------------------------------------------
    def watch_limits(self, time: float) -> None:
        """Rebuild v_d if a limit of the platoon's lanes changed since the last step."""
        if self.watcher is None:
            return
        try:
            new = self.watcher.update(time, self.kernel.lane_limits(self.geometry.lane_ids))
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

    def step(self) -> PlatoonState | None:
        """Watch limits, move lanes if planned, then read, compute, apply."""
        if not self._member_list:
            self.last_state = None
            return None
        live, x, y = self.read()
        time = self.kernel.time()
        self.watch_limits(time)
        for move in self.lane_moves:
            move.update(self, time, live, x)
        state = self.compute(time, live, x, y)
        self.apply(state)
        self.last_state = state
        return state

    # --- traci / libsumo glue --------------------------------------------
    def listener(self):
        """A ``traci.StepListener``: add it with ``traci.addStepListener``.

        It steps the platoon after every ``traci.simulationStep()``.
        """
        if self._listener is None:
            self._listener = step_listener(self._on_step)
        return self._listener

    def _on_step(self) -> None:
        self.drop(self.kernel.arrived_ids())
        self.step()


def attach_platoon(sumo, vehicle_ids, time_headway: float, *, ramp_length: float = 500.0,
                   leader: str = "platoon", sensor_range: float = 150.0, net_file: str | Path | None = None,
                   change_lanes: bool = False, move_before: float = 400.0, move_decel: float = MOVE_DECEL,
                   **options) -> Platoon:
    """Take over vehicles of a running simulation as one platoon, leader first.

    Every member must be in the simulation already (call it after the step
    that inserts them).  The route is the rearmost member's; the others'
    routes must be parts of it.  The network is read from ``net_file`` or
    from SUMO's own ``net-file`` option; v_d is built from the speed limits of
    the lanes the platoon is on, with ramps of ``ramp_length`` [m].

    Parameters
    ----------
    sumo : module or connection
        ``libsumo``, ``traci`` or a traci connection, already started.
    vehicle_ids : sequence of str
        Members, leader first.
    time_headway : float
        T [s].
    change_lanes, move_before, move_decel
        Plan moves of the whole platoon off lanes that end or are closed on
        its route (see :mod:`sumo_platoon.closure`).
    **options
        Passed to :class:`Platoon` (``watch_limits``, ``safety_decel``,
        ``limit_change_time``).
    """
    kernel = SumoKernel(sumo)
    ids = [str(i) for i in vehicle_ids]
    present = set(kernel.vehicle_ids())
    missing = [i for i in ids if i not in present]
    if missing:
        raise SumoError(f"platoon member(s) not in the simulation yet: {', '.join(missing[:5])}")
    net_path = Path(net_file) if net_file else Path(kernel.option("net-file"))
    try:
        net = Network.read(net_path)
        route = list(kernel.routes([ids[-1]])[0])
        _, lanes = kernel.read_location([ids[-1]])
        geometry = route_geometry(net, route, int(lanes[0]), change_lanes)
    except NetworkError as exc:
        raise SumoError(f"cannot attach the platoon: {exc}") from None
    lane_ids, lane_pos = kernel.lane_positions(ids)
    depart_x = np.empty(len(ids))
    dist, _ = kernel.read_motion(ids)
    for j, (lane, pos) in enumerate(zip(lane_ids, lane_pos)):
        edge = lane.rsplit("_", 1)[0]
        if edge not in geometry.edges:
            raise SumoError(f"vehicle '{ids[j]}' is on '{lane}', not on the route of '{ids[-1]}' "
                            f"(attach the platoon while every member is on a normal edge of one route)")
        k = geometry.edges.index(edge)
        depart_x[j] = geometry.start[k] + pos - dist[j]
    profile = SpeedProfile.from_limits(geometry.start, geometry.end, geometry.speed_limit, ramp_length)
    platoon = Platoon(kernel, ids, profile, time_headway, kernel.step_length(), depart_x, kernel.lengths(ids),
                      geometry=geometry, ramp_length=ramp_length, leader=leader, sensor_range=sensor_range,
                      lane_moves=plan_moves(geometry, move_before, move_decel), **options)
    platoon.attach()
    return platoon
