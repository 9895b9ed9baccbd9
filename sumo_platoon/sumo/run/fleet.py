"""The fleet of a scenario run: one platoon of the stepper for each prepared platoon."""
from __future__ import annotations

from ...control.law import DECAY_LAWS, SATURATED
from ...control.script import motions_of
from ...control.user_law import LawGuard, import_law
from ...scenario import Scenario
from ..prepare.models import SUMO_MODELS
from ..prepare.inputs import Prepared, PreparedPlatoon
from ..step.fleet import Fleet, Platoon
from ..step.script import LeaderScript
from ..step.setup import law_policy, make_platoon, make_road, model_policy
from ..route.profiles import RouteProfiles
from ..step.traffic import AutomationPolicy, Selection, Traffic


def make_platoon_of(sc: Scenario, pp: PreparedPlatoon, on_lost, network=None) -> Platoon:
    """The platoon of the fleet for one prepared platoon: the paper's law, or one of SUMO's models if the
    scenario's ``[controller] model`` names one."""
    pl = pp.config
    road = make_road(pp.geometry, pp.profile, pl, sc.profile, network=network)
    if sc.paper_law:
        policy = law_policy(pl, sc.control_options(pl))
    else:
        spec = SUMO_MODELS[sc.controller.model]
        policy = model_policy(pl, spec.vehicle_parameters(pl), spec.cruise_parameter)
    return make_platoon(pp.ids, pp.depart_x, pl.vehicle_length, road, policy, sc.simulation.step_length,
                        id=pl.id, on_lost=on_lost)


def make_fleet(kernel, sc: Scenario, p: Prepared, on_lost, merge: bool = True) -> Fleet:
    """Every platoon of a prepared scenario, in its order, and its automated traffic, as one fleet (``merge``:
    see :class:`~sumo_platoon.sumo.step.fleet.Fleet`)."""
    platoons = [make_platoon_of(sc, pp, on_lost, p.network) for pp in p.platoons]
    traffic = make_traffic(kernel, sc, p) if sc.automation is not None else None
    fleet = Fleet(kernel, platoons, sc.simulation.step_length, merge, traffic)
    fleet.script = leader_script(sc, p)
    return fleet


def leader_script(sc: Scenario, p: Prepared) -> LeaderScript | None:
    """The leader of ``[script]``'s platoon driving its profile from the first step on (None: no ``[script]``)."""
    if sc.script is None:
        return None
    pp = next((pp for pp in p.platoons if pp.config.id == sc.script.platoon), p.platoons[0])
    dt = float(sc.simulation.step_length)
    first = float(sc.simulation.begin) + dt   # the fleet's first step: the leader has its initial speed then
    return LeaderScript(pp.ids[0], motions_of([sc.script], first, [float(pp.y0[0])]), dt)


def automation_policy(sc: Scenario) -> AutomationPolicy:
    """How ``[automation]`` and ``[controller]`` say the automated vehicles drive.

    The speed law is ``[controller]``'s; the spacing law is saturated (omitted; tanh where ``[controller]`` asks for
    it; linear is refused) with the scale that makes ``catch_up_speed`` the most a member closes on the vehicle
    ahead.
    """
    a, c = sc.automation, sc.controller
    spacing = SATURATED if c.spacing_law is None else DECAY_LAWS.index(c.spacing_law)
    return AutomationPolicy(
        time_headway=a.time_headway, head_headway=a.head_headway, speed_law=DECAY_LAWS.index(c.speed_law),
        speed_gain=c.speed_gain, speed_scale=c.speed_scale, spacing_law=spacing,
        spacing_gain=c.spacing_gain, spacing_scale=a.catch_up_speed / c.spacing_gain,
        catch_up_speed=a.catch_up_speed, max_accel=a.max_accel,
        max_decel=a.cut_in_decel, safety_decel=a.safety_decel, min_gap=a.min_gap, sensor_range=a.sensor_range,
        join_distance=a.join_distance, split_distance=a.split_distance, max_size=a.max_size,
        route_lookahead=a.route_lookahead, speed_mode=a.speed_mode, lc_mode=a.lc_mode,
        cooperative_merge=a.cooperative_merge)


def make_traffic(kernel, sc: Scenario, p: Prepared) -> Traffic:
    """The automated vehicles of ``[automation]``: taken over as they depart."""
    a = sc.automation
    demand = p.demand
    vtypes = demand.types_of(a.vtypes) if demand is not None else frozenset(a.vtypes)
    selection = Selection(vtypes, a.share, None if a.flows is None else frozenset(a.flows), a.seed, a.vtype)
    profiles = RouteProfiles(p.network, sc.profile.ramp_length, a.time_headway)
    c = sc.controller
    law = LawGuard(import_law(c.law, sc.law_folders), a.max_accel, a.cut_in_decel) if c.law else None
    return Traffic(kernel, profiles, automation_policy(sc), selection, sc.simulation.step_length,
                   exclude={i for pp in p.platoons for i in pp.ids}, law=law, options=traffic_options(sc))


def traffic_options(sc: Scenario):
    """The realism of the automated vehicles (``[actuator]``, ``[sensor]``, ``[v2v]``, the spacing policy), or None
    when they drive exactly."""
    opt = sc.control_options(law=False, vehicles=1)
    if opt.actuates_exactly and opt.senses_exactly and not opt.standstill:
        return None
    return opt
