"""The fleet of a scenario run: one platoon of the stepper for each prepared platoon."""
from __future__ import annotations

from ...scenario import Scenario
from ..models import SUMO_MODELS
from ..prepare import Prepared, PreparedPlatoon
from ..step.fleet import Fleet, Platoon
from ..step.setup import law_policy, make_platoon, make_road, model_policy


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
    """Every platoon of a prepared scenario, in its order, as one fleet (``merge``: see
    :class:`~sumo_platoon.sumo.step.fleet.Fleet`)."""
    platoons = [make_platoon_of(sc, pp, on_lost, p.network) for pp in p.platoons]
    return Fleet(kernel, platoons, sc.simulation.step_length, merge)
