"""Everything a run needs before SUMO starts: the network, each platoon's geometry, v_d and start, the route file.

Problems a user can fix (an unknown edge, a platoon that does not fit, a
ramp too steep for the theorem...) are raised as
:class:`~sumo_platoon.scenario.ScenarioError` naming the file and the key.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ...control.options import ControlOptions
from ...control.profile import ProfileError, SpeedProfile
from ...control.theorem import Guarantees, assess
from ...control.target import PlacementError, check_fits, initial_state
from ...scenario import PlatoonTable, Scenario, ScenarioError
from ...scenario.schema import MAX_SPEED
from ...scenario.sumocfg import read_sumocfg
from ..route.lane_moves import check_can_stop, plan_moves
from ..kernel import SumoError
from ..route.network import Network, NetworkError, RouteGeometry, route_geometry
from .network import build_network
from .routes import write_routes
from .speed_signs import check_additional, check_sign_profiles, limits_at, read_speed_signs, top_sign_speed


@dataclass
class PreparedPlatoon:
    """One platoon of a scenario, ready to insert."""

    config: PlatoonTable   # its [platoon] / [[platoons]] table
    geometry: RouteGeometry
    profile: SpeedProfile
    x0: np.ndarray         # initial route positions of the fronts [m], leader first
    y0: np.ndarray         # initial speeds [m/s]
    ids: list[str]
    depart_x: np.ndarray   # route position of each vehicle's depart point [m]
    equilibrium: dict | None = None   # the measured steady state of initial_state = "equilibrium"


@dataclass
class Prepared:
    """A scenario ready to run: its network, its platoons and their route file, in the run folder."""

    scenario: Scenario
    out_dir: Path
    net_path: Path
    platoons: list[PreparedPlatoon]
    routes_path: Path
    network: Network | None = None   # the network read from net_path
    #: the first platoon, or (a scenario of automated traffic only) the [route], or the automated vehicles' first
    #: route, as a platoon that is not inserted: where the detectors go, v_d along the route, the theorem's figures
    reference: PreparedPlatoon | None = None
    demand: object = None            # the route files' vTypes, flows and routes (sumo.prepare.demand.Demand), with [automation]


def theorem_options(sc: Scenario, pp: PreparedPlatoon) -> ControlOptions:
    """The law's settings the theorem's figures are computed for: the scenario's for the paper's law, the paper's
    law alone for one of SUMO's models and for a user's law (the theorem is about the paper's law)."""
    if sc.paper_law and not sc.controller.law:
        return sc.control_options(pp.config)
    return ControlOptions.paper(len(pp.ids))


def guarantees(sc: Scenario, pp: PreparedPlatoon) -> Guarantees:
    """The theorem's figures for one prepared platoon: what ``sumo-platoon check`` prints and a run's summary holds."""
    return assess(pp.profile, pp.x0, pp.y0, pp.config.time_headway, pp.config.vehicle_length,
                  theorem_options(sc, pp), sc.simulation.step_length)


def speed_profile(geometry: RouteGeometry, ramp_length: float) -> SpeedProfile:
    """v_d(x) from the speed limits of the platoon's lane on each route edge."""
    return SpeedProfile.from_limits(geometry.start, geometry.end, geometry.speed_limit, ramp_length)


def prepare_platoon(sc: Scenario, net: Network, pl: PlatoonTable, where: str = "", signs=(),
                    edges=None) -> PreparedPlatoon:
    """Geometry, profile and initial state of one platoon (ScenarioError on a user mistake).

    ``signs`` are the variable speed signs of the additional files: those already showing at
    ``[simulation] begin`` set the limits v_d starts from.  ``edges``: its route (None: ``[route]``).
    """
    src = sc.source
    try:
        geometry = route_geometry(net, list(sc.route.edges if edges is None else edges), pl.lane, pl.change_lanes)
    except NetworkError as exc:
        raise ScenarioError([f"{src}: [network]/[route]{where}: {exc}"]) from None
    if signs:
        geometry.speed_limit = limits_at(signs, geometry.lane_ids, geometry.speed_limit, sc.simulation.begin)
    try:
        profile = speed_profile(geometry, sc.profile.ramp_length)
        profile.check_theorem(pl.time_headway)
    except ProfileError as exc:
        raise ScenarioError([f"{src}: [profile].ramp_length{where}: {exc}"]) from None
    offset = sc.control_options(pl, law=False).spacing_offset(pl.vehicle_length)
    x0, y0 = initial_state(profile, pl.vehicles, pl.time_headway, pl.leader_position, pl.speed,
                           pl.perturbations, offset)
    equilibrium = None
    if sc.controller.initial_state == "equilibrium" and not sc.paper_law:
        from .equilibrium import equilibrium_start   # runs SUMO in a child process

        try:
            x0, y0, equilibrium = equilibrium_start(profile, pl, sc.controller.model, sc.simulation.step_length,
                                                    sc.simulation.integrator, sc.controller.action_step_length)
        except RuntimeError as exc:
            raise ScenarioError([f"{src}: [controller].initial_state{where}: {exc}"]) from None
    if np.max(y0) > MAX_SPEED:   # a perturbation dv on top of the speed
        j = int(np.argmax(y0))
        raise ScenarioError([f"{src}: [platoon]{where}.perturbations: vehicle {j + 1} starts at {y0[j]:g} m/s: "
                             f"an initial speed must be <= {MAX_SPEED:g} m/s"])
    try:
        check_fits(x0, y0, pl.vehicle_length, geometry.length)
    except PlacementError as exc:
        raise ScenarioError([f"{src}: [platoon]{where}: {exc}"]) from None
    stop = check_can_stop(plan_moves(geometry, pl.move_before, pl.move_decel), x0, y0, sc.simulation.step_length)
    if stop:
        raise ScenarioError([f"{src}: [platoon]{where}.leader_position: {p}" for p in stop])
    k, pos = geometry.locate(x0)
    too_fast = np.flatnonzero(y0 > geometry.speed_limit[k] + 1e-9)
    if too_fast.size and not sc.paper_law:
        j = too_fast[0]
        raise ScenarioError([f"{src}: [platoon]{where}.speed: vehicle {j + 1} starts at {y0[j]:g} m/s on lane "
                             f"'{geometry.lane_ids[k[j]]}', whose limit is {geometry.speed_limit[k[j]]:g} m/s: "
                             f"SUMO does not insert a vehicle of its model '{sc.controller.model}' faster than "
                             "its lane allows"])
    return PreparedPlatoon(pl, geometry, profile, x0, y0, pl.vehicle_ids(), geometry.start[k] + pos,
                           equilibrium=equilibrium)


def check_apart(platoons: list[PreparedPlatoon]) -> list[str]:
    """Platoons that start on the same lane must not overlap."""
    problems = []
    for i, a in enumerate(platoons):
        for b in platoons[i + 1:]:
            if a.geometry.lane_ids[0] != b.geometry.lane_ids[0]:
                continue
            a_lo, a_hi = a.x0.min() - a.config.vehicle_length, a.x0.max()
            b_lo, b_hi = b.x0.min() - b.config.vehicle_length, b.x0.max()
            if a_lo < b_hi and b_lo < a_hi:
                problems.append(f"[[platoons]]: platoons '{a.config.id}' ({a_lo:.1f}..{a_hi:.1f} m) and "
                                f"'{b.config.id}' ({b_lo:.1f}..{b_hi:.1f} m) overlap on lane "
                                f"{a.geometry.lane_index[0]}: move one leader_position")
    return problems


def top_speed(platoons: list[PreparedPlatoon], signs) -> float:
    """[m/s] the highest speed the scenario asks of its platoons: initial speeds, lane limits, speed signs.

    The vTypes' maxSpeed follows it (:func:`~sumo_platoon.sumo.prepare.models.vtype_max_speed`).
    """
    return max(max(float(np.max(pp.y0)), float(np.max(pp.geometry.speed_limit)), pp.profile.v_max,
                   top_sign_speed(signs, pp.geometry.lane_ids)) for pp in platoons)


def depart_speed_ratio(platoons: list[PreparedPlatoon]) -> float:
    """The largest initial speed over the limit of the lane it starts on (SUMO inserts none faster than
    limit * speedFactor; the paper's vType gets a speedFactor to match)."""
    ratios = [float(np.max(pp.y0 / pp.geometry.speed_limit[pp.geometry.locate(pp.x0)[0]])) for pp in platoons]
    return max(ratios)


def read_network(sc: Scenario, out_dir: Path) -> tuple[Path, Network]:
    """The scenario's network: its ``.net.xml``, or one netconvert builds into the run folder."""
    try:
        if sc.network.net:
            net_path = Path(sc.network.net)
        else:
            net_path = build_network(Path(sc.network.nodes), Path(sc.network.edges), out_dir / "network.net.xml")
        return net_path, Network.read(net_path)
    except NetworkError as exc:
        raise ScenarioError([f"{sc.source}: [network]/[route]: {exc}"]) from None


def readable_signs(additional_files) -> list:
    """The variable speed signs of the additional files that can be read (the others are reported by
    :func:`~sumo_platoon.sumo.prepare.speed_signs.check_additional`)."""
    signs = []
    for path in additional_files:
        try:
            signs += read_speed_signs(Path(path))
        except ValueError:
            pass
    return signs


def own_additional(sc: Scenario) -> list[str]:
    """The scenario's own additional files: those its ``.sumocfg`` brings are SUMO's to check, and may hold
    speed signs anywhere in the network."""
    if not sc.network.sumocfg:
        return list(sc.traffic.additional)
    from_config = set(read_sumocfg(sc.network.sumocfg).files("additional-files"))
    return [f for f in sc.traffic.additional if f not in from_config]


def prepare(sc: Scenario, out_dir: Path) -> Prepared:
    """Build the network, the profiles and the platoons; write the route file into ``out_dir``."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    net_path, net = read_network(sc, out_dir)
    several = len(sc.platoons) > 1
    signs = readable_signs(sc.traffic.additional)
    platoons = [prepare_platoon(sc, net, pl, f" (platoon '{pl.id}')" if several else "", signs)
                for pl in sc.platoons]
    demand = check_demand(sc, net) if sc.automation is not None else None
    reference = platoons[0] if platoons else reference_platoon(sc, net, demand, signs)
    problems = check_additional(own_additional(sc), net, reference.geometry.edges) + check_apart(platoons)
    problems = problems or check_sign_profiles(signs, [reference, *platoons[1:]], sc.profile.ramp_length,
                                               sc.simulation.begin)
    if problems:
        raise ScenarioError([f"{sc.source}: {p}" for p in problems])
    routes_path = write_routes(out_dir / "platoon.rou.xml", platoons, sc.controller.model,
                               sc.controller.action_step_length, depart=sc.simulation.begin,
                               top_speed=top_speed([reference, *platoons], signs),
                               speed_ratio=depart_speed_ratio(platoons) if platoons else 1.0)
    if any(pp.equilibrium for pp in platoons):
        from .equilibrium import write_record

        write_record(out_dir, {pp.config.id: pp.equilibrium for pp in platoons if pp.equilibrium})
    return Prepared(sc, out_dir, net_path, platoons, routes_path, net, reference, demand)


def reference_platoon(sc: Scenario, net: Network, demand, signs=()) -> PreparedPlatoon:
    """The reference of a scenario of automated traffic only (its theorem table, profile.csv and default
    detectors): a platoon of one at the start of ``[route]``, else of the first route (in edge order) that the
    route files give a vehicle ``[automation]`` drives.  T is ``[automation] time_headway``."""
    from dataclasses import replace

    from ...scenario.schema import PlatoonTable as Table
    from .demand import automated_routes

    table = replace(Table(), id="route", vehicles=1, time_headway=sc.automation.time_headway, leader_position=10.0,
                    lane=0, change_lanes=True)
    if sc.route is not None:
        return prepare_platoon(sc, net, table, " (the route)", signs)
    routes = sorted(automated_routes(sc.automation, demand))
    if not routes:
        raise ScenarioError([f"{sc.source}: [route]: missing, and the route files give no route (edges) of a "
                             "vehicle [automation] drives: the theorem's table needs one route; give [route] edges"])
    return prepare_platoon(sc, net, table, " (the first route of the automated vehicles)", signs, routes[0])


def check_demand(sc: Scenario, net: Network):
    """The route files' demand, with ``[automation]``'s vTypes and flows in it and a v_d on each route it names."""
    from .demand import automated_routes, check_automation, read_demand
    from ..route.profiles import RouteProfiles

    try:
        demand = read_demand(sc.traffic.routes)
    except ValueError as exc:
        raise ScenarioError([f"{sc.source}: [traffic].routes: {exc}"]) from None
    problems = check_automation(sc.automation, demand, sc.source)
    profiles = RouteProfiles(net, sc.profile.ramp_length, sc.automation.time_headway)
    for edges in sorted(automated_routes(sc.automation, demand))[:1000]:
        try:
            profiles.profile(profiles.route(edges), 0)
        except (NetworkError, SumoError) as exc:   # SumoError: the limits break M < 1/T
            problems.append(f"{sc.source}: [automation]: a route of the vehicles it drives gives no v_d "
                            f"({' '.join(edges[:6])}{' ...' if len(edges) > 6 else ''}): {exc}")
            break
    if problems:
        raise ScenarioError(problems)
    return demand
