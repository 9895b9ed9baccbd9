"""The controller as a plugin for a user's own SUMO simulation (libsumo or traci).

    import libsumo
    from sumo_platoon import attach_platoon, write_platoon_routes

    ids = write_platoon_routes("platoon.rou.xml", "my.net.xml", ["a", "b"], 3, 1.0, 500.0, id="p")
    libsumo.start(["sumo", "-n", "my.net.xml", "-r", "platoon.rou.xml"])
    libsumo.simulationStep()                    # SUMO inserts the members
    platoon = attach_platoon(libsumo, ids, time_headway=1.0)
    while platoon.step() is not None:           # with traci: or traci.addStepListener(platoon.listener())
        libsumo.simulationStep()

``docs/plugin-guide.md`` walks through it (every block there is run by a test).

:func:`attach_platoon` returns an :class:`AttachedPlatoon`: a thin handle on a
:class:`~sumo_platoon.sumo.step.fleet.Fleet` of one platoon, the same stepper
``sumo-platoon run`` steps.  It knows who is ahead (``leader = "platoon"`` or
``"radar"``), watches the speed limits of its lanes (VSS, ``lane.setMaxSpeed``)
and rebuilds v_d when they change, moves the whole platoon off a closed lane
when asked to, and handles members that arrive or vanish inside ``step()``.
Vehicles join it (:meth:`AttachedPlatoon.join`) and leave it
(:meth:`AttachedPlatoon.release`) at any step.  It touches only its members.
"""
from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np

from ..control.options import ControlOptions
from ..control.user_law import LawError, UserLaw, import_law
from ..scenario import PlatoonTable, ProfileTable, ScenarioError, check_table, validate
from .kernel import SumoError, SumoKernel
from .route.network import Network, NetworkError, route_geometry
from .prepare.inputs import prepare_platoon, speed_profile
from .prepare.routes import write_routes
from .step.drivers import Policy
from .step.fleet import Fleet, Platoon
from .step.road import Road
from .step.setup import law_policy, make_platoon, make_road
from .step.state import StepState

#: The scenario keys :func:`attach_platoon` takes as keywords, by table.
PLATOON_SETTINGS = ("leader", "sensor_range", "safety_decel", "change_lanes", "move_before", "move_decel", "lane")
PROFILE_SETTINGS = ("ramp_length", "limit_change_time")


def _settings(vehicles: int, time_headway: float, settings: dict) -> tuple[PlatoonTable, ProfileTable]:
    """The keyword settings checked like a scenario's ``[platoon]`` and ``[profile]`` tables (defaults from the schema)."""
    unknown = sorted(set(settings) - set(PLATOON_SETTINGS) - set(PROFILE_SETTINGS))
    if unknown:
        raise ValueError(f"attach_platoon: unknown setting(s) {', '.join(unknown)}; allowed: "
                         f"{', '.join(PLATOON_SETTINGS + PROFILE_SETTINGS)}")
    problems: list[str] = []
    given = {k: v for k, v in settings.items() if k in PLATOON_SETTINGS}
    pl = check_table("attach_platoon", {"vehicles": vehicles, "time_headway": time_headway, "leader_position": 0.0}
                     | given, PlatoonTable, problems)
    prof = check_table("attach_platoon", {k: v for k, v in settings.items() if k in PROFILE_SETTINGS},
                       ProfileTable, problems)
    if problems:
        raise ValueError("; ".join(problems))
    return PlatoonTable(**pl), ProfileTable(**prof)


class AttachedPlatoon:
    """A platoon attached to a running simulation: its fleet of one, stepped by :meth:`step`.

    ``step()`` returns the platoon's :class:`~sumo_platoon.sumo.step.state.StepState` (None once every
    member has left); ``last_state`` is the last one.  ``members`` are the ids still driving, ``lost`` the
    (time, id) of members that vanished before their route's end, ``outcome()`` what the platoon did besides
    driving (limit changes, lane moves, capped steps, lost members, closures).
    """

    def __init__(self, kernel: SumoKernel, platoon: Platoon, step_length: float):
        self.kernel = kernel
        self.platoon = platoon
        self.fleet = Fleet(kernel, [platoon], step_length)

    def attach(self) -> None:
        """Take the members over from SUMO (speed mode 0, no lane changes of SUMO's own)."""
        self.fleet.attach()

    def step(self) -> StepState | None:
        """Members, read, road, law, actuator, caps, apply for the current SUMO time; None once empty."""
        return self.fleet.step()

    @property
    def last_state(self) -> StepState | None:
        return self.fleet.last_state

    @property
    def ids(self):
        """Every member the platoon has had, in order."""
        return self.platoon.ids

    @property
    def members(self):
        """Ids still driving, leader first."""
        return self.platoon.members

    @property
    def lost(self) -> list:
        return self.platoon.lost

    @property
    def on_lost(self):
        """``on_lost(vehicle_ids, time)``, called when members vanish before their route's end."""
        return self.platoon.on_lost

    @on_lost.setter
    def on_lost(self, callback) -> None:
        self.platoon.on_lost = callback

    @property
    def leader(self):
        """Who each member follows (``PlatoonOrder``, or a ``Radar`` whose ``seen`` names what it saw)."""
        return self.platoon.driver.leader

    def outcome(self):
        return self.platoon.outcome()

    def listener(self):
        """A ``traci.StepListener``: add it with ``traci.addStepListener`` to step the platoon after every
        ``traci.simulationStep()``."""
        return self.fleet.listener()

    def join(self, vehicle: str) -> None:
        """Take over a vehicle of the simulation at the platoon's tail (it must drive on the platoon's route)."""
        vehicle = str(vehicle)
        geometry = self.platoon.road.geometry
        lane, pos = self.kernel.lane_position(vehicle)
        edge = lane.rsplit("_", 1)[0]
        if edge not in geometry.edges:
            raise SumoError(f"vehicle '{vehicle}' is on '{lane}', not on the platoon's route")
        dist, length = self.kernel.odometer_and_length(vehicle)
        depart_x = geometry.start[geometry.edges.index(edge)] + pos - dist
        self.platoon.join(vehicle, depart_x, float(length))

    def release(self, vehicle_ids) -> None:
        """Give vehicles back to SUMO's car-following model; they leave the platoon."""
        self.fleet.release(vehicle_ids)


def attach_platoon(sumo, vehicle_ids, time_headway: float, *, options: ControlOptions | None = None,
                   law=None, net_file: str | Path | None = None, watch_limits: bool = True, on_lost=None,
                   **settings) -> AttachedPlatoon:
    """Take over vehicles of a running simulation as one platoon, leader first.

    Every member must be in the simulation already (call it after the step
    that inserts them).  The route is the rearmost member's; the others'
    routes must be parts of it.  The network is read from ``net_file`` or
    from SUMO's own ``net-file`` option; v_d is built from the speed limits of
    the lanes the platoon is on, with ramps of ``ramp_length`` [m].  Members
    must drive on the platoon's lane (the rearmost member's); ``lane=INDEX``
    puts every member on that lane of its edge first.

    Parameters
    ----------
    sumo : module or connection
        ``libsumo``, ``traci`` or a traci connection, already started.
    vehicle_ids : sequence of str
        Members, leader first.
    time_headway : float
        T [s].
    options : ControlOptions, optional
        The law's settings (decay laws, gains, spacing policy, actuator and
        sensor models); default the paper's law alone.
    law : callable or str, optional
        Your own law in place of the paper's: a function with the signature of
        :func:`~sumo_platoon.control.law.switched_feedback`, or its name
        ``"package.module:function"`` (as ``[controller] law``).
    net_file : path, optional
        The ``.net.xml`` (default: the one SUMO was started with).
    watch_limits : bool
        Poll the lanes' limits every step and rebuild v_d on a change.
    on_lost : callable, optional
        ``on_lost(vehicle_ids, time)`` when members vanish before their route's end.
    **settings
        Scenario keys with the same meaning and defaults as in a scenario
        file: of ``[platoon]`` ``leader``, ``sensor_range``, ``safety_decel``,
        ``change_lanes``, ``move_before``, ``move_decel``, ``lane``; of
        ``[profile]`` ``ramp_length``, ``limit_change_time``.
    """
    kernel = SumoKernel(sumo)
    ids = [str(i) for i in vehicle_ids]
    platoon, profile_table = _settings(len(ids), time_headway, settings)
    present = set(kernel.vehicle_ids())
    missing = [i for i in ids if i not in present]
    if missing:
        raise SumoError(f"platoon member(s) not in the simulation yet: {', '.join(missing[:5])}")
    net, geometry = _geometry(kernel, ids, net_file, platoon, settings.get("lane"))
    lane_ids, lane_pos = kernel.lane_positions(ids)
    _one_lane(kernel, ids, geometry, lane_ids, lane_pos, align=settings.get("lane") is not None)
    depart_x = np.empty(len(ids))
    dist, _ = kernel.read_motion(ids)
    for j, (lane, pos) in enumerate(zip(lane_ids, lane_pos)):
        k = geometry.edges.index(lane.rsplit("_", 1)[0])
        depart_x[j] = geometry.start[k] + pos - dist[j]
    profile = speed_profile(geometry, profile_table.ramp_length)
    options = options or ControlOptions.paper(len(ids))
    if law is not None:
        options = replace(options, law=_user_law(law))
    road = make_road(geometry, profile, platoon, profile_table, watch_limits=watch_limits, network=net)
    dt = kernel.step_length()
    member = make_platoon(ids, depart_x, kernel.lengths(ids), road, law_policy(platoon, options), dt,
                          id=platoon.id, on_lost=on_lost)
    attached = AttachedPlatoon(kernel, member, dt)
    attached.attach()
    return attached


def drive_platoon(kernel, vehicle_ids, profile, time_headway: float, step_length: float, depart_x, lengths, *,
                  options: ControlOptions | None = None, route_length: float = np.inf, on_lost=None) -> AttachedPlatoon:
    """A platoon on a kernel of your own (SUMO's, or a stand-in with the same calls), driven on ``profile``.

    The road is known only by its v_d and its end ``route_length`` [m]; the members follow each other in
    platoon order.  The members are not taken over: call ``attach()`` where the kernel needs it.
    """
    ids = [str(i) for i in vehicle_ids]
    options = options or ControlOptions.paper(len(ids))
    road = Road(None, profile, time_headway, route_length=route_length)
    policy = Policy(float(time_headway), options)
    return AttachedPlatoon(kernel, make_platoon(ids, depart_x, lengths, road, policy, step_length, on_lost=on_lost),
                           step_length)


def _user_law(law) -> UserLaw:
    """A law given by name (imported and checked) or as a function (checked when called)."""
    try:
        return import_law(law) if isinstance(law, str) else UserLaw(getattr(law, "__name__", repr(law)), law)
    except LawError as exc:
        raise ValueError(f"attach_platoon: law: {exc}") from None


def _geometry(kernel: SumoKernel, ids: list[str], net_file, platoon: PlatoonTable, lane: int | None):
    """The network and the platoon's route geometry: the rearmost member's route, on its lane or on ``lane``."""
    net_path = Path(net_file) if net_file else Path(kernel.option("net-file"))
    try:
        net = Network.read(net_path)
        route = list(kernel.routes([ids[-1]])[0])
        if lane is None:
            lane = int(kernel.read_location([ids[-1]])[1][0])
        return net, route_geometry(net, route, int(lane), platoon.change_lanes)
    except NetworkError as exc:
        raise SumoError(f"cannot attach the platoon: {exc}") from None


def _one_lane(kernel: SumoKernel, ids, geometry, lane_ids, lane_pos, align: bool) -> None:
    """Every member on the platoon's lane of its edge: checked, or (``align``) put there with ``moveTo``."""
    wrong = []
    for j, (lane, pos) in enumerate(zip(lane_ids, lane_pos)):
        edge = lane.rsplit("_", 1)[0]
        if edge not in geometry.edges:
            raise SumoError(f"vehicle '{ids[j]}' is on '{lane}', not on the route of '{ids[-1]}' "
                            f"(attach the platoon while every member is on a normal edge of one route)")
        want = geometry.lane_ids[geometry.edges.index(edge)]
        if lane != want:
            wrong.append((j, lane, want, pos))
    if wrong and not align:
        listed = ", ".join(f"'{ids[j]}' on {lane} (not {want})" for j, lane, want, _ in wrong[:5])
        raise SumoError(f"platoon members on different lanes: {listed}; a platoon drives one lane: give the "
                        "route file a departLane (write_platoon_routes does), or pass lane=INDEX to put every "
                        "member on that lane")
    for j, _, want, pos in wrong:
        kernel.move_to(ids[j], want, pos)
        lane_ids[j] = want


def write_platoon_routes(path: str | Path, net_file: str | Path, route_edges, vehicles: int, time_headway: float,
                         leader_position: float, *, depart: float | None = None, **settings) -> list[str]:
    """Write a SUMO route file that inserts a platoon exactly on its initial state; return its ids, leader first.

    The same file ``sumo-platoon run`` writes: one vType, and every member with its ``departPos``,
    ``departSpeed``, ``departLane`` and ``insertionChecks="none"`` (SUMO's safe-gap check would
    otherwise insert one vehicle per step), each on the edge its front bumper is on.  The initial
    state is the target curve of v_d built from the network's limits (``speed`` gives every member
    one speed instead), checked to fit on the route.

    Parameters
    ----------
    path : path
        The route file to write.
    net_file : path
        The ``.net.xml`` the platoon drives on.
    route_edges : sequence of str
        The platoon's route, in driving order.
    vehicles, time_headway, leader_position
        n, T [s] and the leader's front bumper along the route [m].
    depart : float, optional
        Insertion time [s] (default: ``[simulation] begin``'s default).
    **settings
        ``[platoon]`` keys (``id``, ``lane``, ``speed``, ``vehicle_length``, ``perturbations``,
        ``change_lanes``...) and ``[profile]`` keys (``ramp_length``), with the schema's defaults.
    """
    profile_keys = {k: settings.pop(k) for k in PROFILE_SETTINGS if k in settings}
    raw = {"simulation": {"end": 1.0} | ({} if depart is None else {"begin": float(depart)}),
           "network": {"net": str(net_file)}, "route": {"edges": list(route_edges)},
           "platoon": {"vehicles": vehicles, "time_headway": time_headway, "leader_position": leader_position}
           | settings, "profile": profile_keys}
    try:
        sc = validate(raw, "write_platoon_routes")
    except ScenarioError as exc:
        raise ValueError("; ".join(exc.problems)) from None
    try:
        net = Network.read(Path(net_file))
    except NetworkError as exc:
        raise ValueError(f"write_platoon_routes: {exc}") from None
    try:
        pp = prepare_platoon(sc, net, sc.platoon)
    except ScenarioError as exc:
        raise ValueError("; ".join(exc.problems)) from None
    write_routes(Path(path), [pp], depart=sc.simulation.begin)
    return list(pp.ids)
