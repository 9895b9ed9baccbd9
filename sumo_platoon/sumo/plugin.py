"""The controller as a plugin for a user's own SUMO simulation (libsumo or traci).

    import traci
    from sumo_platoon import attach_platoon

    traci.start(["sumo", "-n", "my.net.xml", "-r", "my.rou.xml"])
    traci.simulationStep()                      # SUMO inserts the members
    platoon = attach_platoon(traci, ["p.1", "p.2", "p.3"], time_headway=1.0)
    traci.addStepListener(platoon.listener())   # or call platoon.step() after each simulationStep
    while traci.simulation.getMinExpectedNumber() > 0:
        traci.simulationStep()

The platoon is a :class:`~sumo_platoon.sumo.controller.PlatoonController`,
the same object ``sumo-platoon run`` steps: it knows who is ahead
(``leader = "platoon"`` or ``"radar"``), watches the speed limits of its
lanes (VSS, ``lane.setMaxSpeed``) and rebuilds v_d when they change, moves
the whole platoon off a closed lane when asked to, and handles members that
arrive or vanish inside ``step()``.  It touches only its members.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from ..control.options import ControlOptions
from ..scenario import PlatoonTable, ProfileTable, check_table
from .controller import PlatoonController, paper_controller
from .kernel import SumoError, SumoKernel
from .network import Network, NetworkError, route_geometry
from .prepare import speed_profile

#: The scenario keys :func:`attach_platoon` takes as keywords, by table.
PLATOON_SETTINGS = ("leader", "sensor_range", "safety_decel", "change_lanes", "move_before", "move_decel")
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


def attach_platoon(sumo, vehicle_ids, time_headway: float, *, options: ControlOptions | None = None,
                   net_file: str | Path | None = None, watch_limits: bool = True, on_lost=None,
                   **settings) -> PlatoonController:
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
    options : ControlOptions, optional
        The law's settings (decay laws, gains, spacing policy, actuator and
        sensor models); default the paper's law alone.
    net_file : path, optional
        The ``.net.xml`` (default: the one SUMO was started with).
    watch_limits : bool
        Poll the lanes' limits every step and rebuild v_d on a change.
    on_lost : callable, optional
        ``on_lost(vehicle_ids, time)`` when members vanish before their route's end.
    **settings
        Scenario keys with the same meaning and defaults as in a scenario
        file: of ``[platoon]`` ``leader``, ``sensor_range``, ``safety_decel``,
        ``change_lanes``, ``move_before``, ``move_decel``; of ``[profile]``
        ``ramp_length``, ``limit_change_time``.
    """
    kernel = SumoKernel(sumo)
    ids = [str(i) for i in vehicle_ids]
    platoon, profile_table = _settings(len(ids), time_headway, settings)
    present = set(kernel.vehicle_ids())
    missing = [i for i in ids if i not in present]
    if missing:
        raise SumoError(f"platoon member(s) not in the simulation yet: {', '.join(missing[:5])}")
    net_path = Path(net_file) if net_file else Path(kernel.option("net-file"))
    try:
        net = Network.read(net_path)
        route = list(kernel.routes([ids[-1]])[0])
        _, lanes = kernel.read_location([ids[-1]])
        geometry = route_geometry(net, route, int(lanes[0]), platoon.change_lanes)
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
    profile = speed_profile(geometry, profile_table.ramp_length)
    controller = paper_controller(kernel, ids, profile, kernel.step_length(), depart_x, kernel.lengths(ids),
                                  geometry, platoon, profile_table, options=options, watch_limits=watch_limits,
                                  on_lost=on_lost)
    controller.attach()
    return controller
